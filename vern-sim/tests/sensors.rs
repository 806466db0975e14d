//! The lidar and the camera against hand-made worlds.

use vern_core::{Pose2, TileGrid, VegetationClass};
use vern_sim::{
    Bush, Camera, CameraConfig, Grass, GrassDensity, Lidar, LidarConfig, Light, Object, Scenario,
    Shape, SimRng, Surface, Tree, World,
};

fn tree_world() -> World {
    let mut w = World::empty("tree", [12.0, 0.0]);
    w.objects.push(Object::Tree(Tree {
        at: [6.0, 0.0],
        trunk_radius: 0.3,
        canopy_radius: 2.0,
        height: 7.0,
        canopy_base: 3.5,
    }));
    w
}

fn exact_lidar() -> LidarConfig {
    LidarConfig {
        range_noise: 0.0,
        ..LidarConfig::default()
    }
}

#[test]
fn a_ray_into_a_trunk_returns_its_distance() {
    let world = tree_world();
    let mut lidar = Lidar::new(exact_lidar()).unwrap();
    let scan = lidar.scan(&world, world.start, &mut SimRng::new(1));
    assert_eq!(scan.points.len(), 16 * 1800);
    // Every ring of the column straight ahead that reaches the trunk before the ground.
    for ring in 0..16 {
        let i = ring * 1800;
        let e = lidar.config().elevation(ring);
        let p = scan.points[i];
        let z = lidar.config().mount[2];
        let ground = z / (-e).tan();
        if e < 0.0 && ground < 5.7 {
            assert_eq!(scan.surfaces[i], Surface::Ground, "ring {ring}");
            assert!(p[2].abs() < 1e-4, "ring {ring}: {p:?}");
        } else if z + 5.7 * e.tan() < 3.5 {
            assert_eq!(scan.surfaces[i], Surface::Tree, "ring {ring}");
            assert!(
                (p[0] - 5.7).abs() < 1e-4 && p[1].abs() < 1e-4,
                "ring {ring}: {p:?}"
            );
        }
    }
    // Sideways, nothing but the ground or the sky.
    let side = scan.surfaces[15 * 1800 + 450];
    assert_eq!(side, Surface::Sky);
    assert!(scan.points[15 * 1800 + 450][0].is_nan());
}

#[test]
fn the_lidar_moves_with_the_robot() {
    // The same trunk seen from a robot at (2, 2) facing -y: it lies 4 m ahead-left.
    let world = tree_world();
    let mut lidar = Lidar::new(exact_lidar()).unwrap();
    let pose = Pose2::new(6.0, 4.0, -core::f64::consts::FRAC_PI_2);
    let scan = lidar.scan(&world, pose, &mut SimRng::new(1));
    let i = 7 * 1800; // -1 degree, straight ahead
    assert_eq!(scan.surfaces[i], Surface::Tree);
    assert!(
        (scan.points[i][0] - 3.7).abs() < 1e-3,
        "{:?}",
        scan.points[i]
    );
}

fn patch_world(density: GrassDensity) -> World {
    let mut w = World::empty("patch", [12.0, 0.0]);
    w.objects.push(Object::Grass(Grass {
        density,
        height: 1.0,
        shape: Shape::Circle {
            at: [4.0, 0.0],
            radius: 2.0,
        },
    }));
    w
}

#[test]
fn dense_grass_stops_rays_sooner_and_more_often_than_sparse() {
    let mut lidar = Lidar::new(LidarConfig::default()).unwrap();
    // The blade returns' count and their mean range from the sensor.
    let mut blades = |d| {
        let w = patch_world(d);
        let scan = lidar.scan(&w, w.start, &mut SimRng::new(5));
        let s = match d {
            GrassDensity::Dense => Surface::DenseGrass,
            GrassDensity::Sparse => Surface::SparseGrass,
        };
        let mut ranges = Vec::new();
        for (p, su) in scan.points.iter().zip(&scan.surfaces) {
            // Returns from the blades, above the ground, all inside the patch and under its
            // top.
            if *su == s && p[2] > 0.05 {
                let r = (p[0] as f64 - 4.0).hypot(p[1] as f64);
                assert!(r <= 2.05 && p[2] <= 1.05, "{p:?}");
                ranges.push((p[0] as f64).hypot(p[1] as f64));
            }
        }
        let n = ranges.len();
        (n, ranges.iter().sum::<f64>() / n.max(1) as f64)
    };
    let ((dense, dense_range), (sparse, sparse_range)) =
        (blades(GrassDensity::Dense), blades(GrassDensity::Sparse));
    assert!(sparse > 50, "sparse grass returns too: {sparse}");
    // The patch is 4 m across: sparse grass (0.8 m free path) lets some rays through it,
    // dense grass (0.25 m) stops nearly all of them, and within its first metre.
    assert!(dense > sparse, "dense {dense} vs sparse {sparse}");
    assert!(
        dense_range + 0.3 < sparse_range,
        "mean range: dense {dense_range} m, sparse {sparse_range} m"
    );
}

