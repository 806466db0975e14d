//! The cost-map stack: every layer of the cost map in one order, updated once a cycle.

use vern_core::{
    Body, DistanceField, Grid, GridGeometry, Odom, Pose2, SpeedLimit, TileClassification, Twist2,
};
use vern_core::{Point2, TileRegion, UnsafeSpot};

use crate::error::Result;
use crate::footprint::TileFootprints;
use crate::occlusion::{HiddenGround, OcclusionConfig};
use crate::persist::{ObstacleMemory, ObstacleMemoryConfig};
use crate::slices::{LidarSlicer, SliceConfig, SliceStats, Slices};
use crate::solids::{SolidLayer, SolidLayerConfig};
use crate::vegetation::{FrameInput, VegetationConfig, VegetationCostmap, draw_unsafe_spots};

/// Which cost map the planner plans over.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum PlanOn {
    /// The vegetation-aware `C_VA` (VERN).
    #[default]
    Vegetation,
    /// The lowest lidar slice `C_low`, every return an obstacle: the paper's DWA baseline
    /// (solids and unsafe spots are still drawn into it).
    LidarLow,
}

/// How a bump becomes a solid in the cost map.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct BumpConfig {
    /// Radius of the lethal disc drawn just beyond the body's edge where it touched, m
    /// (default: `0.2`: the size of a small bush; the disc starts at the body's edge, so the
    /// robot can still step back from it).
    pub radius: f64,
    /// A remembered bump fades after this long, s (default: `60`, as the solid layer's).
    pub fade: f64,
    /// Most bumps remembered; the oldest go first (default: `64`).
    pub capacity: usize,
}

impl Default for BumpConfig {
    fn default() -> Self {
        Self {
            radius: 0.2,
            fade: 60.0,
            capacity: 64,
        }
    }
}

impl BumpConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`ConfigViolation`](vern_core::ConfigViolation) for a radius that is negative or not
    /// finite, a fade that is not finite and positive, or no capacity.
    pub fn validate(&self) -> core::result::Result<(), vern_core::ConfigViolation> {
        vern_core::require_non_negative("bumps.radius", self.radius)?;
        vern_core::require_positive("bumps.fade", self.fade)?;
        if self.capacity == 0 {
            return Err(vern_core::ConfigViolation::new(
                "bumps.capacity",
                0.0,
                "must be at least 1",
            ));
        }
        Ok(())
    }
}

/// Every layer's configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct StackConfig {
    /// The robot's body, which every layer is told of.
    pub body: Body,
    /// The egocentric grid of every layer.
    pub grid: GridGeometry,
    /// The lidar slices.
    pub slices: SliceConfig,
    /// The blind zone's memory; `None` forgets what the lidar no longer sees.
    pub blind_zone: Option<ObstacleMemoryConfig>,
    /// The solid layer.
    pub solids: SolidLayerConfig,
    /// `C_VA`.
    pub vegetation: VegetationConfig,
    /// Hidden ground; `None` leaves it out.
    pub occlusion: Option<OcclusionConfig>,
    /// Bumps as solids; `None` forgets them.
    pub bumps: Option<BumpConfig>,
    /// Which map the planner gets.
    pub plan_on: PlanOn,
    /// The deceleration the robot brakes at, m/s^2 (the hidden ground's speed limit).
    pub brake_accel: f64,
    /// The fastest any point of the body moves, m/s (the planner's top speed and turn rate):
    /// the hidden ground caps nothing faster.
    pub top_speed: f64,
}

/// What one cycle's update needs beyond the sliced cloud.
#[derive(Clone, Copy, Debug)]
pub struct StackInput<'a> {
    /// The cloud of [`CostmapStack::sense`] (the solid layer reads it too).
    pub cloud: &'a [[f32; 3]],
    /// How many rings the cloud is organised in, if it is (the solid layer's ring detectors
    /// read only such a cloud).
    pub rings: Option<usize>,
    /// The robot's pose in odom.
    pub pose: Pose2<Odom>,
    /// Time, s.
    pub time: f64,
    /// Fresh tile classifications, only on the cycle they were computed ([`FrameInput::tiles`]).
    pub tiles: Option<&'a [TileClassification]>,
    /// `Some(direction)` on a cycle the robot bumped into something while commanded
    /// `direction` (robot frame): a solid is remembered just beyond the body's edge that way.
    pub bump: Option<Twist2>,
    /// Spots to keep out of (a recovery's), drawn last. A spot the body still overlaps is
    /// left out: drawn, it would make every motion lethal.
    pub keep_out: &'a [UnsafeSpot],
}

