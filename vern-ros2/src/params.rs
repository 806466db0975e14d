//! The node's parameters: topic names, frames, rates, the sensors' mounts, the classifier's
//! folder, and the navigator's config (its body, cost map, planner and recovery), read from a
//! YAML file over the
//! defaults.

use std::path::PathBuf;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};
use serde_yaml_ng::Value;
use vern_nav::NavigatorConfig;
use vern_nav::vern_classify::DeviceChoice;

/// Why the parameters were refused.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// The file is not YAML, or a field has the wrong type or name.
    #[error("parameters: {0}")]
    Yaml(#[from] serde_yaml_ng::Error),
    /// A value out of its range.
    #[error("parameter `{field}` = {value}: {why}")]
    Invalid {
        /// The field, as a dotted path.
        field: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        why: &'static str,
    },
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

impl Topics {
    /// Every topic name, for a remap to rewrite.
    pub fn all_mut(&mut self) -> [&mut String; 18] {
        [
            &mut self.points,
            &mut self.image,
            &mut self.camera_info,
            &mut self.odom,
            &mut self.goal,
            &mut self.cancel,
            &mut self.stop,
            &mut self.cmd_vel,
            &mut self.costmap,
            &mut self.status,
            &mut self.tf,
            &mut self.tf_static,
            &mut self.clock,
            &mut self.follow_path,
            &mut self.guide_path,
            &mut self.rollout,
            &mut self.markers,
            &mut self.tiles_image,
        ]
    }
}

/// The node's topics (ROS names; the DDS topics are these with `rt` in front). Names without a
/// leading `/` resolve in the node's namespace, as a Nav2 node's do; `/tf` and `/tf_static`
/// are global, as tf2's are (a namespaced robot with its own TF remaps them to `tf` and
/// `tf_static`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Topics {
    /// `sensor_msgs/PointCloud2` in: the lidar.
    pub points: String,
    /// `sensor_msgs/Image` in: the camera (rgb8 or bgr8).
    pub image: String,
    /// `sensor_msgs/CameraInfo` in: the camera's intrinsics.
    pub camera_info: String,
    /// `nav_msgs/Odometry` in.
    pub odom: String,
    /// `geometry_msgs/PoseStamped` in: the goal, in any frame TF connects to odom (RViz's
    /// "2D Goal Pose" in `map`).
    pub goal: String,
    /// `std_msgs/Empty` in (reliable): cancels the goal; the robot stops.
    pub cancel: String,
    /// `std_msgs/Bool` in (reliable): `true` holds the robot at zero until `false`.
    pub stop: String,
    /// `geometry_msgs/Twist` out: the command.
    pub cmd_vel: String,
    /// `nav_msgs/OccupancyGrid` out: `C_VA`.
    pub costmap: String,
    /// `std_msgs/String` out: the navigator's status and why.
    pub status: String,
    /// `tf2_msgs/TFMessage` in: the transforms that change (and out, `odom` to the body, with
    /// `tf.publish_odom`).
    pub tf: String,
    /// `tf2_msgs/TFMessage` in (reliable, transient local): the transforms that never change,
    /// the sensors' mounts among them.
    pub tf_static: String,
    /// `rosgraph_msgs/Clock` in, with `use_sim_time`: the simulator's time.
    pub clock: String,
    /// The `nav2_msgs/action/FollowPath` action served (Nav2's `controller_server` serves
    /// `follow_path`, which `bt_navigator` calls).
    pub follow_path: String,
    /// `nav_msgs/Path` out, with `viz.enabled`: the guide path, in the body frame.
    pub guide_path: String,
    /// `nav_msgs/Path` out, with `viz.enabled`: the rollout of the command chosen.
    pub rollout: String,
    /// `visualization_msgs/MarkerArray` out, with `viz.enabled`: the tiles' footprints by
    /// class, the solids, the bumps and the unsafe spots.
    pub markers: String,
    /// `sensor_msgs/Image` out, with `viz.tiles_image`: the camera image with the tiles drawn.
    pub tiles_image: String,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            points: "points".into(),
            image: "image".into(),
            camera_info: "camera_info".into(),
            odom: "odom".into(),
            goal: "goal_pose".into(),
            cancel: "vern/cancel".into(),
            stop: "vern/stop".into(),
            cmd_vel: "cmd_vel".into(),
            costmap: "vern/costmap".into(),
            status: "vern/status".into(),
            tf: "/tf".into(),
            tf_static: "/tf_static".into(),
            clock: "/clock".into(),
            follow_path: "follow_path".into(),
            guide_path: "vern/guide_path".into(),
            rollout: "vern/rollout".into(),
            markers: "vern/markers".into(),
            tiles_image: "vern/tiles/image".into(),
        }
    }
}

