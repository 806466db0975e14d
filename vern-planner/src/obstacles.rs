//! Distances from rollout states to the lethal cells of a cost map, built once per cycle.
//!
//! Two strategies, chosen by expected cost: with few lethal cells, a list of their centres
//! scanned for every query (exact, and the fastest for sparse maps such as PythonRobotics'
//! scenario); with many, the exact Euclidean distance transform of Felzenszwalb and
//! Huttenlocher (2012), one lookup a query, made conservative by half a cell's diagonal so that
//! a state it calls clear is clear of every lethal cell centre.

use vern_core::{Grid, GridGeometry};

use crate::error::{PlannerError, Result};

/// Lanes of the list scan.
const LANES: usize = 8;
/// The coordinate of padding entries, m: far from any map.
const PAD: f32 = 1e18;
/// Squared distances at or beyond this come from padding only.
const PAD_D2: f32 = 1e35;

/// "Far away", in squared cells: large but finite, so the transform never subtracts infinities.
const FAR: f32 = 1e20;

#[derive(Clone, Debug, Default)]
pub(crate) struct ObstacleField {
    use_edt: bool,
    geometry: Option<GridGeometry>,
    xs: Vec<f32>,
    ys: Vec<f32>,
    /// Squared distance to the nearest lethal cell centre, in cells^2, row-major.
    edt: Vec<f32>,
    /// Per cell, the squared lower bound (m^2) on the distance from any point of the cell to
    /// the nearest lethal cell centre: the transform less half a diagonal.
    lower: Vec<f32>,
    column: Vec<f32>,
    column_out: Vec<f32>,
    hull_v: Vec<usize>,
    hull_z: Vec<f32>,
}

impl ObstacleField {
    /// Reads the lethal cells of `grid` (at or above `threshold`, or `INFINITY`), checking that
    /// every value is a cost. `queries` is the expected number of distance queries this cycle.
    pub(crate) fn build(
        &mut self,
        grid: &Grid<f32>,
        threshold: f32,
        queries: usize,
    ) -> Result<usize> {
        self.build_with(grid, threshold, |lethal, cells| {
            lethal.saturating_mul(queries) > cells.saturating_mul(24)
        })
    }

