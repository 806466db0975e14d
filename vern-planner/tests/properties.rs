//! Invariants of the planner as proptest properties.

mod common;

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

/// The body a config of [`config`] plans for: Spot's for the holonomic form, the round one
/// otherwise.
fn body_of(cfg: &DwaConfig) -> Body {
    if cfg.form == Form::Holonomic {
        Body::spot()
    } else {
        common::round_body()
    }
}

fn planner(cfg: &DwaConfig) -> DwaPlanner {
    DwaPlanner::new(cfg.clone(), body_of(cfg)).unwrap()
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
    let radii: Vec<f64> = body_of(cfg)
        .footprint
        .circles()
        .iter()
        .map(|&(_, r)| r + margin)
        .collect();
    clear_radii(cfg, map, pose, &radii)
}

/// The same with a radius for each circle.
fn clear_radii(cfg: &DwaConfig, map: &Grid<f32>, pose: Pose2<Costmap>, radii: &[f64]) -> bool {
    let g = map.geometry();
    if g.cell_of(nalgebra::Point2::new(pose.x, pose.y)).is_none() {
        return false;
    }
    let (s, c) = pose.yaw.sin_cos();
    for (i, &v) in map.data().iter().enumerate() {
        if v < common::lethal() {
            continue;
        }
        let p = g.cell_center(g.cell(i).unwrap()).unwrap();
        for ((off, _), r) in body_of(cfg).footprint.circles().into_iter().zip(radii) {
            let (x, y) = (pose.x + off * c, pose.y + off * s);
            // A small tolerance for the planner's f32 distances.
            if (p.x - x).hypot(p.y - y) <= r - 1e-4 {
                return false;
            }
        }
    }
    true
}

