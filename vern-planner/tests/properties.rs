//! Invariants of the planner as proptest properties.

use proptest::prelude::*;
use vern_core::*;
use vern_planner::{DwaConfig, DwaPlanner, Form, roll_out};

const SIDE: usize = 80;
const RES: f64 = 0.1;

fn costmap(cells: &[(usize, usize, f32)]) -> Grid<f32> {
    let mut g = Grid::new(GridGeometry::centered(SIDE, SIDE, RES).unwrap(), 0.0f32);
    for &(c, r, v) in cells {
        if let Some(x) = g.get_mut(Cell::new(c % SIDE, r % SIDE)) {
            *x = v;
        }
    }
    g
}

fn cells() -> impl Strategy<Value = Vec<(usize, usize, f32)>> {
    prop::collection::vec(
        (
            0..SIDE,
            0..SIDE,
            prop_oneof![Just(f32::INFINITY), Just(100.0f32), 0f32..45.0],
        ),
        0..120,
    )
}

fn config(holonomic: bool) -> DwaConfig {
    let base = if holonomic {
        DwaConfig::spot_holonomic()
    } else {
        DwaConfig::default()
    };
    DwaConfig {
        sampling: vern_planner::Sampling::Count { v: 5, w: 7, vy: 3 },
        ..base
    }
}

/// `true` when the footprint circles at `pose`, grown by `margin`, keep clear of every lethal
/// cell centre and the pose is on the map: checked cell by cell, independently of the planner.
fn clear_brute_force(cfg: &DwaConfig, map: &Grid<f32>, pose: Pose2<Costmap>, margin: f64) -> bool {
    let g = map.geometry();
    if g.cell_of(nalgebra::Point2::new(pose.x, pose.y)).is_none() {
        return false;
    }
    let (s, c) = pose.yaw.sin_cos();
    for (i, &v) in map.data().iter().enumerate() {
        if v < cfg.lethal_threshold {
            continue;
        }
        let p = g.cell_center(g.cell(i).unwrap()).unwrap();
        for (off, r) in cfg.footprint.circles() {
            let (x, y) = (pose.x + off * c, pose.y + off * s);
            // A small tolerance for the planner's f32 distances.
            if (p.x - x).hypot(p.y - y) <= r + margin - 1e-4 {
                return false;
            }
        }
    }
    true
}

/// How far the planner shrinks the footprint's circles for a start pose that touches with
/// them: as far as they bulge beyond a rectangle's sides (none for a circle), and never below a
/// circle's radius less the 2 cm slack.
fn deepest_shrink(cfg: &DwaConfig) -> f64 {
    let smallest = cfg
        .footprint
        .circles()
        .iter()
        .map(|&(_, r)| r)
        .fold(f64::INFINITY, f64::min);
    let bulge = match cfg.footprint {
        vern_planner::Footprint::Circle { .. } => 0.0,
        vern_planner::Footprint::Rect { width, .. } => (smallest - 0.5 * width).max(0.0),
    };
    -(bulge.min(smallest - 0.02).max(0.0))
}

