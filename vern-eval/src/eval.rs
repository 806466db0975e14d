//! Closed-loop evaluation in the simulator: the methods on families of generated worlds, or the
//! paper's Table I on its scenarios.
//!
//! A trial puts a [`Navigator`] in a [`World`] (a world of a [`WorldFamily`], one of the
//! paper's four [`Scenario`]s, generated from a seed, or a world file) on the simulated legged
//! robot, with its lidar at 10 Hz and its camera at the classifier's rate, and runs it until
//! the robot reaches the goal, collides with a bush, tree or person, or runs out of time. A
//! slow touch of a trunk or bush is a bump: the robot is stopped, the navigator is told
//! ([`SensorFrame::collided`](vern_nav::SensorFrame::collided), as a legged robot's contact
//! sensing would), and the trial goes on. Every method
//! meets the same worlds, robot seeds and sensor noise in the same trial, so their results
//! compare pair by pair.
//!
//! The metrics, as `docs/design.md` defines them, over the trials of one method and target:
//! - success rate: trials that reached the goal without a collision;
//! - freezing rate: trials in which the robot was stuck or oscillated for more than
//!   [`EvalConfig::freeze_window`] seconds (its net displacement over that window stayed below
//!   [`EvalConfig::freeze_distance`]), or came no nearer to the goal for
//!   [`EvalConfig::give_up_after`] seconds (circling, or to and fro), which also ends the
//!   trial;
//! - collision rate: trials that ended in a collision (a person touched, or a trunk or bush
//!   at [`RobotConfig::collision_speed`](vern_sim::RobotConfig::collision_speed) or faster);
//! - bump rate: trials with at least one bump, and the contact speed: each trial's fastest
//!   contact, averaged over the trials with one;
//! - normalised trajectory length: path length over the straight distance from the start to
//!   the goal's tolerance circle (the shortest walk that succeeds), averaged over the
//!   successful trials;
//! - false positive rate: non-pliable tiles (bush, tree or person on at least a fifth of the
//!   tile, by the camera's true surfaces) that the classifier called grass, over all the
//!   non-pliable tiles it classified; `None` for a method without a classifier;
//! - the paper's false positive rate ([`TrialResult::obstacle_fpr`]): per trial, the
//!   non-pliable obstacles met that were predicted traversable over those met, averaged over
//!   the trials that met one.
//!
//! # Examples
//! One trial of VERN with the true tile classes in scenario 2:
//! ```no_run
//! use vern_eval::eval::{EvalConfig, Method, Target, run_trial};
//! let target = Target::scenario(2).ok_or("no scenario 2")?;
//! let trial = run_trial(&target, Method::VernOracle, 0, &EvalConfig::default(), None)?;
//! println!("{:?} after {:.1} s", trial.outcome, trial.time);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::path::Path;

use image::RgbImage;
use rayon::prelude::*;
use vern_classify::VegetationClassifier;
use vern_core::{Odom, Pose2, TileClassification, TileGrid, Twist2, VegetationClass};
use vern_planner::{DwaConfig, Sampling};
use vern_sim::{
    Camera, CameraConfig, CameraFrame, LabelRule, Lidar, LidarConfig, LidarScan, Light, Robot,
    RobotConfig, Scenario, SimRng, TopView, Track, TrackStyle, World, WorldFrame,
};

use crate::figure::{LegendEntry, Swatch, framed};
use vern_nav::{CameraInput, Navigator, NavigatorConfig, NavigatorError, SensorFrame, Status};

/// What can go wrong in an evaluation.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// An [`EvalConfig`] value breaks its constraint.
    #[error(transparent)]
    InvalidConfig(#[from] vern_core::ConfigViolation),
    /// The navigator refused its configuration or input.
    #[error(transparent)]
    Navigator(#[from] NavigatorError),
    /// The simulator refused its configuration or input.
    #[error(transparent)]
    Sim(#[from] vern_sim::SimError),
    /// A vern-core error (a tile grid that cannot cut the image, an image view).
    #[error(transparent)]
    Core(#[from] vern_core::Error),
    /// The planner's configuration is invalid.
    #[error(transparent)]
    Planner(#[from] vern_planner::PlannerError),
    /// A recovery behaviour's configuration is invalid.
    #[error(transparent)]
    Recovery(#[from] vern_recovery::RecoveryError),
    /// A method that needs the classifier was run without one.
    #[error("method {0} needs a classifier, and none was given")]
    NoClassifier(&'static str),
    /// A picture or a result file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// A picture could not be encoded or written.
    #[error("{path}: {source}")]
    Image {
        /// The file.
        path: String,
        /// Why.
        source: image::ImageError,
    },
    /// A trial record lacks this field, or holds the wrong kind of value in it.
    #[error("trial record: field {0:?} is missing or malformed")]
    Record(&'static str),
    /// A line of a `trials.jsonl` is not a trial record.
    #[error("line {line}: {reason}")]
    Line {
        /// The line's number, from 1.
        line: usize,
        /// Why.
        reason: String,
    },
    /// A shard that does not exist (`K/N` with `1 <= K <= N`).
    #[error("shard {index}/{count} does not exist: K/N needs 1 <= K <= N")]
    InvalidShard {
        /// K, from 1.
        index: usize,
        /// N.
        count: usize,
    },
}

/// A navigation method of Table I.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// The paper's DWA baseline ([`NavigatorConfig::dwa_baseline`]): DWA over `C_low`, every
    /// lidar return an obstacle, no recovery.
    Dwa,
    /// The paper's method as written ([`NavigatorConfig::paper`]): none of this project's
    /// additions ([`vern_nav::Addition`]).
    VernPaper,
    /// The paper's method with `h = 0` in clear(): the paper's "VERN w/o height estimation".
    PaperNoHeight,
    /// The paper's method without its recovery: the paper's "VERN w/o recovery behavior".
    PaperNoRecovery,
    /// VERN with `h = 0` in clear() (our ablation, of VERN-rs's default).
    VernNoHeight,
    /// VERN without the recovery behaviours (our ablation, of VERN-rs's default).
    VernNoRecovery,
    /// VERN: the paper's method and everything this project adds to it
    /// ([`NavigatorConfig::default`]).
    Vern,
    /// VERN with the true tile classes instead of the classifier's (the classifier's share of
    /// the gap to perfect perception).
    VernOracle,
    /// VERN with the holonomic `(vx, vy, w)` DWA.
    VernHolonomic,
}

impl Method {
    /// Every method, in Table I's order.
    pub const ALL: [Method; 9] = [
        Method::Dwa,
        Method::VernPaper,
        Method::PaperNoHeight,
        Method::PaperNoRecovery,
        Method::VernNoHeight,
        Method::VernNoRecovery,
        Method::Vern,
        Method::VernOracle,
        Method::VernHolonomic,
    ];

    /// The id used by `--methods` and the JSON.
    pub const fn id(self) -> &'static str {
        match self {
            Method::Dwa => "dwa",
            Method::VernPaper => "vern_paper",
            Method::PaperNoHeight => "paper_no_height",
            Method::PaperNoRecovery => "paper_no_recovery",
            Method::VernNoHeight => "vern_no_height",
            Method::VernNoRecovery => "vern_no_recovery",
            Method::Vern => "vern",
            Method::VernOracle => "vern_oracle",
            Method::VernHolonomic => "vern_holonomic",
        }
    }

    /// The method of an id.
    ///
    /// # Examples
    /// ```
    /// use vern_eval::eval::Method;
    /// assert_eq!(Method::parse("vern_oracle"), Some(Method::VernOracle));
    /// assert_eq!(Method::parse("nav2"), None);
    /// ```
    pub fn parse(id: &str) -> Option<Method> {
        Self::ALL.into_iter().find(|m| m.id() == id)
    }

    /// A name for tables.
    pub const fn label(self) -> &'static str {
        match self {
            Method::Dwa => "DWA",
            Method::VernPaper => "VERN as in the paper",
            Method::PaperNoHeight => "the paper's VERN without height",
            Method::PaperNoRecovery => "the paper's VERN without recovery",
            Method::VernNoHeight => "VERN without height",
            Method::VernNoRecovery => "VERN without recovery",
            Method::Vern => "VERN",
            Method::VernOracle => "VERN, true classes",
            Method::VernHolonomic => "VERN, holonomic",
        }
    }

    /// The colour of its trajectory in pictures.
    pub const fn color(self) -> [u8; 3] {
        match self {
            Method::Dwa => [230, 30, 30],
            Method::VernPaper => [30, 150, 40],
            Method::PaperNoHeight => [140, 200, 60],
            Method::PaperNoRecovery => [90, 110, 60],
            Method::VernNoHeight => [255, 150, 0],
            Method::VernNoRecovery => [170, 40, 200],
            Method::Vern => [20, 60, 240],
            Method::VernOracle => [0, 200, 230],
            Method::VernHolonomic => [20, 20, 20],
        }
    }

    /// `true` for the methods that run the classifier.
    pub const fn uses_classifier(self) -> bool {
        matches!(
            self,
            Method::VernPaper
                | Method::PaperNoHeight
                | Method::PaperNoRecovery
                | Method::VernNoHeight
                | Method::VernNoRecovery
                | Method::Vern
                | Method::VernHolonomic
        )
    }

    /// `true` for the methods that use the camera (the classifier or the true classes).
    pub const fn uses_camera(self) -> bool {
        !matches!(self, Method::Dwa)
    }
}

impl core::str::FromStr for Method {
    type Err = UnknownMethod;

    /// As [`Method::parse`], with an error that lists the methods.
    fn from_str(id: &str) -> Result<Self, Self::Err> {
        Method::parse(id.trim()).ok_or_else(|| UnknownMethod(id.to_owned()))
    }
}

/// An id that names no [`Method`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown method {0:?}; the methods are {methods}", methods = Method::ALL.map(Method::id).join(", "))]
pub struct UnknownMethod(pub String);

/// A family of generated worlds that [`Target::Family`] runs, one world a trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WorldFamily {
    /// The paper's four scenarios in turn (the world of seed `s` is scenario `s mod 4 + 1`, so
    /// a seed names its world whatever run it is part of): grass that
    /// hides no solid, bushes and a person beside it, trees in it.
    Paper,
    /// [`Family::Mixed`](vern_sim::Family::Mixed): the paper's vegetation composed at random,
    /// nothing buried.
    Mixed,
    /// [`Family::Occluded`](vern_sim::Family::Occluded): most worlds bury a bush or a person
    /// in grass that hides it.
    Occluded,
}

impl WorldFamily {
    /// Every family, in the order tables list them.
    pub const ALL: [WorldFamily; 3] = [
        WorldFamily::Paper,
        WorldFamily::Mixed,
        WorldFamily::Occluded,
    ];

    /// The name used by `--family` and the JSON.
    pub const fn name(self) -> &'static str {
        match self {
            WorldFamily::Paper => "paper",
            WorldFamily::Mixed => "mixed",
            WorldFamily::Occluded => "occluded",
        }
    }

    /// World `k` of the family from seed `seed + k`.
    pub fn generate(self, seed: u64, k: usize) -> World {
        let s = seed.wrapping_add(k as u64);
        match self {
            WorldFamily::Paper => {
                Scenario::ALL[(s % Scenario::ALL.len() as u64) as usize].generate(s)
            }
            WorldFamily::Mixed => vern_sim::Family::Mixed.generate(s),
            WorldFamily::Occluded => vern_sim::Family::Occluded.generate(s),
        }
    }
}

impl core::str::FromStr for WorldFamily {
    type Err = UnknownFamily;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        WorldFamily::ALL
            .into_iter()
            .find(|f| f.name() == name.trim())
            .ok_or_else(|| UnknownFamily(name.to_owned()))
    }
}

/// A name that is not `paper`, `mixed` or `occluded`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown world family {0:?}; the families are paper, mixed, occluded")]
pub struct UnknownFamily(pub String);

/// Where trials run: a paper scenario (a new world from each trial's seed), a family of
/// generated worlds (trial `k` on world `k`) or a fixed world.
#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    /// One of the paper's four scenarios.
    Scenario(Scenario),
    /// A family: trial `k` runs the family's world of seed `seed + k`
    /// ([`WorldFamily::generate`]).
    Family(WorldFamily),
    /// A world (from a file), the same in every trial; `name` names it in results.
    World {
        /// The name in tables and JSON (a file's name without its extension).
        name: String,
        /// The world.
        world: Box<World>,
    },
}

