//! The progress monitor's phenomena, and its memory bound over a million updates.

mod common;

use common::obs;
use vern_core::*;
use vern_recovery::*;

fn monitor() -> ProgressMonitor {
    ProgressMonitor::new(MonitorConfig::default()).unwrap()
}

#[test]
fn walking_is_no_phenomenon() {
    let mut m = monitor();
    for k in 0..200 {
        let p = Pose2::new(k as f64 * 0.05, 0.0, 0.0);
        assert_eq!(
            m.update(&obs(k as f64 * 0.1, p, Twist2::unicycle(0.5, 0.0))),
            None
        );
    }
}

#[test]
fn planner_frozen_for_a_quarter_second_is_freezing_and_collision_is_reported() {
    let mut m = monitor();
    let mut o = obs(0.0, Pose2::default(), Twist2::ZERO);
    o.frozen = true;
    // Empty windows for 0.0, 0.1, 0.2 s: a robot braking for a newly seen obstacle.
    for k in 0..3 {
        o.time = k as f64 * 0.1;
        assert_eq!(m.update(&o), None, "at {} s", o.time);
    }
    o.time = 0.3;
    assert_eq!(m.update(&o), Some(Phenomenon::Freezing));
    o.time = 0.4;
    o.collided = true;
    assert_eq!(m.update(&o), Some(Phenomenon::Collision));
}

#[test]
fn an_admissible_cycle_restarts_the_frozen_count() {
    let mut m = monitor();
    for k in 0..20 {
        let mut o = obs(
            k as f64 * 0.1,
            Pose2::new(k as f64 * 0.05, 0.0, 0.0),
            Twist2::ZERO,
        );
        // Frozen on two cycles of every three: never 0.25 s in a row.
        o.frozen = k % 3 != 2;
        assert_eq!(m.update(&o), None, "at cycle {k}");
    }
}

#[test]
fn frozen_for_zero_reports_the_first_empty_cycle() {
    let cfg = MonitorConfig {
        frozen_for: 0.0,
        ..MonitorConfig::default()
    };
    let mut m = ProgressMonitor::new(cfg).unwrap();
    let mut o = obs(0.0, Pose2::default(), Twist2::ZERO);
    o.frozen = true;
    assert_eq!(m.update(&o), Some(Phenomenon::Freezing));
    let bad = MonitorConfig {
        frozen_for: -1.0,
        ..MonitorConfig::default()
    };
    assert!(ProgressMonitor::new(bad).is_err());
}

#[test]
fn oscillating_for_five_seconds_is_freezing() {
    let mut m = monitor();
    let mut first = None;
    for k in 0..80 {
        // Back and forth by 0.4 m, turning, never getting anywhere.
        let x = 0.2 * ((k as f64) * 0.5).sin();
        let p = Pose2::new(x, 0.0, 0.3 * (k as f64 * 0.7).sin());
        if let Some(ph) = m.update(&obs(k as f64 * 0.1, p, Twist2::unicycle(0.3, 0.2))) {
            first.get_or_insert((k, ph));
        }
    }
    let (k, ph) = first.expect("detected");
    assert_eq!(ph, Phenomenon::Freezing);
    // Not before the 5 s window is full.
    assert!(k >= 50, "{k}");
}

#[test]
fn slow_progress_is_not_freezing() {
    let mut m = monitor();
    for k in 0..200 {
        let p = Pose2::new(k as f64 * 0.01, 0.0, 0.0); // 0.1 m/s: 0.5 m in 5 s
        assert_eq!(
            m.update(&obs(k as f64 * 0.1, p, Twist2::unicycle(0.1, 0.0))),
            None
        );
    }
}

#[test]
fn entrapment_needs_commands_and_no_motion_for_the_window() {
    let mut m = monitor();
    let p = Pose2::new(1.0, 1.0, 0.0);
    // Standing still with zero commands for 1.4 s: nothing.
    for k in 0..14 {
        assert_eq!(m.update(&obs(k as f64 * 0.1, p, Twist2::ZERO)), None);
    }
    // Commanded, not moving: entrapment once the 1 s window holds only such samples.
    let mut hit = None;
    for k in 14..50 {
        if let Some(ph) = m.update(&obs(k as f64 * 0.1, p, Twist2::new(0.0, 0.3, 0.0))) {
            hit.get_or_insert((k, ph));
        }
    }
    let (k, ph) = hit.unwrap();
    assert_eq!(ph, Phenomenon::Entrapment);
    assert!((24..=26).contains(&k), "{k}");
}

