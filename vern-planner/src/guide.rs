//! A guide path over the egocentric cost map, for the DWA to follow.
//!
//! The paper's DWA scores each rollout's heading against the goal itself; with a 2.5 s horizon
//! it has no way to see that the way to a goal behind a row of trunks lies through a gap a few
//! metres to the side, so it stalls in front of them or circles (a local minimum). Nav2 pairs
//! its local controller with a global plan; [`GuidePath`] is the local map's share of that:
//! Dijkstra over `C_VA` from the robot's cell, 8-connected, each step costing its length times
//! `1 + cost_weight * C_VA` (so grass costs more than bare ground but is open); `INFINITY`
//! cells (unsafe spots, trunks) are closed, other cells at or above the lethal threshold (lidar
//! returns no tile has classified yet, which surround a robot in grass) open at a high penalty,
//! and cells within `inflation` of either at a lower one (the robot may start next to one).
//! The path only guides: the DWA still decides what is admissible. The path ends at the goal's cell, or, for a goal off the map or unreachable, at the
//! reached cell that minimises path cost plus twice its straight distance to the goal. The point
//! `lookahead` metres along it is the carrot the DWA heads for.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use vern_core::{
    Costmap, DistanceField, Grid, GridGeometry, Point2, require_non_negative, require_positive,
};

use crate::error::{PlannerError, Result};

/// How the guide path is planned.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct GuideConfig {
    /// Extra cost a metre through a lethal (finite) cell, that is one at or above the plan's
    /// lethal threshold, in metres of free ground (default: `30.0`).
    pub lethal_penalty: f64,
    /// Cells within this distance of a closed cell cost `inflation_penalty` more a metre, m
    /// (default: `0.4`, half a Spot's width and a margin).
    pub inflation: f64,
    /// Extra cost a metre inside the inflation, in metres of free ground (default: `8.0`).
    pub inflation_penalty: f64,
    /// Extra cost a metre per unit of `C_VA` (default: `0.05`: grass at cost 20 costs twice
    /// bare ground).
    pub cost_weight: f64,
    /// Distance along the path to the carrot, m (default: `3.0`).
    pub lookahead: f64,
    /// Cells within `HYSTERESIS_RADIUS` (0.25 m) of the previous path handed to
    /// [`GuidePath::plan_from`] cost this fraction less, in `[0, 1)` (default: `0.2`). Of two
    /// near-equal ways round an obstacle the robot keeps the one it took: without it, the path
    /// round an unsafe spot straight ahead flipped sides with every replanning and the robot
    /// turned to and fro in front of it.
    pub hysteresis: f64,
    /// A [`Carrot`](crate::Carrot) replans at most once in this many seconds; in between its
    /// carrot stays where it was on the ground, s (default: `0.3`: three cycles at 10 Hz, a
    /// Dijkstra over the map costing a few milliseconds).
    pub replan_period: f64,
}

/// How near the previous path a cell gets [`GuideConfig::hysteresis`]'s discount, m.
pub const HYSTERESIS_RADIUS: f64 = 0.25;

impl Default for GuideConfig {
    fn default() -> Self {
        Self {
            lethal_penalty: 30.0,
            inflation: 0.4,
            inflation_penalty: 8.0,
            cost_weight: 0.05,
            lookahead: 3.0,
            hysteresis: 0.2,
            replan_period: 0.3,
        }
    }
}

impl GuideConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`PlannerError::InvalidConfig`] for a NaN or negative value (`replan_period`
    /// included), a lookahead that is not positive, or a hysteresis outside `[0, 1)`.
    pub fn validate(&self) -> Result<()> {
        require_non_negative("lethal_penalty", self.lethal_penalty)?;
        require_non_negative("inflation", self.inflation)?;
        require_non_negative("inflation_penalty", self.inflation_penalty)?;
        require_non_negative("cost_weight", self.cost_weight)?;
        require_positive("lookahead", self.lookahead)?;
        require_non_negative("replan_period", self.replan_period)?;
        if !(0.0..1.0).contains(&self.hysteresis) {
            return Err(PlannerError::from(vern_core::ConfigViolation::new(
                "hysteresis",
                self.hysteresis,
                "must lie in [0, 1)",
            )));
        }
        Ok(())
    }
}

