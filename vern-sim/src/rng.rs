//! A small seedable random source and the hash functions behind the procedural textures.

/// A SplitMix64 generator: tiny, seedable and identical on every platform, so that a seed
/// reproduces a scan, an image or a trial exactly.
///
/// # Examples
/// ```
/// let (mut a, mut b) = (vern_sim::SimRng::new(7), vern_sim::SimRng::new(7));
/// assert_eq!(a.next_u64(), b.next_u64());
/// let x = a.uniform(2.0, 3.0);
/// assert!((2.0..3.0).contains(&x));
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SimRng(u64);

impl SimRng {
    /// A generator from `seed`.
    pub const fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// A generator for the stream `stream` of `seed`: independent streams for independent
    /// parts of a run (one for the lidar, one for the robot, ...).
    pub fn stream(seed: u64, stream: u64) -> Self {
        Self(mix(seed ^ mix(stream.wrapping_add(0x632B_E59B_D9B4_E019))))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.0)
    }

    /// A uniform sample in `[0, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        unit(self.next_u64())
    }

    /// A uniform sample in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// A uniform integer in `0..n` (`0` when `n == 0`).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            ((self.next_u64() as u128 * n as u128) >> 64) as usize
        }
    }

    /// An approximately standard normal sample: the sum of four uniforms, centred and
    /// scaled (Irwin-Hall), bounded by +/-3.46. Cheap enough for a noise term on every pixel.
    pub fn normal(&mut self) -> f64 {
        let b = self.next_u64();
        let s = (b & 0xFFFF) + ((b >> 16) & 0xFFFF) + ((b >> 32) & 0xFFFF) + (b >> 48);
        (s as f64 / 65536.0 - 2.0) * 3f64.sqrt()
    }

    /// An exponential sample of rate `rate` (mean `1 / rate`).
    pub fn exponential(&mut self, rate: f64) -> f64 {
        -(1.0 - self.next_f64()).ln() / rate
    }

    /// `true` with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.next_f64() < p
    }
}

/// The SplitMix64 finaliser: a strong 64-bit mix.
#[inline]
pub(crate) const fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// 64 bits to `[0, 1)`.
#[inline]
pub(crate) fn unit(bits: u64) -> f64 {
    (bits >> 11) as f64 / (1u64 << 53) as f64
}

/// A hash of a 2D lattice point and a seed.
#[inline]
pub(crate) fn hash2(i: i64, j: i64, seed: u64) -> u64 {
    mix((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ seed.wrapping_mul(0x1656_67B1_9E37_79F9))
}

/// A hash of a 3D lattice point and a seed.
#[inline]
pub(crate) fn hash3(i: i64, j: i64, k: i64, seed: u64) -> u64 {
    hash2(
        i,
        j,
        seed ^ mix((k as u64).wrapping_add(0xD6E8_FEB8_6659_FD93)),
    )
}
