//! The trait seams through which a robot stack composes VERN's crates.
//!
//! Each trait has one required method, the rest provided, and is object-safe, so a stack can
//! hold `Box<dyn LocalPlanner>` and swap any part for its own. Each is `Send`, so a navigator
//! holding boxed parts moves into the thread or async task that runs the control loop. Signatures use vern-core types
//! only (never a tensor type), so a classifier or planner from another stack plugs in without
//! pulling in VERN's dependencies. Outcomes are values, not errors: a planner that finds no
//! admissible velocity returns `Ok(Plan::Frozen(..))`; `Err` is kept for malformed input.

use crate::body::Body;
use crate::class::VegetationClass;
use crate::distance::DistanceField;
use crate::error::Result;
use crate::frame::{Costmap, Odom, Point2, Pose2};
use crate::grid::Grid;
use crate::image::RgbImageView;
use crate::speed::SpeedLimit;
use crate::tile::{TileClassification, TileGrid, TileRegion};
use crate::velocity::Twist2;

/// Labels the tiles of a camera image with a vegetation class, distance and confidence.
///
/// # Examples
/// A classifier that calls every tile grass, as a stand-in during bring-up:
/// ```
/// use vern_core::*;
/// struct AllGrass;
/// impl TileClassifier for AllGrass {
///     fn classify_into(
///         &mut self,
///         _image: RgbImageView<'_>,
///         tiles: TileGrid,
///         out: &mut Vec<TileClassification>,
///     ) -> Result<()> {
///         out.clear();
///         out.extend((0..tiles.len()).map(|_| TileClassification::certain(VegetationClass::DenseGrass)));
///         Ok(())
///     }
/// }
/// let px = vec![0u8; 8 * 8 * 3];
/// let mut c: Box<dyn TileClassifier> = Box::new(AllGrass);
/// let tiles = c.classify(RgbImageView::new(8, 8, &px)?, TileGrid::QUADRANTS)?;
/// assert_eq!(tiles.len(), 4);
/// # Ok::<(), vern_core::Error>(())
/// ```
pub trait TileClassifier: Send {
    /// Classifies every tile of `tiles` in `image`, writing one entry a tile, in tile order,
    /// into `out` (cleared first).
    ///
    /// # Errors
    /// The classifier's own error, wrapped with [`Error::component`](crate::Error::component),
    /// or a vern-core error for an image the tile grid cannot cut.
    fn classify_into(
        &mut self,
        image: RgbImageView<'_>,
        tiles: TileGrid,
        out: &mut Vec<TileClassification>,
    ) -> Result<()>;

    /// As [`TileClassifier::classify_into`], into a new vector.
    ///
    /// # Errors
    /// As [`TileClassifier::classify_into`].
    fn classify(
        &mut self,
        image: RgbImageView<'_>,
        tiles: TileGrid,
    ) -> Result<Vec<TileClassification>> {
        let mut out = Vec::with_capacity(tiles.len());
        self.classify_into(image, tiles, &mut out)?;
        Ok(out)
    }

    /// What the classifier would learn from in each tile of its last
    /// [`TileClassifier::classify_into`], one row of [`TileFeatures::dim`] floats a tile in
    /// tile order, or `None` for a classifier that cannot learn from experience (the
    /// default). The rows are opaque to the caller: it keeps some and hands them back to
    /// [`TileClassifier::adapt`] with the class the robot's legs gave them.
    fn features(&self) -> Option<TileFeatures<'_>> {
        None
    }

    /// Learns from the robot's experience: `references` are tiles to classify by from now
    /// on, `held_out` tiles to judge the confidence by, each a row of
    /// [`TileClassifier::features`] with its class. Each call replaces the last one's
    /// experience; what the classifier was built with stays. Returns whether the classifier
    /// adapted (the default, for a classifier that cannot, is `Ok(false)` and changes
    /// nothing).
    ///
    /// # Errors
    /// The classifier's own, for rows it cannot use; the classifier is unchanged then.
    fn adapt(
        &mut self,
        references: &[ExperiencedTile<'_>],
        held_out: &[ExperiencedTile<'_>],
    ) -> Result<bool> {
        let _ = (references, held_out);
        Ok(false)
    }

    /// Forgets every adaptation: the classifier classifies as it was built again. The
    /// default does nothing.
    fn reset_adaptation(&mut self) {}
}

/// The rows of [`TileClassifier::features`]: `rows.len() == tiles * dim`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TileFeatures<'a> {
    /// One row a tile, in tile order.
    pub rows: &'a [f32],
    /// Floats a row.
    pub dim: usize,
}

