//! The cost-map equations checked against values computed by hand.

use core::f32::consts::FRAC_PI_2;

use nalgebra::Point2 as P;
use vern_core::*;
use vern_costmap::*;

fn setup() -> (GridGeometry, LidarSlicer, VegetationCostmap, Slices) {
    let geometry = GridGeometry::centered(200, 200, 0.05).unwrap();
    let slicer =
        LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
    let footprints =
        TileFootprints::compute(&Camera::default(), TileGrid::QUADRANTS, &geometry).unwrap();
    let config = VegetationConfig {
        memory_fade_s: None,
        ..VegetationConfig::default()
    };
    let costmap = VegetationCostmap::new(config, footprints).unwrap();
    (geometry, slicer, costmap, Slices::new(geometry))
}

#[test]
fn crit_is_the_sum_of_the_slices() {
    let (_, mut slicer, _, mut slices) = setup();
    // A bush (low only), grass (low + mid), a tree (all three).
    let cloud = [
        [1.0, 2.0, 0.3],
        [2.0, 2.0, 0.3],
        [2.0, 2.0, 0.6],
        [3.0, 2.0, 0.3],
        [3.0, 2.0, 0.6],
        [3.0, 2.0, 2.0],
    ];
    let stats = slicer.slice(&cloud, &mut slices).unwrap();
    assert_eq!(stats.used, 6);
    let crit = slices.crit();
    assert_eq!(crit.value_at(P::new(1.0, 2.0)), Some(&100.0));
    assert_eq!(crit.value_at(P::new(2.0, 2.0)), Some(&200.0));
    assert_eq!(crit.value_at(P::new(3.0, 2.0)), Some(&300.0));
    assert_eq!(slices.mid.value_at(P::new(1.0, 2.0)), Some(&0.0));
    assert_eq!(slices.high.value_at(P::new(2.0, 2.0)), Some(&0.0));
    assert_eq!(crit.data().iter().filter(|v| **v > 0.0).count(), 3);
}

#[test]
fn min_hits_thresholds_each_band() {
    let geometry = GridGeometry::centered(20, 20, 0.5).unwrap();
    let cfg = SliceConfig {
        min_hits: 3,
        ..SliceConfig::default()
    };
    let mut slicer = LidarSlicer::new(cfg, geometry, &vern_core::Body::spot()).unwrap();
    let mut slices = Slices::new(geometry);
    let cloud = [
        [2.1, 0.1, 0.3],
        [2.2, 0.2, 0.3],
        [2.3, 0.3, 0.3],
        [3.1, 0.1, 0.3],
        [3.2, 0.1, 0.3],
    ];
    slicer.slice(&cloud, &mut slices).unwrap();
    assert_eq!(slices.low.value_at(P::new(2.2, 0.2)), Some(&100.0));
    assert_eq!(slices.low.value_at(P::new(3.1, 0.1)), Some(&0.0));
}

#[test]
fn height_is_the_mean_of_crit_over_obstacle_cells() {
    let (geometry, mut slicer, mut costmap, mut slices) = setup();
    // In Q1/Q2's footprint (3 m ahead): one 300 cell and one 100 cell on the left (Q1).
    let cloud = [
        [3.0, 0.5, 0.3],
        [3.0, 0.5, 0.6],
        [3.0, 0.5, 2.0],
        [3.2, 0.8, 0.3],
    ];
    slicer.slice(&cloud, &mut slices).unwrap();
    let fp = costmap.footprints().clone();
    let q1 = fp
        .tile_of(geometry.cell_of(P::new(3.0, 0.5)).unwrap())
        .unwrap();
    assert_eq!(q1, 0);
    assert_eq!(
        fp.tile_of(geometry.cell_of(P::new(3.2, 0.8)).unwrap()),
        Some(0)
    );
    let tiles = [TileClassification::certain(VegetationClass::Tree); 4];
    costmap
        .update(&FrameInput {
            slices: &slices,
            tiles: Some(&tiles),
            pose: Pose2::default(),
            time: 0.0,
            unsafe_spots: &[],
        })
        .unwrap();
    let h = costmap.heights();
    // mean(300, 100) = 200 -> 200 / 300 * pi / 2
    assert!((h[0] - 200.0 / 300.0 * FRAC_PI_2).abs() < 1e-6);
    // Q2 sees no obstacle: h = 0.
    assert_eq!(h[1], 0.0);
    // The same via the free function.
    let direct = tile_height(slices.low.data(), costmap.crit().data(), fp.cell_indices(0));
    assert_eq!(direct, h[0]);
}

