//! The distance from every cell of a cost map to its nearest lethal cell, computed once a cycle
//! and read by every part that asks how far the lethal cells are.

use nalgebra::Point2;

use crate::grid::{Grid, GridGeometry};

/// "Far away", in squared cells: large but finite, so the transform never subtracts infinities.
const FAR: f32 = 1e20;

/// Relative slack of [`DistanceField::reach_cells2`]: a cell centre whose distance equals the
/// radius up to rounding (`0.3 / 0.05` is `5.999...` in binary) counts as within it.
const REACH_SLACK: f64 = 1e-9;

/// The exact squared distance, in cells, from the centre of every cell of a cost map to the
/// centre of its nearest lethal cell (the Euclidean distance transform of Felzenszwalb and
/// Huttenlocher, 2012), with the lethal cells themselves.
///
/// A cell is lethal when its cost is at or above the field's threshold (`INFINITY` always is)
/// or NaN. Distances between cell centres are whole numbers of squared cells, held exactly
/// (in `f32`, so up to 4096 cells: 200 m at 5 cm), so every reader that asks "is this cell within `r` of a lethal one" with
/// [`DistanceField::within`] gets the same answer: vern-nav's `Navigator` builds one field a
/// cycle over the planner's map and lends it to the planner, the guide path and the recovery.
///
/// # Examples
/// ```
/// use vern_core::{DistanceField, Grid, GridGeometry};
/// let g = GridGeometry::centered(20, 20, 0.1)?;
/// let mut costmap = Grid::new(g, 10.0f32);
/// costmap.data_mut()[g.index(vern_core::Cell::new(5, 5)).unwrap()] = f32::INFINITY;
/// let field = DistanceField::new(&costmap, 50.0);
/// let three_right = g.index(vern_core::Cell::new(8, 5)).unwrap();
/// assert_eq!(field.cells2(three_right), 9.0);
/// assert!(field.within(three_right, 0.3) && !field.within(three_right, 0.29));
/// assert_eq!(field.lethal_cells(), &[g.index(vern_core::Cell::new(5, 5)).unwrap()]);
/// # Ok::<(), vern_core::Error>(())
/// ```
#[derive(Clone, Debug, Default)]
pub struct DistanceField {
    geometry: Option<GridGeometry>,
    threshold: f32,
    /// The lethal cells, row-major indices in order.
    lethal: Vec<usize>,
    /// The first cell whose cost is NaN or negative, and that cost.
    invalid: Option<(usize, f32)>,
    /// Squared distance to the nearest lethal cell centre, cells^2 (`FAR`: none), row-major.
    cells2: Vec<f32>,
    /// Per cell, the squared lower bound (m^2) on the distance from any point of the cell to the
    /// nearest lethal cell centre: the transform less half a diagonal.
    lower: Vec<f32>,
    column: Vec<f32>,
    column_out: Vec<f32>,
    hull_v: Vec<usize>,
    hull_z: Vec<f32>,
}

impl DistanceField {
    /// The field of `costmap` with cells at or above `threshold` lethal.
    pub fn new(costmap: &Grid<f32>, threshold: f32) -> Self {
        let mut field = Self::default();
        field.build(costmap, threshold);
        field
    }

    /// Rebuilds the field for `costmap` with cells at or above `threshold` lethal, reusing its
    /// buffers (a steady cycle allocates nothing). NaN cells are lethal; NaN and negative costs
    /// are also recorded ([`DistanceField::invalid`]) for a reader that refuses them.
    pub fn build(&mut self, costmap: &Grid<f32>, threshold: f32) {
        let g = *costmap.geometry();
        self.geometry = Some(g);
        self.threshold = threshold;
        self.invalid = Self::find_lethal(costmap, threshold, &mut self.lethal);
        self.transform(&g);
    }

