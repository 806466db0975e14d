//! The obstacle height of a tile (VERN, Sec. V-B, Eq. 4, as `docs/design.md` reads it):
//! `h_i = mean(C_crit over the obstacle cells of Q^C_i) / 300 * pi / 2`, in `[0, pi/2]`.
//!
//! The obstacle cells are those with `C_low > 0`: the paper's "height of the obstacles in each
//! quadrant". A mean over every cell of the footprint would let free ground dilute a tree. A tile
//! whose footprint holds no obstacle cell has `h_i = 0`.

use core::f32::consts::FRAC_PI_2;

/// The largest value of `C_crit`.
pub const CRIT_MAX: f32 = 300.0;

/// `h_i` over the cells `cells` (row-major indices) of a footprint, from the `C_low` and
/// `C_crit` values of the grid. Indices past the end of either slice are skipped.
///
/// # Examples
/// ```
/// // Two obstacle cells at 300 and 100 and a free cell: mean 200 -> 200/300 * pi/2.
/// let low = [100.0, 100.0, 0.0];
/// let crit = [300.0, 100.0, 0.0];
/// let h = vern_costmap::tile_height(&low, &crit, &[0, 1, 2]);
/// assert!((h - std::f32::consts::FRAC_PI_3).abs() < 1e-6);
/// assert_eq!(vern_costmap::tile_height(&low, &crit, &[2]), 0.0);
/// ```
pub fn tile_height(low: &[f32], crit: &[f32], cells: &[u32]) -> f32 {
    let (mut sum, mut n) = (0.0f64, 0u32);
    for &i in cells {
        let i = i as usize;
        if let (Some(&l), Some(&c)) = (low.get(i), crit.get(i))
            && l > 0.0
        {
            sum += c as f64;
            n += 1;
        }
    }
    height_of_mean(sum, n)
}

/// `h` from a sum of `C_crit` over `n` obstacle cells; 0 when `n == 0`.
pub(crate) fn height_of_mean(sum: f64, n: u32) -> f32 {
    if n == 0 {
        return 0.0;
    }
    let mean = (sum / n as f64) as f32;
    (mean / CRIT_MAX).clamp(0.0, 1.0) * FRAC_PI_2
}
