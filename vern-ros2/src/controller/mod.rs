//! The node's logic without the middleware: messages in, one command a control cycle out.
//! [`crate::node`] moves messages between DDS and a [`Controller`]; tests and the fuzz target
//! drive one directly.
//!
//! What it guarantees, whatever arrives: the command is zero without a goal, while held by
//! the stop input, when the cloud or odometry is refused, missing or older than
//! `rates.stale_after_s` (judged by its stamp, see [`Dating`]), when a cycle fails, and once
//! a goal has ended (reached, canceled, aborted for a failed recovery, no progress or an
//! odometry jump) until a new one arrives. Logs and counts stay bounded.

mod camera;
mod freshness;
mod logbook;

pub use freshness::Dating;
pub use logbook::{Level, LogLine, MAX_TEXT};

use nalgebra::{Isometry3, Point3};
use vern_nav::vern_core::{Odom, Point2, Pose2, RgbImageView, Twist2, wrap_angle};
use vern_nav::vern_costmap::{Camera, PinholeIntrinsics};
use vern_nav::{CameraInput, Navigator, NavigatorError, SensorFrame, Status};

use crate::convert::{self, CloudLimits, ConvertError, RgbFrame};
use crate::msg::{
    Bool, CameraInfo, Image, OccupancyGrid, Odometry, Path, PointCloud2, PoseStamped, TfMessage,
    Time,
};
use crate::params::{Params, Topics};
use crate::tf::{TfBuffer, TfError, frame_name};
use camera::{CameraLatch, Offer};
use freshness::Received;
use logbook::LogBook;

/// Why the node could not start.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The navigator or the planner refused its config.
    #[error(transparent)]
    Navigator(#[from] NavigatorError),
    /// The classifier folder did not load.
    #[error(
        "classifier.weights = {path}: {source} (a classifier folder, relative to where the node starts; null runs without one)"
    )]
    Weights {
        /// The folder.
        path: std::path::PathBuf,
        /// Why it did not load.
        source: NavigatorError,
    },
    /// The parameters were refused.
    #[error(transparent)]
    Params(#[from] crate::params::ParamsError),
    /// The middleware refused to set up a participant, topic, reader or writer.
    #[error("ROS 2 middleware: {0}")]
    Middleware(String),
}

/// One of the node's inputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Input {
    /// The lidar cloud.
    Points,
    /// The camera image.
    Image,
    /// The camera's intrinsics.
    CameraInfo,
    /// Odometry.
    Odom,
    /// Goals.
    Goal,
    /// Goal cancels.
    Cancel,
    /// The stop hold.
    Stop,
    /// The transforms of `/tf`.
    Tf,
    /// The transforms of `/tf_static`.
    TfStatic,
}

impl Input {
    /// Every input, in the order the status lists them.
    pub const ALL: [Input; 9] = [
        Input::Points,
        Input::Image,
        Input::CameraInfo,
        Input::Odom,
        Input::Goal,
        Input::Cancel,
        Input::Stop,
        Input::Tf,
        Input::TfStatic,
    ];

    /// Its topic among `topics`.
    pub fn topic<'a>(&self, topics: &'a Topics) -> &'a str {
        match self {
            Input::Points => &topics.points,
            Input::Image => &topics.image,
            Input::CameraInfo => &topics.camera_info,
            Input::Odom => &topics.odom,
            Input::Goal => &topics.goal,
            Input::Cancel => &topics.cancel,
            Input::Stop => &topics.stop,
            Input::Tf => &topics.tf,
            Input::TfStatic => &topics.tf_static,
        }
    }

    /// A short name for counts in the status.
    pub fn name(&self) -> &'static str {
        match self {
            Input::Points => "points",
            Input::Image => "image",
            Input::CameraInfo => "camera_info",
            Input::Odom => "odom",
            Input::Goal => "goal",
            Input::Cancel => "cancel",
            Input::Stop => "stop",
            Input::Tf => "tf",
            Input::TfStatic => "tf_static",
        }
    }
}

/// One control cycle's result.
#[derive(Clone, Debug, PartialEq)]
pub struct Tick {
    /// The command to publish (zero when stopped).
    pub command: Twist2,
    /// The status line for `/vern/status`.
    pub status: String,
    /// The navigator planned this cycle (it had a goal and fresh inputs).
    pub planned: bool,
}

/// Counts of the messages refused (they did not decode, or their content was refused), by
/// input.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Refused {
    counts: [usize; Input::ALL.len()],
}

impl Refused {
    /// Those of `input`.
    pub fn of(&self, input: Input) -> usize {
        self.counts[input as usize]
    }

    /// All together.
    pub fn total(&self) -> usize {
        self.counts.iter().sum()
    }

    fn add(&mut self, input: Input) {
        self.counts[input as usize] = self.counts[input as usize].saturating_add(1);
    }
}

/// What the controller has seen go wrong, over its life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Health {
    /// Times the cloud went stale or missing while a goal needed it (a missed deadline).
    pub points_deadline_missed: usize,
    /// Times odometry did.
    pub odom_deadline_missed: usize,
    /// Odometry jumps, each of which reset every memory held in odom.
    pub odom_jumps: usize,
    /// Goals aborted (failed recovery, no progress, odometry jump).
    pub goals_aborted: usize,
    /// `camera_info` messages whose intrinsics differed from the latched ones and were not
    /// taken.
    pub camera_info_kept_out: usize,
    /// Times the latched intrinsics were replaced.
    pub camera_info_replaced: usize,
}

/// The number the controller gives each goal it takes (from `goal_pose` or a path), in
/// order, so that the node can tell which goal ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GoalTicket(pub u64);

/// Why a goal was aborted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AbortReason {
    /// It came no nearer by `goal.progress_m` in `goal.timeout_s`.
    NoProgress,
    /// The recovery failed.
    RecoveryFailed,
    /// Odometry jumped, which reset every memory held in odom.
    OdometryJump,
    /// The node is shutting down.
    NodeStopped,
}

/// How a goal ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum GoalOutcome {
    /// The robot reached it.
    Reached,
    /// A cancel or [`Controller::cancel`] dropped it.
    Canceled,
    /// It was aborted, and why.
    Aborted(AbortReason, String),
    /// A new goal or path took its place while it was being driven to.
    Replaced,
}

/// Why a path to follow was refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PathRefusal {
    /// No pose, a pose that is not finite, too many, or none within `goal.max_distance_m`.
    InvalidPath(String),
    /// TF cannot place its frame in odom.
    Transform(String),
    /// No odometry yet to place the robot on it.
    NoOdometry,
}

impl core::fmt::Display for PathRefusal {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PathRefusal::InvalidPath(why) | PathRefusal::Transform(why) => f.write_str(why),
            PathRefusal::NoOdometry => {
                f.write_str("no odometry yet to place the robot on the path")
            }
        }
    }
}

/// A goal being driven to, and the progress made.
#[derive(Clone, Debug, PartialEq)]
struct ActiveGoal {
    ticket: GoalTicket,
    /// Given as a path to follow (its end is `at`).
    path: bool,
    at: Point2<Odom>,
    /// A goal given in a frame above odom (`map`): that frame and the goal in it, placed in
    /// odom again every cycle so that the localisation's corrections move it.
    held_in: Option<(String, Point3<f64>)>,
    /// The nearest the robot has come, m, and when.
    best: f64,
    best_at: f64,
}

/// The node's state: the navigator and the latest of each input.
pub struct Controller {
    params: Params,
    /// The topics resolved in the namespace, for the texts.
    topics: Topics,
    navigator: Navigator,
    /// `lidar.mount`, when given.
    lidar_mount: Option<Isometry3<f32>>,
    tf: TfBuffer,
    limits: CloudLimits,
    cloud: Vec<[f32; 3]>,
    /// The stamp of the last cloud taken.
    cloud_stamp: Time,
    /// The frame of the last image taken.
    image_frame: String,
    /// The cloud's rings when it is organised.
    cloud_rings: Option<usize>,
    points_rx: Received,
    image: RgbFrame,
    image_rx: Received,
    image_new: bool,
    odom: Option<(Pose2<Odom>, Twist2)>,
    odom_rx: Received,
    camera: CameraLatch,
    /// The camera's pose has been taken from TF once.
    camera_placed: bool,
    goal: Option<ActiveGoal>,
    /// Why the last goal ended, for the idle status.
    ended: Option<String>,
    /// The goals that ended since [`Controller::take_ended`], at most `MAX_ENDED`.
    ended_goals: Vec<(GoalTicket, GoalOutcome)>,
    next_ticket: u64,
    /// Held at zero by the stop input.
    held: bool,
    /// The navigator's last command was not sent (the controller or the node held the robot
    /// at zero since): it is told before its next cycle.
    withheld: bool,
    /// The node's clock at the first cycle: the navigator's time is measured from it.
    epoch: Option<f64>,
    /// The node's clock at the last cycle.
    last_now: Option<f64>,
    nav_time: Option<f64>,
    refused: Refused,
    health: Health,
    logs: LogBook,
}

impl core::fmt::Debug for Controller {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Controller")
            .field("navigator", &self.navigator)
            .field("goal", &self.goal)
            .field("held", &self.held)
            .field("refused", &self.refused)
            .field("health", &self.health)
            .finish_non_exhaustive()
    }
}

fn build_navigator(params: &Params) -> Result<Navigator, NodeError> {
    let mut nav = Navigator::standard(params.navigator.clone())?;
    if let Some(dir) = &params.classifier.weights {
        let device = params
            .classifier
            .device_choice()?
            .open()
            .map_err(|e| NodeError::Weights {
                path: dir.clone(),
                source: e.into(),
            })?;
        nav = nav
            .with_weights_on(dir, &device)
            .map_err(|source| NodeError::Weights {
                path: dir.clone(),
                source,
            })?;
    }
    Ok(nav)
}

/// The most ended goals kept between two [`Controller::take_ended`] calls.
const MAX_ENDED: usize = 64;

/// How long an operator event (a goal taken, canceled) waits before the same kind is logged
/// again, s: a peer that floods goals cannot flood the log.
const EVENT_REPEAT_S: f64 = 1.0;