    /// Replaces `out` with the lethal cells of `costmap` at `threshold` (at or above it, or
    /// NaN), row-major indices in order; returns the first cell whose cost is NaN or negative,
    /// and that cost. What [`DistanceField::build`] reads, for a reader that needs the cells
    /// alone.
    pub fn find_lethal(
        costmap: &Grid<f32>,
        threshold: f32,
        out: &mut Vec<usize>,
    ) -> Option<(usize, f32)> {
        out.clear();
        let mut invalid = None;
        let ordinary = |v: f32| (v >= 0.0) & (v < threshold);
        for (c, chunk) in costmap.data().chunks(16).enumerate() {
            // Fast path: a chunk of free and ordinary cells (costs in [0, threshold)).
            if chunk.iter().fold(true, |a, &v| a & ordinary(v)) {
                continue;
            }
            for (k, &v) in chunk.iter().enumerate() {
                if ordinary(v) {
                    continue;
                }
                let i = c * 16 + k;
                if (v.is_nan() || v < 0.0) && invalid.is_none() {
                    invalid = Some((i, v));
                }
                if v.is_nan() || v >= threshold {
                    out.push(i);
                }
            }
        }
        invalid
    }

    /// The geometry of the cost map it was built for; `None` before the first build.
    pub fn geometry(&self) -> Option<&GridGeometry> {
        self.geometry.as_ref()
    }

    /// The threshold it was built with: cells at or above it are lethal.
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// `true` when it was built for a cost map of `geometry` with `threshold`. What the cells
    /// held is not checked: a caller lends a field only with the map it was built from.
    pub fn fits(&self, geometry: &GridGeometry, threshold: f32) -> bool {
        self.geometry.as_ref() == Some(geometry) && self.threshold.to_bits() == threshold.to_bits()
    }

    /// The lethal cells, row-major indices in increasing order.
    pub fn lethal_cells(&self) -> &[usize] {
        &self.lethal
    }

    /// The first cell (row-major) whose cost was NaN or negative, and that cost.
    pub fn invalid(&self) -> Option<(usize, f32)> {
        self.invalid
    }

    /// `true` when cell `index` is lethal (`false` off the map).
    #[inline]
    pub fn is_lethal(&self, index: usize) -> bool {
        self.cells2.get(index) == Some(&0.0)
    }

    /// The squared distance, in cells, from the centre of cell `index` to the centre of the
    /// nearest lethal cell: a whole number, exact; `INFINITY` with no lethal cell or off the
    /// map.
    #[inline]
    pub fn cells2(&self, index: usize) -> f32 {
        match self.cells2.get(index) {
            Some(&c2) if c2 < FAR => c2,
            _ => f32::INFINITY,
        }
    }

    /// The distance, m, from the centre of cell `index` to the centre of the nearest lethal
    /// cell (`INFINITY` with none or off the map).
    pub fn distance(&self, index: usize) -> f64 {
        let res = self.geometry.map_or(0.0, |g| g.resolution());
        (self.cells2(index) as f64).sqrt() * res
    }

    /// The bound [`DistanceField::within`] compares [`DistanceField::cells2`] with for a
    /// radius of `r` m: `(r / resolution)^2`, a hair more so that a centre exactly `r` away
    /// (up to rounding) is within. Readers that test many cells take it once.
    pub fn reach_cells2(&self, r: f64) -> f64 {
        let res = self.geometry.map_or(1.0, |g| g.resolution());
        let q = r.max(0.0) / res;
        q * q * (1.0 + REACH_SLACK)
    }

    /// `true` when the centre of cell `index` lies within `r` m of a lethal cell's centre
    /// (`r = 0`: the cell is lethal); `false` off the map.
    #[inline]
    pub fn within(&self, index: usize, r: f64) -> bool {
        (self.cells2(index) as f64) <= self.reach_cells2(r)
    }

