//! Class memory: a robot walking through dense grass keeps the grass around it pliable,
//! although the camera sees only the wedge ahead.

use nalgebra::Point2 as P;
use vern_core::*;
use vern_costmap::*;

/// A tiny deterministic generator for the test's grass returns.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Grass returns of a dense patch (a disc at `centre` of `radius`, 1 m tall) seen from a robot at
/// `pose`: random points inside the patch within 4 m, in the robot frame.
fn grass_cloud(pose: Pose2<Odom>, centre: (f64, f64), radius: f64, rng: &mut Lcg) -> Vec<[f32; 3]> {
    let to_c = pose.frame_to_costmap();
    let mut cloud = Vec::new();
    for _ in 0..6000 {
        let (r, a) = (4.0 * rng.next().sqrt(), rng.next() * core::f64::consts::TAU);
        let (x, y) = (pose.x + r * a.cos(), pose.y + r * a.sin());
        if (x - centre.0).hypot(y - centre.1) > radius {
            continue;
        }
        let p = to_c.apply(Point2::new(x, y));
        cloud.push([p.x as f32, p.y as f32, (0.06 + 0.9 * rng.next()) as f32]);
    }
    cloud
}

fn run(memory_fade_s: Option<f64>) -> Vec<(usize, usize)> {
    let geometry = GridGeometry::centered(200, 200, 0.05).unwrap();
    let mut slicer =
        LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
    let footprints =
        TileFootprints::compute(&Camera::default(), TileGrid::QUADRANTS, &geometry).unwrap();
    let config = VegetationConfig {
        memory_fade_s,
        ..VegetationConfig::default()
    };
    let mut costmap = VegetationCostmap::new(config, footprints).unwrap();
    let lethal = costmap.lethal_threshold();
    let mut slices = Slices::new(geometry);
    let mut rng = Lcg(7);
    let tiles = [TileClassification::new(VegetationClass::DenseGrass, 0.2, 0.8).unwrap(); 4];
    let (centre, radius) = ((8.0, 0.0), 5.0);
    let mut per_frame = Vec::new();
    // Walk from x = 0 to x = 12 along a slightly curving line at 0.1 m a frame, 10 frames a second.
    for k in 0..120 {
        let x = k as f64 * 0.1;
        let pose = Pose2::new(x, 0.3 * (x / 3.0).sin(), 0.1 * (x / 3.0).cos());
        let cloud = grass_cloud(pose, centre, radius, &mut rng);
        slicer.slice(&cloud, &mut slices).unwrap();
        let va = costmap
            .update(&FrameInput {
                slices: &slices,
                tiles: Some(&tiles),
                pose,
                time: k as f64 * 0.1,
                unsafe_spots: &[],
            })
            .unwrap();
        let inside = (pose.x - centre.0).hypot(pose.y - centre.1) < radius - 1.5;
        if !inside {
            continue;
        }
        // Beside and behind the robot: outside the camera's wedge, within 1.5 m.
        let (mut obstacles, mut lethal_cells) = (0, 0);
        for (i, &v) in va.data().iter().enumerate() {
            let c = geometry.cell_center(geometry.cell(i).unwrap()).unwrap();
            let near = c.coords.norm() < 1.5 && c.x < 0.6;
            if near && slices.low.data()[i] > 0.0 {
                obstacles += 1;
                if v >= lethal {
                    lethal_cells += 1;
                }
            }
        }
        assert!(
            obstacles > 50,
            "the grass around the robot is seen by the lidar"
        );
        per_frame.push((obstacles, lethal_cells));
    }
    assert!(per_frame.len() > 20);
    per_frame
}

#[test]
fn dense_grass_around_the_robot_stays_pliable_while_inside() {
    for (obstacles, lethal) in run(Some(20.0)) {
        // Every cell there was seen by the camera on the way in (measured: none stays lethal);
        // allow a sliver of 2% at the edges of what was seen.
        assert!(
            lethal * 50 <= obstacles,
            "{lethal} of {obstacles} cells lethal"
        );
    }
}

#[test]
fn without_memory_the_same_grass_is_lethal() {
    // The control: without memory, grass outside the camera's view keeps C_low, an obstacle,
    // and the robot would freeze.
    for (obstacles, lethal) in run(None) {
        assert!(
            lethal * 2 > obstacles,
            "{lethal} of {obstacles} cells lethal"
        );
    }
}

#[test]
fn memory_fades() {
    grass_seen_once_is_remembered_then_fades(Some(2.0), 1.5, 2.5);
}

