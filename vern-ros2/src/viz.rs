//! What the node shows RViz of the Navigator's reasons: the guide path and the chosen rollout
//! as `nav_msgs/Path`, the tiles' footprints coloured by class with their confidence, the
//! solids, the bumps and the recovery's unsafe spots as one `visualization_msgs/MarkerArray`,
//! and the camera image with the tiles drawn on it. Each is stamped with the cloud of the
//! cycle it came from, so that RViz places it by TF where the robot was then.

use vern_nav::Navigator;
use vern_nav::vern_core::{RgbImageView, UnsafeSpot, VegetationClass};

use crate::convert::RgbFrame;
use crate::msg::{
    ColorRgba, Header, Image, Marker, MarkerArray, Path, Pose, PoseStamped, Time, Vector3,
};

/// A class's colour, in the markers and the tiles image as in the classifier's reports
/// ([`vern_classify::report::class_color`](vern_nav::vern_classify::report::class_color):
/// sparse grass light green, dense grass dark green, bush orange, tree brown).
pub fn class_color(class: VegetationClass) -> [u8; 3] {
    vern_nav::vern_classify::report::class_color(class)
}

fn rgba([r, g, b]: [u8; 3], a: f32) -> ColorRgba {
    ColorRgba {
        r: f32::from(r) / 255.0,
        g: f32::from(g) / 255.0,
        b: f32::from(b) / 255.0,
        a,
    }
}

fn header(frame: &str, stamp: Time) -> Header {
    Header {
        stamp,
        frame_id: frame.to_owned(),
    }
}

fn path_of(points: impl Iterator<Item = (f64, f64)>, frame: &str, stamp: Time) -> Path {
    Path {
        header: header(frame, stamp),
        poses: points
            .map(|(x, y)| PoseStamped {
                header: header(frame, stamp),
                pose: Pose {
                    position: Vector3 { x, y, z: 0.0 },
                    ..Pose::default()
                },
            })
            .collect(),
    }
}

/// The guide path of the last cycle, in the body frame `base` (it is planned egocentric).
pub fn guide_path(nav: &Navigator, base: &str, stamp: Time) -> Path {
    path_of(nav.guide_path().iter().map(|p| (p.x, p.y)), base, stamp)
}

/// The rollout of the last command chosen, in the body frame `base`.
pub fn rollout(nav: &Navigator, base: &str, stamp: Time) -> Path {
    path_of(
        nav.planner().rollout().iter().map(|p| (p.x, p.y)),
        base,
        stamp,
    )
}

fn cylinder(
    ns: &str,
    id: i32,
    spot: &UnsafeSpot,
    height: f64,
    color: ColorRgba,
    odom: &str,
    stamp: Time,
) -> Marker {
    Marker {
        header: header(odom, stamp),
        ns: ns.to_owned(),
        id,
        kind: Marker::CYLINDER,
        action: Marker::ADD,
        pose: Pose {
            position: Vector3 {
                x: spot.at.x,
                y: spot.at.y,
                z: height / 2.0,
            },
            ..Pose::default()
        },
        scale: Vector3 {
            x: 2.0 * spot.radius,
            y: 2.0 * spot.radius,
            z: height,
        },
        color,
        ..Marker::default()
    }
}

