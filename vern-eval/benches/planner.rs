//! The planner's cycle: (a) PythonRobotics' configuration, 400 rollouts of 31 states, on its
//! scenario; (b) the Spot preset on a 200 x 200 `C_VA` full of vegetation; (c) the holonomic
//! form at 11 x 11 x 21 samples on the same map; (d) the distance field of that map, which a
//! `Navigator` builds once a cycle, and (b) reading it lent instead of building its own.
//!
//! ```text
//! cargo bench -p vern-eval --bench planner
//! ```
#![allow(missing_docs)] // criterion_group! generates undocumented items.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use vern_core::*;
use vern_costmap::ClearWeights;
use vern_eval::pythonrobotics::PYTHONROBOTICS_OBSTACLES;
use vern_planner::{DwaConfig, DwaPlanner};
use vern_sim::SimRng;

/// The peer's first cycle: at the start pose, from rest, obstacles rasterised at 5 cm.
fn peer_map() -> (Grid<f32>, Point2<Costmap>) {
    let mut map = Grid::new(GridGeometry::centered(200, 200, 0.05).unwrap(), 0.0f32);
    let pose: Pose2<Odom> = Pose2::new(0.0, 0.0, std::f64::consts::PI / 8.0);
    let to_c = pose.frame_to_costmap();
    for &(x, y) in &PYTHONROBOTICS_OBSTACLES {
        if let Some(c) = map
            .geometry()
            .cell_of(to_c.apply(Point2::new(x, y)).coords())
        {
            *map.get_mut(c).unwrap() = 100.0;
        }
    }
    (map, to_c.apply(Point2::new(10.0, 10.0)))
}

/// A 10 m x 10 m C_VA full of vegetation: grass of random cost everywhere, bushes and trees
/// (lethal discs), an unsafe spot behind the robot, and four tile regions ahead.
fn vegetation_map() -> (Grid<f32>, Vec<TileRegion>) {
    let g = GridGeometry::centered(200, 200, 0.05).unwrap();
    let mut map = Grid::new(g, 0.0f32);
    let mut rng = SimRng::new(5);
    let blobs: Vec<(f64, f64, f64)> = (0..25)
        .map(|_| {
            let (x, y) = (rng.next_f64() * 10.0 - 5.0, rng.next_f64() * 10.0 - 5.0);
            (x, y, 0.2 + 0.4 * rng.next_f64())
        })
        .filter(|(x, y, r)| x.hypot(*y) > r + 0.8)
        .collect();
    for (i, v) in map.data_mut().iter_mut().enumerate() {
        let p = g.cell_center(g.cell(i).unwrap()).unwrap();
        *v = if blobs.iter().any(|(x, y, r)| (p.x - x).hypot(p.y - y) < *r) {
            100.0
        } else if (p.x + 1.5).hypot(p.y) < 0.4 {
            f32::INFINITY
        } else if rng.next_f64() < 0.6 {
            (5.0 + 25.0 * rng.next_f64()) as f32
        } else {
            0.0
        };
    }
    let regions = (0..4)
        .map(|t| {
            let cells = (0..g.len())
                .filter_map(|i| g.cell(i))
                .filter(|c| {
                    let p = g.cell_center(*c).unwrap();
                    let near = p.x > 0.7 && p.x < 1.9;
                    let far = p.x >= 1.9 && p.x < 5.0;
                    let left = p.y > 0.0 && p.y.abs() < p.x;
                    let right = p.y <= 0.0 && p.y.abs() < p.x;
                    match t {
                        0 => far && left,
                        1 => far && right,
                        2 => near && left,
                        _ => near && right,
                    }
                })
                .collect();
            TileRegion {
                tile: t,
                class: VegetationClass::DenseGrass,
                cost: 25.0,
                kappa: 0.7,
                cells,
            }
        })
        .collect();
    (map, regions)
}