/// With the default fade (60 s) grass seen once stays pliable through what an entrapment in
/// dense grass costs (its return and a retry, 20-40 s in the simulator's trials; with 20 s the
/// grass behind a returned robot turned lethal and boxed it in).
#[test]
fn the_default_memory_outlasts_an_entrapment_and_its_return() {
    assert_eq!(VegetationConfig::default().memory_fade_s, Some(60.0));
    grass_seen_once_is_remembered_then_fades(None, 45.0, 61.0);
}

/// Grass 2 m ahead, classified at time 0 only: remembered at `kept`, faded at `gone`.
/// `fade`: the configuration's, or `None` for the default.
fn grass_seen_once_is_remembered_then_fades(fade: Option<f64>, kept: f64, gone: f64) {
    let geometry = GridGeometry::centered(100, 100, 0.05).unwrap();
    let mut slicer =
        LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
    let fp = TileFootprints::compute(&Camera::default(), TileGrid::QUADRANTS, &geometry).unwrap();
    let config = VegetationConfig {
        memory_fade_s: fade.or(VegetationConfig::default().memory_fade_s),
        ..VegetationConfig::default()
    };
    let mut costmap = VegetationCostmap::new(config, fp).unwrap();
    let mut slices = Slices::new(geometry);
    let tiles = [TileClassification::certain(VegetationClass::SparseGrass); 4];
    // Frame 0: grass 2 m ahead is seen and classified.
    slicer.slice(&[[2.0, 0.0, 0.3]], &mut slices).unwrap();
    let frame = |time, tiles| FrameInput {
        slices: &slices,
        tiles,
        pose: Pose2::default(),
        time,
        unsafe_spots: &[],
    };
    let v0 = *costmap
        .update(&frame(0.0, Some(&tiles)))
        .unwrap()
        .value_at(P::new(2.0, 0.0))
        .unwrap();
    assert!(v0 < 10.0);
    // Later frames without classification: remembered, then faded.
    let v1 = *costmap
        .update(&frame(kept, None))
        .unwrap()
        .value_at(P::new(2.0, 0.0))
        .unwrap();
    // Confidence and height are remembered to 1/65535 of their range.
    assert!((v1 - v0).abs() < 1e-3, "{v1} vs {v0}");
    assert_eq!(costmap.stats().from_memory, 1);
    let v2 = *costmap
        .update(&frame(gone, None))
        .unwrap()
        .value_at(P::new(2.0, 0.0))
        .unwrap();
    assert_eq!(v2, 100.0);
}

/// A trunk whose foot lies in a bottom tile and whose body fills the top one: the bottom tile
/// calls it grass, the top one tree. With a body height the costlier verdict wins, this frame
/// and, through the memory, the frames without a classification after it.
#[test]
fn a_trunk_judged_by_the_tile_that_shows_its_body_stays_lethal() {
    let geometry = GridGeometry::centered(200, 200, 0.05).unwrap();
    let mut slicer =
        LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
    let mut slices = Slices::new(geometry);
    // A trunk face 2.2 m ahead, a little to the left, returning from 0.1 to 0.7 m: its foot
    // shows in a bottom tile, the point 0.3 m up its body in the top tile above.
    let cloud: Vec<[f32; 3]> = (0..12).map(|k| [2.2, 0.1, 0.1 + 0.05 * k as f32]).collect();
    slicer.slice(&cloud, &mut slices).unwrap();
    let grass = TileClassification::new(VegetationClass::SparseGrass, 0.1, 0.9).unwrap();
    let tree = TileClassification::new(VegetationClass::Tree, 0.1, 0.9).unwrap();
    // Q1 (top left) sees the trunk's body, Q3 (bottom left) its foot.
    let tiles = [tree, grass, grass, grass];
    let cost_at_trunk = |body: f64| {
        let fp = TileFootprints::compute_with_body(
            &Camera::default(),
            TileGrid::QUADRANTS,
            &geometry,
            body,
        )
        .unwrap();
        let mut costmap = VegetationCostmap::new(VegetationConfig::default(), fp).unwrap();
        let lethal = costmap.lethal_threshold();
        let mut costs = Vec::new();
        for (k, tiles) in [Some(&tiles[..]), None, None].into_iter().enumerate() {
            let va = costmap
                .update(&FrameInput {
                    slices: &slices,
                    tiles,
                    pose: Pose2::default(),
                    time: 0.1 * k as f64,
                    unsafe_spots: &[],
                })
                .unwrap();
            costs.push(*va.value_at(P::new(2.2, 0.1)).unwrap());
        }
        (costs, lethal)
    };
    let (ground_only, lethal) = cost_at_trunk(0.0);
    assert!(
        ground_only.iter().all(|&c| c > 0.0 && c < lethal),
        "judged by its foot's tile alone the trunk is grass: {ground_only:?}"
    );
    let (with_body, lethal) = cost_at_trunk(0.3);
    assert!(
        with_body.iter().all(|&c| c >= lethal),
        "judged by its body's tile too, the trunk is lethal: {with_body:?} (lethal {lethal})"
    );
}

