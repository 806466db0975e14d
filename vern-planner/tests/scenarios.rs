//! Closed-loop scenarios: a wall with a gap, a wall without one, dense grass.

mod common;

use common::*;
use vern_core::*;
use vern_planner::{DwaConfig, DwaPlanner};

const RADIUS: f64 = 0.35;

fn min_clearance(pose: Pose2<Odom>, points: &[(f64, f64)]) -> f64 {
    points
        .iter()
        .map(|&(x, y)| (pose.x - x).hypot(pose.y - y))
        .fold(f64::INFINITY, f64::min)
}

/// One cycle over the walls `points` seen from `pose`: the plan for heading to `goal`.
fn plan_among(
    planner: &mut DwaPlanner,
    costmap: &mut Grid<f32>,
    points: &[(f64, f64)],
    pose: Pose2<Odom>,
    vel: Twist2,
    goal: Point2<Odom>,
) -> Plan {
    rasterise(costmap, pose, points, 0.0, 100.0);
    let req = PlanRequest {
        costmap,
        lethal_threshold: common::lethal(),
        goal: pose.frame_to_costmap().apply(goal),
        velocity: vel,
        regions: &[],
        path: &[],
        speed_limit: None,
        distance: None,
    };
    planner.plan(&req).unwrap()
}

#[test]
fn wall_with_a_gap_is_crossed_through_the_gap() {
    // A 1.4 m gap for a robot of 0.7 m.
    let mut points = wall(2.5, -5.0, 0.4, 0.05);
    points.extend(wall(2.5, 1.8, 5.0, 0.05));
    let mut planner = DwaPlanner::new(DwaConfig::default(), common::round_body()).unwrap();
    let mut costmap = grid(200, 0.05, 0.0);
    // The gap is ahead on the left: the straight line to the goal passes it with room to spare,
    // the robot facing +x must steer into it.
    let goal: Point2<Odom> = Point2::new(4.5, 1.1);
    let (mut pose, mut vel) = (Pose2::<Odom>::new(0.0, 0.6, 0.0), Twist2::ZERO);
    let mut crossed = false;
    for _ in 0..400 {
        let plan = plan_among(&mut planner, &mut costmap, &points, pose, vel, goal);
        let Plan::Move(cmd) = plan else {
            panic!("frozen at {pose:?} vel {vel:?} {:?}", planner.stats());
        };
        vel = cmd.twist;
        pose = pose.moved_by(vel, 0.1);
        assert!(
            min_clearance(pose, &points) > RADIUS,
            "collided at {pose:?}"
        );
        if pose.x > 2.5 {
            crossed = true;
            assert!(
                pose.y > 0.4 && pose.y < 1.8,
                "crossed outside the gap at {pose:?}"
            );
        }
        if pose.position().distance(goal) < 0.3 {
            break;
        }
    }
    assert!(crossed, "never crossed the wall: {pose:?}");
    assert!(
        pose.position().distance(goal) < 0.3,
        "did not reach the goal: {pose:?}"
    );
}

#[test]
fn wall_without_a_gap_is_never_crossed() {
    let points = wall(2.0, -5.0, 5.0, 0.05);
    let mut planner = DwaPlanner::new(DwaConfig::default(), common::round_body()).unwrap();
    let mut costmap = grid(200, 0.05, 0.0);
    let goal: Point2<Odom> = Point2::new(4.0, 0.0);
    let (mut pose, mut vel) = (Pose2::<Odom>::default(), Twist2::ZERO);
    for _ in 0..300 {
        match plan_among(&mut planner, &mut costmap, &points, pose, vel, goal) {
            Plan::Move(cmd) => vel = cmd.twist,
            Plan::Frozen(f) => {
                assert_eq!(f.lethal + f.braking, f.candidates);
                vel = Twist2::ZERO;
            }
        }
        pose = pose.moved_by(vel, 0.1);
        assert!(
            min_clearance(pose, &points) > RADIUS,
            "collided at {pose:?}"
        );
        assert!(pose.x < 2.0 - RADIUS);
    }
}

