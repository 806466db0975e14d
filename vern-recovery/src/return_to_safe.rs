//! The paper's holonomic return to a safe point (VERN, Sec. V-D, Eqs. 11-12):
//! `p_rec = argmin over safe points p of dist(g, p)` such that the segment from the robot to `p`
//! lies in free or pliable cells, then `[vx, vy] = k_p (p_rec - p_rob)` in the robot frame,
//! saturated, with no rotation (Spot recovers best without turning). Done within a tolerance;
//! a return that takes longer than the timeout has failed. Two refinements of ours are
//! settings: a stalled return steps aside once and heads for its point again
//! ([`ReturnConfig::stall`]), and a point given up is followed by the next
//! ([`ReturnConfig::retry`]).

use vern_core::{Odom, Point2, RecoveryFailure, RecoveryRequest, RecoveryStep};

use crate::corridor::Corridor;
use crate::error::{Result, non_negative, positive};
use crate::safe_points::SafeMemory;
use crate::step_aside::{Phenomena, SIDESTEP, STALL_PROGRESS, Stepper, command_to};

/// The return-to-safe behaviour's gains and limits.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct ReturnConfig {
    /// The phenomena it answers; for the others it is not applicable (default:
    /// [`Phenomena::PAPER`], freezing and entrapment).
    pub phenomena: Phenomena,
    /// Proportional gain `k_p`, 1/s (default: `1.0`).
    pub k_p: f64,
    /// Largest planar speed commanded, m/s (default: `0.5`).
    pub v_max: f64,
    /// Distance at which the point counts as reached, m (default: `0.15`).
    pub tolerance: f64,
    /// Time allowed per point, s (default: `10.0`).
    pub timeout: f64,
    /// A point the robot has not come [`STALL_PROGRESS`] (5 cm) nearer to within this many
    /// seconds is stalled: the robot steps [`SIDESTEP`] to the side of the way, without
    /// turning, where the corridor allows, and heads for the point again; stalled a second
    /// time, the point is given up, as on a timeout. `None` heads for it until the timeout,
    /// as the paper does (default: `Some(1.5)`, the monitor's entrapment window: dense grass
    /// can catch the robot again on its way back, the monitor does not watch a recovery, and
    /// pushing on for the whole timeout held it for 10 s and more).
    pub stall: Option<f64>,
    /// A point given up (timed out or stalled) is followed by the next safe point nearest the
    /// goal; `false` fails instead, as the paper's single point does (default: `true`).
    pub retry: bool,
    /// Half-width of the corridor that must be free or pliable, m (default: `0.3`). A robot
    /// that already stands nearer a lethal cell gets, for that choice, a corridor as wide as
    /// its own clearance less a cell, so that it can leave the way it is facing.
    pub clearance: f64,
    /// Safe points nearer than this to the robot are not candidates (it is there already), m
    /// (default: `0.3`).
    pub min_distance: f64,
}

impl Default for ReturnConfig {
    fn default() -> Self {
        Self {
            phenomena: Phenomena::PAPER,
            k_p: 1.0,
            v_max: 0.5,
            tolerance: 0.15,
            timeout: 10.0,
            stall: Some(1.5),
            retry: true,
            clearance: 0.3,
            min_distance: 0.3,
        }
    }
}

