//! # vern-core
//!
//! The shared vocabulary of VERN-rs, the Rust implementation of VERN (vegetation-aware robot
//! navigation, Sathyamoorthy et al.), and the trait seams through which a robot stack composes
//! its crates.
//!
//! - Frames and poses: [`Odom`], the egocentric cost-map frame [`Costmap`], [`Point2`],
//!   [`Pose2`], [`Transform2`] (REP-103 axes, SI units).
//! - Velocities: [`Twist2`] `(vx, vy, wz)`, and the [`SpeedLimit`] a planner plans within (a
//!   cap on every point of the body, by the direction it moves in).
//! - The robot's [`Body`] (its [`Footprint`], height and clearance), the one description every
//!   part of the stack reads.
//! - Vegetation: [`VegetationClass`] with [`VegetationClass::is_pliable`].
//! - Tiles: [`TileGrid`] (default 2 x 2, the paper's Q1..Q4), [`TileClassification`]
//!   (class, distance, confidence kappa), [`TileRegion`].
//! - Grids: [`Grid<T>`] and [`GridGeometry`], laid out as `nav_msgs/OccupancyGrid`, with
//!   [`GridGeometry::cell_of`] returning `None` off the map and an OccupancyGrid export;
//!   [`DistanceField`], the distance from every cell to the nearest lethal one, built once a
//!   cycle and lent to the planner, the guide path and the recovery.
//! - Seams: [`TileClassifier`], [`LocalPlanner`], [`RecoveryBehavior`].
//!
//! It depends on `nalgebra` and `thiserror` only (and `ndarray` with its feature).
//!
//! # Examples
//! ```
//! use nalgebra::Point2 as P;
//! use vern_core::{Grid, GridGeometry, Odom, Point2, Pose2};
//!
//! // A 10 m x 10 m egocentric grid at 5 cm, and a robot at (2, 1) facing +y in odom.
//! let mut grid = Grid::new(GridGeometry::centered(200, 200, 0.05)?, 0.0f32);
//! let pose: Pose2<Odom> = Pose2::new(2.0, 1.0, std::f64::consts::FRAC_PI_2);
//! // An obstacle at (2, 3) in odom is 2 m straight ahead of the robot.
//! let obstacle_c = pose.frame_to_costmap().apply(Point2::new(2.0, 3.0));
//! let cell = grid.geometry().cell_of(obstacle_c.coords()).expect("on the map");
//! *grid.get_mut(cell).unwrap() = 100.0;
//! assert_eq!(grid.value_at(P::new(2.0, 0.0)), Some(&100.0));
//! # Ok::<(), vern_core::Error>(())
//! ```
//!
//! # Features
//! - `ndarray`: `Grid::view` and `Grid::view_mut`, any grid (a cost-map layer, `C_VA`)
//!   as a zero-copy `ndarray` view of rows and columns.
//! - `serde`: `Serialize` and `Deserialize` on the config types ([`Body`],
//!   [`GridGeometry`], [`TileGrid`]); a deserialized value passes the same checks as one built
//!   by its constructor.
#![deny(missing_docs)]
#![deny(clippy::print_stdout, clippy::print_stderr)]

mod body;
mod check;
mod class;
mod distance;
mod error;
mod frame;
mod grid;
mod image;
mod seam;
#[cfg(feature = "serde")]
mod serde_impls;
mod speed;
mod tile;
mod velocity;

pub use body::{Body, Footprint};
pub use check::{ConfigViolation, require_finite, require_non_negative, require_positive};
pub use class::{ParseClassError, VegetationClass};
pub use distance::DistanceField;
pub use error::{BoxError, Error, Result};
pub use frame::{Costmap, Frame, Odom, Point2, Pose2, Transform2, wrap_angle};
pub use grid::{Cell, Grid, GridGeometry, OccupancyValue};
pub use image::RgbImageView;
pub use seam::{
    Command, ExperiencedTile, Frozen, LocalPlanner, Observation, Phenomenon, Plan, PlanRequest,
    RecoveryBehavior, RecoveryFailure, RecoveryRequest, RecoveryStep, TileClassifier, TileFeatures,
    UnsafeSpot,
};
pub use speed::SpeedLimit;
pub use tile::{PixelRect, TileClassification, TileGrid, TileRegion};
pub use velocity::Twist2;
