//! The Navigator through its public API: statuses, the classifier's rate, swapped parts, bad
//! input.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use vern_core::*;
use vern_costmap::{PermeabilityConfig, SolidLayerConfig};
use vern_nav::{
    CameraInput, FrameDrop, Navigator, NavigatorConfig, NavigatorError, SensorFrame, Status,
    StepOutput,
};
use vern_planner::{DwaConfig, DwaPlanner};
use vern_recovery::RecoveryChain;

/// A classifier that calls every tile dense grass and counts its calls.
struct CountingGrass(Arc<AtomicUsize>);

impl TileClassifier for CountingGrass {
    fn classify_into(
        &mut self,
        _image: RgbImageView<'_>,
        tiles: TileGrid,
        out: &mut Vec<TileClassification>,
    ) -> Result<()> {
        self.0.fetch_add(1, Ordering::Relaxed);
        out.clear();
        out.extend(
            (0..tiles.len()).map(|_| TileClassification::certain(VegetationClass::DenseGrass)),
        );
        Ok(())
    }
}

/// A wall of returns across the path `x` m ahead, 0.1-1.0 m high (grass or not, by the
/// tiles), its depth scattered over 21 cm as grass scatters a lidar's rays: no two neighbours
/// of the cloud lie within 5 cm of range, so none is a continuous surface.
fn wall(x: f32) -> Vec<[f32; 3]> {
    let mut v = Vec::new();
    for i in 0..80 {
        let y = -2.0 + i as f32 * 0.05;
        for (k, z) in [0.2f32, 0.35, 0.6, 0.7].into_iter().enumerate() {
            v.push([x + 0.07 * k as f32, y, z]);
        }
    }
    v
}

/// Returns all around the robot at `r` m, 0.2 and 0.4 m high.
fn ring(r: f32) -> Vec<[f32; 3]> {
    let mut v = Vec::new();
    for i in 0..360 {
        let a = (i as f32).to_radians();
        for z in [0.2f32, 0.4] {
            v.push([r * a.cos(), r * a.sin(), z]);
        }
    }
    v
}

fn frame<'a>(
    cloud: &'a [[f32; 3]],
    camera: CameraInput<'a>,
    pose: Pose2<Odom>,
    t: f64,
) -> SensorFrame<'a> {
    SensorFrame {
        cloud,
        rings: None,
        camera,
        pose,
        velocity: Twist2::ZERO,
        time: t,
        collided: false,
    }
}

/// Four tiles, each certain it sees dense grass.
fn dense_grass_tiles() -> [TileClassification; 4] {
    [TileClassification::certain(VegetationClass::DenseGrass); 4]
}

/// The default navigator's lethal threshold of `C_VA`.
fn lethal_threshold() -> f32 {
    NavigatorConfig::default()
        .vegetation
        .weights
        .lethal_threshold()
}

#[test]
fn reached_at_the_goal_and_moving_towards_it() {
    let mut nav = Navigator::standard(NavigatorConfig::default()).unwrap();
    let goal = Point2::new(3.0, 0.0);
    let out = nav
        .step(&frame(&[], CameraInput::None, Pose2::default(), 0.0), goal)
        .unwrap();
    assert_eq!(out.status, Status::Moving);
    assert!(out.command.vx > 0.0);
    let out = nav
        .step(
            &frame(&[], CameraInput::None, Pose2::new(2.8, 0.1, 0.0), 0.1),
            goal,
        )
        .unwrap();
    assert_eq!(out.status, Status::Reached);
    assert!(out.command.is_zero());
}

/// Walks `nav` in the open for 4 s towards `goal`, the commands integrated into the pose.
fn walk_open(nav: &mut Navigator, goal: Point2<Odom>) -> Pose2<Odom> {
    let mut pose = Pose2::default();
    let mut velocity = Twist2::ZERO;
    for k in 0..40 {
        let mut f = frame(&[], CameraInput::None, pose, k as f64 * 0.1);
        f.velocity = velocity;
        let c = nav.step(&f, goal).unwrap().command;
        velocity = c;
        let (s, co) = pose.yaw.sin_cos();
        pose = Pose2::new(
            pose.x + 0.1 * (c.vx * co - c.vy * s),
            pose.y + 0.1 * (c.vx * s + c.vy * co),
            pose.yaw + 0.1 * c.wz,
        );
    }
    pose
}

