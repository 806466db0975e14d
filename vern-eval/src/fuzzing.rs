//! The bodies of the fuzz targets in `fuzz/`: each takes any bytes, builds the input of one
//! surface from them (a classifier folder, a PointCloud2 buffer, a LaserScan, a world file,
//! a camera image), drives it through the crates, and checks what must hold of every answer.
//! A panic is a finding. The stable test `tests/fuzz_corpus.rs` replays every kept input.
//!
//! Each returns whether the input was accepted (the surface refused it with a typed error
//! otherwise), so a replay can also check that the seed inputs still pass the checks.

use std::cell::RefCell;

use vern_classify::{VegetationClassifier, candle_core::Device};
use vern_core::{
    GridGeometry, Odom, Point2, Pose2, RgbImageView, TileClassification, TileGrid, Twist2,
    VegetationClass,
};
use vern_costmap::{
    Camera, LaserScan, LidarSlicer, PointCloud2View, SliceConfig, Slices, TileFootprints,
    VegetationConfig, VegetationCostmap,
};
use vern_nav::{CameraInput, Navigator, NavigatorConfig, SensorFrame};
use vern_sim::{
    CameraConfig, Lidar, LidarConfig, LidarScan, Light, Robot, RobotConfig, SimRng, TopView, World,
};

/// Splits off the first `N` bytes.
fn take<const N: usize>(data: &mut &[u8]) -> Option<[u8; N]> {
    let (head, rest) = data.split_first_chunk::<N>()?;
    *data = rest;
    Some(*head)
}

fn f32_at(data: &mut &[u8]) -> Option<f32> {
    take::<4>(data).map(f32::from_le_bytes)
}

/// A classifier folder: `[u32 LE length of classifier.json][classifier.json][classifier.safetensors]`,
/// loaded, then used on a 64 x 48 image cut into 2 x 2 tiles. Every tile's class must come
/// with a distance in `[0, 1]` and a confidence in `[0, 1]`.
pub fn classifier_folder(mut data: &[u8]) -> bool {
    let Some(n) = take::<4>(&mut data).map(u32::from_le_bytes) else {
        return false;
    };
    let Some((json, weights)) = data.split_at_checked(n as usize) else {
        return false;
    };
    let Ok(mut c) = VegetationClassifier::from_bytes(json, weights, &Device::Cpu) else {
        return false;
    };
    let px: Vec<u8> = (0..64 * 48 * 3).map(|i| (i * 7 % 251) as u8).collect();
    let Ok(image) = RgbImageView::new(64, 48, &px) else {
        return false;
    };
    match c.classify_tiles(image, TileGrid::QUADRANTS) {
        Ok(tiles) => {
            assert_eq!(tiles.len(), 4);
            tiles.iter().all(check_tile)
        }
        Err(_) => false,
    }
}

fn check_tile(t: &TileClassification) -> bool {
    assert!((0.0..=1.0).contains(&t.distance), "{t:?}");
    assert!((0.0..=1.0).contains(&t.kappa), "{t:?}");
    true
}

struct CostmapState {
    slicer: LidarSlicer,
    slices: Slices,
    costmap: VegetationCostmap,
    time: f64,
}

fn costmap_state() -> CostmapState {
    // A small grid keeps an execution fast; the code paths are those of the full one.
    let grid = GridGeometry::centered(40, 40, 0.1).expect("a valid grid");
    let footprints = TileFootprints::compute(&Camera::default(), TileGrid::QUADRANTS, &grid)
        .expect("the default camera's footprints");
    CostmapState {
        slicer: LidarSlicer::new(SliceConfig::default(), grid, &vern_core::Body::spot())
            .expect("the default slices"),
        slices: Slices::new(grid),
        costmap: VegetationCostmap::new(VegetationConfig::default(), footprints)
            .expect("the default cost map"),
        time: 0.0,
    }
}

thread_local! {
    static COSTMAP: RefCell<CostmapState> = RefCell::new(costmap_state());
}

/// Runs the slices through one cost-map frame, with tiles of a class and a confidence from
/// `tag` on odd tags; every cost must be finite and non-negative.
fn costmap_frame(state: &mut CostmapState, tag: u8) {
    state.time += 0.1;
    let class = VegetationClass::ALL[tag as usize % 4];
    let tiles = [TileClassification::new(class, 0.2, tag as f32 / 255.0)
        .unwrap_or(TileClassification::certain(class)); 4];
    let input = vern_costmap::FrameInput {
        slices: &state.slices,
        tiles: (tag % 2 == 1).then_some(&tiles[..]),
        pose: Pose2::<Odom>::new(tag as f64 * 0.01, 0.0, tag as f64 * 0.1),
        time: state.time,
        unsafe_spots: &[],
    };
    let map = state
        .costmap
        .update(&input)
        .expect("a frame on the slices' own grid");
    assert!(map.data().iter().all(|v| v.is_finite() && *v >= 0.0));
}

