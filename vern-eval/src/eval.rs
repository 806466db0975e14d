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

use rayon::prelude::*;
use vern_classify::VegetationClassifier;
use vern_core::{Odom, Pose2, TileClassification, TileGrid, Twist2, VegetationClass};
use vern_planner::{DwaConfig, Sampling};
use vern_sim::{
    Camera, CameraConfig, CameraFrame, Lidar, LidarConfig, LidarScan, Light, Robot, RobotConfig,
    Scenario, SimRng, TopView, Track, World, WorldFrame,
};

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
    /// VERN with `h = 0` in clear().
    VernNoHeight,
    /// VERN without the recovery behaviours.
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
    pub const ALL: [Method; 7] = [
        Method::Dwa,
        Method::VernPaper,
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

    /// The world of trial `trial` under `seed`.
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
    /// The labelled tiles with a true class, `confusion[true][predicted]` in
    /// [`VegetationClass::index`] order.
    pub confusion: [[usize; VegetationClass::COUNT]; VegetationClass::COUNT],
}

impl TrialResult {
    /// `true` when the trial reached the goal.
    pub fn success(&self) -> bool {
        self.outcome == Outcome::Reached
    }

    /// The paper's false positive rate of this trial: the non-pliable obstacles met that were
    /// predicted traversable over those met; `None` when it met none.
    pub fn obstacle_fpr(&self) -> Option<f64> {
        (self.solids_met > 0).then(|| self.solids_as_pv as f64 / self.solids_met as f64)
    }

    /// The JSON record of one trial, for pairing two runs world by world: `{"method",
    /// "target", "trial", "outcome", "froze", "froze_at", "time", "path_length", "closest",
    /// "recoveries", "frozen_cycles", "entrapments", "bumps", "contact_speed",
    /// "collision_with", "buried_collision", "free_way"}`; the optional ones are `null` when
    /// undefined.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "method": self.method.id(),
            "target": self.target,
            "trial": self.trial,
            "outcome": self.outcome.name(),
            "froze": self.froze,
            "froze_at": self.froze_at,
            "time": self.time,
            "path_length": self.path_length,
            "closest": self.closest,
            "recoveries": self.recoveries,
            "frozen_cycles": self.frozen_cycles,
            "entrapments": self.entrapments,
            "bumps": self.bumps,
            "contact_speed": self.contact_speed,
            "collision_with": self.collision_with.map(|(s, _)| format!("{s:?}").to_lowercase()),
            "buried_collision": self.collision_with.map(|(_, hidden)| hidden),
            "free_way": self.free_way,
        })
    }
}

/// Every trial as one JSON array ([`TrialResult::to_json`]), pretty-printed.
pub fn trials_json(results: &[TrialResult]) -> String {
    let v: Vec<serde_json::Value> = results.iter().map(TrialResult::to_json).collect();
    serde_json::to_string_pretty(&v).unwrap_or_else(|_| "[]".to_owned())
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
}