/// The frames (REP-105).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Frames {
    /// The odometry frame: odometry's poses are in it, and goals are transformed into it.
    pub odom: String,
    /// The body frame: x forward, y left, z up from the ground under the robot. Clouds are
    /// transformed into it (through TF, or by `lidar.mount`), and the cost map is in it.
    pub base: String,
}

impl Default for Frames {
    fn default() -> Self {
        Self {
            odom: "odom".into(),
            base: "base_link".into(),
        }
    }
}

/// How a message's age is judged.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Freshness {
    /// Each topic by its first message: by the stamps when that message has one within
    /// `rates.max_clock_offset_s` of the node's clock, else by the arrival time (a driver that
    /// leaves stamps zero, or stamps on another clock).
    #[default]
    Auto,
    /// By `header.stamp` against the node's clock (a zero stamp is as old as the epoch).
    Stamp,
    /// By the time the node took the message.
    Arrival,
}

/// Rates and timeouts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rates {
    /// Control cycles a second: one command each, Hz.
    pub control_hz: f64,
    /// Cost maps published a second, Hz.
    pub costmap_hz: f64,
    /// A lidar or odometry message older than this stops the robot, s; also the loop's
    /// deadline: a cycle that takes longer sends zero, and so does the watchdog when no
    /// command has gone out for this long.
    pub stale_after_s: f64,
    /// An image older than this is not classified (the cycle runs on the lidar), s.
    pub image_stale_after_s: f64,
    /// How a message's age is judged. A message never counts as newer than its arrival, so a
    /// stamp from a clock that runs ahead cannot keep old data fresh.
    pub freshness: Freshness,
    /// With `freshness: auto`, stamps farther than this from the node's clock are on another
    /// clock (simulation time, a computer that never synchronised), s. Nearer ones are judged
    /// by the stamp, so a lagging pipeline stops the robot.
    pub max_clock_offset_s: f64,
}

impl Default for Rates {
    fn default() -> Self {
        Self {
            control_hz: 10.0,
            costmap_hz: 2.0,
            stale_after_s: 0.5,
            image_stale_after_s: 1.0,
            freshness: Freshness::Auto,
            max_clock_offset_s: 3600.0,
        }
    }
}

/// The goal's limits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalParams {
    /// A goal farther than this from the robot is refused, m: the node drives to local goals,
    /// within a few cost maps of the robot.
    pub max_distance_m: f64,
    /// A goal that has come no nearer by `progress_m` for this long is aborted, s; the robot
    /// stays at zero until a new goal arrives. Stale periods count; a hold on `topics.stop`
    /// does not.
    pub timeout_s: f64,
    /// What counts as progress towards the goal, m.
    pub progress_m: f64,
}

impl Default for GoalParams {
    fn default() -> Self {
        Self {
            max_distance_m: 30.0,
            timeout_s: 30.0,
            progress_m: 0.25,
        }
    }
}

/// When odometry is taken to have jumped (reset, relocalised) rather than moved.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OdomParams {
    /// A position change between two odometry messages beyond this is a jump, m: a walking
    /// robot covers a few centimetres between messages.
    pub max_jump_m: f64,
    /// A heading change between two odometry messages beyond this is a jump, rad.
    pub max_jump_rad: f64,
}

impl Default for OdomParams {
    fn default() -> Self {
        Self {
            max_jump_m: 1.0,
            max_jump_rad: 0.5,
        }
    }
}

/// How often a repeated warning is logged.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogParams {
    /// A warning of one kind on one topic is logged the first time, then at most once in
    /// this long with the count since, s.
    pub repeat_s: f64,
    /// Every log line also goes to `/rosout` (`rcl_interfaces/msg/Log`), where `ros2 topic
    /// echo /rosout`, rqt_console and a launch file's log see it, as every ROS 2 node's do.
    /// ROS's `--disable-rosout-logs` turns it off.
    pub rosout: bool,
}

impl Default for LogParams {
    fn default() -> Self {
        Self {
            repeat_s: 10.0,
            rosout: true,
        }
    }
}

/// A sensor's static transform into the body frame: its position and its roll, pitch and yaw
/// about the body's fixed x, y and z axes, in that order (rad).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Mount {
    /// `[x, y, z]` in the body frame, m.
    pub position: [f64; 3],
    /// Roll, rad.
    pub roll: f64,
    /// Pitch, rad.
    pub pitch: f64,
    /// Yaw, rad.
    pub yaw: f64,
}

impl Mount {
    /// The sensor-to-body transform.
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.position[0], self.position[1], self.position[2]),
            UnitQuaternion::from_euler_angles(self.roll, self.pitch, self.yaw),
        )
    }

    /// `true` for the identity (the cloud is in the body frame already).
    pub fn is_identity(&self) -> bool {
        *self == Self::default()
    }
}