/// A PointCloud2 buffer: `[point_step][x offset][y offset][z offset][flags: bit 0 big-endian]`
/// then the data, through the slicer and a cost-map frame.
pub fn cloud2(mut data: &[u8]) -> bool {
    let Some([step, ox, oy, oz, flags]) = take::<5>(&mut data) else {
        return false;
    };
    let offsets = [ox as usize, oy as usize, oz as usize];
    let Ok(view) = PointCloud2View::new(data, step as usize, offsets, flags & 1 == 1) else {
        return false;
    };
    COSTMAP.with_borrow_mut(|s| {
        let stats = s
            .slicer
            .slice_cloud2(&view, &mut s.slices)
            .expect("slices of the slicer's grid");
        assert_eq!(stats.points, view.len());
        costmap_frame(s, flags);
    });
    true
}

/// Three LaserScans (low, mid, high band), each `[angle_min][angle_increment][range_min]
/// [range_max][origin x y z]` as little-endian f32, the ranges the rest shared out in
/// thirds; then a cost-map frame.
pub fn laser_scan(mut data: &[u8]) -> bool {
    let mut heads = [[0f32; 7]; 3];
    for h in &mut heads {
        for v in h.iter_mut() {
            let Some(x) = f32_at(&mut data) else {
                return false;
            };
            *v = x;
        }
    }
    let ranges: Vec<f32> = data
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let third = ranges.len() / 3;
    let scan = |k: usize| {
        let h = heads[k];
        LaserScan {
            ranges: &ranges[k * third..(k + 1) * third],
            angle_min: h[0],
            angle_increment: h[1],
            range_min: h[2],
            range_max: h[3],
            origin: [h[4], h[5], h[6]],
        }
    };
    COSTMAP.with_borrow_mut(|s| {
        let r = s
            .slicer
            .slice_scans(&scan(0), &scan(1), &scan(2), &mut s.slices);
        match r {
            Ok(stats) => {
                assert_eq!(stats.points, 3 * third);
                costmap_frame(s, data.first().copied().unwrap_or(0));
                true
            }
            Err(_) => false,
        }
    })
}

/// A world file (the bytes as UTF-8), parsed, then sensed from its start (a lidar scan and a
/// 32 x 24 camera frame), walked for five steps and drawn.
pub fn world_file(data: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(data) else {
        return false;
    };
    let Ok(world) = World::from_json(text) else {
        return false;
    };
    let mut rng = SimRng::new(1);
    let mut lidar = Lidar::new(LidarConfig {
        azimuths: 90,
        ..LidarConfig::default()
    })
    .expect("a valid lidar");
    let mut scan = LidarScan::default();
    lidar.scan_into(&world, world.start, &mut rng, &mut scan);
    assert_eq!(scan.points.len(), scan.rings * scan.azimuths);
    let mut camera =
        vern_sim::Camera::new(CameraConfig::default().resized(32, 24)).expect("a valid camera");
    let mut frame = vern_sim::CameraFrame::default();
    camera.render_into(&world, world.start, &Light::default(), &mut rng, &mut frame);
    assert_eq!(frame.rgb.len(), 32 * 24 * 3);
    if let Ok(mut robot) = Robot::new(RobotConfig::default(), world.start, 1) {
        for _ in 0..5 {
            if robot.step(&world, Twist2::new(0.5, 0.0, 0.2), 0.1).is_err() {
                break;
            }
        }
        assert!(robot.pose().is_finite());
    }
    let picture = TopView {
        px_per_m: 4.0,
        ..TopView::default()
    }
    .render(&world, &[]);
    assert!(picture.width() <= 8000 && picture.height() <= 8000);
    true
}

struct NavigatorState {
    classifier: VegetationClassifier,
    navigator: Navigator,
    time: f64,
}

thread_local! {
    static NAVIGATOR: RefCell<Option<NavigatorState>> = const { RefCell::new(None) };
}

