//! The node's logic without the middleware: messages in, one command a control cycle out.
//! [`crate::node`] moves messages between DDS and a [`Controller`]; tests drive one directly.

use std::collections::BTreeMap;

use nalgebra::Isometry3;
use vern_nav::vern_core::{Odom, Point2, Pose2, RgbImageView, Twist2};
use vern_nav::vern_costmap::{Camera, PinholeIntrinsics};
use vern_nav::vern_planner::DwaPlanner;
use vern_nav::{CameraInput, Navigator, NavigatorError, SensorFrame, Status};

use crate::convert::{self, ConvertError, RgbFrame};
use crate::msg::{CameraInfo, Image, OccupancyGrid, Odometry, PointCloud2, PoseStamped, Time};
use crate::params::Params;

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

/// How loud a log line is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Something the operator wants to know (a goal taken, reached).
    Info,
    /// Input refused or a cycle that could not plan.
    Warn,
}

/// A line for the node's log. The library prints nothing; the binary writes these to stderr.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogLine {
    /// Its level.
    pub level: Level,
    /// The text.
    pub text: String,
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

/// Counts of the messages refused, by topic.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Refused {
    /// Clouds.
    pub points: usize,
    /// Images.
    pub image: usize,
    /// Camera infos.
    pub camera_info: usize,
    /// Odometry messages.
    pub odom: usize,
    /// Goals.
    pub goal: usize,
}

/// The node's state: the navigator and the latest of each input.
pub struct Controller {
    params: Params,
    navigator: Navigator,
    lidar_mount: Option<Isometry3<f32>>,
    cloud: Vec<[f32; 3]>,
    /// The cloud's rows when it is organised (more than one).
    cloud_rings: Option<usize>,
    cloud_at: Option<f64>,
    image: RgbFrame,
    image_at: Option<f64>,
    image_new: bool,
    odom: Option<(Pose2<Odom>, Twist2)>,
    odom_at: Option<f64>,
    goal: Option<Point2<Odom>>,
    last_time: Option<f64>,
    refused: Refused,
    /// Reasons already logged, with how often each recurred since.
    seen: BTreeMap<String, usize>,
    logs: Vec<LogLine>,
}

impl core::fmt::Debug for Controller {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Controller")
            .field("navigator", &self.navigator)
            .field("goal", &self.goal)
            .field("refused", &self.refused)
            .finish_non_exhaustive()
    }
}