/// The lidar.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lidar {
    /// The cloud's frame in the body frame, for a robot without TF: given, it is used
    /// whatever frame a cloud names. `null` (default): each cloud is transformed from its
    /// `header.frame_id` into the body frame through TF at its stamp, and a cloud TF cannot
    /// place is refused.
    pub mount: Option<Mount>,
    /// A cloud with fewer points of finite coordinates is refused and counts as no cloud: a
    /// covered, restarting or filtered-out lidar. A levelled 16-ring lidar sees the ground in
    /// every direction on its lower rings, thousands of points a scan.
    pub min_points: usize,
    /// A cloud with more points is refused before it is read (a 128-ring lidar at 4096
    /// columns has 524288).
    pub max_points: usize,
}

impl Default for Lidar {
    fn default() -> Self {
        Self {
            mount: None,
            min_points: 100,
            max_points: 524_288,
        }
    }
}

/// The camera; its mount and the intrinsics it starts with are `navigator.camera`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraParams {
    /// Take the intrinsics from `camera_info`: the first valid ones are latched and the tile
    /// footprints computed for them; `false` keeps `navigator.camera.intrinsics`.
    pub use_camera_info: bool,
    /// Take the camera's mount from TF: the body frame to each image's `header.frame_id` (its
    /// optical frame, z forward and y down as REP-103 has it) at its stamp, the tile
    /// footprints computed again when it moves; an image TF cannot place is refused. `false`
    /// keeps `navigator.camera`'s pose, for a robot without TF.
    pub mount_from_tf: bool,
    /// Intrinsics whose focal lengths and principal point differ from the latched ones by
    /// less than this share of the latched focal length are the same (a tile's footprint
    /// moves by less than that share of its distance).
    pub info_tolerance: f64,
    /// Different intrinsics replace the latched ones once every `camera_info` for this long
    /// has agreed with them and the images arriving have their size, s; intrinsics that come
    /// and go (two publishers, jitter) never do.
    pub info_settle_s: f64,
}

impl Default for CameraParams {
    fn default() -> Self {
        Self {
            use_camera_info: true,
            mount_from_tf: true,
            info_tolerance: 0.005,
            info_settle_s: 2.0,
        }
    }
}

/// What RViz is shown, at `rates.costmap_hz`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VizParams {
    /// Publish the guide path, the rollout and the markers.
    pub enabled: bool,
    /// Publish the camera image with the tiles drawn (an uncompressed image: mind a slow
    /// link).
    pub tiles_image: bool,
}

impl Default for VizParams {
    fn default() -> Self {
        Self {
            enabled: true,
            tiles_image: true,
        }
    }
}

/// The transform buffer of `/tf` and `/tf_static`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TfParams {
    /// How long the transforms of `/tf` are kept, s (tf2's buffer keeps 10).
    pub cache_s: f64,
    /// A time at most this far outside a link's stored transforms takes the nearest one, s
    /// (Nav2's `transform_tolerance`); further out, the lookup fails. A goal whose stamp TF
    /// does not cover is placed by the latest transforms, and the log says so.
    pub tolerance_s: f64,
    /// Publish `odom` to the body frame on `topics.tf` from each odometry message, for a
    /// robot whose odometry publishes no TF of its own (default `false`: two publishers of
    /// one transform make TF jump between them).
    pub publish_odom: bool,
}

impl Default for TfParams {
    fn default() -> Self {
        Self {
            cache_s: 10.0,
            tolerance_s: 0.2,
            publish_odom: false,
        }
    }
}

/// The classifier.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Classifier {
    /// A classifier folder (`classifier.json` and `classifier.safetensors`, as `train`
    /// writes); `null` runs without one: every lidar return keeps its cost, as the paper's
    /// DWA baseline does, and images are not used.
    pub weights: Option<PathBuf>,
    /// Where the network runs: `cpu` (default), `cuda` or `cuda:N` (a GPU, in a node built
    /// with the `cuda` feature).
    #[serde(default = "cpu")]
    pub device: String,
}

fn cpu() -> String {
    "cpu".to_owned()
}

impl Classifier {
    /// [`Classifier::device`] parsed.
    ///
    /// # Errors
    /// [`ParamsError::Invalid`] naming `classifier.device` when it is no device name.
    pub fn device_choice(&self) -> Result<DeviceChoice, ParamsError> {
        self.device.parse().map_err(|_| ParamsError::Invalid {
            field: "classifier.device",
            value: self.device.clone(),
            why: "must be cpu, cuda or cuda:N",
        })
    }
}

impl Default for Classifier {
    fn default() -> Self {
        Self {
            weights: Some(PathBuf::from("weights/vern-small")),
            device: cpu(),
        }
    }
}

/// The DDS participant.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dds {
    /// The local interface addresses DDS discovers and sends on (`["127.0.0.1"]` keeps it on
    /// this machine); empty uses every interface (default). `ROS_DOMAIN_ID` picks the domain.
    pub only_networks: Vec<std::net::IpAddr>,
    /// How the services of the `FollowPath` action carry a request's identity: as the ROS
    /// middleware of the robot's other nodes does.
    #[serde(default)]
    pub service_mapping: ServiceMappingChoice,
}

