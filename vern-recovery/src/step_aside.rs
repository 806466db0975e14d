//! The step aside (our addition to the paper's recovery): an entrapped, frozen or bumped robot
//! steps across its heading, without turning, and planning resumes from there. Legs held by
//! grass come free moving across the way they were caught; a frozen planner gets a new view and
//! new rollouts; and the robot does not walk back over ground it has just crossed, which the
//! paper's freezing measure counts as to and fro.

use vern_core::{Odom, Phenomenon, Point2, RecoveryFailure, RecoveryRequest, RecoveryStep, Twist2};

use crate::corridor::Corridor;
use crate::error::{Result, non_negative, positive};

/// How much nearer its point counts as progress for a step's stall test, m.
pub const STALL_PROGRESS: f64 = 0.05;

/// How far a step aside goes across the heading, m (more than the simulator's 0.4 m release
/// distance); a release's point lies the tolerance further.
pub const SIDESTEP: f64 = 0.5;

/// How far back along its heading the second-choice step aside goes, m: when neither side is
/// clear straight across, the robot steps aside and this far back.
pub const RELEASE_BACK: f64 = 0.4;

/// Which adverse phenomena a fallback answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Phenomena {
    /// [`Phenomenon::Freezing`].
    pub freezing: bool,
    /// [`Phenomenon::Entrapment`].
    pub entrapment: bool,
    /// [`Phenomenon::Collision`].
    pub collision: bool,
}

impl Phenomena {
    /// Every phenomenon.
    pub const ALL: Self = Self {
        freezing: true,
        entrapment: true,
        collision: true,
    };

    /// None.
    pub const NONE: Self = Self {
        freezing: false,
        entrapment: false,
        collision: false,
    };

    /// The paper's: freezing and entrapment.
    pub const PAPER: Self = Self {
        collision: false,
        ..Self::ALL
    };

    /// Entrapment alone.
    pub const ENTRAPMENT: Self = Self {
        entrapment: true,
        ..Self::NONE
    };

    /// Collision alone.
    pub const COLLISION: Self = Self {
        collision: true,
        ..Self::NONE
    };

    /// Whether `p` is among them.
    pub fn contains(&self, p: Phenomenon) -> bool {
        match p {
            Phenomenon::Freezing => self.freezing,
            Phenomenon::Entrapment => self.entrapment,
            Phenomenon::Collision => self.collision,
        }
    }
}

/// `[vx, vy] = k_p * e`, saturated at `v_max`, no rotation; `e` in the robot's frame.
pub(crate) fn command_to(e: Point2<vern_core::Costmap>, k_p: f64, v_max: f64) -> Twist2 {
    let (mut vx, mut vy) = (k_p * e.x, k_p * e.y);
    let speed = vx.hypot(vy);
    if speed > v_max {
        vx *= v_max / speed;
        vy *= v_max / speed;
    }
    Twist2::new(vx, vy, 0.0)
}

/// The corridor test of a step that sweeps the whole body, and the points such a step goes
/// to; the step aside and the return's stalled-return step share it.
#[derive(Clone, Debug, Default)]
pub(crate) struct Stepper {
    corridor: Corridor,
    /// Points along the body (robot frame, along its heading) whose corridors a step tests.
    offsets: Vec<f64>,
}

impl Stepper {
    /// Builds the corridor test for a step that sweeps the body: the points along the body at
    /// most `clearance` apart, out to where a circle of radius `clearance` about them passes
    /// through the body's corners, and a clearance no larger than what the nearest of them
    /// keeps at the start, less a cell. Tested from the centre alone, a robot stepping out of
    /// an entrapment put its tail on a trunk behind it; tested from points that stopped
    /// `clearance` short of nose and tail, its rear corner struck one.
    fn build_swept_corridor(&mut self, req: &RecoveryRequest<'_>, clearance: f64) {
        let c = clearance;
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
        self.corridor.prepare(req);
        let start = self
            .offsets
            .iter()
            .map(|&o| self.corridor.clearance_at(req, Point2::new(o, 0.0), c))
            .fold(c, f64::min);
        self.corridor.open(req, clearance, Some(start));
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
                self.corridor
                    .clear_between(req, from, Point2::new(e.x + o, e.y))
            })
        })
    }

    /// A point `dist` metres to the left or right of the way to `target`, whichever the swept
    /// corridor clears (left first, or with `toward_goal` the side nearer the goal first),
    /// `None` when neither.
    pub(crate) fn sidestep_point(
        &mut self,
        req: &RecoveryRequest<'_>,
        target: Point2<Odom>,
        dist: f64,
        toward_goal: bool,
        clearance: f64,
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
        self.build_swept_corridor(req, clearance);
        self.first_clear(req, &sides)
    }

    /// Where a step aside goes: `dist` across the heading, the side nearer the goal first;
    /// when neither side is clear, aside with [`RELEASE_BACK`] backwards in it (a step that
    /// keeps the nose off what stands beside the way ahead), the goal's side first; with
    /// `straight_back`, then `dist` straight back. `None` when none of them is clear.
    pub(crate) fn release_point(
        &mut self,
        req: &RecoveryRequest<'_>,
        dist: f64,
        clearance: f64,
        straight_back: bool,
    ) -> Option<Point2<Odom>> {
        let h = req.pose.yaw;
        let at = req.pose.position();
        let ahead = Point2::new(at.x + h.cos(), at.y + h.sin());
        if let Some(p) = self.sidestep_point(req, ahead, dist, true, clearance) {
            return Some(p);
        }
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
            Some(p) => Some(p),
            None if straight_back => self.first_clear(req, &[back]),
            None => None,
        }
    }
}

