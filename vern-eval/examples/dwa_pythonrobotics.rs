//! PythonRobotics' DWA scenario run closed loop by our planner, configured to score as that
//! planner does: its sampling (v every 0.01 m/s, yaw rate every 0.1 deg/s over the window), its
//! three cost terms (0.15 x heading, 1.0 x (1 - v), 1.0 / clearance) without normalisation, its
//! stall rule, its tie rule (later samples win). Its obstacle points are rasterised into an
//! egocentric cost map every cycle (10 m x 10 m at 5 cm), which is what our planner reads.
//!
//! Writes the run from above to `out/dwa_pythonrobotics/trajectory.png` (`--out DIR`) and prints one JSON
//! object:
//! `{"first_command": [v, w], "cycles_to_goal": N, "reached": bool, "collided": bool,
//! "cycle_ms_median": t}` (`cycle_ms_median`: the planner's cycle, rasterisation excluded).
//!
//! ```text
//! cargo run --release -p vern-eval --example dwa_pythonrobotics
//! ```

use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use vern_core::{Grid, GridGeometry, LocalPlanner, Odom, Plan, PlanRequest, Point2, Pose2, Twist2};
use vern_eval::pythonrobotics::PYTHONROBOTICS_OBSTACLES;
use vern_planner::{DwaConfig, DwaPlanner};

const OBSTACLES: [(f64, f64); 15] = PYTHONROBOTICS_OBSTACLES;
const ROBOT_RADIUS: f64 = 1.0;
/// The obstacle points are rasterised as cells of 100 on free ground: any threshold up to 100
/// makes them lethal and nothing else.
const PEER_LETHAL: f32 = 50.0;

/// PythonRobotics' DWA scenario driven closed loop by our planner in the peer's configuration;
/// prints one JSON line and draws the run.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Where the picture goes (OUT/trajectory.png).
    #[arg(long, value_name = "DIR", default_value = "out/dwa_pythonrobotics")]
    out: PathBuf,
}

fn main() -> ExitCode {
    vern_eval::cli::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let mut planner = DwaPlanner::new(DwaConfig::pythonrobotics(), vern_core::Body::circle(1.0))?;
    let geometry = GridGeometry::centered(200, 200, 0.05)?;
    let mut costmap = Grid::new(geometry, 0.0f32);
    let goal: Point2<Odom> = Point2::new(10.0, 10.0);
    let mut pose: Pose2<Odom> = Pose2::new(0.0, 0.0, PI / 8.0);
    let mut velocity = Twist2::ZERO;
    let mut first_command = None;
    let mut times = Vec::new();
    let mut path = vec![pose];
    let (mut reached, mut collided, mut cycles) = (false, false, 0usize);
    for cycle in 1..=5000 {
        // Rasterise the obstacle points into the egocentric map.
        costmap.fill(0.0);
        let to_c = pose.frame_to_costmap();
        for &(x, y) in &OBSTACLES {
            let p = to_c.apply(Point2::new(x, y));
            if let Some(cell) = geometry.cell_of(p.coords())
                && let Some(v) = costmap.get_mut(cell)
            {
                *v = 100.0;
            }
        }
        let req = PlanRequest {
            costmap: &costmap,
            lethal_threshold: PEER_LETHAL,
            goal: to_c.apply(goal),
            velocity,
            regions: &[],
            path: &[],
            speed_limit: None,
            distance: None,
        };
        let t0 = Instant::now();
        let plan = planner.plan(&req)?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        let cmd = match plan {
            Plan::Move(cmd) => cmd.twist,
            Plan::Frozen(f) => return Err(format!("frozen at cycle {cycle}: {f:?}").into()),
        };
        first_command.get_or_insert([cmd.vx, cmd.wz]);
        // The peer's motion: turn first, then move; the robot takes the command exactly.
        pose = pose.moved_by(cmd, 0.1);
        velocity = cmd;
        path.push(pose);
        collided |= OBSTACLES
            .iter()
            .any(|&(x, y)| (pose.x - x).hypot(pose.y - y) <= ROBOT_RADIUS);
        if pose.position().distance(goal) <= ROBOT_RADIUS {
            reached = true;
            cycles = cycle;
            break;
        }
    }
    draw(&path, goal, &args.out)?;
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let [v, w] = first_command.unwrap_or([0.0, 0.0]);
    println!(
        "{{\"first_command\": [{v:.6}, {w:.6}], \"cycles_to_goal\": {}, \"reached\": {reached}, \"collided\": {collided}, \"cycle_ms_median\": {median:.4}}}",
        if reached {
            cycles.to_string()
        } else {
            "null".into()
        }
    );
    Ok(())
}

/// The scenario from above, to `out/trajectory.png`: obstacles in red with the robot's radius
/// as a ring, the path in blue, the goal in green.
fn draw(
    path: &[Pose2<Odom>],
    goal: Point2<Odom>,
    out: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    use vern_costmap::{ColorScale, Picture};
    let world = GridGeometry::new(180, 180, 0.1, nalgebra::Point2::new(-2.0, -2.0))?;
    let mut pic = Picture::from_layer(&Grid::new(world, 0.0f32), 100.0, &ColorScale::default(), 3);
    for &(x, y) in &OBSTACLES {
        pic.mark(nalgebra::Point2::new(x, y), ROBOT_RADIUS, [250, 215, 205]);
    }
    for &(x, y) in &OBSTACLES {
        pic.mark(nalgebra::Point2::new(x, y), 0.15, [200, 30, 30]);
    }
    for p in path {
        pic.mark(nalgebra::Point2::new(p.x, p.y), 0.05, [40, 90, 220]);
    }
    pic.mark(goal.coords(), 0.2, [30, 160, 60]);
    std::fs::create_dir_all(out)?;
    pic.save(out.join("trajectory.png"))?;
    Ok(())
}
