//! Hidden ground: where the lidar met vegetation that the tiles cleared as grass, neither sensor
//! saw what stands below the blades, so the cost map marks what it cannot know.
//!
//! `clear()` lowers grass by its class (the VERN paper's Sec. V-B), and the paper assumes the
//! grass hides nothing. Grass taller than a bush, or taller than the sensors, hides a bush or a
//! person from the camera (which sees the grass's tops) and from the lidar (whose rays end on
//! the first blades, a few decimetres in). [`HiddenGround`] takes each cell of `C_VA` whose
//! obstacle (`C_low > 0`) the tiles cleared below the lethal threshold as hidden, and:
//! - raises its cost by [`OcclusionConfig::cost`], never above
//!   [`ClearWeights::pliable_max_cost`](crate::ClearWeights::pliable_max_cost), so that
//!   hidden grass stays below every non-pliable cost while a free detour around it costs less;
//! - gives a speed limit for the planner to plan within ([`HiddenGround::speed_limit`]): in
//!   each direction, the fastest speed from which the robot still slows to
//!   [`OcclusionConfig::speed`] before it reaches hidden ground, so whatever it meets there it
//!   touches slowly enough to stop against (a bump, not a collision). The limit bounds every
//!   point of the body, a turning body's corners included.
//!
//! A solid lower than the lidar is partly hidden too: from above, the rings meet its top only
//! along its near rim, and then pass over it, so its flanks are never seen. Lethal cells marked
//! only below the mid band (`C_low > 0`, `C_mid = 0`) hold the speed limit as well, within
//! [`OcclusionConfig::solid_margin`] of the body's sweep: a body that clips such a solid's
//! unseen flank bumps it.
//!
//! A cell lethal only by its tile's class (a finite `C_VA` at or above the lethal threshold:
//! the detectors' solids, bumps and unsafe spots are drawn infinite) where the lidar also
//! returned in the mid band (`C_mid > 0`) is taller than any bush, and no detector found a
//! trunk's or a person's surface there: tall grass that the classifier took for a bush or a
//! tree looks exactly so. With [`OcclusionConfig::doubt_tall_solids`] such a cell costs
//! halfway between the pliable maximum and the lethal threshold (dearer than any grass,
//! yet crossable) and holds the speed limit as a low solid does, so a robot hemmed in by
//! misclassified grass walks on slowly rather than freeze, and a solid that was there after
//! all is a bump.

use vern_core::{Body, Grid, GridGeometry, SpeedLimit};

use crate::error::Result;

/// How hidden ground is costed and crossed.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct OcclusionConfig {
    /// Added to the `C_VA` cost of a hidden cell, on `C_VA`'s 0-100 scale, so that the guide
    /// path and the planner weigh unseen ground against a longer way round; the sum never
    /// exceeds the pliable maximum (default: `10`, a third of the default pliable range
    /// `[0, 32]`).
    pub cost: f32,
    /// The fastest walk towards hidden ground within braking distance, m/s (default: `0.25`:
    /// below the 0.3 m/s at which a legged robot's contact with a trunk or bush stops it
    /// instead of knocking it over, with a margin for its velocity tracking).
    pub speed: f64,
    /// From a new command to the body slowing: one control period and the legs' response, s
    /// (default: `0.2`).
    pub latency: f64,
    /// Clearance around the swept body within which hidden ground counts as ahead, m
    /// (default: `0.1`).
    pub margin: f64,
    /// Clearance around the swept body within which a low solid's lethal cells hold the
    /// limit, m; `None` leaves low solids to the planner alone (default: `0.3`: a bush's flank
    /// may reach that far beyond the rim the lidar saw).
    pub solid_margin: Option<f64>,
    /// Doubt the cells lethal only by their tile's class that the lidar shows taller than a
    /// bush (`C_mid > 0`) with no detector's surface: they cost halfway between the pliable
    /// maximum and the lethal threshold and hold the speed limit within `solid_margin` (or
    /// `margin` without it); `false` keeps them lethal, as the paper does (default: `true`;
    /// a config file without the field gets it too).
    #[cfg_attr(feature = "serde", serde(default = "doubt_by_default"))]
    pub doubt_tall_solids: bool,
}

/// [`OcclusionConfig::doubt_tall_solids`] for a config file written before the field existed.
#[cfg(feature = "serde")]
fn doubt_by_default() -> bool {
    true
}

