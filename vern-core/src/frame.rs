//! Frames, points and rigid transforms with the frame in the type.
//!
//! Two frames matter to VERN (REP-103 axes: x forward, y left, z up, angles counter-clockwise):
//! [`Odom`], fixed, with its origin at the robot's start, and [`Costmap`], the egocentric frame
//! `C` of the local cost map, centred on the robot and aligned with its heading. A
//! [`Transform2<Src, Dst>`] maps points of `Src` into `Dst`, so the compiler rejects a point of
//! the wrong frame (the idea of euclid's phantom-typed points, on nalgebra's `Isometry2`).

use core::fmt;
use core::marker::PhantomData;

use nalgebra::{Isometry2, Vector2};

/// A coordinate frame, as a zero-sized marker type.
pub trait Frame: Copy + Default + fmt::Debug + PartialEq + Send + Sync + 'static {
    /// The frame's name, as a ROS `frame_id` would spell it.
    const NAME: &'static str;
}

/// The fixed odometry frame: origin at the robot's start, z up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Odom;

impl Frame for Odom {
    const NAME: &'static str = "odom";
}

/// The egocentric cost-map frame `C`: centred on the robot, x along its heading, rolling with it.
///
/// In 2D this is the robot's base frame; a grid in this frame has the robot at its centre.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Costmap;

impl Frame for Costmap {
    const NAME: &'static str = "costmap";
}

/// A point in the plane of frame `F`, metres.
pub struct Point2<F> {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    frame: PhantomData<F>,
}

impl<F> Point2<F> {
    /// A point at `(x, y)` metres in frame `F`.
    ///
    /// # Examples
    /// ```
    /// use vern_core::{Odom, Point2};
    /// let goal: Point2<Odom> = Point2::new(12.0, 0.0);
    /// assert_eq!(goal.distance(Point2::new(12.0, 3.0)), 3.0);
    /// ```
    pub const fn new(x: f64, y: f64) -> Self {
        Self {
            x,
            y,
            frame: PhantomData,
        }
    }

    /// The origin of `F`.
    pub const fn origin() -> Self {
        Self::new(0.0, 0.0)
    }

    /// Euclidean distance to `other`, m.
    pub fn distance(self, other: Self) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    /// `true` when both coordinates are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }

    /// The plain nalgebra point, frame erased.
    pub fn coords(self) -> nalgebra::Point2<f64> {
        nalgebra::Point2::new(self.x, self.y)
    }

    /// Wraps a plain nalgebra point as a point of `F`.
    pub fn from_coords(p: nalgebra::Point2<f64>) -> Self {
        Self::new(p.x, p.y)
    }
}

impl<F> Clone for Point2<F> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<F> Copy for Point2<F> {}
impl<F> PartialEq for Point2<F> {
    fn eq(&self, other: &Self) -> bool {
        self.x == other.x && self.y == other.y
    }
}
impl<F> Default for Point2<F> {
    fn default() -> Self {
        Self::origin()
    }
}
impl<F: Frame> fmt::Debug for Point2<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Point2<{}>({}, {})", F::NAME, self.x, self.y)
    }
}

/// A planar pose (position and heading) in frame `F`: m, m, rad.
pub struct Pose2<F> {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad, counter-clockwise from x.
    pub yaw: f64,
    frame: PhantomData<F>,
}

impl<F> Pose2<F> {
    /// A pose at `(x, y)` with heading `yaw` in frame `F`.
    ///
    /// # Examples
    /// ```
    /// use vern_core::{Odom, Point2, Pose2};
    /// let pose: Pose2<Odom> = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
    /// // A point 1 m ahead of the robot, in odom:
    /// let ahead = pose.costmap_to_frame().apply(Point2::new(1.0, 0.0));
    /// assert!((ahead.x - 1.0).abs() < 1e-12 && (ahead.y - 3.0).abs() < 1e-12);
    /// ```
    pub const fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self {
            x,
            y,
            yaw,
            frame: PhantomData,
        }
    }

    /// The pose's position.
    pub const fn position(self) -> Point2<F> {
        Point2::new(self.x, self.y)
    }

    /// `true` when x, y and yaw are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.yaw.is_finite()
    }

    /// The pose after driving `twist` (robot frame) for `dt` seconds: turn first, then move
    /// along the new heading (`yaw += wz dt; x += (vx cos yaw - vy sin yaw) dt; y += (vx sin yaw
    /// + vy cos yaw) dt`), the model of the planner's rollouts and of PythonRobotics' DWA.
    ///
    /// # Examples
    /// ```
    /// use vern_core::{Odom, Pose2, Twist2};
    /// let p: Pose2<Odom> = Pose2::default().moved_by(Twist2::new(1.0, 0.5, 0.0), 2.0);
    /// assert_eq!((p.x, p.y), (2.0, 1.0));
    /// ```
    pub fn moved_by(self, twist: crate::Twist2, dt: f64) -> Self {
        let yaw = self.yaw + twist.wz * dt;
        let (s, c) = yaw.sin_cos();
        Self::new(
            self.x + (twist.vx * c - twist.vy * s) * dt,
            self.y + (twist.vx * s + twist.vy * c) * dt,
            yaw,
        )
    }

    /// The transform from the egocentric cost-map frame of a robot at this pose into `F`
    /// (`T^F_C`).
    pub fn costmap_to_frame(self) -> Transform2<Costmap, F> {
        Transform2::new(self.x, self.y, self.yaw)
    }

    /// The transform from `F` into the egocentric cost-map frame of a robot at this pose
    /// (`T^C_F`).
    pub fn frame_to_costmap(self) -> Transform2<F, Costmap> {
        self.costmap_to_frame().inverse()
    }
}

