//! The [`Navigator`]: VERN's control cycle, composed from a tile classifier, the cost-map
//! pipeline, a local planner and a recovery behaviour.
//!
//! One [`Navigator::step`] takes a [`SensorFrame`] (a robot-frame point cloud, optionally a
//! camera image or tiles someone else classified, the odom pose, the measured velocity, the time)
//! and a goal in odom, and returns a [`StepOutput`]: the command and a [`Status`]. In order:
//!
//! 1. at the goal (within [`NavigatorConfig::goal_tolerance`]): stop, [`Status::Reached`];
//! 2. the cloud becomes the lidar slices `C_low`, `C_mid`, `C_high`, with what the lidar saw
//!    in its blind zone close to the robot kept by an [`ObstacleMemory`];
//! 3. the classifier labels the image's tiles, at most once every
//!    [`NavigatorConfig::classify_period`] seconds; in between the class memory of
//!    `vern-costmap` carries its last tiles to the cells they were seen at (with the memory off,
//!    the last tiles are reused as they are);
//! 4. `C_VA` is built, with the recovery behaviour's unsafe spots drawn as lethal, and so are
//!    the solids that the tiles' grass would clear: vertical surfaces above the grass,
//!    continuous surfaces along a ring and cells that end every lidar ray reaching them
//!    ([`NavigatorConfig::vertical`], [`NavigatorConfig::continuous`],
//!    [`NavigatorConfig::permeability`]), remembered in odom;
//! 5. while a recovery runs, its command is sent ([`Status::Recovering`]); otherwise the planner
//!    plans over `C_VA` (or over `C_low` with [`PlanOn::LidarLow`], the paper's DWA baseline):
//!    [`Status::Moving`], [`Status::Cautious`] when the velocity space was scaled down by the
//!    tiles' confidence, or [`Status::Frozen`] when no velocity is admissible;
//! 6. the recovery behaviour watches the cycle ([`RecoveryBehavior::observe`]) and, when it
//!    sees freezing, entrapment or a collision, takes over from the next command on.
//!
//! Every part is a trait object of vern-core's seams, so a stack swaps any of them: its own
//! classifier ([`TileClassifier`]), planner ([`LocalPlanner`]) or recovery
//! ([`RecoveryBehavior`]).
//!
//! # Examples
//! A navigator with the standard parts and no camera (no classifier: every lidar return keeps
//! its cost), driving towards a goal 5 m ahead over empty ground:
//! ```
//! use vern_nav::{CameraInput, Navigator, NavigatorConfig, SensorFrame, Status};
//! use vern_core::*;
//!
//! let mut nav = Navigator::standard(NavigatorConfig::default())?;
//! let cloud = [[f32::NAN; 3]; 16]; // no return at all
//! let frame = SensorFrame {
//!     cloud: &cloud,
//!     camera: CameraInput::None,
//!     pose: Pose2::default(),
//!     velocity: Twist2::ZERO,
//!     time: 0.0,
//!     collided: false,
//! };
//! let out = nav.step(&frame, Point2::new(5.0, 0.0))?;
//! assert_eq!(out.status, Status::Moving);
//! assert!(out.command.vx > 0.0);
//! # Ok::<(), vern_nav::NavigatorError>(())
//! ```

use vern_core::{
    Grid, GridGeometry, LocalPlanner, Observation, Odom, Phenomenon, Plan, PlanRequest, Point2,
    Pose2, RecoveryBehavior, RecoveryFailure, RecoveryRequest, RecoveryStep, RgbImageView,
    TileClassification, TileClassifier, TileGrid, Twist2,
};
use vern_costmap::{
    Camera, ContinuousConfig, ContinuousSurfaces, CostmapError, FrameInput, LidarSlicer,
    ObstacleMemory, ObstacleMemoryConfig, Permeability, PermeabilityConfig, SliceConfig,
    SliceStats, Slices, SolidMemory, TileFootprints, UnsafeSpot, VegetationConfig,
    VegetationCostmap, VerticalConfig, VerticalSurfaces, draw_unsafe_spots,
};
use vern_planner::{DwaConfig, DwaPlanner, GuideConfig, GuidePath};
use vern_recovery::RecoveryChain;