impl Controller {
    /// A controller with these parameters: the navigator built, the classifier loaded.
    ///
    /// # Errors
    /// [`NodeError::Params`] as [`Params::validate`]; [`NodeError::Navigator`] when the
    /// navigator or planner refuses its config; [`NodeError::Weights`] when the classifier
    /// folder does not load.
    pub fn new(params: Params) -> Result<Self, NodeError> {
        params.validate()?;
        let navigator = build_navigator(&params)?;
        Self::with_navigator(params, navigator)
    }

    /// A controller around a navigator of the caller's (its own classifier, planner or
    /// recovery); `params.navigator`, `params.planner` and `params.classifier` are not used
    /// to build one.
    ///
    /// # Errors
    /// [`NodeError::Params`] as [`Params::validate`].
    pub fn with_navigator(params: Params, navigator: Navigator) -> Result<Self, NodeError> {
        params.validate()?;
        let lidar_mount = params.lidar.mount.map(|m| m.isometry().cast());
        let tf = TfBuffer::new(params.tf.cache_s, params.tf.tolerance_s);
        let limits = CloudLimits {
            min_points: params.lidar.min_points,
            max_points: params.lidar.max_points,
        };
        Ok(Self {
            topics: params.resolved_topics(),
            params,
            navigator,
            lidar_mount,
            tf,
            limits,
            cloud: Vec::new(),
            cloud_stamp: Time::default(),
            image_frame: String::new(),
            cloud_rings: None,
            points_rx: Received::default(),
            image: RgbFrame::default(),
            image_rx: Received::default(),
            image_new: false,
            odom: None,
            odom_rx: Received::default(),
            camera: CameraLatch::default(),
            camera_placed: false,
            goal: None,
            ended: None,
            ended_goals: Vec::new(),
            next_ticket: 0,
            held: false,
            withheld: false,
            epoch: None,
            last_now: None,
            nav_time: None,
            refused: Refused::default(),
            health: Health::default(),
            logs: LogBook::default(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Logs that the parameters `names` were set through the parameter services.
    pub fn note_params_set(&mut self, names: &[String]) {
        let shown: Vec<String> = names
            .iter()
            .take(8)
            .map(|n| convert::peer_text(n))
            .collect();
        self.logs
            .push(Level::Info, format!("parameters set: {}", shown.join(", ")));
    }

    /// Takes, from `new`, the parameters that may change while the node runs
    /// ([`crate::param_server::RUNTIME`]: the goal's, odometry's and the logs' limits, the
    /// image's staleness, the camera-info latch and TF's tolerance); the others stay as they
    /// were.
    pub fn set_runtime_params(&mut self, new: &Params) {
        self.params.goal = new.goal;
        self.params.odom = new.odom;
        self.params.logs.repeat_s = new.logs.repeat_s;
        self.params.rates.image_stale_after_s = new.rates.image_stale_after_s;
        self.params.camera.info_tolerance = new.camera.info_tolerance;
        self.params.camera.info_settle_s = new.camera.info_settle_s;
        self.params.tf.tolerance_s = new.tf.tolerance_s;
        self.tf.set_tolerance(new.tf.tolerance_s);
    }

    /// The navigator.
    pub fn navigator(&self) -> &Navigator {
        &self.navigator
    }

    /// The goal being driven to, if any, in odom.
    pub fn goal(&self) -> Option<Point2<Odom>> {
        self.goal.as_ref().map(|g| g.at)
    }

    /// The stamp of the last cloud taken (zero before the first): what is drawn from a cycle
    /// is stamped with it.
    pub fn cloud_stamp(&self) -> Time {
        self.cloud_stamp
    }

    /// The last camera image taken, as packed RGB, and its frame.
    pub fn image(&self) -> (&RgbFrame, &str) {
        (&self.image, &self.image_frame)
    }

    /// The ticket of the goal being driven to, if any.
    pub fn goal_ticket(&self) -> Option<GoalTicket> {
        self.goal.as_ref().map(|g| g.ticket)
    }

    /// The goals that ended since the last call, in order, and how (at most 64 are kept
    /// between calls; older ones go first).
    pub fn take_ended(&mut self) -> Vec<(GoalTicket, GoalOutcome)> {
        std::mem::take(&mut self.ended_goals)
    }

    /// The distance left to the goal (along the path, for a path), m, and the robot's speed
    /// by odometry, m/s: a goal's feedback.
    pub fn progress(&self) -> Option<(f64, f64)> {
        let goal = self.goal.as_ref()?;
        let (pose, twist) = self.odom?;
        let left = if goal.path {
            self.navigator
                .remaining_path(pose.position())
                .unwrap_or_else(|| pose.position().distance(goal.at))
        } else {
            pose.position().distance(goal.at)
        };
        Some((left, twist.vx.hypot(twist.vy)))
    }

    fn end(&mut self, outcome: GoalOutcome) {
        if let Some(g) = self.goal.take() {
            if self.ended_goals.len() >= MAX_ENDED {
                self.ended_goals.remove(0);
            }
            self.ended_goals.push((g.ticket, outcome));
        }
    }

    fn ticket(&mut self) -> GoalTicket {
        self.next_ticket += 1;
        GoalTicket(self.next_ticket)
    }

    /// The transforms taken from `/tf` and `/tf_static`.
    pub fn tf(&self) -> &TfBuffer {
        &self.tf
    }

    /// Held at zero by the stop input.
    pub fn held(&self) -> bool {
        self.held
    }

    /// Messages refused so far.
    pub fn refused(&self) -> Refused {
        self.refused
    }

    /// What went wrong so far.
    pub fn health(&self) -> Health {
        Health {
            points_deadline_missed: self.points_rx.missed(),
            odom_deadline_missed: self.odom_rx.missed(),
            ..self.health
        }
    }

    /// How `input`'s messages are dated, once the first has come (only the cloud, the image
    /// and odometry are).
    pub fn dating(&self, input: Input) -> Option<Dating> {
        match input {
            Input::Points => self.points_rx.dating(),
            Input::Image => self.image_rx.dating(),
            Input::Odom => self.odom_rx.dating(),
            _ => None,
        }
    }

    /// The intrinsics latched from `camera_info`, once some came.
    pub fn latched_intrinsics(&self) -> Option<&PinholeIntrinsics> {
        self.camera.latched()
    }

    /// The log lines gathered since the last call.
    pub fn take_logs(&mut self) -> Vec<LogLine> {
        self.logs.take()
    }

    fn topic(&self, input: Input) -> &str {
        input.topic(&self.topics)
    }

    /// A warning of `kind` on `input`, rate-limited by `logs.repeat_s`.
    fn warn(&mut self, input: Option<Input>, kind: &'static str, now: f64, text: String) {
        let repeat = self.params.logs.repeat_s;
        self.logs
            .note(Level::Warn, input, kind, now, repeat, move || text);
    }

    /// An operator event, rate-limited per kind.
    fn event(&mut self, input: Input, kind: &'static str, now: f64, text: String) {
        self.logs.note(
            Level::Info,
            Some(input),
            kind,
            now,
            EVENT_REPEAT_S,
            move || text,
        );
    }

    /// Counts a refused message of `input` and logs why (rate-limited by kind).
    fn refuse(&mut self, input: Input, kind: &'static str, now: f64, why: &dyn core::fmt::Display) {
        self.refused.add(input);
        let text = format!("{}: refused: {why}", self.topic(input));
        self.warn(Some(input), kind, now, text);
    }

    /// A message of `input` that did not decode (`what`: the middleware's reason) at `now`:
    /// counted and logged as a refusal; a cloud or odometry that does not decode counts as
    /// none.
    pub fn on_undecodable(&mut self, input: Input, what: &str, now: f64) {
        self.clock(now);
        match input {
            Input::Points => self.points_rx.clear(),
            Input::Odom => self.odom_rx.clear(),
            _ => {}
        }
        let what = convert::peer_text(what);
        self.refuse(
            input,
            "undecodable",
            now,
            &format_args!("did not decode: {what}"),
        );
    }

    /// A lidar cloud arrived at `now` (the node's clock, s). A refused cloud counts as none:
    /// the robot stops until the next good one.
    ///
    /// The cloud is placed in the body frame by `lidar.mount` when given, else through TF
    /// from its `header.frame_id` at its stamp; a cloud TF cannot place is refused.
    pub fn on_cloud(&mut self, msg: &PointCloud2, now: f64) {
        self.clock(now);
        let mount = match self.lidar_mount {
            Some(m) => Some(m),
            None => match self.mount_of(&msg.header.frame_id, msg.header.stamp, "lidar.mount") {
                Ok(m) => m.map(|m| m.cast()),
                Err(why) => {
                    self.points_rx.clear();
                    return self.refuse(Input::Points, "no transform", now, &why);
                }
            },
        };
        match convert::cloud_points(msg, mount.as_ref(), self.limits, &mut self.cloud) {
            Ok(read) => {
                self.cloud_rings = read.rings();
                self.cloud_stamp = msg.header.stamp;
                self.points_rx
                    .take(msg.header.stamp, now, &self.params.rates);
            }
            Err(e) => {
                self.points_rx.clear();
                self.refuse(Input::Points, e.kind(), now, &e);
            }
        }
    }

    /// A camera image arrived at `now`.
    ///
    /// With `camera.mount_from_tf`, the camera is placed through TF from the image's
    /// `header.frame_id` at its stamp (the tile footprints computed again when it has moved by
    /// more than a millimetre or a milliradian); an image TF cannot place is refused, and the
    /// cycles go on lidar-only.
    pub fn on_image(&mut self, msg: &Image, now: f64) {
        self.clock(now);
        if self.params.camera.mount_from_tf {
            let pose = match self.mount_of(
                &msg.header.frame_id,
                msg.header.stamp,
                "camera.mount_from_tf: false, with navigator.camera's pose,",
            ) {
                Ok(m) => m.unwrap_or_else(Isometry3::identity),
                Err(why) => return self.refuse(Input::Image, "no transform", now, &why),
            };
            if let Err(e) = self.place_camera(pose, &msg.header.frame_id, now) {
                return self.refuse(Input::Image, "bad mount", now, &e);
            }
        }
        match convert::image_rgb(msg, &mut self.image) {
            Ok(()) => {
                self.image_rx
                    .take(msg.header.stamp, now, &self.params.rates);
                self.image_frame.clone_from(&msg.header.frame_id);
                self.image_new = true;
            }
            Err(e) => self.refuse(Input::Image, e.kind(), now, &e),
        }
    }

    /// Camera intrinsics arrived at `now`. With `camera.use_camera_info`, the first valid
    /// ones are latched and the tile footprints computed for them; others replace them only
    /// once they have held for `camera.info_settle_s` and the images arriving are their size.
    /// The classifier, every memory and the recovery state stay either way.
    pub fn on_camera_info(&mut self, msg: &CameraInfo, now: f64) {
        self.clock(now);
        if !self.params.camera.use_camera_info {
            return;
        }
        let k = match convert::intrinsics(msg) {
            Ok(k) => k,
            Err(e) => return self.refuse(Input::CameraInfo, e.kind(), now, &e),
        };
        let image = (self.image.width > 0).then_some((self.image.width, self.image.height));
        let c = self.params.camera;
        match self
            .camera
            .offer(&k, now, c.info_tolerance, c.info_settle_s, image)
        {
            Offer::Same => {}
            Offer::Kept => {
                self.health.camera_info_kept_out += 1;
                let latched = self.camera.latched().copied().unwrap_or(k);
                let text = format!(
                    "{}: intrinsics {} differ from the latched {}; kept the latched ones (others \
                     replace them once they hold for camera.info_settle_s = {} s and match the \
                     images)",
                    self.topic(Input::CameraInfo),
                    describe(&k),
                    describe(&latched),
                    c.info_settle_s
                );
                self.warn(Some(Input::CameraInfo), "kept out", now, text);
            }
            offer @ (Offer::First | Offer::Replace) => {
                if let Err(e) = self.set_intrinsics(k) {
                    let e = ConvertError::Intrinsics(e.to_string());
                    return self.refuse(Input::CameraInfo, e.kind(), now, &e);
                }
                self.camera.latch(k);
                let verb = if offer == Offer::First {
                    "latched"
                } else {
                    self.health.camera_info_replaced += 1;
                    "replaced the latched ones"
                };
                let text = format!(
                    "camera intrinsics from {}: {}; {verb} (tile footprints computed, every \
                     memory kept)",
                    self.topic(Input::CameraInfo),
                    describe(&k)
                );
                self.logs.push(Level::Info, text);
            }
        }
    }

    /// The transform from a sensor's `frame` into the body frame at `stamp` (the latest
    /// transforms for a zero stamp), `None` for the body frame itself. `override_hint` names
    /// the parameter that places a sensor without TF.
    fn mount_of(
        &self,
        frame: &str,
        stamp: Time,
        override_hint: &str,
    ) -> Result<Option<Isometry3<f64>>, String> {
        let frame = frame_name(frame);
        let base = frame_name(&self.params.frames.base);
        if frame.is_empty() {
            return Err(format!(
                "no header.frame_id to place it by TF ({override_hint} places a sensor without TF)"
            ));
        }
        if frame == base {
            return Ok(None);
        }
        self.tf
            .lookup(base, frame, stamp_time(stamp))
            .map(Some)
            .map_err(|e| format!("{e} ({override_hint} places a sensor without TF)"))
    }

    /// Sets the camera's pose in the body frame, when it moved.
    fn place_camera(
        &mut self,
        pose: Isometry3<f64>,
        frame: &str,
        now: f64,
    ) -> Result<(), NodeError> {
        let old = self.navigator.config().camera;
        let moved = (old.pose().translation.vector - pose.translation.vector).norm();
        let turned = old.pose().rotation.angle_to(&pose.rotation);
        // A millimetre, or a milliradian (5 mm at the tiles' 5 m range), is far below a cell.
        if moved <= 1e-3 && turned <= 1e-3 && self.camera_placed {
            return Ok(());
        }
        let camera =
            Camera::new(*old.intrinsics(), pose, old.max_range()).map_err(NavigatorError::from)?;
        self.navigator.set_camera(camera)?;
        self.params.navigator.camera = camera;
        let t = pose.translation.vector;
        let axis = pose.rotation * nalgebra::Vector3::z();
        let text = format!(
            "camera mount from TF ({} -> {}): at ({:.3}, {:.3}, {:.3}) m, looking along ({:.2}, \
             {:.2}, {:.2}); tile footprints computed",
            self.params.frames.base,
            convert::peer_text(frame_name(frame)),
            t.x,
            t.y,
            t.z,
            axis.x,
            axis.y,
            axis.z
        );
        if self.camera_placed {
            self.event(Input::Image, "camera moved", now, text);
        } else {
            self.logs.push(Level::Info, text);
        }
        self.camera_placed = true;
        Ok(())
    }

    /// Transforms arrived on `/tf` (`is_static` false) or `/tf_static` at `now`. Each is
    /// checked on its own: a refused one is counted and logged, the others are kept.
    pub fn on_tf(&mut self, msg: &TfMessage, is_static: bool, now: f64) {
        self.clock(now);
        let input = if is_static {
            Input::TfStatic
        } else {
            Input::Tf
        };
        let mut first: Option<TfError> = None;
        for t in &msg.transforms {
            if let Err(e) = self.tf.insert_msg(t, is_static) {
                self.refused.add(input);
                first.get_or_insert(e);
            }
        }
        if let Some(e) = first {
            let text = format!("{}: transform refused: {e}", self.topic(input));
            self.warn(Some(input), e.kind(), now, text);
        }
    }

    fn set_intrinsics(&mut self, intrinsics: PinholeIntrinsics) -> Result<(), NodeError> {
        let old = self.navigator.config().camera;
        if *old.intrinsics() == intrinsics {
            return Ok(());
        }
        let camera =
            Camera::new(intrinsics, *old.pose(), old.max_range()).map_err(NavigatorError::from)?;
        self.navigator.set_camera(camera)?;
        self.params.navigator.camera = camera;
        Ok(())
    }

    /// Odometry arrived at `now`. A position or heading change from the last message beyond
    /// `odom.max_jump_m` or `odom.max_jump_rad` is a jump (an odometry reset): every memory
    /// held in odom is forgotten and a goal, which is in odom too, is aborted.
    pub fn on_odom(&mut self, msg: &Odometry, now: f64) {
        self.clock(now);
        let (pose, twist) = match convert::odometry(msg, &self.params.frames.odom) {
            Ok(state) => state,
            Err(e) => {
                self.odom_rx.clear();
                return self.refuse(Input::Odom, e.kind(), now, &e);
            }
        };
        if let Some((prev, _)) = self.odom {
            let moved = prev.position().distance(pose.position());
            let turned = wrap_angle(pose.yaw - prev.yaw).abs();
            let o = self.params.odom;
            if moved > o.max_jump_m || turned > o.max_jump_rad {
                self.odometry_jumped(moved, turned, now);
            }
        }
        self.odom = Some((pose, twist));
        self.odom_rx.take(msg.header.stamp, now, &self.params.rates);
        if self.params.tf.publish_odom {
            // The node publishes this transform; its own buffer takes it as the robot's would.
            let t =
                convert::odom_transform(msg, &self.params.frames.odom, &self.params.frames.base);
            if let Err(e) = self.tf.insert_msg(&t, false) {
                let text = format!(
                    "{}: odom -> base transform not kept: {e}",
                    self.topic(Input::Odom)
                );
                self.warn(Some(Input::Odom), e.kind(), now, text);
            }
        }
    }

    fn odometry_jumped(&mut self, moved: f64, turned: f64, now: f64) {
        self.navigator.reset_odom();
        self.health.odom_jumps += 1;
        let why = format!(
            "odometry jumped {moved:.2} m and {turned:.2} rad between two messages; every memory \
             held in odom was reset"
        );
        if self.goal.is_some() {
            self.abort(AbortReason::OdometryJump, why, now);
        } else {
            let text = format!("{}: {why}", self.topic(Input::Odom));
            self.warn(Some(Input::Odom), "jump", now, text);
        }
    }

    /// A goal arrived at `now`: the navigator drives to it from the next cycle on. A goal in
    /// another frame than odom is placed in odom through TF at its stamp (by the latest
    /// transforms when TF does not cover its stamp, as the log says); one in a frame above
    /// odom (`map`) is placed again every cycle, so that the localisation's corrections move
    /// it. It is refused, and a goal being driven to kept, when TF cannot place it or it is
    /// not finite, when no odometry has come to measure its distance, or when it lies farther
    /// than `goal.max_distance_m`.
    pub fn on_goal(&mut self, msg: &PoseStamped, now: f64) {
        self.clock(now);
        let frame = frame_name(&msg.header.frame_id);
        let odom = frame_name(&self.params.frames.odom).to_owned();
        let mut held_in = None;
        let mut placed = String::new();
        let g = if frame.is_empty() || frame == odom {
            match convert::goal(msg, &self.params.frames.odom) {
                Ok(g) => g,
                Err(e) => return self.refuse_goal(e.kind(), now, e.to_string()),
            }
        } else {
            let p = &msg.pose.position;
            if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                let e = ConvertError::BadPose("goal position");
                return self.refuse_goal(e.kind(), now, e.to_string());
            }
            let point = Point3::new(p.x, p.y, p.z);
            let t = match self.odom_from(frame, msg.header.stamp) {
                Ok((t, latest)) => {
                    placed = latest.into();
                    t
                }
                Err(e) => return self.refuse_goal("no transform", now, e.to_string()),
            };
            let q = t * point;
            if self.tf.is_above(frame, &odom) {
                held_in = Some((frame.to_owned(), point));
            }
            placed = format!(
                " from ({:.2}, {:.2}) in {}{placed}",
                p.x,
                p.y,
                convert::peer_text(frame)
            );
            Point2::new(q.x, q.y)
        };
        let Some((pose, _)) = self.odom else {
            let why = "no odometry yet to measure the goal's distance".to_string();
            return self.refuse_goal("no odometry", now, why);
        };
        let d = pose.position().distance(g);
        let max = self.params.goal.max_distance_m;
        if d > max {
            let why = format!(
                "goal is {d:.1} m from the robot, farther than goal.max_distance_m = {max}"
            );
            return self.refuse_goal("too far", now, why);
        }
        // The same goal again (RViz clicked twice, a peer that repeats it) goes on as it was.
        let tolerance = self.params.navigator.goal_tolerance;
        if let Some(old) = &mut self.goal
            && !old.path
            && old.at.distance(g) <= tolerance
        {
            old.at = g;
            old.held_in = held_in;
            return;
        }
        if self.goal.is_some() {
            self.end(GoalOutcome::Replaced);
            self.navigator.end_goal();
        }
        let ticket = self.ticket();
        self.goal = Some(ActiveGoal {
            ticket,
            path: false,
            at: g,
            held_in,
            best: d,
            best_at: now,
        });
        self.ended = None;
        let text = format!(
            "goal ({:.2}, {:.2}) in {}{placed}, {d:.1} m away",
            g.x, g.y, self.params.frames.odom
        );
        self.event(Input::Goal, "accepted", now, text);
    }

    /// A path to follow arrived at `now` (a `FollowPath` goal): its poses are placed in odom
    /// through TF at its stamp (by the latest transforms when TF does not cover it) and the
    /// navigator follows it to its last pose, the goal ([`Navigator::follow_path`]). A path
    /// that comes while a goal is being driven to takes its place as a global planner's
    /// replan does: the old goal ends [`GoalOutcome::Replaced`], every memory and the
    /// recovery's state stay, and the no-progress clock only restarts when the new path
    /// leaves less to go. A refused path leaves the goal being driven to as it was.
    ///
    /// # Errors
    /// [`PathRefusal::InvalidPath`] for no pose, one that is not finite, more than
    /// [`vern_nav::MAX_PATH_POINTS`], or none within `goal.max_distance_m` of the robot;
    /// [`PathRefusal::Transform`] when TF cannot place its frame; [`PathRefusal::NoOdometry`]
    /// before odometry.
    pub fn on_path(&mut self, msg: &Path, now: f64) -> Result<GoalTicket, PathRefusal> {
        self.clock(now);
        let refused = self.place_path(msg);
        let (points, placed) = match refused {
            Ok(p) => p,
            Err(e) => {
                let kind = match &e {
                    PathRefusal::InvalidPath(_) => "invalid path",
                    PathRefusal::Transform(_) => "no transform",
                    PathRefusal::NoOdometry => "no odometry",
                };
                self.refuse(Input::Goal, kind, now, &format_args!("path refused: {e}"));
                return Err(e);
            }
        };
        let Some((pose, _)) = self.odom else {
            return Err(PathRefusal::NoOdometry);
        };
        let here = pose.position();
        let near = points
            .iter()
            .map(|p| p.distance(here))
            .fold(f64::INFINITY, f64::min);
        let max = self.params.goal.max_distance_m;
        if near > max {
            let e = PathRefusal::InvalidPath(format!(
                "the path's nearest pose is {near:.1} m from the robot, farther than \
                 goal.max_distance_m = {max}"
            ));
            self.refuse(
                Input::Goal,
                "too far",
                now,
                &format_args!("path refused: {e}"),
            );
            return Err(e);
        }
        if let Err(e) = self.navigator.follow_path(&points) {
            let e = PathRefusal::InvalidPath(e.to_string());
            self.refuse(
                Input::Goal,
                "invalid path",
                now,
                &format_args!("path refused: {e}"),
            );
            return Err(e);
        }
        let end = points[points.len() - 1];
        let left = self.navigator.remaining_path(here).unwrap_or(0.0);
        let (best, best_at) = match &self.goal {
            Some(old) if left >= old.best - self.params.goal.progress_m => (old.best, old.best_at),
            _ => (left, now),
        };
        if self.goal.is_some() {
            self.end(GoalOutcome::Replaced);
        }
        let ticket = self.ticket();
        self.goal = Some(ActiveGoal {
            ticket,
            path: true,
            at: end,
            held_in: None,
            best,
            best_at,
        });
        self.ended = None;
        let text = format!(
            "path of {} poses to ({:.2}, {:.2}) in {}{placed}, {left:.1} m to go",
            points.len(),
            end.x,
            end.y,
            self.params.frames.odom
        );
        self.event(Input::Goal, "path", now, text);
        Ok(ticket)
    }

    /// The transform from `frame` into odom at `stamp`, or by the latest transforms when TF
    /// does not cover the stamp; with the log's note of the latter ("" for the former).
    fn odom_from(
        &self,
        frame: &str,
        stamp: Time,
    ) -> Result<(Isometry3<f64>, &'static str), TfError> {
        let odom = frame_name(&self.params.frames.odom);
        match self.tf.lookup(odom, frame, stamp_time(stamp)) {
            Ok(t) => Ok((t, "")),
            Err(TfError::Extrapolation { .. }) => self.tf.lookup(odom, frame, None).map(|t| {
                (
                    t,
                    " (placed by the latest transforms: TF does not cover its stamp)",
                )
            }),
            Err(e) => Err(e),
        }
    }

    /// A path's poses in odom, and how they were placed for the log.
    fn place_path(&self, msg: &Path) -> Result<(Vec<Point2<Odom>>, String), PathRefusal> {
        let invalid = |why: String| Err(PathRefusal::InvalidPath(why));
        if msg.poses.is_empty() {
            return invalid("the path has no pose".into());
        }
        if msg.poses.len() > vern_nav::MAX_PATH_POINTS {
            return invalid(format!(
                "the path has {} poses, more than {}",
                msg.poses.len(),
                vern_nav::MAX_PATH_POINTS
            ));
        }
        // Nav2 stamps a path's header; a pose's own frame stands in when it has none.
        let header = if msg.header.frame_id.is_empty() {
            &msg.poses[0].header
        } else {
            &msg.header
        };
        let frame = frame_name(&header.frame_id);
        let odom = frame_name(&self.params.frames.odom);
        let (t, placed) = if frame.is_empty() || frame == odom {
            (Isometry3::identity(), String::new())
        } else {
            match self.odom_from(frame, header.stamp) {
                Ok((t, latest)) => (t, format!(" from {}{latest}", convert::peer_text(frame))),
                Err(e) => return Err(PathRefusal::Transform(e.to_string())),
            }
        };
        let mut points = Vec::with_capacity(msg.poses.len());
        for (i, pose) in msg.poses.iter().enumerate() {
            let p = &pose.pose.position;
            if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                return invalid(format!("pose {i} of the path is not finite"));
            }
            let q = t * Point3::new(p.x, p.y, p.z);
            points.push(Point2::new(q.x, q.y));
        }
        Ok((points, placed))
    }

    /// A goal held in a frame above odom, placed in odom by the latest transforms; where TF
    /// no longer places it, it stays where it was last placed.
    fn replace_goal(&mut self, now: f64) {
        let Some(goal) = &self.goal else { return };
        let Some((frame, point)) = &goal.held_in else {
            return;
        };
        match self.tf.lookup(&self.params.frames.odom, frame, None) {
            Ok(t) => {
                let q = t * point;
                if let Some(goal) = &mut self.goal {
                    goal.at = Point2::new(q.x, q.y);
                }
            }
            Err(e) => {
                let text = format!("goal kept where it was last placed in odom: {e}");
                self.warn(Some(Input::Goal), "goal not placed", now, text);
            }
        }
    }

    fn refuse_goal(&mut self, kind: &'static str, now: f64, why: String) {
        self.refuse(Input::Goal, kind, now, &why);
        if self.goal.is_none() {
            self.ended = Some(format!("goal refused: {why}"));
        }
    }

    /// A cancel arrived at `now`: the goal is dropped and the robot stops.
    pub fn on_cancel(&mut self, now: f64) {
        self.clock(now);
        if self.goal.is_some() {
            self.end(GoalOutcome::Canceled);
            self.navigator.end_goal();
            self.ended = Some("goal canceled".into());
            let text = format!("goal canceled by {}", self.topic(Input::Cancel));
            self.event(Input::Cancel, "canceled", now, text);
        }
    }

    /// A stop input arrived at `now`: `true` holds the robot at zero, `false` lets it go on.
    pub fn on_stop(&mut self, msg: &Bool, now: f64) {
        self.clock(now);
        if msg.data != self.held {
            self.held = msg.data;
            let text = if msg.data {
                format!("held at zero by {}", self.topic(Input::Stop))
            } else {
                format!("released by {}", self.topic(Input::Stop))
            };
            self.event(Input::Stop, "changed", now, text);
        }
    }

    /// Drops the goal: the robot stops.
    pub fn cancel(&mut self) {
        if self.goal.is_some() {
            self.end(GoalOutcome::Canceled);
            self.navigator.end_goal();
            self.ended = Some("goal canceled".into());
        }
    }

    fn abort(&mut self, reason: AbortReason, why: String, now: f64) -> Tick {
        self.end(GoalOutcome::Aborted(reason, why.clone()));
        self.navigator.end_goal();
        self.health.goals_aborted += 1;
        self.ended = Some(format!("goal aborted: {why}"));
        self.event(Input::Goal, "aborted", now, format!("goal aborted: {why}"));
        self.stop(format!("aborted: {why}"))
    }

    fn suffix(&self) -> String {
        use core::fmt::Write;
        let mut s = String::new();
        let list = |s: &mut String, label: &str, items: &mut dyn Iterator<Item = String>| {
            let items: Vec<String> = items.collect();
            if !items.is_empty() {
                let _ = write!(s, " [{label}: {}]", items.join(", "));
            }
        };
        let r = self.refused;
        list(
            &mut s,
            "refused",
            &mut Input::ALL
                .iter()
                .filter(|i| r.of(**i) > 0)
                .map(|i| format!("{} {}", r.of(*i), i.name())),
        );
        let h = self.health();
        list(
            &mut s,
            "deadline missed",
            &mut [
                (h.points_deadline_missed, Input::Points),
                (h.odom_deadline_missed, Input::Odom),
            ]
            .into_iter()
            .filter(|(n, _)| *n > 0)
            .map(|(n, i)| format!("{n} {}", i.name())),
        );
        list(
            &mut s,
            "dated by arrival",
            &mut [Input::Points, Input::Image, Input::Odom]
                .into_iter()
                .filter(|i| self.dating(*i) == Some(Dating::Arrival))
                .map(|i| i.name().to_string()),
        );
        if h.odom_jumps > 0 {
            let _ = write!(s, " [odometry jumps: {}]", h.odom_jumps);
        }
        let dropped = self.navigator.stats().dropped_frames;
        if dropped > 0 {
            let _ = write!(s, " [frames dropped: {dropped}]");
        }
        s
    }

    /// Every call brings the node's clock. One that went back (a wall clock stepped by NTP)
    /// makes every age a guess: what came before is taken as stale, and the robot waits for
    /// new data.
    fn clock(&mut self, now: f64) {
        if let Some(last) = self.last_now
            && now < last
        {
            self.points_rx.clear();
            self.odom_rx.clear();
            self.image_new = false;
            self.tf.clear_dynamic();
            let text = format!(
                "the node's clock went back by {:.3} s: every input waits for its next message",
                last - now
            );
            self.warn(None, "clock went back", now, text);
        }
        self.last_now = Some(now);
    }

    /// The node sent zero instead of the last tick's command (the cycle overran its deadline):
    /// the navigator is told before its next cycle, as when the controller holds the robot.
    pub fn command_withheld(&mut self) {
        self.withheld = true;
    }

    fn stop(&mut self, why: String) -> Tick {
        self.withheld = true;
        Tick {
            command: Twist2::ZERO,
            status: format!("{why}{}", self.suffix()),
            planned: false,
        }
    }

    /// One control cycle at `now` (the node's clock, s: ROS time, against which stamps are
    /// judged): the command and the status. The robot stops without a goal, while held, and
    /// while the lidar or odometry is older than `rates.stale_after_s`; an image older than
    /// `rates.image_stale_after_s`, or none, gives a lidar-only cycle. A goal ends when it is
    /// reached, and is aborted when its recovery fails or it has come no nearer by
    /// `goal.progress_m` in `goal.timeout_s`.
    pub fn tick(&mut self, now: f64) -> Tick {
        self.clock(now);
        self.replace_goal(now);
        let Some(goal) = &mut self.goal else {
            let why = self.ended.as_deref().unwrap_or("no goal");
            return self.stop(format!("idle: {why}"));
        };
        if self.held {
            // An operator's hold is not a lack of progress.
            goal.best_at = now;
            let why = format!("stopped: held by {}", self.topic(Input::Stop));
            return self.stop(why);
        }
        let g = goal.clone();
        let limits = self.params.goal;
        if now - g.best_at > limits.timeout_s {
            let why = format!(
                "no progress: came no nearer the goal by goal.progress_m = {} m in \
                 goal.timeout_s = {} s",
                limits.progress_m, limits.timeout_s
            );
            return self.abort(AbortReason::NoProgress, why, now);
        }
        let stale = self.params.rates.stale_after_s;
        let (pose, velocity) = match (self.odom, self.odom_rx.check(now, stale)) {
            (Some(o), Ok(())) => o,
            (_, age) => {
                let why = stale_reason(self.topic(Input::Odom), age.err().flatten());
                return self.stop(why);
            }
        };
        if let Err(age) = self.points_rx.check(now, stale) {
            return self.stop(stale_reason(self.topic(Input::Points), age));
        }
        let d = if g.path {
            self.navigator
                .remaining_path(pose.position())
                .unwrap_or_else(|| pose.position().distance(g.at))
        } else {
            pose.position().distance(g.at)
        };
        if d < g.best - limits.progress_m
            && let Some(goal) = &mut self.goal
        {
            goal.best = d;
            goal.best_at = now;
        }
        // The navigator's clock starts at the first cycle and never goes back.
        let epoch = *self.epoch.get_or_insert(now);
        let time = self.nav_time.map_or(now - epoch, |t| (now - epoch).max(t));
        self.nav_time = Some(time);
        let fresh_image = self.image_new
            && self
                .image_rx
                .age(now)
                .is_some_and(|a| a <= self.params.rates.image_stale_after_s);
        self.image_new = false;
        let view = if fresh_image {
            RgbImageView::new(self.image.width, self.image.height, &self.image.data).ok()
        } else {
            None
        };
        if std::mem::take(&mut self.withheld) {
            self.navigator.hold();
        }
        let frame = SensorFrame {
            cloud: &self.cloud,
            rings: self.cloud_rings,
            camera: view.map_or(CameraInput::None, CameraInput::Image),
            pose,
            velocity,
            time,
            collided: false,
        };
        match self.navigator.step(&frame, g.at) {
            Ok(out) => {
                if let Some(drop) = out.dropped {
                    let why = match self.navigator.dropped_frame_error() {
                        Some(e) => format!("{drop}: {e}"),
                        None => drop.to_string(),
                    };
                    let text = format!(
                        "{}: frame dropped, lidar-only cycle: {why}",
                        self.topic(Input::Image)
                    );
                    self.warn(Some(Input::Image), "frame dropped", now, text);
                }
                match out.status {
                    Status::Reached => {
                        self.end(GoalOutcome::Reached);
                        self.navigator.end_goal();
                        self.ended = Some("goal reached".into());
                        let text = format!("goal ({:.2}, {:.2}) reached", g.at.x, g.at.y);
                        self.event(Input::Goal, "reached", now, text);
                    }
                    Status::Failed(f) => {
                        let why = format!("recovery failed: {f:?}");
                        return self.abort(AbortReason::RecoveryFailed, why, now);
                    }
                    _ => {}
                }
                Tick {
                    command: out.command,
                    status: format!("{}{}", status_text(out.status), self.suffix()),
                    planned: true,
                }
            }
            Err(e) => {
                let text = format!("cycle failed, stopped: {e}");
                self.warn(None, "cycle failed", now, text);
                self.stop(format!("error: {e}"))
            }
        }
    }

    /// `C_VA` as an OccupancyGrid in the body frame, stamped `stamp`.
    pub fn costmap(&self, stamp: Time) -> OccupancyGrid {
        convert::occupancy_grid(
            self.navigator.costmap(),
            self.navigator.vegetation().lethal_threshold(),
            &self.params.frames.base,
            stamp,
        )
    }
}

/// A stamp as TF looks it up: zero asks for the latest transforms.
fn stamp_time(stamp: Time) -> Option<f64> {
    (!stamp.is_zero()).then(|| stamp.as_secs_f64())
}

fn describe(k: &PinholeIntrinsics) -> String {
    format!(
        "{}x{} px, fx {:.1}, fy {:.1}, cx {:.1}, cy {:.1}",
        k.width, k.height, k.fx, k.fy, k.cx, k.cy
    )
}

fn stale_reason(topic: &str, age: Option<f64>) -> String {
    match age {
        Some(a) => format!("stale: the last {topic} is {a:.2} s old"),
        None => format!("stale: no {topic} yet"),
    }
}

/// The status line of a navigator status.
pub fn status_text(status: Status) -> String {
    match status {
        Status::Moving => "moving".into(),
        Status::Cautious(f) => format!("cautious: velocity limits scaled by {f:.2}"),
        Status::Frozen => "frozen: no admissible velocity".into(),
        Status::Recovering(p) => format!("recovering from {p:?}").to_lowercase(),
        Status::Reached => "reached".into(),
        Status::Failed(f) => format!("recovery failed: {f:?}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Header, PointField, Quaternion};

    /// The node's clock in these tests: a wall-clock time.
    const T0: f64 = 1.8e9;

    /// The defaults without a classifier, the camera placed by `navigator.camera`.
    fn params() -> Params {
        let mut p = Params::default();
        p.classifier.weights = None;
        p.camera.mount_from_tf = false;
        p
    }

    fn cloud_msg(points: &[[f32; 3]], rows: u32, stamp: Time) -> PointCloud2 {
        let mut msg = convert::point_cloud(points, rows as usize, "base_link", stamp).unwrap();
        msg.header.stamp = stamp;
        msg
    }

    /// A levelled 16-ring lidar 0.9 m up over flat, empty ground: its lower rings return the
    /// ground (z = 0 in the body frame) within 30 m, the others nothing.
    fn ground_points() -> Vec<[f32; 3]> {
        let mut v = Vec::with_capacity(16 * 360);
        for ring in 0..16 {
            let el = (-15.0f32 + 2.0 * ring as f32).to_radians();
            for a in 0..360 {
                let az = (a as f32).to_radians();
                let r = if el < 0.0 { 0.9 / -el.tan() } else { f32::NAN };
                v.push(if r <= 30.0 {
                    [r * az.cos(), r * az.sin(), 0.0]
                } else {
                    [f32::NAN; 3]
                });
            }
        }
        v
    }

    fn ground(stamp: Time) -> PointCloud2 {
        cloud_msg(&ground_points(), 16, stamp)
    }

    fn odom_at(x: f64, stamp: Time) -> Odometry {
        let mut o = Odometry {
            header: Header {
                frame_id: "odom".into(),
                stamp,
            },
            ..Default::default()
        };
        o.pose.pose.position.x = x;
        o.pose.pose.orientation = Quaternion::default();
        o
    }

    fn goal(x: f64) -> PoseStamped {
        let mut g = PoseStamped::default();
        g.header.frame_id = "odom".into();
        g.pose.position.x = x;
        g
    }

    fn stamp(t: f64) -> Time {
        Time::from_secs_f64(t)
    }

    /// A controller driving to a goal 5 m ahead on fresh inputs at `T0`.
    fn driving() -> Controller {
        let mut c = Controller::new(params()).unwrap();
        c.on_odom(&odom_at(0.0, stamp(T0)), T0);
        c.on_goal(&goal(5.0), T0);
        c.on_cloud(&ground(stamp(T0)), T0);
        let t = c.tick(T0);
        assert!(t.planned && t.command.vx > 0.0, "{t:?}");
        c
    }

    /// Fresh odometry and `cloud` at `t`, then a cycle.
    fn cycle(c: &mut Controller, cloud: &PointCloud2, t: f64) -> Tick {
        c.on_odom(&odom_at(0.0, stamp(t)), t);
        c.on_cloud(cloud, t);
        c.tick(t)
    }

    #[test]
    fn no_goal_means_zero() {
        let mut c = Controller::new(params()).unwrap();
        c.on_cloud(&ground(Time::default()), 0.0);
        c.on_odom(&odom_at(0.0, Time::default()), 0.0);
        let t = c.tick(0.1);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(t.status.starts_with("idle: no goal"), "{}", t.status);
    }

    #[test]
    fn fresh_inputs_drive_and_stale_ones_stop() {
        let mut c = Controller::new(params()).unwrap();
        c.on_odom(&odom_at(0.0, Time::default()), 0.0);
        c.on_goal(&goal(5.0), 0.0);
        let t = c.tick(0.0);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(t.status.contains("no /points yet"), "{}", t.status);
        c.on_cloud(&ground(Time::default()), 0.0);
        let t = c.tick(0.1);
        assert!(t.planned && t.command.vx > 0.0, "{t:?}");
        // Odometry keeps coming, the lidar stops.
        c.on_odom(&odom_at(0.0, Time::default()), 0.9);
        let t = c.tick(1.0);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(t.status.contains("/points is 1.00 s old"), "{}", t.status);
        assert_eq!(c.health().points_deadline_missed, 1);
        assert!(
            t.status.contains("[deadline missed: 1 points]"),
            "{}",
            t.status
        );
    }

    /// An empty cloud (a restarting driver, a filter whose transform failed) and one whose
    /// every point is NaN (mud on the lens) were taken as a clear view: the robot walked on.
    #[test]
    fn an_empty_or_all_nan_cloud_stops_the_robot_at_once() {
        let nan = cloud_msg(&[[f32::NAN; 3]; 16 * 360], 16, stamp(T0));
        let mut empty = ground(stamp(T0));
        empty.width = 0;
        empty.data.clear();
        for bad in [empty, nan] {
            let mut c = driving();
            // Three seconds of them, from the next cycle on.
            for k in 1..=30 {
                let now = T0 + f64::from(k) * 0.1;
                let mut msg = bad.clone();
                msg.header.stamp = stamp(now);
                let t = cycle(&mut c, &msg, now);
                assert_eq!(t.command, Twist2::ZERO);
                assert!(t.status.starts_with("stale: no /points"), "{}", t.status);
                assert!(
                    t.status.contains(&format!("[refused: {k} points]")),
                    "{}",
                    t.status
                );
            }
            // A good cloud again: on it goes, and standing through the gap started no
            // recovery.
            let t = cycle(&mut c, &ground(stamp(T0 + 3.1)), T0 + 3.1);
            assert!(
                t.command.vx > 0.0 && t.status.starts_with("moving"),
                "{t:?}"
            );
        }
    }

    #[test]
    fn clouds_stamped_2_s_behind_the_clock_are_stale() {
        let mut c = driving();
        assert_eq!(c.dating(Input::Points), Some(Dating::Stamp));
        let t = cycle(&mut c, &ground(stamp(T0 + 0.1 - 2.0)), T0 + 0.1);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(t.status.contains("/points is 2.00 s old"), "{}", t.status);
        // Stamped ahead of the clock: no fresher than its arrival.
        let t = cycle(&mut c, &ground(stamp(T0 + 60.0)), T0 + 0.2);
        assert!(t.command.vx > 0.0, "{t:?}");
        c.on_odom(&odom_at(0.0, stamp(T0 + 0.8)), T0 + 0.8);
        let t = c.tick(T0 + 0.8);
        assert_eq!(t.command, Twist2::ZERO, "{}", t.status);
    }

    #[test]
    fn zero_stamps_are_dated_by_arrival_and_the_status_says_so() {
        let mut c = Controller::new(params()).unwrap();
        c.on_odom(&odom_at(0.0, Time::default()), T0);
        c.on_goal(&goal(5.0), T0);
        c.on_cloud(&ground(Time::default()), T0);
        let t = c.tick(T0 + 0.1);
        assert!(t.command.vx > 0.0, "{t:?}");
        assert_eq!(c.dating(Input::Points), Some(Dating::Arrival));
        assert!(
            t.status.contains("[dated by arrival: points, odom]"),
            "{}",
            t.status
        );
    }

    #[test]
    fn at_the_goal_stops_and_forgets_it() {
        let mut c = Controller::new(params()).unwrap();
        c.on_odom(&odom_at(0.0, stamp(T0)), T0);
        c.on_goal(&goal(0.2), T0);
        c.on_cloud(&ground(stamp(T0)), T0);
        let t = c.tick(T0 + 0.05);
        assert_eq!(t.status, "reached");
        assert_eq!(t.command, Twist2::ZERO);
        assert!(c.goal().is_none());
        assert!(c.take_logs().iter().any(|l| l.text.contains("reached")));
        assert_eq!(c.tick(T0 + 0.1).status, "idle: goal reached");
    }

    #[test]
    fn a_refused_message_is_logged_once_an_interval_and_counted() {
        let mut c = Controller::new(params()).unwrap();
        let mut bad = ground(Time::default());
        bad.fields[0].datatype = PointField::FLOAT64;
        for i in 0..3 {
            c.on_cloud(&bad, f64::from(i));
        }
        let logs = c.take_logs();
        assert_eq!(logs.len(), 1, "{logs:?}");
        assert!(logs[0].text.contains("datatype 8"), "{}", logs[0].text);
        assert_eq!(c.refused().of(Input::Points), 3);
        // Once `logs.repeat_s` has passed, again, with the count held back.
        c.on_cloud(&bad, 12.0);
        let logs = c.take_logs();
        assert_eq!(logs.len(), 1, "{logs:?}");
        assert!(logs[0].text.contains("2 more"), "{}", logs[0].text);
        c.on_odom(&odom_at(0.0, Time::default()), 12.0);
        c.on_goal(&goal(5.0), 12.0);
        let t = c.tick(12.0);
        assert!(t.status.contains("refused: 4 points"), "{}", t.status);
    }

    /// One transform placing `child` in `parent` at (x, y, z), turned by `yaw`.
    fn tf_msg(parent: &str, child: &str, at: [f64; 3], yaw: f64, stamp: Time) -> TfMessage {
        TfMessage {
            transforms: vec![crate::msg::TransformStamped {
                header: Header {
                    stamp,
                    frame_id: parent.into(),
                },
                child_frame_id: child.into(),
                transform: crate::msg::Transform {
                    translation: crate::msg::Vector3 {
                        x: at[0],
                        y: at[1],
                        z: at[2],
                    },
                    rotation: Quaternion::from_yaw(yaw),
                },
            }],
        }
    }

    /// The ground cloud as a lidar 0.9 m above the body's origin gives it, in its own frame.
    fn ground_in_lidar(stamp: Time) -> PointCloud2 {
        let points: Vec<[f32; 3]> = ground_points()
            .into_iter()
            .map(|[x, y, z]| [x, y, z - 0.9])
            .collect();
        let mut msg = cloud_msg(&points, 16, stamp);
        msg.header.frame_id = "velodyne".into();
        msg
    }

    #[test]
    fn a_goal_in_a_frame_tf_does_not_know_is_refused_and_the_old_one_kept() {
        let mut c = driving();
        let mut map_goal = goal(1.0);
        map_goal.header.frame_id = "map".into();
        c.on_goal(&map_goal, T0);
        assert_eq!(c.goal(), Some(Point2::new(5.0, 0.0)));
        assert_eq!(c.refused().of(Input::Goal), 1);
        let logs = c.take_logs();
        assert!(
            logs.iter()
                .any(|l| l.text.contains("frame `map` is not in TF")),
            "{logs:?}"
        );
    }

    #[test]
    fn a_goal_in_map_is_placed_through_tf_and_follows_the_localisation() {
        let mut c = driving();
        // map -> odom: odom's origin at (3, 1) in map, turned a quarter.
        let turn = core::f64::consts::FRAC_PI_2;
        c.on_tf(
            &tf_msg("map", "odom", [3.0, 1.0, 0.0], turn, stamp(T0)),
            false,
            T0,
        );
        let mut g = goal(0.0);
        g.header.frame_id = "map".into();
        g.header.stamp = stamp(T0);
        (g.pose.position.x, g.pose.position.y) = (3.0, 5.0);
        c.on_goal(&g, T0);
        // (3, 5) in map is (0, 4) from odom's origin, which along odom's axes is (4, 0).
        let at = c.goal().unwrap();
        assert!((at.x - 4.0).abs() < 1e-9 && at.y.abs() < 1e-9, "{at:?}");
        // The localisation moves odom by 1 m along map's x: the goal moves in odom.
        c.on_tf(
            &tf_msg("map", "odom", [4.0, 1.0, 0.0], turn, stamp(T0 + 0.1)),
            false,
            T0 + 0.1,
        );
        cycle(&mut c, &ground(stamp(T0 + 0.1)), T0 + 0.1);
        let at = c.goal().unwrap();
        assert!(
            (at.x - 4.0).abs() < 1e-9 && (at.y - 1.0).abs() < 1e-9,
            "{at:?}"
        );
        // A goal stamped 60 s ago, which TF no longer covers, is placed by the latest
        // transforms and said so.
        g.header.stamp = stamp(T0 - 60.0);
        (g.pose.position.x, g.pose.position.y) = (4.0, 2.0);
        c.on_goal(&g, T0 + 2.0);
        let at = c.goal().unwrap();
        assert!((at.x - 1.0).abs() < 1e-9 && at.y.abs() < 1e-9, "{at:?}");
        let logs = c.take_logs();
        assert!(
            logs.iter().any(|l| l.text.contains("latest transforms")),
            "{logs:?}"
        );
    }

    #[test]
    fn a_goal_in_the_body_frame_is_placed_once() {
        let mut c = driving();
        c.on_tf(
            &tf_msg("odom", "base_link", [1.0, 0.0, 0.0], 0.0, stamp(T0)),
            false,
            T0,
        );
        let mut g = goal(2.0);
        g.header.frame_id = "base_link".into();
        g.header.stamp = stamp(T0);
        c.on_goal(&g, T0);
        assert_eq!(c.goal(), Some(Point2::new(3.0, 0.0)));
        // The body moves on; the goal stays where it was placed.
        c.on_tf(
            &tf_msg("odom", "base_link", [2.0, 0.0, 0.0], 0.0, stamp(T0 + 0.1)),
            false,
            T0 + 0.1,
        );
        cycle(&mut c, &ground(stamp(T0 + 0.1)), T0 + 0.1);
        assert_eq!(c.goal(), Some(Point2::new(3.0, 0.0)));
    }

    #[test]
    fn a_cloud_is_placed_by_tf_and_one_tf_cannot_place_stops_the_robot() {
        let mut c = Controller::new(params()).unwrap();
        c.on_odom(&odom_at(0.0, stamp(T0)), T0);
        c.on_goal(&goal(5.0), T0);
        c.on_cloud(&ground_in_lidar(stamp(T0)), T0);
        let t = c.tick(T0);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(t.status.contains("refused: 1 points"), "{}", t.status);
        let logs = c.take_logs();
        assert!(
            logs.iter()
                .any(|l| l.text.contains("frame `velodyne` is not in TF")
                    && l.text.contains("lidar.mount")),
            "{logs:?}"
        );
        // The mount on /tf_static: the cloud levelled 0.9 m up, and the robot drives.
        let t1 = T0 + 0.1;
        c.on_tf(
            &tf_msg(
                "base_link",
                "velodyne",
                [0.0, 0.0, 0.9],
                0.0,
                Time::default(),
            ),
            true,
            t1,
        );
        let t = cycle(&mut c, &ground_in_lidar(stamp(t1)), t1);
        assert!(t.planned && t.command.vx > 0.0, "{t:?}");
        // With the mount in the parameters, TF is not asked.
        let mut p = params();
        p.lidar.mount = Some(crate::params::Mount {
            position: [0.0, 0.0, 0.9],
            ..Default::default()
        });
        let mut c = Controller::new(p).unwrap();
        c.on_odom(&odom_at(0.0, stamp(T0)), T0);
        c.on_goal(&goal(5.0), T0);
        c.on_cloud(&ground_in_lidar(stamp(T0)), T0);
        let t = c.tick(T0);
        assert!(t.planned && t.command.vx > 0.0, "{t:?}");
    }

    #[test]
    fn the_camera_is_placed_by_tf_and_an_image_tf_cannot_place_is_refused() {
        let mut p = params();
        p.camera.mount_from_tf = true;
        let mut c = Controller::new(p).unwrap();
        let image = Image {
            header: Header {
                stamp: stamp(T0),
                frame_id: "camera_optical".into(),
            },
            width: 64,
            height: 48,
            encoding: "rgb8".into(),
            step: 192,
            data: vec![90; 192 * 48],
            ..Default::default()
        };
        c.on_image(&image, T0);
        assert_eq!(c.refused().of(Input::Image), 1);
        // The optical frame 0.5 m ahead, 1.0 m up, looking forward: z along the body's x, x
        // along its -y, y along its -z.
        let optical = nalgebra::UnitQuaternion::from_matrix(&nalgebra::Matrix3::new(
            0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
        ));
        let q = optical.quaternion();
        let mut mount = tf_msg(
            "base_link",
            "camera_optical",
            [0.5, 0.0, 1.0],
            0.0,
            Time::default(),
        );
        mount.transforms[0].transform.rotation = Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        };
        c.on_tf(&mount, true, T0);
        c.on_image(&image, T0);
        assert_eq!(c.refused().of(Input::Image), 1);
        let pose = *c.navigator().config().camera.pose();
        assert!((pose.translation.vector - nalgebra::Vector3::new(0.5, 0.0, 1.0)).norm() < 1e-9);
        assert!(pose.rotation.angle_to(&optical) < 1e-9);
        let logs = c.take_logs();
        assert!(
            logs.iter().any(|l| l.text.contains("camera mount from TF")),
            "{logs:?}"
        );
        // The same mount again recomputes nothing and logs nothing.
        c.on_image(&image, T0 + 0.1);
        assert!(c.take_logs().is_empty());
        // An image without a frame cannot be placed.
        let mut bare = image.clone();
        bare.header.frame_id.clear();
        c.on_image(&bare, T0 + 0.2);
        assert_eq!(c.refused().of(Input::Image), 2);
    }

    #[test]
    fn each_transform_of_a_message_is_checked_alone() {
        let mut c = Controller::new(params()).unwrap();
        let mut msg = tf_msg(
            "base_link",
            "velodyne",
            [0.0, 0.0, 0.9],
            0.0,
            Time::default(),
        );
        let mut bad = msg.transforms[0].clone();
        bad.child_frame_id = "camera".into();
        bad.transform.translation.x = f64::NAN;
        let mut looped = msg.transforms[0].clone();
        (looped.header.frame_id, looped.child_frame_id) = ("velodyne".into(), "base_link".into());
        msg.transforms.extend([bad, looped]);
        c.on_tf(&msg, true, T0);
        assert_eq!(c.refused().of(Input::TfStatic), 2);
        assert!(c.tf().knows("velodyne") && !c.tf().knows("camera"));
        // A /tf transform without a stamp is refused.
        c.on_tf(
            &tf_msg("odom", "base_link", [0.0; 3], 0.0, Time::default()),
            false,
            T0,
        );
        assert_eq!(c.refused().of(Input::Tf), 1);
        let t = c.tick(T0);
        assert!(t.status.contains("1 tf, 2 tf_static"), "{}", t.status);
    }

    #[test]
    fn with_publish_odom_odometry_places_the_body_in_tf() {
        let mut p = params();
        p.tf.publish_odom = true;
        let mut c = Controller::new(p).unwrap();
        c.on_odom(&odom_at(2.0, stamp(T0)), T0);
        let t = c.tf().lookup("odom", "base_link", None).unwrap();
        assert!((t.translation.vector.x - 2.0).abs() < 1e-12);
        let c = Controller::new(params()).unwrap();
        assert!(c.tf().is_empty());
    }

    /// A path in `frame` through `points`.
    fn path_msg(frame: &str, points: &[(f64, f64)]) -> Path {
        let mut msg = Path::default();
        msg.header.frame_id = frame.into();
        for &(x, y) in points {
            let mut p = PoseStamped::default();
            (p.pose.position.x, p.pose.position.y) = (x, y);
            msg.poses.push(p);
        }
        msg
    }

    #[test]
    fn a_path_is_followed_to_its_end_and_a_new_one_takes_its_place() {
        let mut c = Controller::new(params()).unwrap();
        c.on_odom(&odom_at(0.0, stamp(T0)), T0);
        let first = c
            .on_path(&path_msg("odom", &[(0.0, 0.0), (2.0, 1.0), (4.0, 1.0)]), T0)
            .unwrap();
        assert_eq!(c.goal(), Some(Point2::new(4.0, 1.0)));
        assert_eq!(c.goal_ticket(), Some(first));
        assert_eq!(c.navigator().followed_path().map(<[_]>::len), Some(3));
        let t = cycle(&mut c, &ground(stamp(T0)), T0);
        assert!(t.planned && t.command.vx > 0.0, "{t:?}");
        let (left, _) = c.progress().unwrap();
        assert!((left - (5f64.sqrt() + 2.0)).abs() < 0.05, "{left}");
        // A replan: the old goal ends replaced, the new one is driven to.
        let second = c
            .on_path(&path_msg("odom", &[(0.0, 0.0), (4.0, 0.0)]), T0 + 0.1)
            .unwrap();
        assert_ne!(first, second);
        assert_eq!(c.take_ended(), vec![(first, GoalOutcome::Replaced)]);
        // Reached at its end (odometry moving there in steps, not one jump).
        for x in [0.8, 1.6, 2.4, 3.2, 3.9] {
            c.on_odom(&odom_at(x, stamp(T0 + 0.2)), T0 + 0.2);
        }
        c.on_cloud(&ground(stamp(T0 + 0.2)), T0 + 0.2);
        c.tick(T0 + 0.2);
        assert_eq!(c.take_ended(), vec![(second, GoalOutcome::Reached)]);
        assert!(c.navigator().followed_path().is_none());
    }

    #[test]
    fn a_path_that_cannot_be_followed_is_refused_and_the_goal_kept() {
        let mut c = Controller::new(params()).unwrap();
        let p = path_msg("odom", &[(1.0, 0.0)]);
        assert_eq!(c.on_path(&p, T0), Err(PathRefusal::NoOdometry));
        c.on_odom(&odom_at(0.0, stamp(T0)), T0);
        let ticket = c.on_path(&p, T0).unwrap();
        assert!(matches!(
            c.on_path(&path_msg("odom", &[]), T0),
            Err(PathRefusal::InvalidPath(_))
        ));
        assert!(matches!(
            c.on_path(&path_msg("map", &[(1.0, 0.0)]), T0),
            Err(PathRefusal::Transform(_))
        ));
        assert!(matches!(
            c.on_path(&path_msg("odom", &[(100.0, 0.0)]), T0),
            Err(PathRefusal::InvalidPath(_))
        ));
        let mut nan = path_msg("odom", &[(1.0, 0.0)]);
        nan.poses[0].pose.position.y = f64::NAN;
        assert!(matches!(
            c.on_path(&nan, T0),
            Err(PathRefusal::InvalidPath(_))
        ));
        assert_eq!(c.goal_ticket(), Some(ticket));
        assert!(c.take_ended().is_empty());
        // A path in map, placed through TF.
        c.on_tf(
            &tf_msg("map", "odom", [1.0, 0.0, 0.0], 0.0, stamp(T0)),
            false,
            T0,
        );
        c.on_path(&path_msg("map", &[(1.0, 0.0), (3.0, 0.0)]), T0)
            .unwrap();
        assert_eq!(c.goal(), Some(Point2::new(2.0, 0.0)));
        // Canceled.
        let now = c.goal_ticket().unwrap();
        c.cancel();
        let ended = c.take_ended();
        assert_eq!(ended.last(), Some(&(now, GoalOutcome::Canceled)));
    }

    #[test]
    fn a_goal_1_km_away_is_refused_and_the_robot_never_moves() {
        let mut c = Controller::new(params()).unwrap();
        c.on_odom(&odom_at(0.0, stamp(T0)), T0);
        c.on_cloud(&ground(stamp(T0)), T0);
        c.on_goal(&goal(1000.0), T0);
        assert!(c.goal().is_none());
        let t = c.tick(T0);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(
            t.status
                .starts_with("idle: goal refused: goal is 1000.0 m from the robot"),
            "{}",
            t.status
        );
        // Without odometry a goal's distance is unknown: refused too.
        let mut c = Controller::new(params()).unwrap();
        c.on_goal(&goal(5.0), T0);
        assert!(c.goal().is_none());
        assert!(c.tick(T0).status.contains("no odometry yet"));
    }

    #[test]
    fn a_cancel_stops_the_robot_on_the_next_cycle() {
        let mut c = driving();
        c.on_cancel(T0 + 0.05);
        let t = cycle(&mut c, &ground(stamp(T0 + 0.1)), T0 + 0.1);
        assert_eq!(t.command, Twist2::ZERO);
        assert_eq!(t.status, "idle: goal canceled");
        assert!(c.goal().is_none());
    }

    #[test]
    fn the_stop_input_holds_the_robot_and_pauses_the_progress_clock() {
        let mut c = driving();
        c.on_stop(&Bool { data: true }, T0);
        // Held for longer than goal.timeout_s: not aborted, zero all along.
        for k in 1..=40 {
            let t = cycle(&mut c, &ground(stamp(T0 + f64::from(k))), T0 + f64::from(k));
            assert_eq!(t.command, Twist2::ZERO);
            assert!(
                t.status.starts_with("stopped: held by /vern/stop"),
                "{}",
                t.status
            );
        }
        c.on_stop(&Bool { data: false }, T0 + 40.5);
        let t = cycle(&mut c, &ground(stamp(T0 + 41.0)), T0 + 41.0);
        // Standing while held is not an entrapment: it drives on, no recovery.
        assert!(t.command.vx > 0.0 && t.status == "moving", "{t:?}");
        let logs = c.take_logs();
        assert!(
            logs.iter().any(|l| l.text.contains("held at zero")),
            "{logs:?}"
        );
        assert!(logs.iter().any(|l| l.text.contains("released")), "{logs:?}");
    }

    #[test]
    fn a_goal_that_makes_no_progress_is_aborted_and_the_robot_stays_at_zero() {
        let mut c = driving();
        // The odometry never moves (a robot held by something the sensors do not see).
        let mut t = c.tick(T0);
        for k in 1..=320 {
            let now = T0 + f64::from(k) * 0.1;
            t = cycle(&mut c, &ground(stamp(now)), now);
            if t.status.starts_with("aborted") {
                break;
            }
        }
        assert!(t.status.starts_with("aborted: no progress"), "{}", t.status);
        assert_eq!(t.command, Twist2::ZERO);
        assert_eq!(c.health().goals_aborted, 1);
        let t = cycle(&mut c, &ground(stamp(T0 + 33.0)), T0 + 33.0);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(
            t.status.starts_with("idle: goal aborted: no progress"),
            "{}",
            t.status
        );
        // A new goal drives again.
        c.on_goal(&goal(-5.0), T0 + 33.0);
        let t = cycle(&mut c, &ground(stamp(T0 + 33.1)), T0 + 33.1);
        assert!(t.planned, "{t:?}");
    }

    /// A recovery that starts at once and fails at once.
    struct Failing;

    impl vern_nav::vern_core::RecoveryBehavior for Failing {
        fn step(
            &mut self,
            _request: &vern_nav::vern_core::RecoveryRequest<'_>,
        ) -> vern_nav::vern_core::Result<vern_nav::vern_core::RecoveryStep> {
            Ok(vern_nav::vern_core::RecoveryStep::Failed(
                vern_nav::vern_core::RecoveryFailure::NoReachableSafePoint,
            ))
        }

        fn observe(
            &mut self,
            _obs: &vern_nav::vern_core::Observation,
        ) -> Option<vern_nav::vern_core::Phenomenon> {
            Some(vern_nav::vern_core::Phenomenon::Freezing)
        }
    }

    #[test]
    fn a_failed_recovery_aborts_the_goal() {
        let p = params();
        let nav = Navigator::standard(p.navigator.clone())
            .unwrap()
            .with_recovery(Box::new(Failing));
        let mut c = Controller::with_navigator(p, nav).unwrap();
        c.on_odom(&odom_at(0.0, stamp(T0)), T0);
        c.on_goal(&goal(5.0), T0);
        c.on_cloud(&ground(stamp(T0)), T0);
        let t = c.tick(T0);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(
            t.status.starts_with("aborted: recovery failed"),
            "{}",
            t.status
        );
        assert!(c.goal().is_none());
        let t = cycle(&mut c, &ground(stamp(T0 + 0.1)), T0 + 0.1);
        assert_eq!(t.command, Twist2::ZERO);
    }

    #[test]
    fn an_odometry_jump_resets_the_memories_and_aborts_the_goal() {
        let mut c = driving();
        c.on_odom(&odom_at(4.0, stamp(T0 + 0.1)), T0 + 0.1);
        assert!(c.goal().is_none());
        c.on_cloud(&ground(stamp(T0 + 0.2)), T0 + 0.2);
        let t = c.tick(T0 + 0.2);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(
            t.status
                .starts_with("idle: goal aborted: odometry jumped 4.00 m"),
            "{}",
            t.status
        );
        assert!(t.status.contains("[odometry jumps: 1]"), "{}", t.status);
        // A step of a few centimetres is walking, not a jump.
        c.on_odom(&odom_at(4.05, stamp(T0 + 0.3)), T0 + 0.3);
        assert_eq!(c.health().odom_jumps, 1);
    }

    fn info(fx: f64) -> CameraInfo {
        CameraInfo {
            width: 160,
            height: 120,
            k: [fx, 0.0, 80.0, 0.0, fx, 60.0, 0.0, 0.0, 1.0],
            ..Default::default()
        }
    }

    #[test]
    fn camera_info_is_latched_and_alternating_intrinsics_change_nothing() {
        let mut c = driving();
        let pose = *c.navigator().config().camera.pose();
        c.on_camera_info(&info(80.0), T0);
        assert_eq!(c.navigator().config().camera.intrinsics().width, 160);
        assert_eq!(*c.navigator().config().camera.pose(), pose);
        let logs = c.take_logs();
        assert!(logs.iter().any(|l| l.text.contains("latched")), "{logs:?}");
        let image = Image {
            width: 160,
            height: 120,
            encoding: "rgb8".into(),
            step: 480,
            data: vec![90; 480 * 120],
            ..Default::default()
        };
        for k in 1..40 {
            let now = T0 + f64::from(k) * 0.5;
            c.on_image(&image, now);
            c.on_camera_info(&info(if k % 2 == 0 { 80.0 } else { 84.0 }), now);
        }
        assert_eq!(c.navigator().config().camera.intrinsics().fx, 80.0);
        assert_eq!(c.health().camera_info_replaced, 0);
        assert_eq!(c.health().camera_info_kept_out, 20);
        // Warned of, at most once a `logs.repeat_s`.
        let warned = c
            .take_logs()
            .iter()
            .filter(|l| l.level == Level::Warn)
            .count();
        assert!((1..=2).contains(&warned), "{warned}");
        // Steady new intrinsics matching the images replace the latched ones.
        for k in 0..6 {
            c.on_camera_info(&info(84.0), T0 + 30.0 + f64::from(k) * 0.5);
        }
        assert_eq!(c.navigator().config().camera.intrinsics().fx, 84.0);
        assert_eq!(c.health().camera_info_replaced, 1);
        // The goal and the navigator's state went on through all of it.
        assert_eq!(c.goal(), Some(Point2::new(5.0, 0.0)));
        assert!(c.navigator().stats().cycles >= 1);
    }

    #[test]
    fn a_clock_that_goes_back_stops_the_robot_until_new_data_comes() {
        let mut c = driving();
        let t = c.tick(T0 - 5.0);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(t.status.starts_with("stale"), "{}", t.status);
        assert!(
            c.take_logs()
                .iter()
                .any(|l| l.text.contains("clock went back"))
        );
        let t = cycle(&mut c, &ground(stamp(T0 - 4.9)), T0 - 4.9);
        assert!(t.command.vx > 0.0, "{t:?}");
    }

    #[test]
    fn a_missing_classifier_folder_is_named() {
        let mut p = params();
        p.classifier.weights = Some("no/such/folder".into());
        let e = Controller::new(p).unwrap_err();
        assert!(matches!(e, NodeError::Weights { .. }));
        assert!(
            e.to_string()
                .contains("classifier.weights = no/such/folder"),
            "{e}"
        );
    }

    #[test]
    fn a_wrong_sized_image_gives_a_lidar_only_cycle() {
        let mut p = params();
        p.classifier.weights =
            Some(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../weights/vern-small"));
        let mut c = Controller::new(p).unwrap();
        c.on_odom(&odom_at(0.0, Time::default()), 0.0);
        c.on_goal(&goal(5.0), 0.0);
        c.on_cloud(&ground(Time::default()), 0.0);
        let portrait = Image {
            width: 48,
            height: 64,
            encoding: "rgb8".into(),
            step: 144,
            data: vec![90; 144 * 64],
            ..Default::default()
        };
        c.on_image(&portrait, 0.0);
        let t = c.tick(0.05);
        assert!(t.planned && t.command.vx > 0.0, "{t:?}");
        assert!(t.status.contains("[frames dropped: 1]"), "{}", t.status);
        let logs = c.take_logs();
        assert!(
            logs.iter().any(|l| l.text.contains("frame dropped")),
            "{logs:?}"
        );
    }

    #[test]
    fn a_flood_of_bad_messages_keeps_the_log_and_the_counts_bounded() {
        let mut c = Controller::new(params()).unwrap();
        for k in 0..10_000u32 {
            let mut bad = Image {
                width: 2,
                height: 2,
                step: 6,
                data: vec![0; 12],
                ..Default::default()
            };
            bad.encoding = format!("encoding-{k}-{}", "x".repeat(1000));
            c.on_image(&bad, f64::from(k) * 0.001);
            c.on_undecodable(Input::Goal, &"y".repeat(10_000), f64::from(k) * 0.001);
        }
        let logs = c.take_logs();
        assert!(logs.len() <= 4, "{}", logs.len());
        assert!(logs.iter().all(|l| l.text.chars().count() <= MAX_TEXT + 3));
        assert_eq!(c.refused().of(Input::Image), 10_000);
    }
}
