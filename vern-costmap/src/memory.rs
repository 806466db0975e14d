//! Class memory in odom: each cell keeps the class, confidence and height it last received from
//! a tile footprint, so that grass beside and behind the robot, outside the camera's view, is
//! not an obstacle (our addition to VERN; without it the robot freezes in dense grass, since
//! the camera sees only a wedge ahead while the lidar sees grass all around).
//!
//! The memory is a window of cells aligned with odom that rolls with the robot, as Nav2's
//! rolling local costmap does. It is stored as a torus of `2^k x 2^k` slots: a cell at odom index
//! `(ix, iy)` lives in slot `(ix mod 2^k, iy mod 2^k)` with a tag of the rest of its index, so
//! moving the window costs nothing and a slot reused by a cell further away is told apart by its
//! tag. An entry fades `fade_s` seconds after it was last seen. A slot is 16 bytes: confidence
//! and height are kept to 1/65535 of their range, and the tag wraps after 2^16 windows (over
//! 1,600 km at 5 cm), far beyond any fading time.

use vern_core::{Odom, Point2, VegetationClass};

use crate::error::{Result, positive};

/// What the memory holds of a cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Remembered {
    /// The class last seen.
    pub class: VegetationClass,
    /// Its confidence `kappa` (to 1/65535).
    pub kappa: f32,
    /// Its tile's height `h` in `[0, pi/2]` (to 1/65535 of the range).
    pub height: f32,
    /// When it was seen, s.
    pub seen_at: f64,
}

/// `floor(v)` as `i32` for `|v| < 2^31`, without a libm call.
#[inline]
fn floor_i32(v: f64) -> i32 {
    let t = v as i32;
    t - ((t as f64) > v) as i32
}

#[derive(Clone, Copy, Debug)]
struct Slot {
    tag_x: i16,
    tag_y: i16,
    /// Seconds since the memory's epoch.
    seen_at: f32,
    kappa: u16,
    height: u16,
    class: u8,
}

const EMPTY: u8 = u8::MAX;

/// Entry times are f32 seconds from the memory's epoch; past 2^16 s (18 h) from it, where f32
/// steps reach 8 ms, the epoch moves, so a clock of 1e9 s keeps the precision of one of 0 s.
const REBASE_AFTER: f64 = 65536.0;
const HEIGHT_MAX: f32 = core::f32::consts::FRAC_PI_2;

impl Slot {
    const VACANT: Slot = Slot {
        tag_x: 0,
        tag_y: 0,
        seen_at: f32::NEG_INFINITY,
        kappa: 0,
        height: 0,
        class: EMPTY,
    };
}

/// A rolling, odom-aligned memory of cell classes.
#[derive(Clone, Debug)]
pub struct ClassMemory {
    resolution: f64,
    inv_resolution: f64,
    /// log2 of the side, in slots.
    shift: u32,
    fade_s: f64,
    /// The time of the first record, s: slot times are kept relative to it.
    epoch: Option<f64>,
    slots: Vec<Slot>,
}

impl ClassMemory {
    /// A memory of at least `side_cells x side_cells` cells (rounded up to a power of two) of
    /// `resolution` metres, whose entries fade after `fade_s` seconds.
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`](crate::CostmapError::InvalidConfig) when `resolution` or
    /// `fade_s` is not finite and positive, or `side_cells` is outside `1..=4096`.
    ///
    /// # Examples
    /// ```
    /// use vern_core::{Point2, VegetationClass};
    /// let mut m = vern_costmap::ClassMemory::new(0.05, 300, 10.0)?;
    /// m.record(Point2::new(4.0, 1.0), VegetationClass::DenseGrass, 0.8, 0.5, 0.0);
    /// assert_eq!(m.lookup(Point2::new(4.01, 1.01), 5.0).unwrap().class, VegetationClass::DenseGrass);
    /// assert!(m.lookup(Point2::new(4.01, 1.01), 11.0).is_none()); // faded
    /// # Ok::<(), vern_costmap::CostmapError>(())
    /// ```
    pub fn new(resolution: f64, side_cells: usize, fade_s: f64) -> Result<Self> {
        positive("memory resolution", resolution)?;
        positive("fade_s", fade_s)?;
        if side_cells == 0 || side_cells > 4096 {
            return Err(crate::CostmapError::from(vern_core::ConfigViolation::new(
                "memory side_cells",
                side_cells as f64,
                "must be in 1..=4096",
            )));
        }
        let side = side_cells.next_power_of_two();
        Ok(Self {
            resolution,
            inv_resolution: 1.0 / resolution,
            shift: side.trailing_zeros(),
            fade_s,
            epoch: None,
            slots: vec![Slot::VACANT; side * side],
        })
    }

    /// Cell size, m.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Side of the window, cells.
    pub fn side(&self) -> usize {
        1 << self.shift
    }