/// How a service's request identity goes on the wire, which differs between ROS 2's DDS
/// middlewares.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ServiceMappingChoice {
    /// By `RMW_IMPLEMENTATION`, as every ROS node of the robot reads it: `cyclone` for
    /// `rmw_cyclonedds_cpp`, else `enhanced` (`rmw_fastrtps_cpp`, ROS 2's default).
    #[default]
    Auto,
    /// In the sample's metadata, as Fast DDS's middleware (`rmw_fastrtps_cpp`) does.
    Enhanced,
    /// In a 16-byte header before the request, as Cyclone DDS's (`rmw_cyclonedds_cpp`) does.
    Cyclone,
}

impl ServiceMappingChoice {
    /// `Auto` resolved by the value of `RMW_IMPLEMENTATION` (`None`: unset).
    ///
    /// # Examples
    /// ```
    /// use vern_ros2::params::ServiceMappingChoice as S;
    /// assert_eq!(S::Auto.resolve(Some("rmw_cyclonedds_cpp")), S::Cyclone);
    /// assert_eq!(S::Auto.resolve(None), S::Enhanced);
    /// assert_eq!(S::Cyclone.resolve(Some("rmw_fastrtps_cpp")), S::Cyclone);
    /// ```
    pub fn resolve(self, rmw: Option<&str>) -> Self {
        match self {
            Self::Auto if rmw.is_some_and(|r| r.trim() == "rmw_cyclonedds_cpp") => Self::Cyclone,
            Self::Auto => Self::Enhanced,
            other => other,
        }
    }
}

/// Which navigator the node runs: the rest of a parameter file is laid over the preset's
/// defaults.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// VERN-rs: the paper's method and every addition ([`NavigatorConfig::default`]).
    #[default]
    Vern,
    /// The paper's method as written ([`NavigatorConfig::paper`]).
    Paper,
    /// The paper's DWA baseline on the lowest lidar slice, without a classifier
    /// ([`NavigatorConfig::dwa_baseline`]).
    DwaBaseline,
}

/// Every parameter of the node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// The preset whose defaults the rest is laid over.
    pub preset: Preset,
    /// The node's name.
    pub node_name: String,
    /// The node's namespace (`/`, or `/robot1` as `-r __ns:=/robot1` sets it); topic names
    /// without a leading `/` resolve in it.
    #[serde(default = "root_namespace")]
    pub namespace: String,
    /// ROS's simulated time: with `true`, the node's clock is the latest time on
    /// `topics.clock` (a simulator's), against which stamps are judged and with which the
    /// node stamps what it publishes; the robot is held at zero until a clock comes and
    /// whenever none has come for `rates.stale_after_s` of wall time (default `false`: the
    /// wall clock).
    #[serde(default)]
    pub use_sim_time: bool,
    /// The DDS participant's interfaces.
    pub dds: Dds,
    /// Topic names.
    pub topics: Topics,
    /// Frame names.
    pub frames: Frames,
    /// Rates and timeouts.
    pub rates: Rates,
    /// The goal's limits.
    pub goal: GoalParams,
    /// Odometry jumps.
    pub odom: OdomParams,
    /// Repeated warnings.
    pub logs: LogParams,
    /// The transform buffer.
    pub tf: TfParams,
    /// What RViz is shown.
    pub viz: VizParams,
    /// The lidar's mount and point limits.
    pub lidar: Lidar,
    /// The camera's intrinsics source.
    pub camera: CameraParams,
    /// The classifier's folder.
    pub classifier: Classifier,
    /// The navigator (the body, grid, slices, memories, solids, camera and its mount, tiles,
    /// `C_VA`, guide path, the Dynamic Window planner).
    pub navigator: NavigatorConfig,
}

impl Default for Params {
    fn default() -> Self {
        Self::preset(Preset::Vern)
    }
}

/// The text of a parameters file, of at most 1 MiB.
pub(crate) fn read_params_file(path: &std::path::Path) -> Result<String, ParamsError> {
    let io = |source| ParamsError::Io {
        path: path.to_path_buf(),
        source,
    };
    let len = std::fs::metadata(path).map_err(io)?.len();
    if len > 1 << 20 {
        return Err(io(std::io::Error::other(format!(
            "{len} bytes; a parameters file is at most 1 MiB"
        ))));
    }
    std::fs::read_to_string(path).map_err(io)
}

/// `name` resolved in namespace `ns`, as ROS resolves a topic name.
pub(crate) fn resolve_name(ns: &str, name: &str) -> String {
    if name.starts_with('/') {
        name.to_owned()
    } else if ns == "/" {
        format!("/{name}")
    } else {
        format!("{}/{name}", ns.trim_end_matches('/'))
    }
}

