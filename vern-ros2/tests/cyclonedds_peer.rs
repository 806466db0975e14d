//! End to end against Eclipse Cyclone DDS, an independent DDS implementation: the node binary
//! drives `tests/peer/robot.py` (a simulated robot on cyclonedds's Python binding, speaking
//! ROS 2's topic and type names) to a goal 5 m ahead in the open, and through a 1.2 m gap in a
//! wall without touching it. The peer also sends a bgr8 camera and its camera_info and checks
//! the layout of the cost maps it receives; the node must warn of nothing. The sensors' mounts
//! come from the peer's `/tf_static` (a lidar turned 1 rad that only TF tells of), except in
//! the open scene, a robot without TF placed by the node's parameters; one gap scene runs the
//! robot in namespace `/robot1` with `map -> odom` on `/tf` and the goal given in `map`, and
//! two run on a simulator's `/clock` (`use_sim_time`), one of them pausing it mid-walk.
//!
//! The fault scenes inject, mid-walk, what a real robot meets: a lidar that goes empty, turns
//! to NaN or lags by 2 s, a goal 1 km away, a cancel, the stop input, two camera_info
//! publishers that disagree, and SIGTERM. The peer measures on the commands it receives how
//! long the node took to stop, and each scene prints its summary (`--nocapture` shows them).
//!
//! Needs `python3` with `cyclonedds` (`pip install cyclonedds`; `.ci/run` installs it). Where
//! it is missing the tests say so and pass, unless `VERN_REQUIRE_DDS_PEER=1` (as `.ci/run`
//! sets), which makes a missing peer a failure. The scenes run one at a time: they measure
//! latencies, which two Python robots on two cores would blur.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

/// One scene at a time.
static SERIAL: Mutex<()> = Mutex::new(());

fn peer_available() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import cyclonedds"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        ok || std::env::var("VERN_REQUIRE_DDS_PEER").as_deref() != Ok("1"),
        "VERN_REQUIRE_DDS_PEER=1 but python3 cannot import cyclonedds: pip install cyclonedds"
    );
    if !ok {
        eprintln!("skipped: python3 cannot import cyclonedds (pip install cyclonedds)");
    }
    ok
}

/// Cyclone DDS's configuration: loopback only, discovery by unicast to this machine's
/// participants (loopback has no multicast).
const CYCLONE_LOOPBACK: &str = "<CycloneDDS><Domain><General><Interfaces>\
    <NetworkInterface address=\"127.0.0.1\"/></Interfaces>\
    <AllowMulticast>false</AllowMulticast></General>\
    <Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers>\
    </Discovery></Domain></CycloneDDS>";

/// Kills the node when a test ends, however it ends.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// How a scene starts the node and the peer.
#[derive(Clone, Copy)]
enum Setup {
    /// The peer's sensor mounts on `/tf_static`, the node at its defaults (`--params`).
    Tf,
    /// A robot without TF: the node's parameters place the lidar (0.9 m above the body's
    /// centre, as the peer's sits then) and keep `navigator.camera`'s pose. The peer also
    /// calls the node's parameter services as `ros2 param` does.
    NoTf,
    /// The robot in namespace `/robot1` with `map -> odom` on `/tf` and its goal in `map`; the
    /// node started as `launch_ros` starts it, with `--ros-args -r __ns:=/robot1 -p ...
    /// --params-file` in the `ros__parameters` layout.
    MapInNamespace,
    /// The peer stamps everything with a simulated time it publishes on `/clock`, and the node
    /// runs with `-p use_sim_time:=true`.
    SimTime,
    /// The peer sends its goal as a `FollowPath` action goal, as Nav2's `bt_navigator` does,
    /// on rmw_cyclonedds's service mapping; the node is told so by `RMW_IMPLEMENTATION`.
    FollowPath,
}

