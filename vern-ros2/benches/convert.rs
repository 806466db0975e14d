//! The node's per-message conversions at a VLP-16's and a camera's sizes, TF's insert and
//! lookup, and one controller cycle: what the node adds to the Navigator's own cycle.
//!
//! ```text
//! cargo bench -p vern-ros2 --bench convert
//! ```

#![allow(missing_docs)] // criterion_group! generates undocumented items.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vern_ros2::controller::Controller;
use vern_ros2::convert::{
    CloudLimits, RgbFrame, cloud_points, image_rgb, occupancy_grid, transform_msg,
};
use vern_ros2::msg::{Image, Odometry, PointCloud2, PointField, PoseStamped, TfMessage, Time};
use vern_ros2::params::Params;
use vern_ros2::tf::TfBuffer;

/// A VLP-16 cloud as the Velodyne driver publishes it: 16 rings of 1800 points, x, y, z,
/// intensity, ring and time (22 bytes, 4 of padding: a 26-byte step), the lidar `height` m
/// above the frame's origin.
fn vlp16(height: f32) -> PointCloud2 {
    let (rings, width, step) = (16usize, 1800usize, 26usize);
    let mut data = vec![0u8; rings * width * step];
    for r in 0..rings {
        for k in 0..width {
            let a = k as f32 * core::f32::consts::TAU / width as f32;
            let e = (-15.0 + 2.0 * r as f32).to_radians();
            let d = 5.0;
            let p = [
                d * e.cos() * a.cos(),
                d * e.cos() * a.sin(),
                d * e.sin() + height,
            ];
            let o = (r * width + k) * step;
            for (i, v) in p.iter().enumerate() {
                data[o + 4 * i..o + 4 * i + 4].copy_from_slice(&v.to_le_bytes());
            }
        }
    }
    let field = |name: &str, offset, datatype| PointField {
        name: name.into(),
        offset,
        datatype,
        count: 1,
    };
    PointCloud2 {
        height: rings as u32,
        width: width as u32,
        fields: vec![
            field("x", 0, PointField::FLOAT32),
            field("y", 4, PointField::FLOAT32),
            field("z", 8, PointField::FLOAT32),
            field("intensity", 12, PointField::FLOAT32),
            field("ring", 16, PointField::UINT16),
            field("time", 18, PointField::FLOAT32),
        ],
        point_step: step as u32,
        row_step: (width * step) as u32,
        data,
        ..Default::default()
    }
}