    /// A lower bound on the squared distance (m^2) from any point of cell `index` to the nearest
    /// lethal cell centre: the distance from its centre less half the cell's diagonal;
    /// `INFINITY` with no lethal cell or off the map.
    #[inline]
    pub fn lower_bound2(&self, index: usize) -> f32 {
        self.lower.get(index).copied().unwrap_or(f32::INFINITY)
    }

    /// The centres of the lethal cells in the square of cells within `reach` m (and a cell) of
    /// `(x, y)`, m, row by row.
    pub fn lethal_near(&self, x: f64, y: f64, reach: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let g = self.geometry.unwrap_or_default();
        let res = g.resolution();
        let reach = if self.geometry.is_some() {
            (reach.max(0.0) / res).ceil().min(1e6) as i64 + 1
        } else {
            -1
        };
        let (c0, r0) = (
            floor_i64((x - g.origin().x) / res),
            floor_i64((y - g.origin().y) / res),
        );
        let rows =
            r0.saturating_sub(reach).max(0)..=r0.saturating_add(reach).min(g.height() as i64 - 1);
        let cols =
            c0.saturating_sub(reach).max(0)..=c0.saturating_add(reach).min(g.width() as i64 - 1);
        let w = g.width();
        rows.flat_map(move |row| cols.clone().map(move |col| (row as usize, col as usize)))
            .filter(move |&(row, col)| self.cells2[row * w + col] == 0.0)
            .map(move |(row, col)| {
                (
                    g.origin().x + (col as f64 + 0.5) * res,
                    g.origin().y + (row as f64 + 0.5) * res,
                )
            })
    }

    /// The distance, m, from `at` to the nearest lethal cell centre when that is at most
    /// `up_to` m; `None` when none is that near.
    pub fn nearest_within(&self, at: Point2<f64>, up_to: f64) -> Option<f64> {
        self.lethal_near(at.x, at.y, up_to)
            .map(|(cx, cy)| (cx - at.x).hypot(cy - at.y))
            .filter(|&d| d <= up_to)
            .min_by(f64::total_cmp)
    }

    /// The squared distance, in cells, from the centre of the cell nearest `(x, y)` on the map
    /// to its nearest lethal cell, with that cell's column, row and centre: what a query off
    /// the map starts from.
    pub fn clamped(&self, x: f64, y: f64) -> Option<(f32, usize, usize, Point2<f64>)> {
        let g = self.geometry.as_ref()?;
        let res = g.resolution();
        // NaN floors to 0 and huge values saturate; both are clamped onto the map.
        let col = floor_i64((x - g.origin().x) / res).clamp(0, g.width() as i64 - 1) as usize;
        let row = floor_i64((y - g.origin().y) / res).clamp(0, g.height() as i64 - 1) as usize;
        let centre = Point2::new(
            g.origin().x + (col as f64 + 0.5) * res,
            g.origin().y + (row as f64 + 0.5) * res,
        );
        Some((self.cells2(row * g.width() + col), col, row, centre))
    }

