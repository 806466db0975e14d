//! The progress monitor: the paper's adverse phenomena (VERN, Sec. III-B) detected from the
//! history it keeps.
//!
//! - Freezing: the planner reports `V_r` empty on every cycle for `frozen_for` seconds (the
//!   paper's test), or, by our additions, the robot's net displacement over `freeze_window`
//!   stays below `min_progress` (stuck or oscillating; the paper's metric counts 5 s), or,
//!   sooner, the planner has asked for next to no motion over `stand_window` seconds (it stands
//!   before a way it will not take, and a still scene seen from a still robot gives it nothing
//!   new to choose).
//! - Entrapment: every command over `trap_window` is non-zero while the odom pose moves less
//!   than `trap_motion` and turns less than `trap_rotation`; when every command asked to walk
//!   (fast enough to cover twice `trap_motion` over the window), turning does not count as
//!   moving; and, by our addition, a robot told to walk at the window's start whose path
//!   covered less than `trap_ratio` of the distance its commands asked for (at least twice
//!   `trap_motion`) is caught too, whatever else it was told later in the window (held legs
//!   let the body creep as it turns, and a frozen cycle asks for nothing).
//! - Collision: reported by the robot or the simulator; with `collisions` (our addition; the
//!   paper recovers from freezing and entrapment only) it starts a recovery.
//!
//! Observations with a NaN or infinite value, or going back in time, are skipped and counted;
//! a pose that jumps further than `jump` in one step (an odometry reset) restarts the history.
//! The history is bounded by time and by `capacity`.

use std::collections::VecDeque;

use vern_core::{Observation, Odom, Phenomenon, Pose2, wrap_angle};

use crate::error::{RecoveryError, Result, non_negative, positive};

/// The monitor's windows and thresholds.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct MonitorConfig {
    /// Window of the no-progress test, s, or `None` for no such test (default: `Some(5.0)`,
    /// the paper's freezing metric).
    pub freeze_window: Option<f64>,
    /// Net displacement below which the robot made no progress over `freeze_window` and
    /// `stand_window`, m (default: `0.3`).
    pub min_progress: f64,
    /// Window of the entrapment test, s (default: `1.0`). Legs held by grass keep their pace
    /// while the body stands, and every second of pushing on is a second the robot must
    /// first brake away before it can back out; the slowest walk the planner commands in
    /// dense grass (0.1 m/s, slowed to 0.04 m/s) still covers `trap_motion` in this window.
    pub trap_window: f64,
    /// Motion below which the robot has not moved over `trap_window`, m (default: `0.03`).
    pub trap_motion: f64,
    /// Rotation below which the robot has not turned over `trap_window`, rad (default: `0.03`);
    /// not tested when every command of the window asked to walk, since a robot whose legs
    /// are held can still turn its body.
    pub trap_rotation: f64,
    /// A robot told to walk at the start of `trap_window` whose path over the window was
    /// shorter than this share of the distance its commands asked for (when they asked for at
    /// least twice `trap_motion`) is entrapped too, even when it moved more than
    /// `trap_motion`, and whatever it was told later in the window: stopped by a frozen
    /// planner, or turned on the spot; `None` for no such test (default: `Some(0.15)`). Legs
    /// caught in grass while the body turns a little let it creep sideways at a centimetre a
    /// cycle, which hid an entrapment from the motion test until the robot froze there; dense
    /// grass 1.5 m tall, the densest the simulator makes, still lets a third of the pace
    /// through.
    pub trap_ratio: Option<f64>,
    /// A command component above this is non-zero, m/s or rad/s (default: `0.05`).
    pub command_eps: f64,
    /// A pose step longer than this restarts the history (an odometry reset), m (default: `1.0`).
    pub jump: f64,
    /// Most observations kept, `2..=`[`MonitorConfig::MAX_CAPACITY`] (default: `4096`).
    pub capacity: usize,
    /// How long the planner must report `V_r` empty, cycle after cycle, before that is freezing,
    /// s (default: `0.25`; `0` reports the first empty cycle). A robot walking at speed that
    /// meets a newly seen obstacle can have every sample of its narrow dynamic window
    /// condemned for a cycle; it brakes, and from a lower speed the window holds admissible
    /// samples again. Taking that cycle for freezing would start a recovery (and mark the
    /// place unsafe) where braking was all it needed.
    pub frozen_for: f64,
    /// Window of the standing test, s, or `None` for the paper's tests alone (default:
    /// `Some(2.5)`, the Spot planner's rollout horizon). Over it, no point of the body was
    /// asked to move faster on average than `command_eps` (the commanded speed plus the yaw
    /// rate times `reach`) and the robot moved less than `min_progress`: the planner stands
    /// before a way it will not take, nudging and turning by a few centimetres. Found this
    /// soon, a recovery that steps aside is done before the paper's 5 s window has passed.
    pub stand_window: Option<f64>,
    /// The body's reach from its centre, m, which turns a commanded yaw rate into the speed of
    /// its farthest point for the standing test (default: `0.6`, a Spot-sized half diagonal).
    pub reach: f64,
    /// A collision the robot reports starts a recovery (default: `true`; the paper recovers
    /// from freezing and entrapment only).
    pub collisions: bool,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        Self {
            freeze_window: Some(5.0),
            min_progress: 0.3,
            trap_window: 1.0,
            trap_motion: 0.03,
            trap_rotation: 0.03,
            trap_ratio: Some(0.15),
            command_eps: 0.05,
            jump: 1.0,
            capacity: 4096,
            frozen_for: 0.25,
            stand_window: Some(2.5),
            reach: 0.6,
            collisions: true,
        }
    }
}

