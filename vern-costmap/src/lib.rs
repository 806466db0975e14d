//! # vern-costmap
//!
//! The vegetation-aware cost map of VERN (Sathyamoorthy et al., Sec. V): a robot in tall grass
//! sees grass everywhere in its lidar; this crate lowers the cost of pliable vegetation (grass)
//! and keeps non-pliable vegetation (bushes, trees) expensive, using the classifier's labels
//! of the camera's image tiles.
//!
//! The pipeline, one frame:
//! 1. [`LidarSlicer`]: a point cloud (or three 2D scans) in the robot frame -> [`Slices`]
//!    `C_low`, `C_mid`, `C_high` ({0, 100}); `C_crit` is their sum ({0, ..., 300}).
//!    [`ObstacleMemory`] keeps what the lidar saw in its blind zone close to the robot;
//!    [`VerticalSurfaces`] and [`SolidMemory`] find and keep trunks seen above the grass;
//!    [`ContinuousSurfaces`] finds solids by runs of returns at one range along a ring, wider
//!    than a grass tuft; [`Permeability`] finds cells that end every lidar ray reaching them
//!    (off by default: blades that stand still end the same rays scan after scan).
//!    [`SolidLayer`] runs them and keeps what they find, as lethal spots for step 3.
//! 2. [`Camera`] and its ground [`Homography`] -> [`TileFootprints`] `Q^C_i`, the cells each
//!    image tile sees, computed once.
//! 3. [`VegetationCostmap::update`]: the tiles' heights ([`tile_height`]), [`ClearWeights::clear`]
//!    of each tile's class, confidence and height, the [`ClassMemory`] for cells outside the
//!    camera's view, and unsafe spots -> `C_VA` in `[0, 100]` plus `INFINITY`.
//! 4. [`HiddenGround`]: the cells of `C_VA` whose grass the tiles cleared, where neither sensor
//!    saw what stands below the blades: a little costlier, and walked slowly enough that a
//!    hidden solid is touched, not hit; and the cells lethal only by their tile's class that
//!    the lidar shows taller than a bush, doubted: crossable at a cost above any grass.
//! 5. [`Picture`]: any layer to PNG with one [`ColorScale`].
//!
//! [`CostmapStack`] holds these layers of one robot in that order, with the bumps it touched
//! and a recovery's keep-out spots, and gives the planner its map and the hidden ground's
//! [`SpeedLimit`](vern_core::SpeedLimit) (the order and each layer's rule are on
//! [`CostmapStack`]'s page).
//!
//! # Examples
//! ```
//! use vern_core::*;
//! use vern_costmap::*;
//!
//! let geometry = GridGeometry::centered(200, 200, 0.05)?; // 10 m x 10 m at 5 cm
//! let mut slicer = LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot())?;
//! let footprints = TileFootprints::compute(&Camera::default(), TileGrid::QUADRANTS, &geometry)?;
//! let mut costmap = VegetationCostmap::new(VegetationConfig::default(), footprints)?;
//! let mut slices = Slices::new(geometry);
//!
//! // Grass 3.5 m ahead on the left, a tree trunk 3.5 m ahead on the right.
//! let cloud = [[3.5, 0.5, 0.3], [3.5, 0.5, 0.7], [3.5, -0.5, 0.3], [3.5, -0.5, 0.7], [3.5, -0.5, 2.0]];
//! slicer.slice(&cloud, &mut slices)?;
//! let tiles = [
//!     TileClassification::new(VegetationClass::DenseGrass, 0.1, 0.9)?, // Q1, top-left
//!     TileClassification::new(VegetationClass::Tree, 0.1, 0.9)?,       // Q2, top-right
//!     TileClassification::certain(VegetationClass::SparseGrass),       // Q3
//!     TileClassification::certain(VegetationClass::SparseGrass),       // Q4
//! ];
//! let c_va = costmap.update(&FrameInput {
//!     slices: &slices,
//!     tiles: Some(&tiles),
//!     pose: Pose2::default(),
//!     time: 0.0,
//!     unsafe_spots: &[],
//! })?;
//! let grass = *c_va.value_at(nalgebra::Point2::new(3.5, 0.5)).unwrap();
//! let tree = *c_va.value_at(nalgebra::Point2::new(3.5, -0.5)).unwrap();
//! let lethal = ClearWeights::default().lethal_threshold();
//! assert!(grass < lethal && tree >= lethal);
//! # Ok::<(), vern_costmap::CostmapError>(())
//! ```
//!
//! # Features
//! - `serde`: `Serialize` and `Deserialize` on the config types; a deserialized value passes
//!   the same checks as one built by its constructor.
//!
//! PNG output (the `image` crate with only its `png` codec) is always built.
#![deny(missing_docs)]
#![deny(clippy::print_stdout, clippy::print_stderr)]

mod camera;
mod clear;
mod continuous;
mod error;
mod footprint;
mod height;
mod homography;
mod memory;
mod occlusion;
mod permeability;
mod persist;
mod render;
#[cfg(feature = "serde")]
mod serde_impls;
mod slices;
mod solids;
mod stack;
mod vegetation;
mod vertical;

pub use camera::{Camera, PinholeIntrinsics};
pub use clear::ClearWeights;
pub use continuous::{ContinuousConfig, ContinuousSurfaces};
pub use error::{CostmapError, Result};
pub use footprint::{FootprintStatus, TileFootprints};
pub use height::{CRIT_MAX, tile_height};
pub use homography::Homography;
pub use memory::{ClassMemory, Remembered};
pub use occlusion::{HiddenGround, OcclusionConfig};
pub use permeability::{Permeability, PermeabilityConfig};
pub use persist::{ObstacleMemory, ObstacleMemoryConfig, PersistStats};
pub use render::{ColorScale, Picture};
pub use slices::{
    Band, LaserScan, LidarMount, LidarSlicer, PointCloud2View, SelfFilter, SliceConfig, SliceStats,
    Slices,
};
pub use solids::{SolidLayer, SolidLayerConfig};
pub use stack::{BumpConfig, CostmapStack, PlanOn, StackConfig, StackInput};
pub use vegetation::{
    CostmapStats, FrameInput, UnsafeSpot, VegetationConfig, VegetationCostmap, draw_unsafe_spots,
};
pub use vertical::{SolidMemory, VerticalConfig, VerticalSurfaces};