fn bench(c: &mut Criterion) {
    let cloud = vlp16(0.6);
    let mut points = Vec::new();
    c.bench_function("cloud_points_vlp16_16x1800", |b| {
        b.iter(|| cloud_points(black_box(&cloud), None, CloudLimits::default(), &mut points))
    });
    let mount = nalgebra::Isometry3::translation(0.0, 0.0, 0.6);
    c.bench_function("cloud_points_vlp16_mounted", |b| {
        b.iter(|| {
            cloud_points(
                black_box(&cloud),
                Some(&mount),
                CloudLimits::default(),
                &mut points,
            )
        })
    });
    let image = Image {
        width: 640,
        height: 480,
        encoding: "bgr8".into(),
        step: 640 * 3,
        data: vec![90; 640 * 3 * 480],
        ..Default::default()
    };
    let mut frame = RgbFrame::default();
    c.bench_function("image_bgr8_640x480", |b| {
        b.iter(|| image_rgb(black_box(&image), &mut frame))
    });

    let params = Params::from_yaml("classifier: {weights: null}").expect("valid parameters");
    let mut controller = Controller::new(params).expect("a navigator");
    c.bench_function("occupancy_grid_200x200", |b| {
        b.iter(|| {
            occupancy_grid(
                black_box(controller.navigator().costmap()),
                46.0,
                "base_link",
                Time::default(),
            )
        })
    });
    // The robot's TF: a lidar 0.6 m up on /tf_static, the body in odom and odom in map on
    // /tf at 50 Hz for the buffer's 10 s.
    let lift = nalgebra::Isometry3::translation(0.0, 0.0, 0.6);
    let mut tf = TfBuffer::new(10.0, 0.2);
    tf.insert("base_link", "velodyne", lift, None)
        .expect("a valid transform");
    for i in 1..=500 {
        let t = f64::from(i) * 0.02;
        let body = nalgebra::Isometry3::new(
            nalgebra::Vector3::new(t, 0.0, 0.0),
            nalgebra::Vector3::z() * (0.1 * t),
        );
        tf.insert("odom", "base_link", body, Some(t))
            .expect("a valid transform");
        tf.insert("map", "odom", nalgebra::Isometry3::identity(), Some(t))
            .expect("a valid transform");
    }
    c.bench_function("tf_lookup_map_to_lidar_interpolated", |b| {
        b.iter(|| tf.lookup(black_box("map"), black_box("velodyne"), Some(7.391)))
    });
    let mut t = 10.0;
    c.bench_function("tf_insert_dynamic_full_buffer", |b| {
        b.iter(|| {
            t += 0.02;
            tf.insert("odom", "base_link", black_box(lift), Some(t))
        })
    });
    let mut cloud = vlp16(0.0);
    cloud.header.frame_id = "velodyne".into();
    controller.on_tf(
        &TfMessage {
            transforms: vec![transform_msg(
                "base_link",
                "velodyne",
                &lift,
                Time::default(),
            )],
        },
        true,
        0.0,
    );
    controller.on_cloud(&cloud, 0.0);
    assert_eq!(
        controller.refused().total(),
        0,
        "TF places the bench's cloud"
    );
    let mut goal = PoseStamped::default();
    goal.pose.position.x = 25.0;
    controller.on_odom(&Odometry::default(), 0.0);
    controller.on_goal(&goal, 0.0);
    let mut now = 0.0;
    // One cycle as the node runs it: the cloud (in the lidar's frame, placed by TF) and
    // odometry taken, the Navigator stepped.
    c.bench_function("controller_cycle_vlp16_lidar_only", |b| {
        b.iter(|| {
            now += 0.1;
            controller.on_odom(&Odometry::default(), now);
            controller.on_cloud(&cloud, now);
            black_box(controller.tick(now))
        })
    });
}

/// What the node builds for RViz and `ros2 param` at their rates, on a navigator that has
/// planned once: the markers and the rollout, and every parameter flattened.
fn bench_viz(c: &mut Criterion) {
    use vern_nav::vern_core::{Point2, Pose2, TileClassification, Twist2, VegetationClass};
    use vern_nav::{CameraInput, Navigator, NavigatorConfig, SensorFrame};
    let mut nav = Navigator::standard(NavigatorConfig::default()).expect("a navigator");
    let tiles = [TileClassification::certain(VegetationClass::DenseGrass); 4];
    let frame = SensorFrame {
        cloud: &[],
        rings: None,
        camera: CameraInput::Tiles(&tiles),
        pose: Pose2::default(),
        velocity: Twist2::ZERO,
        time: 0.0,
        collided: false,
    };
    nav.step(&frame, Point2::new(5.0, 0.0)).expect("a cycle");
    c.bench_function("viz_markers_four_tiles", |b| {
        b.iter(|| vern_ros2::viz::markers(black_box(&nav), "base_link", "odom", Time::default()))
    });
    c.bench_function("viz_rollout", |b| {
        b.iter(|| vern_ros2::viz::rollout(black_box(&nav), "base_link", Time::default()))
    });
    let params = Params::default();
    c.bench_function("param_server_flatten_defaults", |b| {
        b.iter(|| vern_ros2::param_server::flatten(black_box(&params)))
    });
}

criterion_group!(benches, bench, bench_viz);
criterion_main!(benches);
