//! Class memory in odom: each cell keeps the class, confidence and height it last received from
//! a tile footprint, so that grass beside and behind the robot, outside the camera's view, is
//! not an obstacle (our addition to VERN; without it the robot freezes in dense grass, since
//! the camera sees only a wedge ahead while the lidar sees grass all around).
//!
//! The memory is a window of cells aligned with odom that rolls with the robot, as Nav2's
//! rolling local costmap does. It is stored as a torus: a cell at odom index `(ix, iy)` lives in
//! slot `(ix mod w, iy mod h)` together with its index, so moving the window costs nothing and a
//! slot reused by a cell further away is told apart by its index. An entry fades `fade_s`
//! seconds after it was last seen.

use vern_core::{Odom, Point2, VegetationClass};

use crate::error::{Result, positive};

/// What the memory holds of a cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Remembered {
    /// The class last seen.
    pub class: VegetationClass,
    /// Its confidence `kappa`.
    pub kappa: f32,
    /// Its tile's height `h`, rad-scaled in `[0, pi/2]`.
    pub height: f32,
    /// When it was seen, s.
    pub seen_at: f64,
}

#[derive(Clone, Copy, Debug)]
struct Slot {
    ix: i32,
    iy: i32,
    class: u8,
    kappa: f32,
    height: f32,
    seen_at: f64,
}

const EMPTY: u8 = u8::MAX;

impl Slot {
    const VACANT: Slot = Slot {
        ix: 0,
        iy: 0,
        class: EMPTY,
        kappa: 0.0,
        height: 0.0,
        seen_at: f64::NEG_INFINITY,
    };
}

/// A rolling, odom-aligned memory of cell classes.
#[derive(Clone, Debug)]
pub struct ClassMemory {
    resolution: f64,
    width: usize,
    height: usize,
    fade_s: f64,
    slots: Vec<Slot>,
}

impl ClassMemory {
    /// A memory of `side_cells x side_cells` cells of `resolution` metres whose entries fade
    /// after `fade_s` seconds.
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`](crate::CostmapError::InvalidConfig) when `resolution` or
    /// `fade_s` is not finite and positive, or `side_cells` is zero.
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
        positive("memory side_cells", side_cells as f64)?;
        Ok(Self {
            resolution,
            width: side_cells,
            height: side_cells,
            fade_s,
            slots: vec![Slot::VACANT; side_cells * side_cells],
        })
    }

    /// Cell size, m.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Seconds after which an entry fades.
    pub fn fade_s(&self) -> f64 {
        self.fade_s
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.slots.fill(Slot::VACANT);
    }

    #[inline]
    fn key(&self, x: f64, y: f64) -> Option<(i32, i32, usize)> {
        let fx = (x / self.resolution).floor();
        let fy = (y / self.resolution).floor();
        // NaN fails the comparisons; huge values are off any window.
        if !(fx.abs() < i32::MAX as f64 && fy.abs() < i32::MAX as f64) {
            return None;
        }
        let (ix, iy) = (fx as i32, fy as i32);
        let slot = (iy as i64).rem_euclid(self.height as i64) as usize * self.width
            + (ix as i64).rem_euclid(self.width as i64) as usize;
        Some((ix, iy, slot))
    }

    /// Records that the cell holding `p` (odom, m) was seen as `class` with confidence `kappa`
    /// and height `height` at `time` seconds. Non-finite points are ignored.
    #[inline]
    pub fn record(
        &mut self,
        p: Point2<Odom>,
        class: VegetationClass,
        kappa: f32,
        height: f32,
        time: f64,
    ) {
        self.record_xy(p.x, p.y, class, kappa, height, time);
    }

    #[inline]
    pub(crate) fn record_xy(
        &mut self,
        x: f64,
        y: f64,
        class: VegetationClass,
        kappa: f32,
        height: f32,
        time: f64,
    ) {
        if let Some((ix, iy, s)) = self.key(x, y) {
            self.slots[s] = Slot {
                ix,
                iy,
                class: class.index() as u8,
                kappa,
                height,
                seen_at: time,
            };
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
        let (ix, iy, s) = self.key(x, y)?;
        let slot = &self.slots[s];
        let fresh = time - slot.seen_at <= self.fade_s;
        if slot.class == EMPTY || slot.ix != ix || slot.iy != iy || !fresh {
            return None;
        }
        Some(Remembered {
            class: VegetationClass::from_index(slot.class as usize)?,
            kappa: slot.kappa,
            height: slot.height,
            seen_at: slot.seen_at,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aliasing_slots_are_told_apart() {
        let mut m = ClassMemory::new(1.0, 10, 100.0).unwrap();
        m.record(Point2::new(0.5, 0.5), VegetationClass::Bush, 1.0, 0.1, 0.0);
        // (10.5, 0.5) shares the slot of (0.5, 0.5) but is another cell.
        assert!(m.lookup(Point2::new(10.5, 0.5), 0.0).is_none());
        m.record(Point2::new(10.5, 0.5), VegetationClass::Tree, 1.0, 0.1, 1.0);
        assert!(m.lookup(Point2::new(0.5, 0.5), 1.0).is_none());
        assert_eq!(
            m.lookup(Point2::new(10.5, 0.5), 1.0).unwrap().class,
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
        assert_eq!(
            m.lookup(Point2::new(-3.9, -7.1), 2.0).unwrap().class,
            VegetationClass::SparseGrass
        );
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
        assert!(m.lookup(Point2::new(f64::NAN, 0.0), 0.0).is_none());
        assert!(m.lookup(Point2::new(0.0, 0.0), 0.0).is_none());
        assert!(ClassMemory::new(0.0, 10, 1.0).is_err());
        assert!(ClassMemory::new(0.1, 0, 1.0).is_err());
    }
}