impl ReturnConfig {
    /// The paper's return: to the safe point nearest the goal until it is reached or the
    /// timeout passes, with no step aside on the way and no second point.
    ///
    /// # Examples
    /// ```
    /// let paper = vern_recovery::ReturnConfig::paper();
    /// assert!(paper.stall.is_none() && !paper.retry);
    /// ```
    pub fn paper() -> Self {
        Self {
            stall: None,
            retry: false,
            ..Self::default()
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`RecoveryError::InvalidConfig`](crate::RecoveryError::InvalidConfig) naming the first
    /// field that is NaN or out of range.
    pub fn validate(&self) -> Result<()> {
        positive("k_p", self.k_p)?;
        positive("v_max", self.v_max)?;
        positive("tolerance", self.tolerance)?;
        positive("timeout", self.timeout)?;
        if let Some(stall) = self.stall {
            positive("stall", stall)?;
        }
        non_negative("clearance", self.clearance)?;
        non_negative("min_distance", self.min_distance)?;
        Ok(())
    }
}

/// Returns the robot, sideways or backwards without turning, to the safe point nearest the goal
/// that it can reach through free or pliable cells; a return that stalls steps [`SIDESTEP`]
/// aside once and tries again ([`ReturnConfig::stall`]).
#[derive(Clone, Debug)]
pub struct ReturnToSafe {
    cfg: ReturnConfig,
    corridor: Corridor,
    stepper: Stepper,
    order: Vec<(f64, usize)>,
    target: Option<(Point2<Odom>, f64)>,
    /// The nearest the robot came to the target so far, and when.
    best: (f64, f64),
    /// A sidestep under way: its point and when it began.
    sidestep: Option<(Point2<Odom>, f64)>,
    /// Whether the current target has had its sidestep.
    sidestepped: bool,
    tried: Vec<Point2<Odom>>,
}

impl ReturnToSafe {
    /// The behaviour with `cfg`.
    ///
    /// # Errors
    /// As [`ReturnConfig::validate`].
    pub fn new(cfg: ReturnConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Self::from_valid(cfg))
    }

