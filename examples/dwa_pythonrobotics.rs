//! PythonRobotics' DWA scenario run closed loop by our planner, configured to score as that
//! planner does: its sampling (v every 0.01 m/s, yaw rate every 0.1 deg/s over the window), its
//! three cost terms (0.15 x heading, 1.0 x (1 - v), 1.0 / clearance) without normalisation, its
//! stall rule, its tie rule (later samples win). Its obstacle points are rasterised into an
//! egocentric cost map every cycle (10 m x 10 m at 5 cm), which is what our planner reads.
//!
//! Prints one JSON object:
//! `{"first_command": [v, w], "cycles_to_goal": N, "reached": bool, "collided": bool,
//! "cycle_ms_median": t}` (`cycle_ms_median`: the planner's cycle, rasterisation excluded).
//!
//! ```text
//! cargo run --release --example dwa_pythonrobotics
//! ```

use std::f64::consts::PI;
use std::time::Instant;

use vern_core::{Grid, GridGeometry, LocalPlanner, Odom, Plan, PlanRequest, Point2, Pose2, Twist2};
use vern_planner::{Critic, DwaConfig, DwaPlanner, Footprint, Sampling, StallRule, WeightedCritic};

const OBSTACLES: [(f64, f64); 15] = [
    (-1.0, -1.0),
    (0.0, 2.0),
    (4.0, 2.0),
    (5.0, 4.0),
    (5.0, 5.0),
    (5.0, 6.0),
    (5.0, 9.0),
    (8.0, 9.0),
    (7.0, 9.0),
    (8.0, 10.0),
    (9.0, 11.0),
    (12.0, 13.0),
    (12.0, 12.0),
    (15.0, 15.0),
    (13.0, 13.0),
];
const ROBOT_RADIUS: f64 = 1.0;

/// PythonRobotics' configuration, in our terms.
fn peer_config() -> DwaConfig {
    let max_yaw_accel = 40.0 * PI / 180.0;
    DwaConfig {
        v_min: -0.5,
        v_max: 1.0,
        w_max: 40.0 * PI / 180.0,
        acc_v: 0.2,
        acc_w: max_yaw_accel,
        // It has no braking rule: a deceleration this large never forbids a sample.
        brake_accel: 1e6,
        control_period: 0.1,
        dt: 0.1,
        sim_time: 3.0,
        // The start state, then one state per step while the elapsed time is <= 3.0 s.
        rollout_steps: Some(31),
        sampling: Sampling::Resolution {
            v: 0.01,
            w: 0.1 * PI / 180.0,
            vy: 0.01,
        },
        footprint: Footprint::circle(ROBOT_RADIUS),
        // It checks the robot radius alone.
        safety_margin: 0.0,
        critics: vec![
            WeightedCritic::new(Critic::Heading, 0.15),
            WeightedCritic::new(Critic::Velocity, 1.0),
            WeightedCritic::new(Critic::Clearance, 1.0),
        ],
        normalize: false,
        lethal_threshold: 50.0,
        cautious_threshold: f32::INFINITY,
        stall: Some(StallRule {
            speed_below: 0.001,
            yaw_rate: -max_yaw_accel,
        }),
        prefer_later_ties: true,
        ..DwaConfig::default()
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut planner = DwaPlanner::new(peer_config())?;
    let geometry = GridGeometry::centered(200, 200, 0.05)?;
    let mut costmap = Grid::new(geometry, 0.0f32);
    let goal: Point2<Odom> = Point2::new(10.0, 10.0);
    let mut pose: Pose2<Odom> = Pose2::new(0.0, 0.0, PI / 8.0);
    let mut velocity = Twist2::ZERO;
    let mut first_command = None;
    let mut times = Vec::new();
    let (mut reached, mut collided, mut cycles) = (false, false, 0usize);
    for cycle in 1..=5000 {
        // Rasterise the obstacle points into the egocentric map.
        costmap.fill(0.0);
        let to_c = pose.frame_to_costmap();
        for &(x, y) in &OBSTACLES {
            let p = to_c.apply(Point2::new(x, y));
            if let Some(cell) = geometry.cell_of(p.coords()) {
                if let Some(v) = costmap.get_mut(cell) {
                    *v = 100.0;
                }
            }
        }
        let req = PlanRequest {
            costmap: &costmap,
            goal: to_c.apply(goal),
            velocity,
            regions: &[],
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
        let yaw = pose.yaw + cmd.wz * 0.1;
        pose = Pose2::new(
            pose.x + cmd.vx * yaw.cos() * 0.1,
            pose.y + cmd.vx * yaw.sin() * 0.1,
            yaw,
        );
        velocity = cmd;
        collided |= OBSTACLES
            .iter()
            .any(|&(x, y)| (pose.x - x).hypot(pose.y - y) <= ROBOT_RADIUS);
        if pose.position().distance(goal) <= ROBOT_RADIUS {
            reached = true;
            cycles = cycle;
            break;
        }
    }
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