/// A cell on Dijkstra's open list; ordered so that `BinaryHeap` pops the cheapest first.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Open {
    cost: f64,
    cell: u32,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .cost
            .total_cmp(&self.cost)
            .then(other.cell.cmp(&self.cell))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Plans guide paths over a cost map, reusing its buffers.
///
/// # Examples
/// A wall 2 m ahead with a gap on the left: the carrot lies towards the gap.
/// ```
/// use vern_core::*;
/// use vern_planner::{GuideConfig, GuidePath};
/// let mut c = Grid::new(GridGeometry::centered(160, 160, 0.05)?, 0.0f32);
/// for row in 0..160 {
///     let y = -4.0 + (row as f64 + 0.5) * 0.05;
///     if !(1.0..2.0).contains(&y) {
///         if let Some(v) = c.get_mut(Cell::new(120, row)) {
///             *v = 100.0; // x = 2.0
///         }
///     }
/// }
/// let mut guide = GuidePath::new(GuideConfig::default())?;
/// let carrot = guide.plan(&c, 50.0, Point2::new(3.5, 0.0)).ok_or("no carrot")?;
/// assert!(carrot.y > 0.5, "{carrot:?}");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct GuidePath {
    config: GuideConfig,
    /// The distance field of a request that lends none.
    own: DistanceField,
    near_previous: Vec<bool>,
    dist: Vec<f64>,
    prev: Vec<u32>,
    heap: BinaryHeap<Open>,
    path: Vec<Point2<Costmap>>,
}

