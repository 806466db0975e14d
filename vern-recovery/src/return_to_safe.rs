//! The paper's holonomic return to a safe point (VERN, Sec. V-D, Eqs. 11-12):
//! `p_rec = argmin over safe points p of dist(g, p)` such that the segment from the robot to `p`
//! lies in free or pliable cells, then `[vx, vy] = k_p (p_rec - p_rob)` in the robot frame,
//! saturated, with no rotation (Spot recovers best without turning). Done within a tolerance; a
//! candidate that takes longer than the timeout is dropped for the next one.

use vern_core::{Odom, Point2, RecoveryFailure, RecoveryRequest, RecoveryStep, Twist2};

use crate::corridor::Corridor;
use crate::error::{Result, non_negative, positive};
use crate::safe_points::SafeMemory;

/// The return-to-safe behaviour's gains and limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReturnConfig {
    /// Proportional gain `k_p`, 1/s (default: `1.0`).
    pub k_p: f64,
    /// Largest planar speed commanded, m/s (default: `0.5`).
    pub v_max: f64,
    /// Distance at which the point counts as reached, m (default: `0.15`).
    pub tolerance: f64,
    /// Time allowed per candidate before the next one is tried, s (default: `10.0`).
    pub timeout: f64,
    /// Half-width of the corridor that must be free or pliable, m (default: `0.3`). A robot
    /// that already stands nearer a lethal cell gets, for that choice, a corridor as wide as
    /// its own clearance less a cell, so that it can leave the way it is facing.
    pub clearance: f64,
    /// Safe points nearer than this to the robot are not candidates (it is there already), m
    /// (default: `0.3`).
    pub min_distance: f64,
    /// Safe points closer than this to the edge of an unsafe spot are not candidates: the
    /// robot's body standing there would overlap the spot, which the cost map draws as lethal,
    /// and it would freeze again at once (default: `0.6`, a Spot-sized half length).
    pub unsafe_margin: f64,
}

impl Default for ReturnConfig {
    fn default() -> Self {
        Self {
            k_p: 1.0,
            v_max: 0.5,
            tolerance: 0.15,
            timeout: 10.0,
            clearance: 0.3,
            min_distance: 0.3,
            unsafe_margin: 0.6,
        }
    }
}

impl ReturnConfig {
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
        non_negative("clearance", self.clearance)?;
        non_negative("min_distance", self.min_distance)?;
        non_negative("unsafe_margin", self.unsafe_margin)?;
        Ok(())
    }
}

/// Returns the robot, sideways or backwards without turning, to the safe point nearest the goal
/// that it can reach through free or pliable cells.
#[derive(Clone, Debug)]
pub struct ReturnToSafe {
    cfg: ReturnConfig,
    corridor: Corridor,
    order: Vec<(f64, usize)>,
    target: Option<(Point2<Odom>, f64)>,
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
            order: Vec::new(),
            target: None,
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
    /// within `unsafe_margin` of an unsafe spot; `None` when there is none. Points off the cost map cannot be checked and are not candidates.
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
    ///     traversable_below: 46.0, phenomenon: Phenomenon::Entrapment,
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
            let margin = self.cfg.unsafe_margin;
            let near_unsafe = memory
                .unsafe_spots()
                .any(|(u, r)| u.distance(p) < r + margin);
            if !tried && !near_unsafe && p.distance(robot) >= self.cfg.min_distance {
                self.order.push((p.distance(req.goal), i));
            }
        }
        self.order
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        if self.order.is_empty() {
            return None;
        }
        // A robot already nearer a lethal cell than the clearance (it slid there, or a trunk
        // turned up beside it) would find every corridor blocked at its own feet: for this
        // request the clearance is what the start keeps, less a cell (the segment is tested
        // cell by cell, and the robot's cell centre may lie nearer than the robot).
        let start =
            Corridor::start_clearance(req.costmap, req.traversable_below, self.cfg.clearance);
        let clearance = if start < self.cfg.clearance {
            (start - req.costmap.resolution()).max(0.0)
        } else {
            self.cfg.clearance
        };
        self.corridor
            .build(req.costmap, req.traversable_below, clearance);
        let to_c = req.pose.frame_to_costmap();
        self.order.iter().find_map(|&(_, i)| {
            let p = memory.safe_point(i)?;
            self.corridor.clear_to(to_c.apply(p)).then_some(p)
        })
    }

    /// One step of the behaviour, with the safe points of `memory`.
    ///
    /// # Errors
    /// None of its own yet; the chain checks the request's values.
    pub fn step(&mut self, req: &RecoveryRequest<'_>, memory: &SafeMemory) -> Result<RecoveryStep> {
        if let Some((t, since)) = self.target {
            if req.time - since > self.cfg.timeout {
                self.tried.push(t);
                self.target = None;
            }
        }
        if self.target.is_none() {
            match self.choose(req, memory) {
                Some(p) => self.target = Some((p, req.time)),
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
        if dist <= self.cfg.tolerance {
            self.reset();
            return Ok(RecoveryStep::Done);
        }
        let (mut vx, mut vy) = (self.cfg.k_p * e.x, self.cfg.k_p * e.y);
        let speed = vx.hypot(vy);
        if speed > self.cfg.v_max {
            vx *= self.cfg.v_max / speed;
            vy *= self.cfg.v_max / speed;
        }
        Ok(RecoveryStep::Command(Twist2::new(vx, vy, 0.0)))
    }

    /// Forgets the target and the candidates tried.
    pub fn reset(&mut self) {
        self.target = None;
        self.tried.clear();
    }
}