fn root_namespace() -> String {
    "/".to_owned()
}

impl Params {
    /// The defaults of `preset`: its navigator, and no classifier for the DWA baseline.
    pub fn preset(preset: Preset) -> Self {
        let (navigator, classifier) = match preset {
            Preset::Vern => (NavigatorConfig::default(), Classifier::default()),
            Preset::Paper => (NavigatorConfig::paper(), Classifier::default()),
            Preset::DwaBaseline => (
                NavigatorConfig::dwa_baseline(),
                Classifier {
                    weights: None,
                    ..Classifier::default()
                },
            ),
        };
        Self {
            preset,
            node_name: "vern".into(),
            namespace: root_namespace(),
            use_sim_time: false,
            dds: Dds::default(),
            topics: Topics::default(),
            frames: Frames::default(),
            rates: Rates::default(),
            goal: GoalParams::default(),
            odom: OdomParams::default(),
            logs: LogParams::default(),
            tf: TfParams::default(),
            viz: VizParams::default(),
            lidar: Lidar::default(),
            camera: CameraParams::default(),
            classifier,
            navigator,
        }
    }
}

/// Lays `user` over `base`: a mapping over a mapping is merged key by key (a key `base` does not
/// have is kept as it is, so that deserialising names it as an unknown field); anything else (a
/// value, a list, `null`, another enum variant) replaces.
pub(crate) fn overlay_value(base: &mut Value, user: Value) {
    overlay(base, user);
}