    /// As [`ObstacleField::build`], with the strategy chosen by `use_edt(lethal, cells)`.
    fn build_with(
        &mut self,
        grid: &Grid<f32>,
        threshold: f32,
        use_edt: impl Fn(usize, usize) -> bool,
    ) -> Result<usize> {
        let g = *grid.geometry();
        self.xs.clear();
        self.ys.clear();
        let (ox, oy, res) = (g.origin().x, g.origin().y, g.resolution());
        let w = g.width();
        let data = grid.data();
        let ordinary = |v: f32| (v >= 0.0) & (v < threshold);
        for (c, chunk) in data.chunks(16).enumerate() {
            // Fast path: a chunk of free and ordinary cells (costs in [0, threshold)).
            if chunk.iter().fold(true, |a, &v| a & ordinary(v)) {
                continue;
            }
            for (k, &v) in chunk.iter().enumerate() {
                if ordinary(v) {
                    continue;
                }
                let i = c * 16 + k;
                if v.is_nan() || v < 0.0 {
                    return Err(PlannerError::InvalidCost { index: i, value: v });
                }
                self.xs.push((ox + ((i % w) as f64 + 0.5) * res) as f32);
                self.ys.push((oy + ((i / w) as f64 + 0.5) * res) as f32);
            }
        }
        self.geometry = Some(g);
        let lethal = self.xs.len();
        // Pad to whole lanes with cells far away, so the scan vectorises.
        while !self.xs.len().is_multiple_of(LANES) {
            self.xs.push(PAD);
            self.ys.push(PAD);
        }
        // Scanning the list costs about lethal x queries; the transform about 24 x cells.
        self.use_edt = use_edt(lethal, g.len());
        if self.use_edt {
            self.transform(&g);
        }
        Ok(lethal)
    }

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
        let Some(g) = &self.geometry else {
            return f32::INFINITY;
        };
        if let Some(i) = g.index_of(nalgebra::Point2::new(x, y)) {
            return self.lower[i];
        }
        // Off the map: from the nearest cell of the map, less the way to it.
        let res = g.resolution();
        let (col, row, cx, cy) = clamped_cell(g, x, y);
        let cells2 = self.edt[row * g.width() + col];
        if cells2 >= FAR {
            return f32::INFINITY;
        }
        let off = (len(x - cx, y - cy) - res * core::f64::consts::FRAC_1_SQRT_2).max(0.0);
        let d = ((cells2 as f64).sqrt() * res - res * core::f64::consts::FRAC_1_SQRT_2 - off)
            .max(0.0) as f32;
        d * d
    }

    /// `true` when a lethal cell centre lies within `sqrt(r2)` of `(x, y)`, given that
    /// [`ObstacleField::dist2`] returned at most `r2` there. The list is exact, so this only
    /// confirms; the transform is conservative by half a cell's diagonal, so in that band the
    /// cells around the point are looked at one by one.
    pub(crate) fn confirm(&self, x: f64, y: f64, r2: f32) -> bool {
        if !self.use_edt {
            return true;
        }
        let Some(g) = &self.geometry else {
            return false;
        };
        let res = g.resolution();
        let r = (r2.max(0.0) as f64).sqrt();
        let (col, row, cx, cy) = clamped_cell(g, x, y);
        let cells2 = self.edt[row * g.width() + col] as f64;
        // The nearest lethal to that cell's centre is a lethal cell within reach of the point.
        if cells2.sqrt() * res + len(x - cx, y - cy) <= r {
            return true;
        }
        self.lethal_d2_near(g, x, y, r).any(|d2| d2 <= r2)
    }

    /// The squared distances from `(x, y)` to the lethal cell centres of the square of cells
    /// within `reach` m (and a cell) of it, from the transform's zero cells.
    fn lethal_d2_near<'a>(
        &'a self,
        g: &'a GridGeometry,
        x: f64,
        y: f64,
        reach: f64,
    ) -> impl Iterator<Item = f32> + 'a {
        let res = g.resolution();
        let reach = (reach.max(0.0) / res).ceil().min(1e6) as i64 + 1;
        let (c0, r0) = (
            floor_i64((x - g.origin().x) / res),
            floor_i64((y - g.origin().y) / res),
        );
        let rows =
            r0.saturating_sub(reach).max(0)..=r0.saturating_add(reach).min(g.height() as i64 - 1);
        let cols =
            c0.saturating_sub(reach).max(0)..=c0.saturating_add(reach).min(g.width() as i64 - 1);
        rows.flat_map(move |row| cols.clone().map(move |col| (row as usize, col as usize)))
            .filter(|&(row, col)| self.edt[row * g.width() + col] == 0.0)
            .map(move |(row, col)| {
                let cx = g.origin().x + (col as f64 + 0.5) * res;
                let cy = g.origin().y + (row as f64 + 0.5) * res;
                let (dx, dy) = ((cx - x) as f32, (cy - y) as f32);
                dx * dx + dy * dy
            })
    }

    /// The exact squared distance from `(x, y)` to the nearest lethal cell centre when it is
    /// at most `limit` m; infinite when none is that near. [`ObstacleField::dist2`] with the
    /// distance transform is a lower bound only.
    pub(crate) fn exact_dist2(&self, x: f64, y: f64, limit: f64) -> f32 {
        if !self.use_edt {
            return self.dist2(x, y);
        }
        let Some(g) = &self.geometry else {
            return f32::INFINITY;
        };
        let best = self
            .lethal_d2_near(g, x, y, limit)
            .fold(f32::INFINITY, f32::min);
        if (best as f64) <= limit * limit {
            best
        } else {
            f32::INFINITY
        }
    }

    /// [`ObstacleField::dist2`] of every point `(xs[i], ys[i])`, into `out[i]`: the list scan
    /// runs obstacle by obstacle over all the points, so that it vectorises.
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
        for (ox, oy) in self.xs.iter().zip(&self.ys).filter(|(x, _)| **x != PAD) {
            for ((x, y), o) in xs.iter().zip(ys).zip(out.iter_mut()) {
                let (dx, dy) = (ox - x, oy - y);
                let d = dx * dx + dy * dy;
                *o = if d < *o { d } else { *o };
            }
        }
    }

    fn transform(&mut self, g: &GridGeometry) {
        let (w, h) = (g.width(), g.height());
        self.edt.clear();
        self.edt.resize(w * h, FAR);
        let (ox, oy, res) = (g.origin().x, g.origin().y, g.resolution());
        for (x, y) in self.xs.iter().zip(&self.ys).filter(|(x, _)| **x != PAD) {
            let col = ((*x as f64 - ox) / res) as usize;
            let row = ((*y as f64 - oy) / res) as usize;
            if let Some(v) = self.edt.get_mut(row * w + col) {
                *v = 0.0;
            }
        }
        let n = w.max(h);
        self.column.resize(n, 0.0);
        self.column_out.resize(n, 0.0);
        self.hull_v.resize(n, 0);
        self.hull_z.resize(n + 1, 0.0);
        // Columns first (along y), then rows (along x).
        for c in 0..w {
            for r in 0..h {
                self.column[r] = self.edt[r * w + c];
            }
            dt_1d(
                &self.column[..h],
                &mut self.column_out[..h],
                &mut self.hull_v,
                &mut self.hull_z,
            );
            for r in 0..h {
                self.edt[r * w + c] = self.column_out[r];
            }
        }
        for r in 0..h {
            self.column[..w].copy_from_slice(&self.edt[r * w..(r + 1) * w]);
            dt_1d(
                &self.column[..w],
                &mut self.column_out[..w],
                &mut self.hull_v,
                &mut self.hull_z,
            );
            self.edt[r * w..(r + 1) * w].copy_from_slice(&self.column_out[..w]);
        }
        let half = (res * core::f64::consts::FRAC_1_SQRT_2) as f32;
        let res = res as f32;
        self.lower.clear();
        self.lower.extend(self.edt.iter().map(|&c2| {
            if c2 >= FAR {
                f32::INFINITY
            } else {
                let d = (c2.sqrt() * res - half).max(0.0);
                d * d
            }
        }));
    }
}

