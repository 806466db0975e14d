//! Distances from rollout states to the lethal cells of a cost map, built once per cycle.
//!
//! Two strategies, chosen by expected cost: with few lethal cells, a list of their centres
//! scanned for every query (exact, and the fastest for sparse maps such as PythonRobotics'
//! scenario); with many, the exact Euclidean distance transform of Felzenszwalb and
//! Huttenlocher (2012), one lookup a query, made conservative by half a cell's diagonal so that
//! a state it calls clear is clear of every lethal cell centre.

use vern_core::{DistanceField, Grid};

use crate::error::{PlannerError, Result};

/// Lanes of the list scan.
const LANES: usize = 8;
/// The coordinate of padding entries, m: far from any map.
const PAD: f32 = 1e18;
/// Squared distances at or beyond this come from padding only.
const PAD_D2: f32 = 1e35;

/// The planner's buffers for the lethal cells of one cycle: their centres, for the list scan,
/// and a distance field of its own for a request that lends none.
#[derive(Clone, Debug, Default)]
pub(crate) struct ObstacleField {
    use_edt: bool,
    /// Whether the last build's lent field fitted its map (the queries then read it).
    lent_fits: bool,
    xs: Vec<f32>,
    ys: Vec<f32>,
    /// The lethal cells of a map read without a lent field.
    cells: Vec<usize>,
    own: DistanceField,
}

/// What a cycle's distance queries read: the list of lethal centres or a distance field (the
/// request's or the planner's own).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Obstacles<'a> {
    use_edt: bool,
    xs: &'a [f32],
    ys: &'a [f32],
    field: &'a DistanceField,
}

impl ObstacleField {
    /// Reads the lethal cells of `grid` (at or above `threshold`, or `INFINITY`), checking that
    /// every value is a cost, from `lent` when it fits `grid` and `threshold`. `queries` is the
    /// expected number of distance queries this cycle.
    pub(crate) fn build(
        &mut self,
        grid: &Grid<f32>,
        threshold: f32,
        queries: usize,
        lent: Option<&DistanceField>,
    ) -> Result<usize> {
        self.build_with(grid, threshold, lent, |lethal, cells| {
            lethal.saturating_mul(queries) > cells.saturating_mul(24)
        })
    }

    /// As [`ObstacleField::build`], with the strategy chosen by `use_edt(lethal, cells)`.
    fn build_with(
        &mut self,
        grid: &Grid<f32>,
        threshold: f32,
        lent: Option<&DistanceField>,
        use_edt: impl Fn(usize, usize) -> bool,
    ) -> Result<usize> {
        let g = *grid.geometry();
        self.xs.clear();
        self.ys.clear();
        let lent = lent.filter(|f| f.fits(&g, threshold));
        self.lent_fits = lent.is_some();
        let cells: &[usize] = match lent {
            Some(f) => {
                if let Some((index, value)) = f.invalid() {
                    return Err(PlannerError::InvalidCost { index, value });
                }
                f.lethal_cells()
            }
            None => {
                if let Some((index, value)) =
                    DistanceField::find_lethal(grid, threshold, &mut self.cells)
                {
                    return Err(PlannerError::InvalidCost { index, value });
                }
                &self.cells
            }
        };
        let lethal = cells.len();
        // Scanning the list costs about lethal x queries; the transform about 24 x cells.
        self.use_edt = use_edt(lethal, g.len());
        if !self.use_edt {
            // The list scan reads the centres, padded to whole lanes with cells far away so
            // that it vectorises; the transform reads the field alone.
            let (ox, oy, res) = (g.origin().x, g.origin().y, g.resolution());
            let w = g.width();
            for &i in cells {
                self.xs.push((ox + ((i % w) as f64 + 0.5) * res) as f32);
                self.ys.push((oy + ((i / w) as f64 + 0.5) * res) as f32);
            }
            while !self.xs.len().is_multiple_of(LANES) {
                self.xs.push(PAD);
                self.ys.push(PAD);
            }
        } else if !self.lent_fits {
            self.own.build(grid, threshold);
        }
        Ok(lethal)
    }

