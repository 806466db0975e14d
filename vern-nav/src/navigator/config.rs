//! How a navigator is set up.

use vern_core::{Body, GridGeometry, TileGrid};
use vern_costmap::{
    BumpConfig, Camera, ObstacleMemoryConfig, OcclusionConfig, PlanOn, SliceConfig,
    SolidLayerConfig, StackConfig, VegetationConfig,
};
use vern_planner::{DwaConfig, GuideConfig};
use vern_recovery::RecoveryConfig;

use super::NavigatorError;
use super::experience::ExperienceConfig;

/// Where a tile's confidence `kappa` comes from.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Confidence {
    /// The classifier's own (VERN-rs): for a classifier folder with a calibration, the share
    /// of held-out tiles at that distance that were classified right, and chance for a tile
    /// out of its training distribution.
    #[default]
    Classifier,
    /// The paper's `kappa = exp(-alpha d)` of each tile's distance `d` to its nearest
    /// reference (the paper gives no `alpha`; its preset takes 2).
    Distance {
        /// The sharpness `alpha`, > 0.
        alpha: f32,
    },
}

/// How a [`Navigator`](crate::Navigator) is set up.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct NavigatorConfig {
    /// The robot's body, the one description that the self filter, the blind zone's memory,
    /// the permeability detector, the hidden ground, the planner's footprint and the recovery
    /// all read (default: [`Body::spot`]).
    pub body: Body,
    /// The egocentric cost-map grid (default: 200 x 200 cells of 5 cm, centred on the robot).
    pub grid: GridGeometry,
    /// How the cloud is sliced, and where the lidar sits (default: [`SliceConfig::default`]).
    pub slices: SliceConfig,
    /// The lidar's blind-zone memory; `None` plans on each scan alone (default:
    /// [`ObstacleMemoryConfig::default`]).
    pub obstacle_memory: Option<ObstacleMemoryConfig>,
    /// The solids the tiles' grass would clear (vertical surfaces above the grass, continuous
    /// surfaces along a ring, impermeable cells), remembered in odom and drawn lethal whatever
    /// the tiles say. Turn each detector off with `None` in it (default:
    /// [`SolidLayerConfig::default`]).
    pub solids: SolidLayerConfig,
    /// The camera whose image the classifier sees (default: [`Camera::default`]); its tile
    /// footprints are computed once.
    pub camera: Camera,
    /// The tile grid the image is cut into (default: 2 x 2 quadrants).
    pub tiles: TileGrid,
    /// Where the tiles' confidence comes from (default: [`Confidence::Classifier`]).
    pub confidence: Confidence,
    /// An obstacle's cells are judged by the tile that shows its foot and by the tile that
    /// shows the point this far above it, the costlier verdict winning (see
    /// [`TileFootprints::compute_with_body`](vern_costmap::TileFootprints::compute_with_body)); `0` judges them by their foot alone, as the
    /// paper's ground homography does. Must lie below the camera (default: `0.3` m: a trunk
    /// whose foot is in a bottom tile and whose body fills the top one, which the bottom tile
    /// took for grass, is an obstacle).
    pub body_height: f64,
    /// How `C_VA` is built (default: [`VegetationConfig::default`]); its clear() weights also
    /// give the lethal threshold the planner, the guide path and the recovery judge by.
    pub vegetation: VegetationConfig,
    /// Which cost map the planner plans over (default: [`PlanOn::Vegetation`]).
    pub plan_on: PlanOn,
    /// The classifier runs at most once in this many seconds (default: `0.5`, 2 Hz, for a
    /// 10 Hz control cycle).
    pub classify_period: f64,
    /// The goal is reached within this distance, m (default: `0.5`).
    pub goal_tolerance: f64,
    /// Centre the planner's dynamic window on the last command instead of the measured
    /// velocity (default: `true`). In tall grass a legged body lags its command (the grass
    /// drags it); a window around the measured speed would lower the command cycle by cycle
    /// until the robot crawls, which the recovery monitor then takes for freezing.
    pub window_from_command: bool,
    /// A guide path over the planner's cost map whose carrot the planner heads for instead of
    /// the goal itself, replanned every [`GuideConfig::replan_period`]; `None` plans towards
    /// the goal, as the paper does (default: [`GuideConfig::default`]).
    pub guide: Option<GuideConfig>,
    /// Hidden ground: cells of `C_VA` whose grass the tiles cleared cost a little more, and
    /// the planner plans within a speed limit that brakes every point of the body to
    /// [`OcclusionConfig::speed`] before it reaches them, so that a solid the grass hides is
    /// bumped, not hit (the recovery's commands keep it too); cells lethal only by their tile's
    /// class that the lidar shows taller than a bush are doubted
    /// ([`OcclusionConfig::doubt_tall_solids`]); `None` plans as the paper does. It brakes at
    /// the planner's `brake_accel` (default: [`OcclusionConfig::default`]).
    pub occlusion: Option<OcclusionConfig>,
    /// A bump (the frame's `collided`) marks a solid at the body's edge in the direction it
    /// was walking, remembered in odom and drawn lethal; `None` forgets bumps (default:
    /// [`BumpConfig::default`]).
    pub bumps: Option<BumpConfig>,
    /// The standard planner, a Dynamic Window planner for [`NavigatorConfig::body`] that
    /// [`Navigator::standard`](crate::Navigator::standard) builds; its `brake_accel` is the
    /// robot's braking for the hidden ground too (default: [`DwaConfig::spot`]).
    pub planner: DwaConfig,
    /// The standard recovery, a chain that [`Navigator::standard`](crate::Navigator::standard)
    /// builds; `None` runs without one (the paper's "without recovery" ablation: a frozen
    /// robot stays frozen) (default: [`RecoveryConfig::standard`]).
    pub recovery: Option<RecoveryConfig>,
    /// Experience: camera tiles labelled by what the body met on their ground (crossed
    /// freely, slowed or caught, bumped), and the classifier adapted to them; `None` learns
    /// nothing (default: `None`).
    #[cfg_attr(feature = "serde", serde(default))]
    pub experience: Option<ExperienceConfig>,
}