    /// The behaviour with a configuration known to be valid.
    pub(crate) fn from_valid(cfg: ReturnConfig) -> Self {
        Self {
            cfg,
            corridor: Corridor::default(),
            stepper: Stepper::default(),
            order: Vec::new(),
            target: None,
            best: (f64::INFINITY, 0.0),
            sidestep: None,
            sidestepped: false,
            tried: Vec::new(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ReturnConfig {
        &self.cfg
    }

    /// The point being returned to, if any.
    pub fn target(&self) -> Option<Point2<Odom>> {
        self.target.map(|(p, _)| p)
    }

    /// The recovery point for `req`: the safe point nearest the goal whose corridor from the
    /// robot is free or pliable on `req.costmap`, skipping points already tried and points
    /// within the body's [`reach`](vern_core::Body::reach) of an unsafe spot's edge (the
    /// body standing there would overlap the spot, which the cost map draws as lethal, and it
    /// would freeze again at once); `None` when there is none. Points off the cost map cannot
    /// be checked and are not candidates.
    ///
    /// # Examples
    /// ```
    /// use vern_core::*;
    /// use vern_recovery::{ReturnConfig, ReturnToSafe, SafeMemory};
    /// let mut memory = SafeMemory::new(Default::default())?;
    /// for x in [-3.0, -2.0, -1.0] {
    ///     memory.observe_safe(Pose2::new(x, 0.0, 0.0));
    /// }
    /// let c_va = Grid::new(GridGeometry::centered(200, 200, 0.05)?, 10.0f32); // grass all over
    /// let req = RecoveryRequest {
    ///     time: 0.0, pose: Pose2::default(), goal: Point2::new(5.0, 0.0), costmap: &c_va,
    ///     body: Body::spot(),
    ///     without_own_spots: None, traversable_below: vern_costmap::ClearWeights::default().lethal_threshold(), phenomenon: Phenomenon::Entrapment,
    ///     speed_limit: None,
    ///     distance: None,
    /// };
    /// let mut back = ReturnToSafe::new(ReturnConfig::default())?;
    /// assert_eq!(back.choose(&req, &memory), Some(Point2::new(-1.0, 0.0)));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn choose(
        &mut self,
        req: &RecoveryRequest<'_>,
        memory: &SafeMemory,
    ) -> Option<Point2<Odom>> {
        let robot = req.pose.position();
        self.order.clear();
        for (i, p) in memory.safe_points().enumerate() {
            let tried = self.tried.iter().any(|t| t.distance(p) < 1e-9);
            let margin = req.body.reach();
            let near_unsafe = memory
                .unsafe_spots()
                .iter()
                .any(|u| u.at.distance(p) < u.radius + margin);
            if !tried && !near_unsafe && p.distance(robot) >= self.cfg.min_distance {
                self.order.push((p.distance(req.goal), i));
            }
        }
        self.order
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        if self.order.is_empty() {
            return None;
        }
        self.build_corridor(req);
        let to_c = req.pose.frame_to_costmap();
        self.order.iter().find_map(|&(_, i)| {
            let p = memory.safe_point(i)?;
            self.corridor.clear_to(req, to_c.apply(p)).then_some(p)
        })
    }

    /// Builds the corridor test for `req`, leaving room for a start that keeps less than the
    /// clearance ([`Corridor::open`]).
    fn build_corridor(&mut self, req: &RecoveryRequest<'_>) {
        let c = self.cfg.clearance;
        self.corridor.prepare(req);
        let start = self.corridor.clearance_at(req, Point2::new(0.0, 0.0), c);
        self.corridor.open(req, c, Some(start));
    }

    /// One step of the behaviour, with the safe points of `memory`.
    ///
    /// # Errors
    /// None of its own yet; the chain checks the request's values.
    pub fn step(&mut self, req: &RecoveryRequest<'_>, memory: &SafeMemory) -> Result<RecoveryStep> {
        let fresh = self.target.is_none() && self.sidestep.is_none() && self.tried.is_empty();
        if fresh && !self.cfg.phenomena.contains(req.phenomenon) {
            return Ok(RecoveryStep::NotApplicable);
        }
        let stall = self.cfg.stall.unwrap_or(f64::INFINITY);
        // A sidestep under way: towards its point until there, or stalled too (no nearer
        // by `STALL_PROGRESS` for `stall` seconds: legs still walking the other way must
        // first brake, and dense grass slows a step aside to a fifth of its pace).
        if let Some((p, _)) = self.sidestep {
            let e = req.pose.frame_to_costmap().apply(p);
            let dist = e.x.hypot(e.y);
            if dist < self.best.0 - STALL_PROGRESS {
                self.best = (dist, req.time);
            }
            if dist > self.cfg.tolerance && req.time - self.best.1 <= stall {
                return Ok(RecoveryStep::Command(self.command_to(e)));
            }
            self.sidestep = None;
            self.best = (f64::INFINITY, req.time);
        }
        if let Some((t, since)) = self.target {
            let stalled = req.time - self.best.1 > stall;
            if stalled && !self.sidestepped {
                // Caught on the way: legs held by grass come free moving across the way they
                // were caught, so step aside once, then head for the same point again.
                self.sidestepped = true;
                if let Some(p) =
                    self.stepper
                        .sidestep_point(req, t, SIDESTEP, false, self.cfg.clearance)
                {
                    self.sidestep = Some((p, req.time));
                    self.best = (f64::INFINITY, req.time);
                    let e = req.pose.frame_to_costmap().apply(p);
                    return Ok(RecoveryStep::Command(self.command_to(e)));
                }
            }
            if req.time - since > self.cfg.timeout || stalled {
                self.tried.push(t);
                self.target = None;
            }
        }
        if self.target.is_none() {
            let next = if self.tried.is_empty() || self.cfg.retry {
                self.choose(req, memory)
            } else {
                None
            };
            match next {
                Some(p) => {
                    self.target = Some((p, req.time));
                    self.best = (f64::INFINITY, req.time);
                    self.sidestepped = false;
                }
                None => {
                    let failure = if self.tried.is_empty() {
                        RecoveryFailure::NoReachableSafePoint
                    } else {
                        RecoveryFailure::TimedOut
                    };
                    self.reset();
                    return Ok(RecoveryStep::Failed(failure));
                }
            }
        }
        let Some((target, _)) = self.target else {
            return Ok(RecoveryStep::Failed(RecoveryFailure::NoReachableSafePoint));
        };
        let e = req.pose.frame_to_costmap().apply(target);
        let dist = e.x.hypot(e.y);
        if dist < self.best.0 - STALL_PROGRESS || self.best.0.is_infinite() {
            self.best = (dist, req.time);
        }
        if dist <= self.cfg.tolerance {
            self.reset();
            return Ok(RecoveryStep::Done);
        }
        Ok(RecoveryStep::Command(self.command_to(e)))
    }

    /// `[vx, vy] = k_p * e`, saturated at `v_max`, no rotation; `e` in the robot's frame.
    fn command_to(&self, e: Point2<vern_core::Costmap>) -> vern_core::Twist2 {
        command_to(e, self.cfg.k_p, self.cfg.v_max)
    }

    /// Forgets the target, a sidestep and the candidates tried.
    pub fn reset(&mut self) {
        self.target = None;
        self.sidestep = None;
        self.sidestepped = false;
        self.tried.clear();
    }
}
