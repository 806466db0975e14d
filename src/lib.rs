//! # vern
//!
//! VERN-rs: vegetation-aware navigation for legged robots, after VERN (Sathyamoorthy, Weerakoon,
//! Guan, Russell, Conover, Pusey, Manocha). A legged robot pushes through tall grass, goes
//! around bushes and trees, and gets itself out when it freezes or is caught.
//!
//! This facade re-exports the workspace's crates:
//! - [`vern_core`]: frames, poses, velocities, vegetation classes, tiles, grids and the seams;
//! - [`vern_classify`]: the few-shot siamese MobileNetV3 classifier of image tiles;
//! - [`vern_costmap`]: lidar slices, `C_crit`, the camera homography, tile footprints,
//!   `clear()` and the vegetation-aware cost map `C_VA`;
//! - [`vern_planner`]: the Dynamic Window Approach over `C_VA`, with cautious limits;
//! - [`vern_recovery`]: freeze and entrapment detection, safe and unsafe memory, the holonomic
//!   return to a safe point and its fallbacks;
//! - [`vern_sim`]: the simulated vegetation world (lidar, camera, legged robot, the paper's
//!   scenarios, world files, the training-set generator);
//!
//! and adds [`demo`], a small deterministic scene with a VLP-16-like lidar for examples and
//! benches, and [`progress`], the examples' progress bar.
//!
//! # Examples
//! ```
//! use vern::demo::{DemoLidar, DemoScene, SplitMix64};
//! let cloud = DemoScene::example().scan(&DemoLidar::default(), &mut SplitMix64::new(1));
//! assert_eq!(cloud.len(), 16 * 1800);
//! ```
//!
//! # Features
//! None yet.
#![deny(missing_docs)]
#![deny(clippy::print_stdout, clippy::print_stderr)]

pub mod demo;
pub mod eval;
pub mod navigator;
pub mod progress;

pub use navigator::{Navigator, NavigatorConfig, NavigatorError, Status};
pub use vern_classify;
pub use vern_core;
pub use vern_costmap;
pub use vern_planner;
pub use vern_recovery;
pub use vern_sim;

/// The README's code, compiled and run as a doc test so that it stays true.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