#[test]
fn c_va_is_c_low_times_clear_over_clear_max() {
    let (geometry, mut slicer, mut costmap, mut slices) = setup();
    // Q1: dense grass of C_crit 200 at (3, 0.5); Q2: a bush of C_crit 100 at (3, -0.5).
    // Behind the robot (no tile sees it): an obstacle at (-3, 0).
    let cloud = [
        [3.0, 0.5, 0.3],
        [3.0, 0.5, 0.6],
        [3.0, -0.5, 0.3],
        [-3.0, 0.0, 0.3],
    ];
    slicer.slice(&cloud, &mut slices).unwrap();
    let w = ClearWeights::default();
    let tiles = [
        TileClassification::new(VegetationClass::DenseGrass, 0.2, 0.7).unwrap(),
        TileClassification::new(VegetationClass::Bush, 0.1, 0.9).unwrap(),
        TileClassification::certain(VegetationClass::SparseGrass),
        TileClassification::certain(VegetationClass::SparseGrass),
    ];
    let va = costmap
        .update(&FrameInput {
            slices: &slices,
            tiles: Some(&tiles),
            pose: Pose2::default(),
            time: 0.0,
            unsafe_spots: &[],
        })
        .unwrap()
        .clone();
    let h_grass = 200.0 / 300.0 * FRAC_PI_2;
    // 0.6 * (1 - 0.7) + 2 h / pi = 0.18 + 0.6667 over clear_max = 5.
    let grass = 100.0 * (0.6 * 0.3 + 2.0 * h_grass / core::f32::consts::PI) / 5.0;
    assert!((va.value_at(P::new(3.0, 0.5)).unwrap() - grass).abs() < 1e-4);
    let h_bush = 100.0 / 300.0 * FRAC_PI_2;
    let bush = 100.0 * (1.0 * 0.9 + 3.0 + h_bush.sin()) / 5.0;
    assert!((va.value_at(P::new(3.0, -0.5)).unwrap() - bush).abs() < 1e-4);
    assert!(grass < w.lethal_threshold() && bush >= w.lethal_threshold());
    // No tile sees the cell behind the robot: it keeps C_low.
    assert_eq!(va.value_at(P::new(-3.0, 0.0)), Some(&100.0));
    // Free cells stay free.
    assert_eq!(va.value_at(P::new(1.0, 1.0)), Some(&0.0));
    let stats = costmap.stats();
    assert_eq!(
        (
            stats.obstacle_cells,
            stats.classified_now,
            stats.unclassified
        ),
        (3, 2, 1)
    );
    // The regions report the tiles' costs for the planner.
    let r = costmap.regions();
    assert_eq!(r.len(), 4);
    assert!((r[0].cost - grass).abs() < 1e-4);
    assert_eq!(r[1].class, VegetationClass::Bush);
    assert_eq!(r[0].cells.len(), costmap.footprints().cell_indices(0).len());
    let _ = geometry;
}

#[test]
fn unsafe_spot_is_lethal_where_the_pose_puts_it() {
    let (geometry, _, mut costmap, slices) = setup();
    // The robot at (10, 5) facing +y; an unsafe spot at (10, 7) in odom is 2 m ahead.
    let pose = Pose2::new(10.0, 5.0, core::f64::consts::FRAC_PI_2);
    let spots = [UnsafeSpot {
        at: Point2::new(10.0, 7.0),
        radius: 0.3,
    }];
    let va = costmap
        .update(&FrameInput {
            slices: &slices,
            tiles: None,
            pose,
            time: 0.0,
            unsafe_spots: &spots,
        })
        .unwrap();
    assert_eq!(va.value_at(P::new(2.0, 0.0)), Some(&f32::INFINITY));
    assert_eq!(va.value_at(P::new(2.0, 0.25)), Some(&f32::INFINITY));
    assert_eq!(va.value_at(P::new(2.0, 0.4)), Some(&0.0));
    assert_eq!(va.value_at(P::new(0.0, 2.0)), Some(&0.0));
    let n = va.data().iter().filter(|v| v.is_infinite()).count();
    // About pi * 0.3^2 / 0.05^2 = 113 cells.
    assert!((100..130).contains(&n), "{n}");
    assert_eq!(costmap.stats().unsafe_cells, n);
    // No classification this frame: no regions either.
    assert!(costmap.regions().is_empty());
    let _ = geometry;
}

