//! Helpers shared by the planner's tests (included with `mod common;`).
#![allow(dead_code)]

use vern_core::*;

/// The round robot the default planner config was written for: 0.35 m, 5 cm of clearance.
pub fn round_body() -> Body {
    Body {
        margin: 0.05,
        ..Body::circle(0.35)
    }
}

/// An egocentric grid of `side x side` cells of `res` m, all `fill`.
pub fn grid(side: usize, res: f64, fill: f32) -> Grid<f32> {
    Grid::new(GridGeometry::centered(side, side, res).unwrap(), fill)
}

/// Rasterises odom-frame obstacle cells (centres, m) into the egocentric grid of `pose`.
pub fn rasterise(
    costmap: &mut Grid<f32>,
    pose: Pose2<Odom>,
    points: &[(f64, f64)],
    fill: f32,
    value: f32,
) {
    costmap.fill(fill);
    let to_c = pose.frame_to_costmap();
    let g = *costmap.geometry();
    for &(x, y) in points {
        let p = to_c.apply(Point2::new(x, y));
        if let Some(c) = g.cell_of(p.coords()) {
            *costmap.get_mut(c).unwrap() = value;
        }
    }
}

/// A straight wall at `x` from `y0` to `y1`, every `res` m, in odom.
pub fn wall(x: f64, y0: f64, y1: f64, res: f64) -> Vec<(f64, f64)> {
    let n = ((y1 - y0) / res).round() as usize;
    (0..=n).map(|k| (x, y0 + k as f64 * res)).collect()
}

/// The lethal threshold of vern-costmap's default clear() weights: the one VERN plans with.
pub fn lethal() -> f32 {
    vern_costmap::ClearWeights::default().lethal_threshold()
}
