//! Recovery's hot paths: one progress-monitor update in steady state, and one recovery-point
//! choice among 10^4 safe points on a 200 x 200 cost map with trees and grass.
//!
//! ```text
//! cargo bench -p vern-eval --bench recovery
//! ```
#![allow(missing_docs)] // criterion_group! generates undocumented items.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use vern_core::*;
use vern_recovery::*;
use vern_sim::SimRng;

fn recovery_bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("recovery");

    // Steady state: a full 5 s window at 10 Hz.
    let mut monitor = ProgressMonitor::new(MonitorConfig::default()).unwrap();
    let mut k = 0u64;
    let mut tick = |m: &mut ProgressMonitor| {
        k += 1;
        let x = k as f64 * 0.05;
        let obs = Observation {
            time: k as f64 * 0.1,
            pose: Pose2::new(x, 0.0, 0.0),
            command: Twist2::unicycle(0.5, 0.0),
            frozen: false,
            collided: false,
        };
        m.update(black_box(&obs))
    };
    for _ in 0..100 {
        tick(&mut monitor);
    }
    g.bench_function("monitor_update", |b| b.iter(|| tick(&mut monitor)));

    // 10^4 safe points within 5 m, trees and grass on the map.
    let geometry = GridGeometry::centered(200, 200, 0.05).unwrap();
    let mut rng = SimRng::new(3);
    let trees: Vec<(f64, f64)> = (0..20)
        .map(|_| (rng.next_f64() * 8.0 - 4.0, rng.next_f64() * 8.0 - 4.0))
        .collect();
    let mut map = Grid::new(geometry, 0.0f32);
    for (i, v) in map.data_mut().iter_mut().enumerate() {
        let p = geometry.cell_center(geometry.cell(i).unwrap()).unwrap();
        *v = if trees.iter().any(|t| (p.x - t.0).hypot(p.y - t.1) < 0.3) {
            100.0
        } else {
            15.0
        };
    }
    let mut memory = SafeMemory::new(MemoryConfig {
        safe_spacing: 1e-3,
        safe_capacity: 10_000,
        ..MemoryConfig::default()
    })
    .unwrap();
    while memory.safe_points().len() < 10_000 {
        let (x, y) = (rng.next_f64() * 8.0 - 4.0, rng.next_f64() * 8.0 - 4.0);
        memory.observe_safe(Pose2::new(x, y, 0.0));
    }
    let req = RecoveryRequest {
        time: 0.0,
        pose: Pose2::default(),
        goal: Point2::new(20.0, 3.0),
        costmap: &map,
        body: vern_core::Body::spot(),
        without_own_spots: None,
        traversable_below: vern_costmap::ClearWeights::default().lethal_threshold(),
        phenomenon: Phenomenon::Entrapment,
        speed_limit: None,
        distance: None,
    };
    let mut back = ReturnToSafe::new(ReturnConfig::default()).unwrap();
    assert!(back.choose(&req, &memory).is_some());
    g.bench_function("choose_among_10k_safe_points", |b| {
        b.iter(|| back.choose(black_box(&req), &memory))
    });
    // The first step of an entrapped robot: the swept-body corridor of a step aside, built
    // and tested on both sides.
    assert!(matches!(
        back.step(&req, &memory).unwrap(),
        RecoveryStep::Command(_)
    ));
    back.reset();
    g.bench_function("entrapped_step_aside", |b| {
        b.iter(|| {
            let step = back.step(black_box(&req), &memory).unwrap();
            back.reset();
            step
        })
    });
    g.finish();
}

criterion_group!(benches, recovery_bench);
criterion_main!(benches);