/// What can go wrong in a navigator.
#[derive(Debug, thiserror::Error)]
pub enum NavigatorError {
    /// A configuration value breaks a constraint.
    #[error(transparent)]
    InvalidConfig(#[from] vern_core::ConfigViolation),
    /// A sensor frame or goal holds a NaN or infinite value, or time went backwards.
    #[error("bad input: {0}")]
    BadInput(&'static str),
    /// The cost-map pipeline refused its input or configuration.
    #[error(transparent)]
    Costmap(#[from] CostmapError),
    /// The standard planner's configuration is invalid.
    #[error(transparent)]
    Planner(#[from] vern_planner::PlannerError),
    /// The classifier, planner or recovery behaviour refused its input.
    #[error(transparent)]
    Component(#[from] vern_core::Error),
}

/// Which cost map the planner plans over.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PlanOn {
    /// The vegetation-aware `C_VA` (VERN).
    #[default]
    Vegetation,
    /// The lowest lidar slice `C_low`, every return an obstacle: the paper's DWA baseline
    /// (unsafe spots are still drawn into it).
    LidarLow,
}

/// How a [`Navigator`] is set up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavigatorConfig {
    /// The egocentric cost-map grid (default: 200 x 200 cells of 5 cm, centred on the robot).
    pub grid: GridGeometry,
    /// How the cloud is sliced (default: [`SliceConfig::default`]).
    pub slices: SliceConfig,
    /// The lidar's blind-zone memory; `None` plans on each scan alone (default:
    /// [`ObstacleMemoryConfig::default`]).
    pub obstacle_memory: Option<ObstacleMemoryConfig>,
    /// Vertical surfaces above the grass (trunks hidden in it), found in an organised cloud of
    /// [`NavigatorConfig::lidar_rings`] rings and drawn lethal whatever the tiles say; `None`
    /// turns this off, as does an unorganised cloud (default: [`VerticalConfig::default`]).
    pub vertical: Option<VerticalConfig>,
    /// Continuous surfaces low down (a bush in a tile of grass, a trunk or person the
    /// classifier took for grass), found along the rings of an organised cloud of
    /// [`NavigatorConfig::lidar_rings`] rings, remembered in odom and drawn lethal whatever the
    /// tiles say; `None` turns this off, as does an unorganised cloud. The cloud must be
    /// levelled (default: [`ContinuousConfig::default`]).
    pub continuous: Option<ContinuousConfig>,
    /// Impermeable cells (a person or trunk seen through the last of a grass patch, whose
    /// returns come in broken runs), found by tracing every return's ray through a window in
    /// odom, remembered with the continuous surfaces and drawn lethal whatever the tiles say;
    /// its `self_filter` is replaced by `slices.self_filter`; `None` turns this off. The
    /// cloud must be levelled (default: [`PermeabilityConfig::default`]).
    pub permeability: Option<PermeabilityConfig>,
    /// Rings of the organised cloud (ring-major), for `vertical` and `continuous` (default:
    /// `16`).
    pub lidar_rings: usize,
    /// Radius of the lethal disc drawn at each remembered vertical surface, m (default: `0.1`).
    pub solid_radius: f64,
    /// Radius of the lethal disc drawn at each remembered continuous surface, m (default: `0`,
    /// the surface's own cell: it lies on the obstacle, whose `C_low` cells it only keeps from
    /// being cleared).
    pub surface_radius: f64,
    /// Radius of a circle around the robot's body, m: the recovery's unsafe spots it overlaps
    /// are not drawn (default: `0.6`, a Spot-sized half length).
    pub body_radius: f64,
    /// The camera whose image the classifier sees (default: [`Camera::default`]); its tile
    /// footprints are computed once.
    pub camera: Camera,
    /// The tile grid the image is cut into (default: 2 x 2 quadrants).
    pub tiles: TileGrid,
    /// An obstacle's cells are judged by the tile that shows its foot and by the tile that
    /// shows the point this far above it, the costlier verdict winning (see
    /// [`TileFootprints::compute_with_body`]); `0` judges them by their foot alone, as the
    /// paper's ground homography does. Must lie below the camera (default: `0.3` m: a trunk
    /// whose foot is in a bottom tile and whose body fills the top one, which the bottom tile
    /// took for grass, is an obstacle).
    pub body_height: f64,
    /// How `C_VA` is built (default: [`VegetationConfig::default`]).
    pub vegetation: VegetationConfig,
    /// Which cost map the planner plans over (default: [`PlanOn::Vegetation`]).
    pub plan_on: PlanOn,
    /// The classifier runs at most once in this many seconds (default: `0.5`, 2 Hz, for a
    /// 10 Hz control cycle).
    pub classify_period: f64,
    /// The goal is reached within this distance, m (default: `0.5`).
    pub goal_tolerance: f64,
    /// Centre the planner's dynamic window on the last command instead of the measured
    /// velocity (default: `true`). In tall grass a legged body lags its command (the grass
    /// drags it); a window around the measured speed would lower the command cycle by cycle
    /// until the robot crawls, which the recovery monitor then takes for freezing.
    pub window_from_command: bool,
    /// A guide path over the planner's cost map whose carrot the planner heads for instead of
    /// the goal itself, with the lethal threshold of `vegetation`'s weights; `None`
    /// plans towards the goal, as the paper does (default: [`GuideConfig::default`]).
    pub guide: Option<GuideConfig>,
    /// The guide path is replanned at most once in this many seconds; in between its carrot
    /// is kept in odom (default: `0.3`).
    pub guide_period: f64,
}

impl Default for NavigatorConfig {
    fn default() -> Self {
        Self {
            grid: GridGeometry::default(),
            slices: SliceConfig::default(),
            obstacle_memory: Some(ObstacleMemoryConfig::default()),
            vertical: Some(VerticalConfig::default()),
            continuous: Some(ContinuousConfig::default()),
            permeability: Some(PermeabilityConfig::default()),
            lidar_rings: 16,
            solid_radius: 0.1,
            surface_radius: 0.0,
            body_radius: 0.6,
            camera: Camera::default(),
            tiles: TileGrid::QUADRANTS,
            body_height: 0.3,
            vegetation: VegetationConfig::default(),
            plan_on: PlanOn::Vegetation,
            classify_period: 0.5,
            goal_tolerance: 0.5,
            window_from_command: true,
            guide: Some(GuideConfig::default()),
            guide_period: 0.3,
        }
    }
}

impl NavigatorConfig {
    /// Checks the navigator's own fields (the parts check theirs when they are built).
    ///
    /// # Errors
    /// [`NavigatorError::InvalidConfig`] for a `classify_period`, `guide_period`,
    /// `solid_radius` or `body_radius` that is negative or not finite, or a `goal_tolerance`
    /// that is not finite and positive.
    pub fn validate(&self) -> Result<(), NavigatorError> {
        vern_core::require_non_negative("classify_period", self.classify_period)?;
        vern_core::require_non_negative("guide_period", self.guide_period)?;
        vern_core::require_positive("goal_tolerance", self.goal_tolerance)?;
        vern_core::require_non_negative("solid_radius", self.solid_radius)?;
        vern_core::require_non_negative("surface_radius", self.surface_radius)?;
        vern_core::require_non_negative("body_radius", self.body_radius)?;
        Ok(())
    }
}

/// What the camera gave this cycle.
#[derive(Clone, Copy, Debug)]
pub enum CameraInput<'a> {
    /// No image this cycle.
    None,
    /// An image for the navigator's classifier (classified when its period has passed).
    Image(RgbImageView<'a>),
    /// Tiles another perception stack (or an oracle) already classified, one a tile of
    /// [`NavigatorConfig::tiles`]; used as they are, this cycle.
    Tiles(&'a [TileClassification]),
}

/// One cycle's sensor data.
#[derive(Clone, Copy, Debug)]
pub struct SensorFrame<'a> {
    /// Lidar points `[x, y, z]` in the robot frame, m (NaN points are skipped and counted).
    pub cloud: &'a [[f32; 3]],
    /// The camera's contribution.
    pub camera: CameraInput<'a>,
    /// The robot's pose in odom.
    pub pose: Pose2<Odom>,
    /// The measured velocity, robot frame.
    pub velocity: Twist2,
    /// Time, s (monotonic).
    pub time: f64,
    /// The robot reported a collision this cycle.
    pub collided: bool,
}

/// Where the navigator stands after a cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Status {
    /// Driving with a planned command at full limits.
    Moving,
    /// Driving with a planned command, the velocity space scaled by this factor (in `(0, 1)`)
    /// because the last rollout crossed a tile the classifier is unsure of.
    Cautious(f64),
    /// No admissible velocity: stopped (freezing).
    Frozen,
    /// A recovery behaviour is driving, started by this phenomenon.
    Recovering(Phenomenon),
    /// At the goal: stopped.
    Reached,
    /// The recovery behaviour gave up this cycle; planning resumes next cycle, and the caller
    /// decides whether to go on.
    Failed(RecoveryFailure),
}

/// What one cycle produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput {
    /// The velocity command, robot frame.
    pub command: Twist2,
    /// The navigator's status.
    pub status: Status,
    /// The classifier ran on this cycle's image (or tiles were handed in).
    pub classified: bool,
}

/// Counts kept over the navigator's life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NavigatorStats {
    /// Cycles run.
    pub cycles: usize,
    /// Cycles on which tiles were classified (or handed in).
    pub classifications: usize,
    /// Cycles the planner was frozen.
    pub frozen_cycles: usize,
    /// Recoveries started.
    pub recoveries: usize,
    /// Recoveries that failed.
    pub failed_recoveries: usize,
    /// Lidar points skipped as NaN or infinite, all cycles together.
    pub skipped_points: usize,
}

