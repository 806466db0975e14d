//! # vern-ros2
//!
//! A ROS 2 node that drives a legged robot through vegetation with VERN-rs's
//! [`Navigator`](vern_nav::Navigator). It speaks ROS 2's wire protocol itself (DDS/RTPS through
//! ros2-client and RustDDS), so it builds with cargo alone and needs no ROS install.
//!
//! - [`msg`]: the ROS 2 messages it reads and writes, as serde structs in wire order;
//! - [`convert`]: the conversions between them and VERN-rs's types, each checking its message;
//! - [`params`]: the parameters file (topics, frames, rates, mounts, the classifier, the
//!   navigator's and the planner's configs);
//! - [`action`]: the `FollowPath` action server's goals, results and cancels, without the
//!   middleware;
//! - [`controller`]: the node's logic without the middleware (inputs in, a command a cycle out,
//!   stale and bad inputs stop the robot, goals that end);
//! - [`gate`]: the one way a command leaves, which sends zero on every way out, and its
//!   watchdog;
//! - [`param_server`]: the parameters as `ros2 param` sees them, and those that may change;
//! - [`tf`]: the transform buffer of `/tf` and `/tf_static`;
//! - [`viz`]: what RViz is shown: the guide path, the rollout, markers, the tiles image;
//! - [`ros_args`]: ROS 2's command line (`--ros-args`);
//! - [`node`]: the DDS topics, their QoS, the discovery range, the `FollowPath` action server
//!   and the control loop.
//!
//! The binary `vern-ros2` runs it: `cargo run --release -p vern-ros2 -- --help`.
//!
//! # Examples
//! The controller, driven by hand-built messages, as the node drives it from DDS:
//! ```
//! use vern_ros2::controller::Controller;
//! use vern_ros2::convert::point_cloud;
//! use vern_ros2::msg::{Odometry, PoseStamped, Time};
//! use vern_ros2::params::Params;
//!
//! let params = Params::from_yaml("classifier: {weights: null}")?;
//! let mut c = Controller::new(params)?;
//! assert_eq!(c.tick(0.0).status, "idle: no goal");
//! c.on_odom(&Odometry::default(), 0.0);
//! let mut goal = PoseStamped::default();
//! goal.pose.position.x = 5.0;
//! c.on_goal(&goal, 0.0);
//! // The ground 2 m around, from a lidar in the body frame: an open field of view.
//! let ground: Vec<[f32; 3]> = (0..360)
//!     .map(|a| (a as f32).to_radians())
//!     .map(|a| [2.0 * a.cos(), 2.0 * a.sin(), 0.0])
//!     .collect();
//! c.on_cloud(&point_cloud(&ground, 1, "base_link", Time::default())?, 0.0);
//! let tick = c.tick(0.1);
//! assert!(tick.command.vx > 0.0, "{}", tick.status);
//! // A cloud of no point is no lidar: the robot stops.
//! c.on_cloud(&point_cloud(&[], 1, "base_link", Time::default())?, 0.2);
//! assert!(c.tick(0.2).command.is_zero());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]
#![deny(clippy::print_stdout, clippy::print_stderr)]

pub mod action;
pub mod controller;
pub mod convert;
pub mod gate;
pub mod msg;
pub mod node;
pub mod param_server;
pub mod params;
pub mod ros_args;
pub mod tf;
pub mod viz;