impl<'a> TileFeatures<'a> {
    /// The row of tile `i`, if there is one.
    pub fn row(&self, i: usize) -> Option<&'a [f32]> {
        let start = i.checked_mul(self.dim)?;
        self.rows.get(start..start.checked_add(self.dim)?)
    }

    /// The number of rows.
    pub fn len(&self) -> usize {
        self.rows.len().checked_div(self.dim).unwrap_or(0)
    }

    /// `true` without a row.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A tile the robot experienced: its [`TileClassifier::features`] row and the class the
/// robot's legs gave it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExperiencedTile<'a> {
    /// The tile's row of features.
    pub features: &'a [f32],
    /// The class the legs gave it.
    pub class: VegetationClass,
}

/// What a local planner is given each control cycle.
#[derive(Clone, Copy, Debug)]
pub struct PlanRequest<'a> {
    /// The vegetation-aware cost map `C_VA` in the egocentric frame (costs in `[0, 100]`,
    /// `INFINITY` for unsafe cells).
    pub costmap: &'a Grid<f32>,
    /// Cells at or above this cost are lethal, as is `INFINITY`; below it they are free or
    /// pliable and cost what they hold. A cost map from vern-costmap takes it from its clear()
    /// weights (`ClearWeights::lethal_threshold`), so that it falls between the costliest grass
    /// and the cheapest bush or tree; `INFINITY` makes only `INFINITY` cells lethal.
    pub lethal_threshold: f32,
    /// The goal in the egocentric frame, m.
    pub goal: Point2<Costmap>,
    /// The velocity the planner's dynamic window is centred on, robot frame: the measured
    /// velocity as the paper has it, or the last command where the body lags its command
    /// (what vern-nav's `Navigator` passes by default: in tall grass a legged body walks
    /// slower than it is told, and a window around the measured speed would lower the command
    /// cycle by cycle).
    pub velocity: Twist2,
    /// The tiles' regions of the cost map, for cautious navigation (may be empty).
    pub regions: &'a [TileRegion],
    /// A guide path from the robot towards the goal in the egocentric frame, nearest point
    /// first (may be empty: a planner then heads for `goal` alone).
    pub path: &'a [Point2<Costmap>],
    /// A limit every sample is kept within before it is checked (`None`: only the planner's
    /// own limits). A sample faster than it is slowed along its own path
    /// ([`SpeedLimit::apply`] with the planner's footprint), so the command is the rollout
    /// that was checked.
    pub speed_limit: Option<&'a SpeedLimit>,
    /// The distance field of `costmap` at `lethal_threshold`, where the caller built one this
    /// cycle (vern-nav's `Navigator` does, once, for the planner, the guide path and the
    /// recovery). `None`, or a field of another geometry or threshold: the planner computes
    /// what it needs itself.
    pub distance: Option<&'a DistanceField>,
}

/// The velocity a planner chose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// The command, robot frame.
    pub twist: Twist2,
    /// The objective value of the chosen sample (lower is better).
    pub cost: f64,
    /// The factor the velocity space was scaled by this cycle (1 when not cautious).
    pub scale: f64,
}

/// Why a planner found no admissible velocity (`V_r` empty): counts of the samples it tried.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Frozen {
    /// Velocity samples tried (`V_s ∩ V_d`).
    pub candidates: usize,
    /// Samples whose swept footprint touched a lethal cell.
    pub lethal: usize,
    /// Samples too fast to brake before the first lethal cell.
    pub braking: usize,
}

/// The outcome of one planning cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Plan {
    /// Drive with this command.
    Move(Command),
    /// No admissible velocity: the robot is freezing. Never disguised as a zero command.
    Frozen(Frozen),
}

/// A local planner: turns a cost map, a goal and the current velocity into a command.
pub trait LocalPlanner: Send {
    /// Plans one control cycle.
    ///
    /// # Errors
    /// Malformed input only (a NaN goal, a cost map that does not match the planner's
    /// configuration); freezing is `Ok(Plan::Frozen(..))`.
    fn plan(&mut self, request: &PlanRequest<'_>) -> Result<Plan>;

    /// The rollout of the last chosen command, in the egocentric frame of that cycle (empty
    /// when the planner does not keep one or was frozen).
    fn rollout(&self) -> &[Pose2<Costmap>] {
        &[]
    }

    /// Forgets state carried between cycles (cautious limits, warm starts).
    fn reset(&mut self) {}
}

/// The adverse phenomena of the paper that stop a robot in vegetation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Phenomenon {
    /// `V_r` is empty, or the robot has made no progress (stuck or oscillating).
    Freezing,
    /// A non-zero command while the odom pose does not change.
    Entrapment,
    /// The robot touched a non-pliable obstacle.
    Collision,
}