#[test]
fn a_followed_path_leads_the_robot_its_way_and_not_straight_to_the_goal() {
    // The goal lies ahead and to the left; the path goes round by the right.
    let goal = Point2::new(4.0, 2.0);
    let mut nav = Navigator::standard(NavigatorConfig::default()).unwrap();
    let straight = walk_open(&mut nav, goal);
    assert!(straight.y > 0.3, "{straight:?}");
    let mut nav = Navigator::standard(NavigatorConfig::default()).unwrap();
    let path: Vec<Point2<Odom>> = [(0.0, 0.0), (2.0, -2.0), (4.0, -2.0), (4.0, 2.0)]
        .iter()
        .map(|&(x, y)| Point2::new(x, y))
        .collect();
    nav.follow_path(&path).unwrap();
    let along = walk_open(&mut nav, goal);
    assert!(along.y < -0.3, "{along:?}");
    assert!(nav.remaining_path(along.position()).unwrap() < 8.5);
}

#[test]
fn grass_tiles_clear_a_wall_that_stops_the_lidar_only_planner() {
    let cloud = wall(1.6);
    let goal = Point2::new(5.0, 0.0);
    let lethal = lethal_threshold();
    // Without tiles the wall keeps C_low: lethal, and the planner brakes before it.
    let mut nav = Navigator::standard(NavigatorConfig::default()).unwrap();
    let (mut x, mut seen_from) = (0.0, 0.0);
    let mut velocity = Twist2::ZERO;
    for k in 0..40 {
        // The cost map of a cycle is the one of the cloud seen from where the robot stood.
        seen_from = x;
        let cloud = wall(1.6 - x as f32);
        let out = nav
            .step(
                &SensorFrame {
                    velocity,
                    ..frame(
                        &cloud,
                        CameraInput::None,
                        Pose2::new(x, 0.0, 0.0),
                        k as f64 * 0.1,
                    )
                },
                goal,
            )
            .unwrap();
        velocity = out.command;
        x += out.command.vx * 0.1;
    }
    let c = *nav
        .costmap()
        .value_at(nalgebra::Point2::new(1.62 - seen_from, 0.0))
        .unwrap();
    assert!(c >= lethal, "{c} at x = {x}");
    assert!(
        x < 1.6 - 0.55,
        "the lidar-only navigator drove into the wall: x = {x}"
    );
    // The same wall seen as dense grass is pliable: the navigator drives on.
    let tiles = dense_grass_tiles();
    let mut nav = Navigator::standard(NavigatorConfig::default()).unwrap();
    let out = nav
        .step(
            &frame(&cloud, CameraInput::Tiles(&tiles), Pose2::default(), 0.0),
            goal,
        )
        .unwrap();
    assert!(out.classified);
    assert!(
        matches!(out.status, Status::Moving | Status::Cautious(_)),
        "{out:?}"
    );
    assert!(out.command.vx > 0.0);
    // C_VA marks the wall pliable, below the lethal threshold.
    let c = *nav
        .costmap()
        .value_at(nalgebra::Point2::new(1.62, 0.0))
        .unwrap();
    assert!(c > 0.0 && c < lethal, "{c}");
}

/// An organised cloud (16 rings 2 degrees apart from -15, 360 azimuths) of a bush 0.4 m tall
/// whose front is `range(azimuth)` m away within 15 degrees of straight ahead; every other ray
/// returns nothing.
fn bush_cloud(range: impl Fn(usize) -> f32) -> Vec<[f32; 3]> {
    let mut v = vec![[f32::NAN; 3]; 16 * 360];
    for ring in 0..16 {
        let el = (-15.0 + 2.0 * ring as f32).to_radians();
        for a in (0..=15).chain(345..360) {
            let r = range(a);
            let z = 0.6 + r * el.tan();
            if (0.0..0.4).contains(&z) {
                let az = (a as f32).to_radians();
                v[ring * 360 + a] = [r * az.cos(), r * az.sin(), z];
            }
        }
    }
    v
}