impl Target {
    /// Scenario `n` (1 to 4).
    pub fn scenario(n: u8) -> Option<Target> {
        Scenario::ALL
            .into_iter()
            .find(|s| s.number() == n)
            .map(Target::Scenario)
    }

    /// A world file, named by its file name without the extension.
    ///
    /// # Errors
    /// [`EvalError::Sim`] when the file cannot be read or is not a valid world.
    pub fn world_file(path: impl AsRef<Path>) -> Result<Target, EvalError> {
        let path = path.as_ref();
        let world = World::load(path)?;
        let name = path
            .file_stem()
            .map_or_else(|| world.name.clone(), |s| s.to_string_lossy().into_owned());
        Ok(Target::World {
            name,
            world: Box::new(world),
        })
    }

    /// The name in tables and JSON: `"1"` to `"4"`, the family's name, or the world's name.
    pub fn name(&self) -> String {
        match self {
            Target::Scenario(s) => s.number().to_string(),
            Target::Family(f) => f.name().to_owned(),
            Target::World { name, .. } => name.clone(),
        }
    }

    /// The family, for a [`Target::Family`].
    pub fn family(&self) -> Option<WorldFamily> {
        match self {
            Target::Family(f) => Some(*f),
            _ => None,
        }
    }

    /// The world of trial `trial` under `seed`, in its own season.
    pub fn world(&self, seed: u64, trial: usize) -> World {
        match self {
            Target::Scenario(s) => s.generate(self.trial_seed(seed, trial)),
            Target::Family(f) => f.generate(seed, trial),
            Target::World { world, .. } => (**world).clone(),
        }
    }

    /// The seed of trial `trial`, from which its robot and sensor noise derive (and the
    /// world, for a scenario or family): `1000 seed + trial` for a scenario or world file,
    /// `seed + trial` (the world's seed) for a family.
    pub fn trial_seed(&self, seed: u64, trial: usize) -> u64 {
        match self {
            Target::Family(_) => seed.wrapping_add(trial as u64),
            _ => seed.wrapping_mul(1000).wrapping_add(trial as u64),
        }
    }
}

/// How trials run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalConfig {
    /// Trials per method and target (default: `10`).
    pub trials: usize,
    /// The base seed (default: `1`).
    pub seed: u64,
    /// Control period and simulation step, s (default: `0.1`, 10 Hz).
    pub dt: f64,
    /// A trial ends unsuccessfully after this long, s (default: `90`).
    pub time_limit: f64,
    /// A trial also ends when the robot has come no nearer to the goal than before by
    /// `freeze_distance` for this long: it is going nowhere (stuck, circling, or walking to
    /// and fro), s (default: `30`; a recovery that walks back through a band of grass and
    /// tries again takes up to 20).
    pub give_up_after: f64,
    /// The freezing metric's window, s (default: `5`, the paper's).
    pub freeze_window: f64,
    /// Net displacement below which the robot counts as stuck over `freeze_window`, m
    /// (default: `0.25`).
    pub freeze_distance: f64,
    /// The classifier's period, s (default: `0.5`); the camera renders at this rate.
    pub classify_period: f64,
    /// Camera image size, px (default: 192 x 144: tiles of 96 x 72, as `make_dataset` cuts).
    pub camera_size: (u32, u32),
    /// Lidar azimuth steps a revolution (default: `900`, 0.4 degrees).
    pub lidar_azimuths: usize,
    /// The tile grid the image is cut into (default: 2 x 2 quadrants, the paper's).
    pub tiles: TileGrid,
    /// Which tiles the classifier is scored on, and their true class: the rule `make_dataset`
    /// labels its tiles by (default [`LabelRule::default`]).
    pub label: LabelRule,
    /// The season every world is shown in; `None` keeps each world's own (a generated world
    /// is summer) (default: `None`).
    pub season: Option<vern_sim::Season>,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            trials: 10,
            seed: 1,
            dt: 0.1,
            time_limit: 90.0,
            give_up_after: 30.0,
            freeze_window: 5.0,
            freeze_distance: 0.25,
            classify_period: 0.5,
            camera_size: (192, 144),
            lidar_azimuths: 900,
            tiles: TileGrid::QUADRANTS,
            label: LabelRule::default(),
            season: None,
        }
    }
}

impl EvalConfig {
    /// The most control steps a trial may take (`time_limit / dt`): ten days at 10 Hz.
    pub const MAX_STEPS: f64 = 1e7;

    /// Checks every field.
    ///
    /// # Errors
    /// [`EvalError::InvalidConfig`] naming the first time that is not finite and positive,
    /// no trials, or a time limit of more than [`EvalConfig::MAX_STEPS`] steps.
    pub fn validate(&self) -> Result<(), EvalError> {
        use vern_core::{ConfigViolation, require_positive};
        for (field, v) in [
            ("dt", self.dt),
            ("time_limit", self.time_limit),
            ("give_up_after", self.give_up_after),
            ("freeze_window", self.freeze_window),
            ("freeze_distance", self.freeze_distance),
            ("classify_period", self.classify_period),
        ] {
            require_positive(field, v)?;
        }
        if self.trials == 0 {
            return Err(ConfigViolation::new("trials", 0.0, "must be at least 1").into());
        }
        if self.time_limit / self.dt > Self::MAX_STEPS {
            return Err(ConfigViolation::new(
                "time_limit",
                self.time_limit,
                "must be at most 1e7 steps of dt",
            )
            .into());
        }
        Ok(())
    }
}

/// How a trial ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// At the goal.
    Reached,
    /// Touched a bush, tree or person.
    Collision,
    /// Out of time.
    TimedOut,
    /// No nearer to the goal for [`EvalConfig::give_up_after`] seconds.
    Stuck,
}

impl Outcome {
    /// A short name.
    pub const fn name(self) -> &'static str {
        match self {
            Outcome::Reached => "reached",
            Outcome::Collision => "collision",
            Outcome::TimedOut => "timed_out",
            Outcome::Stuck => "stuck",
        }
    }
}

/// How a trial ended by the paper's rule (its Table I): a success reaches the goal without any
/// contact with a bush, tree or person; a collision is any such contact (one of our bumps
/// included); freezing is every other end (the robot never got there). The three add up to
/// every trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PaperOutcome {
    /// Reached, touching nothing non-pliable.
    Success,
    /// Touched a non-pliable obstacle, at any speed.
    Collision,
    /// Ended short of the goal without a contact.
    Freezing,
}

impl PaperOutcome {
    /// A short name.
    pub const fn name(self) -> &'static str {
        match self {
            PaperOutcome::Success => "success",
            PaperOutcome::Collision => "collision",
            PaperOutcome::Freezing => "freezing",
        }
    }
}

