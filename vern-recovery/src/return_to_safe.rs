//! The paper's holonomic return to a safe point (VERN, Sec. V-D, Eqs. 11-12):
//! `p_rec = argmin over safe points p of dist(g, p)` such that the segment from the robot to `p`
//! lies in free or pliable cells, then `[vx, vy] = k_p (p_rec - p_rob)` in the robot frame,
//! saturated, with no rotation (Spot recovers best without turning). Done within a tolerance; a
//! candidate that takes longer than the timeout is dropped for the next one.

use vern_core::{
    Costmap, Odom, Phenomenon, Point2, RecoveryFailure, RecoveryRequest, RecoveryStep, Twist2,
};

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
    /// A candidate the robot has not come `STALL_PROGRESS` (5 cm) nearer to within this many
    /// seconds is stalled, s (default: `1.5`, the monitor's entrapment window): the robot
    /// steps `SIDESTEP` (0.5 m) to the side of the way, without turning, where the corridor
    /// test allows, and heads for the point again; stalled a second time, the point is given
    /// up for the next, as on a timeout. Dense grass can catch the robot again on its way
    /// back, the monitor does not watch a recovery, and pushing on for the whole timeout, or
    /// on to the next point behind, held it for 10 s and more.
    pub stall: f64,
    /// Half-width of the corridor that must be free or pliable, m (default: `0.3`). A robot
    /// that already stands nearer a lethal cell gets, for that choice, a corridor as wide as
    /// its own clearance less a cell, so that it can leave the way it is facing.
    pub clearance: f64,
    /// Safe points nearer than this to the robot are not candidates (it is there already), m
    /// (default: `0.3`).
    pub min_distance: f64,
    /// An entrapped robot first steps [`SIDESTEP`] plus the tolerance across its heading,
    /// to the side nearer the goal where the corridor allows, and is done there; only when
    /// neither side is clear does it return to a safe point (default: `true`; `false` is the
    /// paper's behaviour, a return to the safe point nearest the goal). Legs held by grass
    /// come free moving across the way they were caught; walking back to a safe point behind
    /// the unsafe spot's margin (1 m and more) and turning there took 4-6 s, over ground
    /// the robot had just walked, which is the to and fro the paper counts as freezing.
    pub release_first: bool,
    /// A frozen robot (the planner stands, or makes no progress) first takes the same step
    /// aside as an entrapped one with [`ReturnConfig::release_first`], and is done there;
    /// only when neither side is clear does it return to a safe point (default: `true`;
    /// `false` is the paper's behaviour). A step across the heading gives the planner a new
    /// view and new rollouts without walking back over ground just walked, which the paper's
    /// freezing measure counts as to and fro.
    pub step_aside_when_frozen: bool,
    /// After a bump (a collision phenomenon), step aside as an entrapped robot does, the
    /// goal's side first; where the nose is too near the bumped solid for a step straight
    /// across, aside and back, and where neither side is clear, straight back; then done
    /// (default: `true`). With no such step clear the behaviour is not applicable, and a
    /// chain goes on to its next fallback (the standard chain's back-off). `false` treats a
    /// bump as the paper does any phenomenon: a return to the safe point nearest the goal. A
    /// step off the line of the bump nets more than half a metre from every point of the
    /// slow approach, where the back-off along the path walked retraced it.
    pub step_aside_after_bump: bool,
}

impl Default for ReturnConfig {
    fn default() -> Self {
        Self {
            k_p: 1.0,
            v_max: 0.5,
            tolerance: 0.15,
            timeout: 10.0,
            stall: 1.5,
            clearance: 0.3,
            min_distance: 0.3,
            release_first: true,
            step_aside_when_frozen: true,
            step_aside_after_bump: true,
        }
    }
}

impl ReturnConfig {
    /// The paper's return: the defaults without any step aside first, for an entrapped, a
    /// frozen or a bumped robot alike.
    ///
    /// # Examples
    /// ```
    /// let paper = vern_recovery::ReturnConfig::paper();
    /// assert!(!paper.release_first && !paper.step_aside_when_frozen);
    /// assert!(!paper.step_aside_after_bump);
    /// ```
    pub fn paper() -> Self {
        Self {
            release_first: false,
            step_aside_when_frozen: false,
            step_aside_after_bump: false,
            ..Self::default()
        }
    }