#[test]
fn a_bush_in_a_tile_of_grass_stays_lethal() {
    let tiles = dense_grass_tiles();
    let goal = Point2::new(5.0, 0.0);
    let lethal = lethal_threshold();
    let cost_ahead = |config: NavigatorConfig, cloud: &[[f32; 3]]| {
        let mut nav = Navigator::standard(config).unwrap();
        nav.step(
            &SensorFrame {
                rings: Some(16),
                ..frame(cloud, CameraInput::Tiles(&tiles), Pose2::default(), 0.0)
            },
            goal,
        )
        .unwrap();
        *nav.costmap()
            .value_at(nalgebra::Point2::new(1.6, 0.0))
            .unwrap()
    };
    // A solid front: its returns lie at one range along each ring.
    let solid = bush_cloud(|_| 1.6);
    assert!(cost_ahead(NavigatorConfig::default(), &solid) >= lethal);
    // The tiles alone would clear it.
    let tiles_only = NavigatorConfig {
        solids: SolidLayerConfig {
            continuous: None,
            permeability: None,
            ..SolidLayerConfig::default()
        },
        ..NavigatorConfig::default()
    };
    let c = cost_ahead(tiles_only, &solid);
    assert!(c > 0.0 && c < lethal, "{c}");
    // Grass: the ranges of neighbouring rays scattered by 6 cm or more are cleared.
    let grass = bush_cloud(|a| 1.6 + 0.06 * (a % 3) as f32);
    let c = cost_ahead(NavigatorConfig::default(), &grass);
    assert!(c > 0.0 && c < lethal, "{c}");
}

/// An organised cloud (16 rings 2 degrees apart from -15, 360 azimuths, from a lidar 0.9 m
/// up as the default mount) of a person 1.55 m ahead within 8 degrees of straight ahead, seen
/// through grass: of the rays towards the person, one in five (by `seed`) reaches it, the
/// others stop in the grass between 0.6 and 1.4 m; every other ray returns nothing.
fn person_through_grass(seed: u64) -> Vec<[f32; 3]> {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f32 / (1u64 << 53) as f32
    };
    let mut v = vec![[f32::NAN; 3]; 16 * 360];
    for ring in 0..16 {
        let el = (-15.0 + 2.0 * ring as f32).to_radians();
        for a in (0..=8).chain(352..360) {
            let r = if next() < 0.2 {
                1.55
            } else {
                0.6 + 0.8 * next()
            };
            let az = (a as f32).to_radians();
            v[ring * 360 + a] = [r * az.cos(), r * az.sin(), 0.9 + r * el.tan()];
        }
    }
    v
}

#[test]
fn a_person_seen_through_moving_grass_is_lethal_with_the_ray_tracing_on() {
    let tiles = dense_grass_tiles();
    let goal = Point2::new(5.0, 0.0);
    let lethal = lethal_threshold();
    // One second of scans from a robot standing still; the costs at the person and in the
    // grass in front of it.
    let costs = |config: NavigatorConfig| {
        let mut nav = Navigator::standard(config).unwrap();
        for k in 0..10 {
            let cloud = person_through_grass(k);
            nav.step(
                &SensorFrame {
                    rings: Some(16),
                    ..frame(
                        &cloud,
                        CameraInput::Tiles(&tiles),
                        Pose2::default(),
                        k as f64 * 0.1,
                    )
                },
                goal,
            )
            .unwrap();
        }
        // The highest cost over the cells of a box, 5 cm apart.
        let max_over = |x: [f64; 2], y: [f64; 2]| {
            let mut m = 0.0f32;
            let mut px = x[0];
            while px <= x[1] {
                let mut py = y[0];
                while py <= y[1] {
                    m = m.max(
                        *nav.costmap()
                            .value_at(nalgebra::Point2::new(px, py))
                            .unwrap(),
                    );
                    py += 0.05;
                }
                px += 0.05;
            }
            m
        };
        (
            max_over([1.5, 1.6], [-0.2, 0.2]),
            max_over([0.6, 1.2], [-0.1, 0.1]),
        )
    };
    // These grass returns are drawn afresh each scan, as from blades that move: with the ray
    // tracing turned on, the cells that end every ray reaching them are the person's.
    let (person, grass) = costs(NavigatorConfig {
        solids: SolidLayerConfig {
            permeability: Some(PermeabilityConfig::default()),
            ..SolidLayerConfig::default()
        },
        ..NavigatorConfig::default()
    });
    assert!(person >= lethal, "{person}");
    assert!(grass < lethal, "{grass}");
    // The broken runs are no continuous surface: without the ray tracing (the default) the
    // tiles clear it.
    let (person, _) = costs(NavigatorConfig::default());
    assert!(person > 0.0 && person < lethal, "{person}");
}