#[test]
fn fast_approach_to_a_closed_wall_is_frozen_not_a_zero_command() {
    // At 1 m/s, 0.8 m from a wall, no sample of the window can stop in time.
    let mut costmap = grid(200, 0.05, 0.0);
    rasterise(
        &mut costmap,
        Pose2::default(),
        &wall(0.8 + RADIUS, -5.0, 5.0, 0.05),
        0.0,
        100.0,
    );
    let mut planner = DwaPlanner::new(DwaConfig::default(), common::round_body()).unwrap();
    let req = PlanRequest {
        costmap: &costmap,
        lethal_threshold: common::lethal(),
        goal: Point2::new(4.0, 0.0),
        velocity: Twist2::unicycle(1.0, 0.0),
        regions: &[],
        path: &[],
        speed_limit: None,
        distance: None,
    };
    match planner.plan(&req).unwrap() {
        Plan::Frozen(f) => {
            assert_eq!(f.candidates, 11 * 21);
            assert_eq!(f.lethal + f.braking, f.candidates);
        }
        Plan::Move(cmd) => panic!("expected frozen, got {cmd:?}"),
    }
    assert!(planner.rollout().is_empty());
}

#[test]
fn robot_inside_an_unsafe_spot_is_frozen() {
    let mut costmap = grid(100, 0.05, 0.0);
    let g = *costmap.geometry();
    for (i, v) in costmap.data_mut().iter_mut().enumerate() {
        let p = g.cell_center(g.cell(i).unwrap()).unwrap();
        if p.coords.norm() < 0.5 {
            *v = f32::INFINITY;
        }
    }
    let mut planner = DwaPlanner::new(DwaConfig::default(), common::round_body()).unwrap();
    let plan = planner
        .plan(&PlanRequest {
            costmap: &costmap,
            lethal_threshold: common::lethal(),
            goal: Point2::new(2.0, 0.0),
            velocity: Twist2::ZERO,
            regions: &[],
            path: &[],
            speed_limit: None,
            distance: None,
        })
        .unwrap();
    assert!(matches!(plan, Plan::Frozen(f) if f.lethal == f.candidates));
}

/// Dense grass everywhere: the planner drives through it, and slower where the classifier is
/// less sure.
fn top_speed_in_grass(kappa: f32) -> (f64, f64) {
    let mut costmap = grid(200, 0.05, 25.0);
    let cells: Vec<Cell> = (0..costmap.geometry().len())
        .filter_map(|i| costmap.geometry().cell(i))
        .collect();
    let region = TileRegion {
        tile: 0,
        class: VegetationClass::DenseGrass,
        cost: 25.0,
        kappa,
        cells,
    };
    let regions = [region];
    let mut planner = DwaPlanner::new(DwaConfig::default(), common::round_body()).unwrap();
    let (mut pose, mut vel) = (Pose2::<Odom>::default(), Twist2::ZERO);
    let mut top: f64 = 0.0;
    let goal: Point2<Odom> = Point2::new(20.0, 0.0);
    for _ in 0..60 {
        costmap.fill(25.0);
        let req = PlanRequest {
            costmap: &costmap,
            lethal_threshold: common::lethal(),
            goal: pose.frame_to_costmap().apply(goal),
            velocity: vel,
            regions: &regions,
            path: &[],
            speed_limit: None,
            distance: None,
        };
        let Plan::Move(cmd) = planner.plan(&req).unwrap() else {
            panic!("frozen in grass");
        };
        vel = cmd.twist;
        top = top.max(vel.vx);
        pose = pose.moved_by(vel, 0.1);
    }
    (top, pose.x)
}

#[test]
fn dense_grass_is_crossed_slower_where_kappa_is_low() {
    let (sure, x_sure) = top_speed_in_grass(0.9);
    let (unsure, x_unsure) = top_speed_in_grass(0.4);
    assert!(x_sure > 3.0 && x_unsure > 1.5, "{x_sure} {x_unsure}");
    // V_s shrinks to kappa * V_s: at most 0.9 and 0.4 m/s.
    assert!(sure <= 0.9 + 1e-6 && sure > 0.8, "{sure}");
    assert!(unsure <= 0.4 + 1e-6 && unsure > 0.3, "{unsure}");
}

/// Drives a Spot-sized robot from the origin towards (1.5, 0) beside the wall `points` on
/// `costmap` for `cycles` cycles: it must never freeze nor come nearer the wall's cells than
/// `nearest`; returns where it ended.
fn walk_beside_wall(
    costmap: &mut Grid<f32>,
    points: &[(f64, f64)],
    cycles: usize,
    nearest: f64,
) -> Pose2<Odom> {
    let mut planner = DwaPlanner::new(DwaConfig::spot(), Body::spot()).unwrap();
    let goal: Point2<Odom> = Point2::new(1.5, 0.0);
    let (mut pose, mut vel) = (Pose2::<Odom>::new(0.0, 0.0, 0.0), Twist2::ZERO);
    for _ in 0..cycles {
        let plan = plan_among(&mut planner, costmap, points, pose, vel, goal);
        let Plan::Move(cmd) = plan else {
            panic!("frozen at {pose:?}: {:?}", planner.stats());
        };
        vel = cmd.twist;
        pose = pose.moved_by(vel, 0.1);
        assert!(
            min_clearance(pose, points) > nearest,
            "came too near the wall: {pose:?}"
        );
    }
    pose
}

