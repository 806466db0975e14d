//! The fallbacks beside the step aside and the return to safe: backing off a bump, backing up
//! along the travelled path, for a base that cannot move sideways, and waiting; and
//! [`Fallback`], the value a chain holds, with [`FallbackConfig`], the one a file holds.

use vern_core::{Phenomenon, RecoveryFailure, RecoveryRequest, RecoveryStep, Twist2, wrap_angle};

use crate::corridor::Corridor;
use crate::error::{Result, positive};
use crate::return_to_safe::{ReturnConfig, ReturnToSafe};
use crate::safe_points::SafeMemory;
use crate::step_aside::{StepAside, StepAsideConfig};

/// How the robot backs up.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct BackUpConfig {
    /// Backward speed, m/s (default: `0.3`).
    pub speed: f64,
    /// How far back along the travelled path to go, m (default: `1.0`).
    pub distance: f64,
    /// Distance at which the point counts as reached, m (default: `0.15`).
    pub tolerance: f64,
    /// Time allowed, s (default: `8.0`).
    pub timeout: f64,
    /// Gain that turns the robot's rear towards the point, 1/s (default: `1.5`).
    pub k_turn: f64,
    /// Largest yaw rate, rad/s (default: `0.6`).
    pub w_max: f64,
    /// Half-width of the corridor that must be free or pliable, m (default: `0.3`).
    pub clearance: f64,
}

impl Default for BackUpConfig {
    fn default() -> Self {
        Self {
            speed: 0.3,
            distance: 1.0,
            tolerance: 0.15,
            timeout: 8.0,
            k_turn: 1.5,
            w_max: 0.6,
            clearance: 0.3,
        }
    }
}

impl BackUpConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`RecoveryError::InvalidConfig`](crate::RecoveryError::InvalidConfig) for a field that
    /// is NaN or not positive (the clearance may be 0).
    pub fn validate(&self) -> Result<()> {
        positive("speed", self.speed)?;
        positive("distance", self.distance)?;
        positive("tolerance", self.tolerance)?;
        positive("timeout", self.timeout)?;
        positive("k_turn", self.k_turn)?;
        positive("w_max", self.w_max)?;
        crate::error::non_negative("clearance", self.clearance)?;
        Ok(())
    }

    /// The back-off after a bump ([`Fallback::BackOff`]): to the newest safe point at least
    /// 0.5 m behind (the safe points' default spacing), at 0.5 m/s (the return's speed), within
    /// 4 s. From there a Spot-sized body, whose corners sweep 0.6 m from its centre, turns in
    /// place clear of the remembered bump, whose disc begins at its nose (0.55 m).
    pub fn after_bump() -> Self {
        Self {
            speed: 0.5,
            distance: 0.5,
            timeout: 4.0,
            ..Self::default()
        }
    }
}

/// Backs up to the safe point about `distance` behind along the travelled path, rear first,
/// turning only as much as it takes to keep the rear on it: for a base without sideways motion.
/// Not applicable when no such point is reachable.
#[derive(Clone, Debug)]
pub struct BackUp {
    cfg: BackUpConfig,
    corridor: Corridor,
    target: Option<(vern_core::Point2<vern_core::Odom>, f64)>,
}

impl BackUp {
    /// The behaviour with `cfg`.
    ///
    /// # Errors
    /// [`RecoveryError::InvalidConfig`](crate::RecoveryError::InvalidConfig) for a field that is
    /// NaN or not positive.
    pub fn new(cfg: BackUpConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Self::from_valid(cfg))
    }

    /// The behaviour with a configuration known to be valid.
    pub(crate) fn from_valid(cfg: BackUpConfig) -> Self {
        Self {
            cfg,
            corridor: Corridor::default(),
            target: None,
        }
    }

    /// One step.
    ///
    /// # Errors
    /// None of its own; the chain checks the request's values.
    pub fn step(&mut self, req: &RecoveryRequest<'_>, memory: &SafeMemory) -> Result<RecoveryStep> {
        let robot = req.pose.position();
        if self.target.is_none() {
            // Walk the path back from the newest safe point until `distance` away.
            let Some(p) = memory
                .safe_points()
                .rev()
                .find(|p| p.distance(robot) >= self.cfg.distance)
            else {
                return Ok(RecoveryStep::NotApplicable);
            };
            self.corridor.build(req, self.cfg.clearance);
            if !self
                .corridor
                .clear_to(req, req.pose.frame_to_costmap().apply(p))
            {
                return Ok(RecoveryStep::NotApplicable);
            }
            self.target = Some((p, req.time));
        }
        let Some((target, since)) = self.target else {
            return Ok(RecoveryStep::NotApplicable);
        };
        if req.time - since > self.cfg.timeout {
            self.target = None;
            return Ok(RecoveryStep::Failed(RecoveryFailure::TimedOut));
        }
        let t = req.pose.frame_to_costmap().apply(target);
        if t.x.hypot(t.y) <= self.cfg.tolerance {
            self.target = None;
            return Ok(RecoveryStep::Done);
        }
        // The rear points along -x: its error to the target.
        let rear_error = wrap_angle(t.y.atan2(t.x) - core::f64::consts::PI);
        let wz = (self.cfg.k_turn * rear_error).clamp(-self.cfg.w_max, self.cfg.w_max);
        let vx = -self.cfg.speed * rear_error.cos().max(0.0);
        Ok(RecoveryStep::Command(Twist2::new(vx, 0.0, wz)))
    }

    /// Forgets the target.
    pub fn reset(&mut self) {
        self.target = None;
    }
}