/// The cost-map layers of one robot, in one documented order, updated once a cycle, as Nav2's
/// layered cost map holds its plugins.
///
/// Per cycle, [`CostmapStack::sense`] slices the cloud and [`CostmapStack::update`] builds the
/// planner's map. The layers, in order, and how each combines with what lies below it:
///
/// | # | layer | writes | rule |
/// |---|---|---|---|
/// | 1 | lidar slices ([`LidarSlicer`]) | `C_low`, `C_mid`, `C_high` | overwrite (the frame's returns) |
/// | 2 | blind zone ([`ObstacleMemory`], optional) | the slices | max: a remembered return stays where the lidar cannot see |
/// | 3 | solids ([`SolidLayer`]) and bumps (optional) | spots in odom | collected, drawn in 4 |
/// | 4 | `C_VA` ([`VegetationCostmap`]): `C_low` cleared by the tiles' classes | `C_VA` | overwrite; the spots of 3 overwrite with `INFINITY` |
/// | 5 | hidden ground ([`HiddenGround`], optional) | `C_VA` | raise a cleared cell, at most to the pliable maximum; lower a doubted one to below lethal |
/// | 6 | keep-out spots (the recovery's) | `C_VA` | overwrite with `INFINITY`; the map below kept for the recovery |
///
/// With [`PlanOn::LidarLow`] (the paper's DWA baseline) the planner's map is `C_low` with the
/// spots of 3 and 6 drawn `INFINITY`, and the tiles take no part in it.
///
/// Last, `update` builds the [`DistanceField`] of the planner's map at the lethal threshold of
/// `C_VA`'s weights, once: the planner, the guide path and the recovery all read that one
/// ([`CostmapStack::distance`]), so they agree on which cells lie within a clearance of a
/// lethal one.
///
/// # Examples
/// A post 2 m ahead in the cloud, and a recovery's keep-out spot 1.5 m to the left: both are
/// lethal in the planner's map, and the map below the keep-out spot is kept apart.
/// ```
/// use vern_core::*;
/// use vern_costmap::*;
///
/// let config = StackConfig {
///     body: Body::spot(),
///     grid: GridGeometry::default(),
///     slices: SliceConfig::default(),
///     blind_zone: Some(ObstacleMemoryConfig::default()),
///     solids: SolidLayerConfig::default(),
///     vegetation: VegetationConfig::default(),
///     occlusion: Some(OcclusionConfig::default()),
///     bumps: Some(BumpConfig::default()),
///     plan_on: PlanOn::Vegetation,
///     brake_accel: 1.5,
///     top_speed: 1.5,
/// };
/// let footprints =
///     TileFootprints::compute_with_body(&Camera::default(), TileGrid::QUADRANTS, &config.grid, 0.3)?;
/// let mut stack = CostmapStack::new(config, footprints)?;
/// let post: Vec<[f32; 3]> = (0..40).map(|k| [2.0, 0.0, 0.1 + 0.02 * k as f32]).collect();
/// let pose = Pose2::default();
/// stack.sense(&post, pose, 0.0)?;
/// let keep_out = [UnsafeSpot { at: Point2::new(0.0, 1.5), radius: 0.3 }];
/// stack.update(&StackInput {
///     cloud: &post, rings: None, pose, time: 0.0, tiles: None, bump: None, keep_out: &keep_out,
/// })?;
/// let (map, _regions) = stack.planning_map();
/// assert!(*map.value_at(nalgebra::Point2::new(2.0, 0.0)).unwrap() > 0.0);
/// assert_eq!(map.value_at(nalgebra::Point2::new(0.0, 1.5)), Some(&f32::INFINITY));
/// let below = stack.without_keep_out().expect("a spot was drawn");
/// assert!(below.value_at(nalgebra::Point2::new(0.0, 1.5)).unwrap().is_finite());
/// // One distance field of the planner's map, for every reader of this cycle.
/// let spot = map.geometry().index_of(nalgebra::Point2::new(0.0, 1.5)).unwrap();
/// assert!(stack.distance().fits(map.geometry(), stack.lethal_threshold()));
/// assert!(stack.distance().is_lethal(spot));
/// # Ok::<(), CostmapError>(())
/// ```
#[derive(Clone, Debug)]
pub struct CostmapStack {
    config: StackConfig,
    slicer: LidarSlicer,
    slices: Slices,
    last_slice: SliceStats,
    blind_zone: Option<ObstacleMemory>,
    solids: SolidLayer,
    /// Solids the robot bumped into, odom, with the time of the bump.
    bumped: Vec<(UnsafeSpot, f64)>,
    /// The solid layer's spots and the bumps, handed to `C_VA` each cycle.
    lethal_spots: Vec<UnsafeSpot>,
    vegetation: VegetationCostmap,
    hidden: Option<HiddenGround>,
    /// The hidden ground's speed limit of this cycle, built once in `update`.
    limit: Option<SpeedLimit>,
    /// The keep-out spots the body is out of, drawn this cycle.
    keep_out: Vec<UnsafeSpot>,
    /// `C_VA` before the keep-out spots.
    without_keep_out: Grid<f32>,
    /// `C_low` with the spots, the map of [`PlanOn::LidarLow`].
    low_with_spots: Grid<f32>,
    /// The distance field of the planner's map, built once in `update`.
    distance: DistanceField,
}