/// For a start deeper in than any shrink clears: each circle's radius held to its distance
/// at the start from the nearest lethal cell centre, less the planner's 2 cm slack (zero at
/// the least), and never above the circle's own radius, and the distance each held circle
/// must keep at a rollout's end (its start distance; zero for one not held); `None` when the
/// body itself (the
/// rectangle or the circle) covers a lethal cell centre at the start, or a circle ahead of
/// the centre would be held while the robot walks (faster than 0.1 m/s).
fn held_radii(cfg: &DwaConfig, map: &Grid<f32>, at_rest: bool) -> Option<(Vec<f64>, Vec<f64>)> {
    let g = map.geometry();
    let in_body = |x: f64, y: f64| match body_of(cfg).footprint {
        Footprint::Circle { radius } => x.hypot(y) <= radius,
        Footprint::Rect { length, width } => x.abs() <= 0.5 * length && y.abs() <= 0.5 * width,
    };
    let touches = map.data().iter().enumerate().any(|(i, v)| {
        let p = g.cell_center(g.cell(i).unwrap()).unwrap();
        *v >= common::lethal() && in_body(p.x, p.y)
    });
    if touches {
        return None;
    }
    let starts: Vec<f64> = body_of(cfg)
        .footprint
        .circles()
        .iter()
        .map(|&(off, _)| {
            map.data()
                .iter()
                .enumerate()
                .filter(|(_, v)| **v >= common::lethal())
                .map(|(i, _)| {
                    let p = g.cell_center(g.cell(i).unwrap()).unwrap();
                    (p.x - off).hypot(p.y)
                })
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let circles = body_of(cfg).footprint.circles();
    let radii: Vec<f64> = circles
        .iter()
        .zip(&starts)
        .map(|(&(_, r), &d)| r.min((d - 0.02).max(0.0)))
        .collect();
    // A held circle must end as far from lethal cells as it starts.
    let ends = circles
        .iter()
        .zip(radii.iter().zip(&starts))
        .map(|(&(_, r), (&h, &d))| if h < r { d } else { 0.0 })
        .collect();
    // A lethal cell in a circle ahead of the centre is one a walking robot walks into: frozen.
    let front_held = !at_rest
        && body_of(cfg)
            .footprint
            .circles()
            .iter()
            .zip(&radii)
            .any(|(&(off, r), &h)| off > 0.0 && h < r);
    (!front_held).then_some((radii, ends))
}

/// How far the planner shrinks the footprint's circles for a start pose that touches with
/// them: as far as they bulge beyond a rectangle's sides (none for a circle), and never below a
/// circle's radius less the 2 cm slack.
fn deepest_shrink(cfg: &DwaConfig) -> f64 {
    let smallest = body_of(cfg)
        .footprint
        .circles()
        .iter()
        .map(|&(_, r)| r)
        .fold(f64::INFINITY, f64::min);
    let bulge = match body_of(cfg).footprint {
        Footprint::Circle { .. } => 0.0,
        Footprint::Rect { width, .. } => (smallest - 0.5 * width).max(0.0),
    };
    -(bulge.min(smallest - 0.02).max(0.0))
}

/// The radii the planner checks the footprint's circles with, and the gap a rollout must
/// keep at its end: the circles grown by the configured margin and no gap, or, for a start
/// pose inside the margin, grown by the largest margin that start pose keeps (bisected with
/// the brute force check, to 1 mm) less the planner's 2 cm slack (so possibly shrunk), and
/// that largest margin as the gap; for a start whose circles touch, the same with a negative
/// margin down to [`deepest_shrink`]; for a start that touches even then, [`held_radii`] with
/// their end distances, and `None` when the body itself touches (every sample is condemned).
fn start_radii(cfg: &DwaConfig, map: &Grid<f32>, velocity: Twist2) -> Option<(Vec<f64>, End)> {
    let grown = |m: f64| {
        body_of(cfg)
            .footprint
            .circles()
            .iter()
            .map(|&(_, r)| r + m)
            .collect()
    };
    let start = Pose2::default();
    if clear_brute_force(cfg, map, start, body_of(cfg).margin) {
        return Some((grown(body_of(cfg).margin), End::Free));
    }
    let (mut lo, mut hi) = if clear_brute_force(cfg, map, start, 0.0) {
        (0.0, body_of(cfg).margin)
    } else if clear_brute_force(cfg, map, start, deepest_shrink(cfg)) {
        (deepest_shrink(cfg), 0.0)
    } else {
        let at_rest = velocity.vx.hypot(velocity.vy) <= 0.1;
        return held_radii(cfg, map, at_rest).map(|(r, d)| (r, End::Held(d)));
    };
    while hi - lo > 1e-3 {
        let mid = 0.5 * (lo + hi);
        if clear_brute_force(cfg, map, start, mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some((grown(lo - 0.02), End::Gap(lo)))
}

/// What a rollout's end must keep: nothing more, a gap all round, or each held circle's start
/// distance.
enum End {
    Free,
    Gap(f64),
    Held(Vec<f64>),
}

/// Whether the circle at `off` on the axis of `pose` keeps `r` from every lethal cell centre.
fn circle_clear(map: &Grid<f32>, pose: Pose2<Costmap>, off: f64, r: f64) -> bool {
    let g = map.geometry();
    let (s, c) = pose.yaw.sin_cos();
    let (x, y) = (pose.x + off * c, pose.y + off * s);
    map.data().iter().enumerate().all(|(i, v)| {
        let p = g.cell_center(g.cell(i).unwrap()).unwrap();
        *v < common::lethal() || (p.x - x).hypot(p.y - y) > r
    })
}

/// Whether the body (rectangle or circle, not its covering circles) at `pose` covers no lethal
/// cell centre.
fn body_clear(cfg: &DwaConfig, map: &Grid<f32>, pose: Pose2<Costmap>) -> bool {
    let g = map.geometry();
    let (s, c) = pose.yaw.sin_cos();
    map.data().iter().enumerate().all(|(i, v)| {
        if *v < common::lethal() {
            return true;
        }
        let p = g.cell_center(g.cell(i).unwrap()).unwrap();
        let (dx, dy) = (p.x - pose.x, p.y - pose.y);
        let (bx, by) = (c * dx + s * dy, -s * dx + c * dy);
        match body_of(cfg).footprint {
            Footprint::Circle { radius } => bx.hypot(by) > radius,
            Footprint::Rect { length, width } => bx.abs() > 0.5 * length || by.abs() > 0.5 * width,
        }
    })
}

/// Whether a state keeps clear with `radii` grown by `t` and, for a held start, with its
/// body too.
fn state_clear(
    cfg: &DwaConfig,
    map: &Grid<f32>,
    pose: Pose2<Costmap>,
    radii: &[f64],
    rule: &End,
    t: f64,
) -> bool {
    clear_radii(cfg, map, pose, &plus(radii, t))
        && (!matches!(rule, End::Held(_)) || body_clear(cfg, map, pose))
}

/// Whether `end` keeps what `rule` asks, to a tolerance `t` (negative: looser).
fn end_clear(cfg: &DwaConfig, map: &Grid<f32>, end: Pose2<Costmap>, rule: &End, t: f64) -> bool {
    match rule {
        End::Free => true,
        End::Gap(g) => clear_brute_force(cfg, map, end, g + t),
        End::Held(d) => {
            // No held circle nearer than it started, and one 1 cm further.
            let further: Vec<f64> = d
                .iter()
                .map(|&x| if x > 0.0 { x + 0.01 } else { 0.0 })
                .collect();
            clear_radii(cfg, map, end, &plus(d, t))
                && body_of(cfg)
                    .footprint
                    .circles()
                    .iter()
                    .zip(&further)
                    .any(|(&(off, _), &f)| f > 0.0 && circle_clear(map, end, off, f + t))
        }
    }
}

/// Each radius grown by `t` (negative: shrunk).
fn plus(radii: &[f64], t: f64) -> Vec<f64> {
    radii.iter().map(|r| r + t).collect()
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
        // Near the line between a start the planner shrinks its circles for and one it holds
        // them at their start distances, its f32 distances may take either side.
        let deepest = deepest_shrink(&cfg);
        let tol = 2e-3;
        prop_assume!(
            clear_brute_force(&cfg, &map, Pose2::default(), deepest + tol)
                || !clear_brute_force(&cfg, &map, Pose2::default(), deepest - tol)
        );
        let velocity = Twist2::new(vx, if holonomic { vy } else { 0.0 }, wz);
        let req = PlanRequest { costmap: &map, lethal_threshold: common::lethal(), goal: Point2::new(gx, gy), velocity, regions: &[], path: &[], speed_limit: None, distance: None };
        let mut a = planner(&cfg);
        let mut b = planner(&cfg);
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
                let (radii, gap) = start_radii(&cfg, &map, velocity).expect("a body on a lethal cell moved");
                for p in a.rollout() {
                    prop_assert!(state_clear(&cfg, &map, *p, &radii, &gap, 0.0), "{:?}", p);
                }
                if let Some(end) = a.rollout().last() {
                    // As far from lethal cells at its end as the start (less the bisection's 1 mm).
                    prop_assert!(end_clear(&cfg, &map, *end, &gap, -1e-3), "{:?}", end);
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
        let req = PlanRequest { costmap: &map, lethal_threshold: common::lethal(), goal: Point2::new(2.0, 0.5), velocity: Twist2::new(vx, 0.0, wz), regions: &[], path: &[], speed_limit: None, distance: None };
        let mut planner = planner(&cfg);
        let plan = planner.plan(&req).unwrap();
        let w = planner.stats().window.unwrap();
        let mut samples = Vec::new();
        w.samples(&cfg, &mut samples);
        let mut states = vec![Pose2::default(); cfg.steps()];
        // Clear by a margin of 2 mm more than the planner needs, or touching by 2 mm less: the
        // cases the planner's f32 distances cannot get wrong.
        let tol = 2e-3;
        // A start touching with its circles may still leave, by rollouts that go no deeper in;
        // one touching with them shrunk as far as the planner shrinks them, by rollouts on
        // which no circle comes nearer than it starts. Near the line between the two the
        // planner's f32 distances may take either side.
        let deepest = deepest_shrink(&cfg);
        let shrunk_clear = clear_brute_force(&cfg, &map, Pose2::default(), deepest + tol);
        let shrunk_touching = !clear_brute_force(&cfg, &map, Pose2::default(), deepest - tol);
        prop_assume!(shrunk_clear || shrunk_touching);
        let mut rolled = |s: &Twist2| {
            roll_out(*s, cfg.dt, &mut states);
            states.clone()
        };
        let rollouts: Vec<_> = samples.iter().map(&mut rolled).collect();
        // The radii as the planner checks them, and the gap its rollouts must then keep at
        // their end (both bisect to 1 mm).
        let Some((radii, gap)) = start_radii(&cfg, &map, req.velocity) else {
            // The body covers a lethal cell: every sample is condemned.
            prop_assert!(matches!(plan, Plan::Frozen(_)), "the body touches, yet {:?}", plan);
            return Ok(());
        };
        let end_ok = |r: &Vec<Pose2<Costmap>>, t: f64| {
            r.last().is_none_or(|end| end_clear(&cfg, &map, *end, &gap, t))
        };
        let any_clear = rollouts.iter().any(|r| {
            r.iter().all(|p| state_clear(&cfg, &map, *p, &radii, &gap, tol)) && end_ok(r, tol)
        });
        let all_touching = rollouts.iter().all(|r| {
            r.iter().any(|p| !state_clear(&cfg, &map, *p, &radii, &gap, -tol))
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
        let mut planner = planner(&config(holonomic));
        let req = PlanRequest { costmap: &map, lethal_threshold: common::lethal(), goal: Point2::new(1.0, 1.0), velocity: Twist2::new(v[0], v[1], v[2]), regions: &[], path: &[], speed_limit: None, distance: None };
        prop_assert!(planner.plan(&req).is_ok());
    }

    /// Malformed input is an error, never a panic; odd but valid input is a plan.
    #[test]
    fn no_panic_on_arbitrary_input(
        goal in any::<(f64, f64)>(), vel in any::<(f64, f64, f64)>(), bad in any::<bool>(),
    ) {
        let mut map = costmap(&[]);
        if bad { map.data_mut()[17] = f32::NAN; }
        let mut planner = planner(&config(true));
        let req = PlanRequest { costmap: &map, lethal_threshold: common::lethal(), goal: Point2::new(goal.0, goal.1), velocity: Twist2::new(vel.0, vel.1, vel.2), regions: &[], path: &[], speed_limit: None, distance: None };
        let out = planner.plan(&req);
        let valid = goal.0.is_finite() && goal.1.is_finite() && vel.0.is_finite() && vel.1.is_finite() && vel.2.is_finite() && !bad;
        prop_assert_eq!(out.is_ok(), valid);
    }
}