    /// Seconds after which an entry fades.
    pub fn fade_s(&self) -> f64 {
        self.fade_s
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.slots.fill(Slot::VACANT);
        self.epoch = None;
    }

    /// The slot and the tag of the cell holding `(x, y)`, `None` for NaN or huge coordinates.
    #[inline]
    fn key(&self, x: f64, y: f64) -> Option<(usize, i16, i16)> {
        let fx = x * self.inv_resolution;
        let fy = y * self.inv_resolution;
        // NaN fails the comparisons; huge values (beyond 5e8 cells) are off any window.
        if !(fx.abs() < 5e8 && fy.abs() < 5e8) {
            return None;
        }
        let (ix, iy) = (floor_i32(fx), floor_i32(fy));
        let mask = (1i32 << self.shift) - 1;
        let slot = (((iy & mask) as usize) << self.shift) | (ix & mask) as usize;
        Some((slot, (ix >> self.shift) as i16, (iy >> self.shift) as i16))
    }

    /// Records that the cell holding `p` (odom, m) was seen as `class` with confidence `kappa`
    /// (clamped to `[0, 1]`) and height `height` (clamped to `[0, pi/2]`) at `time` seconds.
    /// Non-finite points and times are ignored.
    #[inline]
    pub fn record(
        &mut self,
        p: Point2<Odom>,
        class: VegetationClass,
        kappa: f32,
        height: f32,
        time: f64,
    ) {
        let seen = self.relative(time);
        self.record_xy(
            p.x,
            p.y,
            class,
            quantise(kappa, 1.0),
            quantise(height, HEIGHT_MAX),
            seen,
        );
    }

    /// `time` relative to the epoch (set by the first call), or NaN for a non-finite time.
    /// More than [`REBASE_AFTER`] from the epoch, the epoch moves to `time` first.
    #[inline]
    pub(crate) fn relative(&mut self, time: f64) -> f32 {
        if !time.is_finite() {
            return f32::NAN;
        }
        let rel = time - *self.epoch.get_or_insert(time);
        if rel.abs() > REBASE_AFTER {
            self.rebase(time);
            return 0.0;
        }
        rel as f32
    }

    /// Moves the epoch to `epoch`, keeping every entry's time; an entry that faded before
    /// it is vacated (its time may not fit the new epoch's range).
    #[cold]
    fn rebase(&mut self, epoch: f64) {
        let Some(old) = self.epoch else {
            return;
        };
        let shift = old - epoch;
        for slot in &mut self.slots {
            if slot.class == EMPTY {
                continue;
            }
            let seen = slot.seen_at as f64 + shift;
            if seen < -self.fade_s || seen > REBASE_AFTER {
                *slot = Slot::VACANT;
            } else {
                slot.seen_at = seen as f32;
            }
        }
        self.epoch = Some(epoch);
    }

    /// Records with quantised values and a relative time, as [`ClassMemory::record`] prepares
    /// them (the cost map's hot loop prepares them once per tile).
    #[inline]
    pub(crate) fn record_xy(
        &mut self,
        x: f64,
        y: f64,
        class: VegetationClass,
        kappa: u16,
        height: u16,
        seen_at: f32,
    ) {
        if seen_at.is_nan() {
            return;
        }
        if let Some((s, tag_x, tag_y)) = self.key(x, y) {
            self.slots[s] = Slot {
                tag_x,
                tag_y,
                seen_at,
                kappa,
                height,
                class: class.index() as u8,
            };
        }
    }

    /// Records the cells at `centres` (egocentric, m) of a robot at `origin` (odom, m) with
    /// heading `(sin, cos)`, all with the same class and values: the cost map's hot loop.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn record_many(
        &mut self,
        origin: (f64, f64),
        (sin, cos): (f64, f64),
        centres: &[[f64; 2]],
        class: VegetationClass,
        kappa: u16,
        height: u16,
        seen_at: f32,
    ) {
        let inv = self.inv_resolution;
        // Egocentric centres are within a few thousand cells: near the origin no key can leave
        // the range `key` guards, so the per-cell checks go.
        let near = origin.0.abs() * inv < 1e8 && origin.1.abs() * inv < 1e8;
        if seen_at.is_nan() || !near || !(sin.is_finite() && cos.is_finite()) {
            for &[x, y] in centres {
                let (ox, oy) = (origin.0 + cos * x - sin * y, origin.1 + sin * x + cos * y);
                self.record_xy(ox, oy, class, kappa, height, seen_at);
            }
            return;
        }
        let shift = self.shift;
        let mask = (1i32 << shift) - 1;
        let class = class.index() as u8;
        let (ox, oy) = (origin.0 * inv, origin.1 * inv);
        let (c, s) = (cos * inv, sin * inv);
        for &[x, y] in centres {
            let ix = floor_i32(ox + c * x - s * y);
            let iy = floor_i32(oy + s * x + c * y);
            let slot = (((iy & mask) as usize) << shift) | (ix & mask) as usize;
            if let Some(v) = self.slots.get_mut(slot) {
                *v = Slot {
                    tag_x: (ix >> shift) as i16,
                    tag_y: (iy >> shift) as i16,
                    seen_at,
                    kappa,
                    height,
                    class,
                };
            }
        }
    }

    /// What the memory holds of the cell at `p` (odom, m) at `time` seconds: `None` when the
    /// cell was never seen, was seen more than `fade_s` ago, or its slot now holds another cell.
    #[inline]
    pub fn lookup(&self, p: Point2<Odom>, time: f64) -> Option<Remembered> {
        self.lookup_xy(p.x, p.y, time)
    }

    #[inline]
    pub(crate) fn lookup_xy(&self, x: f64, y: f64, time: f64) -> Option<Remembered> {
        let epoch = self.epoch?;
        let (s, tag_x, tag_y) = self.key(x, y)?;
        let slot = &self.slots[s];
        let seen_at = epoch + slot.seen_at as f64;
        let fresh = time - seen_at <= self.fade_s;
        if slot.class == EMPTY || slot.tag_x != tag_x || slot.tag_y != tag_y || !fresh {
            return None;
        }
        Some(Remembered {
            class: VegetationClass::from_index(slot.class as usize)?,
            kappa: dequantise(slot.kappa, 1.0),
            height: dequantise(slot.height, HEIGHT_MAX),
            seen_at,
        })
    }
}