/// VERN's control cycle over boxed parts (see the [module docs](self)).
pub struct Navigator {
    config: NavigatorConfig,
    classifier: Option<Box<dyn TileClassifier>>,
    planner: Box<dyn LocalPlanner>,
    recovery: Option<Box<dyn RecoveryBehavior>>,
    slicer: LidarSlicer,
    slices: Slices,
    obstacles: Option<ObstacleMemory>,
    vertical: Option<VerticalSurfaces>,
    continuous: Option<ContinuousSurfaces>,
    permeability: Option<Permeability>,
    /// What `vertical` found, in odom.
    solid_memory: SolidMemory,
    /// What `continuous` and `permeability` found, in odom.
    surface_memory: SolidMemory,
    found: Vec<[f32; 2]>,
    solids: Vec<Point2<Odom>>,
    costmap: VegetationCostmap,
    /// `C_low` with unsafe spots, for [`PlanOn::LidarLow`].
    low_plan: Grid<f32>,
    tiles: Vec<TileClassification>,
    have_tiles: bool,
    last_classified: Option<f64>,
    last_time: Option<f64>,
    recovering: Option<Phenomenon>,
    last_command: Twist2,
    guide: Option<GuidePath>,
    carrot: Option<(Point2<Odom>, f64)>,
    path_odom: Vec<Point2<Odom>>,
    path_ego: Vec<Point2<vern_core::Costmap>>,
    spots_odom: Vec<(Point2<Odom>, f64)>,
    /// Solids drawn into `C_VA` (vertical and continuous surfaces).
    spots: Vec<UnsafeSpot>,
    /// The recovery's unsafe spots drawn into `C_VA`, after the solids.
    own_spots: Vec<UnsafeSpot>,
    /// `C_VA` without `own_spots`, for the recovery.
    spot_free: Grid<f32>,
    last_slice: SliceStats,
    stats: NavigatorStats,
}

