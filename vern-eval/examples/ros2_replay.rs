//! Publishes a simulated run over ROS 2, on the topics and types of the `vern-ros2` node, so
//! that RViz or Foxglove on another machine of the same DDS domain shows it: the robot's lidar
//! cloud (`/points`), camera (`/image`, `/camera_info`), odometry (`/odom`) and goal
//! (`/goal_pose`), and what the navigator made of them, as the node would publish it
//! (`/cmd_vel`, `/vern/costmap`, `/vern/status`). It runs one trial of `evaluate` in real time
//! (or `--speed` times it) and ends with it.
//!
//! ```sh
//! ROS_DOMAIN_ID=7 cargo run --release -p vern-eval --example ros2_replay -- --scenario 3 --trial 0
//! ```
//!
//! It publishes TF as a robot does: `odom -> base_link` on `/tf` every cycle, and the camera's
//! mount `base_link -> camera_optical_frame` on `/tf_static` (the cloud is in `base_link`
//! already), so RViz with the fixed frame `odom` follows the robot and a `vern-ros2` node
//! places the camera by TF; with `--sim-time`, the trial's own clock on `/clock` and every
//! stamp in it. Beside the cost map it publishes what the node shows RViz, by the node's
//! builders (`vern_ros2::viz`): `/vern/guide_path`, `/vern/rollout`, `/vern/markers` and
//! `/vern/tiles/image`; `vern-ros2/rviz/vern.rviz` shows them all. With `--sensors-only` it publishes the robot's side alone (the
//! sensors, odometry, TF and goal of the recorded run), to feed a `vern-ros2` node what a
//! rosbag would: the node's commands then drive nothing.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use vern_classify::VegetationClassifier;
use vern_eval::cli;
use vern_eval::eval::{EvalConfig, TrialCycle, run_trial_observed};
use vern_ros2::controller::status_text;
use vern_ros2::convert;
use vern_ros2::convert::RgbFrame;
use vern_ros2::msg::{
    CameraInfo, Clock, Image, MarkerArray, OccupancyGrid, Odometry, Path, PointCloud2, PoseStamped,
    StringMsg, TfMessage, Time, Twist,
};
use vern_ros2::viz;
#[path = "shared/trial_args.rs"]
mod trial_args;
use trial_args::TrialArgs;
use vern_ros2::node::{
    MAP_QOS, Publisher, RELIABLE_QOS, SENSOR_QOS, Security, TF_QOS, TF_STATIC_QOS, advertise,
    domain_id, now_stamp, open, send,
};

/// The camera's optical frame, where the images are.
const CAMERA_FRAME: &str = "camera_optical_frame";

/// Publishes one simulated trial over ROS 2 on the vern-ros2 node's topics.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    pick: TrialArgs,
    /// Simulated seconds per wall-clock second.
    #[arg(long, value_name = "X", default_value_t = 1.0, value_parser = cli::parse_positive)]
    speed: f64,
    /// Publish only the robot's side: sensors, odometry and the goal.
    #[arg(long)]
    sensors_only: bool,
    /// Seconds to wait before the run, for subscribers to discover the topics.
    #[arg(long, value_name = "S", default_value_t = 2.0, value_parser = cli::parse_seconds)]
    wait: f64,
    /// Stamp everything with the trial's simulated time and publish it on /clock, for
    /// subscribers with `use_sim_time` (RViz follows `--speed` then); without it, stamps are
    /// the wall clock's.
    #[arg(long)]
    sim_time: bool,
}

fn main() -> ExitCode {
    cli::exit_code(run(Args::parse()))
}