#[test]
fn a_robot_inside_its_safety_margin_is_not_frozen_and_never_touches() {
    // A wall whose cell centres lie 1.5 cm beyond a Spot-sized robot's footprint circles, on
    // its right: clear of them, inside them grown by the 0.05 m margin; a post just ahead of
    // the robot's middle on that side, whose distance shrinks for the first centimetres of any
    // forward motion.
    let radius = Body::spot().footprint.circles()[0].1;
    let mut points: Vec<(f64, f64)> = (0..=80)
        .map(|k| (-2.0 + k as f64 * 0.05, -(radius + 0.015)))
        .collect();
    points.push((0.03, -(radius + 0.01)));
    let pose = walk_beside_wall(&mut grid(200, 0.05, 0.0), &points, 30, radius - 0.03);
    assert!(pose.x > 0.5, "made no headway along the wall: {pose:?}");
}

#[test]
fn a_robot_whose_circles_touch_a_wall_its_body_clears_is_not_frozen() {
    // Spot's 1.1 x 0.5 m body 1.25 cm from a wall on its right (cell centres at -0.2625 m on
    // a 2.5 cm grid): its footprint circles (0.273 m), which bulge beyond the body's sides,
    // overlap the wall by a centimetre. The robot must not freeze, and must never come more
    // than the 2 cm slack deeper in.
    let radius = Body::spot().footprint.circles()[0].1;
    let wall = -0.2625;
    assert!(
        radius > -wall && -wall > 0.25,
        "the wall is clear of the body only"
    );
    let points: Vec<(f64, f64)> = (0..=160).map(|k| (-2.0 + k as f64 * 0.025, wall)).collect();
    let pose = walk_beside_wall(&mut grid(400, 0.025, 0.0), &points, 20, -wall - 0.025);
    assert!(pose.x > 0.3, "made no headway along the wall: {pose:?}");
}

#[test]
fn path_progress_follows_the_guide_path_round_to_either_side() {
    let costmap = grid(200, 0.05, 0.0);
    for side in [1.0, -1.0] {
        let cfg = DwaConfig {
            critics: vec![vern_planner::WeightedCritic::new(
                vern_planner::Critic::PathProgress,
                1.0,
            )],
            ..DwaConfig::spot()
        };
        let mut planner = DwaPlanner::new(cfg, Body::spot()).unwrap();
        // The goal is straight ahead; the path there swings out to one side (round an obstacle
        // the map does not show, so that only the critic decides).
        let path: Vec<Point2<Costmap>> = (0..=40)
            .map(|k| {
                let x = k as f64 * 0.1;
                Point2::new(x, side * 1.2 * (core::f64::consts::PI * x / 4.0).sin())
            })
            .collect();
        let req = PlanRequest {
            costmap: &costmap,
            lethal_threshold: common::lethal(),
            goal: Point2::new(4.0, 0.0),
            velocity: Twist2::unicycle(0.5, 0.0),
            regions: &[],
            path: &path,
            speed_limit: None,
            distance: None,
        };
        let Plan::Move(cmd) = planner.plan(&req).unwrap() else {
            panic!("frozen on a free map");
        };
        assert!(
            cmd.twist.wz * side > 0.1,
            "side {side}: turned {} rad/s",
            cmd.twist.wz
        );
    }
}