impl CostmapStack {
    /// The layers of `config`, the tiles' footprints `footprints`.
    ///
    /// # Errors
    /// Any layer's refusal of its config ([`CostmapError`](crate::CostmapError)).
    pub fn new(config: StackConfig, footprints: TileFootprints) -> Result<Self> {
        let body = config.body;
        let grid = config.grid;
        if let Some(b) = &config.bumps {
            b.validate()?;
        }
        let slicer = LidarSlicer::new(config.slices, grid, &body)?;
        let blind_zone = config
            .blind_zone
            .map(|c| ObstacleMemory::new(c, grid.resolution(), &body))
            .transpose()?;
        let hidden = config
            .occlusion
            .map(|c| HiddenGround::new(c, grid, &body, config.brake_accel))
            .transpose()?;
        // The permeability detector drops the robot's own points as the slicer does.
        let solids = SolidLayer::new(config.solids, grid, *slicer.self_filter())?;
        Ok(Self {
            vegetation: VegetationCostmap::new(config.vegetation, footprints)?,
            slicer,
            slices: Slices::new(grid),
            last_slice: SliceStats::default(),
            blind_zone,
            solids,
            bumped: Vec::new(),
            lethal_spots: Vec::new(),
            hidden,
            limit: None,
            keep_out: Vec::new(),
            without_keep_out: Grid::new(grid, 0.0),
            low_with_spots: Grid::new(grid, 0.0),
            distance: DistanceField::default(),
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &StackConfig {
        &self.config
    }

    /// Layers 1 and 2: the cloud (robot frame) into the slices, with the blind zone's memory.
    ///
    /// # Errors
    /// As [`LidarSlicer::slice`].
    pub fn sense(
        &mut self,
        cloud: &[[f32; 3]],
        pose: Pose2<Odom>,
        time: f64,
    ) -> Result<SliceStats> {
        self.last_slice = self.slicer.slice(cloud, &mut self.slices)?;
        if let Some(m) = &mut self.blind_zone {
            m.apply(&mut self.slices, pose, time);
        }
        Ok(self.last_slice)
    }

    /// Layers 3 to 6, after [`CostmapStack::sense`] of the same cycle; returns whether a bump
    /// was remembered.
    ///
    /// # Errors
    /// As [`SolidLayer::update`] and [`VegetationCostmap::update`].
    pub fn update(&mut self, input: &StackInput<'_>) -> Result<bool> {
        let here = input.pose.position();
        let reach = self.config.body.reach();
        self.keep_out.clear();
        self.keep_out.extend(
            input
                .keep_out
                .iter()
                .filter(|s| s.at.distance(here) > s.radius + reach),
        );
        self.solids
            .update(input.cloud, input.rings, input.pose, input.time)?;
        let mut bumped = false;
        if let Some(b) = self.config.bumps {
            if let Some(direction) = input.bump {
                self.remember_bump(input.pose, direction, input.time, b);
                bumped = true;
            }
            self.bumped.retain(|(_, t)| input.time - t < b.fade);
        }
        self.lethal_spots.clear();
        self.lethal_spots.extend_from_slice(self.solids.spots());
        self.lethal_spots
            .extend(self.bumped.iter().map(|&(spot, _)| spot));
        self.vegetation.update(&FrameInput {
            slices: &self.slices,
            tiles: input.tiles,
            pose: input.pose,
            time: input.time,
            unsafe_spots: &self.lethal_spots,
        })?;
        if let Some(h) = &mut self.hidden {
            let w = self.config.vegetation.weights;
            let (va, unclassified) = self.vegetation.costmap_mut_and_unclassified();
            h.apply(
                &self.slices.low,
                &self.slices.mid,
                va,
                w.lethal_threshold(),
                w.pliable_max_cost(),
                unclassified,
            );
        }
        // Built once: the planner and the recovery may both read it this cycle.
        self.limit = self
            .hidden
            .as_ref()
            .and_then(|h| h.speed_limit(self.config.top_speed));
        if !self.keep_out.is_empty() {
            self.without_keep_out
                .data_mut()
                .copy_from_slice(self.vegetation.costmap().data());
            self.vegetation
                .draw_unsafe_spots(input.pose, &self.keep_out);
        }
        if self.config.plan_on == PlanOn::LidarLow {
            self.low_with_spots
                .data_mut()
                .copy_from_slice(self.slices.low.data());
            draw_unsafe_spots(&mut self.low_with_spots, input.pose, &self.lethal_spots);
            draw_unsafe_spots(&mut self.low_with_spots, input.pose, &self.keep_out);
        }
        let threshold = self.lethal_threshold();
        let mut distance = core::mem::take(&mut self.distance);
        distance.build(self.planning_map().0, threshold);
        self.distance = distance;
        Ok(bumped)
    }

    /// Cells of the planner's map at or above this cost are lethal: the threshold of `C_VA`'s
    /// weights ([`ClearWeights::lethal_threshold`](crate::ClearWeights::lethal_threshold)).
    pub fn lethal_threshold(&self) -> f32 {
        self.config.vegetation.weights.lethal_threshold()
    }

    /// The distance field of the planner's map ([`CostmapStack::planning_map`]) at
    /// [`CostmapStack::lethal_threshold`], built by the last [`CostmapStack::update`]: lend it
    /// to the planner ([`PlanRequest::distance`](vern_core::PlanRequest::distance)), the guide
    /// path and the recovery. Empty before the first update.
    pub fn distance(&self) -> &DistanceField {
        &self.distance
    }

    /// Remembers a solid just beyond the body's edge in `direction` (straight ahead when that
    /// is standing still).
    fn remember_bump(&mut self, pose: Pose2<Odom>, direction: Twist2, time: f64, b: BumpConfig) {
        let v = direction.speed();
        let (ux, uy) = if v > 1e-6 {
            (direction.vx / v, direction.vy / v)
        } else {
            (1.0, 0.0)
        };
        let (half_length, half_width) = self.config.body.half_extents();
        let along = half_length * ux.abs() + half_width * uy.abs();
        let d = along + b.radius;
        let at = pose.costmap_to_frame().apply(Point2::new(d * ux, d * uy));
        if self.bumped.len() >= b.capacity {
            self.bumped.remove(0);
        }
        let radius = b.radius;
        self.bumped.push((UnsafeSpot { at, radius }, time));
    }

    /// The planner's map and the tiles' regions over it (none for [`PlanOn::LidarLow`]).
    pub fn planning_map(&self) -> (&Grid<f32>, &[TileRegion]) {
        match self.config.plan_on {
            PlanOn::Vegetation => (self.vegetation.costmap(), self.vegetation.regions()),
            PlanOn::LidarLow => (&self.low_with_spots, &[]),
        }
    }

    /// `C_VA` before this cycle's keep-out spots, when any were drawn (for the recovery,
    /// which may step over its own spots).
    pub fn without_keep_out(&self) -> Option<&Grid<f32>> {
        (!self.keep_out.is_empty()).then_some(&self.without_keep_out)
    }

    /// The speed limit of the hidden ground ahead after the last [`CostmapStack::update`],
    /// for the planner and the recovery to keep within (`None` without the layer, or with
    /// nothing hidden).
    pub fn speed_limit(&self) -> Option<&SpeedLimit> {
        self.limit.as_ref()
    }

    /// Replaces the tiles' footprints (a camera whose intrinsics changed).
    ///
    /// # Errors
    /// As [`VegetationCostmap::set_footprints`].
    pub fn set_footprints(&mut self, footprints: TileFootprints) -> Result<()> {
        self.vegetation.set_footprints(footprints)
    }

    /// Forgets what is held in odom: the class memory, the blind zone, the solids, the bumps.
    pub fn forget_odom(&mut self) {
        self.vegetation.clear_memory();
        if let Some(m) = &mut self.blind_zone {
            m.clear();
        }
        self.solids.reset();
        self.bumped.clear();
    }

    /// `C_VA` and its tiles (layer 4 and above).
    pub fn vegetation(&self) -> &VegetationCostmap {
        &self.vegetation
    }

    /// The slices of the last cycle (layers 1 and 2).
    pub fn slices(&self) -> &Slices {
        &self.slices
    }

    /// What the last [`CostmapStack::sense`] counted.
    pub fn slice_stats(&self) -> SliceStats {
        self.last_slice
    }

    /// The blind zone's memory, when configured.
    pub fn blind_zone(&self) -> Option<&ObstacleMemory> {
        self.blind_zone.as_ref()
    }

    /// The solid layer.
    pub fn solids(&self) -> &SolidLayer {
        &self.solids
    }

    /// The bumps remembered (odom), with when each happened.
    pub fn bumped(&self) -> &[(UnsafeSpot, f64)] {
        &self.bumped
    }

    /// The hidden ground, when configured.
    pub fn hidden_ground(&self) -> Option<&HiddenGround> {
        self.hidden.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Camera, CostmapError};
    use vern_core::TileGrid;

    /// The default camera's quadrants on `grid`, for a body 0.3 m high.
    fn footprints(grid: &GridGeometry) -> TileFootprints {
        TileFootprints::compute_with_body(&Camera::default(), TileGrid::QUADRANTS, grid, 0.3)
            .unwrap()
    }

    fn stack(bumps: Option<BumpConfig>, plan_on: PlanOn) -> CostmapStack {
        let config = StackConfig {
            body: Body::spot(),
            grid: GridGeometry::default(),
            slices: SliceConfig::default(),
            blind_zone: None,
            solids: SolidLayerConfig::default(),
            vegetation: VegetationConfig::default(),
            occlusion: None,
            bumps,
            plan_on,
            brake_accel: 1.5,
            top_speed: 1.5,
        };
        let footprints = footprints(&config.grid);
        CostmapStack::new(config, footprints).unwrap()
    }

    fn cycle(s: &mut CostmapStack, time: f64, bump: Option<Twist2>, keep_out: &[UnsafeSpot]) {
        s.sense(&[], Pose2::default(), time).unwrap();
        s.update(&StackInput {
            cloud: &[],
            rings: None,
            pose: Pose2::default(),
            time,
            tiles: None,
            bump,
            keep_out,
        })
        .unwrap();
    }

    fn at(s: &CostmapStack, x: f64, y: f64) -> f32 {
        *s.planning_map()
            .0
            .value_at(nalgebra::Point2::new(x, y))
            .unwrap()
    }

    #[test]
    fn a_bump_is_a_solid_beyond_the_body_edge_until_it_fades() {
        let mut s = stack(Some(BumpConfig::default()), PlanOn::Vegetation);
        // Walking left when it bumped: the solid lies beyond the body's side, not its nose.
        cycle(&mut s, 0.0, Some(Twist2::new(0.0, 0.4, 0.0)), &[]);
        assert_eq!(s.bumped().len(), 1);
        assert_eq!(at(&s, 0.0, 0.45), f32::INFINITY);
        assert!(at(&s, 0.75, 0.0).is_finite());
        cycle(&mut s, 61.0, None, &[]);
        assert!(s.bumped().is_empty());
        assert!(at(&s, 0.0, 0.45).is_finite());
        // Without the layer, a bump leaves nothing.
        let mut off = stack(None, PlanOn::Vegetation);
        cycle(&mut off, 0.0, Some(Twist2::new(0.5, 0.0, 0.0)), &[]);
        assert!(off.bumped().is_empty());
    }

    #[test]
    fn a_keep_out_spot_the_body_overlaps_is_left_out() {
        let mut s = stack(None, PlanOn::LidarLow);
        let here = [UnsafeSpot {
            at: Point2::new(0.3, 0.0),
            radius: 0.3,
        }];
        cycle(&mut s, 0.0, None, &here);
        assert!(s.without_keep_out().is_none());
        assert!(at(&s, 0.3, 0.0).is_finite());
        // Out of the body's reach it is drawn, into C_low as well under LidarLow.
        let ahead = [UnsafeSpot {
            at: Point2::new(2.0, 0.0),
            radius: 0.3,
        }];
        cycle(&mut s, 0.1, None, &ahead);
        assert_eq!(at(&s, 2.0, 0.0), f32::INFINITY);
        assert!(s.planning_map().1.is_empty());
    }

    #[test]
    fn a_bump_config_without_capacity_is_refused() {
        let bad = BumpConfig {
            capacity: 0,
            ..BumpConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "bumps.capacity");
        let config = StackConfig {
            bumps: Some(bad),
            ..stack(None, PlanOn::Vegetation).config().clone()
        };
        let footprints = footprints(&config.grid);
        assert!(matches!(
            CostmapStack::new(config, footprints),
            Err(CostmapError::InvalidConfig(_))
        ));
    }
}