/// The robot's and the navigator's topics.
struct Topics {
    points: Publisher<PointCloud2>,
    image: Publisher<Image>,
    camera_info: Publisher<CameraInfo>,
    odom: Publisher<Odometry>,
    goal: Publisher<PoseStamped>,
    cmd_vel: Publisher<Twist>,
    costmap: Publisher<OccupancyGrid>,
    status: Publisher<StringMsg>,
    tf: Publisher<TfMessage>,
    tf_static: Publisher<TfMessage>,
    clock: Publisher<Clock>,
    guide_path: Publisher<Path>,
    rollout: Publisher<Path>,
    markers: Publisher<MarkerArray>,
    tiles_image: Publisher<Image>,
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let cfg = EvalConfig {
        seed: args.pick.seed,
        ..EvalConfig::default()
    };
    let target = args.pick.target()?;
    let weights = args.pick.weights();
    let classifier = if args.pick.method.uses_classifier() {
        Some(VegetationClassifier::load(
            &weights,
            &args.pick.device.open()?,
        )?)
    } else {
        None
    };
    let domain = domain_id()?;
    let (_context, mut node) = open("vern_replay", domain, &[], &Security::Off)?;
    let t = Topics {
        points: advertise(&mut node, "/points", SENSOR_QOS)?,
        image: advertise(&mut node, "/image", SENSOR_QOS)?,
        camera_info: advertise(&mut node, "/camera_info", SENSOR_QOS)?,
        odom: advertise(&mut node, "/odom", SENSOR_QOS)?,
        goal: advertise(&mut node, "/goal_pose", RELIABLE_QOS)?,
        cmd_vel: advertise(&mut node, "/cmd_vel", RELIABLE_QOS)?,
        costmap: advertise(&mut node, "/vern/costmap", MAP_QOS)?,
        status: advertise(&mut node, "/vern/status", RELIABLE_QOS)?,
        tf: advertise(&mut node, "/tf", TF_QOS)?,
        tf_static: advertise(&mut node, "/tf_static", TF_STATIC_QOS)?,
        clock: advertise(&mut node, "/clock", RELIABLE_QOS)?,
        guide_path: advertise(&mut node, "/vern/guide_path", RELIABLE_QOS)?,
        rollout: advertise(&mut node, "/vern/rollout", RELIABLE_QOS)?,
        markers: advertise(&mut node, "/vern/markers", RELIABLE_QOS)?,
        tiles_image: advertise(&mut node, "/vern/tiles/image", SENSOR_QOS)?,
    };
    eprintln!(
        "domain {domain}: {} trial {} of {:?}, waiting {:.1} s for subscribers",
        target.name(),
        args.pick.trial,
        args.pick.method,
        args.wait
    );
    std::thread::sleep(Duration::from_secs_f64(args.wait));
    let start = Instant::now();
    let mut failure: Option<String> = None;
    let mut last_goal = f64::NEG_INFINITY;
    let mut last_map = f64::NEG_INFINITY;
    let mut mounts_sent = false;
    let mut observe = |c: &TrialCycle<'_>| {
        // Real time, scaled: this cycle goes out when its simulated time has come.
        let due = Duration::from_secs_f64(c.time / args.speed);
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        // The simulated clock starts at 1 s: a zero stamp means "the latest" to TF.
        let stamp = if args.sim_time {
            Time::from_secs_f64(1.0 + c.time)
        } else {
            now_stamp()
        };
        let nav = c.navigator;
        let mut publish = || -> Result<(), Box<dyn std::error::Error>> {
            let cloud = convert::point_cloud(c.cloud, c.rings.max(1), "base_link", stamp)?;
            send(&t.points, cloud, "/points")?;
            if args.sim_time {
                send(&t.clock, Clock { clock: stamp }, "/clock")?;
            }
            if !mounts_sent {
                let mount = nav.config().camera.pose();
                let mounts = TfMessage {
                    transforms: vec![convert::transform_msg(
                        "base_link",
                        CAMERA_FRAME,
                        mount,
                        stamp,
                    )],
                };
                send(&t.tf_static, mounts, "/tf_static")?;
                mounts_sent = true;
            }
            let odom = convert::odometry_msg(c.odom_pose, c.velocity, "odom", "base_link", stamp);
            let body = TfMessage {
                transforms: vec![convert::odom_transform(&odom, "odom", "base_link")],
            };
            send(&t.odom, odom, "/odom")?;
            send(&t.tf, body, "/tf")?;
            if let Some(img) = c.image {
                let msg = convert::rgb_image(img.width, img.height, &img.rgb, CAMERA_FRAME, stamp)?;
                send(&t.image, msg, "/image")?;
                let info =
                    convert::camera_info(nav.config().camera.intrinsics(), CAMERA_FRAME, stamp);
                send(&t.camera_info, info, "/camera_info")?;
            }
            if c.time - last_goal >= 1.0 {
                send(
                    &t.goal,
                    convert::goal_msg(c.goal, "odom", stamp),
                    "/goal_pose",
                )?;
                last_goal = c.time;
            }
            if args.sensors_only {
                return Ok(());
            }
            send(&t.cmd_vel, convert::twist(c.output.command), "/cmd_vel")?;
            let status = StringMsg {
                data: status_text(c.output.status),
            };
            send(&t.status, status, "/vern/status")?;
            if c.time - last_map >= 0.5 {
                let map = convert::occupancy_grid(
                    nav.costmap(),
                    nav.vegetation().lethal_threshold(),
                    "base_link",
                    stamp,
                );
                send(&t.costmap, map, "/vern/costmap")?;
                // What the node shows RViz, by the node's own builders.
                send(
                    &t.guide_path,
                    viz::guide_path(nav, "base_link", stamp),
                    "/vern/guide_path",
                )?;
                send(
                    &t.rollout,
                    viz::rollout(nav, "base_link", stamp),
                    "/vern/rollout",
                )?;
                let markers = viz::markers(nav, "base_link", "odom", stamp);
                send(&t.markers, markers, "/vern/markers")?;
                if let Some(img) = c.image {
                    let frame = RgbFrame {
                        width: img.width,
                        height: img.height,
                        data: img.rgb.to_vec(),
                    };
                    if let Some(msg) = viz::tiles_image(nav, &frame, CAMERA_FRAME, stamp) {
                        send(&t.tiles_image, msg, "/vern/tiles/image")?;
                    }
                }
                last_map = c.time;
            }
            Ok(())
        };
        if let Err(err) = publish() {
            failure.get_or_insert(err.to_string());
        }
    };
    let result = run_trial_observed(
        &target,
        args.pick.method,
        args.pick.trial,
        &cfg,
        classifier.as_ref(),
        &mut observe,
    )?;
    if let Some(err) = failure {
        return Err(format!("publishing failed: {err}").into());
    }
    eprintln!(
        "{:?} after {:.1} s, path {:.2} m",
        result.outcome, result.time, result.path_length
    );
    Ok(())
}
