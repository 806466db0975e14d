//! Velocity commands in the robot frame.

/// A planar velocity in the robot frame: `vx` forward and `vy` left (m/s), `wz` yaw rate (rad/s).
///
/// A differential-drive or unicycle base uses `vy = 0`; a legged (holonomic) base uses all three.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist2 {
    /// Forward speed, m/s.
    pub vx: f64,
    /// Leftward speed, m/s.
    pub vy: f64,
    /// Yaw rate, rad/s, counter-clockwise.
    pub wz: f64,
}

impl Twist2 {
    /// Standing still.
    pub const ZERO: Twist2 = Twist2::new(0.0, 0.0, 0.0);

    /// A twist of `vx`, `vy` (m/s) and `wz` (rad/s).
    pub const fn new(vx: f64, vy: f64, wz: f64) -> Self {
        Self { vx, vy, wz }
    }

    /// The paper's `(v, w)` form: forward speed and yaw rate, no sideways motion.
    ///
    /// # Examples
    /// ```
    /// let t = vern_core::Twist2::unicycle(0.5, 0.1);
    /// assert_eq!((t.vx, t.vy, t.wz), (0.5, 0.0, 0.1));
    /// ```
    pub const fn unicycle(v: f64, w: f64) -> Self {
        Self::new(v, 0.0, w)
    }

    /// `true` when every component is exactly zero.
    pub fn is_zero(&self) -> bool {
        self.vx == 0.0 && self.vy == 0.0 && self.wz == 0.0
    }

    /// `true` when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.vx.is_finite() && self.vy.is_finite() && self.wz.is_finite()
    }

    /// Planar speed `sqrt(vx^2 + vy^2)`, m/s.
    pub fn speed(&self) -> f64 {
        self.vx.hypot(self.vy)
    }

    /// Every component multiplied by `k`: the same path at `k` times the pace.
    ///
    /// # Examples
    /// ```
    /// let t = vern_core::Twist2::new(0.4, 0.2, 0.1).scaled(0.5);
    /// assert_eq!((t.vx, t.vy, t.wz), (0.2, 0.1, 0.05));
    /// ```
    pub fn scaled(&self, k: f64) -> Twist2 {
        Twist2::new(self.vx * k, self.vy * k, self.wz * k)
    }
}
