//! The permeability detector on the simulator's lidar: a person seen through the last of a
//! grass patch gives impermeable cells; grass whose blades stand still gives some too, from
//! lidars at several heights, which is why the solid layer leaves the detector off by default.

use vern_core::{Odom, Pose2};
use vern_costmap::{Permeability, PermeabilityConfig};
use vern_sim::{
    Grass, GrassDensity, Lidar, LidarConfig, LidarScan, Object, Person, Shape, SimRng, World,
};

/// Dense grass 1.2 m tall from x = -3 to 1.4 m, with a second patch over its last 0.9 m for
/// `overlap` (one meadow with the first), and a person standing 0.35 m past the grass's end
/// for `person`.
fn world(overlap: bool, person: bool) -> World {
    let band = |x0: f64, x1: f64| {
        Object::Grass(Grass {
            density: GrassDensity::Dense,
            height: 1.2,
            shape: Shape::Polygon(vec![[x0, -4.0], [x1, -4.0], [x1, 4.0], [x0, 4.0]]),
        })
    };
    let mut objects = vec![band(-3.0, 1.4)];
    if overlap {
        objects.push(band(0.5, 1.4));
    }
    if person {
        objects.push(Object::Person(Person {
            at: [2.0, 0.0],
            height: 1.7,
            radius: 0.25,
        }));
    }
    World {
        name: "grass-edge".into(),
        start: Pose2::new(0.0, 0.0, 0.0),
        goal: vern_core::Point2::new(6.0, 0.0),
        objects,
        look_seed: 3,
        sway: World::DEFAULT_SWAY,
        season: vern_sim::Season::Summer,
    }
}

/// Scans of `world` from the robot at each pose (world and odom coincide), through one
/// detector; the impermeable cells found after each, in odom.
fn run(world: &World, poses: &[(f64, f64)]) -> Vec<Vec<[f64; 2]>> {
    run_at(world, poses, LidarConfig::default().mount[2])
}

/// As [`run`], with the lidar (and the detector's sensor) `height` above the ground.
fn run_at(world: &World, poses: &[(f64, f64)], height: f64) -> Vec<Vec<[f64; 2]>> {
    let mut lidar = Lidar::new(LidarConfig {
        mount: [0.0, 0.0, height],
        ..LidarConfig::default()
    })
    .unwrap();
    let mut rng = SimRng::stream(17, 1);
    let mut scan = LidarScan::default();
    let mount = vern_costmap::LidarMount {
        sensor: [0.0, 0.0, height as f32],
        ..vern_costmap::LidarMount::default()
    };
    let filter = vern_costmap::SelfFilter::new(&vern_core::Body::spot(), &mount);
    let mut detector = Permeability::new(PermeabilityConfig::default(), filter).unwrap();
    let mut found = Vec::new();
    poses
        .iter()
        .map(|&(x, y)| {
            lidar.scan_into(world, Pose2::new(x, y, 0.0), &mut rng, &mut scan);
            detector
                .update(&scan.points, Pose2::<Odom>::new(x, y, 0.0), &mut found)
                .unwrap();
            found
                .iter()
                .map(|c| [x + c[0] as f64, y + c[1] as f64])
                .collect()
        })
        .collect()
}

#[test]
fn grass_that_stands_still_looks_impermeable_in_places() {
    let world = world(true, false);
    // 10 s standing still in the grass, then 1.2 m at 0.3 m/s towards its end.
    let mut poses = vec![(0.0, 0.0); 100];
    poses.extend((1..=40).map(|k| (0.03 * k as f64, 0.0)));
    // The same blades end the same rays scan after scan, so, seen from a lidar mounted
    // anywhere from 0.5 to 0.8 m, some cells of grass alone end nine in ten of the rays that
    // reach them (on this walk, from the default 0.9 m, none do; a mount is a setting). The
    // solid layer leaves the detector off.
    for height in [0.5, 0.6, 0.7, 0.8] {
        let grass_cells: usize = run_at(&world, &poses, height).iter().map(Vec::len).sum();
        assert!(
            grass_cells > 0,
            "no grass cell passed for a solid from {height} m"
        );
    }
    assert_eq!(vern_costmap::SolidLayerConfig::default().permeability, None);
}

#[test]
fn a_person_behind_the_last_of_the_grass_is_impermeable() {
    let world = world(false, true);
    // The robot walks on inside the grass towards its end, from 0.8 to 0.4 m short of it, as
    // a robot does that comes out of a patch beside a person.
    let poses: Vec<(f64, f64)> = (0..20).map(|k| (0.6 + 0.02 * k as f64, 0.0)).collect();
    let cells = run(&world, &poses);
    let last = cells.last().unwrap();
    assert!(!last.is_empty(), "the person was not found");
    for c in last {
        let d = (c[0] - 2.0).hypot(c[1]);
        assert!(d < 0.25 + 0.15, "{c:?} is not on the person");
    }
}
