//! The ground-plane homography of a pinhole camera (VERN, Sec. V-B, "Homography").
//!
//! For a camera with calibration `K`, rotation `R` (optical -> robot) and position `t` in the
//! robot frame, a ground point `(x, y, 0)` projects to the pixel
//! `[u, v, 1] ~ G [x, y, 1]` with `G = K [R^T e1 | R^T e2 | -R^T t]`, and `H = G^-1` maps a
//! pixel back to the ground. The third component of `G [x, y, 1]` is the point's depth along
//! the optical axis, so its sign tells whether the point is in front of the camera; a pixel's
//! ray points below the horizon exactly when its z component in the robot frame is negative.

use nalgebra::{Matrix3, Point2, RowVector3, Vector3};

use crate::camera::Camera;

/// The homography between the image and the ground plane `z = 0` of the robot frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography {
    /// Pixel -> ground.
    h: Matrix3<f64>,
    /// Ground -> pixel.
    g: Matrix3<f64>,
    /// The z component (robot frame) of a pixel's ray, as a linear function of `[u, v, 1]`.
    ray_z: RowVector3<f64>,
    /// The pixel scale of `ray_z`, so that "below the horizon" has a tolerance in pixels.
    ray_z_scale: f64,
}

impl Homography {
    /// The homography of `camera`.
    pub fn from_camera(camera: &Camera) -> Self {
        let k = camera.intrinsics().matrix();
        let r = camera.pose().rotation.to_rotation_matrix().into_inner();
        let t = camera.pose().translation.vector;
        let rt = r.transpose();
        let g = k * Matrix3::from_columns(&[
            rt.column(0).into_owned(),
            rt.column(1).into_owned(),
            -(rt * t),
        ]);
        // The camera is above the ground (checked by `Camera::new`), so G is invertible.
        let h = g.try_inverse().unwrap_or_else(Matrix3::zeros);
        let k_inv = k.try_inverse().unwrap_or_else(Matrix3::zeros);
        let ray_z = (r * k_inv).row(2).into_owned();
        let ray_z_scale = ray_z[0].hypot(ray_z[1]).max(f64::MIN_POSITIVE);
        Self {
            h,
            g,
            ray_z,
            ray_z_scale,
        }
    }

    /// The pixel -> ground matrix `H`.
    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.h
    }

    /// The ground point `(x, y)` (robot frame, m) seen at pixel `(u, v)`; `None` at or above the
    /// horizon (the pixel's ray never meets the ground ahead) or for a non-finite pixel.
    ///
    /// # Examples
    /// ```
    /// let h = vern_costmap::Camera::default().homography();
    /// assert!(h.map(320.0, 479.0).is_some()); // the bottom row sees the ground
    /// assert!(h.map(320.0, 0.0).is_none()); // the top row is above the horizon
    /// ```
    pub fn map(&self, u: f64, v: f64) -> Option<Point2<f64>> {
        let p = Vector3::new(u, v, 1.0);
        // Strictly below the horizon, by a thousandth of a pixel.
        let below = self.ray_z.dot(&p.transpose()) < -1e-3 * self.ray_z_scale;
        if !below {
            return None;
        }
        let q = self.h * p;
        let out = Point2::new(q.x / q.z, q.y / q.z);
        (out.x.is_finite() && out.y.is_finite()).then_some(out)
    }

    /// The pixel `(u, v)` at which the ground point `(x, y)` (robot frame, m) appears; `None`
    /// when the point is behind the camera or not finite. The pixel may lie outside the image.
    ///
    /// # Examples
    /// ```
    /// let h = vern_costmap::Camera::default().homography();
    /// let (u, v) = h.ground_to_pixel(nalgebra::Point2::new(2.0, 0.3)).unwrap();
    /// let back = h.map(u, v).unwrap();
    /// assert!((back.x - 2.0).abs() < 1e-9 && (back.y - 0.3).abs() < 1e-9);
    /// ```
    pub fn ground_to_pixel(&self, ground: Point2<f64>) -> Option<(f64, f64)> {
        let q = self.g * Vector3::new(ground.x, ground.y, 1.0);
        // q.z is the depth along the optical axis.
        let in_front = q.z > 1e-9;
        if !in_front {
            return None;
        }
        let (u, v) = (q.x / q.z, q.y / q.z);
        (u.is_finite() && v.is_finite()).then_some((u, v))
    }

    /// The image row of the horizon at column `u` (rows above it never see the ground), or
    /// `None` when the horizon does not cross that column (a camera looking straight down).
    pub fn horizon_row(&self, u: f64) -> Option<f64> {
        // ray_z . [u, v, 1] = 0  =>  v = -(a u + c) / b
        let (a, b, c) = (self.ray_z[0], self.ray_z[1], self.ray_z[2]);
        (b.abs() > 1e-12).then(|| -(a * u + c) / b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PinholeIntrinsics;

    #[test]
    fn default_horizon_row() {
        let h = Camera::default().homography();
        let row = h.horizon_row(320.0).unwrap();
        let expect = 240.0 - 320.0 * 20f64.to_radians().tan();
        assert!((row - expect).abs() < 1e-9, "{row} vs {expect}");
        assert!(h.map(320.0, row - 1.0).is_none());
        assert!(h.map(320.0, row + 1.0).is_some());
    }

    #[test]
    fn hand_computed_ground_point() {
        // Camera 1 m up at the origin, pitched 45 degrees: row v sees the ground at
        // x = 1 / tan(45 deg + atan((v - cy) / fy)).
        let cam = Camera::forward(
            PinholeIntrinsics::default(),
            [0.0, 0.0, 1.0],
            45f64.to_radians(),
            10.0,
        )
        .unwrap();
        let h = cam.homography();
        let v = 300.0;
        let angle = 45f64.to_radians() + ((v - 240.0) / 320.0f64).atan();
        let g = h.map(320.0, v).unwrap();
        assert!((g.x - 1.0 / angle.tan()).abs() < 1e-9);
        assert!(g.y.abs() < 1e-9);
        // Left of centre in the image is +y (left) on the ground.
        assert!(h.map(100.0, v).unwrap().y > 0.0);
    }

    #[test]
    fn behind_and_nan() {
        let h = Camera::default().homography();
        assert_eq!(h.ground_to_pixel(Point2::new(-3.0, 0.0)), None);
        assert_eq!(h.map(f64::NAN, 300.0), None);
        assert_eq!(h.ground_to_pixel(Point2::new(f64::NAN, 0.0)), None);
    }
}
