//! # vern-planner
//!
//! The local planner of VERN-rs: the Dynamic Window Approach (Fox, Burgard and Thrun 1997) over
//! the vegetation-aware cost map `C_VA`, as the VERN paper adapts it (Sec. III-C, V-C).
//!
//! - [`DwaConfig`]: limits, window, rollouts, [`Footprint`] (circle or rectangle), critics as
//!   weighted values ([`Critic`]: heading, the paper's obstacle sum, Fox's clearance, velocity),
//!   the paper's normalisation `sigma` or none, lethal and cautious thresholds; presets
//!   [`DwaConfig::spot`] and [`DwaConfig::spot_holonomic`].
//! - Two forms ([`Form`]): the paper's `(v, w)` and the holonomic `(vx, vy, w)` for legged bases.
//! - [`DwaPlanner`]: implements vern-core's [`LocalPlanner`](vern_core::LocalPlanner); a cycle
//!   returns [`Plan::Move`](vern_core::Plan) with the command, or
//!   [`Plan::Frozen`](vern_core::Plan) when no sample is admissible (`V_r` empty). After a
//!   cycle whose rollout crosses a tile region costlier than the cautious threshold, the next
//!   cycle's velocity space shrinks by that tile's confidence (never below the floor). A start
//!   that already lies within reach of a lethal cell may still leave it: with its margin
//!   shrunk to what the start keeps, its circles shrunk to the body's sides, or, deeper, each
//!   circle held to its start distance while the body's rectangle stays clear and one circle
//!   ends further off; a body that covers a lethal cell, or one walking into a cell its front
//!   circles touch, is frozen.
//!
//! - [`GuidePath`]: a Dijkstra path over the cost map whose carrot the DWA can head for
//!   instead of the goal itself, out of the local minima of a short horizon; [`Carrot`]
//!   replans it at its own rate and keeps the carrot and the path to it in odom between.
//!
//! It depends on vern-core only (and nalgebra, through it): feed it any cost map.
//!
//! # Examples
//! ```
//! use vern_core::*;
//! use vern_planner::{DwaConfig, DwaPlanner};
//!
//! // A wall 2 m ahead with a gap on the left: the planner turns towards the gap. The wall's
//! // cells hold 100; every cell from 50 up is lethal.
//! let mut costmap = Grid::new(GridGeometry::centered(160, 160, 0.05)?, 0.0f32);
//! for row in 0..160 {
//!     let y = -4.0 + (row as f64 + 0.5) * 0.05;
//!     if !(0.5..1.5).contains(&y) {
//!         *costmap.get_mut(Cell::new(120, row)).unwrap() = 100.0;
//!     }
//! }
//! // A round robot of 0.35 m keeping 5 cm of clearance.
//! let body = Body { margin: 0.05, ..Body::circle(0.35) };
//! let mut planner = DwaPlanner::new(DwaConfig::default(), body)?;
//! let mut velocity = Twist2::ZERO;
//! for _ in 0..10 {
//!     let req = PlanRequest {
//!         costmap: &costmap,
//!         lethal_threshold: 50.0,
//!         goal: Point2::new(3.5, 1.0),
//!         velocity,
//!         regions: &[],
//!         path: &[],
//!         speed_limit: None,
//!         distance: None,
//!     };
//!     match planner.plan(&req)? {
//!         Plan::Move(cmd) => velocity = cmd.twist,
//!         Plan::Frozen(f) => panic!("frozen: {f:?}"),
//!     }
//! }
//! assert!(velocity.wz > 0.0, "turning left, towards the gap");
//! # Ok::<(), vern_core::Error>(())
//! ```
//!
//! # Features
//! - `serde`: `Serialize` and `Deserialize` on the config types ([`DwaConfig`],
//!   [`GuideConfig`] and their parts).
#![deny(missing_docs)]
#![deny(clippy::print_stdout, clippy::print_stderr)]

mod carrot;
mod config;
mod critics;
mod dwa;
mod error;
mod guide;
mod obstacles;
mod rollout;
mod window;

pub use carrot::Carrot;
pub use config::{Critic, DwaConfig, Form, Sampling, StallRule, WeightedCritic};
pub use dwa::{CycleStats, DwaPlanner};
pub use error::{PlannerError, Result};
pub use guide::{GuideConfig, GuidePath, HYSTERESIS_RADIUS};
pub use rollout::roll_out;
/// vern-core's [`Footprint`], the shape a [`DwaPlanner`] sweeps.
pub use vern_core::Footprint;
pub use window::{DynamicWindow, Interval};
