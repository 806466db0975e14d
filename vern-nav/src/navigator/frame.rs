//! What goes into a cycle and what comes out.

use vern_core::{
    Odom, Phenomenon, Pose2, RecoveryFailure, RgbImageView, TileClassification, Twist2,
};

/// What the camera gave this cycle.
#[derive(Clone, Copy, Debug)]
pub enum CameraInput<'a> {
    /// No image this cycle.
    None,
    /// An image for the navigator's classifier (classified when its period has passed).
    Image(RgbImageView<'a>),
    /// Tiles another perception stack (or an oracle) already classified, one a tile of
    /// [`NavigatorConfig::tiles`](crate::NavigatorConfig::tiles); used as they are, this
    /// cycle.
    Tiles(&'a [TileClassification]),
}

/// One cycle's sensor data.
#[derive(Clone, Copy, Debug)]
pub struct SensorFrame<'a> {
    /// Lidar points `[x, y, z]` in the robot frame, m (NaN points are skipped and counted).
    pub cloud: &'a [[f32; 3]],
    /// The camera's contribution.
    pub camera: CameraInput<'a>,
    /// The robot's pose in odom.
    pub pose: Pose2<Odom>,
    /// The measured velocity, robot frame.
    pub velocity: Twist2,
    /// Time, s (monotonic).
    pub time: f64,
    /// The robot reported a collision this cycle.
    pub collided: bool,
}

/// Where the navigator stands after a cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Status {
    /// Driving with a planned command at full limits.
    Moving,
    /// Driving with a planned command, the velocity space scaled by this factor (in `(0, 1)`)
    /// because the last rollout crossed a tile the classifier is unsure of.
    Cautious(f64),
    /// No admissible velocity: stopped (freezing).
    Frozen,
    /// A recovery behaviour is driving, started by this phenomenon.
    Recovering(Phenomenon),
    /// At the goal: stopped.
    Reached,
    /// The recovery behaviour gave up this cycle; planning resumes next cycle, and the caller
    /// decides whether to go on.
    Failed(RecoveryFailure),
}

/// What one cycle produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput {
    /// The velocity command, robot frame.
    pub command: Twist2,
    /// The navigator's status.
    pub status: Status,
    /// The classifier ran on this cycle's image (or tiles were handed in).
    pub classified: bool,
}

impl StepOutput {
    /// A stop with `status`.
    pub(crate) fn stop(status: Status, classified: bool) -> Self {
        Self {
            command: Twist2::ZERO,
            status,
            classified,
        }
    }
}

/// Counts kept over the navigator's life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NavigatorStats {
    /// Cycles run.
    pub cycles: usize,
    /// Cycles on which tiles were classified (or handed in).
    pub classifications: usize,
    /// Cycles the planner was frozen.
    pub frozen_cycles: usize,
    /// Recoveries started.
    pub recoveries: usize,
    /// Recoveries that failed.
    pub failed_recoveries: usize,
    /// Lidar points skipped as NaN or infinite, all cycles together.
    pub skipped_points: usize,
}