/// A camera image of any size: `[width u16][height u16][tile rows][tile cols]` then pixels
/// (repeated to fill `width x height x 3`; sides taken modulo 640), classified on a grid of
/// up to 4 x 4 tiles, and handed to a Navigator with the committed classifier. Every cycle
/// must give a finite command.
pub fn camera_image(mut data: &[u8]) -> bool {
    let Some([w0, w1, h0, h1, rows, cols]) = take::<6>(&mut data) else {
        return false;
    };
    let width = u16::from_le_bytes([w0, w1]) as u32 % 640;
    let height = u16::from_le_bytes([h0, h1]) as u32 % 640;
    let n = width as usize * height as usize * 3;
    let px: Vec<u8> = if data.is_empty() {
        vec![0; n]
    } else {
        data.iter().copied().cycle().take(n).collect()
    };
    let Ok(image) = RgbImageView::new(width, height, &px) else {
        return false;
    };
    let Ok(grid) = TileGrid::new(rows as usize % 4 + 1, cols as usize % 4 + 1) else {
        return false;
    };
    NAVIGATOR.with_borrow_mut(|slot| {
        let s = slot.get_or_insert_with(|| {
            let classifier = VegetationClassifier::load(crate::DEFAULT_WEIGHTS, &Device::Cpu)
                .expect("the committed weights");
            let navigator = Navigator::standard(NavigatorConfig::default())
                .expect("the default navigator")
                .with_classifier(Box::new(classifier.clone()));
            NavigatorState {
                classifier,
                navigator,
                time: 0.0,
            }
        });
        let accepted = match s.classifier.classify_tiles(image, grid) {
            Ok(tiles) => {
                assert_eq!(tiles.len(), grid.len());
                tiles.iter().all(check_tile)
            }
            Err(_) => false,
        };
        // A classification period on: every frame is classified (or dropped).
        s.time += 1.0;
        let cloud = [[f32::NAN; 3]; 16];
        let frame = SensorFrame {
            cloud: &cloud,
            rings: None,
            camera: CameraInput::Image(image),
            pose: Pose2::new(0.0, 0.0, 0.0),
            velocity: Twist2::ZERO,
            time: s.time,
            collided: false,
        };
        let out = s
            .navigator
            .step(&frame, Point2::new(5.0, 0.0))
            .expect("a finite frame is never an error");
        assert!(out.command.is_finite());
        assert_eq!(out.dropped.is_none(), out.classified);
        accepted
    })
}