/// One trial's record.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialResult {
    /// The method.
    pub method: Method,
    /// The target's name.
    pub target: String,
    /// The trial's index.
    pub trial: usize,
    /// How it ended.
    pub outcome: Outcome,
    /// Stuck or oscillating for more than the freezing window at least once.
    pub froze: bool,
    /// When the first such window began, s: where to look in a replay of the trial.
    pub froze_at: Option<f64>,
    /// Simulated time at the end, s.
    pub time: f64,
    /// Path walked, m.
    pub path_length: f64,
    /// The nearest the robot came to the goal, m.
    pub closest: f64,
    /// Straight distance from the start to the goal's tolerance circle, m.
    pub straight: f64,
    /// The path in the world frame, one point a cycle.
    pub path: Vec<[f64; 2]>,
    /// Where it collided, world frame.
    pub collision_at: Option<[f64; 2]>,
    /// What it collided with (bush, tree or person), and whether grass hid that object
    /// ([`World::buried`](vern_sim::World::buried) at [`vern_sim::SENSOR_HEIGHT`]).
    pub collision_with: Option<(vern_sim::Surface, bool)>,
    /// Non-pliable tiles classified.
    pub npv_tiles: usize,
    /// Of those, classified as grass.
    pub npv_as_pv: usize,
    /// Grass tiles (less than a fifth bush, tree or person, some grass) classified.
    pub pv_tiles: usize,
    /// Of those, classified as bush or tree: a false wall.
    pub pv_as_npv: usize,
    /// Recoveries the navigator started.
    pub recoveries: usize,
    /// Cycles the planner was frozen.
    pub frozen_cycles: usize,
    /// Times the simulated robot was caught by grass.
    pub entrapments: usize,
    /// Bumps: slow contacts with a trunk or bush that stopped the robot without ending the
    /// trial.
    pub bumps: usize,
    /// The fastest contact with a solid (a bump or the collision), m/s; `None` without one.
    pub contact_speed: Option<f64>,
    /// The family of the trial's world, for a [`Target::Family`].
    pub family: Option<WorldFamily>,
    /// The trial's seed ([`Target::trial_seed`]): for a family, the world's.
    pub world_seed: u64,
    /// The speed of every contact with a solid, in order (the bumps, then the collision that
    /// ended the trial, if one did), m/s.
    pub contacts: Vec<f64>,
    /// Whether the world has a free way around its grass
    /// ([`World::free_way`](vern_sim::World::free_way) at
    /// [`FREE_WAY_CLEARANCE`](vern_sim::FREE_WAY_CLEARANCE) and
    /// [`FREE_WAY_MARGIN`](vern_sim::FREE_WAY_MARGIN)); `None` outside a family.
    pub free_way: Option<bool>,
    /// Whether a solid is buried in grass that hides it from the sensors
    /// ([`World::buried`](vern_sim::World::buried) at [`vern_sim::SENSOR_HEIGHT`]).
    pub buried: bool,
    /// Non-pliable obstacles met: bushes, trees and people that filled most of the solid
    /// pixels of a non-pliable tile the classifier (or the true classes) labelled.
    pub solids_met: usize,
    /// Of those, the ones predicted traversable: labelled grass in more than half of the tiles
    /// they filled.
    pub solids_as_pv: usize,
    /// The labelled tiles that [`EvalConfig::label`] gives a true class,
    /// `confusion[true][predicted]` in [`VegetationClass::index`] order.
    pub confusion: [[usize; VegetationClass::COUNT]; VegetationClass::COUNT],
    /// Where each bump happened, world frame, in order.
    pub bumps_at: Vec<[f64; 2]>,
    /// Every freeze, `[start, end]` s: the union of the freezing windows in which the robot
    /// moved less than the freezing distance, and the stretch without progress before a
    /// trial was given up.
    pub freezes: Vec<[f64; 2]>,
    /// Every stretch the navigator was recovering, `[start, end]` s.
    pub recovering: Vec<[f64; 2]>,
}

impl TrialResult {
    /// `true` when the trial reached the goal (our rule: bumps allowed).
    pub fn success(&self) -> bool {
        self.outcome == Outcome::Reached
    }

    /// How the trial ended by the paper's rule.
    pub fn paper_outcome(&self) -> PaperOutcome {
        if self.outcome == Outcome::Collision || self.bumps > 0 {
            PaperOutcome::Collision
        } else if self.outcome == Outcome::Reached {
            PaperOutcome::Success
        } else {
            PaperOutcome::Freezing
        }
    }

    /// The paper's false positive rate of this trial: the non-pliable obstacles met that were
    /// predicted traversable over those met; `None` when it met none.
    pub fn obstacle_fpr(&self) -> Option<f64> {
        (self.solids_met > 0).then(|| self.solids_as_pv as f64 / self.solids_met as f64)
    }

    /// The classifier's accuracy on the tiles of this trial that had a true class; `None`
    /// without such a tile.
    pub fn accuracy(&self) -> Option<f64> {
        let total: usize = self.confusion.iter().flatten().sum();
        let right: usize = (0..VegetationClass::COUNT)
            .map(|k| self.confusion[k][k])
            .sum();
        (total > 0).then(|| right as f64 / total as f64)
    }

    /// The share of this trial's non-pliable tiles classified as grass; `None` without one.
    pub fn tile_fpr(&self) -> Option<f64> {
        (self.npv_tiles > 0).then(|| self.npv_as_pv as f64 / self.npv_tiles as f64)
    }

    /// The JSON record of one trial, one line of `trials.jsonl`: every field but the path,
    /// by name (`method` and `family` by their ids, `outcome` and `paper_outcome` by
    /// [`Outcome::name`] and [`PaperOutcome::name`], `collision_with` as the surface's name
    /// and `buried_collision`), with the derived `accuracy`, `tile_fpr` and `obstacle_fpr`;
    /// the optional ones are `null` when undefined. [`TrialResult::from_json`] reads it back.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "method": self.method.id(),
            "target": self.target,
            "trial": self.trial,
            "family": self.family.map(WorldFamily::name),
            "world_seed": self.world_seed,
            "outcome": self.outcome.name(),
            "paper_outcome": self.paper_outcome().name(),
            "froze": self.froze,
            "froze_at": self.froze_at,
            "time": self.time,
            "path_length": self.path_length,
            "straight": self.straight,
            "closest": self.closest,
            "recoveries": self.recoveries,
            "frozen_cycles": self.frozen_cycles,
            "entrapments": self.entrapments,
            "bumps": self.bumps,
            "contacts": self.contacts,
            "contact_speed": self.contact_speed,
            "collision_at": self.collision_at,
            "collision_with": self.collision_with.map(|(s, _)| surface_name(s)),
            "buried_collision": self.collision_with.map(|(_, hidden)| hidden),
            "free_way": self.free_way,
            "buried": self.buried,
            "npv_tiles": self.npv_tiles,
            "npv_as_pv": self.npv_as_pv,
            "pv_tiles": self.pv_tiles,
            "pv_as_npv": self.pv_as_npv,
            "solids_met": self.solids_met,
            "solids_as_pv": self.solids_as_pv,
            "confusion": self.confusion,
            "bumps_at": self.bumps_at,
            "freezes": self.freezes,
            "recovering": self.recovering,
            "accuracy": self.accuracy(),
            "tile_fpr": self.tile_fpr(),
            "obstacle_fpr": self.obstacle_fpr(),
        })
    }

    /// Reads a record of [`TrialResult::to_json`] back (the path is not kept: empty).
    ///
    /// # Errors
    /// [`EvalError::Record`] naming the first field that is missing or of the wrong kind.
    pub fn from_json(v: &serde_json::Value) -> Result<TrialResult, EvalError> {
        use serde_json::Value;
        let bad = |field: &'static str| EvalError::Record(field);
        let get = |k: &'static str| v.get(k).ok_or(bad(k));
        let uint = |k: &'static str| {
            get(k)?
                .as_u64()
                .and_then(|n| usize::try_from(n).ok())
                .ok_or(bad(k))
        };
        let float = |k: &'static str| get(k)?.as_f64().ok_or(bad(k));
        let opt_float = |k: &'static str| match get(k)? {
            Value::Null => Ok::<_, EvalError>(None),
            x => x.as_f64().map(Some).ok_or(bad(k)),
        };
        let boolean = |k: &'static str| get(k)?.as_bool().ok_or(bad(k));
        let text = |k: &'static str| get(k)?.as_str().ok_or(bad(k));
        let point = |k: &'static str| match get(k)? {
            Value::Null => Ok::<_, EvalError>(None),
            x => {
                let a = x.as_array().filter(|a| a.len() == 2).ok_or(bad(k))?;
                Ok(Some([
                    a[0].as_f64().ok_or(bad(k))?,
                    a[1].as_f64().ok_or(bad(k))?,
                ]))
            }
        };
        // Pairs of numbers; records written before these fields existed have none.
        let pairs = |k: &'static str| match v.get(k) {
            None => Ok::<_, EvalError>(Vec::new()),
            Some(x) => x
                .as_array()
                .ok_or(bad(k))?
                .iter()
                .map(|p| {
                    let a = p.as_array().filter(|a| a.len() == 2).ok_or(bad(k))?;
                    Ok([a[0].as_f64().ok_or(bad(k))?, a[1].as_f64().ok_or(bad(k))?])
                })
                .collect(),
        };
        let method = Method::parse(text("method")?).ok_or(bad("method"))?;
        let outcome = match text("outcome")? {
            "reached" => Outcome::Reached,
            "collision" => Outcome::Collision,
            "timed_out" => Outcome::TimedOut,
            "stuck" => Outcome::Stuck,
            _ => return Err(bad("outcome")),
        };
        let family = match get("family")? {
            Value::Null => None,
            x => Some(
                x.as_str()
                    .and_then(|n| n.parse::<WorldFamily>().ok())
                    .ok_or(bad("family"))?,
            ),
        };
        let collision_with = match get("collision_with")? {
            Value::Null => None,
            x => {
                let surface = x
                    .as_str()
                    .and_then(parse_surface)
                    .ok_or(bad("collision_with"))?;
                Some((surface, boolean("buried_collision")?))
            }
        };
        let free_way = match get("free_way")? {
            Value::Null => None,
            x => Some(x.as_bool().ok_or(bad("free_way"))?),
        };
        let contacts = get("contacts")?
            .as_array()
            .ok_or(bad("contacts"))?
            .iter()
            .map(|x| x.as_f64().ok_or(bad("contacts")))
            .collect::<Result<Vec<f64>, EvalError>>()?;
        let mut confusion = [[0usize; VegetationClass::COUNT]; VegetationClass::COUNT];
        let rows = get("confusion")?.as_array().ok_or(bad("confusion"))?;
        if rows.len() != VegetationClass::COUNT {
            return Err(bad("confusion"));
        }
        for (row, r) in confusion.iter_mut().zip(rows) {
            let r = r.as_array().filter(|r| r.len() == VegetationClass::COUNT);
            for (cell, x) in row.iter_mut().zip(r.ok_or(bad("confusion"))?) {
                *cell = x
                    .as_u64()
                    .and_then(|n| usize::try_from(n).ok())
                    .ok_or(bad("confusion"))?;
            }
        }
        Ok(TrialResult {
            method,
            target: text("target")?.to_owned(),
            trial: uint("trial")?,
            outcome,
            froze: boolean("froze")?,
            froze_at: opt_float("froze_at")?,
            time: float("time")?,
            path_length: float("path_length")?,
            closest: float("closest")?,
            straight: float("straight")?,
            path: Vec::new(),
            collision_at: point("collision_at")?,
            collision_with,
            npv_tiles: uint("npv_tiles")?,
            npv_as_pv: uint("npv_as_pv")?,
            pv_tiles: uint("pv_tiles")?,
            pv_as_npv: uint("pv_as_npv")?,
            recoveries: uint("recoveries")?,
            frozen_cycles: uint("frozen_cycles")?,
            entrapments: uint("entrapments")?,
            bumps: uint("bumps")?,
            contact_speed: opt_float("contact_speed")?,
            family,
            world_seed: get("world_seed")?.as_u64().ok_or(bad("world_seed"))?,
            contacts,
            free_way,
            buried: boolean("buried")?,
            solids_met: uint("solids_met")?,
            solids_as_pv: uint("solids_as_pv")?,
            confusion,
            bumps_at: pairs("bumps_at")?,
            freezes: pairs("freezes")?,
            recovering: pairs("recovering")?,
        })
    }
}