/// `v` in `[0, max]` to 16 bits; NaN is 0.
#[inline]
pub(crate) fn quantise(v: f32, max: f32) -> u16 {
    let t = if v.is_nan() {
        0.0
    } else {
        (v / max).clamp(0.0, 1.0)
    };
    (t * 65535.0).round() as u16
}

#[inline]
fn dequantise(q: u16, max: f32) -> f32 {
    q as f32 / 65535.0 * max
}

/// The largest height the memory keeps, rad.
pub(crate) const MEMORY_HEIGHT_MAX: f32 = HEIGHT_MAX;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aliasing_slots_are_told_apart() {
        let mut m = ClassMemory::new(1.0, 16, 100.0).unwrap();
        assert_eq!(m.side(), 16);
        m.record(Point2::new(0.5, 0.5), VegetationClass::Bush, 1.0, 0.1, 0.0);
        // (16.5, 0.5) shares the slot of (0.5, 0.5) but is another cell.
        assert!(m.lookup(Point2::new(16.5, 0.5), 0.0).is_none());
        m.record(Point2::new(16.5, 0.5), VegetationClass::Tree, 1.0, 0.1, 1.0);
        assert!(m.lookup(Point2::new(0.5, 0.5), 1.0).is_none());
        assert_eq!(
            m.lookup(Point2::new(16.5, 0.5), 1.0).unwrap().class,
            VegetationClass::Tree
        );
        // Negative coordinates.
        m.record(
            Point2::new(-3.2, -7.9),
            VegetationClass::SparseGrass,
            0.5,
            0.0,
            2.0,
        );
        let r = m.lookup(Point2::new(-3.9, -7.1), 2.0).unwrap();
        assert_eq!(r.class, VegetationClass::SparseGrass);
        assert!((r.kappa - 0.5).abs() < 1e-4 && r.seen_at == 2.0);
        assert!(m.lookup(Point2::new(-19.9, -7.1), 2.0).is_none());
    }

    #[test]
    fn floor_matches_std() {
        for v in [-2.5, -2.0, -1e-9, 0.0, 1e-9, 0.5, 3.0, 3.999, -1e8 - 0.5] {
            assert_eq!(floor_i32(v), v.floor() as i32, "{v}");
        }
    }

    #[test]
    fn side_is_a_power_of_two() {
        assert_eq!(ClassMemory::new(0.05, 283, 1.0).unwrap().side(), 512);
        assert!(ClassMemory::new(0.05, 4097, 1.0).is_err());
    }

    #[test]
    fn bad_points_are_ignored() {
        let mut m = ClassMemory::new(0.1, 10, 1.0).unwrap();
        m.record(
            Point2::new(f64::NAN, 0.0),
            VegetationClass::Bush,
            1.0,
            0.0,
            0.0,
        );
        m.record(
            Point2::new(1e300, 0.0),
            VegetationClass::Bush,
            1.0,
            0.0,
            0.0,
        );
        m.record(
            Point2::new(0.0, 0.0),
            VegetationClass::Bush,
            1.0,
            0.0,
            f64::NAN,
        );
        assert!(m.lookup(Point2::new(f64::NAN, 0.0), 0.0).is_none());
        assert!(m.lookup(Point2::new(0.0, 0.0), 0.0).is_none());
        assert!(ClassMemory::new(0.0, 10, 1.0).is_err());
        assert!(ClassMemory::new(0.1, 0, 1.0).is_err());
    }
}
