//! Sample counts and limits of the dynamic window at several control rates, as Nav2's twist
//! generator tests check them.

use vern_core::{Body, Grid, GridGeometry, PlanRequest, Point2, Twist2};
use vern_planner::{DwaConfig, DynamicWindow, Form, Sampling};

#[test]
fn count_sampling_at_several_control_rates() {
    for period in [0.02, 0.05, 0.1, 0.2, 0.5] {
        for current in [
            Twist2::ZERO,
            Twist2::unicycle(0.5, 0.3),
            Twist2::unicycle(1.0, -1.0),
        ] {
            let cfg = DwaConfig {
                control_period: period,
                ..DwaConfig::default()
            };
            let w = DynamicWindow::new(&cfg, current, 1.0);
            let mut samples = Vec::new();
            w.samples(&cfg, &mut samples);
            assert_eq!(samples.len(), 11 * 21, "period {period}");
            // The window: V_s ∩ [v - a T, v + a T].
            let expect_lo = (current.vx - cfg.acc_v * period).max(cfg.v_min);
            let expect_hi = (current.vx + cfg.acc_v * period).min(cfg.v_max);
            assert!((w.v.lo - expect_lo).abs() < 1e-12 && (w.v.hi - expect_hi).abs() < 1e-12);
            let expect_wlo = (current.wz - cfg.acc_w * period).max(-cfg.w_max);
            let expect_whi = (current.wz + cfg.acc_w * period).min(cfg.w_max);
            assert!((w.w.lo - expect_wlo).abs() < 1e-12 && (w.w.hi - expect_whi).abs() < 1e-12);
            for s in &samples {
                assert!(w.v.contains(s.vx) && w.w.contains(s.wz) && s.vy == 0.0);
                assert!(s.vx >= cfg.v_min - 1e-12 && s.vx <= cfg.v_max + 1e-12);
                assert!(s.wz.abs() <= cfg.w_max + 1e-12);
            }
            // Both edges are sampled.
            assert!(samples.iter().any(|s| (s.vx - w.v.lo).abs() < 1e-12));
            assert!(samples.iter().any(|s| (s.vx - w.v.hi).abs() < 1e-12));
        }
    }
}

#[test]
fn holonomic_sampling_counts_three_axes() {
    let cfg = DwaConfig::spot_holonomic();
    let w = DynamicWindow::new(&cfg, Twist2::new(0.2, -0.1, 0.0), 1.0);
    let mut samples = Vec::new();
    w.samples(&cfg, &mut samples);
    assert_eq!(samples.len(), 11 * 21 * 11);
    assert!(
        samples
            .iter()
            .all(|s| w.vy.contains(s.vy) && s.vy.abs() <= cfg.vy_max + 1e-12)
    );
    assert!(samples.iter().any(|s| s.vy < 0.0) && samples.iter().any(|s| s.vy > -0.1));
}

#[test]
fn resolution_sampling_counts_as_arange() {
    // PythonRobotics from rest: 5 speeds x 80 yaw rates.
    let pi = std::f64::consts::PI;
    let cfg = DwaConfig {
        v_min: -0.5,
        v_max: 1.0,
        w_max: 40.0 * pi / 180.0,
        acc_v: 0.2,
        acc_w: 40.0 * pi / 180.0,
        sampling: Sampling::Resolution {
            v: 0.01,
            w: 0.1 * pi / 180.0,
            vy: 0.01,
        },
        ..DwaConfig::default()
    };
    let w = DynamicWindow::new(&cfg, Twist2::ZERO, 1.0);
    let mut samples = Vec::new();
    w.samples(&cfg, &mut samples);
    assert_eq!(samples.len(), 400);
    // Lower edges included, upper edges excluded (up to arange's rounding).
    assert!((samples[0].vx - w.v.lo).abs() < 1e-12 && (samples[0].wz - w.w.lo).abs() < 1e-12);
    assert!(
        samples
            .iter()
            .all(|s| s.vx < w.v.hi + 1e-9 && s.wz < w.w.hi)
    );
}