/// Stands still for a while (grass settles, a person walks on), then reports done.
#[derive(Clone, Debug)]
pub struct Wait {
    duration: f64,
    since: Option<f64>,
}

impl Wait {
    /// Waiting `duration` seconds.
    ///
    /// # Errors
    /// [`RecoveryError::InvalidConfig`](crate::RecoveryError::InvalidConfig) when `duration` is
    /// NaN or not positive.
    pub fn new(duration: f64) -> Result<Self> {
        positive("wait duration", duration)?;
        Ok(Self::from_valid(duration))
    }

    /// Waiting a duration known to be valid.
    pub(crate) fn from_valid(duration: f64) -> Self {
        Self {
            duration,
            since: None,
        }
    }

    /// One step: zero until the time is up, then done.
    pub fn step(&mut self, req: &RecoveryRequest<'_>) -> RecoveryStep {
        let since = *self.since.get_or_insert(req.time);
        if req.time - since >= self.duration {
            self.since = None;
            RecoveryStep::Done
        } else {
            RecoveryStep::Command(Twist2::ZERO)
        }
    }

    /// Forgets the start time.
    pub fn reset(&mut self) {
        self.since = None;
    }
}

/// A recovery strategy as a value, for a [`RecoveryChain`](crate::RecoveryChain).
#[derive(Clone, Debug)]
pub enum Fallback {
    /// Step across the heading, without turning, and hand back to the planner (our addition;
    /// the standard chain tries it first, and once more after the return as the last way out
    /// of a trap, [`StepAsideConfig::last_way_out`]).
    StepAside(StepAside),
    /// After a collision only (a bump the robot's contact sensing felt), back up a short way
    /// along the travelled path and hand back to the planner: the navigator remembers the
    /// bumped solid as lethal, so the planner goes round it, and a walk back to a safe point
    /// would retrace ground for nothing. Not applicable to freezing or entrapment. The
    /// standard chain tries it after the step aside.
    BackOff(BackUp),
    /// The paper's holonomic return to the safe point nearest the goal.
    ReturnToSafe(ReturnToSafe),
    /// Back up along the travelled path (no sideways motion).
    BackUp(BackUp),
    /// Stand still for a while.
    Wait(Wait),
}

impl Fallback {
    /// The fallback a config describes.
    ///
    /// # Errors
    /// As the config's `validate`, and [`Wait::new`].
    pub fn from_config(config: &FallbackConfig) -> Result<Self> {
        Ok(match *config {
            FallbackConfig::StepAside(c) => Fallback::StepAside(StepAside::new(c)?),
            FallbackConfig::ReturnToSafe(c) => Fallback::ReturnToSafe(ReturnToSafe::new(c)?),
            FallbackConfig::BackOff(c) => Fallback::BackOff(BackUp::new(c)?),
            FallbackConfig::BackUp(c) => Fallback::BackUp(BackUp::new(c)?),
            FallbackConfig::Wait { seconds } => Fallback::Wait(Wait::new(seconds)?),
        })
    }

    /// The name used in reports.
    pub fn name(&self) -> &'static str {
        match self {
            Fallback::StepAside(_) => "step_aside",
            Fallback::BackOff(_) => "back_off",
            Fallback::ReturnToSafe(_) => "return_to_safe",
            Fallback::BackUp(_) => "back_up",
            Fallback::Wait(_) => "wait",
        }
    }

    /// One step; `last_failure` is why the chain's earlier fallbacks gave up, if one did.
    pub(crate) fn step(
        &mut self,
        req: &RecoveryRequest<'_>,
        memory: &SafeMemory,
        last_failure: Option<RecoveryFailure>,
    ) -> Result<RecoveryStep> {
        match self {
            Fallback::StepAside(b) => b.step(req, last_failure),
            Fallback::BackOff(b) if req.phenomenon == Phenomenon::Collision => b.step(req, memory),
            Fallback::BackOff(_) => Ok(RecoveryStep::NotApplicable),
            Fallback::ReturnToSafe(b) => b.step(req, memory),
            Fallback::BackUp(b) => b.step(req, memory),
            Fallback::Wait(b) => Ok(b.step(req)),
        }
    }

    pub(crate) fn reset(&mut self) {
        match self {
            Fallback::StepAside(b) => b.reset(),
            Fallback::BackOff(b) => b.reset(),
            Fallback::ReturnToSafe(b) => b.reset(),
            Fallback::BackUp(b) => b.reset(),
            Fallback::Wait(b) => b.reset(),
        }
    }
}

/// A [`Fallback`] as a parameter file writes it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case", deny_unknown_fields)
)]
pub enum FallbackConfig {
    /// [`Fallback::StepAside`].
    StepAside(StepAsideConfig),
    /// [`Fallback::ReturnToSafe`].
    ReturnToSafe(ReturnConfig),
    /// [`Fallback::BackOff`].
    BackOff(BackUpConfig),
    /// [`Fallback::BackUp`].
    BackUp(BackUpConfig),
    /// [`Fallback::Wait`].
    Wait {
        /// How long, s.
        seconds: f64,
    },
}
