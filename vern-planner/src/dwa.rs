//! The Dynamic Window Approach (Fox, Burgard and Thrun, "The Dynamic Window Approach to
//! Collision Avoidance", 1997) over a vegetation-aware cost map, with VERN's objective (Sec. III-C
//! and V-C: `Q = sigma(g1 head + g2 obs + g3 vel)`, `obs` the sum of `C_VA` along the rollout) and
//! its cautious navigation (`V_s` scaled by the confidence of the tiles the chosen rollout
//! crosses).
//!
//! One cycle: the dynamic window from the current velocity; its samples; each rolled out with
//! the footprint swept over the cost map; admissibility (no lethal cell touched, and Fox's
//! braking rule `v <= sqrt(2 dist brake)`); the critics; the cheapest admissible sample. No
//! admissible sample is freezing, returned as [`Plan::Frozen`], never as a zero command.

use vern_core::{
    Body, Cell, Command, Costmap, Footprint, Frozen, Grid, LocalPlanner, Plan, PlanRequest, Pose2,
    TileRegion, Twist2,
};

use crate::config::{DwaConfig, Form, Sampling};
use crate::critics::{Critics, Rollout, Scores};
use crate::error::{PlannerError, Result};
use crate::obstacles::{ObstacleField, Obstacles};
use crate::rollout::roll_out;
use crate::window::DynamicWindow;

/// How much nearer than the start pose a rollout may come to a lethal cell on its way, m, when
/// the start is already inside the safety margin (it must still end no nearer than it began).
const PASS_SLACK: f64 = 0.02;

/// The planar speed at or below which a robot counts as standing, m/s: one deeper in a lethal
/// cell with a front circle than any shrink clears may then still move, if no circle comes
/// nearer to it.
const REST_SPEED: f64 = 0.1;

/// How much further from its nearest lethal cell than at the start one held circle must end,
/// m: a held start is for leaving.
const LEAVE: f64 = 0.01;

/// How far the footprint's circles may shrink for a start pose that touches a lethal cell
/// with them, m: as far as they bulge beyond a rectangle's sides (none for a circle). A robot
/// can stand with its circles on a trunk beside it that its body does not touch; it may then
/// leave by rollouts that end no deeper in and never come more than `PASS_SLACK` deeper on
/// their way. The circles pass through the rectangle's corners, so a deeper shrink would let
/// a corner swing into what lies ahead while turning.
fn max_shrink(footprint: &Footprint, circles: &[(f64, f64)]) -> f64 {
    match *footprint {
        Footprint::Circle { .. } => 0.0,
        Footprint::Rect { width, .. } => (smallest_radius(circles) - 0.5 * width).max(0.0),
    }
}

/// What the last cycle did, for logs and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CycleStats {
    /// The window of this cycle.
    pub window: Option<DynamicWindow>,
    /// Samples tried.
    pub samples: usize,
    /// Samples admissible (`V_r`).
    pub admissible: usize,
    /// Samples whose footprint touched a lethal cell or left the map.
    pub lethal: usize,
    /// Samples too fast to stop before a lethal cell.
    pub braking: usize,
    /// Lethal cells in the cost map.
    pub lethal_cells: usize,
    /// Samples slowed to the request's speed limit before they were checked.
    pub limited: usize,
    /// The velocity-space scale used this cycle.
    pub scale: f64,
    /// The scale the next cycle will use (caution from this cycle's rollout).
    pub next_scale: f64,
}

/// The Dynamic Window planner. Buffers are kept between cycles: a steady-state cycle allocates
/// nothing.
#[derive(Clone, Debug)]
pub struct DwaPlanner {
    cfg: DwaConfig,
    body: Body,
    circles: Vec<(f64, f64)>,
    critics: Critics,
    steps: usize,
    scale: f64,
    samples: Vec<Twist2>,
    states: Vec<Pose2<Costmap>>,
    best: Vec<Pose2<Costmap>>,
    best_len: usize,
    raw: Vec<Scores>,
    candidates: Vec<usize>,
    field: ObstacleField,
    probe: Probe,
    stats: CycleStats,
}

