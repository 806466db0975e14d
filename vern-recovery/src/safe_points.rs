//! Safe points and unsafe spots in odom (VERN, Sec. V-D): while no adverse phenomenon holds,
//! the robot stores its position every `safe_spacing` metres; when one holds, its position
//! becomes an unsafe spot, drawn into `C_VA` as `INFINITY` (`unsafe^C = T^C_O unsafe^O`). Both
//! lists are bounded (the oldest entries go first); unsafe spots closer than `merge_radius` to
//! an existing one are merged into it, and safe points inside an unsafe spot are dropped.

use std::collections::VecDeque;

use vern_core::{Grid, Odom, Point2, Pose2, UnsafeSpot};

use crate::error::{RecoveryError, Result, positive};

/// Spacing, bounds and radii of the two memories.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct MemoryConfig {
    /// Distance between stored safe points, m (default: `0.5`).
    pub safe_spacing: f64,
    /// Most safe points kept, `1..=`[`MemoryConfig::MAX_CAPACITY`] (default: `1000`).
    pub safe_capacity: usize,
    /// Most unsafe spots kept, `1..=`[`MemoryConfig::MAX_CAPACITY`] (default: `64`).
    pub unsafe_capacity: usize,
    /// Radius of the lethal disc drawn for an unsafe spot, m (default: `0.3`: a disc of 0.6 m
    /// would close the 1.3 m gaps between trunks in a band of grass).
    pub unsafe_radius: f64,
    /// A new unsafe spot this close to an existing one is merged into it, m (default: `0.4`).
    pub merge_radius: f64,
}

impl Default for MemoryConfig {
    fn default() -> Self {
        Self {
            safe_spacing: 0.5,
            safe_capacity: 1000,
            unsafe_capacity: 64,
            unsafe_radius: 0.3,
            merge_radius: 0.4,
        }
    }
}

impl MemoryConfig {
    /// The largest capacity: 2^20 points (both memories are allocated up front, and every
    /// cycle searches the unsafe spots).
    pub const MAX_CAPACITY: usize = 1 << 20;

    /// Checks every field.
    ///
    /// # Errors
    /// [`RecoveryError::InvalidConfig`] naming the first field that is NaN, not positive, or a
    /// capacity of 0 or above [`MemoryConfig::MAX_CAPACITY`].
    pub fn validate(&self) -> Result<()> {
        positive("safe_spacing", self.safe_spacing)?;
        positive("unsafe_radius", self.unsafe_radius)?;
        positive("merge_radius", self.merge_radius)?;
        for (field, n) in [
            ("safe_capacity", self.safe_capacity),
            ("unsafe_capacity", self.unsafe_capacity),
        ] {
            if n == 0 {
                return Err(RecoveryError::from(vern_core::ConfigViolation::new(
                    field,
                    0.0,
                    "must be at least 1",
                )));
            }
            if n > Self::MAX_CAPACITY {
                return Err(RecoveryError::from(vern_core::ConfigViolation::new(
                    field,
                    n as f64,
                    "must be at most 2^20",
                )));
            }
        }
        Ok(())
    }
}

/// The bounded memories of safe points and unsafe spots, in odom.
#[derive(Clone, Debug)]
pub struct SafeMemory {
    cfg: MemoryConfig,
    safe: VecDeque<Point2<Odom>>,
    unsafe_spots: Vec<UnsafeSpot>,
}