    /// Whether a fresh recovery from `phenomenon` steps aside first, and if so whether its
    /// last step may be straight back (after a bump only: the bumped solid is ahead).
    fn steps_aside(&self, phenomenon: Phenomenon) -> Option<bool> {
        let (on, straight_back) = match phenomenon {
            Phenomenon::Entrapment => (self.release_first, false),
            Phenomenon::Freezing => (self.step_aside_when_frozen, false),
            Phenomenon::Collision => (self.step_aside_after_bump, true),
        };
        on.then_some(straight_back)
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
        positive("stall", self.stall)?;
        non_negative("clearance", self.clearance)?;
        non_negative("min_distance", self.min_distance)?;
        Ok(())
    }
}

/// Returns the robot, sideways or backwards without turning, to the safe point nearest the goal
/// that it can reach through free or pliable cells. A return that stalls steps
/// [`SIDESTEP`] aside once and tries again; an entrapped, frozen or bumped robot first steps
/// [`SIDESTEP`] (plus the tolerance) to the side of its heading and is done there, where the
/// corridor allows ([`ReturnConfig::release_first`], [`ReturnConfig::step_aside_when_frozen`],
/// [`ReturnConfig::step_aside_after_bump`]; our additions to the paper's behaviour).
#[derive(Clone, Debug)]
pub struct ReturnToSafe {
    cfg: ReturnConfig,
    corridor: Corridor,
    order: Vec<(f64, usize)>,
    target: Option<(Point2<Odom>, f64)>,
    /// The nearest the robot came to the target so far, and when.
    best: (f64, f64),
    /// A sidestep under way: its point and when it began.
    sidestep: Option<(Point2<Odom>, f64)>,
    /// Whether the current target has had its sidestep.
    sidestepped: bool,
    /// Whether the sidestep under way is a release (no safe point to return to).
    releasing: bool,
    tried: Vec<Point2<Odom>>,
    /// Points along the body (robot frame, along its heading) whose corridors a step aside
    /// tests.
    offsets: Vec<f64>,
}

/// How much nearer the target counts as progress for [`ReturnConfig::stall`], m.
pub const STALL_PROGRESS: f64 = 0.05;

/// How far a stalled return steps aside before it heads for its point again, m (more than
/// the simulator's 0.4 m release distance).
pub const SIDESTEP: f64 = 0.5;