/// The safety margin the planner works with, and the gap a rollout must keep at its end: the
/// configured margin and none, or, for a start pose inside the margin, the largest margin that
/// start pose keeps (bisected with the brute force check, to 1 mm) less the planner's 2 cm
/// slack (so possibly negative: the circles shrunk), and that largest margin; for a start whose
/// circles touch, the same with a negative
/// margin down to [`deepest_shrink`]. `None` gap with a zero margin: the start touches even
/// with its circles shrunk (every sample is condemned).
fn start_margin(cfg: &DwaConfig, map: &Grid<f32>) -> (f64, Option<f64>) {
    let start = Pose2::default();
    if clear_brute_force(cfg, map, start, cfg.safety_margin) {
        return (cfg.safety_margin, None);
    }
    let (mut lo, mut hi) = if clear_brute_force(cfg, map, start, 0.0) {
        (0.0, cfg.safety_margin)
    } else if clear_brute_force(cfg, map, start, deepest_shrink(cfg)) {
        (deepest_shrink(cfg), 0.0)
    } else {
        return (0.0, None);
    };
    while hi - lo > 1e-3 {
        let mid = 0.5 * (lo + hi);
        if clear_brute_force(cfg, map, start, mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo - 0.02, Some(lo))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// Commands lie in V_s (scaled) and in the dynamic window; the chosen rollout touches no
    /// lethal cell; the same inputs give the same command.
    #[test]
    fn commands_in_limits_rollouts_clear_and_deterministic(
        map in cells(), holonomic in any::<bool>(),
        vx in 0f64..1.0, vy in -0.5f64..0.5, wz in -1f64..1.0,
        gx in -4f64..4.0, gy in -4f64..4.0,
    ) {
        let cfg = config(holonomic);
        let map = costmap(&map);
        let velocity = Twist2::new(vx, if holonomic { vy } else { 0.0 }, wz);
        let req = PlanRequest { costmap: &map, goal: Point2::new(gx, gy), velocity, regions: &[], path: &[] };
        let mut a = DwaPlanner::new(cfg.clone()).unwrap();
        let mut b = DwaPlanner::new(cfg.clone()).unwrap();
        let pa = a.plan(&req).unwrap();
        let pb = b.plan(&req).unwrap();
        prop_assert_eq!(pa, pb);
        let stats = a.stats();
        let w = stats.window.unwrap();
        match pa {
            Plan::Move(cmd) => {
                let t = cmd.twist;
                prop_assert!(w.v.contains(t.vx) && w.w.contains(t.wz) && w.vy.contains(t.vy));
                prop_assert!(t.vx >= cfg.v_min - 1e-9 && t.vx <= cfg.v_max + 1e-9);
                prop_assert!(t.wz.abs() <= cfg.w_max + 1e-9);
                if cfg.form == Form::Unicycle { prop_assert_eq!(t.vy, 0.0); }
                prop_assert!(t.vy.abs() <= cfg.vy_max + 1e-9);
                prop_assert_eq!(a.rollout(), b.rollout());
                let (margin, gap) = start_margin(&cfg, &map);
                for p in a.rollout() {
                    prop_assert!(clear_brute_force(&cfg, &map, *p, margin), "{:?}", p);
                }
                if let (Some(gap), Some(end)) = (gap, a.rollout().last()) {
                    // As far from lethal cells at its end as the start (less the bisection's 1 mm).
                    prop_assert!(clear_brute_force(&cfg, &map, *end, gap - 1e-3), "{:?}", end);
                }
                prop_assert!(stats.admissible > 0);
            }
            Plan::Frozen(f) => {
                prop_assert_eq!(stats.admissible, 0);
                prop_assert_eq!(f.lethal + f.braking, f.candidates);
                prop_assert!(a.rollout().is_empty());
            }
        }
    }

    /// Frozen exactly when no sample is admissible, checked sample by sample by brute force
    /// (braking off, so that admissibility is the footprint's alone).
    #[test]
    fn frozen_exactly_when_no_sample_is_admissible(
        map in cells(), holonomic in any::<bool>(), vx in 0f64..1.0, wz in -1f64..1.0,
    ) {
        let cfg = DwaConfig { brake_accel: 1e9, ..config(holonomic) };
        let map = costmap(&map);
        let req = PlanRequest { costmap: &map, goal: Point2::new(2.0, 0.5), velocity: Twist2::new(vx, 0.0, wz), regions: &[], path: &[] };
        let mut planner = DwaPlanner::new(cfg.clone()).unwrap();
        let plan = planner.plan(&req).unwrap();
        let w = planner.stats().window.unwrap();
        let mut samples = Vec::new();
        w.samples(&cfg, &mut samples);
        let mut states = vec![Pose2::default(); cfg.steps()];
        // Clear by a margin of 2 mm more than the planner needs, or touching by 2 mm less: the
        // cases the planner's f32 distances cannot get wrong.
        let tol = 2e-3;
        // A start touching with its circles may still leave, by rollouts that go no deeper in;
        // one touching with them shrunk as far as the planner shrinks them may not.
        let deepest = deepest_shrink(&cfg);
        let start_clear = clear_brute_force(&cfg, &map, Pose2::default(), deepest + tol);
        let start_touching = !clear_brute_force(&cfg, &map, Pose2::default(), deepest - tol);
        let mut rolled = |s: &Twist2| {
            roll_out(*s, cfg.dt, &mut states);
            states.clone()
        };
        let rollouts: Vec<_> = samples.iter().map(&mut rolled).collect();
        // The margin as the planner drops it for a start inside it, and the gap its rollouts
        // must then keep at their end (both bisect to 1 mm).
        let (margin, gap) = start_margin(&cfg, &map);
        let end_ok = |r: &Vec<Pose2<Costmap>>, t: f64| match (gap, r.last()) {
            (Some(g), Some(end)) => clear_brute_force(&cfg, &map, *end, g + t),
            _ => true,
        };
        let any_clear = start_clear
            && rollouts.iter().any(|r| {
                r.iter().all(|p| clear_brute_force(&cfg, &map, *p, margin + tol)) && end_ok(r, tol)
            });
        let all_touching = start_touching
            || rollouts.iter().all(|r| {
                r.iter().any(|p| !clear_brute_force(&cfg, &map, *p, margin - tol))
                    || !end_ok(r, -tol - 1e-3)
            });
        if any_clear {
            prop_assert!(matches!(plan, Plan::Move(_)), "a sample is clear, yet {:?}", plan);
        }
        if all_touching {
            prop_assert!(matches!(plan, Plan::Frozen(_)), "every sample touches, yet {:?}", plan);
        }
    }

    /// Huge but finite velocities over a map dense enough for the distance transform never
    /// panic (the window clamps them into V_s).
    #[test]
    fn huge_velocities_never_panic(v in prop::array::uniform3(-1e300f64..1e300), holonomic in any::<bool>()) {
        let cells: Vec<_> = (0..SIDE * SIDE / 3).map(|i| (i * 7 % SIDE, i * 3 % SIDE, 100.0f32)).collect();
        let map = costmap(&cells);
        let mut planner = DwaPlanner::new(config(holonomic)).unwrap();
        let req = PlanRequest { costmap: &map, goal: Point2::new(1.0, 1.0), velocity: Twist2::new(v[0], v[1], v[2]), regions: &[], path: &[] };
        prop_assert!(planner.plan(&req).is_ok());
    }

    /// Malformed input is an error, never a panic; odd but valid input is a plan.
    #[test]
    fn no_panic_on_arbitrary_input(
        goal in any::<(f64, f64)>(), vel in any::<(f64, f64, f64)>(), bad in any::<bool>(),
    ) {
        let mut map = costmap(&[]);
        if bad { map.data_mut()[17] = f32::NAN; }
        let mut planner = DwaPlanner::new(config(true)).unwrap();
        let req = PlanRequest { costmap: &map, goal: Point2::new(goal.0, goal.1), velocity: Twist2::new(vel.0, vel.1, vel.2), regions: &[], path: &[] };
        let out = planner.plan(&req);
        let valid = goal.0.is_finite() && goal.1.is_finite() && vel.0.is_finite() && vel.1.is_finite() && vel.2.is_finite() && !bad;
        prop_assert_eq!(out.is_ok(), valid);
    }
}
