//! One full control cycle of the Navigator on a scenario-3 scene (trees, bushes and a band of
//! dense grass 2.5 m ahead), a 16 x 900 lidar cloud and a 192 x 144 image:
//!
//! - `navigator/cycle_memory`: slicing, the blind-zone memory, `C_VA` from the class memory,
//!   the Spot DWA (11 x 21 samples, 25 states) and the recovery monitor, the classifier not due;
//! - `navigator/cycle_classify`: the same plus the classifier on the image's four tiles
//!   (the committed MobileNetV3-Small 0.5 at 64 x 64), as on every fifth cycle at 10 Hz;
//! - `navigator/cycle_experience`: the classify cycle with the experience on
//!   (`NavigatorConfig::experience`): the four tiles kept pending with their features, and
//!   the body followed over the footprints of the 120 tiles of the last 30 s;
//! - `navigator/cycle_holonomic`: the memory cycle with the holonomic DWA (7 x 15 x 7);
//! - `navigator/cycle_paper`: the memory cycle of the paper's method alone (`vern_paper`: no
//!   solid detectors, guide path, occlusion layer or bump memory), for what those cost.
//!
//! With 2 CPU threads (`RAYON_NUM_THREADS=2`, set here when unset).
//!
//! ```text
//! cargo bench -p vern-eval --bench navigator
//! ```
#![allow(missing_docs)] // criterion_group! generates undocumented items.

mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group};
use vern_classify::{VegetationClassifier, candle_core::Device};
use vern_core::{Point2, Pose2, Twist2};
use vern_eval::eval::{EvalConfig, Method, navigator_config_for, navigator_for};
use vern_nav::{CameraInput, ExperienceConfig, Navigator, SensorFrame};
use vern_sim::{Camera, CameraConfig, Lidar, LidarConfig, Light, Scenario, SimRng};

fn navigator_bench(c: &mut Criterion) {
    let world = Scenario::DenseGrassTreesBushes.generate(3);
    let pose_w = world.start;
    let mut lidar = Lidar::new(LidarConfig {
        azimuths: 900,
        ..LidarConfig::default()
    })
    .unwrap();
    let scan = lidar.scan(&world, pose_w, &mut SimRng::new(1));
    let mut camera = Camera::new(CameraConfig::default().resized(192, 144)).unwrap();
    let image = camera.render(&world, pose_w, &Light::default(), &mut SimRng::new(2));
    let weights = vern_eval::DEFAULT_WEIGHTS;
    let classifier = VegetationClassifier::load(weights, &Device::Cpu).unwrap();
    let goal = Point2::new(world.goal.x, world.goal.y);
    let cfg = EvalConfig::default();

    let mut g = c.benchmark_group("navigator");
    g.sample_size(30);
    for (name, method, classify, experience) in [
        ("cycle_memory", Method::Vern, false, false),
        ("cycle_classify", Method::Vern, true, false),
        ("cycle_experience", Method::Vern, true, true),
        ("cycle_holonomic", Method::VernHolonomic, false, false),
        ("cycle_paper", Method::VernPaper, false, false),
    ] {
        let mut nav = if experience {
            let mut config = navigator_config_for(method, &cfg);
            config.experience = Some(ExperienceConfig::default());
            Navigator::standard(config)
                .unwrap()
                .with_classifier(Box::new(classifier.clone()))
        } else {
            navigator_for(method, Some(&classifier), &cfg).unwrap()
        };
        let mut time = 0.0;
        g.bench_function(name, |b| {
            b.iter(|| {
                // Time moves on, the pose stays: every cycle sees the same scene.
                time += if classify { 1.0 } else { 0.0 };
                let frame = SensorFrame {
                    cloud: &scan.points,
                    rings: Some(scan.rings),
                    camera: if classify || time == 0.0 {
                        CameraInput::Image(image.view().unwrap())
                    } else {
                        CameraInput::None
                    },
                    pose: Pose2::default(),
                    velocity: Twist2::new(0.5, 0.0, 0.0),
                    time,
                    collided: false,
                };
                black_box(nav.step(&frame, goal).unwrap())
            })
        });
    }
    g.finish();
}

criterion_group!(benches, navigator_bench);

fn main() {
    common::set_threads(2);
    benches();
    Criterion::default().configure_from_args().final_summary();
}