#[test]
fn the_classifier_runs_at_its_own_rate() {
    let calls = Arc::new(AtomicUsize::new(0));
    let mut nav = Navigator::standard(NavigatorConfig {
        classify_period: 0.5,
        ..NavigatorConfig::default()
    })
    .unwrap()
    .with_classifier(Box::new(CountingGrass(calls.clone())));
    let px = vec![90u8; 64 * 48 * 3];
    let image = RgbImageView::new(64, 48, &px).unwrap();
    let mut classified = 0;
    for k in 0..20 {
        let out = nav
            .step(
                &frame(
                    &[],
                    CameraInput::Image(image),
                    Pose2::default(),
                    k as f64 * 0.1,
                ),
                Point2::new(8.0, 0.0),
            )
            .unwrap();
        classified += usize::from(out.classified);
    }
    // 2 s at 10 Hz with a 0.5 s period: at 0, 0.5, 1.0 and 1.5 s.
    assert_eq!(calls.load(Ordering::Relaxed), 4);
    assert_eq!(classified, 4);
    assert_eq!(nav.stats().classifications, 4);
    assert_eq!(nav.tiles().len(), 4);
}

#[test]
fn a_boxed_planner_and_no_recovery_swap_in() {
    let planner = DwaPlanner::new(DwaConfig::spot_holonomic(), vern_core::Body::spot()).unwrap();
    let mut nav =
        Navigator::new(NavigatorConfig::default(), None, Box::new(planner), None).unwrap();
    assert!(nav.recovery().is_none());
    // A wall all around, touching the body: frozen, and without recovery it stays frozen.
    let cloud = ring(0.6);
    for k in 0..60 {
        let out = nav
            .step(
                &frame(&cloud, CameraInput::None, Pose2::default(), k as f64 * 0.1),
                Point2::new(5.0, 0.0),
            )
            .unwrap();
        assert_eq!(out.status, Status::Frozen);
    }
    assert_eq!(nav.stats().frozen_cycles, 60);
}

/// A navigator with the Spot preset and the standard recovery chain that has walked 2 m east
/// over empty ground (safe points behind), standing at (2, 0); the time of its next cycle.
fn walked_two_metres() -> (Navigator, f64) {
    let mut nav = Navigator::new(
        NavigatorConfig::default(),
        None,
        Box::new(DwaPlanner::new(DwaConfig::spot(), vern_core::Body::spot()).unwrap()),
        Some(Box::new(RecoveryChain::standard())),
    )
    .unwrap();
    let mut t = 0.0;
    for k in 0..20 {
        nav.step(
            &frame(
                &[],
                CameraInput::None,
                Pose2::new(k as f64 * 0.1, 0.0, 0.0),
                t,
            ),
            Point2::new(6.0, 0.0),
        )
        .unwrap();
        t += 0.1;
    }
    (nav, t)
}

/// One cycle of the navigator of [`walked_two_metres`], still at (2, 0), seeing `cloud`; the
/// time moves on by a cycle.
fn step_at_two_metres(nav: &mut Navigator, cloud: &[[f32; 3]], t: &mut f64) -> StepOutput {
    let out = nav
        .step(
            &frame(cloud, CameraInput::None, Pose2::new(2.0, 0.0, 0.0), *t),
            Point2::new(6.0, 0.0),
        )
        .unwrap();
    *t += 0.1;
    out
}

#[test]
fn a_wall_just_ahead_is_backed_away_from() {
    // A wall appears 5 cm off the nose: the planner stops, then moves off it (backing or
    // turning away), never walking on into it.
    let (mut nav, mut t) = walked_two_metres();
    let cloud = wall(0.6);
    let mut moved_off = false;
    for k in 0..10 {
        let out = step_at_two_metres(&mut nav, &cloud, &mut t);
        assert!(out.command.vx <= 0.05, "cycle {k}: {out:?}");
        moved_off |= out.status == Status::Moving && out.command != Twist2::ZERO;
    }
    assert!(moved_off);
}