/// The markers of the last cycle: first a delete-all, so that what the navigator no longer
/// holds goes; then, in the body frame `base`, a square a cost-map cell of each tile's
/// footprint (namespace `tiles`, coloured by the tile's class, more opaque the more confident)
/// and its class and confidence as text at the footprint's centre (`tile_labels`); in the
/// odom frame `odom`, the solid layer's lethal spots (`solids`, red, 1 m high), the solids
/// remembered from bumps (`bumps`, orange) and the recovery's unsafe spots (`unsafe`,
/// magenta discs).
pub fn markers(nav: &Navigator, base: &str, odom: &str, stamp: Time) -> MarkerArray {
    let mut markers = vec![Marker {
        header: header(base, stamp),
        action: Marker::DELETE_ALL,
        ..Marker::default()
    }];
    let footprints = nav.vegetation().footprints();
    let geometry = *footprints.geometry();
    for (i, tile) in nav.tiles().iter().enumerate() {
        let points: Vec<Vector3> = footprints
            .cells(i)
            .filter_map(|c| geometry.cell_center(c))
            .map(|p| Vector3 {
                x: p.x,
                y: p.y,
                z: 0.02,
            })
            .collect();
        if points.is_empty() {
            continue;
        }
        let n = points.len() as f64;
        let (cx, cy) = points
            .iter()
            .fold((0.0, 0.0), |(x, y), p| (x + p.x / n, y + p.y / n));
        let color = class_color(tile.class);
        let id = i32::try_from(i).unwrap_or(i32::MAX);
        markers.push(Marker {
            header: header(base, stamp),
            ns: "tiles".into(),
            id,
            kind: Marker::POINTS,
            action: Marker::ADD,
            pose: Pose::default(),
            scale: Vector3 {
                x: geometry.resolution(),
                y: geometry.resolution(),
                z: 0.0,
            },
            color: rgba(color, 0.15 + 0.5 * tile.kappa.clamp(0.0, 1.0)),
            points,
            ..Marker::default()
        });
        markers.push(Marker {
            header: header(base, stamp),
            ns: "tile_labels".into(),
            id,
            kind: Marker::TEXT_VIEW_FACING,
            action: Marker::ADD,
            pose: Pose {
                position: Vector3 {
                    x: cx,
                    y: cy,
                    z: 0.5,
                },
                ..Pose::default()
            },
            scale: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.25,
            },
            color: rgba(color, 1.0),
            text: format!("{} {:.2}", tile.class.name(), tile.kappa),
            ..Marker::default()
        });
    }
    let red = rgba([220, 30, 30], 0.8);
    for (i, spot) in nav.solids().spots().iter().enumerate() {
        let id = i32::try_from(i).unwrap_or(i32::MAX);
        markers.push(cylinder("solids", id, spot, 1.0, red, odom, stamp));
    }
    let orange = rgba([250, 150, 0], 0.9);
    for (i, (spot, _)) in nav.bumped().iter().enumerate() {
        let id = i32::try_from(i).unwrap_or(i32::MAX);
        markers.push(cylinder("bumps", id, spot, 0.6, orange, odom, stamp));
    }
    if let Some(r) = nav.recovery() {
        let magenta = rgba([230, 0, 230], 0.6);
        for (i, spot) in r.unsafe_spots().iter().enumerate() {
            let id = i32::try_from(i).unwrap_or(i32::MAX);
            markers.push(cylinder("unsafe", id, spot, 0.05, magenta, odom, stamp));
        }
    }
    MarkerArray { markers }
}

