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
//! # Presets
//! - [`NavigatorConfig::default`]: VERN-rs, the paper's method with every addition below.
//! - [`NavigatorConfig::paper`]: the paper's method as written, none of them.
//! - [`NavigatorConfig::dwa_baseline`]: the paper's DWA baseline, on the lowest lidar slice.
//!
//! What VERN-rs adds to the paper ([`NavigatorConfig::additions`] reads them off any config):
//! - [`Addition::ClassMemory`]: each cell keeps the class its tile last gave it;
//! - [`Addition::BodyHeightTile`]: an obstacle judged by the tile that shows its body too;
//! - [`Addition::VerticalSurfaces`], [`Addition::ContinuousSurfaces`],
//!   [`Addition::ImpermeableCells`]: solids the tiles' grass would clear, found by the lidar
//!   and kept lethal (the last off by default);
//! - [`Addition::GuidePath`]: a guide path round lethal cells, and its carrot;
//! - [`Addition::HiddenGround`]: grass the tiles cleared costs more, and the planner brakes to
//!   a bump's speed before it; [`Addition::DoubtTallSolids`]: tall cells lethal by class
//!   alone are doubted;
//! - [`Addition::BumpMemory`]: a bump marks a solid;
//! - [`Addition::WindowFromCommand`]: the dynamic window around the last command;
//! - [`Addition::ClearanceCritic`], [`Addition::PathProgressCritic`]: two more critics;
//! - [`Addition::CalibratedConfidence`]: a calibrated confidence, not `exp(-alpha d)`;
//! - [`Addition::FreezeDebounce`], [`Addition::NoProgressTest`], [`Addition::StandingTest`],
//!   [`Addition::TrapRatioTest`]: more tests of freezing and entrapment;
//! - [`Addition::BumpRecovery`]: a bump starts a recovery;
//! - [`Addition::StepAside`], [`Addition::StalledReturnStep`], [`Addition::ReturnRetry`],
//!   [`Addition::OtherFallbacks`]: steps aside, a more persistent return, and the fallbacks
//!   after it.
//! - [`Addition::Experience`] (off by default): camera tiles labelled by what the body met
//!   on their ground later (crossed freely or slowed, bumped), and the classifier adapted
//!   to them.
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
//!   `Navigator::with_weights` and `Navigator::with_weights_on` (on a chosen device), which
//!   load a classifier folder. Without it candle is not
//!   built; a stack hands in its own [`TileClassifier`](vern_core::TileClassifier) with
//!   [`Navigator::with_classifier`], or tiles it classified itself with
//!   [`CameraInput::Tiles`].
//! - `cuda`: the classifier's network on an NVIDIA GPU (`with_weights_on` with a CUDA device),
//!   through vern-classify's `cuda` feature. It needs the CUDA toolkit to build, and this
//!   repository's CI, which has no GPU, neither builds nor tests it.
//! - `ndarray`: every cost-map layer (`Navigator::costmap`, the slices, `C_crit`) as a
//!   zero-copy `ndarray` view, through `vern_core::Grid::view`.
#![deny(missing_docs)]
#![deny(clippy::print_stdout, clippy::print_stderr)]

mod navigator;

pub use navigator::{
    Addition, BumpConfig, CameraInput, Confidence, Evidence, Experience, ExperienceConfig,
    ExperienceStats, Experienced, FrameDrop, MAX_PATH_POINTS, Navigator, NavigatorConfig,
    NavigatorError, NavigatorStats, PlanOn, SensorFrame, Status, StepOutput,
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
