//! The objective's critics: each scores an admissible rollout as a cost (lower is better), and
//! the weighted sum, each term normalised over the candidates (the paper's sigma) or raw,
//! chooses among them.

use vern_core::{Costmap, PlanRequest, Point2, Pose2, Twist2, wrap_angle};

use crate::config::{Critic, DwaConfig};

/// How many critics there are: the length of a score row.
pub(crate) const N_CRITICS: usize = 5;

impl Critic {
    /// Its place in a score row.
    const fn index(self) -> usize {
        match self {
            Critic::Heading => 0,
            Critic::Obstacle => 1,
            Critic::Clearance => 2,
            Critic::Velocity => 3,
            Critic::PathProgress => 4,
        }
    }
}

/// One row of critic scores, indexed by [`Critic`].
pub(crate) type Scores = [f64; N_CRITICS];

/// What one admissible rollout offers the critics.
pub(crate) struct Rollout<'a> {
    /// The sample.
    pub twist: Twist2,
    /// Its states, one a period.
    pub states: &'a [Pose2<Costmap>],
    /// The smallest squared distance from the centre to a lethal cell on the way, m^2.
    pub min_d2: f32,
}

/// The configured critics, their weights, and what they prepare once a cycle.
#[derive(Clone, Debug)]
pub(crate) struct Critics {
    weights: Scores,
    enabled: [bool; N_CRITICS],
    /// Arc lengths along the request's guide path, for [`Critic::PathProgress`].
    path_along: Vec<f64>,
}

impl Critics {
    /// The critics of `cfg` (a critic listed twice adds its weights).
    pub fn new(cfg: &DwaConfig) -> Self {
        let mut weights = [0.0; N_CRITICS];
        let mut enabled = [false; N_CRITICS];
        for c in &cfg.critics {
            weights[c.critic.index()] += c.weight;
            enabled[c.critic.index()] = true;
        }
        Self {
            weights,
            enabled,
            path_along: Vec::new(),
        }
    }

    /// Whether `critic` takes part.
    pub fn is_on(&self, critic: Critic) -> bool {
        self.enabled[critic.index()]
    }

    /// Once a cycle, before any score: what the critics read of the request as a whole.
    pub fn prepare(&mut self, req: &PlanRequest<'_>) {
        if self.is_on(Critic::PathProgress) {
            arc_lengths(req.path, &mut self.path_along);
        }
    }

    /// The scores of one admissible rollout (0 for a critic that takes no part, except the
    /// ones that cost nothing to compute).
    pub fn score(&self, cfg: &DwaConfig, req: &PlanRequest<'_>, r: &Rollout<'_>) -> Scores {
        let end = r.states[r.states.len() - 1];
        let mut s = [0.0; N_CRITICS];
        s[Critic::Heading.index()] = heading(req.goal, end);
        if self.is_on(Critic::Obstacle) {
            s[Critic::Obstacle.index()] = obstacle_sum(req, r.states);
        }
        s[Critic::Clearance.index()] = clearance(r.min_d2);
        s[Critic::Velocity.index()] = cfg.v_max - r.twist.vx;
        if self.is_on(Critic::PathProgress) {
            s[Critic::PathProgress.index()] = path_progress(req.path, &self.path_along, end);
        }
        s
    }

    /// The candidate with the least weighted sum, and that sum: each term normalised to
    /// `[0, 1]` over the candidates when `cfg.normalize` (a term equal for all counts 0), raw
    /// otherwise; ties go to the first candidate, or the last with `cfg.prefer_later_ties`.
    /// `(0, INFINITY)` for no candidate.
    pub fn choose(&self, cfg: &DwaConfig, rows: &[Scores]) -> (usize, f64) {
        let mut lo = [f64::INFINITY; N_CRITICS];
        let mut hi = [f64::NEG_INFINITY; N_CRITICS];
        if cfg.normalize {
            for r in rows {
                for i in 0..N_CRITICS {
                    lo[i] = lo[i].min(r[i]);
                    hi[i] = hi[i].max(r[i]);
                }
            }
        }
        let (mut best_k, mut best_q) = (0usize, f64::INFINITY);
        for (c, r) in rows.iter().enumerate() {
            let mut q = 0.0;
            for i in (0..N_CRITICS).filter(|&i| self.enabled[i]) {
                let term = if cfg.normalize {
                    let span = hi[i] - lo[i];
                    if span > 0.0 {
                        (r[i] - lo[i]) / span
                    } else {
                        0.0
                    }
                } else {
                    r[i]
                };
                q += self.weights[i] * term;
            }
            let better = if cfg.prefer_later_ties {
                q <= best_q
            } else {
                q < best_q
            };
            if better || c == 0 {
                best_k = c;
                best_q = q;
            }
        }
        (best_k, best_q)
    }
}

/// [`Critic::Heading`]: the angle between the heading at `end` and the direction from there to
/// `goal`, rad.
fn heading(goal: Point2<Costmap>, end: Pose2<Costmap>) -> f64 {
    wrap_angle((goal.y - end.y).atan2(goal.x - end.x) - end.yaw).abs()
}

/// [`Critic::Obstacle`]: the sum of the cost map over the cells under the states, each cell
/// counted once per visit, at most the lethal cost.
fn obstacle_sum(req: &PlanRequest<'_>, states: &[Pose2<Costmap>]) -> f64 {
    let g = req.costmap.geometry();
    let data = req.costmap.data();
    let mut obs = 0.0f64;
    let mut last_cell = usize::MAX;
    for p in states {
        if let Some(i) = g.index_of(nalgebra::Point2::new(p.x, p.y))
            && i != last_cell
        {
            // A cell counts at most the lethal cost: a robot leaving a lethal cell it already
            // stands on would sum an infinite one.
            obs += data[i].min(req.lethal_threshold) as f64;
            last_cell = i;
        }
    }
    obs
}

/// [`Critic::Clearance`]: one over the smallest distance to a lethal cell (at least 1 mm), 1/m.
fn clearance(min_d2: f32) -> f64 {
    1.0 / (min_d2 as f64).sqrt().max(1e-3)
}

/// The arc length of `path` at each of its points, into `out`.
fn arc_lengths(path: &[Point2<Costmap>], out: &mut Vec<f64>) {
    out.clear();
    let mut along = 0.0;
    for (i, &p) in path.iter().enumerate() {
        if i > 0 {
            along += p.distance(path[i - 1]);
        }
        out.push(along);
    }
}

/// [`Critic::PathProgress`] of a rollout ending at `end`: the distance to the nearest point of
/// `path` minus the arc length at that point; 0 for an empty path.
/// `along[i]` is the arc length at `path[i]` ([`arc_lengths`], once a cycle).
fn path_progress(path: &[Point2<Costmap>], along: &[f64], end: Pose2<Costmap>) -> f64 {
    let mut best = (f64::INFINITY, 0.0);
    for (&p, &s) in path.iter().zip(along) {
        let d = (p.x - end.x).hypot(p.y - end.y);
        if d < best.0 {
            best = (d, s);
        }
    }
    if best.0.is_finite() {
        best.0 - best.1
    } else {
        0.0
    }
}
