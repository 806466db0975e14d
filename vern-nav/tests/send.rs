//! The Navigator and its seams cross threads: a ROS 2 executor or an async task owns it.

use vern_core::{Point2, Pose2, Twist2};
use vern_nav::{CameraInput, Navigator, NavigatorConfig, SensorFrame, Status};

/// Compiles only for `Send` types.
fn assert_send<T: Send>() {}

#[test]
fn the_navigator_and_its_boxed_parts_are_send() {
    assert_send::<Navigator>();
    assert_send::<Box<dyn vern_core::TileClassifier>>();
    assert_send::<Box<dyn vern_core::LocalPlanner>>();
    assert_send::<Box<dyn vern_core::RecoveryBehavior>>();
}

#[test]
fn a_navigator_built_here_steps_in_another_thread() {
    let mut nav = Navigator::standard(NavigatorConfig::default()).unwrap();
    let status = std::thread::spawn(move || {
        let cloud = [[f32::NAN; 3]; 16];
        let frame = SensorFrame {
            cloud: &cloud,
            rings: None,
            camera: CameraInput::None,
            pose: Pose2::default(),
            velocity: Twist2::ZERO,
            time: 0.0,
            collided: false,
        };
        nav.step(&frame, Point2::new(5.0, 0.0))
            .map(|out| out.status)
    })
    .join()
    .expect("the thread ran")
    .unwrap();
    assert_eq!(status, Status::Moving);
}
