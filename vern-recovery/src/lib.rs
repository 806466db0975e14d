//! # vern-recovery
//!
//! Recovery behaviours of VERN-rs (VERN, Sec. III-B and V-D): a legged robot in dense
//! vegetation may still freeze (no admissible velocity, or no progress for 5 s; by our
//! addition also a planner asking for next to no motion for 2.5 s) or be entrapped (legs
//! caught: commands without motion). It then returns, without turning, to the safe point
//! nearest the goal that it can reach through free or pliable cells, and marks where it was
//! caught as unsafe so that the planner goes around it. An entrapped, frozen or bumped robot
//! first steps aside across its heading instead, where it can (our addition: legs come free that
//! way, the planner gets a new view, and the robot does not walk back over ground it has just
//! crossed).
//!
//! - [`ProgressMonitor`]: freezing, entrapment and collision from the history it keeps.
//! - [`SafeMemory`]: bounded safe points and unsafe spots in odom, drawn into `C_VA`.
//! - [`StepAside`]: a step across the heading, without turning, the goal's side first (our
//!   addition; [`StepAsideConfig`] says for which phenomena, and whether as the last way out
//!   of a trap).
//! - [`ReturnToSafe`]: the paper's `p_rec` and `[vx, vy] = k_p (p_rec - p_rob)`; a return
//!   that stalls steps aside once ([`ReturnConfig::stall`]) and a point given up is followed
//!   by the next ([`ReturnConfig::retry`]), both off in [`ReturnConfig::paper`].
//! - [`BackUp`], [`Wait`]: fallbacks for bases without sideways motion, and for the rest; a
//!   [`BackUp`] as [`Fallback::BackOff`] is the standard chain's answer to a bump where no
//!   step aside is clear (our addition: the navigator remembers the bumped solid, so half a
//!   metre back is enough).
//! - [`RecoveryChain`]: all of it, implementing vern-core's
//!   [`RecoveryBehavior`](vern_core::RecoveryBehavior), built from a [`RecoveryConfig`]
//!   ([`RecoveryConfig::standard`], [`RecoveryConfig::paper`]) of [`FallbackConfig`]s.
//!
//! # Examples
//! ```
//! use vern_core::*;
//! use vern_recovery::{Observation, RecoveryChain};
//!
//! let mut chain = RecoveryChain::standard();
//! let c_va = Grid::new(GridGeometry::centered(200, 200, 0.05)?, 10.0f32); // grass all around
//! let goal = Point2::new(10.0, 0.0);
//! // Walk to x = 2 m, then the legs are caught: commanded forward, the pose stays put.
//! let mut phenomenon = None;
//! for k in 0..80 {
//!     let x = (k as f64 * 0.05).min(2.0);
//!     let obs = Observation { time: k as f64 * 0.1, pose: Pose2::new(x, 0.0, 0.0),
//!         command: Twist2::unicycle(0.5, 0.0), frozen: false, collided: false };
//!     phenomenon = phenomenon.or(chain.observe(&obs));
//! }
//! assert_eq!(phenomenon, Some(Phenomenon::Entrapment));
//! // Recover: step aside, across the heading and without turning, out of the trap.
//! let req = RecoveryRequest { time: 8.0, pose: Pose2::new(2.0, 0.0, 0.0), goal, costmap: &c_va,
//!     body: Body::spot(),
//!     without_own_spots: None, traversable_below: vern_costmap::ClearWeights::default().lethal_threshold(), phenomenon: Phenomenon::Entrapment, speed_limit: None, distance: None };
//! let RecoveryStep::Command(cmd) = chain.step(&req)? else { panic!("expected a command") };
//! assert!(cmd.vx.abs() < 1e-9 && cmd.vy.abs() > 0.0 && cmd.wz == 0.0);
//! # Ok::<(), vern_core::Error>(())
//! ```
//!
//! # Features
//! - `serde`: `Serialize` and `Deserialize` on every config ([`RecoveryConfig`] and its
//!   parts), so that a parameter file sets the whole chain.
#![deny(missing_docs)]
#![deny(clippy::print_stdout, clippy::print_stderr)]

mod chain;
mod corridor;
mod error;
mod fallback;
mod monitor;
mod return_to_safe;
mod safe_points;
mod step_aside;

pub use chain::{RecoveryChain, RecoveryConfig};
pub use error::{RecoveryError, Result};
pub use fallback::{BackUp, BackUpConfig, Fallback, FallbackConfig, Wait};
pub use monitor::{MonitorConfig, ProgressMonitor};
pub use return_to_safe::{ReturnConfig, ReturnToSafe};
pub use safe_points::{MemoryConfig, SafeMemory};
pub use step_aside::{
    Phenomena, RELEASE_BACK, SIDESTEP, STALL_PROGRESS, StepAside, StepAsideConfig,
};
/// vern-core's [`Observation`], re-exported: one control cycle, as the
/// monitor sees it.
pub use vern_core::Observation;