/// `sqrt(x^2 + y^2)`: `hypot` without its libm call (the values here are far from overflow).
#[inline]
fn len(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// `floor(v)` as `i64` without a libm call; NaN and huge values saturate, which the callers
/// clamp.
#[inline]
fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    // At i64::MIN (v = -inf or huge) the subtraction must not overflow.
    t.saturating_sub(((t as f64) > v) as i64)
}

/// The cell of `(x, y)`, clamped onto the map, and that cell's centre.
fn clamped_cell(g: &GridGeometry, x: f64, y: f64) -> (usize, usize, f64, f64) {
    let res = g.resolution();
    // NaN floors to 0 and huge values saturate; both are clamped onto the map.
    let col = floor_i64((x - g.origin().x) / res).clamp(0, g.width() as i64 - 1) as usize;
    let row = floor_i64((y - g.origin().y) / res).clamp(0, g.height() as i64 - 1) as usize;
    let cx = g.origin().x + (col as f64 + 0.5) * res;
    let cy = g.origin().y + (row as f64 + 0.5) * res;
    (col, row, cx, cy)
}

/// The 1D squared distance transform of `f` (lower envelope of parabolas), into `d`.
fn dt_1d(f: &[f32], d: &mut [f32], v: &mut [usize], z: &mut [f32]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f32::NEG_INFINITY;
    z[1] = f32::INFINITY;
    for q in 1..n {
        let fq = f[q] + (q * q) as f32;
        loop {
            let p = v[k];
            let s = (fq - (f[p] + (p * p) as f32)) / (2.0 * (q as f32 - p as f32));
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            if s <= z[k] {
                // k == 0 and the new parabola dominates from the start.
                v[0] = q;
                z[0] = f32::NEG_INFINITY;
                z[1] = f32::INFINITY;
                break;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f32::INFINITY;
            break;
        }
    }
    k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f32 {
            k += 1;
        }
        let p = v[k];
        let dq = q as f32 - p as f32;
        *out = (dq * dq + f[p]).min(FAR);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vern_core::Cell;

    fn field_both_ways(grid: &Grid<f32>) -> (ObstacleField, ObstacleField) {
        let mut list = ObstacleField::default();
        list.build_with(grid, 50.0, |_, _| false).unwrap();
        let mut edt = ObstacleField::default();
        edt.build_with(grid, 50.0, |_, _| true).unwrap();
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
        assert_eq!(floor_i64(f64::NEG_INFINITY), i64::MIN);
        assert_eq!(floor_i64(-2.5), -3);
    }

    #[test]
    fn no_lethal_cell_is_infinitely_far() {
        let g = GridGeometry::centered(10, 10, 0.1).unwrap();
        let grid = Grid::new(g, 10.0f32);
        let (list, edt) = field_both_ways(&grid);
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
            f.build(&grid, 50.0, 1),
            Err(PlannerError::InvalidCost { index: 5, .. })
        ));
        grid.data_mut()[5] = -1.0;
        assert!(f.build(&grid, 50.0, 1).is_err());
    }
}
