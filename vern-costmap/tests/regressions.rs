//! Regressions for faults seen in a public Nav2-style costmap crate, so they never appear here.

use std::collections::HashSet;

use nalgebra::Point2 as P;
use vern_core::*;
use vern_costmap::*;

fn slicer(geometry: GridGeometry) -> (LidarSlicer, Slices) {
    // No self filter: a body of no size, a lidar of no minimum range.
    let cfg = SliceConfig {
        lidar: LidarMount {
            sensor: [0.0; 3],
            min_range: 0.0,
        },
        ..SliceConfig::default()
    };
    let body = Body {
        margin: 0.0,
        ..Body::circle(0.0)
    };
    (
        LidarSlicer::new(cfg, geometry, &body).unwrap(),
        Slices::new(geometry),
    )
}

/// There, NaN passed every bounds check and cast to 0, marking cell (0, 100) or (100, 0).
#[test]
fn nan_in_x_or_y_alone_marks_no_cell() {
    let geometry = GridGeometry::new(200, 200, 0.05, nalgebra::Point2::new(0.0, 0.0)).unwrap();
    let (mut s, mut slices) = slicer(geometry);
    let cloud = [
        [f32::NAN, 5.0, 0.3],
        [5.0, f32::NAN, 0.3],
        [f32::NAN, 0.0, 0.3],
        [0.0, f32::NAN, 0.3],
    ];
    let stats = s.slice(&cloud, &mut slices).unwrap();
    assert_eq!(stats.non_finite, 4);
    assert_eq!(stats.used, 0);
    for layer in [&slices.low, &slices.mid, &slices.high] {
        assert!(layer.data().iter().all(|v| *v == 0.0));
    }
    // The grid itself maps NaN nowhere.
    assert_eq!(geometry.cell_of(P::new(f64::NAN, 5.0)), None);
    assert_eq!(geometry.cell_of(P::new(5.0, f64::NAN)), None);
}

/// There, an `inf` range ("no return") hung the ray tracer or marked a cell at the map edge.
#[test]
fn inf_or_nan_scan_range_neither_hangs_nor_marks() {
    let geometry = GridGeometry::centered(200, 200, 0.05).unwrap();
    let (mut s, mut slices) = slicer(geometry);
    let ranges = [f32::INFINITY, f32::NAN, f32::NEG_INFINITY, 1e30, -1.0];
    let scan = LaserScan {
        ranges: &ranges,
        angle_min: 0.0,
        angle_increment: 0.01,
        range_min: 0.1,
        range_max: 30.0,
        origin: [0.0, 0.0, 0.3],
    };
    let stats = s.slice_scans(&scan, &scan, &scan, &mut slices).unwrap();
    assert_eq!(stats.points, 15);
    assert_eq!(stats.non_finite, 15);
    assert_eq!(stats.used, 0);
    assert!(slices.crit().data().iter().all(|v| *v == 0.0));
    // With an unlimited range_max, 1e30 is valid but lands off the grid: still no mark.
    let open = LaserScan {
        range_max: f32::INFINITY,
        ..scan
    };
    let stats = s.slice_scans(&open, &open, &open, &mut slices).unwrap();
    assert_eq!(stats.out_of_grid, 3);
    assert!(slices.crit().data().iter().all(|v| *v == 0.0));
}

/// There, a one-pass mark-and-clear over a 16-ring cloud let later rings clear what earlier
/// rings at the same azimuth had marked, losing 97% of the obstacles.
#[test]
fn rings_sharing_azimuths_keep_every_rings_obstacles() {
    let geometry = GridGeometry::centered(200, 200, 0.05).unwrap();
    let (mut s, mut slices) = slicer(geometry);
    let mut cloud = Vec::new();
    for a in 0..1800 {
        let az = a as f32 * core::f32::consts::TAU / 1800.0;
        for ring in 0..16 {
            // Each ring sees an obstacle at its own range along the shared azimuth.
            let r = 1.0 + 0.25 * ring as f32;
            cloud.push([r * az.cos(), r * az.sin(), 0.3]);
        }
    }
    let expected: HashSet<usize> = cloud
        .iter()
        .filter_map(|p| geometry.index_of(P::new(p[0] as f64, p[1] as f64)))
        .collect();
    let stats = s.slice(&cloud, &mut slices).unwrap();
    assert_eq!(stats.used, cloud.len());
    let marked: HashSet<usize> = slices
        .low
        .data()
        .iter()
        .enumerate()
        .filter(|(_, v)| **v > 0.0)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(marked, expected);
    // Every ring's circle is there: the cell straight ahead at each ring's range.
    for ring in 0..16 {
        let r = 1.0 + 0.25 * ring as f64;
        assert_eq!(
            slices.low.value_at(P::new(r + 1e-3, 1e-3)),
            Some(&100.0),
            "ring {ring}"
        );
    }
}
