//! # vern-nav
//!
//! VERN-rs: vegetation-aware navigation for legged robots, after VERN (Sathyamoorthy, Weerakoon,
//! Guan, Russell, Conover, Pusey, Manocha). A legged robot pushes through tall grass, goes
//! around bushes and trees, and gets itself out when it freezes or is caught.
//!
//! This is the crate a robot stack depends on. It holds the [`Navigator`], VERN's control cycle
//! (lidar slices, the tiles' classes, `C_VA`, a guide path, the Dynamic Window planner and the
//! recovery behaviours), and re-exports the library crates it composes:
//! - [`vern_core`]: frames, poses, velocities, vegetation classes, tiles, grids and the `Send`
//!   seams [`TileClassifier`](vern_core::TileClassifier),
//!   [`LocalPlanner`](vern_core::LocalPlanner) and
//!   [`RecoveryBehavior`](vern_core::RecoveryBehavior);
//! - `vern_classify` (feature `classifier`): the few-shot siamese MobileNetV3 classifier of
//!   image tiles, on candle;
//! - [`vern_costmap`]: lidar slices, `C_crit`, the camera homography, tile footprints,
//!   `clear()`, the vegetation-aware cost map `C_VA` and the solids the tiles would clear;
//! - [`vern_planner`]: the Dynamic Window Approach over `C_VA`, with cautious limits, and the
//!   guide path;
//! - [`vern_recovery`]: freeze and entrapment detection, safe and unsafe memory, the holonomic
//!   return to a safe point and its fallbacks.
//!
//! It depends on no simulator; the simulator and the closed-loop evaluation live in the
//! workspace's `vern-sim` and `vern-eval`.
//!
//! # Examples
//! A navigator with the standard parts and no camera, driving towards a goal 5 m ahead over
//! empty ground:
//! ```
//! use vern_nav::{CameraInput, Navigator, NavigatorConfig, SensorFrame, Status};
//! use vern_nav::vern_core::{Point2, Pose2, Twist2};
//!
//! let mut nav = Navigator::standard(NavigatorConfig::default())?;
//! let cloud = [[f32::NAN; 3]; 16]; // no return at all
//! let frame = SensorFrame {
//!     cloud: &cloud,
//!     rings: None,
//!     camera: CameraInput::None,
//!     pose: Pose2::default(),
//!     velocity: Twist2::ZERO,
//!     time: 0.0,
//!     collided: false,
//! };
//! let out = nav.step(&frame, Point2::new(5.0, 0.0))?;
//! assert_eq!(out.status, Status::Moving);
//! assert!(out.command.vx > 0.0);
//! # Ok::<(), vern_nav::NavigatorError>(())
//! ```
//!
//! # Features
//! - `classifier` (default): re-exports `vern_classify` and adds
//!   `Navigator::with_weights`, which loads a classifier folder. Without it candle is not
//!   built; a stack hands in its own [`TileClassifier`](vern_core::TileClassifier) with
//!   [`Navigator::with_classifier`], or tiles it classified itself with
//!   [`CameraInput::Tiles`].
//! - `ndarray`: every cost-map layer (`Navigator::costmap`, the slices, `C_crit`) as a
//!   zero-copy `ndarray` view, through `vern_core::Grid::view`.
#![deny(missing_docs)]
#![deny(clippy::print_stdout, clippy::print_stderr)]

mod navigator;

pub use navigator::{
    BumpConfig, CameraInput, FrameDrop, Navigator, NavigatorConfig, NavigatorError, NavigatorStats,
    PlanOn, SensorFrame, Status, StepOutput,
};
#[cfg(feature = "classifier")]
pub use vern_classify;
pub use vern_core;
pub use vern_costmap;
pub use vern_planner;
pub use vern_recovery;

/// The crate README's code, compiled and run as a doc test so that it stays true.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
