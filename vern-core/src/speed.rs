//! A speed limit that a planner plans within: a bound on how fast any point of the body moves,
//! by the direction it moves in.

use std::f64::consts::{PI, TAU};

use crate::check::ConfigViolation;
use crate::{Footprint, Twist2};

/// A bound on the speed of every point of the body's outline, by the direction (robot frame)
/// that point moves in, m/s.
///
/// A contact's speed is the speed of the point that touches, and a turning body's corners move
/// faster than its centre: a limit meant to keep contacts slow bounds them all. A planner keeps
/// each sample within it by scaling the sample's three components together
/// ([`SpeedLimit::apply`]), which keeps the sample's path and only slows it, so the arc it checks
/// against the cost map is the arc the robot drives. The directions are
/// [`SpeedLimit::SECTORS`] equal sectors; each holds one cap, `INFINITY` for none.
///
/// # Examples
/// ```
/// use vern_core::{Footprint, SpeedLimit, Twist2};
/// let body = Footprint::rect(1.0, 0.5);
/// // Nothing faster than 0.3 m/s ahead (within 45 degrees either side); free elsewhere.
/// let limit = SpeedLimit::from_directions(|h| if h.abs() < 0.8 { 0.3 } else { f64::INFINITY })
///     .unwrap();
/// let slowed = limit.apply(&body, Twist2::unicycle(0.6, 0.0));
/// assert!((slowed.vx - 0.3).abs() < 1e-12);
/// // Turning, the outer front corner is the fastest point ahead: the whole twist slows.
/// let turning = limit.apply(&body, Twist2::unicycle(0.3, 0.4));
/// assert!(turning.vx < 0.3 && (turning.wz / turning.vx - 0.4 / 0.3).abs() < 1e-12);
/// // Backwards is free.
/// assert_eq!(limit.apply(&body, Twist2::unicycle(-0.6, 0.0)), Twist2::unicycle(-0.6, 0.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedLimit {
    caps: [f64; SpeedLimit::SECTORS],
}

impl SpeedLimit {
    /// How many equal sectors of direction the limit holds a cap for (5 degrees each).
    pub const SECTORS: usize = 72;

    /// The same cap in every direction, m/s.
    ///
    /// # Errors
    /// [`ConfigViolation`] for a cap that is NaN or not positive.
    pub fn uniform(cap: f64) -> Result<Self, ConfigViolation> {
        Self::from_directions(|_| cap)
    }

    /// No limit in any direction.
    pub fn unlimited() -> Self {
        Self {
            caps: [f64::INFINITY; Self::SECTORS],
        }
    }

    /// The cap of each sector from `cap(heading)`, called once a sector with the heading of
    /// the sector's centre ([`SpeedLimit::sector_centre`]).
    ///
    /// # Errors
    /// [`ConfigViolation`] for a cap that is NaN or not positive (`INFINITY` is no cap).
    pub fn from_directions(mut cap: impl FnMut(f64) -> f64) -> Result<Self, ConfigViolation> {
        let mut caps = [f64::INFINITY; Self::SECTORS];
        for (k, slot) in caps.iter_mut().enumerate() {
            let c = cap(Self::sector_centre(k));
            if c.is_nan() || c <= 0.0 {
                return Err(ConfigViolation::new(
                    "speed_limit.cap",
                    c,
                    "must be > 0 (INFINITY for none)",
                ));
            }
            *slot = c;
        }
        Ok(Self { caps })
    }

    /// The heading of sector `k`'s centre, radians in `(-pi, pi]`: sector 0 is centred
    /// straight ahead, and the sectors go round counter-clockwise.
    pub fn sector_centre(k: usize) -> f64 {
        let h = (k % Self::SECTORS) as f64 * TAU / Self::SECTORS as f64;
        if h > PI { h - TAU } else { h }
    }

    /// Half a sector's width, radians.
    pub fn half_sector() -> f64 {
        PI / Self::SECTORS as f64
    }

    /// The sector that holds `heading` (radians, any value; NaN falls in sector 0).
    pub fn sector_of(heading: f64) -> usize {
        let t = (heading.rem_euclid(TAU) / TAU * Self::SECTORS as f64).round();
        if t.is_finite() {
            t as usize % Self::SECTORS
        } else {
            0
        }
    }

    /// The cap for a point moving towards `heading`, m/s.
    pub fn cap(&self, heading: f64) -> f64 {
        self.caps[Self::sector_of(heading)]
    }

    /// Every sector's cap, sector `k` centred on [`SpeedLimit::sector_centre`]`(k)`.
    pub fn caps(&self) -> &[f64] {
        &self.caps
    }

    /// `true` when no sector has a cap.
    pub fn is_unlimited(&self) -> bool {
        self.caps.iter().all(|c| c.is_infinite())
    }

    /// The limit with every cap multiplied by `k` (> 0; others leave it unchanged).
    pub fn scaled(&self, k: f64) -> Self {
        if !(k.is_finite() && k > 0.0) {
            return *self;
        }
        Self {
            caps: self.caps.map(|c| c * k),
        }
    }

    /// The tighter of two limits in every sector.
    pub fn min(&self, other: &SpeedLimit) -> Self {
        let mut caps = self.caps;
        for (a, b) in caps.iter_mut().zip(&other.caps) {
            *a = a.min(*b);
        }
        Self { caps }
    }

