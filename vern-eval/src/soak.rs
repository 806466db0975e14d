//! The soak: one [`Navigator`] driving a simulated robot goal after goal through world after
//! world (the paper's four scenarios and a world of the `mixed` family in turn, a new seed
//! each, all below 10000), for as many cycles as asked,
//! with every memory's length and the process's resident memory sampled as it goes.
//!
//! The navigator is never rebuilt: its memories carry over from world to world as they would
//! on a robot sent from goal to goal, odom running on (each world's start is placed where the
//! last one ended) and time never reset.

use std::sync::{Arc, Mutex, MutexGuard};

use vern_classify::VegetationClassifier;
use vern_core::{
    Observation, Odom, Phenomenon, RecoveryBehavior, RecoveryRequest, RecoveryStep, Transform2,
    Twist2, UnsafeSpot,
};
use vern_nav::{CameraInput, Navigator, SensorFrame, Status};
use vern_recovery::{MemoryConfig, MonitorConfig, RecoveryChain};
use vern_sim::{CameraFrame, LidarScan, Light, Robot};
use vern_sim::{Family, RobotConfig, Scenario, SimRng, WorldFrame};

use crate::eval::{EvalConfig, EvalError, Method, Target, navigator_for, sensors};

/// The recovery chain shared between the navigator and the soak, which reads its memories,
/// with a copy of its unsafe spots taken after every call that may change them (the trait
/// lends them as a slice, which cannot outlive the lock).
#[derive(Clone)]
struct Shared {
    chain: Arc<Mutex<RecoveryChain>>,
    spots: Vec<UnsafeSpot>,
}

impl Shared {
    fn new(chain: RecoveryChain) -> Self {
        Self {
            chain: Arc::new(Mutex::new(chain)),
            spots: Vec::new(),
        }
    }

    fn lock(&self) -> MutexGuard<'_, RecoveryChain> {
        self.chain.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Runs `f` on the chain and copies its spots after.
    fn with<T>(&mut self, f: impl FnOnce(&mut RecoveryChain) -> T) -> T {
        let mut chain = self.chain.lock().unwrap_or_else(|e| e.into_inner());
        let out = f(&mut chain);
        self.spots.clear();
        self.spots
            .extend_from_slice(RecoveryBehavior::unsafe_spots(&*chain));
        out
    }
}

impl RecoveryBehavior for Shared {
    fn step(&mut self, request: &RecoveryRequest<'_>) -> vern_core::Result<RecoveryStep> {
        self.with(|c| c.step(request))
    }
    fn name(&self) -> &str {
        "shared recovery chain"
    }
    fn reset(&mut self) {
        self.with(|c| c.reset());
    }
    fn observe(&mut self, obs: &Observation) -> Option<Phenomenon> {
        self.with(|c| c.observe(obs))
    }
    fn forget_places(&mut self) {
        self.with(|c| c.forget_places());
    }
    fn unsafe_spots(&self) -> &[UnsafeSpot] {
        &self.spots
    }
    fn is_recovering(&self) -> bool {
        self.lock().is_recovering()
    }
}

/// Every memory's length at one cycle, and the process's resident memory.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SoakSample {
    /// Cycles run so far.
    pub cycle: usize,
    /// Simulated time, s.
    pub time: f64,
    /// Worlds begun.
    pub worlds: usize,
    /// Goals reached.
    pub reached: usize,
    /// The solid layer's remembered cells: vertical surfaces, continuous and impermeable.
    pub solids: (usize, usize),
    /// Cells of the blind zone's obstacle memory.
    pub blind_zone: usize,
    /// Observations in the progress monitor's history.
    pub monitor: usize,
    /// Safe points kept.
    pub safe_points: usize,
    /// Unsafe spots kept.
    pub unsafe_spots: usize,
    /// Resident memory, KiB (`None` where `/proc/self/statm` cannot be read).
    pub resident_kib: Option<u64>,
}

/// The documented bounds a [`SoakSample`] must stay under.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoakBounds {
    /// Each solid memory's capacity.
    pub solids: usize,
    /// The monitor's capacity.
    pub monitor: usize,
    /// The safe-point memory's capacity.
    pub safe_points: usize,
    /// The unsafe-spot memory's capacity.
    pub unsafe_spots: usize,
    /// Cells of the grid (the blind zone's memory keeps cells of it).
    pub blind_zone: usize,
}

impl SoakBounds {
    /// The first bound `s` breaks, named, if any.
    pub fn broken_by(&self, s: &SoakSample) -> Option<&'static str> {
        [
            ("solids (vertical)", s.solids.0 <= self.solids),
            ("solids (continuous)", s.solids.1 <= self.solids),
            ("monitor", s.monitor <= self.monitor),
            ("safe_points", s.safe_points <= self.safe_points),
            ("unsafe_spots", s.unsafe_spots <= self.unsafe_spots),
            ("blind_zone", s.blind_zone <= self.blind_zone),
        ]
        .into_iter()
        .find(|(_, ok)| !ok)
        .map(|(name, _)| name)
    }
}

