//! The solid layer: the three lidar detectors of solids in grass and their memories.

use vern_core::{ConfigViolation, GridGeometry, Odom, Point2, Pose2};

use crate::continuous::{ContinuousConfig, ContinuousSurfaces};
use crate::error::Result;
use crate::permeability::{Permeability, PermeabilityConfig};
use crate::slices::SelfFilter;
use crate::vegetation::UnsafeSpot;
use crate::vertical::{SolidMemory, VerticalConfig, VerticalSurfaces};

/// How the solid layer finds and keeps solids.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct SolidLayerConfig {
    /// Vertical surfaces above the grass (trunks and people standing in it), found in an
    /// organised cloud of `rings` rings; `None` turns them off (default:
    /// [`VerticalConfig::default`]).
    pub vertical: Option<VerticalConfig>,
    /// Continuous surfaces low down (a bush in a tile of grass, a trunk or person the
    /// classifier took for grass), found along the rings of an organised cloud of `rings`
    /// rings; `None` turns them off. The cloud must be levelled (default:
    /// [`ContinuousConfig::default`]).
    pub continuous: Option<ContinuousConfig>,
    /// Impermeable cells (a person or trunk seen through the last of a grass patch, whose
    /// returns come in broken runs), found by tracing every return's ray through a window in
    /// odom; `None` turns them off. The cloud must be levelled (default: `None`: the
    /// detector tells grass from a solid only where grass returns vary from scan to scan, and
    /// grass that stands still fills some cells with the same blades scan after scan; see
    /// [`Permeability`](crate::Permeability)).
    pub permeability: Option<PermeabilityConfig>,
    /// Rings of the organised cloud (ring-major), for `vertical` and `continuous`; a cloud
    /// handed in with another ring count, or none, is not read by them, and only
    /// `permeability` reads it (default: `16`, a VLP-16).
    pub rings: usize,
    /// Radius of the lethal disc drawn at each remembered vertical surface, m (default: `0.1`:
    /// a surface is found on a trunk's face, whose centre lies a trunk radius behind it).
    pub trunk_radius: f64,
    /// Radius of the lethal disc drawn at each remembered continuous surface or impermeable
    /// cell, m (default: `0`, the cell itself: it lies on the obstacle, whose `C_low` cells it
    /// only keeps from being cleared).
    pub surface_radius: f64,
    /// A remembered solid not seen again fades after this long, s (default: `60`: longer than
    /// an entrapment and its return, so a solid passed once is still lethal when the robot
    /// comes back past it).
    pub fade: f64,
    /// Remembered solids within this many half extents of the grid from the robot are drawn
    /// (default: `1.5`: the grid's corners lie at `sqrt(2)` half extents, so every cell of the
    /// map gets the solids that fall on it).
    pub reach: f64,
    /// Most cells each of the two memories keeps (default: `65536`, a 12.8 m square of 5 cm
    /// cells all solid; beyond it the cells farthest from the robot go first).
    pub capacity: usize,
}

impl Default for SolidLayerConfig {
    fn default() -> Self {
        Self {
            vertical: Some(VerticalConfig::default()),
            continuous: Some(ContinuousConfig::default()),
            permeability: None,
            rings: 16,
            trunk_radius: 0.1,
            surface_radius: 0.0,
            fade: 60.0,
            reach: 1.5,
            capacity: 1 << 16,
        }
    }
}

