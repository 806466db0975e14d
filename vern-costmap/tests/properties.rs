//! Invariants of the cost map as proptest properties.

use core::f32::consts::FRAC_PI_2;

use nalgebra::Point2 as P;
use proptest::prelude::*;
use vern_core::*;
use vern_costmap::*;

/// Valid clear() weights: 0 < w_s < w_d, w_npv > 0, b_npv > w_d + 1.
fn weights() -> impl Strategy<Value = ClearWeights> {
    (1e-3f32..5.0, 1e-3f32..5.0, 1e-3f32..10.0, 1e-3f32..10.0).prop_map(|(w_s, dw, w_npv, db)| {
        let w_d = w_s + dw;
        ClearWeights::new(w_s, w_d, w_npv, w_d + 1.0 + db).unwrap()
    })
}

fn pv() -> impl Strategy<Value = VegetationClass> {
    prop_oneof![
        Just(VegetationClass::SparseGrass),
        Just(VegetationClass::DenseGrass)
    ]
}

fn npv() -> impl Strategy<Value = VegetationClass> {
    prop_oneof![Just(VegetationClass::Bush), Just(VegetationClass::Tree)]
}

fn class() -> impl Strategy<Value = VegetationClass> {
    (0usize..4).prop_map(|i| VegetationClass::from_index(i).unwrap())
}