impl GuidePath {
    /// A planner with `config`.
    ///
    /// # Errors
    /// As [`GuideConfig::validate`].
    pub fn new(config: GuideConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            own: DistanceField::default(),
            near_previous: Vec::new(),
            dist: Vec::new(),
            prev: Vec::new(),
            heap: BinaryHeap::new(),
            path: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &GuideConfig {
        &self.config
    }

    /// The last path, egocentric, from the robot's cell on (empty before the first plan or
    /// when none was found).
    pub fn path(&self) -> &[Point2<Costmap>] {
        &self.path
    }

    /// Plans from the grid's centre (the robot) towards `goal` and returns the carrot, or
    /// `None` when the goal is not finite or the robot's cell is off the grid. Cells at or
    /// above `lethal_threshold` are lethal (open at [`GuideConfig::lethal_penalty`]); NaN and
    /// `INFINITY` cells are closed.
    pub fn plan(
        &mut self,
        costmap: &Grid<f32>,
        lethal_threshold: f32,
        goal: Point2<Costmap>,
    ) -> Option<Point2<Costmap>> {
        self.plan_from(costmap, lethal_threshold, goal, &[], None)
    }

    /// As [`GuidePath::plan`], with the previous path (egocentric in the current frame) to keep
    /// to: cells near it cost [`GuideConfig::hysteresis`] less. `distance` is the distance field
    /// of `costmap` at `lethal_threshold` where the caller built one this cycle; without one
    /// (or with one of another geometry or threshold) the guide computes its own.
    ///
    /// # Examples
    /// A post straight ahead; the previous path passed it on the right, so the new one does too.
    /// ```
    /// use vern_core::*;
    /// use vern_planner::{GuideConfig, GuidePath};
    /// let mut c = Grid::new(GridGeometry::centered(160, 160, 0.05)?, 0.0f32);
    /// c.for_each_in_disc(nalgebra::Point2::new(1.5, 0.0), 0.3, |_, v| *v = f32::INFINITY);
    /// let previous: Vec<Point2<Costmap>> =
    ///     (0..=30).map(|k| Point2::new(k as f64 * 0.1, -0.8 * (k as f64 * 0.1047).sin())).collect();
    /// let mut guide = GuidePath::new(GuideConfig::default())?;
    /// let carrot = guide.plan_from(&c, 50.0, Point2::new(3.5, 0.0), &previous, None).ok_or("no carrot")?;
    /// assert!(guide.path().iter().any(|p| (p.x - 1.5).abs() < 0.05 && p.y < -0.3));
    /// # let _ = carrot;
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn plan_from(
        &mut self,
        costmap: &Grid<f32>,
        lethal_threshold: f32,
        goal: Point2<Costmap>,
        previous: &[Point2<Costmap>],
        distance: Option<&DistanceField>,
    ) -> Option<Point2<Costmap>> {
        self.path.clear();
        if !goal.is_finite() {
            return None;
        }
        let g = *costmap.geometry();
        let start = g.index_of(nalgebra::Point2::new(0.0, 0.0))?;
        self.mark_previous(&g, previous);
        // Taken out while the search reads it.
        let mut own = core::mem::take(&mut self.own);
        let field = match distance {
            Some(f) if f.fits(&g, lethal_threshold) => f,
            _ => {
                own.build(costmap, lethal_threshold);
                &own
            }
        };
        self.search(costmap, field, start);
        self.own = own;
        let end = self.end_cell(&g, goal, start);
        self.trace(&g, start, end);
        Some(self.carrot(&g, goal, start, end))
    }

    /// Marks the cells within [`HYSTERESIS_RADIUS`] of the previous path (`near_previous`),
    /// which the search discounts; none without hysteresis.
    fn mark_previous(&mut self, g: &GridGeometry, previous: &[Point2<Costmap>]) {
        let (w, h, res) = (g.width(), g.height(), g.resolution());
        self.near_previous.clear();
        self.near_previous.resize(w * h, false);
        if self.config.hysteresis <= 0.0 {
            return;
        }
        let r = (HYSTERESIS_RADIUS / res).ceil() as i64;
        let r2 = (HYSTERESIS_RADIUS / res).powi(2);
        for p in previous {
            let Some(i) = g.index_of(nalgebra::Point2::new(p.x, p.y)) else {
                continue;
            };
            let (cx, cy) = ((i % w) as i64, (i / w) as i64);
            for dy in -r..=r {
                for dx in -r..=r {
                    let (x, y) = (cx + dx, cy + dy);
                    if (dx * dx + dy * dy) as f64 <= r2
                        && x >= 0
                        && y >= 0
                        && x < w as i64
                        && y < h as i64
                    {
                        self.near_previous[y as usize * w + x as usize] = true;
                    }
                }
            }
        }
    }

    /// Dijkstra from the robot's cell over the finite cells: each step costs its length times
    /// `1 + cost_weight C`, plus the lethal and inflation penalties, less the hysteresis near
    /// the previous path. Fills `dist` and `prev`.
    fn search(&mut self, costmap: &Grid<f32>, field: &DistanceField, start: usize) {
        let g = costmap.geometry();
        let (w, h, res) = (g.width(), g.height(), g.resolution());
        let n = w * h;
        let data = costmap.data();
        let keep = 1.0 - self.config.hysteresis;
        let inflated = field.reach_cells2(self.config.inflation);
        self.dist.clear();
        self.dist.resize(n, f64::INFINITY);
        self.prev.clear();
        self.prev.resize(n, u32::MAX);
        self.heap.clear();
        self.dist[start] = 0.0;
        self.heap.push(Open {
            cost: 0.0,
            cell: start as u32,
        });
        let (wc, pen, lp) = (
            self.config.cost_weight,
            self.config.inflation_penalty,
            self.config.lethal_penalty,
        );
        const STEPS: [(i64, i64, f64); 8] = [
            (1, 0, 1.0),
            (-1, 0, 1.0),
            (0, 1, 1.0),
            (0, -1, 1.0),
            (1, 1, core::f64::consts::SQRT_2),
            (1, -1, core::f64::consts::SQRT_2),
            (-1, 1, core::f64::consts::SQRT_2),
            (-1, -1, core::f64::consts::SQRT_2),
        ];
        while let Some(Open { cost, cell }) = self.heap.pop() {
            let i = cell as usize;
            if cost > self.dist[i] {
                continue;
            }
            let (cx, cy) = ((i % w) as i64, (i / w) as i64);
            for &(dx, dy, len) in &STEPS {
                let (x, y) = (cx + dx, cy + dy);
                if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                    continue;
                }
                let j = y as usize * w + x as usize;
                let c = data[j];
                if !c.is_finite() {
                    continue;
                }
                let mut step = len * res * (1.0 + wc * c.max(0.0) as f64);
                let c2 = field.cells2(j);
                if c2 == 0.0 {
                    step += len * res * lp;
                }
                if c2 as f64 <= inflated {
                    step += len * res * pen;
                }
                if self.near_previous[j] {
                    step *= keep;
                }
                let next = cost + step;
                if next < self.dist[j] {
                    self.dist[j] = next;
                    self.prev[j] = cell;
                    self.heap.push(Open {
                        cost: next,
                        cell: j as u32,
                    });
                }
            }
        }
    }

