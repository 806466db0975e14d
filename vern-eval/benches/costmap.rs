//! The cost-map pipeline on a VLP-16-sized cloud (16 rings x 1800 points) and a 10 m x 10 m
//! grid at 0.05 m (200 x 200 cells): slicing, the continuous and vertical surface detectors,
//! the permeability ray tracing, `C_crit`, `C_VA` with four tile footprints and class memory,
//! the hidden ground over it and its speed limit, and all of it in one frame.
//!
//! ```text
//! cargo bench -p vern-eval --bench costmap
//! ```

#![allow(missing_docs)] // criterion_group! generates undocumented items.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use vern_core::{
    Grid, GridGeometry, Odom, Point2, Pose2, TileClassification, TileGrid, VegetationClass,
};
use vern_costmap::{
    Camera, ClearWeights, ContinuousConfig, ContinuousSurfaces, FrameInput, HiddenGround,
    LidarSlicer, OcclusionConfig, Permeability, PermeabilityConfig, SliceConfig, Slices,
    TileFootprints, UnsafeSpot, VegetationConfig, VegetationCostmap, VerticalConfig,
    VerticalSurfaces,
};
use vern_eval::scenes::{self, bush, grass, tree};
use vern_sim::{Lidar, LidarConfig, SimRng, World};

/// A denser scene than the example's: grass all around, trees and bushes, so that many rays
/// return within the grid.
fn scene() -> World {
    let mut world = scenes::costmap_example();
    world.objects.extend([
        grass([-2.0, -2.5], 1.5, 1.2, true),
        grass([0.5, 3.0], 1.2, 0.8, false),
        tree([-3.5, 3.5], 0.35, 8.0),
        tree([2.0, -4.0], 0.25, 5.0),
        bush([-1.0, -1.2], 0.4, 0.3),
    ]);
    world
}

