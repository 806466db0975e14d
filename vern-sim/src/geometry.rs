//! Planar shapes of grass patches and the ray queries that the sensors need.

/// The ground footprint of a grass patch, in the world frame (m, rad).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A disc.
    Circle {
        /// Centre.
        at: [f64; 2],
        /// Radius, m.
        radius: f64,
    },
    /// An ellipse with semi-axes `radii`, the first along the direction `yaw`.
    Ellipse {
        /// Centre.
        at: [f64; 2],
        /// Semi-axes, m.
        radii: [f64; 2],
        /// Heading of the first semi-axis, rad.
        yaw: f64,
    },
    /// A simple polygon (convex or not), vertices in order.
    Polygon(Vec<[f64; 2]>),
}

impl Shape {
    /// `true` when `(x, y)` lies inside (even-odd rule for polygons).
    ///
    /// # Examples
    /// ```
    /// use vern_sim::Shape;
    /// let tri = Shape::Polygon(vec![[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]]);
    /// assert!(tri.contains(0.5, 0.5));
    /// assert!(!tri.contains(1.5, 1.5));
    /// ```
    pub fn contains(&self, x: f64, y: f64) -> bool {
        match self {
            Shape::Circle { at, radius } => {
                let (dx, dy) = (x - at[0], y - at[1]);
                dx * dx + dy * dy <= radius * radius
            }
            Shape::Ellipse { at, radii, yaw } => {
                let (s, c) = yaw.sin_cos();
                let (dx, dy) = (x - at[0], y - at[1]);
                let (u, v) = ((c * dx + s * dy) / radii[0], (-s * dx + c * dy) / radii[1]);
                u * u + v * v <= 1.0
            }
            Shape::Polygon(pts) => {
                let mut inside = false;
                let n = pts.len();
                for i in 0..n {
                    let (a, b) = (pts[i], pts[(i + n - 1) % n]);
                    if (a[1] > y) != (b[1] > y) {
                        let xc = a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                        if x < xc {
                            inside = !inside;
                        }
                    }
                }
                inside
            }
        }
    }

    /// A circle `(centre, radius)` that contains the shape.
    pub fn bounding_circle(&self) -> ([f64; 2], f64) {
        match self {
            Shape::Circle { at, radius } => (*at, *radius),
            Shape::Ellipse { at, radii, .. } => (*at, radii[0].max(radii[1])),
            Shape::Polygon(pts) => {
                let n = pts.len().max(1) as f64;
                let cx = pts.iter().map(|p| p[0]).sum::<f64>() / n;
                let cy = pts.iter().map(|p| p[1]).sum::<f64>() / n;
                let r = pts
                    .iter()
                    .map(|p| (p[0] - cx).hypot(p[1] - cy))
                    .fold(0.0, f64::max);
                ([cx, cy], r)
            }
        }
    }

    /// The area, m^2.
    pub fn area(&self) -> f64 {
        match self {
            Shape::Circle { radius, .. } => core::f64::consts::PI * radius * radius,
            Shape::Ellipse { radii, .. } => core::f64::consts::PI * radii[0] * radii[1],
            Shape::Polygon(pts) => {
                let n = pts.len();
                let twice: f64 = (0..n)
                    .map(|i| {
                        let (a, b) = (pts[i], pts[(i + 1) % n]);
                        a[0] * b[1] - b[0] * a[1]
                    })
                    .sum();
                twice.abs() / 2.0
            }
        }
    }