impl core::fmt::Debug for Navigator {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Navigator")
            .field("config", &self.config)
            .field("classifier", &self.classifier.is_some())
            .field("recovery", &self.recovery.as_ref().map(|r| r.name()))
            .field("recovering", &self.recovering)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl Navigator {
    /// A navigator of the given parts. `classifier` may be `None` (no camera, or tiles handed
    /// in with [`CameraInput::Tiles`]); `recovery` may be `None` (the paper's "without
    /// recovery" ablation: a frozen robot stays frozen).
    ///
    /// # Errors
    /// [`NavigatorError::InvalidConfig`] as [`NavigatorConfig::validate`];
    /// [`NavigatorError::Costmap`] for slice bands, a camera or vegetation weights the cost-map
    /// pipeline rejects.
    pub fn new(
        config: NavigatorConfig,
        classifier: Option<Box<dyn TileClassifier>>,
        planner: Box<dyn LocalPlanner>,
        recovery: Option<Box<dyn RecoveryBehavior>>,
    ) -> Result<Self, NavigatorError> {
        config.validate()?;
        let footprints = TileFootprints::compute_with_body(
            &config.camera,
            config.tiles,
            &config.grid,
            config.body_height,
        )?;
        let costmap = VegetationCostmap::new(config.vegetation, footprints)?;
        let slicer = LidarSlicer::new(config.slices, config.grid)?;
        let obstacles = config
            .obstacle_memory
            .map(|c| ObstacleMemory::new(c, config.grid.resolution()))
            .transpose()?;
        let guide = config.guide.map(GuidePath::new).transpose()?;
        let vertical = config.vertical.map(VerticalSurfaces::new).transpose()?;
        let continuous = config.continuous.map(ContinuousSurfaces::new).transpose()?;
        let permeability = config
            .permeability
            .map(|p| {
                Permeability::new(PermeabilityConfig {
                    self_filter: config.slices.self_filter,
                    ..p
                })
            })
            .transpose()?;
        Ok(Self {
            obstacles,
            vertical,
            continuous,
            permeability,
            solid_memory: SolidMemory::new(config.grid.resolution(), 60.0)?,
            surface_memory: SolidMemory::new(config.grid.resolution(), 60.0)?,
            found: Vec::new(),
            solids: Vec::new(),
            classifier,
            planner,
            recovery,
            slicer,
            slices: Slices::new(config.grid),
            costmap,
            low_plan: Grid::new(config.grid, 0.0),
            tiles: Vec::with_capacity(config.tiles.len()),
            have_tiles: false,
            last_classified: None,
            last_time: None,
            recovering: None,
            last_command: Twist2::ZERO,
            guide,
            carrot: None,
            path_odom: Vec::new(),
            path_ego: Vec::new(),
            spots_odom: Vec::new(),
            spots: Vec::new(),
            own_spots: Vec::new(),
            spot_free: Grid::new(config.grid, 0.0),
            last_slice: SliceStats::default(),
            stats: NavigatorStats::default(),
            config,
        })
    }

    /// VERN's standard parts without a classifier: the Spot DWA preset and the standard
    /// recovery chain.
    ///
    /// # Errors
    /// As [`Navigator::new`].
    pub fn standard(config: NavigatorConfig) -> Result<Self, NavigatorError> {
        let planner = DwaPlanner::new(DwaConfig::spot())?;
        Self::new(
            config,
            None,
            Box::new(planner),
            Some(Box::new(RecoveryChain::standard())),
        )
    }

    /// Replaces the classifier (builder style).
    pub fn with_classifier(mut self, classifier: Box<dyn TileClassifier>) -> Self {
        self.classifier = Some(classifier);
        self
    }

    /// Replaces the planner (builder style): any [`LocalPlanner`] plans over `C_VA`.
    ///
    /// # Examples
    /// ```
    /// use vern_nav::{Navigator, NavigatorConfig};
    /// use vern_nav::vern_planner::{DwaConfig, DwaPlanner};
    /// let holonomic = DwaPlanner::new(DwaConfig::spot_holonomic())?;
    /// let nav = Navigator::standard(NavigatorConfig::default())?.with_planner(Box::new(holonomic));
    /// # let _ = nav;
    /// # Ok::<(), vern_nav::NavigatorError>(())
    /// ```
    pub fn with_planner(mut self, planner: Box<dyn LocalPlanner>) -> Self {
        self.planner = planner;
        self
    }

    /// Replaces the recovery behaviour (builder style); a recovery in progress is dropped
    /// with the old one.
    pub fn with_recovery(mut self, recovery: Box<dyn RecoveryBehavior>) -> Self {
        self.recovery = Some(recovery);
        self.recovering = None;
        self
    }

    /// The configuration.
    pub fn config(&self) -> &NavigatorConfig {
        &self.config
    }

    /// The cost map the planner used on the last cycle: `C_VA`, or `C_low` with unsafe spots
    /// under [`PlanOn::LidarLow`].
    pub fn costmap(&self) -> &Grid<f32> {
        match self.config.plan_on {
            PlanOn::Vegetation => self.costmap.costmap(),
            PlanOn::LidarLow => &self.low_plan,
        }
    }

    /// The cost-map pipeline (`C_crit`, `C_VA`, heights, regions, class memory, counts).
    pub fn vegetation(&self) -> &VegetationCostmap {
        &self.costmap
    }

    /// The last cycle's lidar slices.
    pub fn slices(&self) -> &Slices {
        &self.slices
    }

    /// The last cycle's slicing counts.
    pub fn slice_stats(&self) -> SliceStats {
        self.last_slice
    }

    /// The last tiles classified (or handed in), empty before the first.
    pub fn tiles(&self) -> &[TileClassification] {
        if self.have_tiles { &self.tiles } else { &[] }
    }

    /// The last guide path, egocentric at the cycle it was planned (empty without a guide).
    pub fn guide_path(&self) -> &[Point2<vern_core::Costmap>] {
        self.guide.as_ref().map_or(&[], |g| g.path())
    }

    /// The planner.
    pub fn planner(&self) -> &dyn LocalPlanner {
        self.planner.as_ref()
    }

    /// The recovery behaviour, if any.
    pub fn recovery(&self) -> Option<&dyn RecoveryBehavior> {
        self.recovery.as_deref()
    }

    /// Counts over the navigator's life.
    pub fn stats(&self) -> NavigatorStats {
        self.stats
    }

    /// The phenomenon whose recovery is running, if one is.
    pub fn recovering(&self) -> Option<Phenomenon> {
        self.recovering
    }

    /// Forgets everything carried between cycles (class memory, last tiles, planner and
    /// recovery state), for a new run.
    pub fn reset(&mut self) {
        self.costmap.clear_memory();
        if let Some(m) = &mut self.obstacles {
            m.clear();
        }
        self.solid_memory.clear();
        self.surface_memory.clear();
        if let Some(p) = &mut self.permeability {
            p.reset();
        }
        self.have_tiles = false;
        self.last_classified = None;
        self.last_time = None;
        self.recovering = None;
        self.last_command = Twist2::ZERO;
        self.carrot = None;
        self.path_odom.clear();
        self.planner.reset();
        if let Some(r) = &mut self.recovery {
            r.reset();
        }
        self.stats = NavigatorStats::default();
    }

    /// Runs one control cycle towards `goal` (odom).
    ///
    /// # Errors
    /// [`NavigatorError::BadInput`] for a non-finite pose, velocity, time or goal, or a time
    /// earlier than the last cycle's; the parts' errors for input they refuse (a tile count
    /// that does not match the tile grid, an image the classifier cannot read).
    pub fn step(
        &mut self,
        frame: &SensorFrame<'_>,
        goal: Point2<Odom>,
    ) -> Result<StepOutput, NavigatorError> {
        let out = self.cycle(frame, goal)?;
        self.last_command = out.command;
        Ok(out)
    }

    fn cycle(
        &mut self,
        frame: &SensorFrame<'_>,
        goal: Point2<Odom>,
    ) -> Result<StepOutput, NavigatorError> {
        if !frame.pose.is_finite() {
            return Err(NavigatorError::BadInput("pose is not finite"));
        }
        if !frame.velocity.is_finite() {
            return Err(NavigatorError::BadInput("velocity is not finite"));
        }
        if !frame.time.is_finite() {
            return Err(NavigatorError::BadInput("time is not finite"));
        }
        if !goal.is_finite() {
            return Err(NavigatorError::BadInput("goal is not finite"));
        }
        if self.last_time.is_some_and(|t| frame.time < t) {
            return Err(NavigatorError::BadInput("time went backwards"));
        }
        self.last_time = Some(frame.time);
        self.stats.cycles += 1;

        let stop = |status, classified| StepOutput {
            command: Twist2::ZERO,
            status,
            classified,
        };
        if frame.pose.position().distance(goal) <= self.config.goal_tolerance {
            if self.recovering.take().is_some() {
                if let Some(r) = &mut self.recovery {
                    r.reset();
                }
            }
            return Ok(stop(Status::Reached, false));
        }

        // Perception: slices, tiles, C_VA.
        self.last_slice = self.slicer.slice(frame.cloud, &mut self.slices)?;
        self.stats.skipped_points += self.last_slice.non_finite;
        if let Some(m) = &mut self.obstacles {
            m.apply(&mut self.slices, frame.pose, frame.time);
        }
        let classified = self.perceive(frame)?;
        if let Some(r) = &self.recovery {
            r.unsafe_spots_into(&mut self.spots_odom);
        } else {
            self.spots_odom.clear();
        }
        self.spots.clear();
        self.own_spots.clear();
        // A spot the robot's body still overlaps (it froze or was caught there a moment ago)
        // is not drawn: drawn, it would make every motion lethal, and the robot could never
        // leave it. Once the robot is out, the spot is lethal again.
        let here = frame.pose.position();
        let body = self.config.body_radius;
        self.own_spots.extend(
            self.spots_odom
                .iter()
                .filter(|(at, radius)| at.distance(here) > radius + body)
                .map(|&(at, radius)| UnsafeSpot { at, radius }),
        );
        let rings = self.config.lidar_rings;
        // An unorganised cloud (a length the rings do not divide) has no rings or columns.
        if rings > 0 && frame.cloud.len() % rings == 0 {
            if let Some(detector) = &mut self.vertical {
                detector.detect(frame.cloud, rings, &mut self.found)?;
                self.solid_memory
                    .record(&self.found, frame.pose, frame.time);
            }
            if let Some(detector) = &mut self.continuous {
                detector.detect(frame.cloud, rings, &mut self.found)?;
                self.surface_memory
                    .record(&self.found, frame.pose, frame.time);
            }
        }
        if let Some(detector) = &mut self.permeability {
            detector.update(frame.cloud, frame.pose, &mut self.found)?;
            self.surface_memory
                .record(&self.found, frame.pose, frame.time);
        }
        let g = self.config.grid;
        let half = 0.5 * (g.width().max(g.height()) as f64) * g.resolution() * 1.5;
        for (memory, radius) in [
            (&self.solid_memory, self.config.solid_radius),
            (&self.surface_memory, self.config.surface_radius),
        ] {
            memory.near_into(frame.pose, half, &mut self.solids);
            self.spots
                .extend(self.solids.iter().map(|&at| UnsafeSpot { at, radius }));
        }
        let fresh = classified || self.costmap.memory().is_none();
        let tiles = (self.have_tiles && fresh).then_some(self.tiles.as_slice());
        self.costmap.update(&FrameInput {
            slices: &self.slices,
            tiles,
            pose: frame.pose,
            time: frame.time,
            unsafe_spots: &self.spots,
        })?;
        // The recovery's own spots last, keeping the map without them for the recovery.
        if !self.own_spots.is_empty() {
            self.spot_free
                .data_mut()
                .copy_from_slice(self.costmap.costmap().data());
            self.costmap.draw_unsafe_spots(frame.pose, &self.own_spots);
        }
        if self.config.plan_on == PlanOn::LidarLow {
            self.low_plan
                .data_mut()
                .copy_from_slice(self.slices.low.data());
            draw_unsafe_spots(&mut self.low_plan, frame.pose, &self.spots);
            draw_unsafe_spots(&mut self.low_plan, frame.pose, &self.own_spots);
        }
        // Grass costs less than this and bushes and trees at least this, whatever the
        // confidence: the planner, the guide path and the recovery all judge by it.
        let lethal_threshold = self.config.vegetation.weights.lethal_threshold();
        let traversable_below = lethal_threshold;

        // A recovery in progress drives.
        if let Some(phenomenon) = self.recovering {
            match self.recover(frame, goal, phenomenon, traversable_below)? {
                Some(out) => return Ok(StepOutput { classified, ..out }),
                None => self.planner.reset(),
            }
        }

        // Plan.
        let costmap = match self.config.plan_on {
            PlanOn::Vegetation => self.costmap.costmap(),
            PlanOn::LidarLow => &self.low_plan,
        };
        let regions = match self.config.plan_on {
            PlanOn::Vegetation => self.costmap.regions(),
            PlanOn::LidarLow => &[],
        };
        let to_c = frame.pose.frame_to_costmap();
        let mut target = goal;
        if let Some(guide) = &mut self.guide {
            let due = self
                .carrot
                .is_none_or(|(_, t)| frame.time - t >= self.config.guide_period);
            if due {
                let to_odom = frame.pose.costmap_to_frame();
                // The previous path, in this cycle's frame, for the guide's hysteresis.
                self.path_ego.clear();
                self.path_ego
                    .extend(self.path_odom.iter().map(|&p| to_c.apply(p)));
                self.carrot = guide
                    .plan_from(costmap, lethal_threshold, to_c.apply(goal), &self.path_ego)
                    .map(|c| (to_odom.apply(c), frame.time));
                // The path as far as the carrot, kept in odom until the next plan.
                self.path_odom.clear();
                if let Some((carrot, _)) = self.carrot {
                    let carrot_c = to_c.apply(carrot);
                    for &p in guide.path() {
                        self.path_odom.push(to_odom.apply(p));
                        if p.distance(carrot_c) < 1e-9 {
                            break;
                        }
                    }
                }
            }
            if let Some((c, _)) = self.carrot {
                target = c;
            }
        }
        self.path_ego.clear();
        self.path_ego
            .extend(self.path_odom.iter().map(|&p| to_c.apply(p)));
        let plan = self.planner.plan(&PlanRequest {
            costmap,
            lethal_threshold,
            goal: to_c.apply(target),
            velocity: if self.config.window_from_command {
                self.last_command
            } else {
                frame.velocity
            },
            regions,
            path: &self.path_ego,
        })?;
        let (command, status) = match plan {
            Plan::Move(cmd) if cmd.scale < 1.0 => (cmd.twist, Status::Cautious(cmd.scale)),
            Plan::Move(cmd) => (cmd.twist, Status::Moving),
            Plan::Frozen(_) => {
                self.stats.frozen_cycles += 1;
                (Twist2::ZERO, Status::Frozen)
            }
        };

        // Watch for adverse phenomena; one that holds starts a recovery now.
        if let Some(r) = &mut self.recovery {
            let obs = Observation {
                time: frame.time,
                pose: frame.pose,
                command,
                frozen: status == Status::Frozen,
                collided: frame.collided,
            };
            if let Some(phenomenon) = r.observe(&obs) {
                self.recovering = Some(phenomenon);
                self.stats.recoveries += 1;
                if let Some(out) = self.recover(frame, goal, phenomenon, traversable_below)? {
                    return Ok(StepOutput { classified, ..out });
                }
            }
        }
        Ok(StepOutput {
            command,
            status,
            classified,
        })
    }

    /// Classifies the frame's image when its period has passed, or takes handed-in tiles.
    /// Returns whether this cycle has fresh tiles.
    fn perceive(&mut self, frame: &SensorFrame<'_>) -> Result<bool, NavigatorError> {
        match frame.camera {
            CameraInput::None => Ok(false),
            CameraInput::Tiles(tiles) => {
                if tiles.len() != self.config.tiles.len() {
                    return Err(CostmapError::TileCount {
                        expected: self.config.tiles.len(),
                        got: tiles.len(),
                    }
                    .into());
                }
                self.tiles.clear();
                self.tiles.extend_from_slice(tiles);
                self.mark_classified(frame.time);
                Ok(true)
            }
            CameraInput::Image(image) => {
                let due = self
                    .last_classified
                    .is_none_or(|t| frame.time - t >= self.config.classify_period);
                let Some(classifier) = &mut self.classifier else {
                    return Ok(false);
                };
                if !due {
                    return Ok(false);
                }
                classifier.classify_into(image, self.config.tiles, &mut self.tiles)?;
                if self.tiles.len() != self.config.tiles.len() {
                    self.have_tiles = false;
                    return Err(CostmapError::TileCount {
                        expected: self.config.tiles.len(),
                        got: self.tiles.len(),
                    }
                    .into());
                }
                self.mark_classified(frame.time);
                Ok(true)
            }
        }
    }

    fn mark_classified(&mut self, time: f64) {
        self.have_tiles = true;
        self.last_classified = Some(time);
        self.stats.classifications += 1;
    }

    /// Runs one recovery step. `Some` is this cycle's output; `None` means the recovery is
    /// done and planning resumes this cycle.
    fn recover(
        &mut self,
        frame: &SensorFrame<'_>,
        goal: Point2<Odom>,
        phenomenon: Phenomenon,
        traversable_below: f32,
    ) -> Result<Option<StepOutput>, NavigatorError> {
        let Some(r) = &mut self.recovery else {
            self.recovering = None;
            return Ok(None);
        };
        let step = r.step(&RecoveryRequest {
            time: frame.time,
            pose: frame.pose,
            goal,
            costmap: self.costmap.costmap(),
            without_own_spots: (!self.own_spots.is_empty()).then_some(&self.spot_free),
            traversable_below,
            phenomenon,
        })?;
        Ok(match step {
            RecoveryStep::Command(twist) => Some(StepOutput {
                command: twist,
                status: Status::Recovering(phenomenon),
                classified: false,
            }),
            RecoveryStep::Done | RecoveryStep::NotApplicable => {
                self.recovering = None;
                None
            }
            RecoveryStep::Failed(f) => {
                self.recovering = None;
                self.stats.failed_recoveries += 1;
                Some(StepOutput {
                    command: Twist2::ZERO,
                    status: Status::Failed(f),
                    classified: false,
                })
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_is_valid() {
        assert!(NavigatorConfig::default().validate().is_ok());
    }
}