/// How a robot steps aside.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct StepAsideConfig {
    /// The phenomena it answers; for the others it is not applicable (default: all three).
    pub phenomena: Phenomena,
    /// The phenomena after which, with no step aside clear, it steps straight back (default:
    /// collision alone: the bumped solid stands ahead, and a step back off it nets more than
    /// half a metre from every point of the slow approach).
    pub straight_back: Phenomena,
    /// A last way out: tried only once an earlier fallback of the chain found no safe point
    /// it could reach (default: `false`).
    pub last_resort: bool,
    /// Step over the map without the recovery's own unsafe spots
    /// ([`RecoveryRequest::without_own_spots`]), which mark grass the robot was caught or
    /// froze in before, not solids; not applicable where the request has no such map
    /// (default: `false`).
    pub over_own_spots: bool,
    /// Proportional gain towards the step's point, 1/s (default: `1.0`).
    pub k_p: f64,
    /// Largest planar speed commanded, m/s (default: `0.5`).
    pub v_max: f64,
    /// Distance at which the point counts as reached, m; the point lies [`SIDESTEP`] plus this
    /// far (default: `0.15`).
    pub tolerance: f64,
    /// A step that has not come [`STALL_PROGRESS`] nearer its point within this long is done
    /// where it is, s (default: `1.5`: legs still walking the other way must first brake, and
    /// dense grass slows a step aside to a fifth of its pace).
    pub stall: f64,
    /// Half-width of the corridor the swept body needs, m (default: `0.3`).
    pub clearance: f64,
}

impl Default for StepAsideConfig {
    fn default() -> Self {
        Self {
            phenomena: Phenomena::ALL,
            straight_back: Phenomena::COLLISION,
            last_resort: false,
            over_own_spots: false,
            k_p: 1.0,
            v_max: 0.5,
            tolerance: 0.15,
            stall: 1.5,
            clearance: 0.3,
        }
    }
}

impl StepAsideConfig {
    /// The last way out of a trap: an entrapped robot that no safe point can be reached from
    /// steps aside, or straight back, over its own unsafe spots.
    pub fn last_way_out() -> Self {
        Self {
            phenomena: Phenomena::ENTRAPMENT,
            straight_back: Phenomena::ENTRAPMENT,
            last_resort: true,
            over_own_spots: true,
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
        positive("stall", self.stall)?;
        non_negative("clearance", self.clearance)?;
        Ok(())
    }
}

/// Steps [`SIDESTEP`] (plus the tolerance) across the heading, without turning, the goal's
/// side first, where the swept body's corridor allows; else aside and back; else (for the
/// phenomena of [`StepAsideConfig::straight_back`]) straight back; and is done there. Not
/// applicable when no such step is clear, so that a chain goes on to its next fallback.
#[derive(Clone, Debug)]
pub struct StepAside {
    cfg: StepAsideConfig,
    stepper: Stepper,
    /// The step under way: its point.
    step: Option<Point2<Odom>>,
    /// The nearest the robot came to the point so far, and when.
    best: (f64, f64),
}

impl StepAside {
    /// The behaviour with `cfg`.
    ///
    /// # Errors
    /// As [`StepAsideConfig::validate`].
    pub fn new(cfg: StepAsideConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Self::from_valid(cfg))
    }

    /// The behaviour with a configuration known to be valid.
    pub(crate) fn from_valid(cfg: StepAsideConfig) -> Self {
        Self {
            cfg,
            stepper: Stepper::default(),
            step: None,
            best: (f64::INFINITY, 0.0),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &StepAsideConfig {
        &self.cfg
    }

    /// One step. `last_failure` is why the chain's earlier fallbacks gave up, if one did.
    ///
    /// # Errors
    /// None of its own yet; the chain checks the request's values.
    pub fn step(
        &mut self,
        req: &RecoveryRequest<'_>,
        last_failure: Option<RecoveryFailure>,
    ) -> Result<RecoveryStep> {
        let c = self.cfg;
        if let Some(p) = self.step {
            let e = req.pose.frame_to_costmap().apply(p);
            let dist = e.x.hypot(e.y);
            if dist < self.best.0 - STALL_PROGRESS {
                self.best = (dist, req.time);
            }
            if dist > c.tolerance && req.time - self.best.1 <= c.stall {
                return Ok(RecoveryStep::Command(command_to(e, c.k_p, c.v_max)));
            }
            // Stepped off the line it was caught on: planning may go on from here.
            self.reset();
            return Ok(RecoveryStep::Done);
        }
        let applies = c.phenomena.contains(req.phenomenon)
            && (!c.last_resort || last_failure == Some(RecoveryFailure::NoReachableSafePoint));
        if !applies {
            return Ok(RecoveryStep::NotApplicable);
        }
        let over = match (c.over_own_spots, req.without_own_spots) {
            (false, _) => *req,
            (true, Some(costmap)) => RecoveryRequest {
                costmap,
                without_own_spots: None,
                // The lent field is the map's with the spots: this one needs its own.
                distance: None,
                ..*req
            },
            (true, None) => return Ok(RecoveryStep::NotApplicable),
        };
        let straight_back = c.straight_back.contains(req.phenomenon);
        let dist = SIDESTEP + c.tolerance;
        let Some(p) = self
            .stepper
            .release_point(&over, dist, c.clearance, straight_back)
        else {
            return Ok(RecoveryStep::NotApplicable);
        };
        self.step = Some(p);
        self.best = (f64::INFINITY, req.time);
        let e = req.pose.frame_to_costmap().apply(p);
        Ok(RecoveryStep::Command(command_to(e, c.k_p, c.v_max)))
    }

    /// Forgets a step under way.
    pub fn reset(&mut self) {
        self.step = None;
        self.best = (f64::INFINITY, 0.0);
    }
}