/// Time from a clock that has run for 1e9 s: an entry recorded now is found now, with its
/// time to the millisecond, and fades after `fade_s` as one recorded at 0 s does.
#[test]
fn a_clock_of_1e9_s_works_as_one_of_0_s() {
    let mut m = vern_costmap::ClassMemory::new(0.05, 256, 2.0).unwrap();
    let p = vern_core::Point2::new(1.0, 1.0);
    let q = vern_core::Point2::new(2.0, 1.0);
    m.record(p, vern_core::VegetationClass::DenseGrass, 0.9, 0.5, 0.0);
    for t0 in [1e9 + 0.3, 1e9 + 40.7, 3.7e9] {
        m.record(q, vern_core::VegetationClass::Tree, 0.8, 0.5, t0);
        let r = m.lookup(q, t0).expect("recorded now, found now");
        assert!((r.seen_at - t0).abs() < 1e-3, "{} vs {t0}", r.seen_at);
        assert!(m.lookup(q, t0 + 1.9).is_some());
        assert!(m.lookup(q, t0 + 2.1).is_none());
        // The entry of 0 s faded long ago.
        assert!(m.lookup(p, t0).is_none());
    }
}

/// New intrinsics (a driver's `camera_info` replaced the configured ones) replace the tile
/// footprints and nothing else: grass classified before is still remembered after.
#[test]
fn new_footprints_keep_the_class_memory() {
    let geometry = GridGeometry::centered(100, 100, 0.05).unwrap();
    let mut slicer =
        LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
    let camera = Camera::default();
    let fp = TileFootprints::compute(&camera, TileGrid::QUADRANTS, &geometry).unwrap();
    let mut costmap = VegetationCostmap::new(VegetationConfig::default(), fp).unwrap();
    let mut slices = Slices::new(geometry);
    let tiles = [TileClassification::certain(VegetationClass::SparseGrass); 4];
    slicer.slice(&[[2.0, 0.0, 0.3]], &mut slices).unwrap();
    let frame = |time, tiles| FrameInput {
        slices: &slices,
        tiles,
        pose: Pose2::default(),
        time,
        unsafe_spots: &[],
    };
    let at = |va: &Grid<f32>| *va.value_at(P::new(2.0, 0.0)).unwrap();
    let v0 = at(costmap.update(&frame(0.0, Some(&tiles))).unwrap());
    assert!(v0 < 10.0);
    // A longer focal length: every footprint lies farther out.
    let k = *camera.intrinsics();
    let zoomed = PinholeIntrinsics {
        fx: k.fx * 1.2,
        fy: k.fy * 1.2,
        ..k
    };
    let camera2 = Camera::new(zoomed, *camera.pose(), camera.max_range()).unwrap();
    let fp2 = TileFootprints::compute(&camera2, TileGrid::QUADRANTS, &geometry).unwrap();
    let before: Vec<usize> = (0..4)
        .map(|t| costmap.footprints().cells(t).count())
        .collect();
    costmap.set_footprints(fp2).unwrap();
    let after: Vec<usize> = (0..4)
        .map(|t| costmap.footprints().cells(t).count())
        .collect();
    assert_ne!(before, after);
    let v1 = at(costmap.update(&frame(1.0, None)).unwrap());
    assert!((v1 - v0).abs() < 1e-3, "{v1} vs {v0}");
    // Footprints of another grid or tile count would resize the layers: refused.
    let other = GridGeometry::centered(80, 80, 0.05).unwrap();
    let fp3 = TileFootprints::compute(&camera2, TileGrid::QUADRANTS, &other).unwrap();
    assert!(matches!(
        costmap.set_footprints(fp3),
        Err(CostmapError::GeometryMismatch { .. })
    ));
    let fp4 = TileFootprints::compute(&camera2, TileGrid::new(3, 3).unwrap(), &geometry).unwrap();
    assert!(costmap.set_footprints(fp4).is_err());
}
