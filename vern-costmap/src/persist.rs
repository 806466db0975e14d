//! Obstacle memory for the lidar's blind zone.
//!
//! A spinning lidar on a legged robot's back looks down at most its lowest ring's angle
//! (15 degrees on a VLP-16 at 0.9 m), so a low obstacle close to the robot falls under every
//! ring: a 0.3 m bush is seen from about 2.2 m out and vanishes from the slices as the robot
//! walks up to it. Nav2's obstacle layer keeps its marks until a ray clears them; this
//! memory does the same in the only place it matters, the blind zone: a cell marked in a band
//! while it was within `record_radius` is remembered at its odom position, and drawn back
//! into that band while it lies within `blind_radius` of the lidar (where the scan cannot
//! see it, so cannot clear it) until it fades. Beyond `blind_radius` the live scan rules: a
//! remembered cell that the scan does not mark there is forgotten. Inside it, a cell the scan
//! meets again keeps what was marked below (a grass front that close is hit only above the
//! low band). Cells under the robot's body are never drawn (the body would already be
//! touching them).

use std::collections::HashMap;

use vern_core::{Body, Odom, Pose2};

use crate::error::{Result, positive};
use crate::slices::Slices;

/// How the blind zone's obstacles are remembered.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ObstacleMemoryConfig {
    /// Radius around the lidar inside which remembered marks are drawn back, m (default: `3.2`,
    /// where a 15-degree ring from 0.9 m meets a 5 cm obstacle).
    pub blind_radius: f64,
    /// Marks are recorded within this radius, m (default: `4.0`; at least `blind_radius`).
    pub record_radius: f64,
    /// A mark fades this long after it was last seen, s (default: `30`).
    pub fade_s: f64,
}

impl Default for ObstacleMemoryConfig {
    fn default() -> Self {
        Self {
            blind_radius: 3.2,
            record_radius: 4.0,
            fade_s: 30.0,
        }
    }
}

impl ObstacleMemoryConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`](crate::CostmapError::InvalidConfig) for a value that is
    /// NaN or not positive, or a `record_radius` below `blind_radius`.
    pub fn validate(&self) -> Result<()> {
        positive("blind_radius", self.blind_radius)?;
        positive("record_radius", self.record_radius)?;
        positive("fade_s", self.fade_s)?;
        if self.record_radius < self.blind_radius {
            return Err(crate::CostmapError::from(vern_core::ConfigViolation::new(
                "record_radius",
                self.record_radius,
                "must be at least blind_radius",
            )));
        }
        Ok(())
    }
}

/// One remembered cell: which bands were marked (bit 0 low, 1 mid, 2 high) and when.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Mark {
    bands: u8,
    seen: f64,
}

/// Counts of one [`ObstacleMemory::apply`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PersistStats {
    /// Cells remembered after the frame.
    pub remembered: usize,
    /// Cells drawn back into the slices this frame.
    pub drawn: usize,
    /// Remembered cells forgotten this frame (cleared by the scan, faded or left behind).
    pub forgotten: usize,
}

/// Remembers lidar marks in odom and draws them back into the blind zone.
///
/// # Examples
/// A bush seen 1.5 m ahead stays in `C_low` when the robot has walked up to it and the scan no
/// longer sees it:
/// ```
/// use vern_core::*;
/// use vern_costmap::*;
/// let geometry = GridGeometry::centered(200, 200, 0.05)?;
/// let mut slicer = LidarSlicer::new(SliceConfig::default(), geometry, &Body::spot())?;
/// let mut slices = Slices::new(geometry);
/// let mut memory = ObstacleMemory::new(ObstacleMemoryConfig::default(), 0.05, &Body::spot())?;
/// slicer.slice(&[[1.5, 0.0, 0.2]], &mut slices)?;
/// memory.apply(&mut slices, Pose2::default(), 0.0);
/// slicer.slice(&[], &mut slices)?; // 0.5 m further on: the bush is under every ring
/// memory.apply(&mut slices, Pose2::new(0.5, 0.0, 0.0), 0.5);
/// assert_eq!(slices.low.value_at(nalgebra::Point2::new(1.0, 0.0)), Some(&100.0));
/// # Ok::<(), vern_costmap::CostmapError>(())
/// ```
#[derive(Clone, Debug)]
pub struct ObstacleMemory {
    config: ObstacleMemoryConfig,
    /// The body's half length and half width: cells under it are never drawn back.
    body_half: (f64, f64),
    resolution: f64,
    marks: HashMap<(i64, i64), Mark>,
    scratch: Vec<(i64, i64)>,
}