#[test]
fn cautious_scale_shrinks_the_velocity_space() {
    let cfg = DwaConfig {
        form: Form::Holonomic,
        ..DwaConfig::default()
    };
    let w = DynamicWindow::new(&cfg, Twist2::new(0.35, 0.15, 0.35), 0.4);
    assert!(
        (w.v.hi - 0.4).abs() < 1e-12
            && (w.w.hi - 0.4).abs() < 1e-12
            && (w.vy.hi - 0.2).abs() < 1e-12
    );
    // Out of reach: going 1 m/s with V_s scaled to 0.3 m/s, the robot brakes as hard as it may.
    let w = DynamicWindow::new(&cfg, Twist2::unicycle(1.0, 0.0), 0.3);
    assert!((w.v.lo - 0.9).abs() < 1e-12 && (w.v.hi - 0.9).abs() < 1e-12);
}

#[test]
fn invalid_configs_name_their_field() {
    let cases: Vec<(DwaConfig, &str)> = vec![
        (
            DwaConfig {
                v_max: -1.0,
                ..DwaConfig::default()
            },
            "v_max",
        ),
        (
            DwaConfig {
                v_min: 2.0,
                ..DwaConfig::default()
            },
            "v_min",
        ),
        (
            DwaConfig {
                acc_w: f64::NAN,
                ..DwaConfig::default()
            },
            "acc_w",
        ),
        (
            DwaConfig {
                dt: 3.0,
                ..DwaConfig::default()
            },
            "dt",
        ),
        (
            DwaConfig {
                critics: vec![],
                ..DwaConfig::default()
            },
            "critics",
        ),
        (
            DwaConfig {
                cautious_floor: 0.0,
                ..DwaConfig::default()
            },
            "cautious_floor",
        ),
        (
            DwaConfig {
                sampling: Sampling::Count { v: 0, w: 3, vy: 1 },
                ..DwaConfig::default()
            },
            "sampling.v",
        ),
        (
            DwaConfig {
                sampling: Sampling::Count {
                    v: 2000,
                    w: 2000,
                    vy: 1,
                },
                ..DwaConfig::default()
            },
            "sampling",
        ),
    ];
    let flat = Body {
        footprint: vern_core::Footprint::rect(0.0, 1.0),
        ..Body::spot()
    };
    let bodies = [(DwaConfig::default(), flat, "footprint.length")];
    let cases = cases
        .into_iter()
        .map(|(cfg, field)| (cfg, Body::spot(), field));
    for (cfg, body, field) in cases.chain(bodies) {
        let e = vern_planner::DwaPlanner::new(cfg, body).unwrap_err();
        assert!(
            matches!(e, vern_planner::PlannerError::InvalidConfig(vern_core::ConfigViolation { field: f, .. }) if f == field),
            "{e}"
        );
    }
}

#[test]
fn a_request_whose_lethal_threshold_is_nan_or_not_positive_is_refused() {
    let map = Grid::new(GridGeometry::centered(40, 40, 0.05).unwrap(), 0.0f32);
    let mut planner = vern_planner::DwaPlanner::new(DwaConfig::default(), Body::spot()).unwrap();
    for bad in [f32::NAN, 0.0, -1.0] {
        let req = PlanRequest {
            costmap: &map,
            lethal_threshold: bad,
            goal: Point2::new(1.0, 0.0),
            velocity: Twist2::ZERO,
            regions: &[],
            path: &[],
            speed_limit: None,
            distance: None,
        };
        let e = planner.plan_cycle(&req).unwrap_err();
        assert!(
            matches!(e, vern_planner::PlannerError::InvalidLethalThreshold(v) if v.is_nan() || v == bad),
            "{e}"
        );
    }
    // Only INFINITY lethal is a valid request.
    let req = PlanRequest {
        costmap: &map,
        lethal_threshold: f32::INFINITY,
        goal: Point2::new(1.0, 0.0),
        velocity: Twist2::ZERO,
        regions: &[],
        path: &[],
        speed_limit: None,
        distance: None,
    };
    assert!(planner.plan_cycle(&req).is_ok());
}