    /// Appends to `out` the parameter intervals `(t0, t1)`, `t0 < t1`, over which the line
    /// `o + t d` (any `t`) is inside the shape, in increasing order. `scratch` is reused
    /// working memory.
    pub(crate) fn line_intervals(
        &self,
        o: [f64; 2],
        d: [f64; 2],
        scratch: &mut Vec<f64>,
        out: &mut Vec<(f64, f64)>,
    ) {
        match self {
            Shape::Circle { at, radius } => {
                if let Some(iv) = circle_interval(o, d, *at, *radius) {
                    out.push(iv);
                }
            }
            Shape::Ellipse { at, radii, yaw } => {
                let (s, c) = yaw.sin_cos();
                let (px, py) = (o[0] - at[0], o[1] - at[1]);
                let o2 = [(c * px + s * py) / radii[0], (-s * px + c * py) / radii[1]];
                let d2 = [
                    (c * d[0] + s * d[1]) / radii[0],
                    (-s * d[0] + c * d[1]) / radii[1],
                ];
                if let Some(iv) = circle_interval(o2, d2, [0.0, 0.0], 1.0) {
                    out.push(iv);
                }
            }
            Shape::Polygon(pts) => {
                scratch.clear();
                let n = pts.len();
                for i in 0..n {
                    let (a, b) = (pts[i], pts[(i + 1) % n]);
                    let e = [b[0] - a[0], b[1] - a[1]];
                    let denom = d[0] * e[1] - d[1] * e[0];
                    if denom.abs() < 1e-15 {
                        continue;
                    }
                    let w = [a[0] - o[0], a[1] - o[1]];
                    let t = (w[0] * e[1] - w[1] * e[0]) / denom;
                    let s = (w[0] * d[1] - w[1] * d[0]) / denom;
                    if (0.0..1.0).contains(&s) {
                        scratch.push(t);
                    }
                }
                scratch.sort_by(f64::total_cmp);
                for pair in scratch.chunks_exact(2) {
                    if pair[1] > pair[0] {
                        out.push((pair[0], pair[1]));
                    }
                }
            }
        }
    }
}

/// The interval of `t` over which `o + t d` lies in the disc `(c, r)`.
#[inline]
pub(crate) fn circle_interval(o: [f64; 2], d: [f64; 2], c: [f64; 2], r: f64) -> Option<(f64, f64)> {
    let a = d[0] * d[0] + d[1] * d[1];
    if a < 1e-18 {
        return None;
    }
    let (px, py) = (o[0] - c[0], o[1] - c[1]);
    let b = px * d[0] + py * d[1];
    let cc = px * px + py * py - r * r;
    let disc = b * b - a * cc;
    if disc <= 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some(((-b - s) / a, (-b + s) / a))
}

/// Clips `(t0, t1)` of the ray `o + t d` to `z_lo <= z <= z_hi` and `t >= 0`.
#[inline]
pub(crate) fn clip_slab(
    (mut t0, mut t1): (f64, f64),
    oz: f64,
    dz: f64,
    z_lo: f64,
    z_hi: f64,
) -> Option<(f64, f64)> {
    if dz.abs() < 1e-12 {
        if oz < z_lo || oz > z_hi {
            return None;
        }
    } else {
        let (a, b) = ((z_lo - oz) / dz, (z_hi - oz) / dz);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    t0 = t0.max(0.0);
    (t0 < t1).then_some((t0, t1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygon_intervals_of_a_concave_shape() {
        // A U shape: the line y = 1.5 crosses both arms.
        let u = Shape::Polygon(vec![
            [0.0, 0.0],
            [3.0, 0.0],
            [3.0, 2.0],
            [2.0, 2.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.0, 2.0],
        ]);
        let (mut s, mut out) = (Vec::new(), Vec::new());
        u.line_intervals([-1.0, 1.5], [1.0, 0.0], &mut s, &mut out);
        assert_eq!(out, vec![(1.0, 2.0), (3.0, 4.0)]);
        assert!(u.contains(0.5, 1.5) && !u.contains(1.5, 1.5));
        assert!((u.area() - 5.0).abs() < 1e-12);
    }

    #[test]
    fn ellipse_interval_along_its_axis() {
        let e = Shape::Ellipse {
            at: [1.0, 0.0],
            radii: [2.0, 0.5],
            yaw: 0.0,
        };
        let (mut s, mut out) = (Vec::new(), Vec::new());
        e.line_intervals([-5.0, 0.0], [1.0, 0.0], &mut s, &mut out);
        assert_eq!(out.len(), 1);
        assert!((out[0].0 - 4.0).abs() < 1e-12 && (out[0].1 - 8.0).abs() < 1e-12);
        assert!(e.contains(2.9, 0.0) && !e.contains(1.0, 0.6));
    }

    #[test]
    fn slab_clip() {
        // A ray going down from z = 1 at 45 degrees leaves the slab z <= 0.5 never; it enters
        // at t = 0.5 / |dz|.
        let iv = clip_slab((0.0, 10.0), 1.0, -1.0, 0.0, 0.5).unwrap();
        assert!((iv.0 - 0.5).abs() < 1e-12 && (iv.1 - 1.0).abs() < 1e-12);
        assert!(clip_slab((0.0, 10.0), 1.0, 0.0, 0.0, 0.5).is_none());
    }
}