/// How far back along its heading an entrapped robot's second-choice step aside goes, m: when
/// neither side is clear straight across, it steps aside and this far back.
pub const RELEASE_BACK: f64 = 0.4;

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
            best: (f64::INFINITY, 0.0),
            sidestep: None,
            sidestepped: false,
            releasing: false,
            tried: Vec::new(),
            offsets: Vec::new(),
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
        self.build_corridor(req);
        let to_c = req.pose.frame_to_costmap();
        self.order.iter().find_map(|&(_, i)| {
            let p = memory.safe_point(i)?;
            self.corridor.clear_to(to_c.apply(p)).then_some(p)
        })
    }

    /// Builds the corridor test for `req`. A robot already nearer a lethal cell than the
    /// clearance (it slid there, or a trunk turned up beside it) would find every corridor
    /// blocked at its own feet: for this request the clearance is what the start keeps, less a
    /// cell (the segment is tested cell by cell, and the robot's cell centre may lie nearer
    /// than the robot).
    fn build_corridor(&mut self, req: &RecoveryRequest<'_>) {
        let start =
            Corridor::start_clearance(req.costmap, req.traversable_below, self.cfg.clearance);
        self.build_with_start(req, start);
    }

    /// Builds the corridor with the configured clearance, or, where the start keeps less
    /// (`start`, m), with that less a cell.
    fn build_with_start(&mut self, req: &RecoveryRequest<'_>, start: f64) {
        let clearance = if start < self.cfg.clearance {
            (start - req.costmap.resolution()).max(0.0)
        } else {
            self.cfg.clearance
        };
        self.corridor
            .build(req.costmap, req.traversable_below, clearance);
    }

    /// A point `dist` metres to the left or right of the way to `target`, whichever the
    /// corridor test clears (left first, or with `toward_goal` the side nearer the goal
    /// first), `None` when neither.
    fn sidestep_point(
        &mut self,
        req: &RecoveryRequest<'_>,
        target: Point2<Odom>,
        dist: f64,
        toward_goal: bool,
    ) -> Option<Point2<Odom>> {
        let robot = req.pose.position();
        let (dx, dy) = (target.x - robot.x, target.y - robot.y);
        let len = dx.hypot(dy);
        if len.is_nan() || len <= 1e-9 {
            return None;
        }
        let (nx, ny) = (-dy / len * dist, dx / len * dist);
        let left = Point2::new(robot.x + nx, robot.y + ny);
        let right = Point2::new(robot.x - nx, robot.y - ny);
        // Left first unless the right is nearer the goal by more than a centimetre.
        let sides = if toward_goal && right.distance(req.goal) < left.distance(req.goal) - 0.01 {
            [right, left]
        } else {
            [left, right]
        };
        self.build_swept_corridor(req);
        self.first_clear(req, &sides)
    }

    /// The first of `points` the swept body reaches through the corridor built by
    /// [`Self::build_swept_corridor`].
    fn first_clear(
        &self,
        req: &RecoveryRequest<'_>,
        points: &[Point2<Odom>],
    ) -> Option<Point2<Odom>> {
        let to_c = req.pose.frame_to_costmap();
        points.iter().copied().find(|&p| {
            let e = to_c.apply(p);
            self.offsets.iter().all(|&o| {
                let from = Point2::new(o, 0.0);
                self.corridor.clear_between(from, Point2::new(e.x + o, e.y))
            })
        })
    }

    /// Builds the corridor test for a step that sweeps the body: the points along the body at
    /// most `clearance` apart, out to where the clearance covers the corners (see
    /// below), into `offsets` (robot frame, along its heading),
    /// and a clearance no larger than what the nearest of them keeps at the start, less a
    /// cell (as [`Self::build_corridor`] does for the centre).
    fn build_swept_corridor(&mut self, req: &RecoveryRequest<'_>) {
        let c = self.cfg.clearance;
        // A step aside sweeps the whole body across its heading, so its corridor is tested
        // from points along the body, nose to tail, at most `clearance` apart, out to where a
        // circle of radius c about (reach, 0) passes through the corner (half_length,
        // half_width): with a clearance below the half width it cannot, and they reach the
        // nose and tail. Tested from the centre alone, a robot stepping out of an entrapment
        // put its tail on a trunk behind it.
        let (half_length, w) = req.body.half_extents();
        let reach = (half_length - (c * c - w * w).max(0.0).sqrt()).max(0.0);
        let n = if c > 0.0 {
            (reach / c).ceil().min(64.0) as usize
        } else {
            0
        };
        self.offsets.clear();
        self.offsets.push(0.0);
        for k in 1..=n {
            let o = reach * k as f64 / n as f64;
            self.offsets.extend([o, -o]);
        }
        let start = self
            .offsets
            .iter()
            .map(|&o| {
                let at = Point2::new(o, 0.0);
                Corridor::clearance_at(req.costmap, req.traversable_below, at, c)
            })
            .fold(c, f64::min);
        self.build_with_start(req, start);
    }

    /// One step of the behaviour, with the safe points of `memory`.
    ///
    /// # Errors
    /// None of its own yet; the chain checks the request's values.
    pub fn step(&mut self, req: &RecoveryRequest<'_>, memory: &SafeMemory) -> Result<RecoveryStep> {
        // A sidestep under way: towards its point until there, or stalled too (no nearer
        // by `STALL_PROGRESS` for `stall` seconds: legs still walking the other way must
        // first brake, and dense grass slows a step aside to a fifth of its pace).
        if let Some((p, _)) = self.sidestep {
            let e = req.pose.frame_to_costmap().apply(p);
            let dist = e.x.hypot(e.y);
            if dist < self.best.0 - STALL_PROGRESS {
                self.best = (dist, req.time);
            }
            if dist > self.cfg.tolerance && req.time - self.best.1 <= self.cfg.stall {
                return Ok(RecoveryStep::Command(self.command_to(e)));
            }
            self.sidestep = None;
            self.best = (f64::INFINITY, req.time);
            if self.releasing {
                // Stepped off the line it was caught on: planning may go on from here.
                self.reset();
                return Ok(RecoveryStep::Done);
            }
        }
        if let Some((t, since)) = self.target {
            let stalled = req.time - self.best.1 > self.cfg.stall;
            if stalled && !self.sidestepped {
                // Caught on the way: legs held by grass come free moving across the way they
                // were caught, so step aside once, then head for the same point again.
                self.sidestepped = true;
                if let Some(p) = self.sidestep_point(req, t, SIDESTEP, false) {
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
        let fresh = self.target.is_none() && self.tried.is_empty();
        let fresh_entrapment = fresh && req.phenomenon == Phenomenon::Entrapment;
        if fresh && let Some(straight_back) = self.cfg.steps_aside(req.phenomenon) {
            match self.release(req, straight_back) {
                Some(step) => return Ok(step),
                // After a bump a walk back to a safe point retraces the approach for
                // nothing: the chain's back-off follows instead.
                None if req.phenomenon == Phenomenon::Collision => {
                    return Ok(RecoveryStep::NotApplicable);
                }
                None => {}
            }
        }
        if self.target.is_none() {
            match self.choose(req, memory) {
                Some(p) => {
                    self.target = Some((p, req.time));
                    self.best = (f64::INFINITY, req.time);
                    self.sidestepped = false;
                }
                None => {
                    if fresh_entrapment
                        && !self.cfg.release_first
                        && let Some(step) = self.release(req, false)
                    {
                        return Ok(step);
                    }
                    // The last way out of a trap: the same steps, and straight back, over
                    // the map without this behaviour's own unsafe spots (grass it was caught
                    // or froze in before, not solids).
                    if let (true, Some(costmap)) = (fresh_entrapment, req.without_own_spots) {
                        let spot_free = RecoveryRequest {
                            costmap,
                            without_own_spots: None,
                            ..*req
                        };
                        if let Some(step) = self.release(&spot_free, true) {
                            return Ok(step);
                        }
                    }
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

    /// The release of an entrapped robot: legs held by grass come free moving across the way
    /// they were caught, so it steps to the side of its heading, the side nearer the goal
    /// first, where the corridor allows, the whole [`SIDESTEP`] (the point is set the
    /// tolerance further), and is done there. When neither side is clear, the same step
    /// aside with [`RELEASE_BACK`] backwards in it (a step that keeps the nose off what stands
    /// beside the way ahead), the goal's side first; with `straight_back`, then the step
    /// straight back. `None` when none of them is clear.
    fn release(&mut self, req: &RecoveryRequest<'_>, straight_back: bool) -> Option<RecoveryStep> {
        let h = req.pose.yaw;
        let at = req.pose.position();
        let ahead = Point2::new(at.x + h.cos(), at.y + h.sin());
        let dist = SIDESTEP + self.cfg.tolerance;
        let p = match self.sidestep_point(req, ahead, dist, true) {
            Some(p) => p,
            None => {
                // The corridor is built; the points aside, moved back along the heading.
                let (c, s) = (h.cos(), h.sin());
                let aside = |side: f64| {
                    Point2::new(
                        at.x - RELEASE_BACK * c - side * dist * s,
                        at.y - RELEASE_BACK * s + side * dist * c,
                    )
                };
                let (left, right) = (aside(1.0), aside(-1.0));
                let sides = if right.distance(req.goal) < left.distance(req.goal) - 0.01 {
                    [right, left]
                } else {
                    [left, right]
                };
                let back = Point2::new(at.x - dist * c, at.y - dist * s);
                match self.first_clear(req, &sides) {
                    Some(p) => p,
                    None if straight_back => self.first_clear(req, &[back])?,
                    None => return None,
                }
            }
        };
        self.sidestep = Some((p, req.time));
        self.best = (f64::INFINITY, req.time);
        self.releasing = true;
        let e = req.pose.frame_to_costmap().apply(p);
        Some(RecoveryStep::Command(self.command_to(e)))
    }

    /// `[vx, vy] = k_p * e`, saturated at `v_max`, no rotation; `e` in the robot's frame.
    fn command_to(&self, e: Point2<Costmap>) -> Twist2 {
        let (mut vx, mut vy) = (self.cfg.k_p * e.x, self.cfg.k_p * e.y);
        let speed = vx.hypot(vy);
        if speed > self.cfg.v_max {
            vx *= self.cfg.v_max / speed;
            vy *= self.cfg.v_max / speed;
        }
        Twist2::new(vx, vy, 0.0)
    }

    /// Forgets the target, a sidestep and the candidates tried.
    pub fn reset(&mut self) {
        self.target = None;
        self.sidestep = None;
        self.sidestepped = false;
        self.releasing = false;
        self.tried.clear();
    }
}
