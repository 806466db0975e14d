//! The [`Navigator`] and what goes into and out of its cycle.

mod config;
mod cycle;
mod error;
mod experience;
mod frame;
mod path;
mod preset;

pub use config::{Confidence, NavigatorConfig};
pub use error::NavigatorError;
pub use experience::{Evidence, Experience, ExperienceConfig, ExperienceStats, Experienced};
pub use frame::{CameraInput, FrameDrop, NavigatorStats, SensorFrame, Status, StepOutput};
pub use path::MAX_PATH_POINTS;
pub use preset::Addition;
pub use vern_costmap::{BumpConfig, PlanOn};

use vern_core::{
    Grid, LocalPlanner, Odom, Phenomenon, Point2, RecoveryBehavior, TileClassification,
    TileClassifier, Twist2,
};
use vern_costmap::{
    Camera, CostmapStack, HiddenGround, ObstacleMemory, SliceStats, Slices, SolidLayer,
    TileFootprints, UnsafeSpot, VegetationCostmap,
};
use vern_planner::{Carrot, DwaPlanner};
use vern_recovery::RecoveryChain;

/// The lookahead along a followed path without a guide config, m: the guide's default.
const DEFAULT_PATH_LOOKAHEAD: f64 = 3.0;

/// The [`Navigator`]: VERN's control cycle, composed from a tile classifier, the cost-map
/// pipeline, a local planner and a recovery behaviour.
///
/// One [`Navigator::step`] takes a [`SensorFrame`] (a robot-frame point cloud, optionally a
/// camera image or tiles someone else classified, the odom pose, the measured velocity, the time)
/// and a goal in odom, and returns a [`StepOutput`]: the command and a [`Status`]. In order:
///
/// 1. at the goal (within [`NavigatorConfig::goal_tolerance`]): stop, [`Status::Reached`];
/// 2. the cloud becomes the lidar slices `C_low`, `C_mid`, `C_high`, with what the lidar saw
///    in its blind zone close to the robot kept by an [`ObstacleMemory`];
/// 3. the classifier labels the image's tiles, at most once every
///    [`NavigatorConfig::classify_period`] seconds; in between the class memory of
///    `vern-costmap` carries its last tiles to the cells they were seen at (with the memory off,
///    the last tiles are reused as they are);
/// 4. `C_VA` is built, with the recovery behaviour's unsafe spots drawn as lethal, and so are
///    the solids that the tiles' grass would clear, which a [`SolidLayer`] finds and remembers
///    ([`NavigatorConfig::solids`]), and the solids the robot bumped into
///    ([`NavigatorConfig::bumps`]); grass the tiles cleared is hidden ground, a little
///    costlier, and a cell lethal only by its tile's class that the lidar shows taller than
///    a bush is doubted, crossable at a cost above any grass ([`NavigatorConfig::occlusion`]);
/// 5. while a recovery runs, its command is sent ([`Status::Recovering`]); otherwise the planner
///    plans over `C_VA` (or over `C_low` with [`PlanOn::LidarLow`], the paper's DWA baseline)
///    towards the carrot of a guide path ([`NavigatorConfig::guide`]): [`Status::Moving`],
///    [`Status::Cautious`] when the velocity space was scaled down by the tiles' confidence
///    or the command runs at the hidden ground's speed limit, which the planner plans within
///    and every recovery command keeps, or [`Status::Frozen`] when no velocity is admissible;
/// 6. the recovery behaviour watches the cycle ([`RecoveryBehavior::observe`]) and, when it
///    sees freezing, entrapment or a collision, takes over from the next command on.
///
/// With [`NavigatorConfig::experience`], each cycle also learns from the body, between
/// mapping and planning: each fresh tile waits with its features
/// ([`TileClassifier::features`]) for the body to reach its ground footprint; a tile most of
/// the body crossed becomes sparse or dense grass by the speed the grass took, one on whose
/// ground the robot bumped into a solid a bush or a tree; and the classifier adapts to the
/// kept tiles at its own period ([`TileClassifier::adapt`]). The solid layers and the bumps
/// still apply whatever the adapted classifier says.
///
/// Every part is a trait object of vern-core's seams, so a stack swaps any of them: its own
/// classifier ([`TileClassifier`]), planner ([`LocalPlanner`]) or recovery
/// ([`RecoveryBehavior`]).
///
/// # Examples
/// A navigator with the standard parts and no camera (no classifier: every lidar return keeps
/// its cost), driving towards a goal 5 m ahead over empty ground:
/// ```
/// use vern_nav::{CameraInput, Navigator, NavigatorConfig, SensorFrame, Status};
/// use vern_core::*;
///
/// let mut nav = Navigator::standard(NavigatorConfig::default())?;
/// let cloud = [[f32::NAN; 3]; 16]; // no return at all
/// let frame = SensorFrame {
///     cloud: &cloud,
///     rings: None,
///     camera: CameraInput::None,
///     pose: Pose2::default(),
///     velocity: Twist2::ZERO,
///     time: 0.0,
///     collided: false,
/// };
/// let out = nav.step(&frame, Point2::new(5.0, 0.0))?;
/// assert_eq!(out.status, Status::Moving);
/// assert!(out.command.vx > 0.0);
/// # Ok::<(), vern_nav::NavigatorError>(())
/// ```
///
/// [`ObstacleMemory`]: vern_costmap::ObstacleMemory
/// [`SolidLayer`]: vern_costmap::SolidLayer
pub struct Navigator {
    config: NavigatorConfig,
    classifier: Option<Box<dyn TileClassifier>>,
    planner: Box<dyn LocalPlanner>,
    recovery: Option<Box<dyn RecoveryBehavior>>,
    /// Every cost-map layer, in its order.
    stack: CostmapStack,
    /// The last tiles and when they came.
    perception: Perception,
    last_time: Option<f64>,
    /// The phenomenon whose recovery is running.
    recovering: Option<Phenomenon>,
    last_command: Twist2,
    /// The guide path's carrot, when the config has a guide.
    carrot: Option<Carrot>,
    /// A path given to follow ([`Navigator::follow_path`]).
    followed: Option<path::FollowedPath>,
    stats: NavigatorStats,
    /// Tiles labelled by the body, when the config gathers them.
    experience: Option<experience::Experience>,
    /// What this cycle reports beside its command.
    notes: CycleNotes,
}

