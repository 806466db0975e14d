//! Procedural looks: value noise, cellular (leaf) noise and the palettes of each kind.

use crate::rng::{hash2, hash3, mix, unit};

/// Linear RGB in [0, 1].
pub(crate) type Rgb = [f64; 3];

#[inline]
pub(crate) fn lerp3(a: Rgb, b: Rgb, t: f64) -> Rgb {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

#[inline]
pub(crate) fn scale3(a: Rgb, k: f64) -> Rgb {
    [a[0] * k, a[1] * k, a[2] * k]
}

#[inline]
fn smooth(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}

/// Value noise in [0, 1] on a unit lattice.
pub(crate) fn noise2(x: f64, y: f64, seed: u64) -> f64 {
    let (fx, fy) = (x.floor(), y.floor());
    let (i, j) = (fx as i64, fy as i64);
    let (u, v) = (smooth(x - fx), smooth(y - fy));
    let h = |a: i64, b: i64| unit(hash2(a, b, seed));
    let top = h(i, j) + (h(i + 1, j) - h(i, j)) * u;
    let bot = h(i, j + 1) + (h(i + 1, j + 1) - h(i, j + 1)) * u;
    top + (bot - top) * v
}

/// Two octaves of value noise in [0, 1].
pub(crate) fn fbm2(x: f64, y: f64, seed: u64) -> f64 {
    0.65 * noise2(x, y, seed) + 0.35 * noise2(2.03 * x + 17.1, 2.03 * y - 5.3, seed ^ 0x55)
}

/// Cellular noise on a lattice of `cell` metres: the distance to the nearest feature point
/// as a fraction of `cell`, and that feature's hash.
pub(crate) fn cellular3(p: [f64; 3], cell: f64, seed: u64) -> (f64, u64) {
    let q = [p[0] / cell, p[1] / cell, p[2] / cell];
    let base = [q[0].floor(), q[1].floor(), q[2].floor()];
    let off = |k: usize| if q[k] - base[k] < 0.5 { -1i64 } else { 0 };
    let (ox, oy, oz) = (off(0), off(1), off(2));
    let mut best = (f64::INFINITY, 0u64);
    for dx in 0..2 {
        for dy in 0..2 {
            for dz in 0..2 {
                let c = [
                    base[0] as i64 + ox + dx,
                    base[1] as i64 + oy + dy,
                    base[2] as i64 + oz + dz,
                ];
                let h = hash3(c[0], c[1], c[2], seed);
                let f = [
                    c[0] as f64 + unit(h),
                    c[1] as f64 + unit(mix(h ^ 1)),
                    c[2] as f64 + unit(mix(h ^ 2)),
                ];
                let d2 = (f[0] - q[0]).powi(2) + (f[1] - q[1]).powi(2) + (f[2] - q[2]).powi(2);
                if d2 < best.0 {
                    best = (d2, h);
                }
            }
        }
    }
    (best.0.sqrt(), best.1)
}

/// A colour from a palette of `colors`, picked and blended by `h`.
pub(crate) fn from_palette(colors: &[Rgb], h: u64) -> Rgb {
    let n = colors.len() as u64;
    let a = (h % n) as usize;
    let b = ((h / n) % n) as usize;
    lerp3(colors[a], colors[b], 0.5 * unit(mix(h ^ 0x77)))
}

/// Per-blade jitter of a colour: each channel times `1 +- amount`, from `h`.
pub(crate) fn jitter(c: Rgb, h: u64, amount: f64) -> Rgb {
    let k = 1.0 + amount * (2.0 * unit(h) - 1.0);
    let r = 1.0 + 0.5 * amount * (2.0 * unit(mix(h ^ 3)) - 1.0);
    let b = 1.0 + 0.5 * amount * (2.0 * unit(mix(h ^ 5)) - 1.0);
    [c[0] * k * r, c[1] * k, c[2] * k * b]
}

/// How a season colours the vegetation: the grass's green and dry palettes and how much of
/// each blade is dry, the bushes' and the canopies' leaves, and the litter on the ground.
pub(crate) struct Palettes {
    pub grass_green: &'static [Rgb],
    pub grass_dry: &'static [Rgb],
    /// Added to each tuft's dry share, in `[0, 1]`.
    pub dryness: f64,
    pub bush: &'static [Rgb],
    pub canopy: &'static [Rgb],
    pub litter: Rgb,
}

/// Summer: the look every committed weight was trained on.
pub(crate) const SUMMER: Palettes = Palettes {
    grass_green: &GRASS_GREEN,
    grass_dry: &GRASS_DRY,
    dryness: 0.0,
    bush: &BUSH,
    canopy: &CANOPY,
    litter: LITTER,
};

/// Autumn: grass gone to straw and rust, leaves turned yellow, orange and red, the ground
/// under fallen leaves.
pub(crate) const AUTUMN: Palettes = Palettes {
    grass_green: &[
        [0.42, 0.40, 0.16],
        [0.50, 0.44, 0.20],
        [0.36, 0.34, 0.14],
        [0.46, 0.36, 0.18],
    ],
    grass_dry: &[[0.70, 0.55, 0.30], [0.62, 0.44, 0.24], [0.74, 0.62, 0.40]],
    dryness: 0.35,
    bush: &[
        [0.62, 0.30, 0.10],
        [0.48, 0.16, 0.08],
        [0.70, 0.52, 0.14],
        [0.40, 0.30, 0.12],
        [0.55, 0.40, 0.18],
        [0.35, 0.22, 0.14],
    ],
    canopy: &[
        [0.72, 0.50, 0.12],
        [0.60, 0.26, 0.08],
        [0.50, 0.42, 0.14],
        [0.66, 0.36, 0.12],
    ],
    litter: [0.46, 0.30, 0.16],
};

/// Grass blades, from green to straw.
pub(crate) const GRASS_GREEN: [Rgb; 4] = [
    [0.25, 0.42, 0.13],
    [0.33, 0.47, 0.16],
    [0.20, 0.35, 0.12],
    [0.38, 0.45, 0.20],
];
/// Dry grass.
pub(crate) const GRASS_DRY: [Rgb; 3] = [[0.58, 0.52, 0.30], [0.50, 0.43, 0.24], [0.62, 0.58, 0.38]];
/// Bush foliage: green, dark, yellow-green, autumn, grey-green.
pub(crate) const BUSH: [Rgb; 6] = [
    [0.20, 0.36, 0.12],
    [0.13, 0.24, 0.10],
    [0.36, 0.42, 0.16],
    [0.48, 0.32, 0.14],
    [0.30, 0.36, 0.26],
    [0.42, 0.40, 0.22],
];
/// Tree bark: brown, grey, dark, mossy.
pub(crate) const BARK: [Rgb; 4] = [
    [0.36, 0.27, 0.18],
    [0.42, 0.40, 0.36],
    [0.22, 0.18, 0.13],
    [0.31, 0.34, 0.20],
];
/// Canopy foliage.
pub(crate) const CANOPY: [Rgb; 4] = [
    [0.16, 0.30, 0.11],
    [0.24, 0.38, 0.14],
    [0.35, 0.40, 0.18],
    [0.40, 0.34, 0.16],
];
/// Clothing.
pub(crate) const CLOTHING: [Rgb; 7] = [
    [0.15, 0.20, 0.45],
    [0.55, 0.12, 0.12],
    [0.25, 0.30, 0.18],
    [0.70, 0.68, 0.62],
    [0.12, 0.12, 0.13],
    [0.45, 0.38, 0.25],
    [0.75, 0.55, 0.15],
];
/// Soil and litter.
pub(crate) const SOIL: Rgb = [0.38, 0.30, 0.21];
/// Leaf litter and short grass.
pub(crate) const LITTER: Rgb = [0.34, 0.36, 0.20];