#[test]
fn bad_odometry_is_skipped_and_jumps_restart() {
    let mut m = monitor();
    m.update(&obs(0.0, Pose2::default(), Twist2::ZERO));
    m.update(&obs(0.1, Pose2::new(f64::NAN, 0.0, 0.0), Twist2::ZERO));
    m.update(&obs(f64::INFINITY, Pose2::default(), Twist2::ZERO));
    m.update(&obs(-0.5, Pose2::default(), Twist2::ZERO)); // back in time
    assert_eq!(m.skipped(), 3);
    m.update(&obs(0.2, Pose2::new(50.0, 0.0, 0.0), Twist2::ZERO));
    assert_eq!(m.restarts(), 1);
    assert_eq!(m.len(), 1);
}

#[test]
fn memory_stays_bounded_over_a_million_updates() {
    let mut chain = RecoveryChain::standard();
    let mut rng = vern_core_rng(17);
    let (mut x, mut y) = (0.0f64, 0.0f64);
    let mut max_monitor = 0;
    for k in 0..1_000_000u64 {
        // A random walk, caught now and then.
        let caught = k % 5000 > 4960;
        if !caught {
            x += 0.05 * (rng() - 0.5);
            y += 0.05 * (rng() - 0.5);
        }
        chain.observe(&obs(
            k as f64 * 0.1,
            Pose2::new(x, y, 0.0),
            Twist2::unicycle(0.4, 0.0),
        ));
        max_monitor = max_monitor.max(chain.monitor().len());
    }
    let cfg = *chain.memory().config();
    assert!(chain.memory().safe_points().count() <= cfg.safe_capacity);
    assert!(chain.memory().unsafe_spots().len() <= cfg.unsafe_capacity);
    // 5 s of history at 10 Hz, plus the one before the window.
    assert!(max_monitor <= 52, "{max_monitor}");
    assert!(!chain.memory().unsafe_spots().is_empty());
}