/// The tiles the navigator holds between classifications.
struct Perception {
    /// The last tiles classified or handed in; valid while `valid`.
    tiles: Vec<TileClassification>,
    valid: bool,
    /// When they were classified.
    classified_at: Option<f64>,
    /// The classifier's error of the last frame it refused.
    refused: Option<vern_core::Error>,
}

/// What one cycle reports beside its command.
#[derive(Clone, Copy, Default)]
struct CycleNotes {
    /// Why this cycle's frame went unused, if it did.
    dropped: Option<FrameDrop>,
    /// This cycle's time is the last cycle's.
    clock_stalled: bool,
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
    /// [`NavigatorError::Costmap`] for slice bands, a camera, vegetation weights or a solid
    /// layer the cost-map pipeline rejects; [`NavigatorError::Planner`] for a guide config
    /// the planner rejects.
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
        let stack = CostmapStack::new(config.stack(), footprints)?;
        let carrot = config.guide.map(Carrot::new).transpose()?;
        let experience = config
            .experience
            .map(|e| experience::Experience::new(e, &config.body.footprint))
            .transpose()?;
        Ok(Self {
            experience,
            classifier,
            planner,
            recovery,
            stack,
            perception: Perception {
                tiles: Vec::with_capacity(config.tiles.len()),
                valid: false,
                classified_at: None,
                refused: None,
            },
            last_time: None,
            recovering: None,
            last_command: Twist2::ZERO,
            carrot,
            followed: None,
            stats: NavigatorStats::default(),
            notes: CycleNotes::default(),
            config,
        })
    }

    /// VERN's standard parts without a classifier: the Dynamic Window planner of
    /// [`NavigatorConfig::planner`] for [`NavigatorConfig::body`], and the recovery chain of
    /// [`NavigatorConfig::recovery`].
    ///
    /// # Errors
    /// As [`Navigator::new`]; [`NavigatorError::Planner`] for a planner config the planner
    /// refuses, [`NavigatorError::Recovery`] for a recovery config the chain refuses.
    pub fn standard(config: NavigatorConfig) -> Result<Self, NavigatorError> {
        let planner = DwaPlanner::new(config.planner.clone(), config.body)?;
        let recovery = config
            .recovery
            .as_ref()
            .map(RecoveryChain::from_config)
            .transpose()?
            .map(|c| Box::new(c) as Box<dyn RecoveryBehavior>);
        Self::new(config, None, Box::new(planner), recovery)
    }

    /// Replaces the classifier (builder style). With an experience, the new classifier
    /// adapts to it at the next chance.
    pub fn with_classifier(mut self, classifier: Box<dyn TileClassifier>) -> Self {
        self.classifier = Some(classifier);
        if let Some(e) = &mut self.experience {
            e.mark_changed();
        }
        self
    }

    /// Loads the classifier folder `dir` (`classifier.safetensors` and `classifier.json`, as
    /// vern-classify's trainer writes them) onto the CPU and uses it (builder style).
    ///
    /// # Errors
    /// [`NavigatorError::Classifier`] when the folder cannot be read or holds no valid
    /// classifier.
    ///
    /// # Examples
    /// ```no_run
    /// use vern_nav::{Navigator, NavigatorConfig};
    /// let nav = Navigator::standard(NavigatorConfig::default())?.with_weights("weights/vern-small")?;
    /// # let _ = nav;
    /// # Ok::<(), vern_nav::NavigatorError>(())
    /// ```
    #[cfg(feature = "classifier")]
    pub fn with_weights(self, dir: impl AsRef<std::path::Path>) -> Result<Self, NavigatorError> {
        self.with_weights_on(dir, &vern_classify::candle_core::Device::Cpu)
    }

    /// As [`Navigator::with_weights`], with the network on `device`: the CPU, or a CUDA GPU
    /// when vern-nav is built with its `cuda` feature ([`vern_classify::DeviceChoice`] opens
    /// one by name).
    ///
    /// # Errors
    /// As [`Navigator::with_weights`].
    ///
    /// # Examples
    /// ```no_run
    /// use vern_nav::{Navigator, NavigatorConfig, vern_classify::DeviceChoice};
    /// let device = "cuda:0".parse::<DeviceChoice>()?.open()?;
    /// let nav = Navigator::standard(NavigatorConfig::default())?
    ///     .with_weights_on("weights/vern-small", &device)?;
    /// # let _ = nav;
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    #[cfg(feature = "classifier")]
    pub fn with_weights_on(
        self,
        dir: impl AsRef<std::path::Path>,
        device: &vern_classify::candle_core::Device,
    ) -> Result<Self, NavigatorError> {
        let classifier = vern_classify::VegetationClassifier::load(dir.as_ref(), device)?;
        Ok(self.with_classifier(Box::new(classifier)))
    }

    /// Replaces the planner (builder style): any [`LocalPlanner`] plans over `C_VA`.
    ///
    /// # Examples
    /// ```
    /// use vern_nav::{Navigator, NavigatorConfig};
    /// use vern_nav::vern_core::Body;
    /// use vern_nav::vern_planner::{DwaConfig, DwaPlanner};
    /// let holonomic = DwaPlanner::new(DwaConfig::spot_holonomic(), Body::spot())?;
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

    /// The cost map the planner used on the last cycle: `C_VA`, or `C_low` with the solids
    /// and unsafe spots under [`PlanOn::LidarLow`].
    pub fn costmap(&self) -> &Grid<f32> {
        self.stack.planning_map().0
    }

    /// Every cost-map layer, in its order.
    pub fn stack(&self) -> &CostmapStack {
        &self.stack
    }

    /// The cost-map pipeline (`C_crit`, `C_VA`, heights, regions, class memory, counts).
    pub fn vegetation(&self) -> &VegetationCostmap {
        self.stack.vegetation()
    }

    /// The solid layer: what it remembers and the lethal spots it drew last cycle.
    pub fn solids(&self) -> &SolidLayer {
        self.stack.solids()
    }

    /// The hidden ground of the last cycle; `None` when [`NavigatorConfig::occlusion`] is
    /// off.
    pub fn hidden_ground(&self) -> Option<&HiddenGround> {
        self.stack.hidden_ground()
    }

    /// The solids remembered from bumps, odom, with the time of each bump.
    pub fn bumped(&self) -> &[(UnsafeSpot, f64)] {
        self.stack.bumped()
    }

    /// What the lidar saw in its blind zone, kept while the robot is near; `None` when
    /// [`NavigatorConfig::obstacle_memory`] is off.
    pub fn blind_zone(&self) -> Option<&ObstacleMemory> {
        self.stack.blind_zone()
    }

    /// The last cycle's lidar slices.
    pub fn slices(&self) -> &Slices {
        self.stack.slices()
    }

    /// The last cycle's slicing counts.
    pub fn slice_stats(&self) -> SliceStats {
        self.stack.slice_stats()
    }

    /// The last tiles classified (or handed in), empty before the first.
    pub fn tiles(&self) -> &[TileClassification] {
        if self.perception.valid {
            &self.perception.tiles
        } else {
            &[]
        }
    }

    /// The last guide path, egocentric at the cycle it was planned (empty without a guide).
    pub fn guide_path(&self) -> &[Point2<vern_core::Costmap>] {
        self.carrot.as_ref().map_or(&[], |c| c.guide().path())
    }

    /// Follows `path` (odom, from about the robot to the goal, as a global planner gives it)
    /// until the goal ends: each cycle the navigator heads for the point a lookahead
    /// ([`GuideConfig::lookahead`](vern_planner::GuideConfig::lookahead), 3 m without a guide)
    /// along it past the robot, and the guide path, the Dynamic Window, `clear()` and the
    /// recovery run as without a path, so the robot still goes round what the path's planner
    /// did not see. Pass the path's end as [`Navigator::step`]'s goal. A new path replaces the
    /// last one and keeps the rest of the navigator's state (a global planner's replan).
    ///
    /// # Errors
    /// [`NavigatorError::BadInput`] for a path of no point, more than [`MAX_PATH_POINTS`], or
    /// one that is not finite; the path followed before stays.
    ///
    /// # Examples
    /// ```
    /// use vern_nav::vern_core::{Odom, Point2};
    /// use vern_nav::{Navigator, NavigatorConfig};
    /// let mut nav = Navigator::standard(NavigatorConfig::default())?;
    /// let path: Vec<Point2<Odom>> = (0..=10).map(|i| Point2::new(0.5 * i as f64, 0.0)).collect();
    /// nav.follow_path(&path)?;
    /// assert_eq!(nav.followed_path().map(<[_]>::len), Some(11));
    /// assert!(nav.follow_path(&[]).is_err());
    /// nav.end_goal();
    /// assert!(nav.followed_path().is_none());
    /// # Ok::<(), vern_nav::NavigatorError>(())
    /// ```
    pub fn follow_path(&mut self, path: &[Point2<Odom>]) -> Result<(), NavigatorError> {
        self.followed = Some(path::FollowedPath::new(path)?);
        Ok(())
    }

    /// The path being followed, if one is.
    pub fn followed_path(&self) -> Option<&[Point2<Odom>]> {
        self.followed.as_ref().map(path::FollowedPath::points)
    }

    /// The length of the followed path left from the robot's nearest point to `from` to its
    /// end, m; `None` without a path.
    pub fn remaining_path(&self, from: Point2<Odom>) -> Option<f64> {
        let lookahead = self.path_lookahead();
        self.followed.as_ref().map(|p| p.remaining(from, lookahead))
    }

    fn path_lookahead(&self) -> f64 {
        self.config
            .guide
            .as_ref()
            .map_or(DEFAULT_PATH_LOOKAHEAD, |g| g.lookahead)
    }

    /// The planner.
    pub fn planner(&self) -> &dyn LocalPlanner {
        self.planner.as_ref()
    }

    /// The recovery behaviour, if any.
    pub fn recovery(&self) -> Option<&dyn RecoveryBehavior> {
        self.recovery.as_deref()
    }

    /// The tiles labelled by the body and the ones waiting for it; `None` when
    /// [`NavigatorConfig::experience`] is off.
    pub fn experience(&self) -> Option<&Experience> {
        self.experience.as_ref()
    }

    /// Forgets every experienced tile and the classifier's adaptation to them: the
    /// classifier classifies as it was built again ([`TileClassifier::reset_adaptation`]).
    pub fn reset_experience(&mut self) {
        if let Some(e) = &mut self.experience {
            e.clear();
        }
        if let Some(c) = &mut self.classifier {
            c.reset_adaptation();
        }
    }

    /// Counts over the navigator's life.
    pub fn stats(&self) -> NavigatorStats {
        self.stats
    }

    /// The classifier's error for the last frame it refused ([`FrameDrop::Classifier`]).
    pub fn dropped_frame_error(&self) -> Option<&vern_core::Error> {
        self.perception.refused.as_ref()
    }

    /// The phenomenon whose recovery is running, if one is.
    pub fn recovering(&self) -> Option<Phenomenon> {
        self.recovering
    }

    /// Forgets everything carried between cycles (class memory, remembered solids, last
    /// tiles, guide path, planner and recovery state, the recovery's safe points), the clock
    /// and the counts, for a new run. The experience's labelled tiles and the classifier's
    /// adaptation to them stay ([`Navigator::reset_experience`] forgets them).
    pub fn reset(&mut self) {
        self.reset_odom();
        self.last_time = None;
        if let Some(e) = &mut self.experience {
            e.restart_clock();
        }
        self.stats = NavigatorStats::default();
    }

    /// Forgets everything held in odom, after the odom frame moved under the navigator (an
    /// odometry reset, a jump): the class memory, the blind zone's memory, the remembered
    /// solids and bumps, the last tiles, the guide path, the planner's state, any recovery in
    /// progress and the recovery's safe points and unsafe spots. The clock and the counts
    /// stay, so the next cycle goes on from the last one's time.
    pub fn reset_odom(&mut self) {
        self.stack.forget_odom();
        if let Some(e) = &mut self.experience {
            e.forget_odom();
        }
        self.perception.valid = false;
        self.perception.classified_at = None;
        if let Some(r) = &mut self.recovery {
            r.forget_places();
        }
        self.end_goal();
    }

    /// Ends the current goal (reached elsewhere, canceled, aborted): as
    /// [`Navigator::hold`], the path followed is dropped, and the guide path forgets its
    /// state, so that the next goal starts afresh. What the navigator remembers of the world stays.
    pub fn end_goal(&mut self) {
        self.hold();
        self.followed = None;
        if let Some(c) = &mut self.carrot {
            c.reset();
        }
    }

    /// The caller held the robot at zero instead of sending the last cycles' commands (a
    /// stale sensor, an operator's stop): the last command counts as zero, a recovery in
    /// progress stops, and the planner's and the recovery's watches start afresh, so that a
    /// robot that stood because it was told to is not taken for an entrapped one. Memories
    /// and the guide path stay.
    pub fn hold(&mut self) {
        self.recovering = None;
        if let Some(r) = &mut self.recovery {
            r.reset();
        }
        self.last_command = Twist2::ZERO;
        self.planner.reset();
    }

    /// Replaces the camera (new intrinsics from the driver, a corrected mount): the tile
    /// footprints are computed again and nothing else changes; the classifier, every memory
    /// and the recovery state stay.
    ///
    /// # Errors
    /// [`NavigatorError::Costmap`] when the camera's footprints cannot be computed on the
    /// navigator's grid (a camera that sees no ground, a body height above the camera); the
    /// navigator keeps its camera then.
    pub fn set_camera(&mut self, camera: Camera) -> Result<(), NavigatorError> {
        let footprints = TileFootprints::compute_with_body(
            &camera,
            self.config.tiles,
            &self.config.grid,
            self.config.body_height,
        )?;
        self.stack.set_footprints(footprints)?;
        self.config.camera = camera;
        // Pending tiles were seen through the old footprints.
        if let Some(e) = &mut self.experience {
            e.forget_odom();
        }
        Ok(())
    }
}