impl ObstacleMemory {
    /// An empty memory keyed by odom cells of `resolution` m (the slices' resolution), for a
    /// robot of `body`: the cells under its footprint are never drawn back.
    ///
    /// # Errors
    /// As [`ObstacleMemoryConfig::validate`] and [`Body::validate`]; a `resolution` that is
    /// not finite and positive.
    pub fn new(config: ObstacleMemoryConfig, resolution: f64, body: &Body) -> Result<Self> {
        config.validate()?;
        body.validate()?;
        positive("resolution", resolution)?;
        Ok(Self {
            config,
            body_half: body.half_extents(),
            resolution,
            marks: HashMap::new(),
            scratch: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ObstacleMemoryConfig {
        &self.config
    }

    /// Cells remembered.
    pub fn len(&self) -> usize {
        self.marks.len()
    }

    /// `true` when nothing is remembered.
    pub fn is_empty(&self) -> bool {
        self.marks.is_empty()
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.marks.clear();
    }

    /// Records this frame's marks and draws remembered ones back into the blind zone of
    /// `slices` (egocentric, for a robot at `pose` in odom at `time`). A non-finite pose or
    /// time leaves both untouched.
    pub fn apply(&mut self, slices: &mut Slices, pose: Pose2<Odom>, time: f64) -> PersistStats {
        let mut stats = PersistStats::default();
        if !(pose.is_finite() && time.is_finite()) {
            stats.remembered = self.marks.len();
            return stats;
        }
        let g = *slices.geometry();
        let (w, h) = (g.width(), g.height());
        let (res, o) = (g.resolution(), g.origin());
        let (s, c) = pose.yaw.sin_cos();
        let inv = 1.0 / self.resolution;
        let cfg = self.config;
        let (rec2, blind2) = (cfg.record_radius.powi(2), cfg.blind_radius.powi(2));

        // Record: every marked cell within the record radius, at its odom cell.
        for i in 0..g.len() {
            let bands = u8::from(slices.low.data()[i] > 0.0)
                | (u8::from(slices.mid.data()[i] > 0.0) << 1)
                | (u8::from(slices.high.data()[i] > 0.0) << 2);
            if bands == 0 {
                continue;
            }
            let x = o.x + ((i % w) as f64 + 0.5) * res;
            let y = o.y + ((i / w) as f64 + 0.5) * res;
            let d2 = x * x + y * y;
            if d2 > rec2 {
                continue;
            }
            let (ox, oy) = (pose.x + c * x - s * y, pose.y + s * x + c * y);
            let key = ((ox * inv).floor() as i64, (oy * inv).floor() as i64);
            let m = self.marks.entry(key).or_insert(Mark {
                bands: 0,
                seen: time,
            });
            // Outside the blind zone a cell seen again holds what the scan shows now; inside
            // it the scan meets the cell only above the bands it cannot see (a grass front
            // hit at 0.6 m from close by), so what was marked below stays.
            if m.seen < time && d2 > blind2 {
                m.bands = 0;
            }
            m.bands |= bands;
            m.seen = time;
        }

        // Draw back inside the blind zone; forget what the scan clears, what faded, and what
        // was left behind.
        self.scratch.clear();
        for (&key, m) in &self.marks {
            let ox = (key.0 as f64 + 0.5) * self.resolution - pose.x;
            let oy = (key.1 as f64 + 0.5) * self.resolution - pose.y;
            let (x, y) = (c * ox + s * oy, -s * ox + c * oy);
            let d2 = x * x + y * y;
            if d2 > rec2 || time - m.seen > cfg.fade_s {
                self.scratch.push(key);
                continue;
            }
            if d2 > blind2 {
                if m.seen < time {
                    // Visible, and the scan no longer marks it.
                    self.scratch.push(key);
                }
                continue;
            }
            if x.abs() <= self.body_half.0 && y.abs() <= self.body_half.1 {
                continue;
            }
            let col = ((x - o.x) / res).floor();
            let row = ((y - o.y) / res).floor();
            if col < 0.0 || row < 0.0 || col >= w as f64 || row >= h as f64 {
                continue;
            }
            let i = row as usize * w + col as usize;
            // Only what this scan did not mark there is drawn back.
            let mut drawn = false;
            for (bit, band) in [
                (1, &mut slices.low),
                (2, &mut slices.mid),
                (4, &mut slices.high),
            ] {
                let v = &mut band.data_mut()[i];
                if m.bands & bit != 0 && *v <= 0.0 {
                    *v = 100.0;
                    drawn = true;
                }
            }
            stats.drawn += usize::from(drawn);
        }
        stats.forgotten = self.scratch.len();
        for k in &self.scratch {
            self.marks.remove(k);
        }
        stats.remembered = self.marks.len();
        stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slices::{LidarSlicer, SliceConfig};
    use vern_core::GridGeometry;

    fn setup() -> (LidarSlicer, Slices, ObstacleMemory) {
        let g = GridGeometry::centered(200, 200, 0.05).unwrap();
        (
            LidarSlicer::new(SliceConfig::default(), g, &Body::spot()).unwrap(),
            Slices::new(g),
            ObstacleMemory::new(ObstacleMemoryConfig::default(), 0.05, &Body::spot()).unwrap(),
        )
    }

    fn at(layer: &vern_core::Grid<f32>, x: f64, y: f64) -> f32 {
        *layer.value_at(nalgebra::Point2::new(x, y)).unwrap()
    }

    #[test]
    fn keeps_a_mark_in_the_blind_zone_and_clears_it_outside() {
        let (mut slicer, mut slices, mut mem) = setup();
        slicer.slice(&[[2.8, 0.3, 0.2]], &mut slices).unwrap();
        mem.apply(&mut slices, Pose2::default(), 0.0);
        // Turned by 90 degrees on the spot, the scan empty: the mark is now on the right.
        slicer.slice(&[], &mut slices).unwrap();
        let st = mem.apply(
            &mut slices,
            Pose2::new(0.0, 0.0, core::f64::consts::FRAC_PI_2),
            0.1,
        );
        assert_eq!(st.drawn, 1);
        assert_eq!(at(&slices.low, 0.3, -2.8), 100.0);
        // Backed off to 3.8 m: visible again, and the scan shows nothing there: forgotten.
        slicer.slice(&[], &mut slices).unwrap();
        let st = mem.apply(&mut slices, Pose2::new(-1.0, 0.0, 0.0), 0.2);
        assert_eq!((st.forgotten, st.remembered), (1, 0));
        assert_eq!(at(&slices.low, 3.8, 0.3), 0.0);
    }

    #[test]
    fn a_cell_seen_again_in_the_blind_zone_keeps_its_lower_marks() {
        let (mut slicer, mut slices, mut mem) = setup();
        // A grass front 2.0 m ahead: low and mid from afar.
        slicer
            .slice(&[[2.0, 0.0, 0.2], [2.0, 0.0, 0.7]], &mut slices)
            .unwrap();
        mem.apply(&mut slices, Pose2::default(), 0.0);
        // 0.8 m on, the lowest ring meets it only at 0.7 m: the low mark stays.
        slicer.slice(&[[1.2, 0.0, 0.7]], &mut slices).unwrap();
        let st = mem.apply(&mut slices, Pose2::new(0.8, 0.0, 0.0), 0.1);
        assert_eq!(st.drawn, 1);
        assert_eq!(at(&slices.low, 1.2, 0.0), 100.0);
        assert!(at(&slices.mid, 1.2, 0.0) > 0.0);
        // Seen again from outside the blind zone with nothing below: the scan rules.
        slicer.slice(&[[3.7, 0.0, 0.7]], &mut slices).unwrap();
        mem.apply(&mut slices, Pose2::new(-1.7, 0.0, 0.0), 0.2);
        slicer.slice(&[], &mut slices).unwrap();
        mem.apply(&mut slices, Pose2::new(-1.0, 0.0, 0.0), 0.3);
        assert_eq!(at(&slices.low, 3.0, 0.0), 0.0);
        assert!(at(&slices.mid, 3.0, 0.0) > 0.0);
    }

    #[test]
    fn marks_fade_and_never_land_under_the_body() {
        let (mut slicer, mut slices, mut mem) = setup();
        slicer.slice(&[[1.0, 0.0, 0.2]], &mut slices).unwrap();
        mem.apply(&mut slices, Pose2::default(), 0.0);
        // Walked 1 m on: the mark is under the body, not drawn.
        slicer.slice(&[], &mut slices).unwrap();
        let st = mem.apply(&mut slices, Pose2::new(1.0, 0.0, 0.0), 1.0);
        assert_eq!(st.drawn, 0);
        assert_eq!(st.remembered, 1);
        // Long after: faded.
        slicer.slice(&[], &mut slices).unwrap();
        let st = mem.apply(&mut slices, Pose2::new(0.0, 0.0, 0.0), 100.0);
        assert_eq!((st.drawn, st.remembered), (0, 0));
    }

    #[test]
    fn bad_config_and_pose_are_refused() {
        let bad = ObstacleMemoryConfig {
            record_radius: 1.0,
            ..ObstacleMemoryConfig::default()
        };
        assert!(ObstacleMemory::new(bad, 0.05, &Body::spot()).is_err());
        assert!(
            ObstacleMemory::new(ObstacleMemoryConfig::default(), f64::NAN, &Body::spot()).is_err()
        );
        let (_, mut slices, mut mem) = setup();
        let st = mem.apply(&mut slices, Pose2::new(f64::NAN, 0.0, 0.0), 0.0);
        assert_eq!(st, PersistStats::default());
    }
}