fn costmap_bench(c: &mut Criterion) {
    let geometry = GridGeometry::centered(200, 200, 0.05).unwrap();
    let world = scene();
    let mut lidar = Lidar::new(LidarConfig::default()).unwrap();
    let cloud = lidar.scan(&world, world.start, &mut SimRng::new(11)).points;
    assert_eq!(cloud.len(), 16 * 1800);
    let camera = Camera::default();
    let footprints = TileFootprints::compute(&camera, TileGrid::QUADRANTS, &geometry).unwrap();
    let mut slicer =
        LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
    let mut slices = Slices::new(geometry);
    let mut costmap = VegetationCostmap::new(VegetationConfig::default(), footprints).unwrap();
    let tiles = [
        TileClassification::new(VegetationClass::DenseGrass, 0.1, 0.8).unwrap(),
        TileClassification::new(VegetationClass::Tree, 0.1, 0.8).unwrap(),
        TileClassification::new(VegetationClass::Bush, 0.1, 0.8).unwrap(),
        TileClassification::new(VegetationClass::SparseGrass, 0.1, 0.8).unwrap(),
    ];
    let spots = [UnsafeSpot {
        at: Point2::<Odom>::new(-1.5, 0.5),
        radius: 0.4,
    }];
    let pose = Pose2::new(0.0, 0.0, 0.0);
    let mut g = c.benchmark_group("costmap");

    // The yardstick of the foundation issue, in the same run: marking one layer naively
    // (index and set, no bands, no counts).
    let mut naive = Grid::new(geometry, 0.0f32);
    g.bench_function("naive_mark_one_layer", |b| {
        b.iter(|| {
            naive.fill(0.0);
            for p in black_box(&cloud) {
                if let Some(c) = geometry.cell_of(nalgebra::Point2::new(p[0] as f64, p[1] as f64))
                    && let Some(v) = naive.get_mut(c)
                {
                    *v = 100.0;
                }
            }
        })
    });
    g.bench_function("slice_vlp16", |b| {
        b.iter(|| slicer.slice(black_box(&cloud), &mut slices).unwrap())
    });
    // The two solid detectors on the organised cloud (ring-major).
    let mut found = Vec::new();
    let mut continuous = ContinuousSurfaces::new(ContinuousConfig::default()).unwrap();
    assert!(continuous.detect(&cloud, 16, &mut found).unwrap() > 0);
    g.bench_function("continuous_surfaces_vlp16", |b| {
        b.iter(|| {
            continuous
                .detect(black_box(&cloud), 16, &mut found)
                .unwrap()
        })
    });
    // Ray tracing every return through the odom window (the pose alternates between two
    // cells, so that each scan also shifts the window).
    let mut permeability = Permeability::new(
        PermeabilityConfig::default(),
        vern_costmap::SelfFilter::new(
            &vern_core::Body::spot(),
            &vern_costmap::LidarMount::default(),
        ),
    )
    .unwrap();
    let mut step = 0u32;
    g.bench_function("permeability_vlp16", |b| {
        b.iter(|| {
            step += 1;
            let pose = Pose2::new(0.1 * f64::from(step % 2), 0.0, 0.0);
            permeability
                .update(black_box(&cloud), pose, &mut found)
                .unwrap()
        })
    });
    let mut vertical = VerticalSurfaces::new(VerticalConfig::default()).unwrap();
    g.bench_function("vertical_surfaces_vlp16", |b| {
        b.iter(|| vertical.detect(black_box(&cloud), 16, &mut found).unwrap())
    });
    slicer.slice(&cloud, &mut slices).unwrap();
    let mut crit = Grid::new(geometry, 0.0f32);
    g.bench_function("crit", |b| {
        b.iter(|| slices.crit_into(black_box(&mut crit)).unwrap())
    });
    let mut time = 0.0;
    g.bench_function("c_va", |b| {
        b.iter(|| {
            time += 0.1;
            let input = FrameInput {
                slices: &slices,
                tiles: Some(&tiles),
                pose,
                time,
                unsafe_spots: &spots,
            };
            costmap.update(black_box(&input)).map(|_| ()).unwrap()
        })
    });
    // Hidden ground over that C_VA (its cells stay below lethal, so every pass finds the same
    // ones), and its speed limit in every direction.
    let mut hidden = HiddenGround::new(
        OcclusionConfig::default(),
        geometry,
        &vern_core::Body::spot(),
        1.5,
    )
    .unwrap();
    let w = ClearWeights::default();
    let mut va = costmap.costmap().clone();
    g.bench_function("hidden_ground", |b| {
        b.iter(|| {
            hidden.apply(
                &slices.low,
                &slices.mid,
                black_box(&mut va),
                w.lethal_threshold(),
                w.pliable_max_cost(),
                costmap.unclassified(),
            )
        })
    });
    assert!(!hidden.cells().is_empty());
    g.bench_function("hidden_ground_speed_limit", |b| {
        let top = vern_nav::NavigatorConfig::default().stack().top_speed;
        b.iter(|| black_box(&hidden).speed_limit(top))
    });
    // One whole frame: cloud -> three slices -> C_crit -> C_VA (moving pose, memory on).
    let mut k = 0u32;
    g.bench_function("frame_vlp16_to_c_va", |b| {
        b.iter(|| {
            k += 1;
            let pose = Pose2::new(0.01 * k as f64, 0.0, 0.001 * k as f64);
            slicer.slice(black_box(&cloud), &mut slices).unwrap();
            let input = FrameInput {
                slices: &slices,
                tiles: Some(&tiles),
                pose,
                time: k as f64 * 0.1,
                unsafe_spots: &spots,
            };
            costmap.update(&input).map(|_| ()).unwrap()
        })
    });
    // The once-per-camera cost, for scale.
    g.bench_function("footprints_compute", |b| {
        b.iter(|| {
            TileFootprints::compute(black_box(&camera), TileGrid::QUADRANTS, &geometry).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, costmap_bench);
criterion_main!(benches);
