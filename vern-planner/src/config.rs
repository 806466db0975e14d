//! The planner's configuration, validated where it is used.

use crate::error::{PlannerError, Result, non_negative, positive};

/// Which velocity space the planner samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Form {
    /// The paper's `(v, w)`: forward speed and yaw rate (`V_s = [v_min, v_max] x [-w_max, w_max]`).
    Unicycle,
    /// `(vx, vy, w)` for a legged (holonomic) base: the paper's stated future work.
    Holonomic,
}

/// How velocities are sampled from the dynamic window.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Sampling {
    /// `v x w (x vy)` values spread evenly over the window, edges included (1 takes the
    /// window's midpoint).
    Count {
        /// Forward-speed samples.
        v: usize,
        /// Yaw-rate samples.
        w: usize,
        /// Sideways-speed samples (holonomic form only).
        vy: usize,
    },
    /// Steps from the window's lower edge up to but excluding its upper edge, as `numpy.arange`
    /// counts them (PythonRobotics' DWA samples this way).
    Resolution {
        /// Forward-speed step, m/s.
        v: f64,
        /// Yaw-rate step, rad/s.
        w: f64,
        /// Sideways-speed step, m/s (holonomic form only).
        vy: f64,
    },
}

/// A term of the objective, minimised over the admissible samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Critic {
    /// `head`: the angle between the heading at the rollout's end and the direction from there
    /// to the goal, in `[0, pi]` rad.
    Heading,
    /// `obs`, the paper's obstacle term: the sum of `C_VA` over the cells under the rollout's
    /// states (each cell counted once per visit).
    Obstacle,
    /// Fox's distance term as a cost: `1 / (smallest distance from a rollout state to a lethal
    /// cell)`, 1/m.
    Clearance,
    /// `vel`: `v_max - v`, `v` the forward speed in both forms, m/s. A holonomic robot earns
    /// nothing for walking sideways: rewarded for its planar speed it crabbed at full sideways
    /// speed wherever it went, into the ground its forward camera had not classified.
    Velocity,
    /// Progress along the request's guide path: the distance from the rollout's end to the
    /// nearest path point, minus how far along the path that point lies, m (lower is better;
    /// 0 for every sample when the request has no path). Unlike [`Critic::Heading`], it
    /// rewards a rollout that curves onto a path leading around an obstacle the goal lies
    /// behind.
    PathProgress,
}

/// A critic with its weight `gamma`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct WeightedCritic {
    /// The critic.
    pub critic: Critic,
    /// Its weight (>= 0).
    pub weight: f64,
}

impl WeightedCritic {
    /// `critic` weighted by `weight`.
    pub const fn new(critic: Critic, weight: f64) -> Self {
        Self { critic, weight }
    }
}

/// PythonRobotics' rule against stalling in front of an obstacle: when the chosen and the
/// current forward speeds are both below `speed_below`, the yaw rate is replaced by `yaw_rate`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct StallRule {
    /// Speed under which the robot counts as stalled, m/s.
    pub speed_below: f64,
    /// The yaw rate commanded instead, rad/s.
    pub yaw_rate: f64,
}

/// The Dynamic Window planner's configuration.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct DwaConfig {
    /// The velocity space (default: [`Form::Unicycle`]).
    pub form: Form,
    /// Lowest forward speed, m/s (default: `0.0`, the paper's `V_s`).
    pub v_min: f64,
    /// Largest forward speed, m/s (default: `1.0`).
    pub v_max: f64,
    /// Largest sideways speed, m/s, holonomic form (default: `0.5`).
    pub vy_max: f64,
    /// Largest yaw rate, rad/s (default: `1.0`).
    pub w_max: f64,
    /// Forward acceleration limit, m/s^2 (default: `1.0`).
    pub acc_v: f64,
    /// Sideways acceleration limit, m/s^2 (default: `1.0`).
    pub acc_vy: f64,
    /// Yaw acceleration limit, rad/s^2 (default: `2.0`).
    pub acc_w: f64,
    /// Braking deceleration of Fox's admissibility rule `v <= sqrt(2 dist brake)`, m/s^2
    /// (default: `1.0`).
    pub brake_accel: f64,
    /// Control period: the dynamic window spans what is reachable within it, s (default: `0.1`).
    pub control_period: f64,
    /// Rollout horizon, s (default: `2.0`).
    pub sim_time: f64,
    /// Rollout step, s (default: `0.1`).
    pub dt: f64,
    /// Rollout states beyond the start; `None` takes `round(sim_time / dt)` (default: `None`).
    pub rollout_steps: Option<usize>,
    /// How the window is sampled (default: 11 x 21 x 5).
    pub sampling: Sampling,
    /// The objective's terms (default: the paper's three, heading 1.0, obstacle 0.5, velocity
    /// 1.0, and Fox's clearance 0.5. Normalised, the obstacle sum grows with the distance a
    /// rollout covers in grass, so its weight stays below the velocity's or the robot would
    /// stand still in a meadow; bushes and trees are lethal, so without the clearance term
    /// nothing keeps the robot off them but admissibility, and it hugs them).
    pub critics: Vec<WeightedCritic>,
    /// Normalise each term to `[0, 1]` over the candidates before weighting, the paper's `sigma`
    /// (default: `true`).
    pub normalize: bool,
    /// A tile region costlier than this makes the next cycle cautious (default: `20.0`).
    pub cautious_threshold: f32,
    /// The smallest factor caution may scale the velocity space by (default: `0.3`).
    pub cautious_floor: f64,
    /// An anti-stall rule (default: `None`).
    pub stall: Option<StallRule>,
    /// Among samples of equal cost the later one wins, as PythonRobotics' `<=` does (default:
    /// `false`, the first wins).
    pub prefer_later_ties: bool,
}