impl Default for OcclusionConfig {
    fn default() -> Self {
        Self {
            cost: 10.0,
            speed: 0.25,
            latency: 0.2,
            margin: 0.1,
            solid_margin: Some(0.3),
            doubt_tall_solids: true,
        }
    }
}

impl OcclusionConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`](crate::CostmapError::InvalidConfig) for a negative or
    /// non-finite cost, latency or margin, or a speed that is not finite and positive.
    pub fn validate(&self) -> Result<()> {
        vern_core::require_non_negative("cost", self.cost as f64)?;
        vern_core::require_positive("speed", self.speed)?;
        vern_core::require_non_negative("latency", self.latency)?;
        vern_core::require_non_negative("margin", self.margin)?;
        if let Some(m) = self.solid_margin {
            vern_core::require_non_negative("solid_margin", m)?;
        }
        Ok(())
    }
}

/// The hidden cells of each frame's `C_VA`, and the speed they allow.
///
/// # Examples
/// Grass 1 m ahead that the tiles cleared to 20: it becomes hidden ground, costs 30, and a
/// robot walking at 1 m/s towards it is slowed to the speed from which it still brakes to
/// 0.25 m/s before the grass; walking away, it is not.
/// ```
/// use vern_core::*;
/// use vern_costmap::{HiddenGround, OcclusionConfig};
///
/// let g = GridGeometry::centered(100, 100, 0.05)?;
/// let mut low = Grid::new(g, 0.0f32);
/// let mut va = Grid::new(g, 0.0f32);
/// for y in -10..10 {
///     let i = g.index_of(nalgebra::Point2::new(1.0, 0.05 * y as f64)).unwrap();
///     low.data_mut()[i] = 100.0;
///     va.data_mut()[i] = 20.0;
/// }
/// let mut hidden = HiddenGround::new(OcclusionConfig::default(), g, &Body::spot(), 1.5)?;
/// let mid = Grid::new(g, 0.0f32);
/// let n = hidden.apply(&low, &mid, &mut va, 46.0, 32.0, &[]);
/// assert_eq!(n, 20);
/// assert_eq!(*va.value_at(nalgebra::Point2::new(1.0, 0.0)).unwrap(), 30.0);
/// let limit = hidden.speed_limit(2.0).expect("hidden ground ahead");
/// let body = Body::spot().footprint;
/// let ahead = limit.apply(&body, Twist2::unicycle(1.0, 0.0));
/// assert!(ahead.vx > 0.25 && ahead.vx < 1.0);
/// assert_eq!(limit.apply(&body, Twist2::unicycle(-1.0, 0.0)), Twist2::unicycle(-1.0, 0.0));
/// # Ok::<(), vern_costmap::CostmapError>(())
/// ```
#[derive(Clone, Debug)]
pub struct HiddenGround {
    config: OcclusionConfig,
    geometry: GridGeometry,
    /// The body's half length and half width, m.
    body_half: (f64, f64),
    /// The deceleration the robot brakes at, m/s^2.
    brake_accel: f64,
    /// The hidden cells of the last frame, row-major indices.
    cells: Vec<u32>,
    /// The lethal cells of low solids of the last frame, row-major indices.
    low_solids: Vec<u32>,
    /// The doubted cells of the last frame (`doubt_tall_solids`), row-major indices.
    doubted: Vec<u32>,
    /// Per sector of [`SpeedLimit`]: its direction `(ux, uy)` and the body's extent along and
    /// across it, each grown to hold for any direction within the sector, m.
    sectors: Vec<[f64; 4]>,
}