fn build_navigator(params: &Params) -> Result<Navigator, NodeError> {
    let planner = DwaPlanner::new(params.planner.clone()).map_err(NavigatorError::from)?;
    let mut nav = Navigator::standard(params.navigator)?.with_planner(Box::new(planner));
    if let Some(dir) = &params.classifier.weights {
        nav = nav.with_weights(dir).map_err(|source| NodeError::Weights {
            path: dir.clone(),
            source,
        })?;
    }
    Ok(nav)
}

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
        let lidar_mount =
            (!params.lidar.mount.is_identity()).then(|| params.lidar.mount.isometry().cast());
        Ok(Self {
            params,
            navigator,
            lidar_mount,
            cloud: Vec::new(),
            cloud_rings: None,
            cloud_at: None,
            image: RgbFrame::default(),
            image_at: None,
            image_new: false,
            odom: None,
            odom_at: None,
            goal: None,
            last_time: None,
            refused: Refused::default(),
            seen: BTreeMap::new(),
            logs: Vec::new(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The navigator.
    pub fn navigator(&self) -> &Navigator {
        &self.navigator
    }

    /// The goal being driven to, if any.
    pub fn goal(&self) -> Option<Point2<Odom>> {
        self.goal
    }

    /// Messages refused so far.
    pub fn refused(&self) -> Refused {
        self.refused
    }

    /// The log lines gathered since the last call.
    pub fn take_logs(&mut self) -> Vec<LogLine> {
        std::mem::take(&mut self.logs)
    }

    /// Logs a refusal the first time its reason appears; later ones are only counted.
    fn refuse(&mut self, topic: &str, e: &ConvertError) {
        let text = format!("{topic}: refused: {e}");
        let n = self.seen.entry(text.clone()).or_insert(0);
        *n += 1;
        if *n == 1 {
            self.logs.push(LogLine {
                level: Level::Warn,
                text: format!("{text} (logged once; later ones are counted in the status)"),
            });
        }
    }

    fn info(&mut self, text: String) {
        self.logs.push(LogLine {
            level: Level::Info,
            text,
        });
    }

    /// A lidar cloud arrived at `now` (the node's clock, s).
    pub fn on_cloud(&mut self, msg: &PointCloud2, now: f64) {
        match convert::cloud_points(msg, self.lidar_mount.as_ref(), &mut self.cloud) {
            Ok(rows) => {
                self.cloud_rings = (rows > 1).then_some(rows);
                self.cloud_at = Some(now);
            }
            Err(e) => {
                self.refused.points += 1;
                self.cloud_at = None;
                self.refuse(&self.params.topics.points.clone(), &e);
            }
        }
    }

    /// A camera image arrived.
    pub fn on_image(&mut self, msg: &Image, now: f64) {
        match convert::image_rgb(msg, &mut self.image) {
            Ok(()) => {
                self.image_at = Some(now);
                self.image_new = true;
            }
            Err(e) => {
                self.refused.image += 1;
                self.refuse(&self.params.topics.image.clone(), &e);
            }
        }
    }

    /// Camera intrinsics arrived: with `camera.use_camera_info`, a change of intrinsics
    /// rebuilds the navigator's camera (its tile footprints) with the same mount.
    pub fn on_camera_info(&mut self, msg: &CameraInfo) {
        if !self.params.camera.use_camera_info {
            return;
        }
        let intrinsics = match convert::intrinsics(msg) {
            Ok(i) => i,
            Err(e) => {
                self.refused.camera_info += 1;
                self.refuse(&self.params.topics.camera_info.clone(), &e);
                return;
            }
        };
        if *self.params.navigator.camera.intrinsics() != intrinsics
            && let Err(e) = self.set_intrinsics(intrinsics)
        {
            self.refused.camera_info += 1;
            self.refuse(
                &self.params.topics.camera_info.clone(),
                &ConvertError::Intrinsics(e.to_string()),
            );
        }
    }

    fn set_intrinsics(&mut self, intrinsics: PinholeIntrinsics) -> Result<(), NodeError> {
        let old = self.params.navigator.camera;
        let camera =
            Camera::new(intrinsics, *old.pose(), old.max_range()).map_err(NavigatorError::from)?;
        let mut params = self.params.clone();
        params.navigator.camera = camera;
        self.navigator = build_navigator(&params)?;
        self.params = params;
        self.info(format!(
            "camera intrinsics from {}: {}x{} px, fx {:.1}, fy {:.1}; navigator rebuilt",
            self.params.topics.camera_info,
            intrinsics.width,
            intrinsics.height,
            intrinsics.fx,
            intrinsics.fy
        ));
        Ok(())
    }

    /// Odometry arrived.
    pub fn on_odom(&mut self, msg: &Odometry, now: f64) {
        match convert::odometry(msg, &self.params.frames.odom) {
            Ok(state) => {
                self.odom = Some(state);
                self.odom_at = Some(now);
            }
            Err(e) => {
                self.refused.odom += 1;
                self.refuse(&self.params.topics.odom.clone(), &e);
            }
        }
    }

    /// A goal arrived: the navigator drives to it from the next cycle on.
    pub fn on_goal(&mut self, msg: &PoseStamped) {
        match convert::goal(msg, &self.params.frames.odom) {
            Ok(g) => {
                self.goal = Some(g);
                self.info(format!(
                    "goal ({:.2}, {:.2}) in {}",
                    g.x, g.y, self.params.frames.odom
                ));
            }
            Err(e) => {
                self.refused.goal += 1;
                self.refuse(&self.params.topics.goal.clone(), &e);
            }
        }
    }

    /// Drops the goal: the robot stops.
    pub fn cancel(&mut self) {
        self.goal = None;
    }

    fn suffix(&self) -> String {
        let r = self.refused;
        let total = r.points + r.image + r.camera_info + r.odom + r.goal;
        if total == 0 {
            String::new()
        } else {
            format!(
                " [refused: {} points, {} image, {} camera_info, {} odom, {} goal]",
                r.points, r.image, r.camera_info, r.odom, r.goal
            )
        }
    }

    fn stop(&self, why: String) -> Tick {
        Tick {
            command: Twist2::ZERO,
            status: format!("{why}{}", self.suffix()),
            planned: false,
        }
    }

    /// One control cycle at `now` (the node's monotonic clock, s): the command and the status.
    /// The robot stops without a goal, at the goal, and while the lidar or odometry is older
    /// than `rates.stale_after_s`; an image older than `rates.image_stale_after_s`, or none,
    /// gives a lidar-only cycle.
    pub fn tick(&mut self, now: f64) -> Tick {
        let stale = self.params.rates.stale_after_s;
        let age = |at: Option<f64>| at.map(|t| now - t);
        let Some(goal) = self.goal else {
            return self.stop("idle: no goal".into());
        };
        let (pose, velocity) = match (self.odom, age(self.odom_at)) {
            (Some(o), Some(a)) if a <= stale => o,
            (_, a) => {
                return self.stop(stale_reason(&self.params.topics.odom, a));
            }
        };
        match age(self.cloud_at) {
            Some(a) if a <= stale => {}
            a => return self.stop(stale_reason(&self.params.topics.points, a)),
        }
        // The navigator's clock must not go back; a stalled one it reports itself.
        let time = self.last_time.map_or(now, |t| now.max(t));
        self.last_time = Some(time);
        let fresh_image = self.image_new
            && age(self.image_at).is_some_and(|a| a <= self.params.rates.image_stale_after_s);
        self.image_new = false;
        let view = if fresh_image {
            RgbImageView::new(self.image.width, self.image.height, &self.image.data).ok()
        } else {
            None
        };
        let frame = SensorFrame {
            cloud: &self.cloud,
            rings: self.cloud_rings,
            camera: view.map_or(CameraInput::None, CameraInput::Image),
            pose,
            velocity,
            time,
            collided: false,
        };
        match self.navigator.step(&frame, goal) {
            Ok(out) => {
                if let Some(drop) = out.dropped {
                    let why = match self.navigator.dropped_frame_error() {
                        Some(e) => format!("{drop}: {e}"),
                        None => drop.to_string(),
                    };
                    let text = format!(
                        "{}: frame dropped, lidar-only cycle: {why}",
                        self.params.topics.image
                    );
                    let n = self.seen.entry(text.clone()).or_insert(0);
                    *n += 1;
                    if *n == 1 {
                        self.logs.push(LogLine {
                            level: Level::Warn,
                            text,
                        });
                    }
                }
                if out.status == Status::Reached {
                    self.goal = None;
                    self.info(format!("goal ({:.2}, {:.2}) reached", goal.x, goal.y));
                }
                Tick {
                    command: out.command,
                    status: format!("{}{}", status_text(out.status), self.suffix()),
                    planned: true,
                }
            }
            Err(e) => {
                let text = format!("cycle failed, stopped: {e}");
                self.logs.push(LogLine {
                    level: Level::Warn,
                    text: text.clone(),
                });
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

    fn params() -> Params {
        let mut p = Params::default();
        p.classifier.weights = None;
        p
    }

    fn empty_cloud() -> PointCloud2 {
        let field = |n: &str, o| PointField {
            name: n.into(),
            offset: o,
            datatype: PointField::FLOAT32,
            count: 1,
        };
        PointCloud2 {
            height: 1,
            width: 1,
            fields: vec![field("x", 0), field("y", 4), field("z", 8)],
            point_step: 12,
            row_step: 12,
            data: [f32::NAN; 3].iter().flat_map(|v| v.to_le_bytes()).collect(),
            ..Default::default()
        }
    }

    fn odom_at(x: f64) -> Odometry {
        let mut o = Odometry {
            header: Header {
                frame_id: "odom".into(),
                ..Default::default()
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

    #[test]
    fn no_goal_means_zero() {
        let mut c = Controller::new(params()).unwrap();
        c.on_cloud(&empty_cloud(), 0.0);
        c.on_odom(&odom_at(0.0), 0.0);
        let t = c.tick(0.1);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(t.status.starts_with("idle"), "{}", t.status);
    }

    #[test]
    fn fresh_inputs_drive_and_stale_ones_stop() {
        let mut c = Controller::new(params()).unwrap();
        c.on_goal(&goal(5.0));
        let t = c.tick(0.0);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(t.status.contains("no /odom yet"), "{}", t.status);
        c.on_odom(&odom_at(0.0), 0.0);
        c.on_cloud(&empty_cloud(), 0.0);
        let t = c.tick(0.1);
        assert!(t.planned && t.command.vx > 0.0, "{t:?}");
        // Odometry keeps coming, the lidar stops.
        c.on_odom(&odom_at(0.0), 0.9);
        let t = c.tick(1.0);
        assert_eq!(t.command, Twist2::ZERO);
        assert!(t.status.contains("/points is 1.00 s old"), "{}", t.status);
    }

    #[test]
    fn at_the_goal_stops_and_forgets_it() {
        let mut c = Controller::new(params()).unwrap();
        c.on_goal(&goal(0.2));
        c.on_odom(&odom_at(0.0), 0.0);
        c.on_cloud(&empty_cloud(), 0.0);
        let t = c.tick(0.05);
        assert_eq!(t.status, "reached");
        assert_eq!(t.command, Twist2::ZERO);
        assert!(c.goal().is_none());
        assert!(c.take_logs().iter().any(|l| l.text.contains("reached")));
    }

    #[test]
    fn a_refused_message_is_logged_once_and_counted() {
        let mut c = Controller::new(params()).unwrap();
        let mut bad = empty_cloud();
        bad.fields[0].datatype = PointField::FLOAT64;
        for i in 0..3 {
            c.on_cloud(&bad, f64::from(i));
        }
        let logs = c.take_logs();
        assert_eq!(logs.len(), 1, "{logs:?}");
        assert!(logs[0].text.contains("datatype 8"), "{}", logs[0].text);
        assert_eq!(c.refused().points, 3);
        c.on_goal(&goal(5.0));
        c.on_odom(&odom_at(0.0), 3.0);
        let t = c.tick(3.0);
        assert!(t.status.contains("refused: 3 points"), "{}", t.status);
        // A goal in another frame is refused, the old one kept.
        let mut map_goal = goal(1.0);
        map_goal.header.frame_id = "map".into();
        c.on_goal(&map_goal);
        assert_eq!(c.goal(), Some(Point2::new(5.0, 0.0)));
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
    fn camera_info_rebuilds_the_camera_with_its_mount() {
        let mut c = Controller::new(params()).unwrap();
        let pose = *c.params().navigator.camera.pose();
        let info = CameraInfo {
            width: 320,
            height: 240,
            k: [160.0, 0.0, 160.0, 0.0, 160.0, 120.0, 0.0, 0.0, 1.0],
            ..Default::default()
        };
        c.on_camera_info(&info);
        let cam = c.params().navigator.camera;
        assert_eq!(cam.intrinsics().width, 320);
        assert_eq!(*cam.pose(), pose);
        assert_eq!(c.navigator().config().camera.intrinsics().width, 320);
    }

    #[test]
    fn a_wrong_sized_image_gives_a_lidar_only_cycle() {
        let mut p = params();
        p.classifier.weights =
            Some(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../weights/vern-small"));
        let mut c = Controller::new(p).unwrap();
        c.on_goal(&goal(5.0));
        c.on_odom(&odom_at(0.0), 0.0);
        c.on_cloud(&empty_cloud(), 0.0);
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
        let logs = c.take_logs();
        assert!(
            logs.iter().any(|l| l.text.contains("frame dropped")),
            "{logs:?}"
        );
    }
}