/// The lower-case name of a surface, as the records write it.
fn surface_name(s: vern_sim::Surface) -> String {
    format!("{s:?}").to_lowercase()
}

/// The surface a record names ([`surface_name`]).
fn parse_surface(name: &str) -> Option<vern_sim::Surface> {
    vern_sim::Surface::ALL
        .into_iter()
        .find(|&s| surface_name(s) == name)
}

/// Every trial as JSON lines ([`TrialResult::to_json`]), one record a line: `trials.jsonl`.
pub fn trials_jsonl(results: &[TrialResult]) -> String {
    let mut out = String::new();
    for r in results {
        out.push_str(&r.to_json().to_string());
        out.push('\n');
    }
    out
}

/// Reads `trials.jsonl` text back ([`trials_jsonl`]); blank lines are skipped.
///
/// # Errors
/// [`EvalError::Line`] with the line's number (from 1) for a line that is not a record.
pub fn parse_trials_jsonl(text: &str) -> Result<Vec<TrialResult>, EvalError> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            let v: serde_json::Value = serde_json::from_str(l).map_err(|e| EvalError::Line {
                line: i + 1,
                reason: e.to_string(),
            })?;
            TrialResult::from_json(&v).map_err(|e| EvalError::Line {
                line: i + 1,
                reason: e.to_string(),
            })
        })
        .collect()
}

/// The Wilson score interval of `k` successes in `n` trials at 95 % (z = 1.96), as
/// `(low, high)`; `(0, 1)` for no trials.
///
/// # Examples
/// ```
/// let (lo, hi) = vern_eval::eval::wilson(9, 10);
/// assert!((lo - 0.596).abs() < 1e-3 && (hi - 0.982).abs() < 1e-3);
/// assert_eq!(vern_eval::eval::wilson(0, 0), (0.0, 1.0));
/// ```
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.96f64;
    let (nf, p) = (n as f64, k as f64 / n as f64);
    let denom = 1.0 + z * z / nf;
    let centre = (p + z * z / (2.0 * nf)) / denom;
    let half = z * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The two-sided exact McNemar test of a paired comparison: the probability, were neither run
/// better, of discordant pairs at least as uneven as `only_a` worlds that only run A got right
/// against `only_b` that only run B did (a binomial test of the discordant pairs at one half).
/// 1 when there is no discordant pair.
///
/// # Examples
/// ```
/// use vern_eval::eval::mcnemar_exact;
/// assert_eq!(mcnemar_exact(0, 0), 1.0);
/// assert!((mcnemar_exact(6, 0) - 0.03125).abs() < 1e-12); // 2 x 0.5^6
/// assert!((mcnemar_exact(1, 4) - 0.375).abs() < 1e-12);
/// assert_eq!(mcnemar_exact(3, 7), mcnemar_exact(7, 3));
/// ```
pub fn mcnemar_exact(only_a: usize, only_b: usize) -> f64 {
    let n = only_a + only_b;
    let k = only_a.min(only_b);
    // P(X <= k) for X ~ Binomial(n, 1/2), summed in logs so that large n does not underflow.
    let ln_half_n = -(n as f64) * core::f64::consts::LN_2;
    let mut ln_choose = 0.0f64;
    let mut tail = 0.0f64;
    for i in 0..=k {
        if i > 0 {
            ln_choose += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_choose + ln_half_n).exp();
    }
    (2.0 * tail).min(1.0)
}

/// One row of Table I: a method on a target over its trials.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// The method.
    pub method: Method,
    /// The target's name.
    pub scenario: String,
    /// Trials run.
    pub trials: usize,
    /// Share of trials that reached the goal.
    pub success_rate: f64,
    /// Share of trials that froze.
    pub freezing_rate: f64,
    /// Share of trials that ended in a collision.
    pub collision_rate: f64,
    /// Share of trials with at least one bump.
    pub bump_rate: f64,
    /// The fastest contact of a trial (m/s), averaged over the trials with one; `None`
    /// without one.
    pub contact_speed: Option<f64>,
    /// Mean path length over straight distance, successful trials; `None` without one.
    pub norm_traj_length: Option<f64>,
    /// Non-pliable tiles called grass over non-pliable tiles classified; `None` without a
    /// classifier or without a non-pliable tile.
    pub fpr: Option<f64>,
    /// The family's name, for a [`Target::Family`].
    pub family: Option<&'static str>,
    /// Trials that reached the goal.
    pub successes: usize,
    /// Trials that froze.
    pub freezes: usize,
    /// The paper's false positive rate: each trial's [`TrialResult::obstacle_fpr`], averaged
    /// over the trials that met a non-pliable obstacle; `None` without a classifier or
    /// without such a trial.
    pub obstacle_fpr: Option<f64>,
    /// Trials that ended in a collision.
    pub collisions: usize,
    /// Trials with at least one bump.
    pub bumped: usize,
    /// Trials by the paper's rule ([`TrialResult::paper_outcome`]): successes, collisions
    /// and freezes, which add up to `trials`.
    pub paper: PaperCounts,
}

/// A summary's trials counted by the paper's rule ([`PaperOutcome`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct PaperCounts {
    /// Reached without touching anything non-pliable.
    pub successes: usize,
    /// Touched a non-pliable obstacle.
    pub collisions: usize,
    /// Ended short of the goal without a contact.
    pub freezes: usize,
}