    fn transform(&mut self, g: &GridGeometry) {
        let (w, h) = (g.width(), g.height());
        self.cells2.clear();
        self.cells2.resize(w * h, FAR);
        for &i in &self.lethal {
            self.cells2[i] = 0.0;
        }
        let n = w.max(h);
        self.column.resize(n, 0.0);
        self.column_out.resize(n, 0.0);
        self.hull_v.resize(n, 0);
        self.hull_z.resize(n + 1, 0.0);
        // Along the columns (y): the distance in cells to the nearest lethal cell of the
        // column, by a sweep up and one down over whole rows at a time (Meijster et al.'s
        // first phase), then squared; `NONE` where the column has none.
        const NONE: f32 = 1e9;
        for v in self.cells2.iter_mut() {
            *v = if *v == 0.0 { 0.0 } else { NONE };
        }
        for r in 1..h {
            let (done, rest) = self.cells2.split_at_mut(r * w);
            let below = &done[(r - 1) * w..];
            for (v, b) in rest[..w].iter_mut().zip(below) {
                *v = v.min(b + 1.0);
            }
        }
        for r in (0..h.saturating_sub(1)).rev() {
            let (head, above) = self.cells2.split_at_mut((r + 1) * w);
            for (v, a) in head[r * w..].iter_mut().zip(&above[..w]) {
                *v = v.min(a + 1.0);
            }
        }
        for v in self.cells2.iter_mut() {
            *v = if *v >= NONE * 0.5 { FAR } else { *v * *v };
        }
        // Along the rows (x): the lower envelope of the columns' parabolas.
        for r in 0..h {
            self.column[..w].copy_from_slice(&self.cells2[r * w..(r + 1) * w]);
            dt_1d(
                &self.column[..w],
                &mut self.column_out[..w],
                &mut self.hull_v,
                &mut self.hull_z,
            );
            self.cells2[r * w..(r + 1) * w].copy_from_slice(&self.column_out[..w]);
        }
        let half = (g.resolution() * core::f64::consts::FRAC_1_SQRT_2) as f32;
        let res = g.resolution() as f32;
        self.lower.clear();
        self.lower.extend(self.cells2.iter().map(|&c2| {
            if c2 >= FAR {
                f32::INFINITY
            } else {
                let d = (c2.sqrt() * res - half).max(0.0);
                d * d
            }
        }));
    }
}

/// `floor(v)` as `i64` without a libm call; NaN and huge values saturate, which the callers
/// clamp.
#[inline]
pub(crate) fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    // At i64::MIN (v = -inf or huge) the subtraction must not overflow.
    t.saturating_sub(((t as f64) > v) as i64)
}