impl Default for NavigatorConfig {
    fn default() -> Self {
        Self {
            body: Body::spot(),
            grid: GridGeometry::default(),
            slices: SliceConfig::default(),
            obstacle_memory: Some(ObstacleMemoryConfig::default()),
            solids: SolidLayerConfig::default(),
            camera: Camera::default(),
            tiles: TileGrid::QUADRANTS,
            confidence: Confidence::Classifier,
            body_height: 0.3,
            vegetation: VegetationConfig::default(),
            plan_on: PlanOn::Vegetation,
            classify_period: 0.5,
            goal_tolerance: 0.5,
            window_from_command: true,
            guide: Some(GuideConfig::default()),
            occlusion: Some(OcclusionConfig::default()),
            bumps: Some(BumpConfig::default()),
            planner: DwaConfig::spot(),
            recovery: Some(RecoveryConfig::standard()),
            experience: None,
        }
    }
}

impl NavigatorConfig {
    /// The cost-map stack's part of the config: every layer told of [`NavigatorConfig::body`],
    /// the hidden ground braking at the planner's `brake_accel`.
    pub fn stack(&self) -> StackConfig {
        StackConfig {
            body: self.body,
            grid: self.grid,
            slices: self.slices,
            blind_zone: self.obstacle_memory,
            solids: self.solids,
            vegetation: self.vegetation,
            occlusion: self.occlusion,
            bumps: self.bumps,
            plan_on: self.plan_on,
            brake_accel: self.planner.brake_accel,
            top_speed: self.top_speed(),
        }
    }

    /// The fastest any point of the body moves under the planner's limits: its top speed plus
    /// its turn rate at the body's corner, m/s.
    fn top_speed(&self) -> f64 {
        let p = &self.planner;
        let (hl, hw) = self.body.half_extents();
        p.v_max.max(-p.v_min).hypot(p.vy_max) + p.w_max * hl.hypot(hw)
    }

    /// Checks the navigator's own fields (the parts check theirs when they are built).
    ///
    /// # Errors
    /// [`NavigatorError::InvalidConfig`] for a body as [`Body::validate`], a confidence
    /// `alpha` that is not finite and positive, a `classify_period` that is negative or not
    /// finite, a `goal_tolerance` that is not finite
    /// and positive, or bumps with a radius that is negative or not finite, a fade that is not
    /// finite and positive or no capacity; an experience as [`ExperienceConfig::validate`].
    pub fn validate(&self) -> Result<(), NavigatorError> {
        self.body.validate()?;
        if let Confidence::Distance { alpha } = self.confidence {
            vern_core::require_positive("confidence.alpha", f64::from(alpha))?;
        }
        vern_core::require_non_negative("classify_period", self.classify_period)?;
        vern_core::require_positive("goal_tolerance", self.goal_tolerance)?;
        if let Some(b) = self.bumps {
            b.validate()?;
        }
        if let Some(e) = &self.experience {
            e.validate()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_is_valid() {
        assert!(NavigatorConfig::default().validate().is_ok());
    }
}
