//! Serialize and Deserialize for the types whose constructors check their fields: each goes
//! through a plain spec of its parameters and back through its constructor, so a file cannot
//! build a value the constructor would refuse.

use nalgebra::Rotation3;
use serde::{Deserialize, Serialize};

use crate::camera::{mounted_pose, optical_in_body};
use crate::{Camera, ClearWeights, CostmapError, PinholeIntrinsics};

/// [`ClearWeights`] as a file holds them.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ClearWeightsSpec {
    w_s: f32,
    w_d: f32,
    w_npv: f32,
    b_npv: f32,
}

impl From<ClearWeights> for ClearWeightsSpec {
    fn from(w: ClearWeights) -> Self {
        Self {
            w_s: w.w_s(),
            w_d: w.w_d(),
            w_npv: w.w_npv(),
            b_npv: w.b_npv(),
        }
    }
}

impl TryFrom<ClearWeightsSpec> for ClearWeights {
    type Error = CostmapError;
    fn try_from(s: ClearWeightsSpec) -> Result<Self, Self::Error> {
        ClearWeights::new(s.w_s, s.w_d, s.w_npv, s.b_npv)
    }
}

/// A [`Camera`] as a file holds it: its intrinsics and its mount on the body, a position and
/// the roll, pitch (positive looks down) and yaw of a camera body that looks along its own x
/// axis, about the robot's fixed x, y and z axes (REP-103), in radians.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CameraSpec {
    intrinsics: PinholeIntrinsics,
    /// `[x, y, z]` in the robot frame, m.
    position: [f64; 3],
    roll: f64,
    pitch: f64,
    yaw: f64,
    max_range: f64,
}

impl From<Camera> for CameraSpec {
    fn from(c: Camera) -> Self {
        let t = c.pose().translation.vector;
        let body: Rotation3<f64> =
            c.pose().rotation.to_rotation_matrix() * optical_in_body().inverse();
        // A level or unturned mount comes back with rounding noise of 1e-16 rad: written as 0.
        let clean = |a: f64| if a.abs() < 1e-12 { 0.0 } else { a };
        let (roll, pitch, yaw) = body.euler_angles();
        let (roll, pitch, yaw) = (clean(roll), clean(pitch), clean(yaw));
        Self {
            intrinsics: *c.intrinsics(),
            position: [t.x, t.y, t.z],
            roll,
            pitch,
            yaw,
            max_range: c.max_range(),
        }
    }
}

impl TryFrom<CameraSpec> for Camera {
    type Error = CostmapError;
    fn try_from(s: CameraSpec) -> Result<Self, Self::Error> {
        for (name, v) in [("roll", s.roll), ("pitch", s.pitch), ("yaw", s.yaw)] {
            crate::error::finite(name, v)?;
        }
        Camera::new(
            s.intrinsics,
            mounted_pose(s.position, s.roll, s.pitch, s.yaw),
            s.max_range,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_occlusion_config_written_before_the_doubt_loads_with_it_on() {
        let old = r#"{"cost": 10.0, "speed": 0.25, "latency": 0.2, "margin": 0.1,
            "solid_margin": 0.3}"#;
        let c: crate::OcclusionConfig = serde_json::from_str(old).unwrap();
        assert_eq!(c, crate::OcclusionConfig::default());
        let off: crate::OcclusionConfig =
            serde_json::from_str(&old.replace('}', r#", "doubt_tall_solids": false}"#)).unwrap();
        assert!(!off.doubt_tall_solids);
    }

    #[test]
    fn camera_round_trips_through_its_mount() {
        let cam = Camera::looking(
            PinholeIntrinsics::default(),
            [0.4, 0.1, 0.7],
            0.3,
            0.35,
            6.0,
        )
        .unwrap();
        let json = serde_json::to_string(&cam).unwrap();
        let back: Camera = serde_json::from_str(&json).unwrap();
        assert!((back.pose().translation.vector - cam.pose().translation.vector).norm() < 1e-12);
        assert!(
            back.pose().rotation.angle_to(&cam.pose().rotation) < 1e-9,
            "{json}"
        );
        assert_eq!(back.max_range(), cam.max_range());
        let default: Camera =
            serde_json::from_str(&serde_json::to_string(&Camera::default()).unwrap()).unwrap();
        assert!(
            default
                .pose()
                .rotation
                .angle_to(&Camera::default().pose().rotation)
                < 1e-9
        );
    }

    #[test]
    fn a_camera_below_the_ground_is_refused() {
        let mut v = serde_json::to_value(Camera::default()).unwrap();
        v["position"][2] = serde_json::json!(-0.1);
        let err = serde_json::from_value::<Camera>(v).unwrap_err();
        assert!(err.to_string().contains("camera height"), "{err}");
    }

    #[test]
    fn clear_weights_refuse_what_new_refuses() {
        let ok: ClearWeights =
            serde_json::from_str(r#"{"w_s":0.3,"w_d":0.6,"w_npv":1.0,"b_npv":3.0}"#).unwrap();
        assert_eq!(ok, ClearWeights::default());
        let err = serde_json::from_str::<ClearWeights>(
            r#"{"w_s":0.3,"w_d":0.6,"w_npv":1.0,"b_npv":1.5}"#,
        )
        .unwrap_err();
        assert!(err.to_string().contains("b_npv > w_d + 1"), "{err}");
    }
}