    /// The factor in `(0, 1]` that brings every outline point of `footprint`, moving with
    /// `twist`, within its direction's cap; 1 when it already is (or `twist` is not finite:
    /// the caller refuses that).
    pub fn factor(&self, footprint: &Footprint, twist: Twist2) -> f64 {
        let mut k = 1.0f64;
        for (x, y) in outline(footprint) {
            let (vx, vy) = (twist.vx - twist.wz * y, twist.vy + twist.wz * x);
            let speed = vx.hypot(vy);
            if !(speed > 0.0 && speed.is_finite()) {
                continue;
            }
            let cap = self.cap(vy.atan2(vx));
            if speed > cap {
                k = k.min(cap / speed);
            }
        }
        k
    }

    /// `twist` slowed by [`SpeedLimit::factor`]: the same path, no point faster than its cap.
    pub fn apply(&self, footprint: &Footprint, twist: Twist2) -> Twist2 {
        let k = self.factor(footprint, twist);
        if k < 1.0 { twist.scaled(k) } else { twist }
    }
}

/// Points of the outline whose speeds bound every point's: a rectangle's corners (the speed of
/// a rigid motion is greatest at a vertex of a convex outline), a circle's circumscribed
/// octagon.
fn outline(footprint: &Footprint) -> impl Iterator<Item = (f64, f64)> {
    let (hx, hy, n) = match *footprint {
        Footprint::Rect { length, width } => (0.5 * length, 0.5 * width, 4),
        Footprint::Circle { radius } => {
            let r = radius / (PI / 8.0).cos();
            (r, r, 8)
        }
    };
    (0..n).map(move |i| {
        if n == 4 {
            let sx = if i & 1 == 0 { 1.0 } else { -1.0 };
            let sy = if i & 2 == 0 { 1.0 } else { -1.0 };
            (sx * hx, sy * hy)
        } else {
            let a = i as f64 * PI / 4.0;
            (hx * a.cos(), hy * a.sin())
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sectors_cover_every_heading_once() {
        for k in 0..SpeedLimit::SECTORS {
            assert_eq!(SpeedLimit::sector_of(SpeedLimit::sector_centre(k)), k);
        }
        assert_eq!(SpeedLimit::sector_of(PI), SpeedLimit::sector_of(-PI));
        assert_eq!(SpeedLimit::sector_of(TAU + 0.1), SpeedLimit::sector_of(0.1));
        assert_eq!(SpeedLimit::sector_of(f64::NAN), 0);
    }

    #[test]
    fn bad_caps_are_refused() {
        assert!(SpeedLimit::uniform(0.0).is_err());
        assert!(SpeedLimit::uniform(f64::NAN).is_err());
        assert!(SpeedLimit::uniform(-1.0).is_err());
        assert!(SpeedLimit::uniform(f64::INFINITY).unwrap().is_unlimited());
    }

    #[test]
    fn turning_in_place_is_bounded_at_the_corners() {
        let body = Footprint::rect(1.0, 0.5);
        let limit = SpeedLimit::uniform(0.3).unwrap();
        let t = limit.apply(&body, Twist2::new(0.0, 0.0, 1.0));
        // Corner radius hypot(0.5, 0.25).
        assert!((t.wz * 0.5f64.hypot(0.25) - 0.3).abs() < 1e-12);
        assert_eq!(t.vx, 0.0);
    }

    #[test]
    fn a_circle_bounds_its_rim() {
        let body = Footprint::circle(0.5);
        let limit = SpeedLimit::uniform(0.3).unwrap();
        let t = limit.apply(&body, Twist2::new(0.0, 0.0, 1.0));
        // No rim point faster than the cap, at most the octagon's overshoot slower.
        assert!(t.wz * 0.5 <= 0.3 + 1e-12);
        assert!(t.wz * 0.5 >= 0.3 * (PI / 8.0).cos() - 1e-12);
    }

    #[test]
    fn within_the_limit_is_unchanged_and_scaling_keeps_the_path() {
        let body = Footprint::rect(1.1, 0.5);
        let limit = SpeedLimit::uniform(0.5).unwrap();
        let slow = Twist2::new(0.1, 0.05, 0.1);
        assert_eq!(limit.apply(&body, slow), slow);
        let fast = Twist2::new(0.8, 0.2, 0.6);
        let t = limit.apply(&body, fast);
        let k = t.vx / fast.vx;
        assert!(k < 1.0);
        assert!((t.vy - fast.vy * k).abs() < 1e-12 && (t.wz - fast.wz * k).abs() < 1e-12);
        assert!((limit.factor(&body, t) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn min_and_scaled_act_per_sector() {
        let a = SpeedLimit::from_directions(|h| if h > 0.0 { 0.2 } else { 1.0 }).unwrap();
        let b = SpeedLimit::uniform(0.5).unwrap();
        let m = a.min(&b);
        assert_eq!(m.cap(1.0), 0.2);
        assert_eq!(m.cap(-1.0), 0.5);
        assert_eq!(a.scaled(2.0).cap(1.0), 0.4);
        assert_eq!(a.scaled(f64::NAN), a);
    }
}