/// A plain rendition of PythonRobotics' `dwa_control` for the same-run comparison: per sample a
/// freshly allocated trajectory integrated with `sin`/`cos` every step, and the obstacle cost
/// over every state and every obstacle point, as that code (and a direct port of it) does.
fn peer_rendition(state: [f64; 5], goal: (f64, f64), obstacles: &[(f64, f64)]) -> (f64, f64) {
    use std::f64::consts::PI;
    let (max_speed, min_speed, max_yaw_rate): (f64, f64, f64) = (1.0, -0.5, 40.0 * PI / 180.0);
    let (max_accel, max_delta_yaw_rate) = (0.2, 40.0 * PI / 180.0);
    let (v_res, yaw_res, dt, predict_time) = (0.01, 0.1 * PI / 180.0, 0.1, 3.0);
    let (to_goal_gain, speed_gain, obstacle_gain, radius) = (0.15, 1.0, 1.0, 1.0);
    let dw = [
        min_speed.max(state[3] - max_accel * dt),
        max_speed.min(state[3] + max_accel * dt),
        (-max_yaw_rate).max(state[4] - max_delta_yaw_rate * dt),
        max_yaw_rate.min(state[4] + max_delta_yaw_rate * dt),
    ];
    let arange = |lo: f64, hi: f64, step: f64| {
        let n = ((hi - lo) / step).ceil().max(0.0) as usize;
        (0..n).map(move |i| lo + i as f64 * step)
    };
    let mut best = (f64::INFINITY, 0.0, 0.0);
    for v in arange(dw[0], dw[1], v_res) {
        for y in arange(dw[2], dw[3], yaw_res) {
            let mut x = state;
            let mut traj = vec![x];
            let mut time = 0.0;
            while time <= predict_time {
                x[2] += y * dt;
                x[0] += v * x[2].cos() * dt;
                x[1] += v * x[2].sin() * dt;
                x[3] = v;
                x[4] = y;
                traj.push(x);
                time += dt;
            }
            let last = traj[traj.len() - 1];
            let err = (goal.1 - last[1]).atan2(goal.0 - last[0]) - last[2];
            let to_goal = to_goal_gain * err.sin().atan2(err.cos()).abs();
            let speed = speed_gain * (max_speed - last[3]);
            let mut min_r = f64::INFINITY;
            for s in &traj {
                for o in obstacles {
                    min_r = min_r.min((s[0] - o.0).hypot(s[1] - o.1));
                }
            }
            let ob = if min_r <= radius {
                f64::INFINITY
            } else {
                obstacle_gain / min_r
            };
            let cost = to_goal + speed + ob;
            if cost <= best.0 {
                best = (cost, v, y);
            }
        }
    }
    (best.1, best.2)
}

fn planner_bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("planner");

    // The peer's own algorithm, same scenario, same machine, same run.
    let start = [0.0, 0.0, std::f64::consts::PI / 8.0, 0.0, 0.0];
    g.bench_function("peer_rendition_400x31", |b| {
        b.iter(|| peer_rendition(black_box(start), (10.0, 10.0), &PYTHONROBOTICS_OBSTACLES))
    });

    let (map, goal) = peer_map();
    let mut peer =
        DwaPlanner::new(DwaConfig::pythonrobotics(), vern_core::Body::circle(1.0)).unwrap();
    let req = PlanRequest {
        costmap: &map,
        // The peer's obstacle points are cells of 100 on free ground.
        lethal_threshold: 50.0,
        goal,
        velocity: Twist2::ZERO,
        regions: &[],
        path: &[],
        speed_limit: None,
        distance: None,
    };
    peer.plan(&req).unwrap();
    assert_eq!(peer.stats().samples, 400);
    g.bench_function("pythonrobotics_400x31", |b| {
        b.iter(|| peer.plan(black_box(&req)).unwrap())
    });

    let (map, regions) = vegetation_map();
    let req = PlanRequest {
        costmap: &map,
        lethal_threshold: ClearWeights::default().lethal_threshold(),
        goal: Point2::new(4.0, 0.5),
        velocity: Twist2::unicycle(0.5, 0.1),
        regions: &regions,
        path: &[],
        speed_limit: None,
        distance: None,
    };
    let mut spot = DwaPlanner::new(DwaConfig::spot(), vern_core::Body::spot()).unwrap();
    g.bench_function("spot_vegetation_200x200", |b| {
        b.iter(|| {
            spot.reset();
            spot.plan(black_box(&req)).unwrap()
        })
    });
    // The distance field a Navigator builds once a cycle, and the planner reading it lent.
    g.bench_function("distance_field_200x200", |b| {
        let mut field = DistanceField::default();
        b.iter(|| field.build(black_box(&map), req.lethal_threshold))
    });
    let field = DistanceField::new(&map, req.lethal_threshold);
    let lent = PlanRequest {
        distance: Some(&field),
        ..req
    };
    g.bench_function("spot_vegetation_200x200_lent", |b| {
        b.iter(|| {
            spot.reset();
            spot.plan(black_box(&lent)).unwrap()
        })
    });
    let mut holo = DwaPlanner::new(DwaConfig::spot_holonomic(), vern_core::Body::spot()).unwrap();
    let req = PlanRequest {
        velocity: Twist2::new(0.5, 0.1, 0.1),
        ..req
    };
    holo.plan(&req).unwrap();
    assert_eq!(holo.stats().samples, 11 * 11 * 21);
    g.bench_function("holonomic_11x11x21", |b| {
        b.iter(|| {
            holo.reset();
            holo.plan(black_box(&req)).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, planner_bench);
criterion_main!(benches);