impl MonitorConfig {
    /// The largest `capacity`: 2^20 observations, over an hour of a 100 Hz cycle (the history
    /// is allocated up front).
    pub const MAX_CAPACITY: usize = 1 << 20;

    /// The paper's tests alone: freezing as `V_r` empty (from the first such cycle) and
    /// entrapment as a command without motion; no test of progress, of standing or of the
    /// path against the distance asked for, and no recovery from a collision.
    ///
    /// # Examples
    /// ```
    /// let paper = vern_recovery::MonitorConfig::paper();
    /// assert_eq!((paper.stand_window, paper.freeze_window, paper.trap_ratio), (None, None, None));
    /// assert!(!paper.collisions && paper.frozen_for == 0.0);
    /// ```
    pub fn paper() -> Self {
        Self {
            freeze_window: None,
            trap_ratio: None,
            frozen_for: 0.0,
            stand_window: None,
            collisions: false,
            ..Self::default()
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`RecoveryError::InvalidConfig`] naming the first field that is NaN, not positive, or a
    /// capacity below 2 or above [`MonitorConfig::MAX_CAPACITY`].
    pub fn validate(&self) -> Result<()> {
        if let Some(w) = self.freeze_window {
            positive("freeze_window", w)?;
        }
        positive("min_progress", self.min_progress)?;
        positive("trap_window", self.trap_window)?;
        positive("trap_motion", self.trap_motion)?;
        positive("trap_rotation", self.trap_rotation)?;
        if let Some(r) = self.trap_ratio {
            non_negative("trap_ratio", r)?;
        }
        positive("command_eps", self.command_eps)?;
        positive("jump", self.jump)?;
        non_negative("frozen_for", self.frozen_for)?;
        if let Some(w) = self.stand_window {
            positive("stand_window", w)?;
        }
        non_negative("reach", self.reach)?;
        if self.capacity < 2 {
            return Err(RecoveryError::from(vern_core::ConfigViolation::new(
                "capacity",
                self.capacity as f64,
                "must be at least 2",
            )));
        }
        if self.capacity > Self::MAX_CAPACITY {
            return Err(RecoveryError::from(vern_core::ConfigViolation::new(
                "capacity",
                self.capacity as f64,
                "must be at most 2^20",
            )));
        }
        Ok(())
    }
}

#[derive(Clone, Copy, Debug)]
struct Sample {
    time: f64,
    pose: Pose2<Odom>,
    moving_command: bool,
    /// The command asks to walk: over `trap_window` it would move at least twice
    /// `trap_motion`.
    walking_command: bool,
    /// The command's planar speed, m/s.
    speed: f64,
    /// The speed the command asks of the body's farthest point, m/s.
    sweep: f64,
}

/// Detects freezing, entrapment and collision from the history of observations.
#[derive(Clone, Debug)]
pub struct ProgressMonitor {
    cfg: MonitorConfig,
    history: VecDeque<Sample>,
    skipped: usize,
    restarts: usize,
    frozen_since: Option<f64>,
}

impl ProgressMonitor {
    /// A monitor with `cfg`.
    ///
    /// # Errors
    /// As [`MonitorConfig::validate`].
    ///
    /// # Examples
    /// ```
    /// use vern_core::{Phenomenon, Pose2, Twist2};
    /// use vern_recovery::{MonitorConfig, Observation, ProgressMonitor};
    /// let mut m = ProgressMonitor::new(MonitorConfig::default())?;
    /// let mut seen = None;
    /// // Walking forward commanded, but the legs are caught: the pose does not change.
    /// for k in 0..30 {
    ///     let obs = Observation { time: k as f64 * 0.1, pose: Pose2::new(1.0, 0.0, 0.0),
    ///         command: Twist2::unicycle(0.5, 0.0), frozen: false, collided: false };
    ///     seen = seen.or(m.update(&obs));
    /// }
    /// assert_eq!(seen, Some(Phenomenon::Entrapment));
    /// # Ok::<(), vern_recovery::RecoveryError>(())
    /// ```
    pub fn new(cfg: MonitorConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Self::from_valid(cfg))
    }

