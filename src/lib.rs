//! # vern
//!
//! VERN-rs: vegetation-aware navigation for legged robots. This facade re-exports the crates of
//! the workspace.
#![deny(missing_docs)]

pub use vern_core;