impl Summary {
    /// The summary of `trials` (all of one method and target; empty gives zero rates).
    pub fn of(method: Method, scenario: &str, trials: &[&TrialResult]) -> Summary {
        let n = trials.len();
        let rate =
            |f: &dyn Fn(&TrialResult) -> bool| share(trials.iter().filter(|t| f(t)).count(), n);
        let ok: Vec<f64> = trials
            .iter()
            .filter(|t| t.success())
            .map(|t| t.path_length / t.straight.max(1e-9))
            .collect();
        let (npv, fp) = trials
            .iter()
            .fold((0, 0), |(a, b), t| (a + t.npv_tiles, b + t.npv_as_pv));
        let labels = method.uses_classifier() || method == Method::VernOracle;
        let per_trial: Vec<f64> = trials.iter().filter_map(|t| t.obstacle_fpr()).collect();
        let paper = |o: PaperOutcome| trials.iter().filter(|t| t.paper_outcome() == o).count();
        Summary {
            collisions: trials
                .iter()
                .filter(|t| t.outcome == Outcome::Collision)
                .count(),
            bumped: trials.iter().filter(|t| t.bumps > 0).count(),
            paper: PaperCounts {
                successes: paper(PaperOutcome::Success),
                collisions: paper(PaperOutcome::Collision),
                freezes: paper(PaperOutcome::Freezing),
            },
            family: trials.first().and_then(|t| t.family).map(WorldFamily::name),
            successes: trials.iter().filter(|t| t.success()).count(),
            freezes: trials.iter().filter(|t| t.froze).count(),
            obstacle_fpr: (labels && !per_trial.is_empty())
                .then(|| per_trial.iter().sum::<f64>() / per_trial.len() as f64),
            method,
            scenario: scenario.to_owned(),
            trials: n,
            success_rate: rate(&|t| t.success()),
            freezing_rate: rate(&|t| t.froze),
            collision_rate: rate(&|t| t.outcome == Outcome::Collision),
            bump_rate: rate(&|t| t.bumps > 0),
            contact_speed: {
                let v: Vec<f64> = trials.iter().filter_map(|t| t.contact_speed).collect();
                (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
            },
            norm_traj_length: (!ok.is_empty()).then(|| ok.iter().sum::<f64>() / ok.len() as f64),
            fpr: labels
                .then_some(())
                .filter(|_| npv > 0)
                .map(|_| fp as f64 / npv as f64),
        }
    }

    /// The JSON record: `{"method", "scenario", "family", "trials", "success_rate",
    /// "success_ci", "freezing_rate", "freezing_ci", "collision_rate", "collision_ci",
    /// "bump_rate", "bump_ci", "paper_success_rate", "paper_success_ci",
    /// "paper_freezing_rate", "paper_freezing_ci", "paper_collision_rate",
    /// "paper_collision_ci", "contact_speed", "norm_traj_length", "fpr", "obstacle_fpr"}`: the
    /// `_ci` pairs are the rates' 95 % Wilson intervals, the `paper_` rates count by the
    /// paper's rule ([`PaperOutcome`]), and `family`, `contact_speed`, `norm_traj_length` and
    /// the FPRs are `null` when undefined.
    pub fn to_json(&self) -> serde_json::Value {
        let ci = |k| {
            let (lo, hi) = wilson(k, self.trials);
            [lo, hi]
        };
        serde_json::json!({
            "method": self.method.id(),
            "scenario": self.scenario,
            "family": self.family,
            "success_ci": ci(self.successes),
            "freezing_ci": ci(self.freezes),
            "collision_ci": ci(self.collisions),
            "bump_ci": ci(self.bumped),
            "paper_success_rate": share(self.paper.successes, self.trials),
            "paper_success_ci": ci(self.paper.successes),
            "paper_freezing_rate": share(self.paper.freezes, self.trials),
            "paper_freezing_ci": ci(self.paper.freezes),
            "paper_collision_rate": share(self.paper.collisions, self.trials),
            "paper_collision_ci": ci(self.paper.collisions),
            "obstacle_fpr": self.obstacle_fpr,
            "trials": self.trials,
            "success_rate": self.success_rate,
            "freezing_rate": self.freezing_rate,
            "collision_rate": self.collision_rate,
            "bump_rate": self.bump_rate,
            "contact_speed": self.contact_speed,
            "norm_traj_length": self.norm_traj_length,
            "fpr": self.fpr,
        })
    }
}

/// `k` of `n` as a share (0 when `n` is 0).
fn share(k: usize, n: usize) -> f64 {
    if n == 0 { 0.0 } else { k as f64 / n as f64 }
}

/// Every summary as one JSON array, pretty-printed.
pub fn summaries_json(summaries: &[Summary]) -> String {
    let v: Vec<serde_json::Value> = summaries.iter().map(Summary::to_json).collect();
    serde_json::to_string_pretty(&v).unwrap_or_else(|_| "[]".to_owned())
}

/// Table I in markdown, both rules side by side: one row a method and target, with the rates
/// (%) and their 95 % Wilson intervals. By the paper's rule ([`PaperOutcome`]): success,
/// freezing and collision, which add up to 100. By ours: success with bumps allowed, trials
/// that froze at some point, collisions (the contacts that ended a trial) and trials with a
/// bump. Then the normalised trajectory length and the false positive rate by tiles and as the
/// paper defines it (per trial, by obstacles).
pub fn markdown_table(summaries: &[Summary]) -> String {
    let mut targets: Vec<&str> = Vec::new();
    let mut methods: Vec<Method> = Vec::new();
    for s in summaries {
        if !targets.contains(&s.scenario.as_str()) {
            targets.push(&s.scenario);
        }
        if !methods.contains(&s.method) {
            methods.push(s.method);
        }
    }
    let mut out = String::from(
        "| method | worlds | trials | paper: success % | paper: freezing % | paper: collision % | ours: success % | ours: froze % | ours: collision % | ours: bump % | norm. length | FPR, tiles | FPR, paper |\n",
    );
    out.push_str(
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for m in &methods {
        for t in &targets {
            let Some(s) = summaries
                .iter()
                .find(|s| s.method == *m && s.scenario == *t)
            else {
                continue;
            };
            let opt = |v: Option<f64>, p: usize| v.map_or("–".to_owned(), |v| format!("{v:.p$}"));
            let with_ci = |k: usize| {
                let (lo, hi) = wilson(k, s.trials);
                let rate = share(k, s.trials);
                format!("{:.0} ({:.0}-{:.0})", 100.0 * rate, 100.0 * lo, 100.0 * hi)
            };
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                m.label(),
                t,
                s.trials,
                with_ci(s.paper.successes),
                with_ci(s.paper.freezes),
                with_ci(s.paper.collisions),
                with_ci(s.successes),
                with_ci(s.freezes),
                with_ci(s.collisions),
                with_ci(s.bumped),
                opt(s.norm_traj_length, 2),
                opt(s.fpr, 2),
                opt(s.obstacle_fpr, 2),
            ));
        }
    }
    out
}

/// The transform from the world frame into odom, whose origin is the world's start pose.
fn world_to_odom(start: Pose2<WorldFrame>) -> vern_core::Transform2<WorldFrame, Odom> {
    vern_core::Transform2::<Odom, WorldFrame>::new(start.x, start.y, start.yaw).inverse()
}

/// The true class of each tile, from the camera's per-pixel surfaces: bush or tree when those
/// (or a person, taken as a tree) fill a fifth of the tile, else the grass that shows more; a
/// tile that shows no grass is a bush or tree if it shows any of one (the obstacle its
/// footprint holds is that one), and sparse grass if it shows only bare ground (whatever the
/// lidar sees there, the camera does not show it).
fn oracle_tiles(truth: &[vern_sim::TileTruth], out: &mut Vec<TileClassification>) {
    use vern_sim::Surface;
    out.clear();
    out.extend(truth.iter().map(|t| {
        let class = t.class().unwrap_or_else(|| {
            let c = |s: Surface| t.counts[s.index()];
            if c(Surface::Bush) > c(Surface::Tree) + c(Surface::Person) {
                VegetationClass::Bush
            } else if c(Surface::Tree) + c(Surface::Person) > 0 {
                VegetationClass::Tree
            } else {
                VegetationClass::SparseGrass
            }
        });
        TileClassification::certain(class)
    }));
}

/// The simulated lidar and camera of `cfg`'s trials.
///
/// # Errors
/// The simulator's, for a lidar or camera size it refuses.
pub fn sensors(cfg: &EvalConfig) -> Result<(Lidar, Camera), EvalError> {
    let lidar = Lidar::new(LidarConfig {
        azimuths: cfg.lidar_azimuths,
        ..LidarConfig::default()
    })?;
    let camera =
        Camera::new(CameraConfig::default().resized(cfg.camera_size.0, cfg.camera_size.1))?;
    Ok((lidar, camera))
}

/// The navigator of `method`, with `classifier` for the methods that use one.
///
/// # Errors
/// [`EvalError::NoClassifier`] when the method needs a classifier and none is given; the
/// navigator's and planner's configuration errors.
pub fn navigator_for(
    method: Method,
    classifier: Option<&VegetationClassifier>,
    cfg: &EvalConfig,
) -> Result<Navigator, EvalError> {
    let navigator = Navigator::standard(navigator_config_for(method, cfg))?;
    Ok(if method.uses_classifier() {
        let classifier = classifier.ok_or(EvalError::NoClassifier(method.id()))?;
        navigator.with_classifier(Box::new(classifier.clone()))
    } else {
        navigator
    })
}

/// The navigator's configuration of `method` under `cfg`: its preset
/// ([`NavigatorConfig::paper`], [`NavigatorConfig::dwa_baseline`] or the default), the
/// ablation's one change, and the evaluation's clock and tiles.
pub fn navigator_config_for(method: Method, cfg: &EvalConfig) -> NavigatorConfig {
    let mut nav = match method {
        Method::Dwa => NavigatorConfig::dwa_baseline(),
        Method::VernPaper | Method::PaperNoHeight | Method::PaperNoRecovery => {
            NavigatorConfig::paper()
        }
        _ => NavigatorConfig::default(),
    };
    match method {
        Method::VernNoHeight | Method::PaperNoHeight => nav.vegetation.use_height = false,
        Method::VernNoRecovery | Method::PaperNoRecovery => nav.recovery = None,
        Method::VernHolonomic => {
            nav.planner = DwaConfig {
                // 7 x 15 x 7 samples: the holonomic window's extra axis at a planning cost
                // near the unicycle form's.
                sampling: Sampling::Count { v: 7, w: 15, vy: 7 },
                ..DwaConfig::spot_holonomic()
            }
        }
        _ => {}
    }
    // The evaluation's own clock and camera.
    nav.planner.control_period = cfg.dt;
    nav.classify_period = cfg.classify_period;
    nav.tiles = cfg.tiles;
    nav
}

/// The SHA-256 of the file at `path`, in lower-case hex (as `sha256sum` prints it): the
/// digest of the weights a run used.
///
/// # Errors
/// [`EvalError::Io`] when the file cannot be read.
pub fn file_sha256(path: &std::path::Path) -> Result<String, EvalError> {
    use sha2::Digest;
    let bytes = std::fs::read(path).map_err(|source| EvalError::Io {
        path: path.display().to_string(),
        source,
    })?;
    let digest = sha2::Sha256::digest(&bytes);
    Ok(digest.iter().map(|b| format!("{b:02x}")).collect())
}