/// The node's arguments for `setup`, its parameter file written into `dir`.
fn node_args(dir: &Path, setup: Setup) -> Vec<String> {
    // Lidar-only: the peer's camera feeds the tiles, and no classifier reads them.
    let common = "classifier: {weights: null}\ndds: {only_networks: [127.0.0.1]}\n";
    let path = dir.join("params.yaml");
    let (text, args) = match setup {
        Setup::Tf | Setup::FollowPath => (common.to_owned(), vec!["--params"]),
        Setup::SimTime => (
            common.to_owned(),
            vec!["--ros-args", "-p", "use_sim_time:=true", "--", "--params"],
        ),
        Setup::NoTf => (
            format!(
                "{common}lidar: {{mount: {{position: [0.0, 0.0, 0.9]}}}}\n\
                 camera: {{mount_from_tf: false}}\n"
            ),
            vec!["--params"],
        ),
        Setup::MapInNamespace => {
            let indented: String = common.lines().map(|l| format!("    {l}\n")).collect();
            (
                format!("/**:\n  ros__parameters:\n{indented}"),
                vec![
                    "--ros-args",
                    "-r",
                    "__ns:=/robot1",
                    "-p",
                    "rates.control_hz:=10.0",
                    "--params-file",
                ],
            )
        }
    };
    std::fs::write(&path, text).unwrap();
    let mut args: Vec<String> = args.into_iter().map(str::to_owned).collect();
    args.push(path.to_str().unwrap().to_owned());
    args
}

/// What a scene gave: the peer's summary, the node's log, and how the node ended.
struct Scene {
    summary: serde_json::Value,
    log: String,
    node_exit: Option<std::process::ExitStatus>,
}

/// Runs the node and the peer in `world` with `fault` on DDS domain `domain`. When the peer
/// prints `FAULT` (the sigterm scene), the node is sent SIGTERM.
fn drive(world: &str, fault: &str, domain: u16) -> Scene {
    drive_in(world, fault, domain, Setup::Tf)
}