    /// The path's last cell: the goal's when the search reached it, else the reached cell
    /// with the least cost plus twice its straight distance to the goal (of cells on the way,
    /// the one nearest the goal wins unless reaching it costs a large detour).
    fn end_cell(&self, g: &GridGeometry, goal: Point2<Costmap>, start: usize) -> usize {
        if let Some(gi) = g.index_of(nalgebra::Point2::new(goal.x, goal.y))
            && self.dist[gi].is_finite()
        {
            return gi;
        }
        let mut best = (f64::INFINITY, start);
        for (i, &d) in self.dist.iter().enumerate() {
            if d.is_finite() {
                let (x, y) = cell_centre(g, i);
                let f = d + 2.0 * (goal.x - x).hypot(goal.y - y);
                if f < best.0 {
                    best = (f, i);
                }
            }
        }
        best.1
    }

    /// The path from the robot's cell to `end` (cell centres, the robot's own position first).
    fn trace(&mut self, g: &GridGeometry, start: usize, end: usize) {
        let mut i = end;
        while i != start && self.prev[i] != u32::MAX {
            let (x, y) = cell_centre(g, i);
            self.path.push(Point2::new(x, y));
            i = self.prev[i] as usize;
        }
        self.path.push(Point2::new(0.0, 0.0));
        self.path.reverse();
    }

    /// The carrot: [`GuideConfig::lookahead`] along the path, or its end (the goal itself when
    /// the path ends in the goal's cell, or reached nothing beyond the robot's).
    fn carrot(
        &self,
        g: &GridGeometry,
        goal: Point2<Costmap>,
        start: usize,
        end: usize,
    ) -> Point2<Costmap> {
        let mut along = 0.0;
        for k in 1..self.path.len() {
            along += self.path[k].distance(self.path[k - 1]);
            if along >= self.config.lookahead {
                return self.path[k];
            }
        }
        if end == start || g.index_of(nalgebra::Point2::new(goal.x, goal.y)) == Some(end) {
            return goal;
        }
        self.path.last().copied().unwrap_or(goal)
    }
}