/// One control cycle of a trial, as [`run_trial_observed`] shows it.
#[derive(Debug)]
pub struct TrialCycle<'a> {
    /// Simulated time, s.
    pub time: f64,
    /// The robot's pose in the world.
    pub pose: Pose2<WorldFrame>,
    /// The same pose in odom, as the navigator got it.
    pub odom_pose: Pose2<Odom>,
    /// The measured velocity the navigator got, robot frame.
    pub velocity: Twist2,
    /// The goal in odom.
    pub goal: vern_core::Point2<Odom>,
    /// The lidar scan the navigator got: robot-frame points, ring-major, NaN for no return.
    pub cloud: &'a [[f32; 3]],
    /// Rings of `cloud`.
    pub rings: usize,
    /// The world.
    pub world: &'a World,
    /// The navigator after its step (cost maps, tiles, planner, recovery).
    pub navigator: &'a Navigator,
    /// What the step returned.
    pub output: vern_nav::StepOutput,
    /// The camera's true tile contents, on cycles the camera rendered (else empty).
    pub truth: &'a [vern_sim::TileTruth],
    /// The camera image, on cycles it rendered.
    pub image: Option<&'a CameraFrame>,
}

/// Runs trial `trial` of `method` on `target`.
///
/// # Errors
/// As [`navigator_for`]; simulator and navigator errors on the way (none on valid worlds).
pub fn run_trial(
    target: &Target,
    method: Method,
    trial: usize,
    cfg: &EvalConfig,
    classifier: Option<&VegetationClassifier>,
) -> Result<TrialResult, EvalError> {
    run_trial_observed(target, method, trial, cfg, classifier, &mut |_| {})
}