/// [`drive`] with the node and the peer set up as `setup` says.
fn drive_in(world: &str, fault: &str, domain: u16, setup: Setup) -> Scene {
    let _one = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let dir = std::env::temp_dir().join(format!(
        "vern-ros2-e2e-{world}-{fault}-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let node = Command::new(env!("CARGO_BIN_EXE_vern-ros2"))
        .args(["--duration", "150"])
        .args(node_args(&dir, setup))
        .env("ROS_DOMAIN_ID", domain.to_string())
        // The peer speaks as rmw_cyclonedds does: the node picks its service mapping by this.
        .env("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .env_remove("ROS_LOCALHOST_ONLY")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the node");
    let mut node = Killed(node);
    let pid = node.0.id();
    // The node's log, read as it comes so that a full pipe never blocks it.
    let mut err = node.0.stderr.take().unwrap();
    let log_reader = std::thread::spawn(move || {
        let mut log = String::new();
        let _ = err.read_to_string(&mut log);
        log
    });
    let peer = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peer/robot.py");
    let started = Instant::now();
    let mut child = Command::new("python3")
        .arg(&peer)
        .args(["--domain", &domain.to_string(), "--world", world])
        .args(["--timeout", "90", "--fault", fault])
        .args(match setup {
            Setup::Tf => vec!["--tf", "static"],
            Setup::NoTf => vec!["--tf", "none", "--params-check"],
            Setup::MapInNamespace => vec!["--tf", "map", "--ns", "/robot1"],
            Setup::SimTime => vec!["--tf", "static", "--sim-time"],
            Setup::FollowPath => vec!["--tf", "static", "--follow-path"],
        })
        // Cyclone on the loopback interface only, finding the node by unicast.
        .env("CYCLONEDDS_URI", CYCLONE_LOOPBACK)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run the peer");
    let mut stdout = String::new();
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        let Ok(line) = line else { break };
        if line == "FAULT" {
            let _ = Command::new("kill")
                .args(["-TERM", &pid.to_string()])
                .status();
        }
        stdout.push_str(&line);
        stdout.push('\n');
    }
    let out = child.wait_with_output().expect("the peer ends");
    // The node ends by itself after SIGTERM; otherwise it is stopped here.
    let node_exit = if fault == "sigterm" {
        let deadline = Instant::now() + std::time::Duration::from_secs(5);
        loop {
            if let Ok(Some(s)) = node.0.try_wait() {
                break Some(s);
            }
            if Instant::now() > deadline {
                break None;
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    } else {
        None
    };
    let _ = node.0.kill();
    let _ = node.0.wait();
    let log = log_reader.join().unwrap_or_default();
    let summary_line = stdout.lines().last().unwrap_or("").to_string();
    let summary: serde_json::Value = serde_json::from_str(&summary_line).unwrap_or_else(|_| {
        panic!(
            "the peer printed no summary after {:?}\nstdout:\n{stdout}\nstderr:\n{}\nnode log:\n{log}",
            started.elapsed(),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    assert!(
        out.status.success(),
        "{world} {fault}: {summary}\nnode log:\n{log}\npeer stderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{world} {fault}: {summary}");
    Scene {
        summary,
        log,
        node_exit,
    }
}

/// A DDS domain of its own for each test of each run, so that other runs on the machine do
/// not meet.
fn domain(offset: u16) -> u16 {
    let base = (std::process::id() % 100) as u16;
    100 + (base * 10 + offset) % 130
}

fn reached(s: &serde_json::Value) {
    assert_eq!(s["outcome"], "reached", "{s}");
    assert!(s["distance_to_goal_m"].as_f64().unwrap() < 0.6, "{s}");
}

/// The robot stopped within `limit` s of the fault (as the peer measured it on the
/// commands it received) and sent nothing but zero from 0.5 s after it (0.8 s for a silent clock)
/// until it ended.
fn stopped_within(s: &serde_json::Value, limit: f64) -> f64 {
    let t = s["first_zero_s"]
        .as_f64()
        .unwrap_or_else(|| panic!("no zero: {s}"));
    assert!(t <= limit, "zero after {t} s, more than {limit} s: {s}");
    assert_eq!(s["moving_during_fault"], 0, "{s}");
    t
}

#[test]
fn node_drives_cyclonedds_robot_to_a_goal_in_the_open() {
    if !peer_available() {
        return;
    }
    let Scene {
        summary: s, log, ..
    } = drive_in("open", "none", domain(0), Setup::NoTf);
    assert!(!log.contains("WARN"), "the node warned:\n{log}");
    assert!(
        log.contains("camera intrinsics from /camera_info: 160x120"),
        "{log}"
    );
    // The same line reached the peer on /rosout, under the node's logger name, at INFO.
    let on_rosout = s["rosout"].as_array().expect("the peer read /rosout");
    assert!(
        on_rosout.iter().any(|l| l["name"] == "vern"
            && l["level"] == 20
            && l["msg"]
                .as_str()
                .is_some_and(|m| m.contains("camera intrinsics from /camera_info"))),
        "{s}"
    );
    assert_eq!(s["most_lethal_cells"], 0, "nothing stands in the open: {s}");
    reached(&s);
    // ros2 param list/get/set over rmw_cyclonedds's service mapping: the goal's parameters
    // listed, a value got (an unknown name NOT_SET), a runtime parameter set and read back, and
    // one that is set at start only refused with its reason.
    let p = &s["params_check"];
    assert_eq!(
        p["listed"],
        serde_json::json!(["goal.max_distance_m", "goal.progress_m", "goal.timeout_s"]),
        "{s}"
    );
    assert_eq!(p["got"], serde_json::json!([[3, 30.0], [0, 0.0]]), "{s}");
    assert_eq!(p["set"][0][0], true, "{s}");
    assert_eq!(p["set"][1][0], false, "{s}");
    assert!(
        p["set"][1][1]
            .as_str()
            .is_some_and(|r| r.contains("start only")),
        "{s}"
    );
    assert_eq!(p["got_after"], serde_json::json!([[3, 45.0]]), "{s}");
    assert!(log.contains("parameters set: goal.timeout_s"), "{log}");
    // Driven, not teleported: the path is about the 5 m to the goal.
    let path = s["path_m"].as_f64().unwrap();
    assert!((4.3..7.0).contains(&path), "{s}");
}

#[test]
fn node_drives_cyclonedds_robot_through_a_gap_without_touching_the_wall() {
    if !peer_available() {
        return;
    }
    let Scene {
        summary: s, log, ..
    } = drive("gap", "none", domain(1));
    assert!(!log.contains("WARN"), "the node warned:\n{log}");
    reached(&s);
    assert!(s["min_clearance_m"].as_f64().unwrap() > 0.0, "{s}");
    // The wall was in the cost map the node published (lethal cells, 100).
    assert!(s["most_lethal_cells"].as_u64().unwrap() > 50, "{s}");
    // Past the wall, which stands 2.5-2.7 m ahead.
    assert!(s["pose"][0].as_f64().unwrap() > 2.7, "{s}");
}

#[test]
fn a_goal_in_map_through_tf_in_a_namespace_passes_the_gap_to_its_true_position() {
    if !peer_available() {
        return;
    }
    let Scene {
        summary: s, log, ..
    } = drive_in("gap", "none", domain(10), Setup::MapInNamespace);
    assert!(!log.contains("WARN"), "the node warned:\n{log}");
    // The goal came in map, 3.6 m and 0.6 rad away from odom, and was placed where it is.
    assert!(log.contains("in odom from"), "{log}");
    assert!(log.contains("in map"), "{log}");
    // The peer's topics are under /robot1 and the node found them: it reached the goal's true
    // position (the peer measures it in odom) through the gap.
    reached(&s);
    assert!(s["min_clearance_m"].as_f64().unwrap() > 0.0, "{s}");
    assert!(s["pose"][0].as_f64().unwrap() > 2.7, "{s}");
    // The lidar's mount came from /tf_static: turned 1 rad, a cloud read in the body frame
    // without it would put the wall beside the robot.
    assert!(s["most_lethal_cells"].as_u64().unwrap() > 50, "{s}");
    // The logger is named in the namespace, as rcl names it.
    let on_rosout = s["rosout"].as_array().expect("the peer read /rosout");
    assert!(on_rosout.iter().any(|l| l["name"] == "robot1.vern"), "{s}");
}

#[test]
fn with_use_sim_time_the_node_drives_by_the_simulators_clock() {
    if !peer_available() {
        return;
    }
    let Scene {
        summary: s, log, ..
    } = drive_in("open", "none", domain(11), Setup::SimTime);
    assert!(!log.contains("WARN"), "the node warned:\n{log}");
    reached(&s);
    // Every stamp is the simulator's, which starts at 1000 s: the wall clock's stamps would
    // have made every input 1.7e9 s stale, and the cost map is stamped in the same time.
    let t = s["costmap_stamp_s"].as_f64().expect("cost maps came");
    assert!((1000.0..1200.0).contains(&t), "{s}");
}

#[test]
fn a_simulator_clock_that_stops_stops_the_robot_which_goes_on_when_it_returns() {
    if !peer_available() {
        return;
    }
    let Scene { summary: s, .. } = drive_in("open", "clock", domain(12), Setup::SimTime);
    // No /clock for rates.stale_after_s (0.5 s) of wall time: zero, then a cycle.
    let t = stopped_within(&s, 0.8);
    assert!(
        t >= 0.4,
        "stopped before the clock could be called silent: {s}"
    );
    reached(&s);
}

#[test]
fn a_follow_path_goal_is_driven_through_the_gap_with_feedback_and_a_result() {
    if !peer_available() {
        return;
    }
    let Scene {
        summary: s, log, ..
    } = drive_in("gap", "none", domain(13), Setup::FollowPath);
    assert!(!log.contains("WARN"), "the node warned:\n{log}");
    reached(&s);
    assert!(s["min_clearance_m"].as_f64().unwrap() > 0.0, "{s}");
    let a = &s["action"];
    assert_eq!(a["accepted"], true, "{s}");
    // SUCCEEDED, no error code.
    assert_eq!(a["result_status"], 4, "{s}");
    assert_eq!(a["error_code"], 0, "{s}");
    // Feedback came every cycle of the walk, the distance along the path shrinking to the
    // goal tolerance.
    assert!(a["feedback"].as_u64().unwrap() > 20, "{s}");
    assert!(a["last_distance"].as_f64().unwrap() < 1.0, "{s}");
    // The goal's status array ended with it succeeded.
    assert_eq!(a["statuses"][0], 4, "{s}");
    // What RViz would show came: the guide path and the rollout in the body frame, and
    // marker arrays, each starting with a delete-all, with the wall's solids among them.
    let v = &s["viz"];
    assert!(v["marker_arrays"].as_u64().unwrap() > 5, "{s}");
    assert_eq!(v["starts_with_delete_all"], true, "{s}");
    assert!(v["guide_poses"].as_u64().unwrap() > 5, "{s}");
    assert!(v["rollout_poses"].as_u64().unwrap() > 5, "{s}");
    assert_eq!(v["frames"], serde_json::json!(["base_link"]), "{s}");
    assert!(log.contains("path of"), "{log}");
}

#[test]
fn a_follow_path_goal_canceled_through_the_action_stops_the_robot() {
    if !peer_available() {
        return;
    }
    let Scene { summary: s, .. } = drive_in("open", "cancel_action", domain(14), Setup::FollowPath);
    stopped_within(&s, 0.25);
    let a = &s["action"];
    assert_eq!(a["cancel_code"], 0, "{s}");
    assert_eq!(a["canceling"], 1, "{s}");
    assert_eq!(a["result_status"], 5, "{s}");
    assert!(s["moved_after_cancel_m"].as_f64().unwrap() < 0.05, "{s}");
}

#[test]
fn a_lidar_that_goes_empty_stops_the_robot_which_goes_on_when_it_returns() {
    if !peer_available() {
        return;
    }
    let Scene {
        summary: s, log, ..
    } = drive("open", "empty", domain(2));
    stopped_within(&s, 0.5);
    reached(&s);
    assert!(log.contains("holds no point"), "{log}");
}

#[test]
fn a_lidar_of_nan_points_stops_the_robot_which_goes_on_when_it_returns() {
    if !peer_available() {
        return;
    }
    let Scene {
        summary: s, log, ..
    } = drive("open", "nan", domain(3));
    stopped_within(&s, 0.5);
    reached(&s);
    assert!(
        log.contains("finite points, fewer than lidar.min_points"),
        "{log}"
    );
}

#[test]
fn clouds_stamped_2_s_behind_the_clock_stop_the_robot() {
    if !peer_available() {
        return;
    }
    let Scene { summary: s, .. } = drive("open", "lag", domain(4));
    stopped_within(&s, 0.5);
    reached(&s);
}

#[test]
fn a_goal_1_km_away_is_refused_and_the_robot_never_moves() {
    if !peer_available() {
        return;
    }
    let Scene {
        summary: s, log, ..
    } = drive("open", "far", domain(5));
    assert_eq!(s["outcome"], "refused", "{s}");
    assert_eq!(s["path_m"], 0.0, "{s}");
    assert!(log.contains("farther than goal.max_distance_m"), "{log}");
}

#[test]
fn a_cancel_mid_walk_stops_the_robot_for_good() {
    if !peer_available() {
        return;
    }
    let Scene { summary: s, .. } = drive("open", "cancel", domain(6));
    assert_eq!(s["outcome"], "canceled", "{s}");
    // One control period (0.1 s), and the peer's own loop and the wire.
    stopped_within(&s, 0.25);
    assert_eq!(s["moved_after_cancel_m"], 0.0, "{s}");
}

#[test]
fn the_stop_input_holds_the_robot_and_its_release_lets_it_go_on() {
    if !peer_available() {
        return;
    }
    let Scene { summary: s, .. } = drive("open", "stop", domain(7));
    stopped_within(&s, 0.25);
    reached(&s);
}

#[test]
fn two_camera_info_publishers_that_disagree_change_nothing() {
    if !peer_available() {
        return;
    }
    let Scene {
        summary: s, log, ..
    } = drive("gap", "camera_info", domain(8));
    reached(&s);
    assert!(s["min_clearance_m"].as_f64().unwrap() > 0.0, "{s}");
    assert!(
        log.contains("camera intrinsics from /camera_info: 160x120"),
        "{log}"
    );
    assert!(log.contains("latched"), "{log}");
    assert!(!log.contains("replaced the latched"), "{log}");
    // The disagreement is warned of, at most once every logs.repeat_s (10 s).
    let warned = log.matches("differ from the latched").count();
    let seconds = s["time_s"].as_f64().unwrap();
    assert!(
        warned >= 1 && warned as f64 <= seconds / 10.0 + 1.0,
        "{warned}:\n{log}"
    );
}

#[test]
fn sigterm_mid_walk_leaves_zero_as_the_last_command() {
    if !peer_available() {
        return;
    }
    let scene = drive("open", "sigterm", domain(9));
    let s = &scene.summary;
    assert_eq!(s["outcome"], "stopped", "{s}");
    assert_eq!(s["last_command"], serde_json::json!([0.0, 0.0, 0.0]), "{s}");
    assert!(s["first_zero_s"].as_f64().is_some(), "{s}");
    assert!(
        scene.node_exit.is_some_and(|e| e.success()),
        "{:?}",
        scene.node_exit
    );
    assert!(
        scene.log.contains("the last command sent was zero"),
        "{}",
        scene.log
    );
}
