//! A robot entrapped in dense grass returns to the safe point nearest the goal through grass,
//! never across a tree; without a reachable point it reports failure; the spot it was caught at
//! is lethal next, and the planner goes around it.

mod common;

use common::*;
use vern_core::*;
use vern_planner::{DwaConfig, DwaPlanner};
use vern_recovery::*;

const GRASS: f32 = 20.0;
/// The lethal threshold of vern-costmap's default clear() weights: the one VERN plans with.
fn lethal() -> f32 {
    vern_costmap::ClearWeights::default().lethal_threshold()
}

/// A request with no map of the recovery's own spots, traversable below [`lethal`].
fn request<'a>(
    time: f64,
    pose: Pose2<Odom>,
    goal: Point2<Odom>,
    costmap: &'a Grid<f32>,
    phenomenon: Phenomenon,
) -> RecoveryRequest<'a> {
    RecoveryRequest {
        time,
        pose,
        goal,
        costmap,
        body: vern_core::Body::spot(),
        without_own_spots: None,
        traversable_below: lethal(),
        phenomenon,
        speed_limit: None,
        distance: None,
    }
}

/// Walks the robot east along y = 0 to (2, 0), then north to (2, 2.5), where it is caught.
fn walk_and_get_caught(chain: &mut RecoveryChain) -> (f64, Pose2<Odom>) {
    let mut t = 0.0;
    let mut path = Vec::new();
    for k in 0..=40 {
        path.push(Pose2::new(k as f64 * 0.05, 0.0, 0.0));
    }
    for k in 1..=50 {
        path.push(Pose2::new(
            2.0,
            k as f64 * 0.05,
            std::f64::consts::FRAC_PI_2,
        ));
    }
    for p in &path {
        assert_eq!(chain.observe(&obs(t, *p, Twist2::unicycle(0.5, 0.0))), None);
        t += 0.1;
    }
    // Caught: commanded forward, no motion.
    let caught = *path.last().unwrap();
    let mut seen = None;
    for _ in 0..30 {
        seen = seen.or(chain.observe(&obs(t, caught, Twist2::unicycle(0.5, 0.0))));
        t += 0.1;
    }
    assert_eq!(seen, Some(Phenomenon::Entrapment));
    (t, caught)
}

/// The standard chain's back-up and wait after the paper's return and freezing tests.
fn paper_chain() -> RecoveryChain {
    RecoveryChain::new(
        MonitorConfig::paper(),
        MemoryConfig::default(),
        vec![
            Fallback::ReturnToSafe(ReturnToSafe::new(ReturnConfig::paper()).unwrap()),
            Fallback::BackUp(BackUp::new(BackUpConfig::default()).unwrap()),
            Fallback::Wait(Wait::new(2.0).unwrap()),
        ],
    )
    .unwrap()
}

