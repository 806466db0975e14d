//! End to end: the simulator's lidar -> slices (with the blind zone's memory) -> C_VA (with
//! true tile classes) -> DWA, in closed loop, through dense grass between a tree and a bush,
//! the paper's scenario 2 in small. The robot moves as its commands say (no grass drag): the
//! test is about the cost map and the planner, not the legged body.

use vern_core::*;
use vern_costmap::*;
use vern_eval::scenes::{self, bush, grass, tree};
use vern_planner::{DwaConfig, DwaPlanner};
use vern_sim::{Lidar, LidarConfig, SimRng, World, WorldFrame};

/// The world; odom is the world frame (the robot starts at the origin facing +x).
fn world() -> World {
    let mut world = World::empty("grass-between-tree-and-bush", [6.0, 0.0]);
    world.objects = vec![
        grass([3.0, 0.0], 1.3, 1.0, true),
        tree([3.0, 1.85], 0.3, 6.0),
        bush([3.0, -1.85], 0.4, 0.4),
    ];
    world
}

/// The true class of each tile: the most common class under its footprint's obstacle cells.
fn oracle(
    world: &World,
    pose: Pose2<Odom>,
    fp: &TileFootprints,
    low: &Grid<f32>,
) -> Vec<TileClassification> {
    let g = fp.geometry();
    let to_odom = pose.costmap_to_frame();
    (0..fp.tiles().len())
        .map(|t| {
            let mut counts = [0usize; 4];
            for &i in fp.cell_indices(t) {
                if low.data()[i as usize] > 0.0 {
                    let p = g.cell_center(g.cell(i as usize).unwrap()).unwrap();
                    let p = to_odom.apply(Point2::new(p.x, p.y));
                    if let Some(c) = scenes::class_at(world, p.x, p.y) {
                        counts[c.index()] += 1;
                    }
                }
            }
            let best = (0..4).max_by_key(|&i| counts[i]).unwrap();
            let class = if counts[best] == 0 {
                VegetationClass::SparseGrass
            } else {
                VegetationClass::from_index(best).unwrap()
            };
            TileClassification::certain(class)
        })
        .collect()
}

/// What a closed-loop run did.
#[derive(Debug)]
struct Run {
    reached: Option<usize>,
    frozen: usize,
    through_grass: bool,
    end: Pose2<Odom>,
}

/// Drives from the origin to (6, 0) for up to 30 s; `vern` plans over C_VA, otherwise over raw
/// C_low (every return an obstacle: the paper's DWA baseline).
fn run(vern: bool) -> Run {
    let geometry = GridGeometry::centered(200, 200, 0.05).unwrap();
    let fp = TileFootprints::compute(&Camera::default(), TileGrid::QUADRANTS, &geometry).unwrap();
    let mut costmap = VegetationCostmap::new(VegetationConfig::default(), fp.clone()).unwrap();
    let mut slicer =
        LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot()).unwrap();
    let mut slices = Slices::new(geometry);
    let mut memory = ObstacleMemory::new(
        ObstacleMemoryConfig::default(),
        0.05,
        &vern_core::Body::spot(),
    )
    .unwrap();
    let mut planner = DwaPlanner::new(
        DwaConfig::default(),
        vern_core::Body {
            margin: 0.05,
            ..vern_core::Body::circle(0.35)
        },
    )
    .unwrap();
    let world = world();
    let mut lidar = Lidar::new(LidarConfig {
        azimuths: 720,
        ..LidarConfig::default()
    })
    .unwrap();
    let mut rng = SimRng::new(1);
    let goal: Point2<Odom> = Point2::new(6.0, 0.0);
    let (mut pose, mut vel) = (Pose2::<Odom>::default(), Twist2::ZERO);
    let (mut frozen, mut reached, mut through_grass) = (0, None, false);
    for k in 0..300 {
        let pose_w = Pose2::<WorldFrame>::new(pose.x, pose.y, pose.yaw);
        let scan = lidar.scan(&world, pose_w, &mut rng);
        slicer.slice(&scan.points, &mut slices).unwrap();
        memory.apply(&mut slices, pose, k as f64 * 0.1);
        let tiles = oracle(&world, pose, &fp, &slices.low);
        costmap
            .update(&FrameInput {
                slices: &slices,
                tiles: Some(&tiles),
                pose,
                time: k as f64 * 0.1,
                unsafe_spots: &[],
            })
            .unwrap();
        let req = PlanRequest {
            costmap: if vern { costmap.costmap() } else { &slices.low },
            lethal_threshold: costmap.lethal_threshold(),
            goal: pose.frame_to_costmap().apply(goal),
            velocity: vel,
            regions: if vern { costmap.regions() } else { &[] },
            path: &[],
            speed_limit: None,
            distance: None,
        };
        vel = match planner.plan(&req).unwrap() {
            Plan::Move(cmd) => cmd.twist,
            Plan::Frozen(_) => {
                frozen += 1;
                Twist2::ZERO
            }
        };
        pose = pose.moved_by(vel, 0.1);
        // Never touching the tree or the bush (a 0.35 m robot).
        assert!(
            (pose.x - 3.0).hypot(pose.y - 1.85) > 0.3 + 0.35,
            "hit the tree at {pose:?}"
        );
        assert!(
            (pose.x - 3.0).hypot(pose.y + 1.85) > 0.4 + 0.35,
            "hit the bush at {pose:?}"
        );
        through_grass |= (pose.x - 3.0).hypot(pose.y) < 1.0;
        if pose.position().distance(goal) < 0.3 {
            reached = Some(k);
            break;
        }
    }
    Run {
        reached,
        frozen,
        through_grass,
        end: pose,
    }
}

#[test]
fn dense_grass_between_a_tree_and_a_bush_does_not_freeze() {
    // The only way to the goal is through the grass: the gaps beside it are narrower than
    // the robot.
    let vern = run(true);
    assert!(
        vern.reached.is_some(),
        "VERN did not reach the goal: {vern:?}"
    );
    assert!(vern.through_grass && vern.frozen == 0, "{vern:?}");
    // The same planner over raw C_low sees a wall of grass and never gets there.
    let dwa = run(false);
    assert!(
        dwa.reached.is_none() && !dwa.through_grass,
        "the baseline got through: {dwa:?}"
    );
    assert!(
        dwa.end.x < 2.0,
        "the baseline stops before the grass: {dwa:?}"
    );
}