    /// The queries' view of the last build, with the `lent` field that build was given: that
    /// field when it fitted the map, else the planner's own.
    pub(crate) fn view<'a>(&'a self, lent: Option<&'a DistanceField>) -> Obstacles<'a> {
        let field = match lent {
            Some(f) if self.lent_fits => f,
            _ => &self.own,
        };
        Obstacles {
            use_edt: self.use_edt,
            xs: &self.xs,
            ys: &self.ys,
            field,
        }
    }
}

impl Obstacles<'_> {
    /// The squared distance (m^2) from `(x, y)` to the nearest lethal cell centre, never more
    /// than the true one; `INFINITY` when there is none.
    #[inline]
    pub(crate) fn dist2(&self, x: f64, y: f64) -> f32 {
        if !self.use_edt {
            let (x, y) = (x as f32, y as f32);
            let mut best = [f32::INFINITY; LANES];
            for (cx, cy) in self.xs.chunks_exact(LANES).zip(self.ys.chunks_exact(LANES)) {
                for k in 0..LANES {
                    let (dx, dy) = (cx[k] - x, cy[k] - y);
                    let d = dx * dx + dy * dy;
                    best[k] = if d < best[k] { d } else { best[k] };
                }
            }
            let m = best
                .iter()
                .fold(f32::INFINITY, |a, &b| if b < a { b } else { a });
            // Only padding: no lethal cell.
            return if m >= PAD_D2 { f32::INFINITY } else { m };
        }
        let Some(g) = self.field.geometry() else {
            return f32::INFINITY;
        };
        if let Some(i) = g.index_of(nalgebra::Point2::new(x, y)) {
            return self.field.lower_bound2(i);
        }
        // Off the map: from the nearest cell of the map, less the way to it.
        let res = g.resolution();
        let Some((cells2, _, _, c)) = self.field.clamped(x, y) else {
            return f32::INFINITY;
        };
        if !cells2.is_finite() {
            return f32::INFINITY;
        }
        let off = (len(x - c.x, y - c.y) - res * core::f64::consts::FRAC_1_SQRT_2).max(0.0);
        let d = ((cells2 as f64).sqrt() * res - res * core::f64::consts::FRAC_1_SQRT_2 - off)
            .max(0.0) as f32;
        d * d
    }

    /// `true` when a lethal cell centre lies within `sqrt(r2)` of `(x, y)`, given that
    /// [`Obstacles::dist2`] returned at most `r2` there. The list is exact, so this only
    /// confirms; the transform is conservative by half a cell's diagonal, so in that band the
    /// cells around the point are looked at one by one.
    pub(crate) fn confirm(&self, x: f64, y: f64, r2: f32) -> bool {
        if !self.use_edt {
            return true;
        }
        let Some(g) = self.field.geometry() else {
            return false;
        };
        let res = g.resolution();
        let r = (r2.max(0.0) as f64).sqrt();
        let Some((cells2, _, _, c)) = self.field.clamped(x, y) else {
            return false;
        };
        // The nearest lethal to that cell's centre is a lethal cell within reach of the point.
        if (cells2 as f64).sqrt() * res + len(x - c.x, y - c.y) <= r {
            return true;
        }
        self.lethal_d2_near(x, y, r).any(|d2| d2 <= r2)
    }

    /// The squared distances from `(x, y)` to the lethal cell centres of the square of cells
    /// within `reach` m (and a cell) of it.
    fn lethal_d2_near(&self, x: f64, y: f64, reach: f64) -> impl Iterator<Item = f32> + '_ {
        self.field.lethal_near(x, y, reach).map(move |(cx, cy)| {
            let (dx, dy) = ((cx - x) as f32, (cy - y) as f32);
            dx * dx + dy * dy
        })
    }

    /// The exact squared distance from `(x, y)` to the nearest lethal cell centre when it is
    /// at most `limit` m; infinite when none is that near. [`Obstacles::dist2`] with the
    /// distance transform is a lower bound only.
    pub(crate) fn exact_dist2(&self, x: f64, y: f64, limit: f64) -> f32 {
        if !self.use_edt {
            return self.dist2(x, y);
        }
        let best = self
            .lethal_d2_near(x, y, limit)
            .fold(f32::INFINITY, f32::min);
        if (best as f64) <= limit * limit {
            best
        } else {
            f32::INFINITY
        }
    }

    /// [`Obstacles::dist2`] of every point `(xs[i], ys[i])`, into `out[i]`: the list scan runs
    /// obstacle by obstacle over all the points, so that it vectorises.
    pub(crate) fn dist2_batch(&self, xs: &[f32], ys: &[f32], out: &mut [f32]) {
        let n = xs.len().min(ys.len()).min(out.len());
        let (xs, ys, out) = (&xs[..n], &ys[..n], &mut out[..n]);
        if self.use_edt {
            for ((x, y), o) in xs.iter().zip(ys).zip(out.iter_mut()) {
                *o = self.dist2(*x as f64, *y as f64);
            }
            return;
        }
        out.fill(f32::INFINITY);
        for (ox, oy) in self.xs.iter().zip(self.ys).filter(|(x, _)| **x != PAD) {
            for ((x, y), o) in xs.iter().zip(ys).zip(out.iter_mut()) {
                let (dx, dy) = (ox - x, oy - y);
                let d = dx * dx + dy * dy;
                *o = if d < *o { d } else { *o };
            }
        }
    }
}