#[test]
fn entrapped_in_dense_grass_returns_through_grass_never_across_a_tree() {
    let world = World {
        ground: GRASS,
        discs: vec![(1.0, 1.0, 0.5, 100.0)], // a tree
    };
    let mut chain = paper_chain();
    let (mut t, mut pose) = walk_and_get_caught(&mut chain);
    let goal: Point2<Odom> = Point2::new(-1.0, -1.0);
    // The safe points nearest the goal, (0, 0) and (0.5, 0), lie behind the tree; (1, 0) and
    // (1.5, 0) pass it closer than the corridor allows; (2, 0) is the one.
    let mut target = None;
    for _ in 0..400 {
        let map = world.costmap(pose);
        let req = request(t, pose, goal, &map, Phenomenon::Entrapment);
        match chain.step(&req).unwrap() {
            RecoveryStep::Command(cmd) => {
                assert_eq!(cmd.wz, 0.0, "no rotation");
                assert!(cmd.speed() <= 0.5 + 1e-12);
                pose = pose.moved_by(cmd, 0.1);
            }
            RecoveryStep::Done => {
                target = Some(pose);
                break;
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(
            world.cost(pose.x, pose.y) < lethal(),
            "crossed the tree at {pose:?}"
        );
        assert!(
            (pose.x - 1.0).hypot(pose.y - 1.0) > 0.5 + 0.3,
            "too close to the tree at {pose:?}"
        );
        t += 0.1;
    }
    let end = target.expect("recovered");
    assert!((end.x - 2.0).abs() < 0.15 && end.y.abs() < 0.15, "{end:?}");
    assert!((end.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert!(!chain.is_recovering());
    // The spot it was caught at is unsafe now.
    assert!(chain.memory().in_unsafe(Point2::new(2.0, 2.5)));
}

#[test]
fn a_return_keeps_within_the_requests_speed_limit() {
    let world = World {
        ground: GRASS,
        discs: vec![(1.0, 1.0, 0.5, 100.0)],
    };
    let (mut free, mut held) = (paper_chain(), paper_chain());
    let (t, pose) = walk_and_get_caught(&mut free);
    walk_and_get_caught(&mut held);
    let goal: Point2<Odom> = Point2::new(-1.0, -1.0);
    let map = world.costmap(pose);
    // Slow behind (where the return leads, back down the way it came), free ahead.
    let limit =
        SpeedLimit::from_directions(|h| if h.abs() > 2.0 { 0.1 } else { f64::INFINITY }).unwrap();
    let req = request(t, pose, goal, &map, Phenomenon::Entrapment);
    let RecoveryStep::Command(fast) = free.step(&req).unwrap() else {
        panic!("expected a command");
    };
    let limited = RecoveryRequest {
        speed_limit: Some(&limit),
        distance: None,
        ..req
    };
    let RecoveryStep::Command(slow) = held.step(&limited).unwrap() else {
        panic!("expected a command");
    };
    assert!(fast.vx < 0.0 && fast.speed() > 0.1, "{fast:?}");
    // The same direction, no faster than the limit.
    assert!((slow.speed() - 0.1).abs() < 1e-9, "{slow:?}");
    assert!((slow.vx * fast.vy - slow.vy * fast.vx).abs() < 1e-9);
}

#[test]
fn no_reachable_safe_point_is_a_typed_failure() {
    // Trees all around the trap: no corridor leaves it.
    let mut discs = Vec::new();
    for k in 0..16 {
        let a = k as f64 * std::f64::consts::TAU / 16.0;
        discs.push((2.0 + 0.8 * a.cos(), 2.5 + 0.8 * a.sin(), 0.25, 100.0));
    }
    let world = World {
        ground: GRASS,
        discs,
    };
    let only_return = vec![Fallback::ReturnToSafe(
        ReturnToSafe::new(ReturnConfig::default()).unwrap(),
    )];
    let mut chain = RecoveryChain::new(
        MonitorConfig::default(),
        MemoryConfig::default(),
        only_return,
    )
    .unwrap();
    let (t, pose) = walk_and_get_caught(&mut chain);
    let map = world.costmap(pose);
    let req = RecoveryRequest {
        time: t,
        pose,
        goal: Point2::new(-1.0, -1.0),
        costmap: &map,
        body: vern_core::Body::spot(),
        without_own_spots: None,
        traversable_below: lethal(),
        phenomenon: Phenomenon::Entrapment,
        speed_limit: None,
        distance: None,
    };
    assert_eq!(
        chain.step(&req).unwrap(),
        RecoveryStep::Failed(RecoveryFailure::NoReachableSafePoint)
    );
    // With the standard chain the back-up cannot go either, and waiting takes over.
    let mut standard = RecoveryChain::standard();
    let (t, pose) = walk_and_get_caught(&mut standard);
    let req = RecoveryRequest {
        time: t,
        pose,
        ..req
    };
    assert_eq!(
        standard.step(&req).unwrap(),
        RecoveryStep::Command(Twist2::ZERO)
    );
    assert_eq!(standard.name(), "wait");
}

#[test]
fn a_candidate_that_times_out_gives_way_to_the_next() {
    let world = World {
        ground: GRASS,
        discs: vec![],
    };
    let cfg = ReturnConfig {
        timeout: 1.0,
        ..ReturnConfig::default()
    };
    let mut back = ReturnToSafe::new(cfg).unwrap();
    let mut memory = SafeMemory::new(MemoryConfig::default()).unwrap();
    for x in [-2.0, -1.0] {
        memory.observe_safe(Pose2::new(x, 0.0, 0.0));
    }
    let map = world.costmap(Pose2::default());
    let req = |time| RecoveryRequest {
        time,
        pose: Pose2::default(),
        goal: Point2::new(5.0, 0.0),
        costmap: &map,
        body: vern_core::Body::spot(),
        without_own_spots: None,
        traversable_below: lethal(),
        phenomenon: Phenomenon::Entrapment,
        speed_limit: None,
        distance: None,
    };
    // The robot does not move (still caught): each candidate times out in turn.
    assert!(matches!(
        back.step(&req(0.0), &memory).unwrap(),
        RecoveryStep::Command(_)
    ));
    assert_eq!(back.target(), Some(Point2::new(-1.0, 0.0)));
    back.step(&req(1.5), &memory).unwrap();
    assert_eq!(back.target(), Some(Point2::new(-2.0, 0.0)));
    assert_eq!(
        back.step(&req(3.0), &memory).unwrap(),
        RecoveryStep::Failed(RecoveryFailure::TimedOut)
    );
}

#[test]
fn the_unsafe_spot_is_lethal_next_and_the_planner_goes_around_it() {
    let world = World {
        ground: GRASS,
        discs: vec![],
    };
    let mut chain = RecoveryChain::standard();
    // Caught at (3.5, 0) on the way east.
    let mut t = 0.0;
    for k in 0..=70 {
        chain.observe(&obs(
            t,
            Pose2::new(k as f64 * 0.05, 0.0, 0.0),
            Twist2::unicycle(0.5, 0.0),
        ));
        t += 0.1;
    }
    let caught = Pose2::new(3.5, 0.0, 0.0);
    let mut seen = None;
    for _ in 0..30 {
        seen = seen.or(chain.observe(&obs(t, caught, Twist2::unicycle(0.5, 0.0))));
        t += 0.1;
    }
    assert_eq!(seen, Some(Phenomenon::Entrapment));
    // Back at (2, 0) after the recovery, the next cost map has the spot lethal.
    let mut pose: Pose2<Odom> = Pose2::new(2.0, 0.0, 0.0);
    let mut map = world.costmap(pose);
    assert!(chain.draw_unsafe(&mut map, pose) > 100);
    assert_eq!(
        map.value_at(nalgebra::Point2::new(1.5, 0.0)),
        Some(&f32::INFINITY)
    );
    // The planner, fed that map each cycle, never enters the spot: it drives towards the goal
    // beyond it and stops short when every sample would touch it. (DWA alone does not find the
    // way around a blocked line to the goal: the navigator's monitor calls that freezing and
    // recovers; see vern-planner's notes.)
    let cfg = DwaConfig {
        v_max: 0.5,
        ..DwaConfig::default()
    };
    let body = Body {
        margin: 0.05,
        ..Body::circle(0.35)
    };
    let mut planner = DwaPlanner::new(cfg, body).unwrap();
    let goal: Point2<Odom> = Point2::new(6.0, 0.0);
    let mut vel = Twist2::ZERO;
    let r = chain.memory().config().unsafe_radius;
    let (mut frozen, mut moved) = (0, 0.0);
    for _ in 0..200 {
        let mut map = world.costmap(pose);
        chain.draw_unsafe(&mut map, pose);
        let req = PlanRequest {
            costmap: &map,
            lethal_threshold: lethal(),
            goal: pose.frame_to_costmap().apply(goal),
            velocity: vel,
            regions: &[],
            path: &[],
            speed_limit: None,
            distance: None,
        };
        vel = match planner.plan(&req).unwrap() {
            Plan::Move(cmd) => cmd.twist,
            Plan::Frozen(_) => {
                frozen += 1;
                Twist2::ZERO
            }
        };
        let next = pose.moved_by(vel, 0.1);
        moved += next.position().distance(pose.position());
        pose = next;
        // Its footprint (0.35 m) never reaches the lethal disc.
        assert!(
            pose.position().distance(caught.position()) > r + 0.35 - 0.05,
            "entered the unsafe spot at {pose:?}"
        );
    }
    // It did drive towards the goal, up to the spot.
    assert!(
        moved > 0.3 && pose.x > 2.3,
        "moved {moved} to {pose:?} ({frozen} frozen cycles)"
    );
}

#[test]
fn back_up_follows_the_path_rear_first() {
    let world = World {
        ground: GRASS,
        discs: vec![],
    };
    let mut memory = SafeMemory::new(MemoryConfig::default()).unwrap();
    for k in 0..=6 {
        memory.observe_safe(Pose2::new(k as f64 * 0.5, 0.0, 0.0));
    }
    let mut back = BackUp::new(BackUpConfig::default()).unwrap();
    let mut pose: Pose2<Odom> = Pose2::new(3.0, 0.0, 0.0);
    for k in 0..200 {
        let map = world.costmap(pose);
        let req = RecoveryRequest {
            time: k as f64 * 0.1,
            pose,
            goal: Point2::new(10.0, 0.0),
            costmap: &map,
            body: vern_core::Body::spot(),
            without_own_spots: None,
            traversable_below: lethal(),
            phenomenon: Phenomenon::Entrapment,
            speed_limit: None,
            distance: None,
        };
        match back.step(&req, &memory).unwrap() {
            RecoveryStep::Command(cmd) => {
                assert!(cmd.vx <= 0.0 && cmd.vy == 0.0 && cmd.wz.abs() <= 0.6);
                pose = pose.moved_by(cmd, 0.1);
            }
            RecoveryStep::Done => break,
            other => panic!("{other:?}"),
        }
    }
    assert!(
        (pose.x - 2.0).abs() < 0.16 && pose.y.abs() < 0.05,
        "{pose:?}"
    );
}

#[test]
fn safe_points_beside_an_unsafe_spot_are_not_recovery_points() {
    use vern_recovery::{ReturnConfig, ReturnToSafe, SafeMemory};
    let mut memory = SafeMemory::new(Default::default()).unwrap();
    for x in [-3.0, -2.0, -1.0] {
        memory.observe_safe(Pose2::new(x, 0.0, 0.0));
    }
    let c_va = Grid::new(GridGeometry::centered(200, 200, 0.05).unwrap(), 10.0f32);
    let req = RecoveryRequest {
        time: 0.0,
        pose: Pose2::default(),
        goal: Point2::new(5.0, 0.0),
        costmap: &c_va,
        body: vern_core::Body::spot(),
        without_own_spots: None,
        traversable_below: lethal(),
        phenomenon: Phenomenon::Freezing,
        speed_limit: None,
        distance: None,
    };
    let mut back = ReturnToSafe::new(ReturnConfig::default()).unwrap();
    assert_eq!(back.choose(&req, &memory), Some(Point2::new(-1.0, 0.0)));
    // Frozen at -1.4: the body standing at -1 or -2 would overlap the spot's lethal disc
    // (0.3 m) within the margin (0.6 m), so -3 is the point to return to.
    memory.mark_unsafe(Point2::new(-1.4, 0.0));
    let mut back = ReturnToSafe::new(ReturnConfig::default()).unwrap();
    assert_eq!(back.choose(&req, &memory), Some(Point2::new(-3.0, 0.0)));
}

#[test]
fn a_robot_standing_beside_a_trunk_can_still_return() {
    // Grass all over, a trunk whose edge is 0.27 m to the robot's left: nearer than the
    // corridor's 0.3 m half-width, so every corridor would be blocked at the robot's feet.
    let mut map = Grid::new(GridGeometry::centered(200, 200, 0.05).unwrap(), 10.0f32);
    map.for_each_in_disc(nalgebra::Point2::new(0.0, 0.47), 0.2, |_, v| *v = 100.0);
    let mut memory = SafeMemory::new(MemoryConfig::default()).unwrap();
    for x in [-3.0, -2.0, -1.0] {
        memory.observe_safe(Pose2::new(x, 0.0, 0.0));
    }
    let req = RecoveryRequest {
        time: 0.0,
        pose: Pose2::default(),
        goal: Point2::new(5.0, 0.0),
        costmap: &map,
        body: vern_core::Body::spot(),
        without_own_spots: None,
        traversable_below: lethal(),
        phenomenon: Phenomenon::Freezing,
        speed_limit: None,
        distance: None,
    };
    let mut back = ReturnToSafe::new(ReturnConfig::default()).unwrap();
    assert_eq!(back.choose(&req, &memory), Some(Point2::new(-1.0, 0.0)));
    // A safe point beyond the trunk stays out of reach: the narrower corridor still may not
    // cross it.
    let mut memory = SafeMemory::new(MemoryConfig::default()).unwrap();
    memory.observe_safe(Pose2::new(0.0, 1.5, 0.0));
    assert_eq!(back.choose(&req, &memory), None);
}

#[test]
fn a_return_caught_on_its_way_steps_aside_then_gives_up_that_point() {
    // Grass all over; two safe points, one behind and one to the left. The robot heads for
    // the one nearer the goal and does not move (caught again): after `stall` seconds it steps
    // aside, then tries the same point again, and stalled once more turns to the other.
    let map = Grid::new(GridGeometry::centered(200, 200, 0.05).unwrap(), 10.0f32);
    let mut memory = SafeMemory::new(MemoryConfig::default()).unwrap();
    memory.observe_safe(Pose2::new(-1.0, 0.0, 0.0));
    memory.observe_safe(Pose2::new(0.0, 1.2, 0.0));
    let mut back = ReturnToSafe::new(ReturnConfig::default()).unwrap();
    let goal = Point2::new(-5.0, 0.0);
    let mut phases = Vec::new();
    for k in 0..70 {
        let req = RecoveryRequest {
            time: k as f64 * 0.1,
            pose: Pose2::default(),
            goal,
            costmap: &map,
            body: vern_core::Body::spot(),
            without_own_spots: None,
            traversable_below: lethal(),
            phenomenon: Phenomenon::Entrapment,
            speed_limit: None,
            distance: None,
        };
        let RecoveryStep::Command(c) = back.step(&req, &memory).unwrap() else {
            panic!("cycle {k}: no command");
        };
        assert_eq!(c.wz, 0.0);
        let phase = if c.vx < -0.4 {
            "back"
        } else if c.vy < -0.4 {
            "aside"
        } else if c.vy > 0.4 {
            "left point"
        } else {
            panic!("cycle {k}: {c:?}")
        };
        if phases.last() != Some(&phase) {
            phases.push(phase);
        }
    }
    // The last: the left point stalls too, and its own sidestep is backwards.
    assert_eq!(phases, ["back", "aside", "back", "left point", "back"]);
    assert_eq!(back.target(), Some(Point2::new(0.0, 1.2)));
}

/// The first command a fresh `ReturnToSafe` with `cfg` gives for `req` (panics on any other
/// step).
fn first_command(cfg: ReturnConfig, req: &RecoveryRequest<'_>, memory: &SafeMemory) -> Twist2 {
    let mut back = ReturnToSafe::new(cfg).unwrap();
    match back.step(req, memory).unwrap() {
        RecoveryStep::Command(c) => c,
        other => panic!("no command: {other:?}"),
    }
}

/// The standard chain's step aside, return and last way out of a trap, over the safe points of
/// `memory`: what VERN-rs does before any back-up.
fn steps_then_return(memory: &SafeMemory) -> RecoveryChain {
    let mut chain = RecoveryChain::new(
        MonitorConfig::default(),
        *memory.config(),
        vec![
            Fallback::StepAside(StepAside::new(StepAsideConfig::default()).unwrap()),
            Fallback::ReturnToSafe(ReturnToSafe::new(ReturnConfig::default()).unwrap()),
            Fallback::StepAside(StepAside::new(StepAsideConfig::last_way_out()).unwrap()),
        ],
    )
    .unwrap();
    *chain.memory_mut() = memory.clone();
    chain
}

/// The first command [`steps_then_return`] gives for `req` (panics on any other step).
fn first_release(req: &RecoveryRequest<'_>, memory: &SafeMemory) -> Twist2 {
    match steps_then_return(memory).step(req).unwrap() {
        RecoveryStep::Command(c) => c,
        other => panic!("no command: {other:?}"),
    }
}

/// The request of a robot entrapped at the origin, facing east, with the goal at (6, -2).
fn entrapped_at_origin(costmap: &Grid<f32>) -> RecoveryRequest<'_> {
    RecoveryRequest {
        time: 0.0,
        pose: Pose2::new(0.0, 0.0, 0.0),
        goal: Point2::new(6.0, -2.0),
        costmap,
        body: vern_core::Body::spot(),
        without_own_spots: None,
        traversable_below: lethal(),
        phenomenon: Phenomenon::Entrapment,
        speed_limit: None,
        distance: None,
    }
}

/// Steps `back` from `pose` towards `goal` over `world`, in `phenomenon`, moving the robot by
/// each command for 0.1 s, until it is done (at most 4 s); every command must step to the
/// robot's right without turning. Returns where it is done.
fn step_right_until_done(
    back: &mut RecoveryChain,
    world: &World,
    mut pose: Pose2<Odom>,
    goal: Point2<Odom>,
    phenomenon: Phenomenon,
) -> Pose2<Odom> {
    for k in 0..40 {
        let m = world.costmap(pose);
        let req = RecoveryRequest {
            time: k as f64 * 0.1,
            pose,
            goal,
            costmap: &m,
            body: vern_core::Body::spot(),
            without_own_spots: None,
            traversable_below: lethal(),
            phenomenon,
            speed_limit: None,
            distance: None,
        };
        match back.step(&req).unwrap() {
            RecoveryStep::Command(c) => {
                assert_eq!(c.wz, 0.0);
                assert!(c.vy < 0.0 && c.vx.abs() < 1e-9, "cycle {k}: {c:?}");
                pose = pose.moved_by(c, 0.1);
            }
            RecoveryStep::Done => return pose,
            other => panic!("cycle {k}: {other:?}"),
        }
    }
    panic!("never done; at {pose:?}");
}

/// Safe points at x = -2, -1.5 and -1 m on the line behind a robot at the origin facing east.
fn safe_points_behind() -> SafeMemory {
    let mut memory = SafeMemory::new(MemoryConfig::default()).unwrap();
    for x in [-2.0, -1.5, -1.0] {
        memory.observe_safe(Pose2::new(x, 0.0, 0.0));
    }
    memory
}

/// VERN-rs's recovery of a robot at the origin facing east, goal at (6, -2), in `phenomenon`:
/// it steps 0.5 m to its right without turning and is done there, no safe point sought.
fn steps_right_from_origin(world: &World, memory: &SafeMemory, phenomenon: Phenomenon) {
    let mut back = steps_then_return(memory);
    let start = Pose2::<Odom>::new(0.0, 0.0, 0.0);
    let goal = Point2::new(6.0, -2.0);
    let pose = step_right_until_done(&mut back, world, start, goal, phenomenon);
    assert!(
        (pose.y + 0.5).abs() < 0.1 && pose.x.abs() < 1e-6,
        "{pose:?}"
    );
}

#[test]
fn an_entrapped_robot_with_no_safe_point_steps_aside_and_is_done() {
    // Grass all over and no safe point yet (caught in its first metres of grass), with a
    // trunk 0.4-0.8 m to the left: the robot steps 0.5 m to its right, without turning, and the
    // recovery is done there. Frozen instead (not entrapped), with the paper's return, it
    // reports no safe point.
    let world = World {
        ground: 10.0,
        discs: vec![(2.0, 1.6, 0.2, f32::INFINITY)],
    };
    let memory = SafeMemory::new(MemoryConfig::default()).unwrap();
    let mut back = steps_then_return(&memory);
    let start = Pose2::<Odom>::new(2.0, 1.0, 0.0);
    let goal = Point2::new(8.0, 1.0);
    let pose = step_right_until_done(&mut back, &world, start, goal, Phenomenon::Entrapment);
    assert!(
        (pose.y - 0.5).abs() < 0.1 && (pose.x - 2.0).abs() < 1e-6,
        "{pose:?}"
    );
    let m = world.costmap(pose);
    let frozen = RecoveryRequest {
        time: 10.0,
        pose,
        goal: Point2::new(8.0, 1.0),
        costmap: &m,
        body: vern_core::Body::spot(),
        without_own_spots: None,
        traversable_below: lethal(),
        phenomenon: Phenomenon::Freezing,
        speed_limit: None,
        distance: None,
    };
    let mut paper = ReturnToSafe::new(ReturnConfig::paper()).unwrap();
    assert!(matches!(
        paper.step(&frozen, &memory).unwrap(),
        RecoveryStep::Failed(RecoveryFailure::NoReachableSafePoint)
    ));
}

#[test]
fn an_entrapped_robot_steps_aside_toward_the_goal_before_any_return() {
    // Grass all over and safe points behind the robot: entrapped, it does not walk back but
    // steps across its heading to the side nearer the goal (here its right), without
    // turning, and is done there. With the paper's return instead, it heads back.
    let world = World {
        ground: 10.0,
        discs: vec![],
    };
    let memory = safe_points_behind();
    steps_right_from_origin(&world, &memory, Phenomenon::Entrapment);

    let mut paper = ReturnToSafe::new(ReturnConfig::paper()).unwrap();
    let start = Pose2::<Odom>::new(0.0, 0.0, 0.0);
    let m = world.costmap(start);
    let req = entrapped_at_origin(&m);
    let RecoveryStep::Command(c) = paper.step(&req, &memory).unwrap() else {
        panic!("no command");
    };
    assert!(c.vx < -0.4 && c.vy.abs() < 1e-9, "{c:?}");
    assert_eq!(paper.target(), Some(Point2::new(-1.0, 0.0)));
}

#[test]
fn a_step_aside_keeps_the_whole_body_off_a_trunk_behind_its_centre() {
    // Entrapped, goal ahead on the right, a trunk 0.45 m behind the centre and 0.6 m to the
    // right: a step right would put the tail on it, though the centre's own corridor clears
    // it. The robot steps left. Tested by its centre alone (`half_length` 0), it steps right.
    let world = World {
        ground: 10.0,
        discs: vec![(-0.45, -0.6, 0.12, f32::INFINITY)],
    };
    let memory = SafeMemory::new(MemoryConfig::default()).unwrap();
    let start = Pose2::<Odom>::new(0.0, 0.0, 0.0);
    let m = world.costmap(start);
    for (half_length, left) in [(0.55, true), (0.0, false)] {
        let req = RecoveryRequest {
            body: Body {
                footprint: Footprint::rect(2.0 * half_length, 0.5),
                ..Body::spot()
            },
            ..entrapped_at_origin(&m)
        };
        let c = first_release(&req, &memory);
        assert_eq!(c.wz, 0.0);
        assert!(
            c.vx.abs() < 1e-9 && (c.vy > 0.0) == left,
            "half length {half_length}: {c:?}"
        );
    }
}

#[test]
fn an_entrapped_robot_boxed_in_at_the_nose_steps_aside_and_back() {
    // Trunks beside the nose on both sides (0.6 m ahead, 0.75 m out): neither straight step
    // aside keeps the body off them, so the robot steps aside and `RELEASE_BACK` back, on the
    // goal's side (its right), without turning. Without the trunks it steps straight across.
    let world = World {
        ground: 10.0,
        discs: vec![
            (0.6, 0.75, 0.12, f32::INFINITY),
            (0.6, -0.75, 0.12, f32::INFINITY),
        ],
    };
    let memory = SafeMemory::new(MemoryConfig::default()).unwrap();
    let start = Pose2::<Odom>::new(0.0, 0.0, 0.0);
    let m = world.costmap(start);
    let req = entrapped_at_origin(&m);
    let c = first_release(&req, &memory);
    assert_eq!(c.wz, 0.0);
    let side = SIDESTEP + StepAsideConfig::default().tolerance;
    assert!(c.vy < 0.0 && c.vx < 0.0, "{c:?}");
    assert!(
        (c.vx / c.vy - RELEASE_BACK / side).abs() < 1e-6,
        "towards (-{RELEASE_BACK}, -{side}): {c:?}"
    );
    let open = World {
        ground: 10.0,
        discs: vec![],
    };
    let m = open.costmap(start);
    let c = first_release(&entrapped_at_origin(&m), &memory);
    assert!(c.vy < 0.0 && c.vx.abs() < 1e-9, "{c:?}");
}

#[test]
fn a_step_aside_keeps_the_bodys_rear_corner_off_a_trunk() {
    // Entrapped, goal ahead on the right, a trunk of radius 0.2 m that the rear right corner
    // of a body stepped right (0.55 m back, 0.9 m out) would cut by 5 cm. Tested from points
    // along the body out to where the clearance covers its corners, the robot steps left;
    // tested from points that stop `clearance` short of the tail (a half width of 0), the
    // corner goes unseen and it steps right, into the trunk.
    let world = World {
        ground: 10.0,
        discs: vec![(-0.656, -1.006, 0.2, f32::INFINITY)],
    };
    let memory = SafeMemory::new(MemoryConfig::default()).unwrap();
    let m = world.costmap(Pose2::<Odom>::new(0.0, 0.0, 0.0));
    for (half_width, left) in [(0.25, true), (0.0, false)] {
        let req = RecoveryRequest {
            body: Body {
                footprint: Footprint::rect(1.1, 2.0 * half_width),
                ..Body::spot()
            },
            ..entrapped_at_origin(&m)
        };
        let c = first_release(&req, &memory);
        assert!(
            c.vx.abs() < 1e-9 && (c.vy > 0.0) == left,
            "half width {half_width}: {c:?}"
        );
    }
}

#[test]
fn a_caught_robot_with_no_other_way_steps_back_over_its_own_unsafe_spot() {
    // Trunks beside the robot on both sides close every step aside, straight or backwards,
    // and no safe point is known. Behind it lies its own unsafe spot (grass it was caught in
    // before): lethal in `costmap`, absent from `without_own_spots`. Given that map, it steps
    // straight back over the spot; without it, it has no way out.
    let trunks = vec![
        (0.0, 0.9, 0.2, f32::INFINITY),
        (0.0, -0.9, 0.2, f32::INFINITY),
    ];
    let mut with_spot = trunks.clone();
    with_spot.push((-0.9, 0.0, 0.3, f32::INFINITY));
    let start = Pose2::<Odom>::new(0.0, 0.0, 0.0);
    let costmap = World {
        ground: 10.0,
        discs: with_spot,
    }
    .costmap(start);
    let spot_free = World {
        ground: 10.0,
        discs: trunks,
    }
    .costmap(start);
    let memory = SafeMemory::new(MemoryConfig::default()).unwrap();
    let req = entrapped_at_origin(&costmap);
    assert_eq!(
        steps_then_return(&memory).step(&req).unwrap(),
        RecoveryStep::Failed(RecoveryFailure::NoReachableSafePoint)
    );
    let req = RecoveryRequest {
        without_own_spots: Some(&spot_free),
        ..req
    };
    let c = first_release(&req, &memory);
    assert!(c.vx < -0.4 && c.vy.abs() < 1e-9 && c.wz == 0.0, "{c:?}");
    // The same with the distance field of `costmap` lent, as the Navigator lends it: the step
    // over the spot reads the other map, so it must not read that field.
    let field = vern_core::DistanceField::new(&costmap, req.traversable_below);
    let lent = RecoveryRequest {
        distance: Some(&field),
        ..req
    };
    assert_eq!(first_release(&lent, &memory), c);
}

/// Walks the standard chain east along y = 0 at 0.25 m/s to (3, 0), where it bumps; returns
/// the time and the pose.
fn walk_and_bump(chain: &mut RecoveryChain) -> (f64, Pose2<Odom>) {
    let mut t = 0.0;
    for k in 0..=60 {
        let p = Pose2::new(k as f64 * 0.05, 0.0, 0.0);
        assert_eq!(chain.observe(&obs(t, p, Twist2::unicycle(0.25, 0.0))), None);
        t += 0.1;
    }
    let pose = Pose2::new(3.0, 0.0, 0.0);
    let bumped = vern_recovery::Observation {
        collided: true,
        ..obs(t, pose, Twist2::unicycle(0.25, 0.0))
    };
    assert_eq!(chain.observe(&bumped), Some(Phenomenon::Collision));
    (t, pose)
}

/// Steps `chain` after a bump over `world` until done (at most 6 s), moving the robot by each
/// command for 0.1 s, checking each command with `check`; returns where it is done.
fn recover_from_bump(
    chain: &mut RecoveryChain,
    world: &World,
    (mut t, mut pose): (f64, Pose2<Odom>),
    check: impl Fn(&RecoveryChain, Twist2),
) -> Pose2<Odom> {
    let goal: Point2<Odom> = Point2::new(8.0, 0.0);
    for _ in 0..60 {
        t += 0.1;
        let map = world.costmap(pose);
        let req = request(t, pose, goal, &map, Phenomenon::Collision);
        match chain.step(&req).unwrap() {
            RecoveryStep::Command(cmd) => {
                check(chain, cmd);
                pose = pose.moved_by(cmd, 0.1);
            }
            RecoveryStep::Done => return pose,
            other => panic!("unexpected {other:?}"),
        }
    }
    panic!("still recovering at {pose:?}");
}

#[test]
fn after_a_bump_the_standard_chain_steps_aside_and_hands_back() {
    // A bush just beyond the nose, open ground beside: the robot steps 0.65 m across its
    // heading, without turning and never towards the bush, and hands back to the planner.
    let world = World {
        ground: 0.0,
        discs: vec![(3.9, 0.0, 0.3, 100.0)], // the bush it bumped
    };
    let mut chain = RecoveryChain::standard();
    let start = walk_and_bump(&mut chain);
    let end = recover_from_bump(&mut chain, &world, start, |chain, cmd| {
        assert_eq!(chain.name(), "step_aside");
        assert!(cmd.vx <= 1e-9 && cmd.vy != 0.0 && cmd.wz == 0.0, "{cmd:?}");
    });
    assert!(end.x > 2.5 && end.x <= 3.0 + 1e-9, "{end:?}");
    assert!(
        (end.y.abs() - 0.65).abs() < 0.15 && end.yaw == 0.0,
        "{end:?}"
    );
}

#[test]
fn after_a_bump_with_both_sides_closed_the_robot_steps_straight_back() {
    // Bushes ahead, on both sides and beside the steps aside and back: the robot steps
    // 0.65 m straight back without turning, not to the safe point nearest the goal's far
    // side, and hands back to the planner.
    let world = World {
        ground: 0.0,
        discs: vec![
            (3.9, 0.0, 0.3, 100.0),
            (3.0, 0.75, 0.3, 100.0),
            (3.0, -0.75, 0.3, 100.0),
            (2.5, 0.75, 0.3, 100.0),
            (2.5, -0.75, 0.3, 100.0),
        ],
    };
    let mut chain = RecoveryChain::standard();
    let start = walk_and_bump(&mut chain);
    let end = recover_from_bump(&mut chain, &world, start, |chain, cmd| {
        assert_eq!(chain.name(), "step_aside");
        assert!(
            cmd.vx < 0.0 && cmd.vy.abs() < 1e-9 && cmd.wz == 0.0,
            "{cmd:?}"
        );
    });
    assert!((end.x - 2.35).abs() < 0.15, "{end:?}");
    assert!(end.y.abs() < 0.05 && end.yaw.abs() < 0.1, "{end:?}");
}

#[test]
fn the_back_off_does_not_apply_to_freezing_or_entrapment() {
    let world = World {
        ground: GRASS,
        discs: vec![(1.0, 1.0, 0.5, 100.0)],
    };
    let mut chain = RecoveryChain::standard();
    let (t, pose) = walk_and_get_caught(&mut chain);
    let map = world.costmap(pose);
    let req = request(
        t,
        pose,
        Point2::new(-1.0, -1.0),
        &map,
        Phenomenon::Entrapment,
    );
    assert!(matches!(
        chain.step(&req).unwrap(),
        RecoveryStep::Command(_)
    ));
    assert_eq!(chain.name(), "step_aside");
}

#[test]
fn a_frozen_robot_steps_aside_toward_the_goal_instead_of_walking_back() {
    // Frozen in grass with safe points behind it and a trunk straight ahead: the robot steps
    // 0.5 m across its heading to the goal's side (its right) without turning and is done
    // there, rather than retrace its way. With the paper's return it heads back instead; with
    // both sides closed it returns to a safe point.
    let world = World {
        ground: 10.0,
        discs: vec![(1.2, 0.0, 0.3, f32::INFINITY)],
    };
    let memory = safe_points_behind();
    steps_right_from_origin(&world, &memory, Phenomenon::Freezing);

    let goal = Point2::new(6.0, -2.0);
    let start = Pose2::<Odom>::new(0.0, 0.0, 0.0);
    let m = world.costmap(start);
    let frozen = request(0.0, start, goal, &m, Phenomenon::Freezing);
    let c = first_command(ReturnConfig::paper(), &frozen, &memory);
    assert!(c.vx < -0.4 && c.vy.abs() < 1e-9, "{c:?}");

    // Trunks beside it on both sides, and beside the steps aside and back: it returns.
    let boxed = World {
        ground: 10.0,
        discs: vec![
            (1.2, 0.0, 0.3, f32::INFINITY),
            (0.0, 0.7, 0.2, f32::INFINITY),
            (0.0, -0.7, 0.2, f32::INFINITY),
            (-0.4, 0.7, 0.2, f32::INFINITY),
            (-0.4, -0.7, 0.2, f32::INFINITY),
        ],
    };
    let m = boxed.costmap(start);
    let frozen = request(0.0, start, goal, &m, Phenomenon::Freezing);
    let c = first_release(&frozen, &memory);
    assert!(c.vx < -0.4 && c.vy.abs() < 1e-9, "{c:?}");
}