impl DwaPlanner {
    /// A planner with `cfg` for a robot of `body`: its footprint is swept along each rollout
    /// and keeps its margin from lethal cells (the start state needs none).
    ///
    /// # Errors
    /// As [`DwaConfig::validate`] and [`Body::validate`].
    ///
    /// # Examples
    /// ```
    /// use vern_core::*;
    /// use vern_planner::{DwaConfig, DwaPlanner};
    /// let mut planner = DwaPlanner::new(DwaConfig::default(), Body::spot())?;
    /// let costmap = Grid::new(GridGeometry::centered(100, 100, 0.05)?, 0.0f32);
    /// let plan = planner.plan(&PlanRequest {
    ///     costmap: &costmap,
    ///     lethal_threshold: 50.0,
    ///     goal: Point2::new(3.0, 0.0),
    ///     velocity: Twist2::ZERO,
    ///     regions: &[],
    ///     path: &[],
    ///     speed_limit: None,
    ///     distance: None,
    /// })?;
    /// let Plan::Move(cmd) = plan else { panic!("free space: not frozen") };
    /// assert!(cmd.twist.vx > 0.0 && cmd.twist.vx <= 0.1 + 1e-9); // one period of acceleration
    /// # Ok::<(), vern_core::Error>(())
    /// ```
    pub fn new(cfg: DwaConfig, body: Body) -> Result<Self> {
        cfg.validate()?;
        body.validate().map_err(PlannerError::from)?;
        let steps = cfg.steps();
        let max_samples = max_samples(&cfg);
        Ok(Self {
            circles: body.footprint.circles(),
            critics: Critics::new(&cfg),
            steps,
            scale: 1.0,
            samples: Vec::with_capacity(max_samples),
            states: vec![Pose2::default(); steps],
            best: vec![Pose2::default(); steps],
            best_len: 0,
            raw: Vec::with_capacity(max_samples),
            candidates: Vec::with_capacity(max_samples),
            field: ObstacleField::default(),
            probe: Probe::new(&body.footprint.circles(), body.margin, steps),
            stats: CycleStats::default(),
            cfg,
            body,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DwaConfig {
        &self.cfg
    }

    /// The body it plans for.
    pub fn body(&self) -> &Body {
        &self.body
    }

    /// What the last cycle did.
    pub fn stats(&self) -> CycleStats {
        self.stats
    }

    /// The velocity-space scale the next cycle will use (1 unless cautious).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// Plans one cycle. See [`LocalPlanner::plan`]; this is the same with the planner's own
    /// error type.
    ///
    /// # Errors
    /// [`PlannerError::InvalidGoal`], [`PlannerError::InvalidVelocity`] for non-finite input;
    /// [`PlannerError::InvalidCost`] for a cost map holding NaN or negative values.
    pub fn plan_cycle(&mut self, req: &PlanRequest<'_>) -> Result<Plan> {
        check_request(req)?;
        let scale = self.scale;
        let window = DynamicWindow::new(&self.cfg, req.velocity, scale);
        window.samples(&self.cfg, &mut self.samples);
        let limited = self.limit_samples(req);
        let queries = self.samples.len() * (self.steps + 1) * self.circles.len();
        let lethal_cells =
            self.field
                .build(req.costmap, req.lethal_threshold, queries, req.distance)?;
        // Taken out for the cycle, so that its view can be read while the rest is written.
        let field = core::mem::take(&mut self.field);
        let obstacles = field.view(req.distance);
        let admissibility = self.admissibility(req, &obstacles);
        self.critics.prepare(req);
        let (lethal, braking) = self.evaluate_samples(req, &admissibility, &obstacles);
        self.field = field;
        self.stats = CycleStats {
            window: Some(window),
            samples: self.samples.len(),
            admissible: self.candidates.len(),
            lethal,
            braking,
            lethal_cells,
            limited,
            scale,
            next_scale: scale,
        };
        if self.candidates.is_empty() {
            self.best_len = 0;
            self.scale = 1.0;
            self.stats.next_scale = 1.0;
            return Ok(Plan::Frozen(Frozen {
                candidates: self.samples.len(),
                lethal,
                braking,
            }));
        }
        let (best, cost) = self.critics.choose(&self.cfg, &self.raw);
        let twist = self.commit(req, self.samples[self.candidates[best]]);
        Ok(Plan::Move(Command { twist, cost, scale }))
    }

    /// Slows the samples beyond the request's limit along their own arcs, before they are
    /// checked (the command is then a rollout that was checked); returns how many.
    fn limit_samples(&mut self, req: &PlanRequest<'_>) -> usize {
        let Some(limit) = req.speed_limit else {
            return 0;
        };
        let mut limited = 0;
        for s in &mut self.samples {
            let t = limit.apply(&self.body.footprint, *s);
            if t != *s {
                *s = t;
                limited += 1;
            }
        }
        limited
    }

    /// What every rollout of this cycle is checked against: how near lethal cells the start
    /// already is, and so the margin a rollout keeps.
    fn admissibility(&mut self, req: &PlanRequest<'_>, field: &Obstacles<'_>) -> Admissibility {
        let (circles, costmap) = (&self.circles, req.costmap);
        let mut start_d2 = footprint_clear(circles, 0.0, field, costmap, Pose2::default());
        // A robot already nearer a lethal cell than the safety margin (it slid there, or the
        // cell appeared beside it) would have every sample condemned, staying still included,
        // and could never leave. For that cycle the margin is what the start keeps (`gap`) less
        // `PASS_SLACK`, and a rollout must end at least `gap` from lethal cells: it may pass
        // along an obstacle's edge, coming a little nearer for a moment, but not creep in. A
        // start whose circles already touch is treated alike with a negative gap (the circles
        // shrunk, by at most their bulge beyond the body's sides).
        let slack = |gap: f64| (gap - PASS_SLACK).max(-smallest_radius(circles));
        let (margin, gap) = match start_d2 {
            Some(_) => {
                let gap = start_gap(circles, self.body.margin, field, costmap);
                if gap >= self.body.margin {
                    (self.body.margin, None)
                } else {
                    (slack(gap), Some(gap))
                }
            }
            None => {
                let shrink = max_shrink(&self.body.footprint, circles);
                match start_overlap(circles, shrink, field, costmap) {
                    // The start touches with its circles but clears them shrunk by `-gap`.
                    Some((gap, d2)) => {
                        start_d2 = Some(d2);
                        (slack(gap), Some(gap))
                    }
                    None => (0.0, None),
                }
            }
        };
        self.probe.set_margin(circles, margin);
        if start_d2.is_none() && start_on_map(costmap) {
            start_d2 = self.hold_start(req, field);
        }
        Admissibility {
            start_d2,
            margin,
            gap,
        }
    }

    /// For a start deeper in than any shrink, yet only with the circles' bulge beyond the body
    /// (a lethal cell just off its tail, where grass the camera never saw stays lethal): each
    /// circle may not come nearer to a lethal cell than it starts (less `PASS_SLACK`), so the
    /// robot can still step away, and not turn a corner further in. A body that itself covers
    /// a lethal cell stays frozen (`None`), and so does one still walking (above
    /// `REST_SPEED`) with a lethal cell in a front circle: that is what it is walking into,
    /// and braking is the answer.
    fn hold_start(&mut self, req: &PlanRequest<'_>, field: &Obstacles<'_>) -> Option<f32> {
        let reach = self.cfg.v_max.max(self.cfg.vy_max) * self.cfg.dt * self.steps as f64;
        self.probe.keep_cells_near(
            &self.body.footprint,
            req.costmap,
            req.lethal_threshold,
            reach,
        );
        if self.probe.body_covers(&Pose2::default()) {
            return None;
        }
        let v = req.velocity;
        let at_rest = v.vx.hypot(v.vy) <= REST_SPEED;
        self.probe.hold_start(field, at_rest)
    }

    /// Rolls out and checks every sample; the admissible ones go to `candidates` with their
    /// scores in `raw`. Returns how many were lethal and how many could not brake.
    fn evaluate_samples(
        &mut self,
        req: &PlanRequest<'_>,
        admissibility: &Admissibility,
        field: &Obstacles<'_>,
    ) -> (usize, usize) {
        self.raw.clear();
        self.candidates.clear();
        let (mut lethal, mut braking) = (0, 0);
        let check = Check {
            cfg: &self.cfg,
            circles: &self.circles,
            field,
            req,
            admissibility,
        };
        for (k, &twist) in self.samples.iter().enumerate() {
            roll_out(twist, self.cfg.dt, &mut self.states);
            match check.rollout(&mut self.probe, twist, &self.states) {
                Err(Rejection::Lethal) => lethal += 1,
                Err(Rejection::Braking) => braking += 1,
                Ok(min_d2) => {
                    let rollout = Rollout {
                        twist,
                        states: &self.states,
                        min_d2,
                    };
                    self.raw.push(self.critics.score(&self.cfg, req, &rollout));
                    self.candidates.push(k);
                }
            }
        }
        (lethal, braking)
    }

    /// Keeps the chosen sample's rollout, sets the next cycle's cautious scale from it, and
    /// returns the command (with the stall rule's turn, kept within the request's limit).
    fn commit(&mut self, req: &PlanRequest<'_>, chosen: Twist2) -> Twist2 {
        roll_out(chosen, self.cfg.dt, &mut self.best);
        self.best_len = self.steps;
        let next = cautious_scale(&self.cfg, req.costmap, req.regions, &self.best);
        self.scale = next;
        self.stats.next_scale = next;
        let mut twist = chosen;
        if let Some(stall) = self.cfg.stall
            && chosen.vx.abs() < stall.speed_below
            && req.velocity.vx.abs() < stall.speed_below
        {
            twist.wz = stall.yaw_rate;
            if let Some(limit) = req.speed_limit {
                twist = limit.apply(&self.body.footprint, twist);
            }
        }
        twist
    }
}

/// Refuses a request the planner cannot plan from.
fn check_request(req: &PlanRequest<'_>) -> Result<()> {
    if !req.goal.is_finite() {
        return Err(PlannerError::InvalidGoal {
            x: req.goal.x,
            y: req.goal.y,
        });
    }
    if req.lethal_threshold.is_nan() || req.lethal_threshold <= 0.0 {
        return Err(PlannerError::InvalidLethalThreshold(req.lethal_threshold));
    }
    let v = req.velocity;
    if !v.is_finite() {
        return Err(PlannerError::InvalidVelocity {
            vx: v.vx,
            vy: v.vy,
            wz: v.wz,
        });
    }
    Ok(())
}

/// What every rollout of one cycle is checked against, built once a cycle from the start pose.
#[derive(Clone, Copy, Debug)]
struct Admissibility {
    /// The centre's squared distance to the nearest lethal cell at the start; `None` when the
    /// start itself is lethal, and every rollout with it.
    start_d2: Option<f32>,
    /// The margin the footprint's circles keep from lethal cells on the way, m (the body's,
    /// or less for a start already nearer).
    margin: f64,
    /// For a start nearer than the body's margin: the margin a rollout's end must keep, m.
    gap: Option<f64>,
}

/// Why a rollout is not admissible.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Rejection {
    /// Its footprint touches a lethal cell, or leaves the map.
    Lethal,
    /// It cannot stop before the first lethal cell along its curve.
    Braking,
}

/// The squared distance (m^2) from the robot's centre at `pose` to the nearest lethal cell, or
/// `None` when a circle of the footprint, grown by `margin`, touches a lethal cell or the pose
/// is off the map.
#[inline]
fn footprint_clear(
    circles: &[(f64, f64)],
    margin: f64,
    field: &Obstacles<'_>,
    costmap: &Grid<f32>,
    pose: Pose2<Costmap>,
) -> Option<f32> {
    costmap
        .geometry()
        .index_of(nalgebra::Point2::new(pose.x, pose.y))?;
    // A circle footprint needs no heading; a rectangle's circles turn with the robot.
    let (s, c) = if circles.iter().any(|&(off, _)| off != 0.0) {
        pose.yaw.sin_cos()
    } else {
        (0.0, 1.0)
    };
    let mut centre = None;
    for &(off, r) in circles {
        let (x, y) = (pose.x + off * c, pose.y + off * s);
        let d2 = field.dist2(x, y);
        let r2 = ((r + margin) * (r + margin)) as f32;
        if d2 <= r2 && field.confirm(x, y, r2) {
            return None;
        }
        if off == 0.0 {
            centre = Some(d2);
        }
    }
    Some(centre.unwrap_or_else(|| field.dist2(pose.x, pose.y)))
}

/// The largest margin up to `margin` by which the footprint at the start pose can grow
/// without touching a lethal cell (to 1 mm below), for a start pose that is clear with none.
fn start_gap(
    circles: &[(f64, f64)],
    margin: f64,
    field: &Obstacles<'_>,
    costmap: &Grid<f32>,
) -> f64 {
    let start = Pose2::default();
    if footprint_clear(circles, margin, field, costmap, start).is_some() {
        return margin;
    }
    largest_clear_margin(circles, field, costmap, 0.0, margin)
}

/// Bisects to 1 mm the largest margin in `[lo, hi]` with which the footprint at the start pose
/// clears every lethal cell, given that it does with `lo`.
fn largest_clear_margin(
    circles: &[(f64, f64)],
    field: &Obstacles<'_>,
    costmap: &Grid<f32>,
    mut lo: f64,
    mut hi: f64,
) -> f64 {
    let start = Pose2::default();
    while hi - lo > 1e-3 {
        let mid = 0.5 * (lo + hi);
        if footprint_clear(circles, mid, field, costmap, start).is_some() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Whether the start pose (the cost map's origin) lies on the map.
fn start_on_map(costmap: &Grid<f32>) -> bool {
    costmap
        .geometry()
        .index_of(nalgebra::Point2::new(0.0, 0.0))
        .is_some()
}

/// The radius of the footprint's smallest circle, m.
fn smallest_radius(circles: &[(f64, f64)]) -> f64 {
    circles
        .iter()
        .map(|&(_, r)| r)
        .fold(f64::INFINITY, f64::min)
}

/// For a start pose whose circles touch a lethal cell: the negative margin, down to
/// `-shrink` (and never below a circle's radius), by which they clear it (to 1 mm), and
/// the squared distance from the centre to the nearest lethal cell; `None` when even that
/// shrink touches, or the start is off the map.
fn start_overlap(
    circles: &[(f64, f64)],
    shrink: f64,
    field: &Obstacles<'_>,
    costmap: &Grid<f32>,
) -> Option<(f64, f32)> {
    let start = Pose2::default();
    let smallest = smallest_radius(circles);
    let deepest = -shrink.min(smallest - PASS_SLACK).max(0.0);
    footprint_clear(circles, deepest, field, costmap, start)?;
    let gap = largest_clear_margin(circles, field, costmap, deepest, 0.0);
    footprint_clear(circles, gap, field, costmap, start).map(|d2| (gap, d2))
}

/// Per-cycle scratch of the rollout checks: query points and their distances.
#[derive(Clone, Debug, Default)]
struct Probe {
    /// The footprint's circles, plus the centre when no circle sits there: `(offset, r^2)`,
    /// `r^2 < 0` for a probe that only measures.
    circles: Vec<(f64, f32)>,
    /// Which of `circles` is the centre.
    centre: usize,
    /// Per circle, for a start held by [`Probe::hold_start`]: the squared distance from the
    /// nearest lethal cell its circle had at the start, which a rollout must keep at its end
    /// (negative: none); empty otherwise.
    hold_end: Vec<f32>,
    /// For a held start: the lethal cell centres within reach, which the body's rectangle
    /// (its circles held below its half width no longer cover its corners) may cover at no
    /// state of a rollout; and the rectangle's half length and half width.
    hold_cells: Vec<(f64, f64)>,
    half: (f64, f64),
    /// The body's radius, for a circle footprint.
    body_radius: Option<f64>,
    qx: Vec<f32>,
    qy: Vec<f32>,
    qd: Vec<f32>,
}

impl Probe {
    /// Grows the footprint's circles by `margin` (the centre-only probe stays as it is).
    fn set_margin(&mut self, footprint: &[(f64, f64)], margin: f64) {
        for (c, &(_, r)) in self.circles.iter_mut().zip(footprint) {
            c.1 = ((r + margin) * (r + margin)) as f32;
        }
        self.hold_end.clear();
        self.hold_cells.clear();
    }

    /// Keeps the lethal cell centres within the body's half diagonal plus `reach` of the
    /// start, for the rectangle test of a held start.
    fn keep_cells_near(
        &mut self,
        footprint: &Footprint,
        costmap: &Grid<f32>,
        lethal: f32,
        reach: f64,
    ) {
        (self.half, self.body_radius) = match *footprint {
            Footprint::Circle { radius } => ((radius, radius), Some(radius)),
            Footprint::Rect { length, width } => ((0.5 * length, 0.5 * width), None),
        };
        let r = self.half.0.hypot(self.half.1) + reach;
        let g = costmap.geometry();
        let res = g.resolution();
        let (x0, y0) = (g.origin().x, g.origin().y);
        let span = |lo: f64, n: usize| {
            let a = ((-r - lo) / res).floor().max(0.0) as usize;
            let b = (((r - lo) / res).ceil().max(0.0) as usize).min(n.saturating_sub(1));
            a..=b
        };
        let data = costmap.data();
        self.hold_cells.clear();
        for row in span(y0, g.height()) {
            for col in span(x0, g.width()) {
                let (cx, cy) = (x0 + (col as f64 + 0.5) * res, y0 + (row as f64 + 0.5) * res);
                if data[row * g.width() + col] >= lethal && cx.hypot(cy) <= r {
                    self.hold_cells.push((cx, cy));
                }
            }
        }
    }

    /// Whether the body (the footprint's rectangle or circle, not its covering circles) at
    /// `p` covers a kept lethal cell centre.
    fn body_covers(&self, p: &Pose2<Costmap>) -> bool {
        let (s, c) = p.yaw.sin_cos();
        let (hx, hy) = self.half;
        self.hold_cells.iter().any(|&(x, y)| {
            let (dx, dy) = (x - p.x, y - p.y);
            match self.body_radius {
                Some(r) => dx.hypot(dy) <= r,
                None => (c * dx + s * dy).abs() <= hx && (-s * dx + c * dy).abs() <= hy,
            }
        })
    }

    /// For a start pose deeper in a lethal cell than any shrink clears: lowers each circle's
    /// radius to its distance from the nearest lethal cell at the start, less `PASS_SLACK`
    /// (zero at the least), and returns the centre's squared distance there; `None`, with the
    /// radii as they were, when a circle ahead of the centre would be lowered and the robot
    /// is not `at_rest`.
    fn hold_start(&mut self, field: &Obstacles<'_>, at_rest: bool) -> Option<f32> {
        // A circle's held radius and its start distance, squared, if it must be held.
        let held = |c: &(f64, f32)| {
            if c.1 < 0.0 {
                return None;
            }
            let r = (c.1 as f64).sqrt();
            let d2 = field.exact_dist2(c.0, 0.0, r + PASS_SLACK);
            let d = ((d2 as f64).sqrt() - PASS_SLACK).max(0.0);
            (d * d < c.1 as f64).then_some(((d * d) as f32, d2))
        };
        if !at_rest && self.circles.iter().any(|c| c.0 > 0.0 && held(c).is_some()) {
            return None;
        }
        self.hold_end.clear();
        for k in 0..self.circles.len() {
            let h = held(&self.circles[k]);
            self.hold_end.push(h.map_or(-1.0, |(_, d2)| d2));
            if let Some((r2, _)) = h {
                self.circles[k].1 = r2;
            }
        }
        Some(field.dist2(0.0, 0.0))
    }

    fn new(footprint: &[(f64, f64)], margin: f64, steps: usize) -> Self {
        let mut circles: Vec<(f64, f32)> = footprint
            .iter()
            .map(|&(o, r)| (o, ((r + margin) * (r + margin)) as f32))
            .collect();
        let centre = match circles.iter().position(|&(o, _)| o == 0.0) {
            Some(i) => i,
            None => {
                circles.push((0.0, -1.0));
                circles.len() - 1
            }
        };
        let n = circles.len() * steps;
        let n_circles = circles.len();
        Self {
            circles,
            centre,
            hold_end: Vec::with_capacity(n_circles),
            // Lethal cells within reach of a held start: a few hundred at 5 cm.
            hold_cells: Vec::with_capacity(1024),
            half: (0.0, 0.0),
            body_radius: None,
            qx: vec![0.0; n],
            qy: vec![0.0; n],
            qd: vec![0.0; n],
        }
    }
}

/// One cycle's checks of a rollout.
struct Check<'a> {
    cfg: &'a DwaConfig,
    circles: &'a [(f64, f64)],
    field: &'a Obstacles<'a>,
    req: &'a PlanRequest<'a>,
    admissibility: &'a Admissibility,
}

impl Check<'_> {
    /// Whether the rollout of `twist` (its `states`) is admissible; if so, the smallest
    /// squared distance from the centre to a lethal cell on the way.
    fn rollout(
        &self,
        probe: &mut Probe,
        twist: Twist2,
        states: &[Pose2<Costmap>],
    ) -> std::result::Result<f32, Rejection> {
        let start_d2 = self.admissibility.start_d2.ok_or(Rejection::Lethal)?;
        let min_d2 = self.sweep(probe, states)?.min(start_d2);
        self.brakes_in_time(twist, states)?;
        if let Some(gap) = self.admissibility.gap
            && footprint_clear(
                self.circles,
                gap,
                self.field,
                self.req.costmap,
                last(states),
            )
            .is_none()
        {
            return Err(Rejection::Lethal);
        }
        if !probe.hold_end.is_empty() {
            leaves_held_start(probe, self.field, states)?;
        }
        Ok(min_d2)
    }

    /// The footprint's circles at every state, their distances in one batch: none may touch
    /// a lethal cell nor leave the map. Returns the centre's smallest squared distance.
    fn sweep(
        &self,
        probe: &mut Probe,
        states: &[Pose2<Costmap>],
    ) -> std::result::Result<f32, Rejection> {
        let g = self.req.costmap.geometry();
        let nc = probe.circles.len();
        let n = states.len() * nc;
        if nc == 1 {
            // A circle footprint: the query points are the states.
            for ((qx, qy), p) in probe.qx[..n].iter_mut().zip(&mut probe.qy[..n]).zip(states) {
                *qx = p.x as f32;
                *qy = p.y as f32;
            }
        } else {
            for (k, p) in states.iter().enumerate() {
                let (s, c) = p.yaw.sin_cos();
                for (j, &(off, _)) in probe.circles.iter().enumerate() {
                    probe.qx[k * nc + j] = (p.x + off * c) as f32;
                    probe.qy[k * nc + j] = (p.y + off * s) as f32;
                }
            }
        }
        self.field
            .dist2_batch(&probe.qx[..n], &probe.qy[..n], &mut probe.qd[..n]);
        let mut min_d2 = f32::INFINITY;
        let (x0, y0) = (g.origin().x, g.origin().y);
        let (x1, y1) = (
            x0 + g.width() as f64 * g.resolution(),
            y0 + g.height() as f64 * g.resolution(),
        );
        for (k, p) in states.iter().enumerate() {
            // Leaving the map counts as touching a lethal cell.
            if !(p.x >= x0 && p.x < x1 && p.y >= y0 && p.y < y1) {
                return Err(Rejection::Lethal);
            }
            let base = k * nc;
            for (j, &(_, r2)) in probe.circles.iter().enumerate() {
                let i = base + j;
                let (x, y) = (probe.qx[i] as f64, probe.qy[i] as f64);
                if probe.qd[i] <= r2 && self.field.confirm(x, y, r2) {
                    return Err(Rejection::Lethal);
                }
            }
            let d = probe.qd[base + probe.centre];
            min_d2 = if d < min_d2 { d } else { min_d2 };
        }
        Ok(min_d2)
    }

    /// Fox's braking rule: the robot must be able to stop before the first lethal cell along
    /// its curve. Within the horizon none was touched; this looks on for the stopping distance.
    fn brakes_in_time(
        &self,
        twist: Twist2,
        states: &[Pose2<Costmap>],
    ) -> std::result::Result<(), Rejection> {
        let cfg = self.cfg;
        let speed = twist.vx.hypot(twist.vy);
        let stop = speed * speed / (2.0 * cfg.brake_accel);
        let travelled = speed * cfg.dt * states.len() as f64;
        if !(stop > travelled && speed > 0.0) {
            return Ok(());
        }
        let extra = ((stop - travelled) / (speed * cfg.dt)).ceil() as usize;
        let mut pose = last(states);
        let (mut s, mut c) = pose.yaw.sin_cos();
        let (sd, cd) = (twist.wz * cfg.dt).sin_cos();
        let margin = self.admissibility.margin;
        for _ in 0..extra.min(10_000) {
            let (s2, c2) = (s * cd + c * sd, c * cd - s * sd);
            (s, c) = (s2, c2);
            pose = Pose2::new(
                pose.x + (twist.vx * c - twist.vy * s) * cfg.dt,
                pose.y + (twist.vx * s + twist.vy * c) * cfg.dt,
                pose.yaw + twist.wz * cfg.dt,
            );
            if footprint_clear(self.circles, margin, self.field, self.req.costmap, pose).is_none() {
                return Err(Rejection::Braking);
            }
        }
        Ok(())
    }
}

/// A held start ([`Probe::hold_start`]): the body itself covers no lethal cell on the way (its
/// held circles no longer cover its corners), each held circle ends no nearer to one than it
/// began, and one ends `LEAVE` further: the robot leaves, rather than stand or turn where it
/// is. Reads the distances [`Check::sweep`] left in `probe`.
fn leaves_held_start(
    probe: &Probe,
    field: &Obstacles<'_>,
    states: &[Pose2<Costmap>],
) -> std::result::Result<(), Rejection> {
    if states.iter().any(|p| probe.body_covers(p)) {
        return Err(Rejection::Lethal);
    }
    let last = (states.len() - 1) * probe.circles.len();
    let mut leaves = false;
    for (j, &d2) in probe.hold_end.iter().enumerate() {
        let i = last + j;
        if d2 < 0.0 {
            continue;
        }
        let (x, y) = (probe.qx[i] as f64, probe.qy[i] as f64);
        if probe.qd[i] < d2 && field.confirm(x, y, d2 * (1.0 - 1e-5)) {
            return Err(Rejection::Lethal);
        }
        let away = ((d2 as f64).sqrt() + LEAVE).powi(2) as f32;
        // `qd` is exact without the transform and a lower bound with it.
        leaves = leaves || probe.qd[i] > away || !field.confirm(x, y, away);
    }
    if leaves {
        Ok(())
    } else {
        Err(Rejection::Lethal)
    }
}

/// The last state of a rollout (rollouts have at least one).
fn last(states: &[Pose2<Costmap>]) -> Pose2<Costmap> {
    states[states.len() - 1]
}

/// The scale of `V_s` for the next cycle: the smallest confidence of the tile regions costlier
/// than the cautious threshold that the rollout crosses, never below the floor; 1 when it
/// crosses none.
fn cautious_scale(
    cfg: &DwaConfig,
    costmap: &Grid<f32>,
    regions: &[TileRegion],
    rollout: &[Pose2<Costmap>],
) -> f64 {
    let g = costmap.geometry();
    let mut kappa = f64::INFINITY;
    for region in regions.iter().filter(|r| r.cost > cfg.cautious_threshold) {
        let sorted = region.cells.is_sorted_by_key(|c| (c.row, c.col));
        let crosses = rollout.iter().any(|p| {
            g.cell_of(nalgebra::Point2::new(p.x, p.y))
                .is_some_and(|cell: Cell| {
                    if sorted {
                        region
                            .cells
                            .binary_search_by_key(&(cell.row, cell.col), |c| (c.row, c.col))
                            .is_ok()
                    } else {
                        region.cells.contains(&cell)
                    }
                })
        });
        if crosses {
            kappa = kappa.min(region.kappa as f64);
        }
    }
    if kappa.is_finite() {
        kappa.clamp(cfg.cautious_floor, 1.0)
    } else {
        1.0
    }
}

/// An upper bound on the samples of one cycle, for the buffers.
fn max_samples(cfg: &DwaConfig) -> usize {
    let holo = cfg.form == Form::Holonomic;
    match cfg.sampling {
        Sampling::Count { v, w, vy } => v * w * if holo { vy } else { 1 },
        Sampling::Resolution { v, w, vy } => {
            let t = cfg.control_period;
            let n = |a: f64, step: f64| (2.0 * a * t / step).ceil() as usize + 2;
            n(cfg.acc_v, v) * n(cfg.acc_w, w) * if holo { n(cfg.acc_vy, vy) } else { 1 }
        }
    }
}

impl LocalPlanner for DwaPlanner {
    fn plan(&mut self, request: &PlanRequest<'_>) -> vern_core::Result<Plan> {
        Ok(self.plan_cycle(request)?)
    }

    fn rollout(&self) -> &[Pose2<Costmap>] {
        &self.best[..self.best_len]
    }

    fn reset(&mut self) {
        self.scale = 1.0;
        self.best_len = 0;
    }
}