impl Summary {
    /// The summary of `trials` (all of one method and target; empty gives zero rates).
    pub fn of(method: Method, scenario: &str, trials: &[&TrialResult]) -> Summary {
        let n = trials.len();
        let rate = |f: &dyn Fn(&TrialResult) -> bool| {
            if n == 0 {
                0.0
            } else {
                trials.iter().filter(|t| f(t)).count() as f64 / n as f64
            }
        };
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
        Summary {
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
    /// "success_ci", "freezing_rate", "freezing_ci", "collision_rate", "bump_rate",
    /// "contact_speed", "norm_traj_length", "fpr", "obstacle_fpr"}`: the `_ci` pairs are the
    /// rates' 95 % Wilson intervals, and `family`, `contact_speed`, `norm_traj_length` and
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

/// Every summary as one JSON array, pretty-printed.
pub fn summaries_json(summaries: &[Summary]) -> String {
    let v: Vec<serde_json::Value> = summaries.iter().map(Summary::to_json).collect();
    serde_json::to_string_pretty(&v).unwrap_or_else(|_| "[]".to_owned())
}

/// Table I in markdown: one row a method and target: success and freezing rates (%) with their
/// 95 % Wilson intervals, collision and bump rates (%), normalised trajectory length, and the
/// false positive rate by tiles and as the paper defines it (per trial, by obstacles).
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
        "| method | worlds | trials | success % (95 % CI) | freezing % (95 % CI) | collision % | bump % | norm. length | FPR, tiles | FPR, paper |\n",
    );
    out.push_str("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for m in &methods {
        for t in &targets {
            let Some(s) = summaries
                .iter()
                .find(|s| s.method == *m && s.scenario == *t)
            else {
                continue;
            };
            let opt = |v: Option<f64>, p: usize| v.map_or("–".to_owned(), |v| format!("{v:.p$}"));
            let with_ci = |k: usize, rate: f64| {
                let (lo, hi) = wilson(k, s.trials);
                format!("{:.0} ({:.0}-{:.0})", 100.0 * rate, 100.0 * lo, 100.0 * hi)
            };
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {:.0} | {:.0} | {} | {} | {} |\n",
                m.label(),
                t,
                s.trials,
                with_ci(s.successes, s.success_rate),
                with_ci(s.freezes, s.freezing_rate),
                100.0 * s.collision_rate,
                100.0 * s.bump_rate,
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
    let mut nav = match method {
        Method::Dwa => NavigatorConfig::dwa_baseline(),
        Method::VernPaper => NavigatorConfig::paper(),
        _ => NavigatorConfig::default(),
    };
    match method {
        Method::VernNoHeight => nav.vegetation.use_height = false,
        Method::VernNoRecovery => nav.recovery = None,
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
    let navigator = Navigator::standard(nav)?;
    Ok(if method.uses_classifier() {
        let classifier = classifier.ok_or(EvalError::NoClassifier(method.id()))?;
        navigator.with_classifier(Box::new(classifier.clone()))
    } else {
        navigator
    })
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
    cfg.validate()?;
    let seed = target.trial_seed(cfg.seed, trial);
    let world = target.world(cfg.seed, trial);
    let family = target.family();
    let mut nav = navigator_for(method, classifier, cfg)?;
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
        free_way: family
            .map(|_| world.free_way(vern_sim::FREE_WAY_CLEARANCE, vern_sim::FREE_WAY_MARGIN)),
        buried: !world.buried(vern_sim::SENSOR_HEIGHT).is_empty(),
        solids_met: 0,
        solids_as_pv: 0,
        confusion: [[0; VegetationClass::COUNT]; VegetationClass::COUNT],
    };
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
            navigator: &nav,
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
                if let Some(true_class) = t.class() {
                    result.confusion[true_class.index()][c.class.index()] += 1;
                }
            }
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
    Ok(result)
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
    let jobs: Vec<(usize, Method, usize)> = (0..targets.len())
        .flat_map(|t| {
            methods
                .iter()
                .flat_map(move |&m| (0..cfg.trials).map(move |k| (t, m, k)))
        })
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

/// Draws trial `trial` of `target`: its world from above and each method's path in its colour
/// (a cross where it collided), to `path` as PNG.
///
/// # Errors
/// [`EvalError::Sim`] when the PNG cannot be written.
pub fn draw_trial(
    target: &Target,
    trial: usize,
    cfg: &EvalConfig,
    results: &[TrialResult],
    path: impl AsRef<Path>,
) -> Result<(), EvalError> {
    let world = target.world(cfg.seed, trial);
    let name = target.name();
    let tracks: Vec<Track> = results
        .iter()
        .filter(|r| r.target == name && r.trial == trial)
        .map(|r| {
            let mut t = Track::line(r.path.clone(), r.method.color());
            t.collision = r.collision_at;
            t
        })
        .collect();
    TopView::default().save(&world, &tracks, path)?;
    Ok(())
}
