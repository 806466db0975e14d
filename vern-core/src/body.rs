//! The robot's body: one description that the self filter, the cost-map layers, the planner and
//! the recovery all read, as Nav2 tells every layer of a cost map the one footprint.

use crate::check::{ConfigViolation, require_non_negative, require_positive};

/// The body's outline seen from above, centred on the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Footprint {
    /// A circle of `radius` metres around the robot's centre.
    Circle {
        /// Radius, m.
        radius: f64,
    },
    /// A rectangle centred on the robot, `length` along x and `width` along y, m. A planner
    /// checks it as the smallest row of equal circles along its axis that covers it and bulges
    /// beyond its sides by at most a tenth of its half width (conservative: 5 circles of
    /// 0.273 m for Spot's 1.1 x 0.5 m).
    Rect {
        /// Length along x, m.
        length: f64,
        /// Width along y, m.
        width: f64,
    },
}

impl Footprint {
    /// A circle of `radius` metres.
    pub fn circle(radius: f64) -> Self {
        Footprint::Circle { radius }
    }

    /// A rectangle of `length x width` metres.
    pub fn rect(length: f64, width: f64) -> Self {
        Footprint::Rect { length, width }
    }

    /// Half the extent along x and along y, m (a circle's radius, twice).
    pub fn half_extents(&self) -> (f64, f64) {
        match *self {
            Footprint::Circle { radius } => (radius, radius),
            Footprint::Rect { length, width } => (0.5 * length, 0.5 * width),
        }
    }

    /// The covering circles: `(offset along x, radius)`, m.
    ///
    /// # Examples
    /// ```
    /// let c = vern_core::Footprint::rect(1.0, 0.5).circles();
    /// assert_eq!(c.len(), 5);
    /// // Every corner of the rectangle lies in a circle, and no circle bulges more than a
    /// // tenth of the half width beyond the sides.
    /// assert!(c.iter().any(|(x, r)| (0.5 - x).hypot(0.25) <= r + 1e-12));
    /// assert!(c.iter().all(|&(_, r)| r <= 0.25 * 1.1));
    /// ```
    pub fn circles(&self) -> Vec<(f64, f64)> {
        match *self {
            Footprint::Circle { radius } => vec![(0.0, radius)],
            Footprint::Rect { length, width } => {
                // Circles bulge beyond the sides by at most a tenth of the half width.
                let seg_max = width * (1.1f64 * 1.1 - 1.0).sqrt();
                let n = (length / seg_max).ceil().max(1.0) as usize;
                let seg = length / n as f64;
                let r = (seg / 2.0).hypot(width / 2.0);
                (0..n)
                    .map(|k| (-length / 2.0 + seg * (k as f64 + 0.5), r))
                    .collect()
            }
        }
    }

    /// Checks the sizes.
    ///
    /// # Errors
    /// [`ConfigViolation`] for a radius that is negative or NaN, or a rectangle side that is
    /// not finite and positive.
    pub fn validate(&self) -> Result<(), ConfigViolation> {
        match *self {
            Footprint::Circle { radius } => require_non_negative("footprint.radius", radius),
            Footprint::Rect { length, width } => {
                require_positive("footprint.length", length)?;
                require_positive("footprint.width", width)
            }
        }
    }
}

/// The robot's body: its footprint, how high it stands, and the clearance it keeps.
///
/// # Examples
/// ```
/// use vern_core::{Body, Footprint};
/// let spot = Body::spot();
/// assert_eq!(spot.footprint, Footprint::rect(1.1, 0.5));
/// assert_eq!(spot.half_extents(), (0.55, 0.25));
/// assert!((spot.reach() - 0.6).abs() < 1e-12);
/// assert!(spot.validate().is_ok());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Body {
    /// The outline seen from above (default: Spot's 1.1 x 0.5 m rectangle).
    pub footprint: Footprint,
    /// Height of the body's top above the ground, m: lidar returns inside the footprint up to
    /// this height are the robot itself (default: `0.9`, a Spot with a lidar on its back).
    pub height: f64,
    /// Clearance the footprint keeps from lethal cells while moving, m. It absorbs the cost
    /// map's discretisation, which moves an obstacle by up to half a cell's diagonal from one
    /// cycle to the next (default: `0.05`).
    pub margin: f64,
}

impl Default for Body {
    fn default() -> Self {
        Self::spot()
    }
}

impl Body {
    /// A Spot-class legged robot: 1.1 x 0.5 m, 0.9 m to the top of a lidar on its back,
    /// 5 cm of clearance.
    pub fn spot() -> Self {
        Self {
            footprint: Footprint::rect(1.1, 0.5),
            height: 0.9,
            margin: 0.05,
        }
    }

    /// A round body of `radius` metres with no height and no clearance (a planner's test
    /// robot).
    pub fn circle(radius: f64) -> Self {
        Self {
            footprint: Footprint::circle(radius),
            height: 0.0,
            margin: 0.0,
        }
    }

    /// Half the footprint's extent along x and along y, m.
    pub fn half_extents(&self) -> (f64, f64) {
        self.footprint.half_extents()
    }

    /// How far the body reaches from its centre along its axis, with its margin, m: a spot
    /// nearer than this to the centre lies under the body.
    pub fn reach(&self) -> f64 {
        self.half_extents().0 + self.margin
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`ConfigViolation`] naming the field: a footprint as [`Footprint::validate`], a height
    /// or margin that is negative or NaN.
    pub fn validate(&self) -> Result<(), ConfigViolation> {
        self.footprint.validate()?;
        require_non_negative("body.height", self.height)?;
        require_non_negative("body.margin", self.margin)
    }
}