impl Default for DwaConfig {
    fn default() -> Self {
        Self {
            form: Form::Unicycle,
            v_min: 0.0,
            v_max: 1.0,
            vy_max: 0.5,
            w_max: 1.0,
            acc_v: 1.0,
            acc_vy: 1.0,
            acc_w: 2.0,
            brake_accel: 1.0,
            control_period: 0.1,
            sim_time: 2.0,
            dt: 0.1,
            rollout_steps: None,
            sampling: Sampling::Count {
                v: 11,
                w: 21,
                vy: 5,
            },
            critics: vec![
                WeightedCritic::new(Critic::Heading, 1.0),
                WeightedCritic::new(Critic::Obstacle, 0.5),
                WeightedCritic::new(Critic::Velocity, 1.0),
                WeightedCritic::new(Critic::Clearance, 0.5),
            ],
            normalize: true,
            cautious_threshold: 20.0,
            cautious_floor: 0.3,
            stall: None,
            prefer_later_ties: false,
        }
    }
}

impl DwaConfig {
    /// A Spot-class legged robot ([`Body::spot`](vern_core::Body::spot)) driven in the paper's
    /// `(v, w)` form: up to 1 m/s and 1 rad/s, 2.5 s rollouts at 0.1 s, 11 x 21 samples, and the default critics
    /// plus [`Critic::PathProgress`] at 1.0 (it acts only on requests that carry a guide path,
    /// and draws the robot round an obstacle that the goal lies behind).
    pub fn spot() -> Self {
        Self {
            v_max: 1.0,
            w_max: 1.0,
            acc_v: 1.5,
            acc_w: 3.0,
            brake_accel: 1.5,
            sim_time: 2.5,
            critics: vec![
                WeightedCritic::new(Critic::Heading, 1.0),
                WeightedCritic::new(Critic::Obstacle, 0.5),
                WeightedCritic::new(Critic::Velocity, 1.0),
                WeightedCritic::new(Critic::Clearance, 0.5),
                WeightedCritic::new(Critic::PathProgress, 1.0),
            ],
            ..Self::default()
        }
    }

    /// The Spot preset in the holonomic form, 11 x 21 x 11 samples (sideways up to 0.5 m/s).
    pub fn spot_holonomic() -> Self {
        Self {
            form: Form::Holonomic,
            vy_max: 0.5,
            acc_vy: 1.0,
            sampling: Sampling::Count {
                v: 11,
                w: 21,
                vy: 11,
            },
            ..Self::spot()
        }
    }

    /// PythonRobotics' DWA scenario in our terms: speeds in [-0.5, 1.0] m/s and yaw rates in
    /// +/-40 deg/s, accelerations 0.2 m/s^2 and 40 deg/s^2, samples every 0.01 m/s and 0.1 deg/s,
    /// 31 states of 0.1 s (for its 1 m round robot, [`Body::circle`](vern_core::Body::circle)
    /// of 1 m), its three cost terms unnormalised
    /// (0.15 heading, 1.0 speed, 1.0 / clearance), its stall rule and its tie rule (later samples
    /// win), and no braking rule. From rest it rolls out 400 samples.
    pub fn pythonrobotics() -> Self {
        use core::f64::consts::PI;
        let max_yaw_accel = 40.0 * PI / 180.0;
        Self {
            form: Form::Unicycle,
            v_min: -0.5,
            v_max: 1.0,
            w_max: 40.0 * PI / 180.0,
            acc_v: 0.2,
            acc_w: max_yaw_accel,
            // It has no braking rule: a deceleration this large never forbids a sample.
            brake_accel: 1e6,
            control_period: 0.1,
            dt: 0.1,
            sim_time: 3.0,
            // The start state, then one state per step while the elapsed time is <= 3.0 s.
            rollout_steps: Some(31),
            sampling: Sampling::Resolution {
                v: 0.01,
                w: 0.1 * PI / 180.0,
                vy: 0.01,
            },
            critics: vec![
                WeightedCritic::new(Critic::Heading, 0.15),
                WeightedCritic::new(Critic::Velocity, 1.0),
                WeightedCritic::new(Critic::Clearance, 1.0),
            ],
            normalize: false,
            cautious_threshold: f32::INFINITY,
            stall: Some(StallRule {
                speed_below: 0.001,
                yaw_rate: -max_yaw_accel,
            }),
            prefer_later_ties: true,
            ..Self::default()
        }
    }

