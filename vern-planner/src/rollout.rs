//! Forward simulation of a constant velocity (Fox, Burgard and Thrun 1997, Sec. 3).
//!
//! Each step of `dt` turns first and then moves along the new heading (`yaw += w dt;
//! x += (vx cos yaw - vy sin yaw) dt; y += (vx sin yaw + vy cos yaw) dt`), as PythonRobotics'
//! DWA does. The heading's sine and cosine advance by a rotation, so a rollout costs one
//! `sin_cos` whatever its length.

use vern_core::{Costmap, Pose2, Twist2};

/// Writes the `out.len()` states of the rollout of `twist` from the origin, `dt` apart, into
/// `out` (the start state itself is not written).
///
/// # Examples
/// ```
/// let mut out = [vern_core::Pose2::default(); 10];
/// vern_planner::roll_out(vern_core::Twist2::unicycle(1.0, 0.0), 0.1, &mut out);
/// assert!((out[9].x - 1.0).abs() < 1e-12 && out[9].y == 0.0);
/// ```
pub fn roll_out(twist: Twist2, dt: f64, out: &mut [Pose2<Costmap>]) {
    let (sd, cd) = (twist.wz * dt).sin_cos();
    let (mut s, mut c) = (0.0f64, 1.0f64);
    let (mut x, mut y, mut yaw) = (0.0, 0.0, 0.0);
    for p in out.iter_mut() {
        // Turn first, then move.
        let (s2, c2) = (s * cd + c * sd, c * cd - s * sd);
        (s, c) = (s2, c2);
        yaw += twist.wz * dt;
        x += (twist.vx * c - twist.vy * s) * dt;
        y += (twist.vx * s + twist.vy * c) * dt;
        *p = Pose2::new(x, y, yaw);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_direct_integration() {
        let t = Twist2::new(0.8, 0.2, 0.7);
        let mut out = [Pose2::default(); 31];
        roll_out(t, 0.1, &mut out);
        let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.0f64);
        for p in out {
            yaw += t.wz * 0.1;
            x += (t.vx * yaw.cos() - t.vy * yaw.sin()) * 0.1;
            y += (t.vx * yaw.sin() + t.vy * yaw.cos()) * 0.1;
            assert!(
                (p.x - x).abs() < 1e-12 && (p.y - y).abs() < 1e-12 && (p.yaw - yaw).abs() < 1e-12
            );
        }
    }
}
