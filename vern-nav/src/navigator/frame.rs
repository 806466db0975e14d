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
    /// Rings of an organised cloud (`cloud` is that many rows of equal length, ring-major, as
    /// a spinning lidar's driver lays them out); `None` for an unorganised cloud (filtered,
    /// merged, or from a non-repetitive scanner). The solid layer's ring detectors read only
    /// a cloud with as many rings as [`SolidLayerConfig::rings`](vern_costmap::SolidLayerConfig::rings).
    pub rings: Option<usize>,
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
    /// because the last rollout crossed a tile the classifier is unsure of, or the command
    /// held at the hidden ground's speed limit (the factor then also holds the command's
    /// speed over the planner's top speed).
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

/// Why a cycle's camera frame (or handed-in tiles) went unused. The cycle still ran, on the
/// lidar and the class memory, as a cycle between two classifications does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameDrop {
    /// The image's aspect ratio is not the camera intrinsics' (a portrait frame, a crop):
    /// its tiles would be projected with the wrong homography. An image of the intrinsics'
    /// size at another scale (a driver's downscaled stream) is used.
    SizeMismatch {
        /// Image width, px.
        width: u32,
        /// Image height, px.
        height: u32,
        /// The intrinsics' width, px.
        expected_width: u32,
        /// The intrinsics' height, px.
        expected_height: u32,
    },
    /// The classifier refused the image (too small for the tile grid, say); its error is
    /// [`Navigator::dropped_frame_error`](crate::Navigator::dropped_frame_error).
    Classifier,
    /// Tiles handed in, or given by the classifier, do not match the tile grid.
    TileCount {
        /// Tiles in the grid.
        expected: usize,
        /// Tiles received.
        got: usize,
    },
}

impl core::fmt::Display for FrameDrop {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            FrameDrop::SizeMismatch {
                width,
                height,
                expected_width,
                expected_height,
            } => write!(
                f,
                "image of {width} x {height} px is not the camera's {expected_width} x {expected_height} at any scale"
            ),
            FrameDrop::Classifier => write!(f, "the classifier refused the image"),
            FrameDrop::TileCount { expected, got } => {
                write!(f, "{got} tiles for a grid of {expected}")
            }
        }
    }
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
    /// This cycle's camera frame (or tiles) went unused, and why.
    pub dropped: Option<FrameDrop>,
    /// This cycle's time is the last cycle's: the clock stalled. Nothing that fades or
    /// measures progress over time moves while it does.
    pub clock_stalled: bool,
}

impl StepOutput {
    /// A stop with `status`.
    pub(crate) fn stop(status: Status, classified: bool) -> Self {
        Self {
            command: Twist2::ZERO,
            status,
            classified,
            dropped: None,
            clock_stalled: false,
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
    /// Camera frames (or handed-in tiles) that went unused ([`StepOutput::dropped`]).
    pub dropped_frames: usize,
    /// Cycles whose time was the last cycle's ([`StepOutput::clock_stalled`]).
    pub stalled_cycles: usize,
    /// Cycles whose planned command ran at the speed limit of hidden ground ahead
    /// ([`NavigatorConfig::occlusion`](crate::NavigatorConfig::occlusion)).
    pub hidden_slowed: usize,
    /// Bumps remembered as solids ([`NavigatorConfig::bumps`](crate::NavigatorConfig::bumps)).
    pub bumps: usize,
}