    /// The rollout states beyond the start.
    pub fn steps(&self) -> usize {
        self.rollout_steps
            .unwrap_or_else(|| (self.sim_time / self.dt).round().max(1.0) as usize)
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`PlannerError::InvalidConfig`] naming the first field that is NaN, infinite where it
    /// must be finite, out of range, or inconsistent with another (`v_min > v_max`, `dt >
    /// sim_time`, no critic, more than 10^6 samples).
    ///
    /// # Examples
    /// ```
    /// let mut cfg = vern_planner::DwaConfig::default();
    /// assert!(cfg.validate().is_ok());
    /// cfg.v_max = f64::NAN;
    /// assert!(cfg.validate().unwrap_err().to_string().contains("v_max"));
    /// ```
    pub fn validate(&self) -> Result<()> {
        let bad = |field, value, reason| {
            Err(PlannerError::from(vern_core::ConfigViolation::new(
                field, value, reason,
            )))
        };
        positive("v_max", self.v_max)?;
        if !self.v_min.is_finite() || self.v_min > self.v_max {
            return bad("v_min", self.v_min, "must be finite and <= v_max");
        }
        positive("w_max", self.w_max)?;
        non_negative("vy_max", self.vy_max)?;
        positive("acc_v", self.acc_v)?;
        positive("acc_vy", self.acc_vy)?;
        positive("acc_w", self.acc_w)?;
        positive("brake_accel", self.brake_accel)?;
        positive("control_period", self.control_period)?;
        positive("sim_time", self.sim_time)?;
        positive("dt", self.dt)?;
        if self.dt > self.sim_time {
            return bad("dt", self.dt, "must not exceed sim_time");
        }
        let steps = self.steps();
        if steps == 0 || steps > 10_000 {
            return bad("rollout_steps", steps as f64, "must be in 1..=10000");
        }
        let holo = self.form == Form::Holonomic;
        match self.sampling {
            Sampling::Count { v, w, vy } => {
                for (field, n) in [("sampling.v", v), ("sampling.w", w), ("sampling.vy", vy)] {
                    if n == 0 {
                        return bad(field, 0.0, "needs at least one sample");
                    }
                }
                let total = v
                    .saturating_mul(w)
                    .saturating_mul(if holo { vy } else { 1 });
                if total > 1_000_000 {
                    return bad("sampling", total as f64, "at most 10^6 samples");
                }
            }
            Sampling::Resolution { v, w, vy } => {
                positive("sampling.v", v)?;
                positive("sampling.w", w)?;
                if holo {
                    positive("sampling.vy", vy)?;
                }
                let nv = (2.0 * self.acc_v * self.control_period / v).ceil() + 1.0;
                let nw = (2.0 * self.acc_w * self.control_period / w).ceil() + 1.0;
                let nvy = if holo {
                    (2.0 * self.acc_vy * self.control_period / vy).ceil() + 1.0
                } else {
                    1.0
                };
                if nv * nw * nvy > 1e6 {
                    return bad("sampling", nv * nw * nvy, "at most 10^6 samples");
                }
            }
        }
        if self.critics.is_empty() {
            return bad("critics", 0.0, "needs at least one critic");
        }
        for c in &self.critics {
            non_negative("critics.weight", c.weight)?;
        }
        if self.cautious_threshold.is_nan() || self.cautious_threshold < 0.0 {
            return bad(
                "cautious_threshold",
                self.cautious_threshold as f64,
                "must be >= 0 (inf: never cautious)",
            );
        }
        if !(self.cautious_floor > 0.0 && self.cautious_floor <= 1.0) {
            return bad("cautious_floor", self.cautious_floor, "must be in (0, 1]");
        }
        if let Some(s) = self.stall {
            non_negative("stall.speed_below", s.speed_below)?;
            if !s.yaw_rate.is_finite() {
                return bad("stall.yaw_rate", s.yaw_rate, "must be finite");
            }
        }
        Ok(())
    }
}