fn overlay(base: &mut Value, user: Value) {
    // An enum variant with fields is a tagged value in the defaults (`!count {v: 11, ..}`); a
    // file may write it as a one-key mapping (`{count: {v: 11}}`) too.
    let user = match (&*base, user) {
        (Value::Tagged(_), Value::Mapping(m)) if m.len() == 1 => {
            let (k, v) = m.into_iter().next().unwrap_or((Value::Null, Value::Null));
            match k {
                Value::String(tag) => Value::Tagged(Box::new(serde_yaml_ng::value::TaggedValue {
                    tag: serde_yaml_ng::value::Tag::new(tag),
                    value: v,
                })),
                other => Value::Mapping([(other, v)].into_iter().collect()),
            }
        }
        (_, user) => user,
    };
    match (base, user) {
        (Value::Tagged(b), Value::Tagged(u)) if b.tag == u.tag => {
            overlay(&mut b.value, u.value);
        }
        (Value::Mapping(b), Value::Mapping(u)) => {
            for (k, v) in u {
                match b.get_mut(&k) {
                    Some(slot) => overlay(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

impl Params {
    /// The parameters of a YAML document laid over the defaults of its `preset` (VERN-rs's
    /// when it names none): a file names only what it changes. An unknown field is an error
    /// naming it.
    ///
    /// # Errors
    /// [`ParamsError::Yaml`] for text that is not YAML or a field of the wrong name or type (a
    /// config that its type's checks refuse, such as a grid of zero cells, is refused here too);
    /// [`ParamsError::Invalid`] as [`Params::validate`].
    ///
    /// # Examples
    /// ```
    /// use vern_ros2::params::Params;
    /// let p = Params::from_yaml("rates: {control_hz: 20}\nclassifier: {weights: null}\n")?;
    /// assert_eq!(p.rates.control_hz, 20.0);
    /// assert_eq!(p.rates.costmap_hz, 2.0); // kept from the defaults
    /// assert!(p.classifier.weights.is_none());
    /// assert!(Params::from_yaml("rates: {contrl_hz: 20}").is_err());
    /// # Ok::<(), vern_ros2::params::ParamsError>(())
    /// ```
    pub fn from_yaml(text: &str) -> Result<Self, ParamsError> {
        let user: Value = serde_yaml_ng::from_str(text)?;
        let preset = match user.get("preset") {
            Some(p) => serde_yaml_ng::from_value(p.clone())?,
            None => Preset::default(),
        };
        let mut merged = serde_yaml_ng::to_value(Self::preset(preset))?;
        if !user.is_null() {
            overlay(&mut merged, user);
        }
        let params: Self = serde_yaml_ng::from_value(merged)?;
        params.validate()?;
        Ok(params)
    }

    /// These parameters with `layers` (partial parameter trees, as a file's) laid over them
    /// in turn, checked as [`Params::from_yaml`] checks a file.
    ///
    /// # Errors
    /// As [`Params::from_yaml`].
    pub fn layered(&self, layers: &[Value]) -> Result<Self, ParamsError> {
        let mut merged = serde_yaml_ng::to_value(self)?;
        for l in layers {
            if !l.is_null() {
                overlay(&mut merged, l.clone());
            }
        }
        let params: Self = serde_yaml_ng::from_value(merged)?;
        params.validate()?;
        Ok(params)
    }

    /// The topic names resolved in [`Params::namespace`]: a name with a leading `/` as it is,
    /// another under the namespace.
    ///
    /// # Examples
    /// ```
    /// let mut p = vern_ros2::params::Params::default();
    /// p.namespace = "/robot1".into();
    /// p.topics.points = "lidar/points".into();
    /// let t = p.resolved_topics();
    /// assert_eq!((t.points.as_str(), t.odom.as_str()), ("/robot1/lidar/points", "/robot1/odom"));
    /// ```
    pub fn resolved_topics(&self) -> Topics {
        let mut t = self.topics.clone();
        for name in t.all_mut() {
            *name = resolve_name(&self.namespace, name);
        }
        t
    }

    /// [`Params::from_yaml`] of a file.
    ///
    /// # Errors
    /// [`ParamsError::Io`] when it cannot be read (or is over 1 MiB); as
    /// [`Params::from_yaml`].
    pub fn from_file(path: &std::path::Path) -> Result<Self, ParamsError> {
        Self::from_yaml(&read_params_file(path)?)
    }

    /// Every parameter as YAML (what `--help` shows and `--print-params` writes).
    pub fn to_yaml(&self) -> String {
        // Plain data of strings, numbers and derived structs: serialisation cannot fail.
        serde_yaml_ng::to_string(self).unwrap_or_default()
    }

    /// Every parameter as a ROS parameters file: [`Params::to_yaml`] under `/**:
    /// ros__parameters:`, which `--ros-args --params-file` and a launch file's `parameters`
    /// take whatever the node is named.
    ///
    /// # Examples
    /// ```
    /// let text = vern_ros2::params::Params::default().to_ros_yaml();
    /// assert!(text.starts_with("/**:\n  ros__parameters:\n    preset: vern\n"));
    /// ```
    pub fn to_ros_yaml(&self) -> String {
        let mut out = String::from("/**:\n  ros__parameters:\n");
        for line in self.to_yaml().lines() {
            out.push_str("    ");
            out.push_str(line);
            out.push('\n');
        }
        out
    }

    /// Checks the node's own fields (the navigator and planner check theirs when built).
    ///
    /// # Errors
    /// [`ParamsError::Invalid`] naming the field: a rate, timeout, distance or tolerance that
    /// is not finite and positive, point limits that admit no cloud, a mount that is not
    /// finite, an empty topic or frame name.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ParamsError::Invalid {
                    field,
                    value: v.to_string(),
                    why: "must be finite and positive",
                })
            }
        };
        positive("rates.control_hz", self.rates.control_hz)?;
        positive("rates.costmap_hz", self.rates.costmap_hz)?;
        positive("rates.stale_after_s", self.rates.stale_after_s)?;
        positive("rates.image_stale_after_s", self.rates.image_stale_after_s)?;
        positive("rates.max_clock_offset_s", self.rates.max_clock_offset_s)?;
        positive("goal.max_distance_m", self.goal.max_distance_m)?;
        positive("goal.timeout_s", self.goal.timeout_s)?;
        positive("goal.progress_m", self.goal.progress_m)?;
        positive("odom.max_jump_m", self.odom.max_jump_m)?;
        positive("odom.max_jump_rad", self.odom.max_jump_rad)?;
        positive("logs.repeat_s", self.logs.repeat_s)?;
        positive("camera.info_tolerance", self.camera.info_tolerance)?;
        positive("camera.info_settle_s", self.camera.info_settle_s)?;
        if self.lidar.max_points == 0 || self.lidar.min_points > self.lidar.max_points {
            return Err(ParamsError::Invalid {
                field: "lidar.max_points",
                value: self.lidar.max_points.to_string(),
                why: "must be at least 1 and at least lidar.min_points",
            });
        }
        self.classifier.device_choice()?;
        positive("tf.cache_s", self.tf.cache_s)?;
        if !(self.tf.tolerance_s.is_finite() && self.tf.tolerance_s >= 0.0) {
            return Err(ParamsError::Invalid {
                field: "tf.tolerance_s",
                value: self.tf.tolerance_s.to_string(),
                why: "must be finite and at least 0",
            });
        }
        if let Some(m) = &self.lidar.mount
            && !m
                .position
                .iter()
                .chain([m.roll, m.pitch, m.yaw].iter())
                .all(|v| v.is_finite())
        {
            return Err(ParamsError::Invalid {
                field: "lidar.mount",
                value: format!("{m:?}"),
                why: "must be finite",
            });
        }
        let ns = &self.namespace;
        let ns_ok = ns == "/"
            || (ns.starts_with('/')
                && !ns.ends_with('/')
                && !ns.contains("//")
                && ns
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/'));
        if !ns_ok {
            return Err(ParamsError::Invalid {
                field: "namespace",
                value: format!("{ns:?}"),
                why: "must be / or /name/..., of letters, digits and _",
            });
        }
        let t = &self.topics;
        for (field, name) in [
            ("topics.points", &t.points),
            ("topics.image", &t.image),
            ("topics.camera_info", &t.camera_info),
            ("topics.odom", &t.odom),
            ("topics.goal", &t.goal),
            ("topics.cancel", &t.cancel),
            ("topics.stop", &t.stop),
            ("topics.cmd_vel", &t.cmd_vel),
            ("topics.costmap", &t.costmap),
            ("topics.status", &t.status),
            ("topics.tf", &t.tf),
            ("topics.tf_static", &t.tf_static),
            ("topics.clock", &t.clock),
            ("topics.follow_path", &t.follow_path),
            ("topics.guide_path", &t.guide_path),
            ("topics.rollout", &t.rollout),
            ("topics.markers", &t.markers),
            ("topics.tiles_image", &t.tiles_image),
            ("frames.odom", &self.frames.odom),
            ("frames.base", &self.frames.base),
            ("node_name", &self.node_name),
        ] {
            if name.trim().is_empty() {
                return Err(ParamsError::Invalid {
                    field,
                    value: format!("{name:?}"),
                    why: "must not be empty",
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_yaml() {
        let p = Params::default();
        for text in [p.to_yaml(), String::new()] {
            let mut back = Params::from_yaml(&text).unwrap();
            // The camera's mount goes through roll, pitch and yaw: equal to rounding.
            let (a, b) = (back.navigator.camera.pose(), p.navigator.camera.pose());
            assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
            back.navigator.camera = p.navigator.camera;
            assert_eq!(back, p);
        }
    }

    #[test]
    fn a_file_changes_only_what_it_names() {
        let p = Params::from_yaml(
            "topics: {points: /velodyne_points}\nnavigator: {guide: null, planner: {v_max: 0.6}}\n",
        )
        .unwrap();
        assert_eq!(p.topics.points, "/velodyne_points");
        assert_eq!(p.topics.odom, "odom");
        assert_eq!(p.navigator.planner.v_max, 0.6);
        assert_eq!(p.navigator.planner.acc_v, 1.5);
        assert_eq!(p.navigator.body, vern_nav::vern_core::Body::spot());
        assert!(p.navigator.guide.is_none());
    }

    #[test]
    fn experience_is_off_until_a_file_names_it_and_its_fields_override_the_defaults() {
        assert!(Params::default().navigator.experience.is_none());
        let p = Params::from_yaml("navigator: {experience: {}}").unwrap();
        assert_eq!(
            p.navigator.experience,
            Some(vern_nav::ExperienceConfig::default())
        );
        let p = Params::from_yaml("navigator: {experience: {adapt_period: 5.0}}").unwrap();
        assert_eq!(p.navigator.experience.map(|e| e.adapt_period), Some(5.0));
        assert!(Params::from_yaml("navigator: {experience: {adapt_every: 5.0}}").is_err());
    }

    #[test]
    fn a_preset_sets_the_defaults_the_file_is_laid_over() {
        let p = Params::from_yaml("preset: paper\nnavigator: {goal_tolerance: 0.3}").unwrap();
        assert_eq!(p.preset, Preset::Paper);
        assert_eq!(p.navigator.additions(), []);
        assert_eq!(p.navigator.goal_tolerance, 0.3);
        let d = Params::from_yaml("preset: dwa_baseline").unwrap();
        assert_eq!(d.navigator, NavigatorConfig::dwa_baseline());
        assert!(d.classifier.weights.is_none());
        assert!(Params::from_yaml("preset: fastest").is_err());
        // Printed and read back, a preset's parameters are the same.
        let again = Params::from_yaml(&p.to_yaml()).unwrap();
        assert_eq!(again.navigator.recovery, p.navigator.recovery);
        assert_eq!(again.preset, Preset::Paper);
    }

    #[test]
    fn the_classifiers_device_defaults_to_the_cpu_and_a_bad_name_is_refused_by_name() {
        let p = Params::from_yaml("classifier: {weights: null}").unwrap();
        assert_eq!(p.classifier.device_choice().unwrap(), DeviceChoice::Cpu);
        let g = Params::from_yaml("classifier: {device: 'cuda:1'}").unwrap();
        assert_eq!(g.classifier.device_choice().unwrap(), DeviceChoice::Cuda(1));
        match Params::from_yaml("classifier: {device: gpu}") {
            Err(ParamsError::Invalid { field, value, .. }) => {
                assert_eq!((field, value.as_str()), ("classifier.device", "gpu"));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_recovery_chain_is_set_from_the_file() {
        let p = Params::from_yaml(
            "navigator: {recovery: {fallbacks: [!return_to_safe {timeout: 5.0}, !wait {seconds: 1.0}]}}",
        )
        .unwrap();
        use vern_nav::vern_recovery::{FallbackConfig, ReturnConfig};
        let r = p.navigator.recovery.unwrap();
        assert_eq!(
            r.fallbacks,
            [
                FallbackConfig::ReturnToSafe(ReturnConfig {
                    timeout: 5.0,
                    ..ReturnConfig::default()
                }),
                FallbackConfig::Wait { seconds: 1.0 }
            ]
        );
        assert!(
            Params::from_yaml("navigator: {recovery: null}")
                .unwrap()
                .navigator
                .recovery
                .is_none()
        );
        assert!(Params::from_yaml("navigator: {recovery: {fallbacks: [!jump {}]}}").is_err());
    }

    #[test]
    fn another_enum_variant_replaces_the_default() {
        use vern_nav::vern_planner::Sampling;
        let p = Params::from_yaml(
            "navigator: {planner: {sampling: {resolution: {v: 0.1, w: 0.1, vy: 0.1}}}}",
        )
        .unwrap();
        assert!(matches!(
            p.navigator.planner.sampling,
            Sampling::Resolution { .. }
        ));
        // The same variant as the default: merged field by field, the tag written or not.
        for text in [
            "navigator: {planner: {sampling: {count: {v: 7}}}}",
            "navigator: {planner: {sampling: !count {v: 7}}}",
        ] {
            let p = Params::from_yaml(text).unwrap();
            assert_eq!(
                p.navigator.planner.sampling,
                Sampling::Count { v: 7, w: 21, vy: 5 },
                "{text}"
            );
        }
    }

    #[test]
    fn unknown_fields_bad_values_and_bad_configs_are_refused() {
        let e = Params::from_yaml("rates: {contrl_hz: 20}").unwrap_err();
        assert!(e.to_string().contains("contrl_hz"), "{e}");
        // A field that moved is named as unknown where it was, not as another one missing.
        let e = Params::from_yaml("planner: {v_max: 0.8}").unwrap_err();
        assert!(e.to_string().contains("unknown field `planner`"), "{e}");
        let e = Params::from_yaml("rates: {control_hz: -1}").unwrap_err();
        assert!(e.to_string().contains("rates.control_hz"), "{e}");
        let e = Params::from_yaml("topics: {cmd_vel: ''}").unwrap_err();
        assert!(e.to_string().contains("topics.cmd_vel"), "{e}");
        // The grid's own checks run on deserialisation.
        let e = Params::from_yaml("navigator: {grid: {width: 0}}").unwrap_err();
        assert!(e.to_string().contains("grid size must be non-zero"), "{e}");
        assert!(Params::from_yaml("[1, 2]").is_err());
        assert!(Params::from_yaml("lidar: {mount: {roll: .nan}}").is_err());
    }

    #[test]
    fn mount_turns_and_moves() {
        let m = Mount {
            position: [0.1, 0.0, 0.6],
            yaw: core::f64::consts::FRAC_PI_2,
            ..Default::default()
        };
        let p = m.isometry() * nalgebra::Point3::new(1.0, 0.0, 0.0);
        assert!((p - nalgebra::Point3::new(0.1, 1.0, 0.6)).norm() < 1e-12);
        assert!(Mount::default().is_identity());
    }

    /// The crate README's section "Parameters" lists every parameter: it must be what
    /// colcon reads the package's version from package.xml: it is the crate's.
    #[test]
    fn package_xml_names_the_crate_and_its_version() {
        let xml = include_str!("../package.xml");
        let tag = |t: &str| {
            let open = format!("<{t}>");
            let start = xml.find(&open).unwrap() + open.len();
            xml[start..start + xml[start..].find('<').unwrap()].to_owned()
        };
        assert_eq!(tag("name"), env!("CARGO_PKG_NAME"));
        assert_eq!(tag("version"), env!("CARGO_PKG_VERSION"));
        assert_eq!(tag("build_type"), "ament_cargo");
    }

    /// `--print-params` prints, and its example file must load.
    #[test]
    fn readme_lists_the_defaults_and_its_example_loads() {
        let readme = include_str!("../README.md");
        let section = &readme[readme.find("## Parameters").unwrap()..];
        let start = section
            .find("--print-params</code>)</summary>\n\n```yaml\n")
            .unwrap();
        let body = &section[start..];
        let body = &body[body.find("```yaml\n").unwrap() + 8..];
        let listed = &body[..body.find("```").unwrap()];
        assert_eq!(
            listed,
            Params::default().to_yaml(),
            "rerun vern-ros2 --print-params"
        );
        let example = &section[section.find("example:\n\n```yaml\n").unwrap() + 17..];
        let example = &example[..example.find("```").unwrap()];
        let p = Params::from_yaml(example).unwrap();
        assert_eq!(p.topics.points, "/velodyne_points");
        assert_eq!(p.lidar.mount.map(|m| m.position[2]), Some(0.62));
    }
}