#[test]
fn freezing_starts_the_recovery() {
    // Boxed in 5 cm off the nose and the tail and 5 cm off each side: the planner can
    // neither walk nor turn, and the recovery takes over, without turning.
    let (mut nav, mut t) = walked_two_metres();
    let mut cloud = Vec::new();
    for i in 0..=24 {
        let a = -0.6 + i as f32 * 0.05;
        for z in [0.2f32, 0.35, 0.6, 0.7] {
            cloud.extend([
                [0.6, a * 0.5, z],
                [-0.6, a * 0.5, z],
                [a, 0.3, z],
                [a, -0.3, z],
            ]);
        }
    }
    let mut recovering = None;
    for _ in 0..10 {
        let out = step_at_two_metres(&mut nav, &cloud, &mut t);
        if let Status::Recovering(p) = out.status {
            recovering = Some((p, out.command));
            break;
        }
    }
    let (p, cmd) = recovering.expect("no recovery started");
    assert_eq!(p, Phenomenon::Freezing);
    assert_eq!(cmd.wz, 0.0, "{cmd:?}");
    assert_eq!(nav.stats().recoveries, 1);
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut nav = Navigator::standard(NavigatorConfig::default()).unwrap();
    let goal = Point2::new(3.0, 0.0);
    let e = nav
        .step(
            &frame(&[], CameraInput::None, Pose2::new(f64::NAN, 0.0, 0.0), 0.0),
            goal,
        )
        .unwrap_err();
    assert!(matches!(e, NavigatorError::BadInput(_)), "{e}");
    assert!(
        nav.step(
            &frame(&[], CameraInput::None, Pose2::default(), 0.0),
            Point2::new(f64::INFINITY, 0.0)
        )
        .is_err()
    );
    nav.step(&frame(&[], CameraInput::None, Pose2::default(), 1.0), goal)
        .unwrap();
    let e = nav
        .step(&frame(&[], CameraInput::None, Pose2::default(), 0.5), goal)
        .unwrap_err();
    assert!(e.to_string().contains("backwards"), "{e}");
    // Tiles of the wrong count are dropped, not the cycle.
    let tiles = [TileClassification::certain(VegetationClass::Bush); 3];
    let out = nav
        .step(
            &frame(&[], CameraInput::Tiles(&tiles), Pose2::default(), 2.0),
            goal,
        )
        .unwrap();
    assert_eq!(
        out.dropped,
        Some(FrameDrop::TileCount {
            expected: 4,
            got: 3
        })
    );
    assert!(!out.classified);
    // NaN points are skipped and counted, not an error.
    let cloud = [[f32::NAN; 3], [1.0, 0.0, 0.3]];
    nav.step(
        &frame(&cloud, CameraInput::None, Pose2::default(), 3.0),
        goal,
    )
    .unwrap();
    assert_eq!(nav.stats().skipped_points, 1);
    // Config.
    let bad = NavigatorConfig {
        classify_period: -1.0,
        ..NavigatorConfig::default()
    };
    assert!(matches!(
        Navigator::standard(bad),
        Err(NavigatorError::InvalidConfig(vern_core::ConfigViolation {
            field: "classify_period",
            ..
        }))
    ));
}

/// The cost of a spot's centre in a recovery request's `costmap` and `without_own_spots`.
type SpotCosts = Option<(f32, Option<f32>)>;

/// A recovery that starts on the first cycle, keeps one unsafe spot 1.5 m behind the robot
/// and records, each step, the cost of that spot's centre in the request's two maps.
struct SpotWatcher(Arc<Mutex<SpotCosts>>);

impl RecoveryBehavior for SpotWatcher {
    fn step(&mut self, request: &RecoveryRequest<'_>) -> Result<RecoveryStep> {
        let at = nalgebra::Point2::new(-1.5, 0.0);
        let cost = *request.costmap.value_at(at).unwrap();
        let without = request.without_own_spots.map(|m| *m.value_at(at).unwrap());
        *self.0.lock().unwrap() = Some((cost, without));
        Ok(RecoveryStep::Command(Twist2::ZERO))
    }

    fn observe(&mut self, _obs: &Observation) -> Option<Phenomenon> {
        Some(Phenomenon::Entrapment)
    }

    fn unsafe_spots(&self) -> &[UnsafeSpot] {
        const BEHIND: [UnsafeSpot; 1] = [UnsafeSpot {
            at: Point2::new(-1.5, 0.0),
            radius: 0.3,
        }];
        &BEHIND
    }
}

