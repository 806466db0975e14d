//! # vern-sim
//!
//! A simulated vegetation world, so that every part of VERN can be run, measured and tested
//! without a robot: flat ground with sparse and dense tall grass, bushes, trees and people;
//! a VLP-16-like lidar and a pinhole RGB camera that meet the same grass blades, which stand
//! where the world's seed put them and lean a little in the wind (so grass looks like an
//! obstacle to a plain cost map, and grass taller than the sensors hides what stands in it
//! from both); the camera renders each kind with its own procedural look under varying light
//! and knows the true class of every pixel and tile; and a legged robot that grass slows,
//! dense grass entraps, and bushes, trees and people stop: a slow touch of a trunk or bush is
//! a bump that it feels, a fast one or any touch of a person a collision.
//!
//! - [`World`]: objects ([`Tree`], [`Bush`], [`Grass`], [`Person`]) in [`WorldFrame`], loaded
//!   from and saved to JSON ([world files](#world-files)).
//! - [`Scenario`]: the paper's four test scenarios, generated from a seed; [`Family`]: two
//!   families of worlds from a generator of their own (`mixed`, and `occluded` where grass
//!   hides a solid), for measuring on worlds nobody tuned on.
//! - [`Lidar`] ([`LidarConfig`], [`LidarScan`]), [`Camera`] ([`CameraConfig`], [`Light`],
//!   [`CameraFrame`], [`TileTruth`]).
//! - [`Robot`] ([`RobotConfig`], [`StepReport`], [`Collision`]).
//! - [`dataset`]: labelled tiles of the four classes, the classifier's training set.
//! - [`TopView`]: a world and trajectories drawn from above as PNG.
//!
//! Everything random is drawn from a [`SimRng`] seeded by the caller: the same seed gives the
//! same world, cloud, image and motion.
//!
//! # Examples
//! ```
//! use vern_core::Twist2;
//! use vern_sim::{Camera, CameraConfig, Light, Lidar, LidarConfig, Robot, RobotConfig, Scenario, SimRng};
//!
//! let world = Scenario::DenseGrassTrees.generate(7);
//! let mut lidar = Lidar::new(LidarConfig::default())?;
//! let mut camera = Camera::new(CameraConfig::default().resized(160, 120))?;
//! let mut robot = Robot::new(RobotConfig::default(), world.start, 7)?;
//! let mut rng = SimRng::new(7);
//! let scan = lidar.scan(&world, robot.pose(), &mut rng);
//! assert_eq!(scan.points.len(), 16 * 1800);
//! let frame = camera.render(&world, robot.pose(), &Light::default(), &mut rng);
//! assert_eq!(frame.tile_truth(&vern_core::TileGrid::QUADRANTS)?.len(), 4);
//! let report = robot.step(&world, Twist2::new(0.5, 0.0, 0.0), 0.1)?;
//! assert!(report.collision.is_none());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # World files
//!
//! JSON, metres and radians in the world frame (REP-103, z up):
//!
//! ```json
//! {"version": 1, "name": "grass-gap", "start": [0.0, 0.0, 0.0], "goal": [12.0, 0.0],
//!  "objects": [
//!    {"kind": "tree", "at": [5.0, 1.6], "trunk_radius": 0.25, "canopy_radius": 1.5, "height": 6.0},
//!    {"kind": "bush", "at": [7.0, -1.2], "radius": 0.6, "height": 0.4},
//!    {"kind": "grass", "density": "dense", "height": 1.0, "circle": {"at": [6.0, 0.0], "radius": 2.0}},
//!    {"kind": "grass", "density": "sparse", "height": 0.5, "polygon": [[0, 1], [3, 1], [3, 3]]},
//!    {"kind": "person", "at": [9.0, 2.0], "height": 1.7}]}
//! ```
//!
//! | field | meaning |
//! | --- | --- |
//! | `version` | `1` |
//! | `name` | a string |
//! | `start` | `[x, y, yaw]` of the robot at the start |
//! | `goal` | `[x, y]` |
//! | `look_seed` | optional: a non-negative integer that varies the objects' textures and where the grass's blades stand (default 0) |
//! | `sway` | optional: how far the wind leans the grass's tips, m, in `[0, 0.2]` (default 0.03) |
//! | `season` | optional: `summer` or `autumn`, the vegetation's colours (default `summer`; the shapes are the same) |
//! | `objects` | an array of objects, each with a `kind` |
//!
//! | kind | fields |
//! | --- | --- |
//! | `tree` | `at`, `trunk_radius > 0`, `canopy_radius >= trunk_radius`, `height > 2`; optional `canopy_base` in `(0, height)` (default 45 % of the height, at least 1.8 m) |
//! | `bush` | `at`, `radius > 0`, `height` in `[0.1, 0.5]` |
//! | `grass` | `density` (`"sparse"` or `"dense"`), `height` in `[0.3, 1.5]`, and one shape: `circle: {at, radius}`, `ellipse: {at, radii: [a, b], yaw}` (optional, `yaw` default 0), or `polygon: [[x, y], ...]` (3 or more vertices, any simple polygon) |
//! | `person` | `at`; optional `height` in `[1.0, 2.2]` (default 1.7) and `radius` in `[0.1, 0.6]` (default 0.25) |
//!
//! Unknown fields are rejected (a typo should not silently drop an object's radius). The start
//! and the goal must lie outside every bush, trunk and person. Every error names the object
//! (`objects[3] (bush)`) and the field.
//!
//! # Features
//! None: the crate has no optional parts.
#![deny(missing_docs)]
#![deny(clippy::print_stdout, clippy::print_stderr)]

mod camera;
pub mod dataset;
mod error;
mod family;
mod geometry;
mod grass;
mod json;
mod lidar;
mod picture;
mod rng;
mod robot;
mod scenario;
mod scene;
mod texture;
mod world;

pub use camera::{Camera, CameraConfig, CameraFrame, LabelRule, Light, TileTruth};
pub use error::{Result, SimError};
pub use family::{FREE_WAY_CLEARANCE, FREE_WAY_MARGIN, Family, ParseFamilyError, SENSOR_HEIGHT};
pub use geometry::Shape;
pub use json::{
    MAX_COORDINATE, MAX_OBJECTS, MAX_SIZE, MAX_VERTICES, MAX_WORLD_BYTES, WORLD_VERSION,
};
pub use lidar::{Lidar, LidarConfig, LidarScan};
pub use picture::{TopView, Track, TrackStyle};
pub use rng::SimRng;
pub use robot::{Collision, Robot, RobotConfig, StepReport};
pub use scenario::{ParseScenarioError, Scenario};
pub use world::{
    Bush, Grass, GrassCover, GrassDensity, Object, Person, Season, Surface, Tree, World, WorldFrame,
};