/// The 1D squared distance transform of `f` (lower envelope of parabolas), into `d`. Entries at
/// `FAR` raise no parabola: a column with no lethal cell is passed over at the cost of a scan.
fn dt_1d(f: &[f32], d: &mut [f32], v: &mut [usize], z: &mut [f32]) {
    let n = f.len();
    // `k` counts the parabolas of the envelope so far (the last is `v[k - 1]`).
    let mut k = 0usize;
    for q in 0..n {
        if f[q] >= FAR {
            continue;
        }
        if k == 0 {
            v[0] = q;
            z[0] = f32::NEG_INFINITY;
            z[1] = f32::INFINITY;
            k = 1;
            continue;
        }
        let fq = f[q] + (q * q) as f32;
        loop {
            let p = v[k - 1];
            let s = (fq - (f[p] + (p * p) as f32)) / (2.0 * (q as f32 - p as f32));
            if s <= z[k - 1] && k > 1 {
                k -= 1;
                continue;
            }
            if s <= z[k - 1] {
                // The new parabola dominates from the start.
                v[0] = q;
                z[0] = f32::NEG_INFINITY;
                z[1] = f32::INFINITY;
                break;
            }
            v[k] = q;
            z[k] = s;
            z[k + 1] = f32::INFINITY;
            k += 1;
            break;
        }
    }
    if k == 0 {
        d.fill(FAR);
        return;
    }
    let mut j = 0usize;
    for (q, out) in d.iter_mut().enumerate() {
        while z[j + 1] < q as f32 {
            j += 1;
        }
        let p = v[j];
        let dq = q as f32 - p as f32;
        *out = (dq * dq + f[p]).min(FAR);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Cell;

    fn brute_cells2(g: &GridGeometry, lethal: &[usize], i: usize) -> f32 {
        let (c, r) = ((i % g.width()) as i64, (i / g.width()) as i64);
        lethal
            .iter()
            .map(|&j| {
                let (lc, lr) = ((j % g.width()) as i64, (j / g.width()) as i64);
                ((c - lc).pow(2) + (r - lr).pow(2)) as f32
            })
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn the_transform_is_exact_at_every_cell_centre() {
        let g = GridGeometry::centered(37, 23, 0.05).unwrap();
        let mut grid = Grid::new(g, 10.0f32);
        for (c, r) in [(3, 4), (20, 20), (36, 0), (10, 22), (25, 7), (26, 7)] {
            *grid.get_mut(Cell::new(c, r)).unwrap() = 100.0;
        }
        grid.data_mut()[100] = f32::NAN;
        let field = DistanceField::new(&grid, 50.0);
        assert_eq!(field.invalid().map(|(i, _)| i), Some(100));
        assert_eq!(field.lethal_cells().len(), 7);
        for i in 0..g.len() {
            assert_eq!(
                field.cells2(i),
                brute_cells2(&g, field.lethal_cells(), i),
                "{i}"
            );
            assert_eq!(field.is_lethal(i), field.lethal_cells().contains(&i));
        }
    }

    #[test]
    fn the_transform_is_exact_on_random_maps_sparse_and_dense() {
        let g = GridGeometry::centered(31, 17, 0.1).unwrap();
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut field = DistanceField::default();
        for density in [0u64, 1, 3, 10, 40, 90] {
            let mut grid = Grid::new(g, 0.0f32);
            for v in grid.data_mut() {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                if (state >> 33) % 100 < density {
                    *v = f32::INFINITY;
                }
            }
            field.build(&grid, 50.0);
            for i in 0..g.len() {
                let want = brute_cells2(&g, field.lethal_cells(), i);
                assert_eq!(field.cells2(i), want, "density {density}, cell {i}");
            }
        }
    }

    #[test]
    fn within_counts_a_centre_at_the_radius_whatever_the_rounding() {
        let g = GridGeometry::centered(40, 40, 0.05).unwrap();
        let mut grid = Grid::new(g, 0.0f32);
        let at = g.index(Cell::new(20, 20)).unwrap();
        grid.data_mut()[at] = f32::INFINITY;
        let field = DistanceField::new(&grid, 50.0);
        // Six cells to the right: 0.3 m, though 0.3 / 0.05 rounds below 6.
        let six = g.index(Cell::new(26, 20)).unwrap();
        assert!(field.within(six, 0.3));
        assert!(!field.within(six, 0.2999));
        assert!(field.within(at, 0.0));
        assert!(!field.within(six, 0.0));
        assert!(!field.within(usize::MAX, 1e9));
        assert!((field.distance(six) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn nearest_within_is_exact_and_bounded() {
        let g = GridGeometry::centered(40, 40, 0.1).unwrap();
        let mut grid = Grid::new(g, 0.0f32);
        *grid.get_mut(Cell::new(25, 20)).unwrap() = f32::INFINITY; // centre (0.55, 0.05)
        let field = DistanceField::new(&grid, 50.0);
        let d = field.nearest_within(Point2::new(0.0, 0.0), 1.0).unwrap();
        assert!((d - 0.55f64.hypot(0.05)).abs() < 1e-12, "{d}");
        assert_eq!(field.nearest_within(Point2::new(0.0, 0.0), 0.5), None);
        assert_eq!(field.nearest_within(Point2::new(f64::NAN, 0.0), 0.5), None);
        assert_eq!(
            DistanceField::default().nearest_within(Point2::origin(), 1.0),
            None
        );
    }

    #[test]
    fn a_map_without_lethal_cells_is_infinitely_far_and_fits_its_own_geometry() {
        let g = GridGeometry::centered(10, 10, 0.1).unwrap();
        let field = DistanceField::new(&Grid::new(g, 10.0f32), 50.0);
        assert_eq!(field.cells2(0), f32::INFINITY);
        assert_eq!(field.lower_bound2(0), f32::INFINITY);
        assert!(field.fits(&g, 50.0));
        assert!(!field.fits(&g, 40.0));
        assert!(!field.fits(&GridGeometry::centered(10, 11, 0.1).unwrap(), 50.0));
        assert_eq!(floor_i64(f64::NEG_INFINITY), i64::MIN);
        assert_eq!(floor_i64(-2.5), -3);
    }
}