impl SafeMemory {
    /// Empty memories with `cfg`.
    ///
    /// # Errors
    /// As [`MemoryConfig::validate`].
    ///
    /// # Examples
    /// ```
    /// use vern_core::{Point2, Pose2};
    /// let mut m = vern_recovery::SafeMemory::new(Default::default())?;
    /// for k in 0..10 {
    ///     m.observe_safe(Pose2::new(k as f64 * 0.2, 0.0, 0.0)); // every 0.5 m kept
    /// }
    /// assert_eq!(m.safe_points().count(), 4); // x = 0, 0.6, 1.2, 1.8
    /// m.mark_unsafe(Point2::new(2.0, 0.0));
    /// assert_eq!(m.safe_points().count(), 3); // the one at 1.8, inside the spot, is gone
    /// # Ok::<(), vern_recovery::RecoveryError>(())
    /// ```
    pub fn new(cfg: MemoryConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Self::from_valid(cfg))
    }

    /// Empty memories with a configuration known to be valid.
    pub(crate) fn from_valid(cfg: MemoryConfig) -> Self {
        Self {
            safe: VecDeque::with_capacity(cfg.safe_capacity),
            unsafe_spots: Vec::with_capacity(cfg.unsafe_capacity),
            cfg,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &MemoryConfig {
        &self.cfg
    }

    /// Stores `pose` as a safe point if it lies `safe_spacing` from the last one and outside
    /// every unsafe spot; returns whether it did. Non-finite poses are ignored.
    pub fn observe_safe(&mut self, pose: Pose2<Odom>) -> bool {
        let p = pose.position();
        if !p.is_finite() {
            return false;
        }
        if self
            .safe
            .back()
            .is_some_and(|last| last.distance(p) < self.cfg.safe_spacing)
        {
            return false;
        }
        if self.in_unsafe(p) {
            return false;
        }
        if self.safe.len() == self.cfg.safe_capacity {
            self.safe.pop_front();
        }
        self.safe.push_back(p);
        true
    }

    /// Records an unsafe spot at `p` (merged into an existing one within `merge_radius`), and
    /// drops the safe points inside it. Non-finite points are ignored.
    pub fn mark_unsafe(&mut self, p: Point2<Odom>) {
        if !p.is_finite() {
            return;
        }
        let r = self.cfg.unsafe_radius;
        if !self
            .unsafe_spots
            .iter()
            .any(|u| u.at.distance(p) < self.cfg.merge_radius)
        {
            // At most MAX_CAPACITY spots: shifting them down is cheaper than any deque.
            if self.unsafe_spots.len() == self.cfg.unsafe_capacity {
                self.unsafe_spots.remove(0);
            }
            self.unsafe_spots.push(UnsafeSpot { at: p, radius: r });
        }
        self.safe.retain(|s| s.distance(p) > r);
    }

    /// `true` when `p` lies inside an unsafe spot.
    pub fn in_unsafe(&self, p: Point2<Odom>) -> bool {
        self.unsafe_spots
            .iter()
            .any(|u| u.at.distance(p) <= u.radius)
    }

    /// The safe points, oldest first.
    pub fn safe_points(
        &self,
    ) -> impl DoubleEndedIterator<Item = Point2<Odom>> + ExactSizeIterator + '_ {
        self.safe.iter().copied()
    }

    /// Safe point `i` (0 the oldest), `None` past the end.
    pub fn safe_point(&self, i: usize) -> Option<Point2<Odom>> {
        self.safe.get(i).copied()
    }

    /// The unsafe spots, oldest first, each of [`MemoryConfig::unsafe_radius`].
    pub fn unsafe_spots(&self) -> &[UnsafeSpot] {
        &self.unsafe_spots
    }

    /// Draws the unsafe spots as `INFINITY` into the egocentric cost map of a robot at `pose`
    /// (`unsafe^C = T^C_O unsafe^O`); returns the cells set.
    ///
    /// # Examples
    /// ```
    /// use vern_core::{Grid, GridGeometry, Point2, Pose2};
    /// let mut m = vern_recovery::SafeMemory::new(Default::default())?;
    /// m.mark_unsafe(Point2::new(5.0, 2.0));
    /// let mut c_va = Grid::new(GridGeometry::centered(100, 100, 0.05).unwrap(), 0.0f32);
    /// m.draw_unsafe(&mut c_va, Pose2::new(5.0, 0.0, std::f64::consts::FRAC_PI_2));
    /// // 2 m straight ahead of the robot.
    /// assert_eq!(c_va.value_at(nalgebra::Point2::new(2.0, 0.0)), Some(&f32::INFINITY));
    /// # Ok::<(), vern_recovery::RecoveryError>(())
    /// ```
    pub fn draw_unsafe(&self, costmap: &mut Grid<f32>, pose: Pose2<Odom>) -> usize {
        if !pose.is_finite() {
            return 0;
        }
        let to_c = pose.frame_to_costmap();
        let r = self.cfg.unsafe_radius.max(0.5 * costmap.resolution());
        let mut n = 0;
        for u in &self.unsafe_spots {
            n += costmap.for_each_in_disc(to_c.apply(u.at).coords(), r, |_, v| *v = f32::INFINITY);
        }
        n
    }

    /// Forgets both memories.
    pub fn clear(&mut self) {
        self.safe.clear();
        self.unsafe_spots.clear();
    }
}