#[test]
fn same_seed_same_cloud_and_image() {
    let mut world = Scenario::DenseGrassTreesBushes.generate(11);
    // In still air another seed changes only the noise, not what each pixel sees.
    world.sway = 0.0;
    let pose = Pose2::new(2.0, 0.3, 0.1);
    let mut lidar = Lidar::new(LidarConfig::default()).unwrap();
    let a = lidar.scan(&world, pose, &mut SimRng::new(9));
    let b = lidar.scan(&world, pose, &mut SimRng::new(9));
    let c = lidar.scan(&world, pose, &mut SimRng::new(10));
    // NaN != NaN, so compare bits.
    let bits = |s: &vern_sim::LidarScan| {
        s.points
            .iter()
            .flat_map(|p| p.map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(bits(&a), bits(&c));
    let mut cam = Camera::new(CameraConfig::default().resized(96, 72)).unwrap();
    let light = Light::random(&mut SimRng::new(3));
    let i1 = cam.render(&world, pose, &light, &mut SimRng::new(4));
    let i2 = cam.render(&world, pose, &light, &mut SimRng::new(4));
    let i3 = cam.render(&world, pose, &light, &mut SimRng::new(5));
    assert_eq!(i1, i2);
    assert_ne!(i1.rgb, i3.rgb);
    assert_eq!(i1.surfaces, i3.surfaces);
}

#[test]
fn camera_tiles_know_their_class() {
    // A bush filling the bottom-left view, a tree trunk ahead right.
    let mut w = World::empty("view", [12.0, 0.0]);
    w.objects.push(Object::Bush(Bush {
        at: [1.3, 0.5],
        radius: 0.4,
        height: 0.45,
    }));
    w.objects.push(Object::Tree(Tree {
        at: [3.0, -0.7],
        trunk_radius: 0.35,
        canopy_radius: 2.0,
        height: 7.0,
        canopy_base: 3.5,
    }));
    let mut cam = Camera::new(CameraConfig::default().resized(160, 120)).unwrap();
    let f = cam.render(&w, w.start, &Light::default(), &mut SimRng::new(1));
    let t = f.tile_truth(&TileGrid::QUADRANTS).unwrap();
    assert_eq!(t.len(), 4);
    assert_eq!(t[1].class(), Some(VegetationClass::Tree), "{t:?}");
    assert_eq!(t[2].class(), Some(VegetationClass::Bush), "{t:?}");
    assert!(t[1].is_non_pliable() && t[2].is_non_pliable());
    // Each names the object it shows most of (its index in the world); in a world without
    // solids, no tile names one.
    assert_eq!((t[1].solid, t[2].solid), (Some(1), Some(0)));
    let bare = World::empty("bare", [12.0, 0.0]);
    let b = cam.render(&bare, bare.start, &Light::default(), &mut SimRng::new(1));
    let tb = b.tile_truth(&TileGrid::QUADRANTS).unwrap();
    assert!(tb.iter().all(|t| t.solid.is_none()), "{tb:?}");
    // Bare ground: no class, and not an obstacle.
    assert_eq!(t[3].class(), None, "{t:?}");
    assert!(!t[3].is_non_pliable());
    // The top rows of the default camera see the sky.
    assert_eq!(f.surfaces[0], Surface::Sky);
    assert_eq!(f.view().unwrap().width(), 160);
}

#[test]
fn standing_in_grass_the_bottom_tiles_show_it() {
    let frame = |d| {
        let w = patch_world(d);
        let mut cam = Camera::new(CameraConfig::default().resized(160, 120)).unwrap();
        // Standing in the middle of the patch.
        cam.render(
            &w,
            Pose2::new(3.5, 0.0, 0.0),
            &Light::default(),
            &mut SimRng::new(2),
        )
    };
    let (d, s) = (frame(GrassDensity::Dense), frame(GrassDensity::Sparse));
    let td = d.tile_truth(&TileGrid::QUADRANTS).unwrap();
    let ts = s.tile_truth(&TileGrid::QUADRANTS).unwrap();
    assert_eq!(td[3].class(), Some(VegetationClass::DenseGrass));
    assert_eq!(ts[3].class(), Some(VegetationClass::SparseGrass));
}

#[test]
fn bad_sensor_configs_are_rejected() {
    assert!(
        Lidar::new(LidarConfig {
            rings: 0,
            ..LidarConfig::default()
        })
        .is_err()
    );
    assert!(
        Lidar::new(LidarConfig {
            max_range: f64::NAN,
            ..LidarConfig::default()
        })
        .is_err()
    );
    assert!(
        Lidar::new(LidarConfig {
            min_elevation: 0.5,
            max_elevation: 0.1,
            ..LidarConfig::default()
        })
        .is_err()
    );
    assert!(
        Camera::new(CameraConfig {
            width: 0,
            ..CameraConfig::default()
        })
        .is_err()
    );
    assert!(
        Camera::new(CameraConfig {
            pitch: f64::INFINITY,
            ..CameraConfig::default()
        })
        .is_err()
    );
}

#[test]
fn a_camera_of_more_than_max_pixels_is_invalid_config_not_an_overflow() {
    let huge = vern_sim::CameraConfig::default().resized(u32::MAX, u32::MAX);
    assert!(matches!(
        vern_sim::Camera::new(huge),
        Err(vern_sim::SimError::InvalidConfig(_))
    ));
    let fine = vern_sim::CameraConfig::default().resized(4096, 4096);
    assert!(fine.validate().is_ok());
}