#[test]
fn point_cloud2_layouts() {
    let geometry = GridGeometry::centered(100, 100, 0.1).unwrap();
    let mut slicer =
        LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
    let mut slices = Slices::new(geometry);
    // Big-endian, 20-byte points with z first.
    let mut data = Vec::new();
    for [x, y, z] in [[2.0f32, 1.0, 0.3], [f32::NAN, 1.0, 0.3]] {
        for v in [z, 7.0, x, y, 0.0] {
            data.extend_from_slice(&v.to_be_bytes());
        }
    }
    let cloud = PointCloud2View::new(&data, 20, [8, 12, 0], true).unwrap();
    let stats = slicer.slice_cloud2(&cloud, &mut slices).unwrap();
    assert_eq!((stats.points, stats.used, stats.non_finite), (2, 1, 1));
    assert_eq!(slices.low.value_at(P::new(2.0, 1.0)), Some(&100.0));
    assert!(matches!(
        PointCloud2View::new(&data, 20, [8, 17, 0], true),
        Err(CostmapError::CloudLayout { .. })
    ));
    assert!(matches!(
        PointCloud2View::new(&data[..39], 20, [8, 12, 0], true),
        Err(CostmapError::TruncatedCloud { .. })
    ));
    assert!(PointCloud2View::new(&data, 0, [0, 0, 0], true).is_err());
}

#[test]
fn self_filter_and_bands_skip_and_count() {
    let geometry = GridGeometry::centered(100, 100, 0.1).unwrap();
    let mut slicer =
        LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
    let mut slices = Slices::new(geometry);
    let cloud = [
        [0.3, 0.1, 0.4],  // on the body
        [0.0, 0.0, 0.75], // inside the lidar's minimum range
        [2.0, 0.0, 0.01], // ground
        [2.0, 0.0, 5.0],  // canopy above the high band
        [20.0, 0.0, 0.3], // off the grid
        [2.0, 0.0, 0.3],  // used
    ];
    let s = slicer.slice(&cloud, &mut slices).unwrap();
    assert_eq!(
        (s.self_filtered, s.out_of_band, s.out_of_grid, s.used),
        (2, 2, 1, 1)
    );
    assert_eq!(slices.low.data().iter().filter(|v| **v > 0.0).count(), 1);
}

#[test]
fn scans_mark_their_own_band() {
    let geometry = GridGeometry::centered(100, 100, 0.1).unwrap();
    let mut slicer =
        LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
    let mut slices = Slices::new(geometry);
    let ranges = [2.0f32, 2.0, 2.0];
    let scan = |z| LaserScan {
        ranges: &ranges,
        angle_min: -0.1,
        angle_increment: 0.1,
        range_min: 0.1,
        range_max: 10.0,
        origin: [0.0, 0.0, z],
    };
    let empty = LaserScan {
        ranges: &[],
        ..scan(0.6)
    };
    slicer
        .slice_scans(&scan(0.3), &scan(0.6), &empty, &mut slices)
        .unwrap();
    let ahead = P::new(2.0, 0.0);
    assert_eq!(slices.low.value_at(ahead), Some(&100.0));
    assert_eq!(slices.mid.value_at(ahead), Some(&100.0));
    assert_eq!(slices.high.value_at(ahead), Some(&0.0));
    assert_eq!(slices.crit().value_at(ahead), Some(&200.0));
    let bad = LaserScan {
        angle_increment: f32::NAN,
        ..scan(0.3)
    };
    assert!(
        slicer
            .slice_scans(&bad, &empty, &empty, &mut slices)
            .is_err()
    );
}

#[test]
fn mismatched_inputs_are_typed_errors() {
    let (_, mut slicer, mut costmap, slices) = setup();
    let other = Slices::new(GridGeometry::centered(10, 10, 0.05).unwrap());
    let mut other_mut = other.clone();
    assert!(matches!(
        slicer.slice(&[], &mut other_mut),
        Err(CostmapError::GeometryMismatch { .. })
    ));
    let input = |tiles| FrameInput {
        slices: &slices,
        tiles,
        pose: Pose2::default(),
        time: 0.0,
        unsafe_spots: &[],
    };
    let three = [TileClassification::certain(VegetationClass::Bush); 3];
    assert!(matches!(
        costmap.update(&input(Some(&three))),
        Err(CostmapError::TileCount {
            expected: 4,
            got: 3
        })
    ));
    let bad_pose = FrameInput {
        pose: Pose2::new(f64::NAN, 0.0, 0.0),
        ..input(None)
    };
    assert!(costmap.update(&bad_pose).is_err());
    let wrong = FrameInput {
        slices: &other,
        ..input(None)
    };
    assert!(costmap.update(&wrong).is_err());
}