impl SolidLayerConfig {
    /// Checks the layer's own fields (each detector checks its config when it is built).
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`](crate::CostmapError::InvalidConfig) for a radius that
    /// is negative or not finite, a `fade` or `reach` that is not finite and positive, or a
    /// `capacity` outside `1..=`[`SolidMemory::MAX_CAPACITY`].
    pub fn validate(&self) -> Result<()> {
        vern_core::require_non_negative("trunk_radius", self.trunk_radius)?;
        vern_core::require_non_negative("surface_radius", self.surface_radius)?;
        vern_core::require_positive("fade", self.fade)?;
        vern_core::require_positive("reach", self.reach)?;
        if !(1..=SolidMemory::MAX_CAPACITY).contains(&self.capacity) {
            return Err(ConfigViolation::new(
                "capacity",
                self.capacity as f64,
                "must lie in 1..=2^20",
            )
            .into());
        }
        Ok(())
    }
}

/// The solid layer: bushes, trunks and people that the tiles' grass would clear, found by three
/// detectors, remembered in odom and handed to [`VegetationCostmap::update`] as lethal spots.
///
/// A tile's class speaks for its whole footprint (the VERN paper's `C_VA(Q^C_i)`), so a trunk,
/// bush or person inside a tile of grass has its `C_low` cells cleared with the grass. Three
/// kinds of evidence from the lidar alone keep them:
/// - [`VerticalSurfaces`]: returns stacked over several rings at one range, above the grass;
/// - [`ContinuousSurfaces`]: runs of neighbouring returns at nearly one range along a ring,
///   wider than a grass tuft;
/// - [`Permeability`] (off by default): cells that end every ray reaching them.
///
/// [`SolidLayer`] runs the detectors that are on, scan by scan, remembers what they found in
/// two [`SolidMemory`]s (trunks above the grass apart from the surfaces low down, each drawn
/// with its own radius) and writes the remembered solids near the robot as [`UnsafeSpot`]s.
///
/// [`VegetationCostmap::update`]: crate::VegetationCostmap::update
///
/// # Examples
/// A trunk 2 m ahead, standing in what the tiles would call grass: every ray that reaches
/// x = 2 m ends there, scan after scan, and the layer, with its ray tracing turned on, draws it
/// lethal.
/// ```
/// use vern_core::*;
/// use vern_costmap::{LidarMount, PermeabilityConfig, SelfFilter, SolidLayer, SolidLayerConfig};
///
/// let grid = GridGeometry::centered(200, 200, 0.05)?;
/// let config = SolidLayerConfig {
///     permeability: Some(PermeabilityConfig::default()),
///     ..SolidLayerConfig::default()
/// };
/// let filter = SelfFilter::new(&Body::spot(), &LidarMount::default());
/// let mut solids = SolidLayer::new(config, grid, filter)?;
/// let cloud: Vec<[f32; 3]> = (0..40)
///     .flat_map(|k| [[2.02, -0.2 + 0.01 * k as f32, 0.3], [2.02, -0.2 + 0.01 * k as f32, 0.8]])
///     .collect();
/// for k in 0..10 {
///     solids.update(&cloud, None, Pose2::default(), k as f64 * 0.1)?;
/// }
/// assert!(!solids.spots().is_empty());
/// assert!(solids.spots().iter().all(|s| (s.at.x - 2.0).abs() < 0.1));
/// # Ok::<(), vern_costmap::CostmapError>(())
/// ```
#[derive(Clone, Debug)]
pub struct SolidLayer {
    config: SolidLayerConfig,
    vertical: Option<VerticalSurfaces>,
    continuous: Option<ContinuousSurfaces>,
    permeability: Option<Permeability>,
    /// What `vertical` found, in odom.
    trunks: SolidMemory,
    /// What `continuous` and `permeability` found, in odom.
    surfaces: SolidMemory,
    /// Radius around the robot within which remembered solids are drawn, m.
    reach_m: f64,
    /// One detector's finds this scan, robot frame.
    detected: Vec<[f32; 2]>,
    /// One memory's solids near the robot, odom.
    recalled: Vec<Point2<Odom>>,
    /// Every remembered solid near the robot, as lethal spots: the vertical surfaces first.
    spots: Vec<UnsafeSpot>,
    /// How many of `spots` are vertical surfaces.
    vertical_spots: usize,
}

impl SolidLayer {
    /// A layer for cost maps of `grid` (its resolution is the memories' cell size, its extent
    /// sets how far from the robot remembered solids are drawn), on a robot whose own points
    /// `filter` drops (the permeability detector's rays start at its sensor).
    ///
    /// # Errors
    /// As [`SolidLayerConfig::validate`], and each detector's config check.
    pub fn new(config: SolidLayerConfig, grid: GridGeometry, filter: SelfFilter) -> Result<Self> {
        config.validate()?;
        if config.rings == 0 {
            return Err(ConfigViolation::new("rings", 0.0, "must be at least 1").into());
        }
        let half_extent = 0.5 * (grid.width().max(grid.height()) as f64) * grid.resolution();
        Ok(Self {
            vertical: config.vertical.map(VerticalSurfaces::new).transpose()?,
            continuous: config.continuous.map(ContinuousSurfaces::new).transpose()?,
            permeability: config
                .permeability
                .map(|c| Permeability::new(c, filter))
                .transpose()?,
            trunks: SolidMemory::new(grid.resolution(), config.fade, config.capacity)?,
            surfaces: SolidMemory::new(grid.resolution(), config.fade, config.capacity)?,
            reach_m: half_extent * config.reach,
            detected: Vec::new(),
            recalled: Vec::new(),
            spots: Vec::new(),
            vertical_spots: 0,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SolidLayerConfig {
        &self.config
    }

    /// Runs the detectors on one scan (robot-frame points of a robot at `pose` in odom, at
    /// `time`), remembers what they found and rewrites [`SolidLayer::spots`]. `rings` is the
    /// cloud's ring count when it is organised (ring-major rows of equal length), `None`
    /// when it is not: the ring detectors read only a cloud of [`SolidLayerConfig::rings`]
    /// rings, never one whose rings are guessed from its length.
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`](crate::CostmapError::InvalidConfig) for a non-finite
    /// pose.
    pub fn update(
        &mut self,
        cloud: &[[f32; 3]],
        rings: Option<usize>,
        pose: Pose2<Odom>,
        time: f64,
    ) -> Result<()> {
        if !pose.is_finite() {
            return Err(crate::CostmapError::from(vern_core::ConfigViolation::new(
                "pose",
                f64::NAN,
                "must be finite",
            )));
        }
        // Only a cloud organised in the configured rings has columns to read.
        let organised =
            rings == Some(self.config.rings) && cloud.len().is_multiple_of(self.config.rings);
        let rings = self.config.rings;
        if organised {
            if let Some(detector) = &mut self.vertical {
                detector.detect(cloud, rings, &mut self.detected)?;
                self.trunks.record(&self.detected, pose, time);
            }
            if let Some(detector) = &mut self.continuous {
                detector.detect(cloud, rings, &mut self.detected)?;
                self.surfaces.record(&self.detected, pose, time);
            }
        } else {
            // Nothing to read this scan, but what the ring detectors found still fades.
            self.trunks.record(&[], pose, time);
            self.surfaces.record(&[], pose, time);
        }
        if let Some(detector) = &mut self.permeability {
            detector.update(cloud, pose, &mut self.detected)?;
            self.surfaces.record(&self.detected, pose, time);
        }
        self.spots.clear();
        for (k, (memory, radius)) in [
            (&self.trunks, self.config.trunk_radius),
            (&self.surfaces, self.config.surface_radius),
        ]
        .into_iter()
        .enumerate()
        {
            memory.near_into(pose, self.reach_m, &mut self.recalled);
            self.spots
                .extend(self.recalled.iter().map(|&at| UnsafeSpot { at, radius }));
            if k == 0 {
                self.vertical_spots = self.spots.len();
            }
        }
        Ok(())
    }

    /// The remembered solids near the robot after the last update, as lethal spots in odom
    /// (pass them to [`FrameInput::unsafe_spots`](crate::FrameInput::unsafe_spots)).
    pub fn spots(&self) -> &[UnsafeSpot] {
        &self.spots
    }

    /// The vertical surfaces among [`SolidLayer::spots`].
    pub fn vertical_spots(&self) -> &[UnsafeSpot] {
        self.spots
            .split_at(self.vertical_spots.min(self.spots.len()))
            .0
    }

    /// The continuous surfaces and impermeable cells among [`SolidLayer::spots`].
    pub fn surface_spots(&self) -> &[UnsafeSpot] {
        self.spots
            .split_at(self.vertical_spots.min(self.spots.len()))
            .1
    }

    /// Remembered cells: vertical surfaces, then continuous surfaces and impermeable cells.
    pub fn remembered(&self) -> (usize, usize) {
        (self.trunks.len(), self.surfaces.len())
    }

    /// Forgets every remembered solid and the permeability evidence, for a new run.
    pub fn reset(&mut self) {
        self.trunks.clear();
        self.surfaces.clear();
        if let Some(p) = &mut self.permeability {
            p.reset();
        }
        self.spots.clear();
        self.vertical_spots = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spot() -> SelfFilter {
        SelfFilter::new(&vern_core::Body::spot(), &crate::LidarMount::default())
    }

    fn grid() -> GridGeometry {
        GridGeometry::centered(200, 200, 0.05).unwrap()
    }

    /// An organised 16 x 1800 scan of a wall 2 m ahead, 40 azimuths wide on one ring.
    fn organised_wall() -> Vec<[f32; 3]> {
        let mut cloud = vec![[f32::NAN; 3]; 16 * 1800];
        for a in 0..40 {
            let t = (a as f32 - 20.0) * 0.2f32.to_radians();
            cloud[5 * 1800 + (a + 1780) % 1800] = [2.0 * t.cos(), 2.0 * t.sin(), 0.3];
        }
        cloud
    }

    /// A wall 2 m ahead, 40 columns of two rings.
    fn wall() -> Vec<[f32; 3]> {
        (0..40)
            .flat_map(|k| {
                let y = -0.2 + 0.01 * k as f32;
                [[2.02, y, 0.3], [2.02, y, 0.8]]
            })
            .collect()
    }

    #[test]
    fn remembered_solids_stay_in_odom_and_fade_or_reset() {
        // The continuous surfaces alone: the permeability keeps its own evidence, and would
        // find the wall again from it on every scan.
        let continuous = SolidLayerConfig {
            permeability: None,
            ..SolidLayerConfig::default()
        };
        let mut layer = SolidLayer::new(continuous, grid(), spot()).unwrap();
        for k in 0..10 {
            layer
                .update(
                    &organised_wall(),
                    Some(16),
                    Pose2::default(),
                    k as f64 * 0.1,
                )
                .unwrap();
        }
        let n = layer.spots().len();
        assert!(n > 0);
        // An empty scan 1 m on: the solids are still where they were in odom.
        let pose = Pose2::new(1.0, 0.0, 0.0);
        layer.update(&[], None, pose, 2.0).unwrap();
        assert_eq!(layer.spots().len(), n);
        assert!(layer.spots().iter().all(|s| (s.at.x - 2.0).abs() < 0.1));
        // Past the fade they are gone; a reset forgets at once.
        layer.update(&[], None, pose, 62.0).unwrap();
        assert!(layer.spots().is_empty());
        for k in 0..10 {
            layer
                .update(
                    &organised_wall(),
                    Some(16),
                    Pose2::default(),
                    70.0 + k as f64 * 0.1,
                )
                .unwrap();
        }
        assert!(!layer.spots().is_empty());
        layer.reset();
        assert!(layer.spots().is_empty());
        assert_eq!(layer.remembered(), (0, 0));
    }

    #[test]
    fn an_unorganised_cloud_is_read_by_the_permeability_alone() {
        // 81 points: no number of 16 rings. With permeability off (the default), nothing is
        // found.
        let mut cloud = wall();
        cloud.push([2.02, 0.2, 0.3]);
        let off = SolidLayerConfig {
            permeability: None,
            ..SolidLayerConfig::default()
        };
        let mut layer = SolidLayer::new(off, grid(), spot()).unwrap();
        for k in 0..10 {
            layer
                .update(&cloud, None, Pose2::default(), k as f64 * 0.1)
                .unwrap();
        }
        assert!(layer.spots().is_empty());
        let on = SolidLayerConfig {
            permeability: Some(PermeabilityConfig::default()),
            ..SolidLayerConfig::default()
        };
        let mut layer = SolidLayer::new(on, grid(), spot()).unwrap();
        for k in 0..10 {
            layer
                .update(&cloud, None, Pose2::default(), k as f64 * 0.1)
                .unwrap();
        }
        assert!(!layer.spots().is_empty());
    }

    #[test]
    fn a_cloud_whose_length_the_rings_divide_is_not_read_as_rings_unless_it_has_them() {
        // The organised wall's 16 x 1800 points, handed in unorganised (a filtered cloud of
        // that length, one frame in sixteen) or as 8 rings: the ring detectors must not read
        // it. As 16 rings, the control, they find the wall.
        let off = SolidLayerConfig {
            permeability: None,
            ..SolidLayerConfig::default()
        };
        for (rings, found) in [(None, false), (Some(8), false), (Some(16), true)] {
            let mut layer = SolidLayer::new(off, grid(), spot()).unwrap();
            for k in 0..10 {
                layer
                    .update(&organised_wall(), rings, Pose2::default(), k as f64 * 0.1)
                    .unwrap();
            }
            assert_eq!(!layer.spots().is_empty(), found, "rings {rings:?}");
        }
    }

    #[test]
    fn bad_config_and_pose_are_refused() {
        for bad in [
            SolidLayerConfig {
                rings: 0,
                ..SolidLayerConfig::default()
            },
            SolidLayerConfig {
                fade: f64::NAN,
                ..SolidLayerConfig::default()
            },
            SolidLayerConfig {
                trunk_radius: -0.1,
                ..SolidLayerConfig::default()
            },
            SolidLayerConfig {
                reach: 0.0,
                ..SolidLayerConfig::default()
            },
        ] {
            assert!(SolidLayer::new(bad, grid(), spot()).is_err(), "{bad:?}");
        }
        let mut layer = SolidLayer::new(SolidLayerConfig::default(), grid(), spot()).unwrap();
        let nan = Pose2::new(f64::NAN, 0.0, 0.0);
        assert!(layer.update(&wall(), None, nan, 0.0).is_err());
    }
}