#[test]
fn a_lethal_cell_just_off_the_body_freezes_only_a_walking_robot_walking_into_it() {
    // A Spot-sized body (1.1 m x 0.5 m) with a lethal cell 7 cm off its rear or its nose:
    // inside an end's covering circle, deeper than the circles may shrink, but off the body.
    // Standing, the robot may move so that no circle comes nearer to it: on forward, away
    // from one behind; not forward into one in front. Walking into one in front it stays
    // frozen (braking), and with the cell under the body it stays frozen, standing or not.
    let cfg = DwaConfig::default();
    let body = Body {
        footprint: Footprint::rect(1.1, 0.5),
        ..common::round_body()
    };
    let walking = Twist2::new(0.5, 0.0, 0.0);
    for (x, velocity, expect) in [
        (-0.62, Twist2::ZERO, "forward"),
        (-0.62, walking, "forward"),
        (0.62, Twist2::ZERO, "not forward"),
        (0.62, walking, "frozen"),
        (-0.52, Twist2::ZERO, "frozen"),
    ] {
        let mut costmap = grid(100, 0.05, 0.0);
        let g = *costmap.geometry();
        let cell = g.cell_of(nalgebra::Point2::new(x, -0.11)).unwrap();
        *costmap.get_mut(cell).unwrap() = f32::INFINITY;
        let mut planner = DwaPlanner::new(cfg.clone(), body).unwrap();
        let plan = planner
            .plan(&PlanRequest {
                costmap: &costmap,
                lethal_threshold: common::lethal(),
                goal: Point2::new(2.0, 0.0),
                velocity,
                regions: &[],
                path: &[],
                speed_limit: None,
                distance: None,
            })
            .unwrap();
        let case = format!("cell at x = {x}, velocity {velocity:?}");
        match (plan, expect) {
            (Plan::Move(cmd), "forward") => assert!(cmd.twist.vx > 0.0, "{case}: {cmd:?}"),
            (Plan::Move(cmd), "not forward") => {
                // Its nose circle comes no nearer to the cell than it starts, less 2 cm.
                let (off, _) = *body.footprint.circles().last().unwrap();
                let c = g.cell_center(cell).unwrap();
                let d = |p: &Pose2<Costmap>| {
                    let (s, co) = p.yaw.sin_cos();
                    (p.x + off * co - c.x).hypot(p.y + off * s - c.y)
                };
                let start = d(&Pose2::default());
                for p in planner.rollout() {
                    assert!(d(p) >= start - 0.02 - 1e-6, "{case}: {cmd:?} reaches {p:?}");
                }
            }
            (Plan::Frozen(_), "frozen") => {}
            (plan, _) => panic!("{case}: expected {expect}, got {plan:?}"),
        }
    }
}

/// The speed of the fastest corner of `body` moving with `t`, and its heading.
fn fastest_corner(body: &Body, t: Twist2) -> f64 {
    let (hx, hy) = body.footprint.half_extents();
    [(hx, hy), (hx, -hy), (-hx, hy), (-hx, -hy)]
        .iter()
        .map(|&(x, y)| (t.vx - t.wz * y).hypot(t.vy + t.wz * x))
        .fold(0.0, f64::max)
}

#[test]
fn a_speed_limit_is_planned_within_and_the_command_is_the_rollout_checked() {
    // Free ground, a goal ahead and to the left, the robot already walking at 1 m/s: the
    // window lies above 0.3 m/s, and the limit slows each sample along its own arc.
    let body = Body::spot();
    let costmap = grid(200, 0.05, 0.0);
    let mut planner = DwaPlanner::new(DwaConfig::spot(), body).unwrap();
    let limit = SpeedLimit::uniform(0.3).unwrap();
    let req = PlanRequest {
        costmap: &costmap,
        lethal_threshold: common::lethal(),
        goal: Point2::new(3.0, 2.0),
        velocity: Twist2::new(1.0, 0.0, 0.3),
        regions: &[],
        path: &[],
        speed_limit: Some(&limit),
        distance: None,
    };
    let Plan::Move(cmd) = planner.plan_cycle(&req).unwrap() else {
        panic!("free ground: not frozen");
    };
    assert!(planner.stats().limited > 0);
    // No corner faster than the limit, the turning one included, and held at it.
    let corner = fastest_corner(&body, cmd.twist);
    assert!(corner <= 0.3 + 1e-9 && corner > 0.29, "{corner}");
    assert!(cmd.twist.wz != 0.0, "a goal to the left is turned towards");
    // The rollout the planner checked is the command's own.
    let checked = LocalPlanner::rollout(&planner).to_vec();
    let mut states = vec![Pose2::default(); checked.len()];
    vern_planner::roll_out(cmd.twist, planner.config().dt, &mut states);
    assert!(!checked.is_empty());
    for (a, b) in checked.iter().zip(&states) {
        assert!((a.x - b.x).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12);
    }
    // Unlimited, the same window keeps its speed.
    let free = PlanRequest {
        speed_limit: None,
        distance: None,
        ..req
    };
    let Plan::Move(fast) = planner.plan_cycle(&free).unwrap() else {
        panic!("free ground: not frozen");
    };
    assert!(fast.twist.speed() > 0.5);
}