#[test]
fn the_recovery_gets_the_cost_map_without_its_own_spots() {
    let seen = Arc::new(Mutex::new(None));
    let planner = DwaPlanner::new(DwaConfig::spot(), vern_core::Body::spot()).unwrap();
    let mut nav = Navigator::new(
        NavigatorConfig::default(),
        None,
        Box::new(planner),
        Some(Box::new(SpotWatcher(seen.clone()))),
    )
    .unwrap();
    let goal = Point2::new(5.0, 0.0);
    for k in 0..3 {
        let out = nav
            .step(
                &frame(&[], CameraInput::None, Pose2::default(), k as f64 * 0.1),
                goal,
            )
            .unwrap();
        assert_eq!(out.status, Status::Recovering(Phenomenon::Entrapment));
    }
    // Its spot is lethal in C_VA, and absent (free ground) from the map without it.
    let (cost, without) = seen.lock().unwrap().expect("the recovery ran");
    assert!(cost.is_infinite(), "{cost}");
    assert_eq!(without, Some(0.0));
    assert!(
        nav.costmap()
            .value_at(nalgebra::Point2::new(-1.5, 0.0))
            .unwrap()
            .is_infinite()
    );
}

/// A wall of grass classified once, then a cycle without tiles at `time` after `between`
/// has run on the navigator: the cost of the wall then.
fn grass_wall_cost_after(between: impl FnOnce(&mut Navigator), time: f64) -> f32 {
    let cloud = wall(1.6);
    let tiles = dense_grass_tiles();
    let goal = Point2::new(5.0, 0.0);
    let mut nav = Navigator::standard(NavigatorConfig::default()).unwrap();
    nav.step(
        &frame(&cloud, CameraInput::Tiles(&tiles), Pose2::default(), 0.0),
        goal,
    )
    .unwrap();
    between(&mut nav);
    nav.step(
        &frame(&cloud, CameraInput::None, Pose2::default(), time),
        goal,
    )
    .unwrap();
    *nav.costmap()
        .value_at(nalgebra::Point2::new(1.62, 0.0))
        .unwrap()
}

#[test]
fn new_camera_intrinsics_keep_every_memory() {
    let lethal = lethal_threshold();
    // The control: the class memory keeps the classified grass pliable.
    let c = grass_wall_cost_after(|_| {}, 0.3);
    assert!(c < lethal, "{c}");
    let c = grass_wall_cost_after(
        |nav| {
            let cam = nav.config().camera;
            let k = *cam.intrinsics();
            let zoomed = vern_costmap::PinholeIntrinsics {
                fx: k.fx * 1.1,
                fy: k.fy * 1.1,
                ..k
            };
            let new = vern_costmap::Camera::new(zoomed, *cam.pose(), cam.max_range()).unwrap();
            nav.set_camera(new).unwrap();
            assert_eq!(nav.config().camera.intrinsics().fx, k.fx * 1.1);
            assert_eq!(nav.stats().cycles, 1);
        },
        0.3,
    );
    assert!(c < lethal, "{c}");
    // A camera below the body height cannot judge obstacles by their body: refused, the old
    // camera kept.
    let mut nav = Navigator::standard(NavigatorConfig::default()).unwrap();
    let low = vern_costmap::Camera::forward(
        vern_costmap::PinholeIntrinsics::default(),
        [0.0, 0.0, 0.2],
        0.3,
        8.0,
    )
    .unwrap();
    assert!(nav.set_camera(low).is_err());
    assert_eq!(nav.config().camera, NavigatorConfig::default().camera);
}

#[test]
fn an_odometry_reset_forgets_what_was_remembered_in_odom() {
    let lethal = lethal_threshold();
    let c = grass_wall_cost_after(Navigator::reset_odom, 0.3);
    assert!(c >= lethal, "{c}");
    // The clock stays: the next cycle may follow the last one's time, and counts go on.
    let mut nav = Navigator::standard(NavigatorConfig::default()).unwrap();
    let goal = Point2::new(5.0, 0.0);
    nav.step(&frame(&[], CameraInput::None, Pose2::default(), 1.0), goal)
        .unwrap();
    nav.reset_odom();
    assert!(
        nav.step(&frame(&[], CameraInput::None, Pose2::default(), 0.5), goal)
            .is_err(),
        "time went backwards"
    );
    nav.step(&frame(&[], CameraInput::None, Pose2::default(), 1.1), goal)
        .unwrap();
    assert_eq!(nav.stats().cycles, 2);
}
