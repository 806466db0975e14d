//! A world's season changes how its vegetation looks to the camera and nothing else: the
//! lidar, the surfaces under each pixel and the shapes stay as they were.

use vern_core::Pose2;
use vern_sim::{
    Bush, Camera, CameraConfig, Grass, GrassDensity, Lidar, LidarConfig, Light, Object, Season,
    Shape, SimRng, Surface, World,
};

/// A bush 3 m ahead, dense grass behind it.
fn meadow(season: Season) -> World {
    let mut w = World::empty("meadow", [10.0, 0.0]);
    w.objects.push(Object::Grass(Grass {
        shape: Shape::Polygon(vec![[4.5, -6.0], [12.0, -6.0], [12.0, 6.0], [4.5, 6.0]]),
        height: 1.0,
        density: GrassDensity::Dense,
    }));
    w.objects.push(Object::Bush(Bush {
        at: [3.0, 0.0],
        radius: 0.6,
        height: 0.5,
    }));
    w.season = season;
    w
}

/// The mean colour of the pixels on `surface`.
fn mean_colour(world: &World, surface: Surface) -> [f64; 3] {
    let mut camera = Camera::new(CameraConfig::default().resized(320, 240)).unwrap();
    let frame = camera.render(
        world,
        Pose2::new(0.0, 0.0, 0.0),
        &Light::default(),
        &mut SimRng::new(5),
    );
    let mut sum = [0.0; 3];
    let mut n = 0.0;
    for (i, s) in frame.surfaces.iter().enumerate() {
        if *s == surface {
            for (c, v) in sum.iter_mut().zip(&frame.rgb[3 * i..3 * i + 3]) {
                *c += f64::from(*v);
            }
            n += 1.0;
        }
    }
    assert!(n > 100.0, "{n} pixels of {surface:?}");
    sum.map(|c| c / n)
}

#[test]
fn autumn_turns_grass_to_straw_and_leaves_to_red_and_yellow() {
    let (summer, autumn) = (meadow(Season::Summer), meadow(Season::Autumn));
    let grass = Surface::DenseGrass;
    let (s, a) = (mean_colour(&summer, grass), mean_colour(&autumn, grass));
    // Red over green: below 1 for summer's green grass, above it in autumn's straw.
    assert!(s[0] / s[1] < a[0] / a[1], "summer {s:?}, autumn {a:?}");
    assert!(a[0] / a[1] > 1.0, "autumn grass {a:?}");
    let (s, a) = (
        mean_colour(&summer, Surface::Bush),
        mean_colour(&autumn, Surface::Bush),
    );
    assert!(
        a[0] / a[1] > s[0] / s[1] + 0.3,
        "summer {s:?}, autumn {a:?}"
    );
}

#[test]
fn the_season_changes_no_shape_the_lidar_or_the_camera_sees() {
    let (summer, autumn) = (meadow(Season::Summer), meadow(Season::Autumn));
    let mut lidar = Lidar::new(LidarConfig::default()).unwrap();
    let pose = Pose2::new(0.0, 0.0, 0.0);
    let a = lidar.scan(&summer, pose, &mut SimRng::new(3));
    let b = lidar.scan(&autumn, pose, &mut SimRng::new(3));
    // NaN is no return: compared by bits.
    let bits = |s: &vern_sim::LidarScan| -> Vec<[u32; 3]> {
        s.points.iter().map(|p| p.map(f32::to_bits)).collect()
    };
    assert_eq!(bits(&a), bits(&b));
    let mut camera = Camera::new(CameraConfig::default().resized(160, 120)).unwrap();
    let fa = camera.render(&summer, pose, &Light::default(), &mut SimRng::new(4));
    let fb = camera.render(&autumn, pose, &Light::default(), &mut SimRng::new(4));
    assert_eq!(fa.surfaces, fb.surfaces);
    assert_ne!(fa.rgb, fb.rgb);
}

#[test]
fn world_files_carry_the_season() {
    let w = meadow(Season::Autumn);
    let back = World::from_json(&w.to_json()).unwrap();
    assert_eq!(back.season, Season::Autumn);
    let mut text = w.to_json().replace("\"autumn\"", "\"winter\"");
    let e = World::from_json(&text).unwrap_err().to_string();
    assert!(e.contains("season") && e.contains("winter"), "{e}");
    // A file without one is summer.
    text = w.to_json().replace("\"season\": \"autumn\",", "");
    assert_eq!(World::from_json(&text).unwrap().season, Season::Summer);
    assert_eq!("autumn".parse::<Season>(), Ok(Season::Autumn));
}