impl HiddenGround {
    /// A layer for cost maps of `geometry`, for a robot of `body` that brakes at
    /// `brake_accel` (m/s^2, the planner's).
    ///
    /// # Errors
    /// As [`OcclusionConfig::validate`] and [`Body::validate`]; a `brake_accel` that is not
    /// finite and positive.
    pub fn new(
        config: OcclusionConfig,
        geometry: GridGeometry,
        body: &Body,
        brake_accel: f64,
    ) -> Result<Self> {
        config.validate()?;
        body.validate()?;
        vern_core::require_positive("brake_accel", brake_accel)?;
        Ok(Self {
            config,
            geometry,
            body_half: body.half_extents(),
            sectors: sector_extents(body.half_extents()),
            brake_accel,
            cells: Vec::new(),
            low_solids: Vec::new(),
            doubted: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &OcclusionConfig {
        &self.config
    }

    /// How far ahead of the body a robot walking at `speed` (m/s) looks for hidden ground: the
    /// distance it covers while it slows to [`OcclusionConfig::speed`], its latency included,
    /// plus the margin; just the margin at or below that speed.
    pub fn lookahead(&self, speed: f64) -> f64 {
        let c = &self.config;
        let v = speed.abs();
        if v <= c.speed {
            return c.margin;
        }
        (v * v - c.speed * c.speed) / (2.0 * self.brake_accel) + v * c.latency + c.margin
    }

    /// Finds the hidden cells of one frame (`C_low > 0` and a finite `C_VA` below
    /// `lethal_threshold`) and raises their cost, at most to `pliable_max`, the lethal
    /// cells of low solids (`C_low > 0`, `C_mid = 0`, `C_VA` at or above the threshold) and,
    /// with [`OcclusionConfig::doubt_tall_solids`], the doubted cells (`C_low > 0`,
    /// `C_mid > 0`, a finite `C_VA` at or above the threshold, not in `unclassified`), which
    /// it lowers to halfway between `pliable_max` and the threshold; returns how many hidden
    /// cells there are. `unclassified` lists, in ascending order, the cells no tile classified
    /// ([`VegetationCostmap::unclassified`](crate::VegetationCostmap::unclassified)): they are
    /// lethal by the lidar alone, and stay so. Maps not on the layer's geometry find none.
    pub fn apply(
        &mut self,
        low: &Grid<f32>,
        mid: &Grid<f32>,
        va: &mut Grid<f32>,
        lethal_threshold: f32,
        pliable_max: f32,
        unclassified: &[u32],
    ) -> usize {
        self.cells.clear();
        self.low_solids.clear();
        self.doubted.clear();
        let g = self.geometry;
        if *low.geometry() != g || *mid.geometry() != g || *va.geometry() != g {
            return 0;
        }
        let add = self.config.cost;
        let doubt = self.config.doubt_tall_solids;
        let doubted_cost = 0.5 * (pliable_max + lethal_threshold);
        let mut never = unclassified.iter().copied().peekable();
        let cells = va.data_mut().iter_mut().zip(low.data()).zip(mid.data());
        for (i, ((v, &l), &m)) in cells.enumerate() {
            if l <= 0.0 {
                continue;
            }
            while never.next_if(|&u| (u as usize) < i).is_some() {}
            let classified = never.peek().is_none_or(|&u| u as usize != i);
            if *v < lethal_threshold {
                self.cells.push(i as u32);
                *v = (*v + add).min(pliable_max.max(*v));
            } else if m <= 0.0 {
                self.low_solids.push(i as u32);
            } else if doubt && classified && v.is_finite() && doubted_cost < lethal_threshold {
                self.doubted.push(i as u32);
                *v = doubted_cost;
            }
        }
        self.cells.len()
    }

    /// The lethal cells of low solids of the last frame (row-major indices).
    pub fn low_solids(&self) -> &[u32] {
        &self.low_solids
    }

    /// The doubted cells of the last frame (row-major indices), lowered below the lethal
    /// threshold by [`OcclusionConfig::doubt_tall_solids`].
    pub fn doubted(&self) -> &[u32] {
        &self.doubted
    }

    /// The hidden cells of the last frame (row-major indices of the grid).
    pub fn cells(&self) -> &[u32] {
        &self.cells
    }

    /// The hidden cells of the last frame as a grid: 1 where hidden, 0 elsewhere (for
    /// pictures).
    pub fn mask(&self) -> Grid<f32> {
        let mut m = Grid::new(self.geometry, 0.0f32);
        let data = m.data_mut();
        for &i in &self.cells {
            if let Some(v) = data.get_mut(i as usize) {
                *v = 1.0;
            }
        }
        m
    }

    /// The speed the robot may walk at towards each direction (robot frame, the grid's
    /// centre), as a [`SpeedLimit`] for the planner to plan within; `None` when nothing limits
    /// it. Towards a direction whose sweep (the body's, grown by [`OcclusionConfig::margin`])
    /// holds hidden ground, or a low solid's lethal cell within
    /// [`OcclusionConfig::solid_margin`] of it, or a doubted cell within `solid_margin`
    /// (`margin` without it), the cap is the fastest speed from which the robot still slows
    /// to [`OcclusionConfig::speed`] before the nearest such cell ([`HiddenGround::lookahead`]
    /// short of it), and never below that speed. Approaching, it brakes along that curve and
    /// meets the cell no faster than `speed`.
    ///
    /// `fastest` is the fastest any point of the body can move, m/s (the planner's top speed
    /// and turn rate): cells too far to cap anything below it are passed over, and a sector
    /// with none but those has no cap.
    pub fn speed_limit(&self, fastest: f64) -> Option<SpeedLimit> {
        let c = &self.config;
        let (hl, hw) = self.body_half;
        let (sin_d, half) = (SpeedLimit::half_sector().sin(), SpeedLimit::half_sector());
        // Any direction within a sector: the body's extents grow by at most this.
        let widen = (hl + hw) * sin_d;
        let solid_margin = c.solid_margin.unwrap_or(c.margin);
        // The widest half strip of any direction (hl |uy| + hw |ux| <= hypot(hl, hw)).
        let widest = hl.hypot(hw) + widen + c.margin.max(solid_margin);
        let w = self.geometry.width();
        let (res, origin) = (self.geometry.resolution(), self.geometry.origin());
        // A cell in a sector's strip lies at least `r (1 - sin_d) - widest` along it, so beyond
        // this radius its gap is at least the lookahead at `fastest`: its cap would be more.
        let horizon = (self.lookahead(fastest) + hl.hypot(hw) + widen + widest) / (1.0 - sin_d);
        // Per sector: the nearest such cell's distance beyond the body's leading extent.
        let mut gap = [f64::INFINITY; SpeedLimit::SECTORS];
        let mut visit = |cells: &[u32], margin: f64| {
            for &i in cells {
                let (col, row) = ((i as usize % w) as f64, (i as usize / w) as f64);
                let x = origin.x + (col + 0.5) * res;
                let y = origin.y + (row + 0.5) * res;
                let r = x.hypot(y);
                if r > horizon {
                    continue;
                }
                // Only the sectors whose strip can reach the cell: near its bearing (every
                // sector for a cell that near the centre).
                let reach = widest / r + sin_d;
                let (first, count) = if reach < 1.0 {
                    let spread = reach.asin() + half;
                    let first = SpeedLimit::sector_of(y.atan2(x) - spread);
                    let count = (2.0 * spread / (2.0 * half)).ceil() as usize + 1;
                    (first, count.min(SpeedLimit::SECTORS))
                } else {
                    (0, SpeedLimit::SECTORS)
                };
                for k in (first..first + count).map(|k| k % SpeedLimit::SECTORS) {
                    let [ux, uy, along, across] = self.sectors[k];
                    let s = x * ux + y * uy;
                    let l = -x * uy + y * ux;
                    if s >= -along && l.abs() <= across + margin + s.abs() * sin_d {
                        gap[k] = gap[k].min(s - along);
                    }
                }
            }
        };
        visit(&self.cells, c.margin);
        if let Some(m) = c.solid_margin {
            visit(&self.low_solids, m);
        }
        visit(&self.doubted, solid_margin);
        if gap.iter().all(|g| g.is_infinite()) {
            return None;
        }
        // Every cap is `speed` (validated > 0) or more: `from_directions` accepts them.
        SpeedLimit::from_directions(|h| self.cap_for_gap(gap[SpeedLimit::sector_of(h)])).ok()
    }

    /// The fastest speed whose [`HiddenGround::lookahead`] stays short of `gap` (m beyond the
    /// body's leading extent), never below [`OcclusionConfig::speed`]; `INFINITY` for an
    /// infinite gap.
    fn cap_for_gap(&self, gap: f64) -> f64 {
        let c = &self.config;
        if gap.is_infinite() {
            return f64::INFINITY;
        }
        // (v^2 - speed^2) / 2a + v latency + margin = gap, solved for v > speed.
        let d = gap - c.margin;
        if d <= c.speed * c.latency {
            return c.speed;
        }
        let a = self.brake_accel;
        let b = a * c.latency;
        (-b + (b * b + c.speed * c.speed + 2.0 * a * d).sqrt()).max(c.speed)
    }
}

/// [`HiddenGround::sectors`] for a body of half extents `(hl, hw)`.
fn sector_extents((hl, hw): (f64, f64)) -> Vec<[f64; 4]> {
    let widen = (hl + hw) * SpeedLimit::half_sector().sin();
    (0..SpeedLimit::SECTORS)
        .map(|k| {
            let (uy, ux) = SpeedLimit::sector_centre(k).sin_cos();
            let along = hl * ux.abs() + hw * uy.abs() + widen;
            let across = hl * uy.abs() + hw * ux.abs() + widen;
            [ux, uy, along, across]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use vern_core::Twist2;

    fn grid() -> GridGeometry {
        GridGeometry::centered(100, 100, 0.05).unwrap()
    }

    /// A mid band with nothing in it.
    fn none() -> Grid<f32> {
        Grid::new(grid(), 0.0f32)
    }

    /// A row of grass cells across the way at `x`, cleared to `cost`.
    fn grass_at(x: f64, cost: f32) -> (Grid<f32>, Grid<f32>) {
        let (mut low, mut va) = (Grid::new(grid(), 0.0f32), Grid::new(grid(), 0.0f32));
        for k in -10..10 {
            let i = grid()
                .index_of(Point2::new(x, 0.05 * k as f64 + 0.025))
                .unwrap();
            low.data_mut()[i] = 100.0;
            va.data_mut()[i] = cost;
        }
        (low, va)
    }

    #[test]
    fn only_cleared_obstacle_cells_are_hidden_and_stay_pliable() {
        let mut h =
            HiddenGround::new(OcclusionConfig::default(), grid(), &Body::spot(), 1.5).unwrap();
        // Lethal (a bush) and unclassified (C_low kept) cells are not hidden.
        let (low, mut va) = grass_at(1.0, 60.0);
        assert_eq!(h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]), 0);
        let (low, mut va) = grass_at(1.0, 100.0);
        assert_eq!(h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]), 0);
        // Free cells neither.
        let mut va = Grid::new(grid(), 0.0f32);
        assert_eq!(
            h.apply(
                &Grid::new(grid(), 0.0f32),
                &none(),
                &mut va,
                46.0,
                32.0,
                &[]
            ),
            0
        );
        // Grass at 28 rises to the pliable maximum 32, not past it.
        let (low, mut va) = grass_at(1.0, 28.0);
        assert_eq!(h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]), 20);
        assert_eq!(*va.value_at(Point2::new(1.0, 0.0)).unwrap(), 32.0);
        assert_eq!(h.mask().data().iter().filter(|&&v| v == 1.0).count(), 20);
        // A map of another geometry finds none.
        let other = GridGeometry::centered(50, 50, 0.05).unwrap();
        let mut va = Grid::new(other, 0.0f32);
        assert_eq!(
            h.apply(
                &Grid::new(other, 100.0f32),
                &Grid::new(other, 0.0f32),
                &mut va,
                46.0,
                32.0,
                &[]
            ),
            0
        );
    }

    /// Faster than any twist the tests try.
    const FASTEST: f64 = 3.0;

    /// The speed `t` is slowed to by the layer's limit, when it is.
    fn slowed(h: &HiddenGround, t: Twist2) -> Option<f64> {
        let limit = h.speed_limit(FASTEST)?;
        let held = limit.apply(&Body::spot().footprint, t);
        (held != t).then(|| held.speed())
    }

    /// The distance from the body's front (grown by a sector's widening) to cells at `x`.
    fn gap_ahead(x: f64) -> f64 {
        let (hl, hw) = Body::spot().half_extents();
        x - hl - (hl + hw) * SpeedLimit::half_sector().sin()
    }

    #[test]
    fn the_limit_is_the_braking_curve_along_the_motion() {
        let cfg = OcclusionConfig::default();
        let mut h = HiddenGround::new(cfg, grid(), &Body::spot(), 1.5).unwrap();
        // At 1 m/s the robot looks (1 - 0.0625) / 3 + 0.2 + 0.1 = 0.61 m past its front
        // (0.55 m): grass 1.1 m ahead is in reach, grass 1.3 m ahead is not.
        assert!((h.lookahead(1.0) - 0.6125).abs() < 1e-9);
        assert!(h.speed_limit(FASTEST).is_none());
        let (low, mut va) = grass_at(1.1, 10.0);
        h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]);
        // Slowed to the speed whose lookahead ends at the grass's near edge of cells.
        let v = slowed(&h, Twist2::unicycle(1.0, 0.0)).unwrap();
        assert!(v > cfg.speed && v < 1.0);
        assert!((h.lookahead(v) - gap_ahead(1.125)).abs() < 1e-9);
        // Already slow enough, turning in place, or walking away: no limit.
        assert_eq!(slowed(&h, Twist2::unicycle(0.2, 0.0)), None);
        assert_eq!(slowed(&h, Twist2::unicycle(0.0, 1.0)), None);
        assert_eq!(slowed(&h, Twist2::unicycle(-1.0, 0.0)), None);
        // Sideways, the body's width is what leads: grass ahead is beside that sweep.
        assert_eq!(slowed(&h, Twist2::new(0.0, 1.0, 0.0)), None);
        let (low, mut va) = grass_at(1.3, 10.0);
        h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]);
        assert_eq!(slowed(&h, Twist2::unicycle(1.0, 0.0)), None);
        // Nearer than the margin and the latency's travel, and under the body itself, it is
        // the bump speed.
        for x in [0.65, 0.2] {
            let (low, mut va) = grass_at(x, 10.0);
            h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]);
            let v = slowed(&h, Twist2::unicycle(0.6, 0.0)).unwrap();
            assert!((v - 0.25).abs() < 1e-12, "{x}: {v}");
        }
    }

    #[test]
    fn cells_beyond_the_top_speeds_reach_cap_nothing() {
        let mut h =
            HiddenGround::new(OcclusionConfig::default(), grid(), &Body::spot(), 1.5).unwrap();
        let fp = Body::spot().footprint;
        // Grass 2 m ahead: too far to cap a body no faster than 0.5 m/s, near enough at 3,
        // where its cap lies above 0.5 m/s.
        let (low, mut va) = grass_at(2.0, 10.0);
        h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]);
        assert!(h.speed_limit(0.5).is_none());
        let fast = h.speed_limit(FASTEST).unwrap();
        let t = Twist2::unicycle(0.5, 0.0);
        assert_eq!(fast.apply(&fp, t), t);
        let t = Twist2::unicycle(1.0, 0.0);
        // Grass 1.1 m ahead: the same cap for a twist below either top speed.
        let (low, mut va) = grass_at(1.1, 10.0);
        h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]);
        let slow = h.speed_limit(1.2).unwrap();
        let fast = h.speed_limit(FASTEST).unwrap();
        assert_eq!(slow.apply(&fp, t), fast.apply(&fp, t));
        assert!(slow.apply(&fp, t).vx < 1.0);
    }

    #[test]
    fn a_turning_body_is_held_at_its_fastest_corner() {
        let mut h =
            HiddenGround::new(OcclusionConfig::default(), grid(), &Body::spot(), 1.5).unwrap();
        let (low, mut va) = grass_at(0.65, 10.0);
        h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]);
        // At 0.25 m/s straight on it is at the limit; turning, the outer front corner moves
        // faster than the centre, so the whole twist slows along its arc.
        let limit = h.speed_limit(FASTEST).unwrap();
        let fp = Body::spot().footprint;
        let straight = Twist2::unicycle(0.25, 0.0);
        assert_eq!(limit.apply(&fp, straight), straight);
        let turning = limit.apply(&fp, Twist2::unicycle(0.25, 0.4));
        assert!(turning.vx < 0.25);
        assert!((turning.wz / turning.vx - 0.4 / 0.25).abs() < 1e-12);
        let (cx, cy) = (turning.vx + turning.wz * 0.25, turning.wz * 0.55);
        assert!(cx.hypot(cy) <= limit.cap(cy.atan2(cx)) + 1e-12);
        assert!((limit.factor(&fp, turning) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_low_solid_beside_the_sweep_holds_the_limit_a_tall_one_does_not() {
        // A lethal patch 1 m ahead, 0.4-0.5 m to the left: outside the body's sweep (half
        // width 0.25 m), inside it grown by the 0.3 m solid margin.
        let (mut low, mut va) = (Grid::new(grid(), 0.0f32), Grid::new(grid(), 0.0f32));
        let patch: Vec<usize> = [0.425, 0.475]
            .iter()
            .map(|&y| grid().index_of(Point2::new(1.0, y)).unwrap())
            .collect();
        for &i in &patch {
            low.data_mut()[i] = 100.0;
            va.data_mut()[i] = f32::INFINITY;
        }
        let mut h =
            HiddenGround::new(OcclusionConfig::default(), grid(), &Body::spot(), 1.5).unwrap();
        assert_eq!(h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]), 0);
        assert_eq!(h.low_solids().len(), 2);
        let v = slowed(&h, Twist2::unicycle(1.0, 0.0)).unwrap();
        assert!((h.lookahead(v) - gap_ahead(1.025)).abs() < 1e-9);
        // Marked in the mid band too, it is taller than the rings pass over: seen, no limit.
        let mut mid = none();
        for &i in &patch {
            mid.data_mut()[i] = 100.0;
        }
        h.apply(&low, &mid, &mut va, 46.0, 32.0, &[]);
        assert!(h.low_solids().is_empty());
        assert!(h.speed_limit(FASTEST).is_none());
        // Without the solid margin, low solids are the planner's alone.
        let off = OcclusionConfig {
            solid_margin: None,
            ..OcclusionConfig::default()
        };
        let mut h = HiddenGround::new(off, grid(), &Body::spot(), 1.5).unwrap();
        h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]);
        assert!(h.speed_limit(FASTEST).is_none());
    }

    #[test]
    fn tall_cells_lethal_by_class_alone_are_doubted_and_hold_the_limit() {
        // A row of cells 1 m ahead across the way: returns in both bands, lethal by the
        // tile's class (60), one of them a detector's surface (infinite).
        let (low, mut va) = grass_at(1.0, 60.0);
        let mut mid = none();
        for (m, &l) in mid.data_mut().iter_mut().zip(low.data()) {
            *m = l;
        }
        let detected = grid().index_of(Point2::new(1.0, 0.025)).unwrap();
        va.data_mut()[detected] = f32::INFINITY;
        let mut h =
            HiddenGround::new(OcclusionConfig::default(), grid(), &Body::spot(), 1.5).unwrap();
        assert_eq!(h.apply(&low, &mid, &mut va, 46.0, 32.0, &[]), 0);
        assert_eq!(h.doubted().len(), 19);
        assert!(!h.doubted().contains(&(detected as u32)));
        // Halfway between the pliable maximum and the lethal threshold; the surface stays.
        assert_eq!(*va.value_at(Point2::new(1.0, -0.225)).unwrap(), 39.0);
        assert_eq!(va.data()[detected], f32::INFINITY);
        let v = slowed(&h, Twist2::unicycle(1.0, 0.0)).unwrap();
        assert!((h.lookahead(v) - gap_ahead(1.025)).abs() < 1e-9);
        // A cell no tile classified is lethal by the lidar alone: it stays lethal.
        let (low, mut va) = grass_at(1.0, 60.0);
        let never = grid().index_of(Point2::new(1.0, -0.225)).unwrap() as u32;
        h.apply(&low, &mid, &mut va, 46.0, 32.0, &[never]);
        assert_eq!(h.doubted().len(), 19);
        assert!(!h.doubted().contains(&never));
        assert_eq!(*va.value_at(Point2::new(1.0, -0.225)).unwrap(), 60.0);
        assert_eq!(*va.value_at(Point2::new(1.0, -0.175)).unwrap(), 39.0);
        // Below the mid band it is a low solid: lethal, not doubted.
        let (low, mut va) = grass_at(1.0, 60.0);
        h.apply(&low, &none(), &mut va, 46.0, 32.0, &[]);
        assert!(h.doubted().is_empty());
        assert_eq!(h.low_solids().len(), 20);
        assert_eq!(*va.value_at(Point2::new(1.0, -0.225)).unwrap(), 60.0);
        // Turned off, the paper's rule: the class keeps them lethal.
        let off = OcclusionConfig {
            doubt_tall_solids: false,
            ..OcclusionConfig::default()
        };
        let mut h = HiddenGround::new(off, grid(), &Body::spot(), 1.5).unwrap();
        let (low, mut va) = grass_at(1.0, 60.0);
        h.apply(&low, &mid, &mut va, 46.0, 32.0, &[]);
        assert!(h.doubted().is_empty());
        assert_eq!(*va.value_at(Point2::new(1.0, -0.225)).unwrap(), 60.0);
    }

    #[test]
    fn bad_config_is_refused() {
        for bad in [
            OcclusionConfig {
                speed: 0.0,
                ..OcclusionConfig::default()
            },
            OcclusionConfig {
                cost: f32::NAN,
                ..OcclusionConfig::default()
            },
        ] {
            assert!(
                HiddenGround::new(bad, grid(), &Body::spot(), 1.5).is_err(),
                "{bad:?}"
            );
        }
        let c = OcclusionConfig::default();
        assert!(HiddenGround::new(c, grid(), &Body::spot(), -1.0).is_err());
    }
}
