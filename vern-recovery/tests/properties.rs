//! Invariants of recovery as proptest properties.

use proptest::prelude::*;
use vern_core::*;
use vern_recovery::*;

/// The lethal threshold of vern-costmap's default clear() weights: the one VERN plans with.
fn lethal() -> f32 {
    vern_costmap::ClearWeights::default().lethal_threshold()
}

fn map(cells: &[(usize, usize, f32)]) -> Grid<f32> {
    let mut g = Grid::new(GridGeometry::centered(80, 80, 0.1).unwrap(), 10.0f32);
    for &(c, r, v) in cells {
        if let Some(x) = g.get_mut(Cell::new(c % 80, r % 80)) {
            *x = v;
        }
    }
    g
}

/// The smallest distance from the segment origin -> `to` to a cell centre at or above the
/// threshold (or NaN).
fn segment_clearance(map: &Grid<f32>, to: Point2<Costmap>) -> f64 {
    let g = map.geometry();
    let len2 = to.x * to.x + to.y * to.y;
    let mut best = f64::INFINITY;
    for (i, &v) in map.data().iter().enumerate() {
        if v < lethal() {
            continue;
        }
        let c = g.cell_center(g.cell(i).unwrap()).unwrap();
        let t = if len2 > 0.0 {
            ((c.x * to.x + c.y * to.y) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        best = best.min((c.x - t * to.x).hypot(c.y - t * to.y));
    }
    best
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// The chosen recovery point's segment never passes a non-pliable or lethal cell closer than
    /// the corridor allows (less a cell, for sampling and cell centres; a robot already nearer
    /// than the corridor's half-width gets what it keeps, less a cell); its command stays
    /// within limits and never turns.
    #[test]
    fn chosen_segment_is_traversable_and_commands_in_limits(
        cells in prop::collection::vec((0usize..80, 0usize..80, prop_oneof![Just(100.0f32), Just(f32::INFINITY), Just(f32::NAN), 0f32..40.0]), 0..150),
        safe in prop::collection::vec((-3.5f64..3.5, -3.5f64..3.5), 1..40),
        goal in (-10f64..10.0, -10f64..10.0),
        yaw in -3.2f64..3.2,
    ) {
        let map = map(&cells);
        let mut memory = SafeMemory::new(MemoryConfig { safe_spacing: 0.01, ..MemoryConfig::default() }).unwrap();
        for &(x, y) in &safe {
            memory.observe_safe(Pose2::new(x + 20.0, y - 7.0, 0.0));
        }
        let pose = Pose2::new(20.0, -7.0, yaw);
        let req = RecoveryRequest {
            time: 0.0, pose, goal: Point2::new(goal.0 + 20.0, goal.1 - 7.0), costmap: &map, body: vern_core::Body::spot(),
            without_own_spots: None,
            traversable_below: lethal(), phenomenon: Phenomenon::Entrapment,
            speed_limit: None,
            distance: None,
        };
        let cfg = ReturnConfig::default();
        let mut back = ReturnToSafe::new(cfg).unwrap();
        if let Some(p) = back.choose(&req, &memory) {
            let to = pose.frame_to_costmap().apply(p);
            // A robot nearer a lethal cell than the clearance gets its own clearance less a
            // cell for this choice.
            let start = segment_clearance(&map, Point2::new(0.0, 0.0));
            let clearance = if start < cfg.clearance { (start - 0.1).max(0.0) } else { cfg.clearance };
            prop_assert!(segment_clearance(&map, to) > clearance - 0.1, "{p:?}");
            // The nearest to the goal among the points whose segments are clear by a margin.
            let d = p.distance(req.goal);
            for q in memory.safe_points() {
                let tq = pose.frame_to_costmap().apply(q);
                let far_from_robot = q.distance(pose.position()) >= cfg.min_distance;
                if far_from_robot && tq.x.abs() < 3.9 && tq.y.abs() < 3.9 && segment_clearance(&map, tq) > cfg.clearance + 0.15 {
                    prop_assert!(d <= q.distance(req.goal) + 1e-9);
                }
            }
        }
        match back.step(&req, &memory).unwrap() {
            RecoveryStep::Command(c) => {
                prop_assert!(c.speed() <= cfg.v_max + 1e-12 && c.wz == 0.0);
            }
            RecoveryStep::Done | RecoveryStep::Failed(_) => {}
            RecoveryStep::NotApplicable => prop_assert!(false, "return-to-safe always applies"),
        }
    }

    /// Arbitrary odometry (NaN, infinities, jumps, time going back) never panics, and the
    /// memories stay within their bounds.
    #[test]
    fn arbitrary_odometry_never_panics(
        seq in prop::collection::vec((any::<f64>(), any::<(f64, f64, f64)>(), any::<(f64, f64, f64)>(), any::<bool>()), 0..200),
    ) {
        let mut chain = RecoveryChain::standard();
        let map = map(&[]);
        for (t, p, c, frozen) in seq {
            let obs = Observation { time: t, pose: Pose2::new(p.0, p.1, p.2), command: Twist2::new(c.0, c.1, c.2), frozen, collided: false };
            if chain.observe(&obs).is_some() {
                let req = RecoveryRequest { time: t, pose: obs.pose, goal: Point2::new(c.0, c.1), costmap: &map, body: vern_core::Body::spot(), without_own_spots: None, traversable_below: lethal(), phenomenon: Phenomenon::Freezing, speed_limit: None, distance: None };
                let _ = chain.step(&req);
            }
            let mut m = map.clone();
            let _ = chain.draw_unsafe(&mut m, obs.pose);
        }
        let cfg = *chain.memory().config();
        prop_assert!(chain.memory().safe_points().count() <= cfg.safe_capacity);
        prop_assert!(chain.memory().unsafe_spots().len() <= cfg.unsafe_capacity);
        prop_assert!(chain.monitor().len() <= chain.monitor().config().capacity);
        prop_assert!(chain.memory().safe_points().all(|p| p.is_finite()));
    }
}