impl<F> Clone for Pose2<F> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<F> Copy for Pose2<F> {}
impl<F> PartialEq for Pose2<F> {
    fn eq(&self, other: &Self) -> bool {
        self.x == other.x && self.y == other.y && self.yaw == other.yaw
    }
}
impl<F> Default for Pose2<F> {
    fn default() -> Self {
        Self::new(0.0, 0.0, 0.0)
    }
}
impl<F: Frame> fmt::Debug for Pose2<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "Pose2<{}>({}, {}, yaw {})",
            F::NAME,
            self.x,
            self.y,
            self.yaw
        )
    }
}

/// A rigid transform that maps points of frame `Src` into frame `Dst` (`T^Dst_Src`).
pub struct Transform2<Src, Dst> {
    iso: Isometry2<f64>,
    frames: PhantomData<(Src, Dst)>,
}

impl<Src, Dst> Transform2<Src, Dst> {
    /// The transform that places `Src`'s origin at `(x, y)` in `Dst`, rotated by `yaw`.
    pub fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self::from_isometry(Isometry2::new(Vector2::new(x, y), yaw))
    }

    /// The identity: `Src` and `Dst` coincide.
    pub fn identity() -> Self {
        Self::from_isometry(Isometry2::identity())
    }

    /// Wraps an nalgebra isometry that maps `Src` coordinates to `Dst` coordinates.
    pub fn from_isometry(iso: Isometry2<f64>) -> Self {
        Self {
            iso,
            frames: PhantomData,
        }
    }

    /// The underlying isometry.
    pub fn isometry(&self) -> &Isometry2<f64> {
        &self.iso
    }

    /// Maps a point of `Src` into `Dst`.
    pub fn apply(&self, p: Point2<Src>) -> Point2<Dst> {
        let q = self.iso.transform_point(&p.coords());
        Point2::new(q.x, q.y)
    }

    /// Maps a pose of `Src` into `Dst`.
    pub fn apply_pose(&self, p: Pose2<Src>) -> Pose2<Dst> {
        let q = self.apply(p.position());
        Pose2::new(q.x, q.y, p.yaw + self.iso.rotation.angle())
    }

    /// The inverse transform, `Dst` into `Src` (a rigid transform always has one).
    pub fn inverse(&self) -> Transform2<Dst, Src> {
        Transform2::from_isometry(self.iso.inverse())
    }

    /// This transform followed by `next`: `Src` into `Next`.
    ///
    /// # Examples
    /// ```
    /// use vern_core::{Costmap, Odom, Point2, Transform2};
    /// let odom_from_c: Transform2<Costmap, Odom> = Transform2::new(2.0, 0.0, 0.0);
    /// let round = odom_from_c.then(odom_from_c.inverse());
    /// assert_eq!(round.apply(Point2::new(1.0, 1.0)), Point2::new(1.0, 1.0));
    /// ```
    pub fn then<Next>(&self, next: Transform2<Dst, Next>) -> Transform2<Src, Next> {
        Transform2::from_isometry(next.iso * self.iso)
    }

    /// The rotation angle, rad.
    pub fn yaw(&self) -> f64 {
        self.iso.rotation.angle()
    }

    /// The translation, m.
    pub fn translation(&self) -> (f64, f64) {
        (self.iso.translation.x, self.iso.translation.y)
    }
}

impl<Src, Dst> Clone for Transform2<Src, Dst> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<Src, Dst> Copy for Transform2<Src, Dst> {}
impl<Src: Frame, Dst: Frame> fmt::Debug for Transform2<Src, Dst> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (x, y) = self.translation();
        write!(
            f,
            "Transform2<{} -> {}>({}, {}, yaw {})",
            Src::NAME,
            Dst::NAME,
            x,
            y,
            self.yaw()
        )
    }
}

/// Wraps an angle to `(-pi, pi]`, rad.
///
/// # Examples
/// ```
/// let a = vern_core::wrap_angle(3.0 * std::f64::consts::PI);
/// assert!((a - std::f64::consts::PI).abs() < 1e-12);
/// ```
pub fn wrap_angle(a: f64) -> f64 {
    use core::f64::consts::PI;
    let mut r = a.rem_euclid(2.0 * PI);
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trip() {
        let pose: Pose2<Odom> = Pose2::new(3.0, -1.0, 0.7);
        let p_c: Point2<Costmap> = Point2::new(0.4, 2.5);
        let p_o = pose.costmap_to_frame().apply(p_c);
        let back = pose.frame_to_costmap().apply(p_o);
        assert!((back.x - p_c.x).abs() < 1e-12 && (back.y - p_c.y).abs() < 1e-12);
    }

    #[test]
    fn apply_pose_adds_yaw() {
        let t: Transform2<Costmap, Odom> = Transform2::new(1.0, 0.0, 0.5);
        let p = t.apply_pose(Pose2::new(0.0, 0.0, 0.25));
        assert!((p.yaw - 0.75).abs() < 1e-12);
        assert!((p.x - 1.0).abs() < 1e-12);
    }

    #[test]
    fn wrap_angle_range() {
        for k in -20..20 {
            let a = wrap_angle(k as f64 * 0.7);
            assert!(a > -core::f64::consts::PI - 1e-12 && a <= core::f64::consts::PI);
        }
    }
}
