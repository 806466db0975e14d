//! # vern-eval
//!
//! The closed-loop evaluation of VERN-rs in its simulator, and the examples and benches that
//! need a simulated world. Not published: it is the workspace's harness, not a library a robot
//! stack depends on.
//!
//! - [`eval`]: the paper's Table I in simulation, every method on seeded trials of the
//!   paper's scenarios or of world files;
//! - [`cli`] and [`progress`]: the examples' flag parsing, error printing and progress bar;
//! - [`fuzzing`]: the bodies of the fuzz targets in `fuzz/`, replayed on stable by a test;
//! - [`pythonrobotics`]: the facts of PythonRobotics' DWA scenario, the planner's peer;
//! - [`scenes`]: small hand-made worlds for the examples, benches and tests of one part;
//! - [`soak`]: one navigator driven goal after goal for as many cycles as asked, its memories
//!   sampled;
//! - [`tour`]: one navigator walking world after world, its classifier adapting to a season
//!   it was not trained on.
//!
//! # Examples
//! ```
//! use vern_eval::eval::Method;
//! assert_eq!(Method::parse("vern"), Some(Method::Vern));
//! ```
#![deny(missing_docs)]
#![deny(clippy::print_stdout, clippy::print_stderr)]

/// The committed classifier folder (`weights/vern-small` at the workspace's root): the
/// weights `evaluate`, `trial` and the navigator bench load unless told otherwise.
pub const DEFAULT_WEIGHTS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../weights/vern-small");

pub mod cli;
pub mod eval;
pub mod figure;
pub mod fuzzing;
pub mod pythonrobotics;
pub mod scenes;
pub mod soak;
pub mod tour;

pub use vern_classify::progress;

/// The workspace README's code, compiled and run as a doc test so that it stays true.
#[doc = include_str!("../../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

/// The library guide's code, compiled and run as a doc test.
#[doc = include_str!("../../docs/library.md")]
#[cfg(doctest)]
pub struct LibraryGuideDoctests;

/// The simulator guide's code, compiled and run as a doc test.
#[doc = include_str!("../../docs/simulation.md")]
#[cfg(doctest)]
pub struct SimulationGuideDoctests;