/// `sqrt(x^2 + y^2)`: `hypot` without its libm call (the values here are far from overflow).
#[inline]
fn len(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use vern_core::{Cell, GridGeometry};

    fn field_both_ways(grid: &Grid<f32>) -> (ObstacleField, ObstacleField) {
        let mut list = ObstacleField::default();
        list.build_with(grid, 50.0, None, |_, _| false).unwrap();
        let mut edt = ObstacleField::default();
        edt.build_with(grid, 50.0, None, |_, _| true).unwrap();
        (list, edt)
    }

    #[test]
    fn edt_matches_brute_force_within_half_a_diagonal() {
        let g = GridGeometry::centered(40, 30, 0.1).unwrap();
        let mut grid = Grid::new(g, 0.0f32);
        for (c, r) in [(3, 4), (20, 20), (39, 0), (10, 29), (25, 7)] {
            *grid.get_mut(Cell::new(c, r)).unwrap() = f32::INFINITY;
        }
        let (list, edt) = field_both_ways(&grid);
        let (list, edt) = (list.view(None), edt.view(None));
        for i in 0..g.len() {
            let p = g.cell_center(g.cell(i).unwrap()).unwrap();
            let (a, b) = (list.dist2(p.x, p.y).sqrt(), edt.dist2(p.x, p.y).sqrt());
            // At a cell centre the transform is exact before the conservative margin.
            assert!(
                (a - (b + 0.1 * core::f32::consts::FRAC_1_SQRT_2)).abs() < 1e-3 || b == 0.0,
                "{a} {b}"
            );
            assert!(b <= a + 1e-5);
        }
    }

    #[test]
    fn confirm_makes_the_transform_exact() {
        let g = GridGeometry::centered(40, 40, 0.1).unwrap();
        let mut grid = Grid::new(g, 0.0f32);
        for (c, r) in [(3, 4), (20, 20), (21, 20), (10, 29), (25, 7)] {
            *grid.get_mut(Cell::new(c, r)).unwrap() = f32::INFINITY;
        }
        let (list, edt) = field_both_ways(&grid);
        let (list, edt) = (list.view(None), edt.view(None));
        let r2 = 0.31f32 * 0.31;
        for k in 0..4000 {
            let (x, y) = (
                -2.0 + (k % 63) as f64 * 0.0637,
                -2.0 + (k / 63) as f64 * 0.0637,
            );
            let exact = list.dist2(x, y) <= r2;
            let fast = edt.dist2(x, y) <= r2 && edt.confirm(x, y, r2);
            assert_eq!(exact, fast, "({x}, {y})");
        }
    }

    #[test]
    fn far_and_non_finite_queries_never_panic() {
        let g = GridGeometry::centered(40, 40, 0.1).unwrap();
        let mut grid = Grid::new(g, 0.0f32);
        *grid.get_mut(Cell::new(3, 4)).unwrap() = f32::INFINITY;
        let (_, edt) = field_both_ways(&grid);
        let edt = edt.view(None);
        for (x, y) in [
            (f64::NEG_INFINITY, 0.0),
            (0.0, f64::INFINITY),
            (f64::NAN, -1e300),
            (-1e300, 1e300),
        ] {
            let d = edt.dist2(x, y);
            assert!(d >= 0.0 || d.is_nan());
            let _ = edt.confirm(x, y, 0.1);
        }
    }

    #[test]
    fn no_lethal_cell_is_infinitely_far() {
        let g = GridGeometry::centered(10, 10, 0.1).unwrap();
        let grid = Grid::new(g, 10.0f32);
        let (list, edt) = field_both_ways(&grid);
        let (list, edt) = (list.view(None), edt.view(None));
        assert_eq!(list.dist2(0.0, 0.0), f32::INFINITY);
        assert_eq!(edt.dist2(0.0, 0.0), f32::INFINITY);
    }

    #[test]
    fn nan_and_negative_costs_are_errors() {
        let g = GridGeometry::centered(4, 4, 0.1).unwrap();
        let mut grid = Grid::new(g, 0.0f32);
        grid.data_mut()[5] = f32::NAN;
        let mut f = ObstacleField::default();
        assert!(matches!(
            f.build(&grid, 50.0, 1, None),
            Err(PlannerError::InvalidCost { index: 5, .. })
        ));
        grid.data_mut()[5] = -1.0;
        assert!(f.build(&grid, 50.0, 1, None).is_err());
        // A lent field carries the same refusal.
        let lent = DistanceField::new(&grid, 50.0);
        assert!(matches!(
            f.build(&grid, 50.0, 1, Some(&lent)),
            Err(PlannerError::InvalidCost { index: 5, .. })
        ));
    }

    #[test]
    fn a_lent_field_answers_as_the_planners_own() {
        let g = GridGeometry::centered(40, 40, 0.1).unwrap();
        let mut grid = Grid::new(g, 0.0f32);
        for (c, r) in [(3, 4), (20, 20), (21, 20), (10, 29), (25, 7)] {
            *grid.get_mut(Cell::new(c, r)).unwrap() = f32::INFINITY;
        }
        let lent = DistanceField::new(&grid, 50.0);
        let other = DistanceField::new(&grid, 40.0);
        let mut own = ObstacleField::default();
        own.build_with(&grid, 50.0, None, |_, _| true).unwrap();
        let mut borrowed = ObstacleField::default();
        borrowed
            .build_with(&grid, 50.0, Some(&lent), |_, _| true)
            .unwrap();
        let mut refused = ObstacleField::default();
        refused
            .build_with(&grid, 50.0, Some(&other), |_, _| true)
            .unwrap();
        let (a, b, c) = (
            own.view(None),
            borrowed.view(Some(&lent)),
            refused.view(Some(&other)),
        );
        assert!(core::ptr::eq(b.field, &lent) && !core::ptr::eq(c.field, &other));
        for k in 0..2000 {
            let (x, y) = (-2.5 + (k % 47) as f64 * 0.11, -2.5 + (k / 47) as f64 * 0.11);
            assert_eq!(a.dist2(x, y), b.dist2(x, y));
            assert_eq!(a.dist2(x, y), c.dist2(x, y));
            assert_eq!(a.confirm(x, y, 0.09), b.confirm(x, y, 0.09));
            assert_eq!(a.exact_dist2(x, y, 0.4), b.exact_dist2(x, y, 0.4));
        }
    }
}