/// The camera image `frame` with each tile of the navigator's grid outlined in its class's
/// colour (3 px wide) and a bar along its top edge as long as its confidence, as an `rgb8`
/// image in `camera_frame`; `None` without tiles or when the image is not the grid's.
pub fn tiles_image(
    nav: &Navigator,
    frame: &RgbFrame,
    camera_frame: &str,
    stamp: Time,
) -> Option<Image> {
    let tiles = nav.tiles();
    let grid = nav.config().tiles;
    if tiles.len() != grid.len() || frame.width == 0 {
        return None;
    }
    RgbImageView::new(frame.width, frame.height, &frame.data).ok()?;
    let (w, h) = (frame.width, frame.height);
    let mut data = frame.data.clone();
    let mut paint = |u: u32, v: u32, c: [u8; 3]| {
        if u < w && v < h {
            let i = (v as usize * w as usize + u as usize) * 3;
            data[i..i + 3].copy_from_slice(&c);
        }
    };
    for (i, tile) in tiles.iter().enumerate() {
        let Ok(Some(r)) = grid.tile_rect(i, w, h) else {
            continue;
        };
        let c = class_color(tile.class);
        for k in 0..3u32 {
            for u in r.u0..r.u1 {
                paint(u, r.v0 + k, c);
                paint(u, r.v1.saturating_sub(1 + k), c);
            }
            for v in r.v0..r.v1 {
                paint(r.u0 + k, v, c);
                paint(r.u1.saturating_sub(1 + k), v, c);
            }
        }
        let bar = f64::from(r.u1 - r.u0) * f64::from(tile.kappa.clamp(0.0, 1.0));
        for u in r.u0..r.u0 + bar as u32 {
            for v in r.v0 + 3..r.v0 + 9 {
                paint(u, v, c);
            }
        }
    }
    crate::convert::rgb_image(w, h, &data, camera_frame, stamp).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use vern_nav::vern_core::TileClassification;
    use vern_nav::vern_core::{Point2, Pose2, Twist2};
    use vern_nav::{CameraInput, NavigatorConfig, SensorFrame};

    fn walked() -> Navigator {
        let mut nav = Navigator::standard(NavigatorConfig::default()).unwrap();
        let tiles = [
            TileClassification::certain(VegetationClass::SparseGrass),
            TileClassification::certain(VegetationClass::DenseGrass),
            TileClassification::certain(VegetationClass::Bush),
            TileClassification::certain(VegetationClass::Tree),
        ];
        let frame = SensorFrame {
            cloud: &[],
            rings: None,
            camera: CameraInput::Tiles(&tiles),
            pose: Pose2::default(),
            velocity: Twist2::ZERO,
            time: 0.0,
            collided: false,
        };
        nav.step(&frame, Point2::new(5.0, 0.0)).unwrap();
        nav
    }

    #[test]
    fn the_markers_show_every_tile_in_its_class_colour_after_a_delete_all() {
        let nav = walked();
        let m = markers(&nav, "base_link", "odom", Time::from_secs_f64(3.0));
        assert_eq!(m.markers[0].action, Marker::DELETE_ALL);
        let tiles: Vec<&Marker> = m.markers.iter().filter(|m| m.ns == "tiles").collect();
        assert_eq!(tiles.len(), 4);
        assert!(
            tiles
                .iter()
                .all(|t| t.points.len() > 10 && t.kind == Marker::POINTS)
        );
        let bush = rgba(class_color(VegetationClass::Bush), 0.0);
        assert!((tiles[2].color.r - bush.r).abs() < 1e-6);
        let labels: Vec<&str> = m
            .markers
            .iter()
            .filter(|m| m.ns == "tile_labels")
            .map(|m| m.text.as_str())
            .collect();
        assert_eq!(labels[3], "tree 1.00");
        assert!(m.markers.iter().all(|m| m.header.stamp.sec == 3));
    }

    #[test]
    fn the_paths_are_in_the_body_frame_and_the_rollout_leads_ahead() {
        let nav = walked();
        let r = rollout(&nav, "base_link", Time::default());
        assert_eq!(r.header.frame_id, "base_link");
        assert!(!r.poses.is_empty());
        let last = r.poses.last().unwrap().pose.position;
        assert!(last.x > 0.0, "{last:?}");
        let g = guide_path(&nav, "base_link", Time::default());
        assert!(!g.poses.is_empty());
    }

    /// Every topic `rviz/vern.rviz` shows is one the node uses at its defaults.
    #[test]
    fn the_shipped_rviz_config_shows_the_nodes_topics() {
        fn topics(v: &serde_yaml_ng::Value, out: &mut Vec<String>) {
            match v {
                serde_yaml_ng::Value::Mapping(m) => {
                    for (k, v) in m {
                        if k.as_str() == Some("Topic")
                            && let Some(t) = v.get("Value").and_then(|t| t.as_str())
                        {
                            out.push(t.to_owned());
                        }
                        topics(v, out);
                    }
                }
                serde_yaml_ng::Value::Sequence(s) => s.iter().for_each(|v| topics(v, out)),
                _ => {}
            }
        }
        let text = include_str!("../rviz/vern.rviz");
        let config: serde_yaml_ng::Value = serde_yaml_ng::from_str(text).unwrap();
        let mut shown = Vec::new();
        topics(&config, &mut shown);
        let mut ours = crate::params::Params::default().resolved_topics();
        let ours: Vec<String> = ours.all_mut().iter().map(|t| t.to_string()).collect();
        assert_eq!(shown.len(), 7, "{shown:?}");
        for t in &shown {
            assert!(ours.contains(t), "{t} is not one of the node's topics");
        }
    }

    #[test]
    fn the_tiles_image_outlines_each_tile_in_its_class_colour() {
        let nav = walked();
        let frame = RgbFrame {
            width: 64,
            height: 48,
            data: vec![0; 64 * 48 * 3],
        };
        let img = tiles_image(&nav, &frame, "camera", Time::default()).unwrap();
        assert_eq!(
            (img.width, img.height, img.encoding.as_str()),
            (64, 48, "rgb8")
        );
        // The top-left tile is sparse grass: its corner pixel is that colour.
        assert_eq!(&img.data[0..3], &class_color(VegetationClass::SparseGrass));
        // The bottom-right one a tree.
        let last = img.data.len() - 3;
        assert_eq!(&img.data[last..], &class_color(VegetationClass::Tree));
        // An image of no pixel gives none.
        assert!(tiles_image(&nav, &RgbFrame::default(), "camera", Time::default()).is_none());
    }
}