/// What a recovery behaviour is given each cycle while it runs.
#[derive(Clone, Copy, Debug)]
pub struct RecoveryRequest<'a> {
    /// Time, s (monotonic).
    pub time: f64,
    /// The robot's pose in odom.
    pub pose: Pose2<Odom>,
    /// The navigation goal in odom.
    pub goal: Point2<Odom>,
    /// The vegetation-aware cost map `C_VA`, egocentric, for this pose.
    pub costmap: &'a Grid<f32>,
    /// The robot's body: what a motion sweeps, and how near a spot may lie to where it stands.
    pub body: Body,
    /// `costmap` without the unsafe spots this behaviour keeps
    /// ([`RecoveryBehavior::unsafe_spots`]), where the caller has it. Those spots mark
    /// grass the robot froze or was caught in, not solids: a caught robot with no other way
    /// out may step over one. `None` when the caller draws no spots of the behaviour's, or
    /// keeps no such map.
    pub without_own_spots: Option<&'a Grid<f32>>,
    /// Cells costing less than this are free or pliable (traversable); others are not.
    pub traversable_below: f32,
    /// The phenomenon that started the recovery.
    pub phenomenon: Phenomenon,
    /// The limit the behaviour's commands keep within, as a planner's do (`None`: none).
    /// vern-recovery's `RecoveryChain` applies it to every command its behaviours give.
    pub speed_limit: Option<&'a SpeedLimit>,
    /// The distance field of `costmap` at `traversable_below`, where the caller built one
    /// this cycle. `None`, or a field of another geometry or threshold: a behaviour that needs
    /// one computes it itself. It describes `costmap` only: a behaviour that reads
    /// `without_own_spots` instead computes that map's.
    pub distance: Option<&'a DistanceField>,
}

/// A place the robot should keep out of: a disc in odom that a cost map draws lethal (a spot
/// the robot froze, was caught or bumped at, or a remembered solid).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnsafeSpot {
    /// Centre, odom, m.
    pub at: Point2<Odom>,
    /// Radius of the lethal disc, m.
    pub radius: f64,
}

/// Why a recovery behaviour gave up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecoveryFailure {
    /// No remembered safe point is reachable through free or pliable cells.
    NoReachableSafePoint,
    /// Every candidate timed out.
    TimedOut,
    /// The behaviour cannot act on this robot (for example it needs sideways motion).
    Unsupported,
}

/// One step of a recovery behaviour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RecoveryStep {
    /// Drive with this command, robot frame.
    Command(Twist2),
    /// Recovered: planning may resume.
    Done,
    /// This behaviour does not apply here; a chain moves on to the next one.
    NotApplicable,
    /// The behaviour failed; the caller decides what comes next.
    Failed(RecoveryFailure),
}

/// One control cycle, as a recovery behaviour's monitor sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// Time, s (monotonic).
    pub time: f64,
    /// The robot's pose in odom.
    pub pose: Pose2<Odom>,
    /// The command sent this cycle.
    pub command: Twist2,
    /// The planner reported `V_r` empty this cycle.
    pub frozen: bool,
    /// The robot or simulator reported a collision this cycle.
    pub collided: bool,
}

/// A recovery behaviour, run while the robot is frozen, entrapped or after a collision.
///
/// A behaviour that watches the robot itself (as vern-recovery's chain does) overrides
/// [`observe`](RecoveryBehavior::observe), which a navigator calls every cycle it is not
/// recovering, and [`unsafe_spots`](RecoveryBehavior::unsafe_spots), whose spots the
/// navigator draws as lethal into the cost map. The provided methods detect nothing and
/// remember nothing, so a behaviour that is only told when to run needs `step` alone.
pub trait RecoveryBehavior: Send {
    /// Runs one cycle of the behaviour.
    ///
    /// # Errors
    /// Malformed input only (a NaN pose, a cost map that cannot be read); a failed recovery is
    /// `Ok(RecoveryStep::Failed(..))`.
    fn step(&mut self, request: &RecoveryRequest<'_>) -> Result<RecoveryStep>;

    /// A short name for logs and reports.
    fn name(&self) -> &str {
        "recovery"
    }

    /// Forgets the state of a recovery in progress.
    fn reset(&mut self) {}

    /// Forgets what the behaviour remembers in odom (safe points, unsafe spots) and any
    /// recovery in progress: the odom frame moved under it (an odometry reset), so those
    /// places are no longer where the robot was. The provided method only calls
    /// [`RecoveryBehavior::reset`], for a behaviour that remembers no place.
    fn forget_places(&mut self) {
        self.reset();
    }

    /// Feeds one navigation cycle while no recovery runs; returns the phenomenon that should
    /// start one, if any holds (the provided method detects nothing).
    fn observe(&mut self, _obs: &Observation) -> Option<Phenomenon> {
        None
    }

    /// The spots the robot should keep out of (the provided method remembers none).
    fn unsafe_spots(&self) -> &[UnsafeSpot] {
        &[]
    }

    /// `true` while a recovery is in progress (the provided method: never).
    fn is_recovering(&self) -> bool {
        false
    }
}