/// A small deterministic generator in [0, 1).
fn vern_core_rng(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn a_robot_told_to_walk_that_only_turns_is_entrapped() {
    // Told to walk at 1 m/s while turning; its position stays put and its heading turns
    // 0.012 rad a cycle, far more than `trap_rotation` over the window.
    let mut m = monitor();
    let mut hit = None;
    for k in 0..40 {
        let p = Pose2::new(1.0, 1.0, 0.012 * k as f64);
        if let Some(ph) = m.update(&obs(k as f64 * 0.1, p, Twist2::unicycle(1.0, 0.12))) {
            hit.get_or_insert((k, ph));
        }
    }
    let (k, ph) = hit.unwrap();
    assert_eq!(ph, Phenomenon::Entrapment);
    assert!((9..=11).contains(&k), "{k}");
    // Turning on the spot as told is not entrapment.
    let mut m = monitor();
    for k in 0..40 {
        let p = Pose2::new(1.0, 1.0, 0.03 * k as f64);
        assert_eq!(
            m.update(&obs(k as f64 * 0.1, p, Twist2::unicycle(0.0, 0.3))),
            None
        );
    }
}

#[test]
fn a_robot_caught_then_stopped_then_turning_is_entrapped() {
    // Caught at 1 m/s for 0.7 s, then a frozen cycle (a stop), then told to turn on the spot
    // while its held body turns 0.02 rad a cycle: no command of the window excuses the
    // 0.7 m it was told to walk and did not.
    let mut m = monitor();
    let mut hit = None;
    for k in 0..30 {
        let command = match k {
            0..=6 => Twist2::unicycle(1.0, 0.0),
            7 => Twist2::ZERO,
            _ => Twist2::unicycle(0.0, 0.3),
        };
        let yaw = if k > 7 { 0.02 * (k - 7) as f64 } else { 0.0 };
        if let Some(ph) = m.update(&obs(k as f64 * 0.1, Pose2::new(1.0, 1.0, yaw), command)) {
            hit.get_or_insert((k, ph));
        }
    }
    let (k, ph) = hit.expect("detected");
    assert_eq!(ph, Phenomenon::Entrapment);
    assert!((10..=11).contains(&k), "{k}");
    // A robot that walks, brakes to a stop and turns as told is not caught.
    let mut m = monitor();
    let mut x = 0.0;
    for k in 0..30 {
        let (command, v) = match k {
            0..=6 => (Twist2::unicycle(1.0, 0.0), 1.0),
            7..=9 => (Twist2::ZERO, 1.0 - 0.3 * (k - 6) as f64),
            _ => (Twist2::unicycle(0.0, 0.3), 0.0),
        };
        x += 0.1 * v;
        let yaw = if k > 9 { 0.03 * (k - 9) as f64 } else { 0.0 };
        assert_eq!(
            m.update(&obs(k as f64 * 0.1, Pose2::new(x, 1.0, yaw), command)),
            None,
            "cycle {k}"
        );
    }
}

#[test]
fn a_robot_that_creeps_at_a_tenth_of_its_pace_is_entrapped() {
    // Told to walk at 1 m/s, it creeps 1 cm a cycle (0.1 m/s) as it turns: more than
    // `trap_motion` over the window, yet a tenth of the distance asked for.
    let mut m = monitor();
    let mut hit = None;
    for k in 0..40 {
        let p = Pose2::new(1.0, 1.0 + 0.01 * k as f64, 0.005 * k as f64);
        if let Some(ph) = m.update(&obs(k as f64 * 0.1, p, Twist2::unicycle(1.0, 0.05))) {
            hit.get_or_insert((k, ph));
        }
    }
    let (k, ph) = hit.expect("detected");
    assert_eq!(ph, Phenomenon::Entrapment);
    assert!((9..=11).contains(&k), "{k}");
    // Slowed to a third of its pace by tall dense grass, it walks on.
    let mut m = monitor();
    for k in 0..40 {
        let p = Pose2::new(1.0 + 0.033 * k as f64, 1.0, 0.0);
        assert_eq!(
            m.update(&obs(k as f64 * 0.1, p, Twist2::unicycle(1.0, 0.0))),
            None,
            "cycle {k}"
        );
    }
}

#[test]
fn huge_capacities_are_invalid_config_not_a_panic() {
    let e = ProgressMonitor::new(MonitorConfig {
        capacity: usize::MAX,
        ..MonitorConfig::default()
    })
    .unwrap_err();
    assert!(
        matches!(&e, RecoveryError::InvalidConfig(v) if v.field == "capacity"),
        "{e}"
    );
    for (safe, unsafe_) in [(usize::MAX, 64), (1000, usize::MAX)] {
        let e = SafeMemory::new(MemoryConfig {
            safe_capacity: safe,
            unsafe_capacity: unsafe_,
            ..MemoryConfig::default()
        })
        .unwrap_err();
        assert!(matches!(e, RecoveryError::InvalidConfig(_)), "{e}");
    }
    assert!(
        ProgressMonitor::new(MonitorConfig {
            capacity: MonitorConfig::MAX_CAPACITY,
            ..MonitorConfig::default()
        })
        .is_ok()
    );
}

#[test]
fn a_planner_that_stands_nudging_is_freezing_within_the_standing_window() {
    // The planner alternates 6 cm/s and nothing, turning by a few hundredths of a radian: its
    // body is asked for under 5 cm/s on average, and it is freezing once 2.5 s of that are
    // in the history, long before the paper's 5 s window. The paper's tests alone see nothing
    // by then.
    let mut m = monitor();
    let mut paper = ProgressMonitor::new(MonitorConfig::paper()).unwrap();
    let mut first = None;
    for k in 0..40 {
        let cmd = if k % 2 == 0 {
            Twist2::unicycle(0.06, -0.03)
        } else {
            Twist2::ZERO
        };
        let p = Pose2::new(k as f64 * 0.003, 0.0, 0.0);
        if let Some(ph) = m.update(&obs(k as f64 * 0.1, p, cmd)) {
            first.get_or_insert((k, ph));
        }
        assert_eq!(
            paper.update(&obs(k as f64 * 0.1, p, cmd)),
            None,
            "cycle {k}"
        );
    }
    let (k, ph) = first.expect("detected");
    assert_eq!(ph, Phenomenon::Freezing);
    assert_eq!(k, 25, "the first cycle with 2.5 s of history");
}

#[test]
fn walking_slowly_or_turning_in_place_is_not_standing() {
    // 0.1 m/s through dense grass whose legs make 4 cm/s of it, and a turn in place at
    // 0.3 rad/s: the planner asks for motion, so neither is standing.
    let mut slow = monitor();
    let mut turning = monitor();
    for k in 0..45 {
        let t = k as f64 * 0.1;
        let p = Pose2::new(k as f64 * 0.004, 0.0, 0.0);
        assert_eq!(
            slow.update(&obs(t, p, Twist2::unicycle(0.1, 0.0))),
            None,
            "{k}"
        );
        let q = Pose2::new(0.0, 0.0, 0.03 * k as f64);
        assert_eq!(
            turning.update(&obs(t, q, Twist2::unicycle(0.0, 0.3))),
            None,
            "{k}"
        );
    }
    let bad = MonitorConfig {
        stand_window: Some(0.0),
        ..MonitorConfig::default()
    };
    assert!(ProgressMonitor::new(bad).is_err());
}