/// As [`run_trial`], calling `observe` after every navigator step (to draw or log a trial).
///
/// # Errors
/// As [`run_trial`].
pub fn run_trial_observed(
    target: &Target,
    method: Method,
    trial: usize,
    cfg: &EvalConfig,
    classifier: Option<&VegetationClassifier>,
    observe: &mut dyn FnMut(&TrialCycle<'_>),
) -> Result<TrialResult, EvalError> {
    let mut nav = navigator_for(method, classifier, cfg)?;
    run_trial_with(target, method, trial, cfg, &mut nav, observe)
}

/// As [`run_trial_observed`], driven by `nav` (which must be `method`'s navigator, run on
/// `cfg`'s clock and tiles: [`navigator_for`]'s, or one that drove earlier trials). The
/// navigator is [`Navigator::reset`] first, so it starts the trial with no memory of odom,
/// but what it keeps across resets (its experience) it brings along: a robot that walks one
/// world after another.
///
/// # Errors
/// As [`run_trial`].
pub fn run_trial_with(
    target: &Target,
    method: Method,
    trial: usize,
    cfg: &EvalConfig,
    nav: &mut Navigator,
    observe: &mut dyn FnMut(&TrialCycle<'_>),
) -> Result<TrialResult, EvalError> {
    cfg.validate()?;
    nav.reset();
    let seed = target.trial_seed(cfg.seed, trial);
    let mut world = target.world(cfg.seed, trial);
    if let Some(season) = cfg.season {
        world.season = season;
    }
    let family = target.family();
    let mut robot = Robot::new(RobotConfig::default(), world.start, seed)?;
    let (mut lidar, mut camera) = sensors(cfg)?;
    let mut lidar_rng = SimRng::stream(seed, 1);
    let mut camera_rng = SimRng::stream(seed, 2);
    let light = Light::random(&mut SimRng::stream(seed, 3));
    let mut scan = LidarScan::default();
    let mut image = CameraFrame::default();
    let mut oracle = Vec::new();
    let to_odom = world_to_odom(world.start);
    let goal = to_odom.apply(world.goal);
    let straight = (world.start_goal_distance() - nav.config().goal_tolerance).max(1e-3);
    let mut path = vec![[world.start.x, world.start.y]];
    let mut path_length = 0.0;
    let mut result = TrialResult {
        method,
        target: target.name(),
        trial,
        outcome: Outcome::TimedOut,
        froze: false,
        froze_at: None,
        time: 0.0,
        path_length: 0.0,
        closest: world.start_goal_distance(),
        straight,
        path: Vec::new(),
        collision_at: None,
        collision_with: None,
        npv_tiles: 0,
        npv_as_pv: 0,
        pv_tiles: 0,
        pv_as_npv: 0,
        recoveries: 0,
        frozen_cycles: 0,
        entrapments: 0,
        bumps: 0,
        contact_speed: None,
        family,
        world_seed: seed,
        contacts: Vec::new(),
        free_way: family
            .map(|_| world.free_way(vern_sim::FREE_WAY_CLEARANCE, vern_sim::FREE_WAY_MARGIN)),
        buried: !world.buried(vern_sim::SENSOR_HEIGHT).is_empty(),
        solids_met: 0,
        solids_as_pv: 0,
        confusion: [[0; VegetationClass::COUNT]; VegetationClass::COUNT],
        bumps_at: Vec::new(),
        freezes: Vec::new(),
        recovering: Vec::new(),
    };
    // Freezes and recoveries as stretches of cycles, `[first, last]` path indices.
    let mut freezes: Vec<[usize; 2]> = Vec::new();
    let mut recovering: Vec<[usize; 2]> = Vec::new();
    // Each non-pliable obstacle met: (its index in the world, tiles it filled, of those
    // labelled grass).
    let mut met: Vec<(usize, usize, usize)> = Vec::new();
    // The robot's legs feel a bump: the navigator hears of it on the next cycle.
    let mut in_contact = false;
    let steps = (cfg.time_limit / cfg.dt).ceil() as usize;
    let freeze_n = (cfg.freeze_window / cfg.dt).round() as usize;
    let give_up_n = (cfg.give_up_after / cfg.dt).round() as usize;
    // The nearest the robot has come to the goal by a step of `freeze_distance`, and when.
    let mut best_progress = (world.start_goal_distance(), 0usize);
    let mut velocity = Twist2::ZERO;
    let mut last_render: Option<f64> = None;
    let tiles = cfg.tiles;
    for k in 0..steps {
        let time = k as f64 * cfg.dt;
        let pose_w = robot.pose();
        lidar.scan_into(&world, pose_w, &mut lidar_rng, &mut scan);
        let render = method.uses_camera()
            && last_render.is_none_or(|t| time - t >= cfg.classify_period - 1e-9);
        let mut truth = Vec::new();
        if render {
            camera.render_into(&world, pose_w, &light, &mut camera_rng, &mut image);
            truth = image.tile_truth(&tiles)?;
            last_render = Some(time);
        }
        let camera_input = match (render, method) {
            (false, _) => CameraInput::None,
            (true, Method::VernOracle) => {
                oracle_tiles(&truth, &mut oracle);
                CameraInput::Tiles(&oracle)
            }
            (true, _) => CameraInput::Image(image.view()?),
        };
        let out = nav.step(
            &SensorFrame {
                cloud: &scan.points,
                rings: Some(scan.rings),
                camera: camera_input,
                pose: to_odom.apply_pose(pose_w),
                velocity,
                time,
                collided: in_contact,
            },
            goal,
        )?;
        observe(&TrialCycle {
            time,
            pose: pose_w,
            odom_pose: to_odom.apply_pose(pose_w),
            velocity,
            goal,
            cloud: &scan.points,
            rings: scan.rings,
            world: &world,
            navigator: nav,
            output: out,
            truth: &truth,
            image: render.then_some(&image),
        });
        if out.classified {
            for (t, c) in truth.iter().zip(nav.tiles()) {
                let as_pv = c.class.is_pliable();
                if t.is_non_pliable() {
                    result.npv_tiles += 1;
                    result.npv_as_pv += usize::from(as_pv);
                    if let Some(object) = t.solid {
                        match met.iter_mut().find(|m| m.0 == object) {
                            Some(m) => {
                                m.1 += 1;
                                m.2 += usize::from(as_pv);
                            }
                            None => met.push((object, 1, usize::from(as_pv))),
                        }
                    }
                } else if t.class().is_some() {
                    result.pv_tiles += 1;
                    result.pv_as_npv += usize::from(!as_pv);
                }
                if let Some(true_class) = t.label(&cfg.label) {
                    result.confusion[true_class.index()][c.class.index()] += 1;
                }
            }
        }
        if matches!(out.status, Status::Recovering(_)) {
            extend_stretch(&mut recovering, [k, k + 1]);
        }
        result.time = time;
        if out.status == Status::Reached {
            result.outcome = Outcome::Reached;
            break;
        }
        let report = robot.step(&world, out.command, cfg.dt)?;
        velocity = report.velocity;
        in_contact = report.in_contact;
        if let Some(c) = report.bump.or(report.collision) {
            result.contact_speed = Some(result.contact_speed.map_or(c.speed, |v| v.max(c.speed)));
            result.contacts.push(c.speed);
        }
        if let Some(b) = report.bump {
            result.bumps_at.push([b.pose.x, b.pose.y]);
        }
        let last = path[path.len() - 1];
        path_length += (report.pose.x - last[0]).hypot(report.pose.y - last[1]);
        path.push([report.pose.x, report.pose.y]);
        result.closest = result
            .closest
            .min((report.pose.x - world.goal.x).hypot(report.pose.y - world.goal.y));
        result.time = time + cfg.dt;
        if let Some(hit) = report.collision {
            result.outcome = Outcome::Collision;
            result.collision_at = Some([hit.pose.x, hit.pose.y]);
            // Buried as the worlds define it: a bush under taller grass, a person under
            // grass above the sensors; a tree towers above any grass.
            let hidden = world.buried(vern_sim::SENSOR_HEIGHT).contains(&hit.object);
            result.collision_with = Some((hit.surface, hidden));
            break;
        }
        let now = path.len() - 1;
        let moved = |n: usize| {
            let a = path[now - n];
            let b = path[now];
            (b[0] - a[0]).hypot(b[1] - a[1])
        };
        if now >= freeze_n && moved(freeze_n) < cfg.freeze_distance {
            extend_stretch(&mut freezes, [now - freeze_n, now]);
            result.froze = true;
            result
                .froze_at
                .get_or_insert((now - freeze_n) as f64 * cfg.dt);
        }
        let to_goal = (report.pose.x - world.goal.x).hypot(report.pose.y - world.goal.y);
        if to_goal < best_progress.0 - cfg.freeze_distance {
            best_progress = (to_goal, now);
        }
        if now - best_progress.1 >= give_up_n {
            // Going nowhere for this long (circling or to and fro included) is freezing too.
            extend_stretch(&mut freezes, [best_progress.1, now]);
            result.froze = true;
            result
                .froze_at
                .get_or_insert(best_progress.1 as f64 * cfg.dt);
            result.outcome = Outcome::Stuck;
            break;
        }
    }
    let stats = nav.stats();
    result.recoveries = stats.recoveries;
    result.frozen_cycles = stats.frozen_cycles;
    result.entrapments = robot.entrapments();
    result.bumps = robot.bumps();
    result.solids_met = met.len();
    result.solids_as_pv = met.iter().filter(|m| 2 * m.2 > m.1).count();
    result.path_length = path_length;
    result.path = path;
    let seconds = |v: Vec<[usize; 2]>| {
        merge_stretches(v)
            .into_iter()
            .map(|[a, b]| [a as f64 * cfg.dt, b as f64 * cfg.dt])
            .collect()
    };
    result.freezes = seconds(freezes);
    result.recovering = seconds(recovering);
    Ok(result)
}

/// Adds `[a, b]` to stretches kept as they come: a stretch that overlaps or touches the last
/// one extends it, so that a long run of cycles keeps a few stretches, not one a cycle
/// ([`merge_stretches`] orders and merges the rest at the end).
fn extend_stretch(v: &mut Vec<[usize; 2]>, [a, b]: [usize; 2]) {
    match v.last_mut() {
        Some(last) if last[0] <= a && a <= last[1] => last[1] = last[1].max(b),
        _ => v.push([a, b]),
    }
}

/// Stretches `[first, last]` sorted and merged where they overlap or touch.
fn merge_stretches(mut v: Vec<[usize; 2]>) -> Vec<[usize; 2]> {
    v.sort_unstable();
    let mut merged: Vec<[usize; 2]> = Vec::with_capacity(v.len());
    for [a, b] in v {
        match merged.last_mut() {
            Some(last) if a <= last[1] => last[1] = last[1].max(b),
            _ => merged.push([a, b]),
        }
    }
    merged
}

/// One of `count` disjoint parts of a run: the jobs whose place in the run's order (target,
/// method, trial) is `index - 1` modulo `count`. Merging the trials of all `count` shards
/// gives the trials of the whole run, so a batch scheduler's job array can spread a run over
/// many machines.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    index: usize,
    count: usize,
}

impl Shard {
    /// The whole run.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Shard `index` of `count` (from 1).
    ///
    /// # Errors
    /// [`EvalError::InvalidShard`] unless `1 <= index <= count`.
    pub fn new(index: usize, count: usize) -> Result<Shard, EvalError> {
        if index == 0 || index > count {
            return Err(EvalError::InvalidShard { index, count });
        }
        Ok(Shard { index, count })
    }

    /// Parses `K/N`.
    ///
    /// # Errors
    /// [`EvalError::InvalidShard`] for text that is not two numbers `K/N` with
    /// `1 <= K <= N`.
    ///
    /// # Examples
    /// ```
    /// use vern_eval::eval::Shard;
    /// assert_eq!(Shard::parse("2/3")?.index(), 2);
    /// assert!(Shard::parse("4/3").is_err() && Shard::parse("0/3").is_err());
    /// # Ok::<(), vern_eval::eval::EvalError>(())
    /// ```
    pub fn parse(text: &str) -> Result<Shard, EvalError> {
        let mut parts = text.trim().splitn(2, '/');
        let mut num = || parts.next().and_then(|p| p.trim().parse::<usize>().ok());
        match (num(), num()) {
            (Some(k), Some(n)) => Shard::new(k, n),
            _ => Err(EvalError::InvalidShard { index: 0, count: 0 }),
        }
    }

    /// K, from 1.
    pub fn index(&self) -> usize {
        self.index
    }

    /// N.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Whether the job at place `job` of the run is this shard's.
    pub fn holds(&self, job: usize) -> bool {
        job % self.count == self.index - 1
    }
}

/// Runs every trial of every method on every target, in parallel, calling `progress(done,
/// total)` after each. Results come in the order target, method, trial.
///
/// # Errors
/// The first trial's error, as [`run_trial`].
pub fn run_all(
    targets: &[Target],
    methods: &[Method],
    cfg: &EvalConfig,
    classifier: Option<&VegetationClassifier>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<TrialResult>, EvalError> {
    run_shard(targets, methods, cfg, classifier, Shard::WHOLE, progress)
}

/// [`run_all`] for one shard of the run: its trials only, in the run's order.
///
/// # Errors
/// As [`run_all`].
pub fn run_shard(
    targets: &[Target],
    methods: &[Method],
    cfg: &EvalConfig,
    classifier: Option<&VegetationClassifier>,
    shard: Shard,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<TrialResult>, EvalError> {
    let jobs: Vec<(usize, Method, usize)> = (0..targets.len())
        .flat_map(|t| {
            methods
                .iter()
                .flat_map(move |&m| (0..cfg.trials).map(move |k| (t, m, k)))
        })
        .enumerate()
        .filter(|(i, _)| shard.holds(*i))
        .map(|(_, job)| job)
        .collect();
    let total = jobs.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    progress(0, total);
    jobs.par_iter()
        .map(|&(t, m, k)| {
            let r = run_trial(&targets[t], m, k, cfg, classifier);
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(n, total);
            r
        })
        .collect()
}

/// The summaries of `results`, one a (method, target) in the order they first appear.
pub fn summarise(results: &[TrialResult]) -> Vec<Summary> {
    let mut keys: Vec<(Method, &str)> = Vec::new();
    for r in results {
        if !keys.contains(&(r.method, r.target.as_str())) {
            keys.push((r.method, &r.target));
        }
    }
    // Rows by method, then target.
    keys.sort_by_key(|(m, _)| Method::ALL.iter().position(|x| x == m));
    keys.iter()
        .map(|&(m, t)| {
            let trials: Vec<&TrialResult> = results
                .iter()
                .filter(|r| r.method == m && r.target == t)
                .collect();
            Summary::of(m, t, &trials)
        })
        .collect()
}

/// Draws trial `trial` of `target` to `path` as PNG: [`trial_figure`] of every result of
/// that trial, titled with the target, the trial and its world's seed.
///
/// # Errors
/// [`EvalError::Image`] when the PNG cannot be written.
pub fn draw_trial(
    target: &Target,
    trial: usize,
    cfg: &EvalConfig,
    results: &[TrialResult],
    path: impl AsRef<Path>,
) -> Result<(), EvalError> {
    let world = target.world(cfg.seed, trial);
    let name = target.name();
    let shown: Vec<&TrialResult> = results
        .iter()
        .filter(|r| r.target == name && r.trial == trial)
        .collect();
    let title = format!(
        "{name}, trial {trial}, world seed {}",
        target.trial_seed(cfg.seed, trial)
    );
    let path = path.as_ref();
    trial_figure(&world, &title, &shown, cfg.dt)
        .save(path)
        .map_err(|source| EvalError::Image {
            path: path.display().to_string(),
            source,
        })
}

/// A trial's world from above with each result's path in its method's colour, and on it the
/// stretches the navigator was recovering (a wide line), where each freeze began (a ring),
/// each bump (a small cross) and the collision (a black cross); with `title`, a legend of
/// every colour and mark, and a 1 m scale bar. `dt` is the control period the paths were
/// recorded at (one point a cycle).
pub fn trial_figure(world: &World, title: &str, results: &[&TrialResult], dt: f64) -> RgbImage {
    let view = TopView::default();
    let mut tracks = Vec::new();
    let mut legend = Vec::new();
    // Recovery stretches first, so that each path's own line stays visible over them.
    for r in results {
        let c = r.method.color();
        let at = |t: f64| {
            let i = if dt > 0.0 {
                (t / dt).round() as usize
            } else {
                0
            };
            i.min(r.path.len().saturating_sub(1))
        };
        for &[a, b] in &r.recovering {
            if let Some(p) = r.path.get(at(a)..=at(b)) {
                tracks.push(Track::styled(p.to_vec(), c, TrackStyle::Wide));
            }
        }
        let mut line = Track::line(r.path.clone(), c);
        line.collision = r.collision_at;
        tracks.push(line);
        let starts = r
            .freezes
            .iter()
            .filter_map(|&[a, _]| r.path.get(at(a)).copied());
        tracks.push(Track::styled(starts.collect(), c, TrackStyle::Rings));
        tracks.push(Track::styled(r.bumps_at.clone(), c, TrackStyle::Crosses));
        let mut label = format!(
            "{}: {} at {:.1} s, {} by the paper's rule",
            r.method.id(),
            r.outcome.name(),
            r.time,
            r.paper_outcome().name()
        );
        if r.bumps > 0 {
            label.push_str(&format!(", {} bump(s)", r.bumps));
        }
        legend.push(LegendEntry::new(label, Swatch::Line(c)));
    }
    // The marks' swatches: in the path's colour with one method, else in grey.
    let mark = match results {
        [one] => one.method.color(),
        _ => [110, 110, 110],
    };
    legend.extend([
        LegendEntry::new("recovering", Swatch::Wide(mark)),
        LegendEntry::new("a freeze began", Swatch::Ring(mark)),
        LegendEntry::new("bump", Swatch::Cross(mark)),
        LegendEntry::new("collision", Swatch::Cross([0, 0, 0])),
    ]);
    legend.extend(
        TopView::LEGEND
            .iter()
            .map(|&(label, c)| LegendEntry::new(label, Swatch::Fill(c))),
    );
    legend.push(LegendEntry::new("1 m grid", Swatch::Line([212, 207, 192])));
    let picture = view.render(world, &tracks);
    framed(&picture, title, view.scale(), &legend)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(outcome: Outcome, bumps: usize, froze: bool) -> TrialResult {
        TrialResult {
            method: Method::Vern,
            target: "mixed".to_owned(),
            trial: 0,
            outcome,
            froze,
            froze_at: froze.then_some(3.0),
            time: 30.0,
            path_length: 12.0,
            closest: 0.0,
            straight: 10.0,
            path: Vec::new(),
            collision_at: None,
            collision_with: None,
            npv_tiles: 0,
            npv_as_pv: 0,
            pv_tiles: 0,
            pv_as_npv: 0,
            recoveries: 0,
            frozen_cycles: 0,
            entrapments: 0,
            bumps,
            contact_speed: (bumps > 0 || outcome == Outcome::Collision).then_some(0.2),
            family: Some(WorldFamily::Mixed),
            world_seed: 9000,
            contacts: vec![0.2; bumps + usize::from(outcome == Outcome::Collision)],
            free_way: Some(true),
            buried: false,
            solids_met: 0,
            solids_as_pv: 0,
            confusion: [[0; VegetationClass::COUNT]; VegetationClass::COUNT],
            bumps_at: vec![[0.5, 0.25]; bumps],
            freezes: if froze { vec![[3.0, 8.0]] } else { Vec::new() },
            recovering: Vec::new(),
        }
    }

    #[test]
    fn a_trial_figure_draws_the_path_its_marks_and_a_legend_beside_the_world() {
        let world = Scenario::DenseGrassTrees.generate(1);
        let mut r = trial(Outcome::Reached, 1, true);
        r.path = (0..=40).map(|i| [i as f64 * 0.1, 0.0]).collect();
        r.bumps_at = vec![[2.0, 0.0]];
        r.recovering = vec![[1.0, 2.0]];
        r.time = 4.0;
        let dt = 0.1;
        let bare = TopView::default().render(&world, &[]);
        let fig = trial_figure(&world, "title", &[&r], dt);
        assert!(fig.width() > bare.width() && fig.height() > bare.height());
        let c = r.method.color();
        let drawn = fig.pixels().filter(|p| p.0 == c).count();
        // The path alone: 4 m at 40 px a metre and 2 px wide; the wide stretch, the ring, the
        // cross and the legend's swatches add to it.
        let path_only = {
            let mut plain = r.clone();
            plain.recovering.clear();
            plain.freezes.clear();
            plain.bumps_at.clear();
            trial_figure(&world, "title", &[&plain], dt)
                .pixels()
                .filter(|p| p.0 == c)
                .count()
        };
        assert!(drawn > path_only + 100, "{drawn} vs {path_only}");
    }

    #[test]
    fn stretches_kept_as_they_come_stay_few_and_merge_to_the_same() {
        let cycles: Vec<[usize; 2]> = (0..1000).map(|k| [k, k + 1]).collect();
        let mut kept = Vec::new();
        for &s in &cycles {
            extend_stretch(&mut kept, s);
        }
        assert_eq!(kept, [[0, 1000]]);
        // One that starts before the last goes in as it is, and the merge orders it.
        extend_stretch(&mut kept, [2000, 2005]);
        extend_stretch(&mut kept, [1500, 2001]);
        assert_eq!(kept.len(), 3);
        assert_eq!(merge_stretches(kept), [[0, 1000], [1500, 2005]]);
    }

    #[test]
    fn stretches_merge_where_they_overlap_or_touch() {
        assert_eq!(
            merge_stretches(vec![[5, 9], [0, 2], [2, 3], [7, 12], [20, 21]]),
            [[0, 3], [5, 12], [20, 21]]
        );
        assert!(merge_stretches(Vec::new()).is_empty());
    }

    #[test]
    fn a_record_reads_back_as_the_trial_and_a_broken_one_names_its_field() {
        let mut t = trial(Outcome::Collision, 1, true);
        t.collision_at = Some([1.5, -2.0]);
        t.collision_with = Some((vern_sim::Surface::Bush, true));
        t.confusion[0][1] = 3;
        t.npv_tiles = 4;
        t.npv_as_pv = 1;
        t.recovering = vec![[4.0, 4.5], [6.0, 7.25]];
        let text = trials_jsonl(std::slice::from_ref(&t));
        assert_eq!(parse_trials_jsonl(&text).unwrap(), [t.clone()]);
        let v = t.to_json();
        // A record written before the stretches were kept reads with none.
        let mut old = v.clone();
        for k in ["bumps_at", "freezes", "recovering"] {
            old.as_object_mut().unwrap().remove(k);
        }
        let read = TrialResult::from_json(&old).unwrap();
        assert!(read.bumps_at.is_empty() && read.freezes.is_empty() && read.recovering.is_empty());
        let mut broken = v.clone();
        broken["freezes"] = serde_json::json!([[1.0]]);
        assert!(matches!(
            TrialResult::from_json(&broken),
            Err(EvalError::Record("freezes"))
        ));
        assert_eq!(v["paper_outcome"], "collision");
        assert_eq!(v["tile_fpr"], 0.25);
        assert_eq!(v["accuracy"], 0.0);
        let mut broken = v.clone();
        broken["bumps"] = serde_json::json!("two");
        assert!(matches!(
            TrialResult::from_json(&broken),
            Err(EvalError::Record("bumps"))
        ));
        let err = parse_trials_jsonl(&format!("{text}\nnot json\n")).unwrap_err();
        assert!(matches!(err, EvalError::Line { line: 3, .. }), "{err}");
    }

    #[test]
    fn the_papers_ablations_remove_a_part_of_the_papers_method_and_ours_of_ours() {
        let cfg = EvalConfig::default();
        let json = |m| serde_json::to_value(navigator_config_for(m, &cfg)).unwrap();
        let mut no_height = navigator_config_for(Method::PaperNoHeight, &cfg);
        assert!(!no_height.vegetation.use_height);
        no_height.vegetation.use_height = true;
        assert_eq!(
            serde_json::to_value(no_height).unwrap(),
            json(Method::VernPaper)
        );
        let mut no_recovery = navigator_config_for(Method::PaperNoRecovery, &cfg);
        assert!(no_recovery.recovery.is_none());
        no_recovery.recovery = navigator_config_for(Method::VernPaper, &cfg).recovery;
        assert_eq!(
            serde_json::to_value(no_recovery).unwrap(),
            json(Method::VernPaper)
        );
        let mut ours = navigator_config_for(Method::VernNoHeight, &cfg);
        ours.vegetation.use_height = true;
        assert_eq!(serde_json::to_value(ours).unwrap(), json(Method::Vern));
        assert_ne!(json(Method::VernPaper), json(Method::Vern));
        for m in Method::ALL {
            assert_eq!(Method::parse(m.id()), Some(m));
        }
    }

    #[test]
    fn the_papers_rule_counts_a_bump_as_a_collision_and_a_freeze_only_when_it_ends_the_trial() {
        let trials = [
            trial(Outcome::Reached, 0, false),
            trial(Outcome::Reached, 0, true), // froze for a while, then reached: a success
            trial(Outcome::Reached, 2, false), // touched a bush on the way: a collision
            trial(Outcome::Collision, 0, false),
            trial(Outcome::Stuck, 0, true),
            trial(Outcome::TimedOut, 1, true), // a bump, then out of time: a collision
            trial(Outcome::TimedOut, 0, false),
        ];
        let names: Vec<&str> = trials.iter().map(|t| t.paper_outcome().name()).collect();
        assert_eq!(
            names,
            [
                "success",
                "success",
                "collision",
                "collision",
                "freezing",
                "collision",
                "freezing"
            ]
        );
        let refs: Vec<&TrialResult> = trials.iter().collect();
        let s = Summary::of(Method::Vern, "mixed", &refs);
        assert_eq!(
            s.paper,
            PaperCounts {
                successes: 2,
                collisions: 3,
                freezes: 2
            }
        );
        assert_eq!(
            (s.successes, s.freezes, s.collisions, s.bumped),
            (3, 3, 1, 2)
        );
        let json = s.to_json();
        assert!((json["paper_success_rate"].as_f64().unwrap() - 2.0 / 7.0).abs() < 1e-12);
        let table = markdown_table(&[s]);
        // paper: 2/7 success, 2/7 freezing, 3/7 collision; ours: 3/7 reached.
        assert!(
            table.contains("| 29 (8-64) | 29 (8-64) | 43 (16-75) | 43 (16-75) |"),
            "{table}"
        );
    }
}