fn small_setup(config: VegetationConfig) -> (GridGeometry, LidarSlicer, VegetationCostmap) {
    let geometry = GridGeometry::centered(80, 80, 0.1).unwrap();
    let slicer =
        LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
    let fp = TileFootprints::compute(&Camera::default(), TileGrid::QUADRANTS, &geometry).unwrap();
    (
        geometry,
        slicer,
        VegetationCostmap::new(config, fp).unwrap(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Proposition 1: every pliable clear() value lies below every non-pliable one.
    #[test]
    fn pliable_clear_below_non_pliable(
        w in weights(), a in pv(), b in npv(),
        ka in 0f32..=1.0, kb in 0f32..=1.0, ha in 0f32..=FRAC_PI_2, hb in 0f32..=FRAC_PI_2,
    ) {
        prop_assert!(w.clear(a, ka, ha) < w.clear(b, kb, hb));
        prop_assert!(w.clear(b, kb, hb) <= w.max() + 1e-5);
        prop_assert!(w.clear(a, ka, ha) >= 0.0);
    }

    /// On equal C_low, a pliable cell of C_VA costs less than a non-pliable one, whatever the
    /// obstacles' heights and the confidences.
    #[test]
    fn pliable_cell_below_non_pliable_cell(
        w in weights(), a in pv(), b in npv(), ka in 0f32..=1.0, kb in 0f32..=1.0,
        heights in prop::collection::vec((0u8..3, 0u8..3), 1..40),
    ) {
        let config = VegetationConfig { weights: w, memory_fade_s: None, ..VegetationConfig::default() };
        let (_, mut slicer, mut costmap) = small_setup(config);
        // Obstacles of random heights in Q1 (left, 3.0-3.9 m ahead) and Q2 (right).
        let z = [0.3f32, 0.6, 2.0];
        let mut cloud = Vec::new();
        for (k, (hl, hr)) in heights.iter().enumerate() {
            let x = 3.0 + (k % 10) as f32 * 0.1;
            for &zb in &z[..=*hl as usize] { cloud.push([x, 0.4 + (k / 10) as f32 * 0.1, zb]); }
            for &zb in &z[..=*hr as usize] { cloud.push([x, -0.4 - (k / 10) as f32 * 0.1, zb]); }
        }
        let mut slices = Slices::new(*slicer.geometry());
        slicer.slice(&cloud, &mut slices).unwrap();
        let tiles = [
            TileClassification::new(a, 0.5, ka).unwrap(),
            TileClassification::new(b, 0.5, kb).unwrap(),
            TileClassification::certain(b),
            TileClassification::certain(b),
        ];
        let va = costmap.update(&FrameInput { slices: &slices, tiles: Some(&tiles), pose: Pose2::default(), time: 0.0, unsafe_spots: &[] }).unwrap().clone();
        let fp = costmap.footprints();
        let cost = |t: usize| fp.cell_indices(t).iter().map(|&i| va.data()[i as usize]).filter(|v| *v > 0.0).collect::<Vec<_>>();
        let (left, right) = (cost(0), cost(1));
        prop_assert!(!left.is_empty() && !right.is_empty());
        let max_pv = left.iter().cloned().fold(f32::MIN, f32::max);
        let min_npv = right.iter().cloned().fold(f32::MAX, f32::min);
        prop_assert!(max_pv < min_npv, "{max_pv} >= {min_npv}");
        prop_assert!(max_pv < w.lethal_threshold() && min_npv >= w.lethal_threshold());
    }

    /// Every weight set that breaks a constraint is rejected, every other one accepted.
    #[test]
    fn weights_accepted_exactly_when_valid(
        w_s in prop_oneof![-2f32..5.0, Just(f32::NAN), Just(0.0)],
        w_d in prop_oneof![-2f32..5.0, Just(f32::INFINITY)],
        w_npv in prop_oneof![-2f32..5.0, Just(0.0)],
        b_npv in prop_oneof![-2f32..8.0, Just(f32::NEG_INFINITY)],
    ) {
        let valid = [w_s, w_d, w_npv, b_npv].iter().all(|v| v.is_finite())
            && 0.0 < w_s && w_s < w_d && w_npv > 0.0 && b_npv > w_d + 1.0;
        prop_assert_eq!(ClearWeights::new(w_s, w_d, w_npv, b_npv).is_ok(), valid);
    }

    /// C_VA never exceeds C_low outside unsafe cells, and is never NaN.
    #[test]
    fn c_va_at_most_c_low(
        points in prop::collection::vec((-4f32..4.0, -4f32..4.0, 0f32..3.0), 0..300),
        classes in prop::collection::vec((class(), 0f32..=1.0), 4),
        with_tiles in any::<bool>(),
        spots in prop::collection::vec((-6f64..6.0, -6f64..6.0, 0f64..1.0), 0..4),
        pose in (-50f64..50.0, -50f64..50.0, -7f64..7.0),
    ) {
        let (_, mut slicer, mut costmap) = small_setup(VegetationConfig::default());
        let cloud: Vec<[f32; 3]> = points.iter().map(|&(x, y, z)| [x, y, z]).collect();
        let mut slices = Slices::new(*slicer.geometry());
        slicer.slice(&cloud, &mut slices).unwrap();
        let tiles: Vec<_> = classes.iter().map(|&(c, k)| TileClassification::new(c, 0.5, k).unwrap()).collect();
        let spots: Vec<_> = spots.iter().map(|&(x, y, r)| UnsafeSpot { at: Point2::new(pose.0 + x, pose.1 + y), radius: r }).collect();
        let input = FrameInput {
            slices: &slices,
            tiles: with_tiles.then_some(tiles.as_slice()),
            pose: Pose2::new(pose.0, pose.1, pose.2),
            time: 1.0,
            unsafe_spots: &spots,
        };
        let va = costmap.update(&input).unwrap();
        for (v, l) in va.data().iter().zip(slices.low.data()) {
            prop_assert!(!v.is_nan());
            prop_assert!(*v == f32::INFINITY || (*v >= 0.0 && v <= l), "{v} vs {l}");
        }
    }

    /// Ground -> pixel -> ground returns the point within 1e-6 m, for any camera above the
    /// ground and any ground point it sees.
    #[test]
    fn homography_round_trip(
        z in 0.2f64..3.0, pitch in 0.05f64..1.4, yaw in -3.2f64..3.2,
        cam_x in -1f64..1.0, cam_y in -1f64..1.0,
        u in 0f64..640.0, v in 0f64..480.0,
    ) {
        let cam = Camera::looking(PinholeIntrinsics::default(), [cam_x, cam_y, z], yaw, pitch, 50.0).unwrap();
        let h = cam.homography();
        if let Some(g) = h.map(u, v)
            && (g.x - cam_x).hypot(g.y - cam_y) < 50.0 {
                let (u2, v2) = h.ground_to_pixel(g).unwrap();
                let back = h.map(u2, v2).unwrap();
                prop_assert!((back - g).norm() < 1e-6, "{g:?} -> ({u2}, {v2}) -> {back:?}");
                // And the pixel comes back too.
                prop_assert!((u2 - u).abs() < 1e-6 && (v2 - v).abs() < 1e-6);
            }
    }

    /// Slicing never panics and never marks a cell for a non-finite point.
    #[test]
    fn slicing_never_panics(points in prop::collection::vec(any::<[f32; 3]>(), 0..200)) {
        let geometry = GridGeometry::centered(50, 50, 0.1).unwrap();
        let mut slicer = LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
        let mut slices = Slices::new(geometry);
        let s = slicer.slice(&points, &mut slices).unwrap();
        prop_assert_eq!(s.points, points.len());
        prop_assert_eq!(s.non_finite + s.self_filtered + s.out_of_band + s.out_of_grid + s.used, s.points);
        let finite_in = points.iter().filter(|p| p.iter().all(|v| v.is_finite())).count();
        prop_assert_eq!(s.points - s.non_finite, finite_in);
        let marked = slices.low.data().iter().chain(slices.mid.data()).chain(slices.high.data()).filter(|v| **v > 0.0).count();
        prop_assert!(marked <= s.used);
    }

    /// Scans with arbitrary ranges and angles never panic or hang.
    #[test]
    fn scans_never_panic(
        ranges in prop::collection::vec(any::<f32>(), 0..100),
        angle_min in any::<f32>(), inc in any::<f32>(),
    ) {
        let geometry = GridGeometry::centered(50, 50, 0.1).unwrap();
        let mut slicer = LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
        let mut slices = Slices::new(geometry);
        let scan = LaserScan { ranges: &ranges, angle_min, angle_increment: inc, range_min: 0.0, range_max: f32::INFINITY, origin: [0.0, 0.0, 0.3] };
        let _ = slicer.slice_scans(&scan, &scan, &scan, &mut slices);
    }

    /// C_VA never panics on arbitrary poses, times, classifications and unsafe spots.
    #[test]
    fn c_va_never_panics(
        pose in any::<(f64, f64, f64)>(), time in any::<f64>(),
        spots in prop::collection::vec(any::<(f64, f64, f64)>(), 0..4),
        kappas in prop::collection::vec(0f32..=1.0, 4),
        points in prop::collection::vec(any::<[f32; 3]>(), 0..100),
    ) {
        let (_, mut slicer, mut costmap) = small_setup(VegetationConfig::default());
        let mut slices = Slices::new(*slicer.geometry());
        slicer.slice(&points, &mut slices).unwrap();
        let tiles: Vec<_> = kappas.iter().map(|&k| TileClassification::new(VegetationClass::DenseGrass, 0.0, k).unwrap()).collect();
        let spots: Vec<_> = spots.iter().map(|&(x, y, r)| UnsafeSpot { at: Point2::new(x, y), radius: r }).collect();
        let _ = costmap.update(&FrameInput { slices: &slices, tiles: Some(&tiles), pose: Pose2::new(pose.0, pose.1, pose.2), time, unsafe_spots: &spots });
        let _ = costmap.costmap().value_at(P::new(pose.0, pose.1));
    }
}

/// The continuous surfaces of one ring by their definition: a return counts (in the band, in
/// range) and belongs to a chain of at least `min_points` counting neighbours, round the ring,
/// each within `max_step` of range of the next.
fn continuous_by_definition(row: &[[f32; 3]], c: &ContinuousConfig) -> Vec<usize> {
    let n = row.len();
    let range = |i: usize| {
        let [x, y, z] = row[i];
        let r = x.hypot(y);
        (c.band.contains(z) && r <= c.max_range).then_some(r)
    };
    let joins = |a: usize, b: usize| match (range(a), range(b)) {
        (Some(a), Some(b)) => (a - b).abs() <= c.max_step,
        _ => false,
    };
    (0..n)
        .filter(|&i| {
            if range(i).is_none() {
                return false;
            }
            let mut len = 1;
            let (mut l, mut r) = (i, i);
            while len < n && joins((l + n - 1) % n, l) {
                l = (l + n - 1) % n;
                len += 1;
            }
            while len < n && joins(r, (r + 1) % n) {
                r = (r + 1) % n;
                len += 1;
            }
            // A run all round is as wide as the ring; otherwise its ends must lie `min_width`
            // apart.
            let (a, b) = (row[l], row[r]);
            let wide = len == n || (a[0] - b[0]).hypot(a[1] - b[1]) >= c.min_width;
            len >= c.min_points && wide
        })
        .collect()
}

proptest! {
    /// `ContinuousSurfaces` finds exactly the returns its definition names, on rings of
    /// ranges drawn around a few levels (so runs form and break) with gaps and heights out of
    /// the band.
    #[test]
    fn continuous_surfaces_match_their_definition(
        rings in 1usize..4,
        cells in prop::collection::vec((0u8..4, -0.03f32..0.03, 0u8..8), 8..80),
        min_points in 2usize..8,
    ) {
        let config = ContinuousConfig { min_points, ..ContinuousConfig::default() };
        let n = cells.len() / rings;
        let cloud: Vec<[f32; 3]> = cells[..n * rings]
            .iter()
            .enumerate()
            .map(|(k, &(level, jitter, kind))| {
                let a = (k % n) as f32 * core::f32::consts::TAU / n as f32;
                let r = 1.0 + 0.5 * level as f32 + jitter;
                let z = match kind {
                    0 => f32::NAN,
                    1 => 0.01,
                    2 => 2.0,
                    _ => 0.3,
                };
                [r * a.cos(), r * a.sin(), z]
            })
            .collect();
        let mut found = Vec::new();
        let mut detector = ContinuousSurfaces::new(config).unwrap();
        detector.detect(&cloud, rings, &mut found).unwrap();
        let mut expected = Vec::new();
        for row in cloud.chunks_exact(n) {
            for i in continuous_by_definition(row, &config) {
                expected.push([row[i][0], row[i][1]]);
            }
        }
        let key = |p: &[f32; 2]| (p[0].to_bits(), p[1].to_bits());
        let mut got: Vec<_> = found.iter().map(key).collect();
        let mut want: Vec<_> = expected.iter().map(key).collect();
        got.sort_unstable();
        want.sort_unstable();
        prop_assert_eq!(got, want);
    }
}
