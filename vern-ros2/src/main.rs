//! `vern-ros2`: the VERN node. `--help` lists every parameter with its default.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use clap::{CommandFactory, FromArgMatches, Parser};
use vern_ros2::controller::{Level, LogLine};
use vern_ros2::node::{VernNode, domain_id};
use vern_ros2::params::Params;
use vern_ros2::ros_args::RosArgs;

/// VERN on ROS 2: subscribes a lidar cloud, a camera image, odometry and TF (the sensors'
/// mounts, `map -> odom`), drives to the goal given on `goal_pose` in any frame TF connects to
/// odom, publishes `cmd_vel`, the cost map and a status line. Needs no ROS
/// install; `ROS_DOMAIN_ID` picks the DDS domain. Takes ROS's own arguments after
/// `--ros-args` (`-r __node:=`, `-r __ns:=`, `-r from:=to`, `-p name:=value`,
/// `--params-file FILE` in the `node_name: ros__parameters:` layout), as launch files pass
/// them; they are laid over `--params`.
#[derive(Parser, Debug)]
#[command(name = "vern-ros2", version)]
struct Cli {
    /// A YAML parameters file laid over the defaults (it names only what it changes; the
    /// defaults are listed below).
    #[arg(long, value_name = "FILE.yaml")]
    params: Option<PathBuf>,
    /// Print every parameter (the defaults with --params laid over them) as YAML, and exit.
    #[arg(long)]
    print_params: bool,
    /// With --print-params: in the layout of ROS parameter files (`/**: ros__parameters:`),
    /// for `--ros-args --params-file` and launch files.
    #[arg(long, requires = "print_params")]
    ros_layout: bool,
    /// Stop after this many seconds (default: run until Ctrl-C or SIGTERM).
    #[arg(long, value_name = "SECONDS")]
    duration: Option<f64>,
}

fn log(line: LogLine) {
    let level = match line.level {
        Level::Info => "INFO",
        Level::Warn => "WARN",
    };
    eprintln!("[{level}] [vern] {}", line.text);
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let defaults = Params::default().to_yaml();
    let command = Cli::command().after_long_help(format!(
        "Parameters (every field of --params, with its default):\n\n{defaults}"
    ));
    // ROS's own arguments (`--ros-args ... --`, as `ros2 run` and launch files pass them)
    // first; the rest are ours.
    let (ours, ros) = RosArgs::split(std::env::args())?;
    let cli = Cli::from_arg_matches(&command.get_matches_from(ours))?;
    let params = ros.apply(cli.params.as_deref())?;
    if cli.print_params {
        if cli.ros_layout {
            print!("{}", params.to_ros_yaml());
        } else {
            print!("{}", params.to_yaml());
        }
        return Ok(());
    }
    let duration = match cli.duration {
        Some(s) if s.is_finite() && s > 0.0 => Some(Duration::from_secs_f64(s)),
        Some(s) => return Err(format!("--duration {s}: must be finite and positive").into()),
        None => None,
    };
    let domain = domain_id()?;
    let mut node = VernNode::new_with_log(params, domain, &mut log)?;
    let p = node.controller().params();
    let t = p.resolved_topics();
    log(LogLine {
        level: Level::Info,
        text: format!(
            "domain {domain}; in {} {} {} {} {} {} {} {} {}; out {} {} {}; {} Hz",
            t.points,
            t.image,
            t.camera_info,
            t.odom,
            t.goal,
            t.cancel,
            t.stop,
            t.tf,
            t.tf_static,
            t.cmd_vel,
            t.costmap,
            t.status,
            p.rates.control_hz
        ),
    });
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    // Ctrl-C and SIGTERM send zero at once, from the handler's thread, whatever the loop is
    // doing; the loop then ends and sends zero again.
    let gate = node.gate();
    ctrlc::set_handler(move || {
        flag.store(true, Ordering::Relaxed);
        let _ = gate.close();
    })?;
    node.run(&stop, duration, &mut log)?;
    log(LogLine {
        level: Level::Info,
        text: "stopped; the last command sent was zero".into(),
    });
    Ok(())
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // clap's own errors and --help print themselves with their exit codes.
            if let Some(c) = e.downcast_ref::<clap::Error>() {
                c.exit();
            }
            eprintln!("vern-ros2: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
