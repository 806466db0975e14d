//! A camera frame that cannot be used costs its tiles, never the cycle: the navigator plans on
//! the lidar and the class memory and says why the frame was dropped.
#![cfg(feature = "classifier")]

use std::path::PathBuf;

use vern_core::*;
use vern_nav::vern_classify::{VegetationClassifier, candle_core::Device};
use vern_nav::{CameraInput, FrameDrop, Navigator, NavigatorConfig, SensorFrame, Status};

fn navigator() -> Navigator {
    let weights = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../weights/vern-small");
    let classifier = VegetationClassifier::load(weights, &Device::Cpu).unwrap();
    Navigator::standard(NavigatorConfig::default())
        .unwrap()
        .with_classifier(Box::new(classifier))
}

fn step(nav: &mut Navigator, camera: CameraInput<'_>, time: f64) -> vern_nav::StepOutput {
    let cloud = [[f32::NAN; 3]; 16];
    let frame = SensorFrame {
        cloud: &cloud,
        rings: None,
        camera,
        // Walking at 0.4 m/s, as commanded: no recovery has cause to start.
        pose: Pose2::new(0.4 * time, 0.0, 0.0),
        velocity: Twist2::ZERO,
        time,
        collided: false,
    };
    nav.step(&frame, Point2::new(5.0, 0.0)).unwrap()
}

fn view(width: u32, height: u32, px: &[u8]) -> CameraInput<'_> {
    CameraInput::Image(RgbImageView::new(width, height, px).unwrap())
}

fn grey(width: u32, height: u32) -> Vec<u8> {
    vec![128; width as usize * height as usize * 3]
}

#[test]
fn unusable_frames_are_dropped_with_a_reason_and_the_cycle_still_commands() {
    let mut nav = navigator();
    let (good, tiny, portrait, small) =
        (grey(640, 480), grey(1, 1), grey(480, 640), grey(192, 144));

    let out = step(&mut nav, view(640, 480, &good), 0.0);
    assert!(out.classified && out.dropped.is_none());

    // 1 x 1: the camera's shape at a tiny scale, but smaller than the 2 x 2 tile grid.
    let out = step(&mut nav, view(1, 1, &tiny), 1.0);
    assert_eq!(out.dropped, Some(FrameDrop::Classifier));
    assert!(!out.classified);
    assert_eq!(out.status, Status::Moving);
    assert!(out.command.vx > 0.0, "{out:?}");
    let e = nav
        .dropped_frame_error()
        .expect("the classifier's error is kept");
    assert!(e.to_string().contains("1 x 1"), "{e}");

    // A portrait frame of a landscape camera would be projected with the wrong homography.
    let out = step(&mut nav, view(480, 640, &portrait), 2.0);
    assert_eq!(
        out.dropped,
        Some(FrameDrop::SizeMismatch {
            width: 480,
            height: 640,
            expected_width: 640,
            expected_height: 480
        })
    );
    assert!(out.command.vx > 0.0, "{out:?}");

    // The camera's image downscaled (192 x 144 of 640 x 480) is used.
    let out = step(&mut nav, view(192, 144, &small), 3.0);
    assert!(out.classified && out.dropped.is_none(), "{out:?}");
    assert_eq!(nav.stats().dropped_frames, 2);
    assert_eq!(nav.stats().classifications, 2);
}

#[test]
fn a_stalled_clock_is_reported_and_counted() {
    let mut nav = navigator();
    assert!(!step(&mut nav, CameraInput::None, 4.0).clock_stalled);
    // The same time again (the pose too, as a frozen driver repeats it).
    assert!(step(&mut nav, CameraInput::None, 4.0).clock_stalled);
    assert!(step(&mut nav, CameraInput::None, 4.0).clock_stalled);
    assert!(!step(&mut nav, CameraInput::None, 4.1).clock_stalled);
    assert_eq!(nav.stats().stalled_cycles, 2);
}