/// The centre of row-major cell `i` of `g`, m.
fn cell_centre(g: &GridGeometry, i: usize) -> (f64, f64) {
    let (w, res, o) = (g.width(), g.resolution(), g.origin());
    (
        o.x + ((i % w) as f64 + 0.5) * res,
        o.y + ((i / w) as f64 + 0.5) * res,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use vern_core::{Cell, GridGeometry};

    #[test]
    fn free_ground_heads_straight_and_grass_is_open() {
        let mut c = Grid::new(GridGeometry::centered(100, 100, 0.05).unwrap(), 0.0f32);
        let mut guide = GuidePath::new(GuideConfig::default()).unwrap();
        let carrot = guide.plan(&c, 50.0, Point2::new(10.0, 0.0)).unwrap();
        assert!(carrot.x > 2.0 && carrot.y.abs() < 0.1, "{carrot:?}");
        // A full band of grass across: crossed, not avoided.
        for row in 0..100 {
            for col in 60..70 {
                *c.get_mut(Cell::new(col, row)).unwrap() = 20.0;
            }
        }
        let carrot = guide.plan(&c, 50.0, Point2::new(10.0, 0.0)).unwrap();
        assert!(carrot.x > 2.0 && carrot.y.abs() < 0.2, "{carrot:?}");
        assert!(guide.path().len() > 40);
    }

    #[test]
    fn a_goal_on_the_map_ends_the_path_and_bad_config_is_refused() {
        let c = Grid::new(GridGeometry::centered(100, 100, 0.05).unwrap(), 0.0f32);
        let mut guide = GuidePath::new(GuideConfig::default()).unwrap();
        assert_eq!(
            guide.plan(&c, 50.0, Point2::new(1.0, 0.5)),
            Some(Point2::new(1.0, 0.5))
        );
        assert_eq!(guide.plan(&c, 50.0, Point2::new(f64::NAN, 0.5)), None);
        let bad = GuideConfig {
            lookahead: 0.0,
            ..GuideConfig::default()
        };
        assert!(GuidePath::new(bad).is_err());
        for h in [-0.1, 1.0, f64::NAN] {
            let bad = GuideConfig {
                hysteresis: h,
                ..GuideConfig::default()
            };
            assert!(GuidePath::new(bad).is_err(), "{h}");
        }
    }

    #[test]
    fn a_lent_field_plans_the_path_of_the_guides_own_and_a_stale_one_is_not_read() {
        let mut c = Grid::new(GridGeometry::centered(160, 160, 0.05).unwrap(), 0.0f32);
        for row in 0..160 {
            if !(100..120).contains(&row) {
                *c.get_mut(vern_core::Cell::new(120, row)).unwrap() = 100.0;
            }
        }
        let goal = Point2::new(3.5, 0.0);
        let mut guide = GuidePath::new(GuideConfig::default()).unwrap();
        let own = guide.plan(&c, 50.0, goal);
        let own_path = guide.path().to_vec();
        let lent = DistanceField::new(&c, 50.0);
        assert_eq!(guide.plan_from(&c, 50.0, goal, &[], Some(&lent)), own);
        assert_eq!(guide.path(), &own_path[..]);
        // A field built at another threshold does not fit: the guide builds its own.
        let other = DistanceField::new(&Grid::new(*c.geometry(), 0.0f32), 40.0);
        assert_eq!(guide.plan_from(&c, 50.0, goal, &[], Some(&other)), own);
        assert_eq!(guide.path(), &own_path[..]);
    }

    #[test]
    fn the_path_keeps_to_the_side_of_the_previous_one() {
        // A closed disc straight ahead: either side is as short. The path passes on the side
        // the previous path took, and so does a path whose previous one was a little off
        // (the robot has moved).
        let mut c = Grid::new(GridGeometry::centered(160, 160, 0.05).unwrap(), 0.0f32);
        c.for_each_in_disc(nalgebra::Point2::new(1.5, 0.0), 0.3, |_, v| {
            *v = f32::INFINITY
        });
        let mut guide = GuidePath::new(GuideConfig::default()).unwrap();
        let side_at_post = |guide: &GuidePath| {
            let p = guide
                .path()
                .iter()
                .min_by(|a, b| (a.x - 1.5).abs().total_cmp(&(b.x - 1.5).abs()))
                .copied()
                .unwrap();
            p.y.signum()
        };
        for side in [1.0, -1.0] {
            for shift in [0.0, 0.1] {
                let previous: Vec<Point2<Costmap>> = (0..=30)
                    .map(|k| {
                        let x = k as f64 * 0.1;
                        Point2::new(
                            x,
                            shift + side * 0.8 * (x * core::f64::consts::PI / 3.0).sin(),
                        )
                    })
                    .collect();
                guide
                    .plan_from(&c, 50.0, Point2::new(3.5, 0.0), &previous, None)
                    .unwrap();
                assert_eq!(side_at_post(&guide), side, "side {side}, shift {shift}");
            }
        }
        // With no hysteresis the previous path makes no difference.
        let mut plain = GuidePath::new(GuideConfig {
            hysteresis: 0.0,
            ..GuideConfig::default()
        })
        .unwrap();
        plain.plan(&c, 50.0, Point2::new(3.5, 0.0)).unwrap();
        let free_side = side_at_post(&plain);
        let other: Vec<Point2<Costmap>> = (0..=30)
            .map(|k| {
                let x = k as f64 * 0.1;
                Point2::new(
                    x,
                    -free_side * 0.8 * (x * core::f64::consts::PI / 3.0).sin(),
                )
            })
            .collect();
        plain
            .plan_from(&c, 50.0, Point2::new(3.5, 0.0), &other, None)
            .unwrap();
        assert_eq!(side_at_post(&plain), free_side);
    }
}