/// The node's controller fed a sequence of messages and cycles, as DDS would hand them in.
/// Records, at most 64, each `[op u8][dt i8: the clock moves by dt x 10 ms first]` and then:
/// - `0` cloud: `[height u8 % 20][width u16 % 600][point_step u8][x, y, z offsets u8]
///   [big endian u8][fill u8: 0 the ground 2 m around, 1 NaN, else the record's bytes]
///   [short by u8 bytes][frame u8: base_link, lidar, unnamed]`;
/// - `1` image: `[width u8][height u8][encoding u8: rgb8, bgr8, mono8][short by u8]`;
/// - `2` camera info: `[fx, fy, cx, cy f32][width, height u16]`;
/// - `3` odometry: `[x, y, yaw, vx, wz f32][frame u8: odom, unnamed, map]`;
/// - `4` goal: `[x, y f32][frame u8]`;
/// - `5` cancel; `6` stop: `[hold u8]`; `7` a message that did not decode: `[input u8]`;
/// - `8` a transform: `[parent u8][child u8: map, odom, base_link, lidar, unnamed]
///   [x, y, z, yaw f32][static u8]`, a dynamic one stamped with the clock;
/// - `9` a path to follow: `[poses u8 % 9][frame u8][x, y f32 a pose]`;
/// - `10` a control cycle.
///
/// Other stamps are zero, so every input is dated by its arrival (and placed by the latest
/// transforms). After every record: the log
/// taken holds at most its bound of lines, each of bounded length; after every cycle: the
/// command is finite, within the planner's limits, and zero whenever there is no goal, the
/// stop input holds, or the last cloud or odometry the controller accepted is older than
/// `rates.stale_after_s` (or there is none). Returns whether any cycle planned.
pub fn controller(mut data: &[u8]) -> bool {
    use vern_ros2::controller::{Controller, Input, MAX_TEXT};
    use vern_ros2::msg::{
        Bool, CameraInfo, Header, Image, Odometry, Path, PointCloud2, PointField, PoseStamped,
        Quaternion, TfMessage, Time, Transform, TransformStamped, Vector3,
    };
    use vern_ros2::params::Params;

    // A small grid keeps an execution fast; the code paths are those of the full one.
    let Ok(params) = Params::from_yaml(
        "classifier: {weights: null}\n\
         navigator: {grid: {width: 60, height: 60, resolution: 0.1, origin: [-3.0, -3.0]}}\n",
    ) else {
        return false;
    };
    let stale = params.rates.stale_after_s;
    let limits = params.navigator.planner.clone();
    let Ok(mut c) = Controller::new(params) else {
        return false;
    };
    let mut now = 1000.0f64;
    let (mut cloud_at, mut odom_at) = (None::<f64>, None::<f64>);
    let mut planned = false;
    let frame = |k: u8| match k % 3 {
        0 => "odom".to_string(),
        1 => String::new(),
        _ => "map".to_string(),
    };
    let tf_frame = |k: u8| ["map", "odom", "base_link", "lidar", ""][usize::from(k % 5)];
    for _ in 0..64 {
        let Some([op, dt]) = take::<2>(&mut data) else {
            break;
        };
        let back = now;
        now += f64::from(dt as i8) * 0.01;
        if now < back {
            // The controller takes what came before as stale.
            cloud_at = None;
            odom_at = None;
        }
        match op % 11 {
            0 => {
                let Some([h, w0, w1, step, ox, oy, oz, big, fill, short, cloud_frame]) =
                    take::<11>(&mut data)
                else {
                    break;
                };
                let (height, width) = (
                    u32::from(h % 20),
                    u32::from(u16::from_le_bytes([w0, w1]) % 600),
                );
                let step = u32::from(step);
                let n = (height * width * step) as usize;
                let mut bytes = vec![0u8; n];
                for i in 0..(height * width) as usize {
                    let a = i as f32 * 0.1;
                    let p = match fill {
                        0 => [2.0 * a.cos(), 2.0 * a.sin(), 0.0],
                        1 => [f32::NAN; 3],
                        _ => [
                            a,
                            -a,
                            data.get(i % data.len().max(1))
                                .map_or(0.0, |&b| f32::from(b) * 0.01),
                        ],
                    };
                    for (v, o) in p.iter().zip([ox, oy, oz]) {
                        let o = i * step as usize + o as usize;
                        let b = if big % 2 == 1 {
                            v.to_be_bytes()
                        } else {
                            v.to_le_bytes()
                        };
                        if let Some(dst) = bytes.get_mut(o..o + 4) {
                            dst.copy_from_slice(&b);
                        }
                    }
                }
                bytes.truncate(n.saturating_sub(usize::from(short)));
                let field = |name: &str, offset: u8| PointField {
                    name: name.into(),
                    offset: u32::from(offset),
                    datatype: PointField::FLOAT32,
                    count: 1,
                };
                let msg = PointCloud2 {
                    header: Header {
                        frame_id: ["base_link", "lidar", ""][usize::from(cloud_frame % 3)].into(),
                        ..Default::default()
                    },
                    height,
                    width,
                    fields: vec![field("x", ox), field("y", oy), field("z", oz)],
                    is_bigendian: big % 2 == 1,
                    point_step: step,
                    row_step: width * step,
                    data: bytes,
                    is_dense: false,
                };
                let before = c.refused().of(Input::Points);
                c.on_cloud(&msg, now);
                cloud_at = (c.refused().of(Input::Points) == before).then_some(now);
            }
            1 => {
                let Some([w, h, enc, short]) = take::<4>(&mut data) else {
                    break;
                };
                let encoding = ["rgb8", "bgr8", "mono8"][usize::from(enc % 3)];
                let step = u32::from(w) * 3;
                let n = (step * u32::from(h)) as usize;
                let msg = Image {
                    width: u32::from(w),
                    height: u32::from(h),
                    encoding: encoding.into(),
                    step,
                    data: vec![90; n.saturating_sub(usize::from(short))],
                    ..Default::default()
                };
                c.on_image(&msg, now);
            }
            2 => {
                let Some(b) = take::<20>(&mut data) else {
                    break;
                };
                let f =
                    |i: usize| f64::from(f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]));
                let msg = CameraInfo {
                    width: u32::from(u16::from_le_bytes([b[16], b[17]])),
                    height: u32::from(u16::from_le_bytes([b[18], b[19]])),
                    k: [f(0), 0.0, f(8), 0.0, f(4), f(12), 0.0, 0.0, 1.0],
                    ..Default::default()
                };
                c.on_camera_info(&msg, now);
            }
            3 => {
                let Some(b) = take::<21>(&mut data) else {
                    break;
                };
                let f =
                    |i: usize| f64::from(f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]));
                let mut msg = Odometry {
                    header: Header {
                        frame_id: frame(b[20]),
                        ..Default::default()
                    },
                    ..Default::default()
                };
                msg.pose.pose.position.x = f(0);
                msg.pose.pose.position.y = f(4);
                msg.pose.pose.orientation = Quaternion::from_yaw(f(8));
                msg.twist.twist.linear.x = f(12);
                msg.twist.twist.angular.z = f(16);
                let before = c.refused().of(Input::Odom);
                c.on_odom(&msg, now);
                odom_at = (c.refused().of(Input::Odom) == before).then_some(now);
            }
            4 => {
                let Some(b) = take::<9>(&mut data) else {
                    break;
                };
                let mut msg = PoseStamped::default();
                msg.header.frame_id = frame(b[8]);
                msg.pose.position.x = f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]));
                msg.pose.position.y = f64::from(f32::from_le_bytes([b[4], b[5], b[6], b[7]]));
                c.on_goal(&msg, now);
            }
            5 => c.on_cancel(now),
            6 => {
                let Some([hold]) = take::<1>(&mut data) else {
                    break;
                };
                c.on_stop(
                    &Bool {
                        data: hold % 2 == 1,
                    },
                    now,
                );
            }
            7 => {
                let Some([i]) = take::<1>(&mut data) else {
                    break;
                };
                let input = Input::ALL[usize::from(i) % Input::ALL.len()];
                c.on_undecodable(input, &"bad bytes ".repeat(usize::from(i)), now);
                match input {
                    Input::Points => cloud_at = None,
                    Input::Odom => odom_at = None,
                    _ => {}
                }
            }
            9 => {
                let Some([n, f]) = take::<2>(&mut data) else {
                    break;
                };
                let mut msg = Path::default();
                msg.header.frame_id = frame(f);
                for _ in 0..n % 9 {
                    let Some(b) = take::<8>(&mut data) else {
                        break;
                    };
                    let mut pose = PoseStamped::default();
                    pose.pose.position.x = f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]));
                    pose.pose.position.y = f64::from(f32::from_le_bytes([b[4], b[5], b[6], b[7]]));
                    msg.poses.push(pose);
                }
                // Accepted or refused, the controller says which, and a refusal keeps the goal.
                let before = c.goal_ticket();
                match c.on_path(&msg, now) {
                    Ok(t) => assert_eq!(c.goal_ticket(), Some(t)),
                    Err(_) => assert_eq!(c.goal_ticket(), before),
                }
            }
            8 => {
                let Some(b) = take::<19>(&mut data) else {
                    break;
                };
                let f =
                    |i: usize| f64::from(f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]));
                let is_static = b[18] % 2 == 1;
                let stamp = if is_static {
                    Time::default()
                } else {
                    Time::from_secs_f64(now)
                };
                let t = TransformStamped {
                    header: Header {
                        stamp,
                        frame_id: tf_frame(b[0]).into(),
                    },
                    child_frame_id: tf_frame(b[1]).into(),
                    transform: Transform {
                        translation: Vector3 {
                            x: f(2),
                            y: f(6),
                            z: f(10),
                        },
                        rotation: Quaternion::from_yaw(f(14)),
                    },
                };
                c.on_tf(
                    &TfMessage {
                        transforms: vec![t],
                    },
                    is_static,
                    now,
                );
            }
            _ => {
                let driving = c.goal().is_some() && !c.held();
                let fresh = |at: Option<f64>| at.is_some_and(|t| now - t <= stale);
                let may_move = driving && fresh(cloud_at) && fresh(odom_at);
                let tick = c.tick(now);
                let cmd = tick.command;
                assert!(cmd.is_finite(), "{tick:?}");
                assert!(
                    cmd.vx.abs() <= limits.v_max + 1e-9
                        && cmd.vy.abs() <= limits.vy_max.max(limits.v_max) + 1e-9
                        && cmd.wz.abs() <= limits.w_max + 1e-9,
                    "{tick:?}"
                );
                assert!(
                    may_move || cmd.is_zero(),
                    "moved without fresh inputs: {tick:?}"
                );
                assert!(tick.status.len() < 2000, "{}", tick.status.len());
                planned |= tick.planned;
            }
        }
        let logs = c.take_logs();
        assert!(logs.len() <= 257, "{} log lines", logs.len());
        assert!(logs.iter().all(|l| l.text.chars().count() <= MAX_TEXT + 3));
    }
    planned
}