/// The resident memory of this process, KiB (Linux's `/proc/self/statm`, 4 KiB pages).
pub fn resident_kib() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4)
}

/// A world ends at its goal, at a collision, or after this long, s.
const WORLD_TIME: f64 = 120.0;

/// Runs the soak for `cycles` cycles, calling `sample` every `every` cycles (and after the
/// last). Returns the bounds the samples must stay under.
///
/// # Errors
/// The navigator's and the simulator's errors (none on the generated worlds).
pub fn soak(
    cycles: usize,
    every: usize,
    classifier: &VegetationClassifier,
    sample: &mut dyn FnMut(&SoakSample),
) -> Result<SoakBounds, EvalError> {
    let cfg = EvalConfig::default();
    let chain = Shared::new(RecoveryChain::standard());
    let mut nav =
        navigator_for(Method::Vern, Some(classifier), &cfg)?.with_recovery(Box::new(chain.clone()));
    let bounds = SoakBounds {
        solids: nav.config().solids.capacity,
        monitor: MonitorConfig::default().capacity,
        safe_points: MemoryConfig::default().safe_capacity,
        unsafe_spots: MemoryConfig::default().unsafe_capacity,
        blind_zone: nav.config().grid.len(),
    };
    let (mut lidar, mut camera) = sensors(&cfg)?;
    let (mut scan, mut image) = (LidarScan::default(), CameraFrame::default());
    let mut s = SoakSample::default();
    // Where the robot stands in odom when a world begins.
    let mut odom_pose = vern_core::Pose2::<Odom>::default();
    let every = every.max(1);
    while s.cycle < cycles {
        let world = match s.worlds % (Scenario::ALL.len() + 1) {
            k if k < Scenario::ALL.len() => Target::Scenario(Scenario::ALL[k]).world(1, s.worlds),
            _ => Family::Mixed.generate(s.worlds as u64),
        };
        let seed = 1_000_000 + s.worlds as u64;
        s.worlds += 1;
        let mut robot = Robot::new(RobotConfig::default(), world.start, seed)?;
        let (mut lidar_rng, mut camera_rng) = (SimRng::stream(seed, 1), SimRng::stream(seed, 2));
        let light = Light::random(&mut SimRng::stream(seed, 3));
        // World to odom: this world's start at `odom_pose`.
        let here = Transform2::<Odom, Odom>::new(odom_pose.x, odom_pose.y, odom_pose.yaw);
        let start =
            Transform2::<Odom, WorldFrame>::new(world.start.x, world.start.y, world.start.yaw);
        let to_odom = here.inverse().then(start).inverse();
        let goal = to_odom.apply(world.goal);
        let (mut velocity, mut last_render) = (Twist2::ZERO, f64::NEG_INFINITY);
        let began = s.time;
        while s.cycle < cycles && s.time - began < WORLD_TIME {
            let pose_w = robot.pose();
            lidar.scan_into(&world, pose_w, &mut lidar_rng, &mut scan);
            let render = s.time - last_render >= cfg.classify_period - 1e-9;
            if render {
                camera.render_into(&world, pose_w, &light, &mut camera_rng, &mut image);
                last_render = s.time;
            }
            let pose = to_odom.apply_pose(pose_w);
            let out = nav.step(
                &SensorFrame {
                    cloud: &scan.points,
                    rings: Some(scan.rings),
                    camera: if render {
                        CameraInput::Image(image.view()?)
                    } else {
                        CameraInput::None
                    },
                    pose,
                    velocity,
                    time: s.time,
                    collided: false,
                },
                goal,
            )?;
            s.cycle += 1;
            s.time += cfg.dt;
            odom_pose = pose;
            if s.cycle % every == 0 || s.cycle == cycles {
                measure(&nav, &chain, &mut s);
                sample(&s);
            }
            if out.status == Status::Reached {
                s.reached += 1;
                break;
            }
            let report = robot.step(&world, out.command, cfg.dt)?;
            velocity = report.velocity;
            odom_pose = to_odom.apply_pose(report.pose);
            if report.collision.is_some() {
                break;
            }
        }
    }
    Ok(bounds)
}

fn measure(nav: &Navigator, chain: &Shared, s: &mut SoakSample) {
    let c = chain.lock();
    s.solids = nav.solids().remembered();
    s.blind_zone = nav.blind_zone().map_or(0, |m| m.len());
    s.monitor = c.monitor().len();
    s.safe_points = c.memory().safe_points().len();
    s.unsafe_spots = c.memory().unsafe_spots().len();
    s.resident_kib = resident_kib();
}