    /// A monitor with a configuration known to be valid.
    pub(crate) fn from_valid(cfg: MonitorConfig) -> Self {
        Self {
            history: VecDeque::with_capacity(cfg.capacity),
            cfg,
            skipped: 0,
            restarts: 0,
            frozen_since: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &MonitorConfig {
        &self.cfg
    }

    /// Observations kept.
    pub fn len(&self) -> usize {
        self.history.len()
    }

    /// `true` when no observation is kept.
    pub fn is_empty(&self) -> bool {
        self.history.is_empty()
    }

    /// Observations skipped (non-finite, or going back in time).
    pub fn skipped(&self) -> usize {
        self.skipped
    }

    /// Histories restarted by a jump of the pose.
    pub fn restarts(&self) -> usize {
        self.restarts
    }

    /// Forgets the history (after a recovery, so the old window does not trigger again).
    pub fn reset(&mut self) {
        self.history.clear();
        self.frozen_since = None;
    }

    /// Adds an observation and reports the phenomenon it reveals, if any (collision first,
    /// then freezing by the planner, entrapment, freezing by no progress).
    pub fn update(&mut self, obs: &Observation) -> Option<Phenomenon> {
        let finite = obs.time.is_finite() && obs.pose.is_finite() && obs.command.is_finite();
        let back_in_time = self.history.back().is_some_and(|s| obs.time < s.time);
        if !finite || back_in_time {
            self.skipped += 1;
            return None;
        }
        if let Some(last) = self.history.back()
            && last.pose.position().distance(obs.pose.position()) > self.cfg.jump
        {
            self.history.clear();
            self.restarts += 1;
        }
        let c = obs.command;
        let eps = self.cfg.command_eps;
        self.history.push_back(Sample {
            time: obs.time,
            pose: obs.pose,
            moving_command: c.vx.abs() > eps || c.vy.abs() > eps || c.wz.abs() > eps,
            walking_command: c.vx.hypot(c.vy) * self.cfg.trap_window > 2.0 * self.cfg.trap_motion,
            speed: c.vx.hypot(c.vy),
            sweep: c.vx.hypot(c.vy) + c.wz.abs() * self.cfg.reach,
        });
        // Keep one observation at or before the longest window's start, and no more than the
        // capacity.
        let longest = self
            .cfg
            .freeze_window
            .unwrap_or(0.0)
            .max(self.cfg.trap_window)
            .max(self.cfg.stand_window.unwrap_or(0.0));
        let horizon = obs.time - longest;
        while self.history.len() > 2 && self.history[1].time <= horizon {
            self.history.pop_front();
        }
        while self.history.len() > self.cfg.capacity {
            self.history.pop_front();
        }

        if obs.collided && self.cfg.collisions {
            return Some(Phenomenon::Collision);
        }
        if obs.frozen {
            let since = *self.frozen_since.get_or_insert(obs.time);
            if obs.time - since >= self.cfg.frozen_for - 1e-9 {
                return Some(Phenomenon::Freezing);
            }
        } else {
            self.frozen_since = None;
        }
        if self.entrapped(obs) {
            return Some(Phenomenon::Entrapment);
        }
        if self.no_progress(obs) || self.standing(obs) {
            return Some(Phenomenon::Freezing);
        }
        None
    }

    /// The index of the newest observation at or before `t`, when the history reaches back
    /// that far.
    fn start_of(&self, t: f64) -> Option<usize> {
        let first = self.history.front()?;
        if first.time > t {
            return None;
        }
        // The history is short (a few hundred entries) and ordered by time.
        let i = self.history.partition_point(|s| s.time <= t);
        Some(i.saturating_sub(1))
    }

    fn entrapped(&self, obs: &Observation) -> bool {
        let Some(start) = self.start_of(obs.time - self.cfg.trap_window) else {
            return false;
        };
        let origin = self.history[start].pose;
        let window = || self.history.range(start..);
        // A robot told to walk that only turns on the spot is caught too (legs held in grass
        // can still turn the body); the rotation test is for commands that only turn.
        let walking = window().all(|s| s.walking_command);
        let still = window().all(|s| {
            s.moving_command
                && s.pose.position().distance(origin.position()) < self.cfg.trap_motion
                && (walking || wrap_angle(s.pose.yaw - origin.yaw).abs() < self.cfg.trap_rotation)
        });
        // Told to walk from the window's start (so the body had the whole window to follow):
        // the distance asked for against the path walked. A frozen cycle or a turn on the spot
        // later in the window asks for nothing and does not excuse the rest: a robot caught
        // while it pushed on, then stopped by the planner, then told to turn, is still caught.
        let Some(ratio) = self.cfg.trap_ratio else {
            return still;
        };
        if still || !self.history[start].walking_command {
            return still;
        }
        let (asked, made) =
            window()
                .zip(window().skip(1))
                .fold((0.0, 0.0), |(asked, made), (a, b)| {
                    (
                        asked + a.speed * (b.time - a.time),
                        made + a.pose.position().distance(b.pose.position()),
                    )
                });
        asked >= 2.0 * self.cfg.trap_motion && made < ratio * asked
    }

    /// Over the standing window the commands' sweep speeds average below `command_eps`
    /// (weighted by time), and the robot is still within `min_progress` of where it began.
    fn standing(&self, obs: &Observation) -> bool {
        let Some(window) = self.cfg.stand_window else {
            return false;
        };
        let Some(start) = self.start_of(obs.time - window) else {
            return false;
        };
        let first = &self.history[start];
        let span = obs.time - first.time;
        if span <= 0.0
            || first.pose.position().distance(obs.pose.position()) >= self.cfg.min_progress
        {
            return false;
        }
        let samples = || self.history.range(start..);
        let asked: f64 = samples()
            .zip(samples().skip(1))
            .map(|(a, b)| a.sweep * (b.time - a.time))
            .sum();
        asked < self.cfg.command_eps * span
    }

    fn no_progress(&self, obs: &Observation) -> bool {
        let Some(window) = self.cfg.freeze_window else {
            return false;
        };
        let Some(start) = self.start_of(obs.time - window) else {
            return false;
        };
        self.history[start]
            .pose
            .position()
            .distance(obs.pose.position())
            < self.cfg.min_progress
    }
}
