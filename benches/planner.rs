//! The planner's cycle: (a) PythonRobotics' configuration, 400 rollouts of 31 states, on its
//! scenario; (b) the Spot preset on a 200 x 200 `C_VA` full of vegetation; (c) the holonomic
//! form at 11 x 11 x 21 samples on the same map.
//!
//! ```text
//! cargo bench --bench planner
//! ```
#![allow(missing_docs)] // criterion_group! generates undocumented items.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use vern::demo::{PYTHONROBOTICS_OBSTACLES, SplitMix64};
use vern_core::*;
use vern_planner::{DwaConfig, DwaPlanner};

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
    let mut rng = SplitMix64::new(5);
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

fn planner_bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("planner");

    let (map, goal) = peer_map();
    let mut peer = DwaPlanner::new(DwaConfig::pythonrobotics()).unwrap();
    let req = PlanRequest {
        costmap: &map,
        goal,
        velocity: Twist2::ZERO,
        regions: &[],
    };
    peer.plan(&req).unwrap();
    assert_eq!(peer.stats().samples, 400);
    g.bench_function("pythonrobotics_400x31", |b| {
        b.iter(|| peer.plan(black_box(&req)).unwrap())
    });

    let (map, regions) = vegetation_map();
    let req = PlanRequest {
        costmap: &map,
        goal: Point2::new(4.0, 0.5),
        velocity: Twist2::unicycle(0.5, 0.1),
        regions: &regions,
    };
    let mut spot = DwaPlanner::new(DwaConfig::spot()).unwrap();
    g.bench_function("spot_vegetation_200x200", |b| {
        b.iter(|| {
            spot.reset();
            spot.plan(black_box(&req)).unwrap()
        })
    });
    let mut holo = DwaPlanner::new(DwaConfig::spot_holonomic()).unwrap();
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
