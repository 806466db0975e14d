//! Hidden ground and bumps through the Navigator's public API: grass the tiles cleared is
//! approached no faster than the robot can brake to a bump's speed before it, and a bump
//! becomes a lethal solid.

use vern_core::*;
use vern_nav::{CameraInput, Navigator, NavigatorConfig, SensorFrame, Status};

/// Grass across the way `x` m ahead, 0.2-0.7 m high, its depth scattered over 21 cm as grass
/// scatters a lidar's rays (no continuous surface), one return a 5 cm cell across.
fn grass_wall(x: f32) -> Vec<[f32; 3]> {
    let mut v = Vec::new();
    for i in 0..80 {
        let y = -1.975 + i as f32 * 0.05;
        for (k, z) in [0.2f32, 0.35, 0.6, 0.7].into_iter().enumerate() {
            v.push([x + 0.07 * k as f32, y, z]);
        }
    }
    v
}

fn frame<'a>(cloud: &'a [[f32; 3]], tiles: &'a [TileClassification], t: f64) -> SensorFrame<'a> {
    SensorFrame {
        cloud,
        rings: None,
        camera: CameraInput::Tiles(tiles),
        pose: Pose2::default(),
        velocity: Twist2::ZERO,
        time: t,
        collided: false,
    }
}

/// The commands of 25 cycles of a robot held at the origin with dense grass 0.9 m ahead.
fn commands(config: NavigatorConfig) -> (Vec<(Twist2, Status)>, Navigator) {
    let tiles = [TileClassification::certain(VegetationClass::DenseGrass); 4];
    let cloud = grass_wall(0.9);
    let mut nav = Navigator::standard(config).unwrap();
    let goal = Point2::new(6.0, 0.0);
    let out = (0..25)
        .map(|k| {
            let o = nav
                .step(&frame(&cloud, &tiles, k as f64 * 0.1), goal)
                .unwrap();
            (o.command, o.status)
        })
        .collect();
    (out, nav)
}

#[test]
fn grass_within_braking_distance_is_approached_on_the_braking_curve() {
    let (with, nav) = commands(NavigatorConfig::default());
    let hidden = nav.hidden_ground().unwrap();
    assert!(!hidden.cells().is_empty());
    assert!(nav.stats().hidden_slowed > 0);
    let limit = nav.stack().speed_limit().expect("hidden ground ahead");
    let body = NavigatorConfig::default().body;
    // Every command keeps within the limit; some run at it, cautiously.
    let at_limit = |c: &Twist2| limit.factor(&body.footprint, c.scaled(1.001)) < 1.0;
    assert!(
        with.iter()
            .all(|(c, _)| limit.factor(&body.footprint, *c) > 1.0 - 1e-9),
        "{with:?}"
    );
    let held: Vec<_> = with.iter().filter(|(c, _)| at_limit(c)).collect();
    assert!(!held.is_empty(), "{with:?}");
    assert!(held.iter().all(|(_, s)| matches!(s, Status::Cautious(_))));
    // None reaches a speed from which the body's front (0.55 m) would not slow to a bump's
    // speed before the grass edge at 0.9 m.
    let (front, _) = body.half_extents();
    assert!(
        with.iter()
            .all(|(c, _)| hidden.lookahead(c.speed()) <= 0.9 - front + 1e-9),
        "{with:?}"
    );
    // The grass costs more than the tiles alone made it, and stays below lethal.
    let lethal = NavigatorConfig::default()
        .vegetation
        .weights
        .lethal_threshold();
    let c = *nav
        .costmap()
        .value_at(nalgebra::Point2::new(0.975, 0.0))
        .unwrap();
    assert!(c > 0.0 && c < lethal, "{c}");

    // Without the layer the robot speeds up towards the same grass.
    let (without, nav) = commands(NavigatorConfig {
        occlusion: None,
        ..NavigatorConfig::default()
    });
    assert!(nav.hidden_ground().is_none());
    assert_eq!(nav.stats().hidden_slowed, 0);
    assert!(without.iter().any(|(c, _)| c.vx > 0.75), "{without:?}");
    let c0 = *nav
        .costmap()
        .value_at(nalgebra::Point2::new(0.975, 0.0))
        .unwrap();
    assert!(c0 < c, "{c0} !< {c}");
}

/// Walks 10 cycles towards a goal ahead over open ground, then bumps; returns the navigator.
fn bump(config: NavigatorConfig) -> Navigator {
    let mut nav = Navigator::standard(config).unwrap();
    let goal = Point2::new(6.0, 0.0);
    let mut f = SensorFrame {
        cloud: &[],
        rings: None,
        camera: CameraInput::None,
        pose: Pose2::default(),
        velocity: Twist2::ZERO,
        time: 0.0,
        collided: false,
    };
    for k in 0..10 {
        f.time = k as f64 * 0.1;
        let out = nav.step(&f, goal).unwrap();
        assert!(out.command.vx > 0.0);
    }
    f.time = 1.0;
    f.collided = true;
    nav.step(&f, goal).unwrap();
    nav
}

#[test]
fn a_bump_marks_a_lethal_solid_just_ahead_of_the_body() {
    let nav = bump(NavigatorConfig::default());
    assert_eq!(nav.stats().bumps, 1);
    let [(spot, t)] = nav.bumped() else {
        panic!("{:?}", nav.bumped())
    };
    assert_eq!(*t, 1.0);
    // Its centre one radius past the front of the body (0.55 m), straight ahead.
    assert!(
        (spot.at.x - 0.75).abs() < 1e-6 && spot.at.y.abs() < 1e-9,
        "{spot:?}"
    );
    let ahead = *nav
        .costmap()
        .value_at(nalgebra::Point2::new(0.8, 0.0))
        .unwrap();
    assert!(ahead.is_infinite(), "{ahead}");

    // Without bump memory the ground there stays free.
    let nav = bump(NavigatorConfig {
        bumps: None,
        ..NavigatorConfig::default()
    });
    assert!(nav.bumped().is_empty());
    let ahead = *nav
        .costmap()
        .value_at(nalgebra::Point2::new(0.8, 0.0))
        .unwrap();
    assert!(ahead.is_finite(), "{ahead}");
}

#[test]
fn bad_bump_config_is_refused() {
    for bumps in [
        vern_nav::BumpConfig {
            radius: f64::NAN,
            ..Default::default()
        },
        vern_nav::BumpConfig {
            fade: 0.0,
            ..Default::default()
        },
        vern_nav::BumpConfig {
            capacity: 0,
            ..Default::default()
        },
    ] {
        let config = NavigatorConfig {
            bumps: Some(bumps),
            ..NavigatorConfig::default()
        };
        assert!(Navigator::standard(config).is_err(), "{bumps:?}");
    }
}
