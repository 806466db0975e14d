//! The node on DDS: topics, QoS, and the loop that feeds a [`Controller`] and publishes what
//! it decides.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime};

/// A writer of one message type, as [`advertise`] makes them (ros2-client's).
pub use ros2_client::Publisher;
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::log::LogLevel;
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeLoggingHandle, NodeName, NodeOptions, QosProfile,
    RosoutRaw, Subscription,
    qos::{Durability, History, WhenFull},
};
use serde::Serialize;
use serde::de::DeserializeOwned;

use vern_nav::vern_core::Twist2;

use crate::action::{Goals, Reply};
use crate::controller::{
    AbortReason, Controller, GoalOutcome, Input, Level, LogLine, NodeError, PathRefusal, Tick,
};
use crate::convert;
use crate::gate::{CloseOnDrop, CommandGate, Watchdog, close_on_panic};
use crate::msg::{
    Bool, CameraInfo, Clock, Empty, FollowPathFeedback, FollowPathGoal, FollowPathResult, Image,
    MarkerArray, OccupancyGrid, Odometry, Path, PointCloud2, PoseStamped, RosMessage, StringMsg,
    TfMessage, Time, Twist,
};
use crate::params::{Params, ServiceMappingChoice};
use ros2_client::action::{
    CancelGoalRequest, CancelGoalResponse, GoalId, GoalInfo, GoalStatusEnum,
};
use ros2_client::action_msgs::{CancelGoalResponseEnum, GoalStatus, GoalStatusArray};
use ros2_client::dds::{ActionServer, Server, ServiceMapping};
use ros2_client::parameters::raw as rcl_raw;
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{ActionTypeName, RmwRequestId};

/// ROS 2's sensor-data profile: best effort, keep the last 5, volatile. A best-effort reader
/// also matches a reliable writer.
pub const SENSOR_QOS: QosProfile =
    QosProfile::subscription_default().history(History::KeepLast { depth: 5 });

/// Commands, goals and status: reliable, keep the last 10.
pub const RELIABLE_QOS: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .history(History::KeepLast { depth: 10 });

/// `cmd_vel`: reliable, keep the last 10, and it offers a deadline: a command at least every
/// `deadline` (the loop sends one a control period, the watchdog one a period while the loop
/// is stalled past `rates.stale_after_s`). A base that requests a deadline of at least that
/// matches and learns from its middleware when commands stop; one that requests none matches
/// as before.
pub fn command_qos(deadline: Duration) -> QosProfile {
    RELIABLE_QOS.deadline(Some(deadline))
}

/// `/tf`, as tf2's listeners and broadcasters have it: reliable, volatile, keep the last 100.
pub const TF_QOS: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .history(History::KeepLast { depth: 100 });

/// `/tf_static`, as tf2's static listener has it: reliable and transient local, so that the
/// transforms a static broadcaster sent before the node started reach it; keep the last 100.
pub const TF_STATIC_QOS: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .durability(Durability::TransientLocal)
    .history(History::KeepLast { depth: 100 });

/// The most TF messages a topic hands the controller a cycle: a flood cannot hold the cycle,
/// and what is left waits for the next one.
const TF_PER_CYCLE: usize = 256;

/// The action's services and feedback: reliable, volatile, keep the last 10 (rcl's defaults).
pub const ACTION_QOS: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .history(History::KeepLast { depth: 10 });

/// The action's status: reliable and transient local, keep the last 1 (rcl's default).
pub const ACTION_STATUS_QOS: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .durability(Durability::TransientLocal)
    .history(History::KeepLast { depth: 1 });

/// The most action requests of each kind taken a cycle.
const ACTION_PER_CYCLE: usize = 16;

/// The `FollowPath` action: ros2-client's server of its services and topics, and the goals.
struct FollowPathServer {
    server: ActionServer<FollowPathGoal, FollowPathResult, FollowPathFeedback>,
    goals: Goals<GoalId, RmwRequestId>,
}

/// The service mapping `choice` resolves to with `RMW_IMPLEMENTATION` set to `rmw`.
pub fn service_mapping(choice: ServiceMappingChoice, rmw: Option<&str>) -> ServiceMapping {
    match choice.resolve(rmw) {
        ServiceMappingChoice::Cyclone => ServiceMapping::Cyclone,
        _ => ServiceMapping::Enhanced,
    }
}

/// The goal a cancel names, `None` for every goal. ros2-client keeps the request's fields
/// to itself, so they are read back from its CDR form, the form they came in on the wire.
fn cancel_target(req: &CancelGoalRequest) -> Result<Option<GoalId>, String> {
    use ros2_client::dds::rustdds::RepresentationIdentifier;
    use ros2_client::dds::rustdds::serialization::{
        deserialize_from_cdr_with_rep_id, to_writer_with_rep_id,
    };
    #[derive(serde::Deserialize)]
    struct Wire {
        goal_id: GoalId,
        _stamp: Time,
    }
    let mut bytes = Vec::new();
    to_writer_with_rep_id(&mut bytes, req, RepresentationIdentifier::CDR_LE)
        .map_err(|e| e.to_string())?;
    let (wire, _) =
        deserialize_from_cdr_with_rep_id::<Wire>(&bytes, RepresentationIdentifier::CDR_LE)
            .map_err(|e| e.to_string())?;
    Ok((wire.goal_id != GoalId::ZERO).then_some(wire.goal_id))
}

fn ros_time(seconds: f64) -> ros2_client::builtin_interfaces::Time {
    let t = Time::from_secs_f64(seconds);
    ros2_client::builtin_interfaces::Time::new(t.sec, t.nanosec)
}

fn goal_status(status: i8) -> GoalStatusEnum {
    match status {
        2 => GoalStatusEnum::Executing,
        3 => GoalStatusEnum::Canceling,
        4 => GoalStatusEnum::Succeeded,
        5 => GoalStatusEnum::Canceled,
        6 => GoalStatusEnum::Aborted,
        _ => GoalStatusEnum::Unknown,
    }
}

fn cancel_code(code: i8) -> CancelGoalResponseEnum {
    match code {
        0 => CancelGoalResponseEnum::None,
        2 => CancelGoalResponseEnum::UnknownGoal,
        3 => CancelGoalResponseEnum::GoalTerminated,
        _ => CancelGoalResponseEnum::Rejected,
    }
}

/// The parameter services (`ros2 param`): ros2-client's servers of rcl_interfaces' services.
struct ParamServices {
    list: Server<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    get: Server<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    get_types: Server<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    set: Server<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    set_atomically: Server<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
    describe: Server<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
}

impl ParamServices {
    fn new(node: &mut Node, mapping: ServiceMapping, fqn: &str) -> Result<Self, NodeError> {
        fn server<Req, Resp>(
            node: &mut Node,
            mapping: ServiceMapping,
            fqn: &str,
            name: &str,
            kind: &str,
        ) -> Result<Server<Req, Resp>, NodeError>
        where
            Req: ros2_client::Message + Clone + 'static,
            Resp: ros2_client::Message + 'static,
        {
            let service = Name::new(fqn, name).map_err(|e| mw(&format!("service {name}"), e))?;
            node.create_server(
                mapping,
                &service,
                &ros2_client::ServiceTypeName::new("rcl_interfaces", kind),
                ACTION_QOS,
                ACTION_QOS,
            )
            .map_err(|e| mw(&format!("service {fqn}/{name}"), e))
        }
        Ok(Self {
            list: server(node, mapping, fqn, "list_parameters", "ListParameters")?,
            get: server(node, mapping, fqn, "get_parameters", "GetParameters")?,
            get_types: server(
                node,
                mapping,
                fqn,
                "get_parameter_types",
                "GetParameterTypes",
            )?,
            set: server(node, mapping, fqn, "set_parameters", "SetParameters")?,
            set_atomically: server(
                node,
                mapping,
                fqn,
                "set_parameters_atomically",
                "SetParametersAtomically",
            )?,
            describe: server(
                node,
                mapping,
                fqn,
                "describe_parameters",
                "DescribeParameters",
            )?,
        })
    }
}

/// Each parameter of `parameters` set in turn on `params`: the results, and the parameters
/// after those that were set.
fn set_each(
    params: &Params,
    parameters: &[rcl_raw::Parameter],
) -> (Vec<rcl_raw::SetParametersResult>, Params) {
    let mut now = params.clone();
    let results = parameters
        .iter()
        .map(|p| match crate::param_server::set(&now, p) {
            Ok(next) => {
                now = next;
                rcl_raw::SetParametersResult {
                    successful: true,
                    reason: String::new(),
                }
            }
            Err(reason) => rcl_raw::SetParametersResult {
                successful: false,
                reason,
            },
        })
        .collect();
    (results, now)
}

/// The map: reliable and transient local, so a late subscriber gets the last one.
pub const MAP_QOS: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .durability(Durability::TransientLocal)
    .history(History::KeepLast { depth: 1 });

/// The DDS domain: `ROS_DOMAIN_ID` when set (0-232), else 0.
///
/// # Errors
/// [`NodeError::Middleware`] for a `ROS_DOMAIN_ID` that is not a number in range.
pub fn domain_id() -> Result<u16, NodeError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => match v.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(NodeError::Middleware(format!(
                "ROS_DOMAIN_ID={v:?} is not a domain id of 0 to 232"
            ))),
        },
    }
}

fn mw(what: &str, e: impl core::fmt::Debug) -> NodeError {
    NodeError::Middleware(format!("{what}: {e:?}"))
}

fn topic_name(name: &str) -> Result<Name, NodeError> {
    let abs = if name.starts_with('/') {
        name.to_string()
    } else {
        format!("/{name}")
    };
    Name::parse(&abs).map_err(|e| mw(&format!("topic name {name:?}"), e))
}

fn topic<M: RosMessage>(
    node: &mut Node,
    name: &str,
    qos: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic, NodeError> {
    node.create_topic(
        &topic_name(name)?,
        MessageTypeName::new(M::PACKAGE, M::NAME),
        qos,
    )
    .map_err(|e| mw(&format!("topic {name}"), e))
}

/// A subscription to `name` (a ROS topic name; `rt` is put in front on the wire) with `qos`.
///
/// # Errors
/// [`NodeError::Middleware`] for a name ROS 2 does not allow or a reader DDS refuses.
pub fn subscribe<M: RosMessage + DeserializeOwned + 'static>(
    node: &mut Node,
    name: &str,
    qos: QosProfile,
) -> Result<Subscription<M>, NodeError> {
    let topic = topic::<M>(node, name, &qos)?;
    node.create_subscription(&topic, Some(qos))
        .map_err(|e| mw(&format!("subscription {name}"), e))
}

/// A publisher on `name` with `qos`.
///
/// # Errors
/// [`NodeError::Middleware`] for a name ROS 2 does not allow or a writer DDS refuses.
pub fn advertise<M: RosMessage + Serialize>(
    node: &mut Node,
    name: &str,
    qos: QosProfile,
) -> Result<Publisher<M>, NodeError> {
    let topic = topic::<M>(node, name, &qos)?;
    node.create_publisher(&topic, Some(qos))
        .map_err(|e| mw(&format!("publisher {name}"), e))
}

/// Takes every waiting message of `sub` (at most 64, so a flood cannot hold the cycle) and
/// keeps the last one; a sample that does not decode is handed to `bad` and skipped, and the
/// reading goes on.
fn latest<M: DeserializeOwned + 'static>(
    sub: &Subscription<M>,
    mut bad: impl FnMut(String),
) -> Option<M> {
    let mut last = None;
    for _ in 0..64 {
        match sub.take() {
            Ok(Some((m, _info))) => last = Some(m),
            Ok(None) => break,
            Err(e) => bad(format!("{e:?}")),
        }
    }
    last
}

/// Takes the waiting messages of `sub`, at most `max`, handing each to `take` (every TF
/// message counts: each carries other transforms); a sample that does not decode goes to
/// `bad`.
fn each<M: DeserializeOwned + 'static>(
    sub: &Subscription<M>,
    max: usize,
    mut take: impl FnMut(M),
    mut bad: impl FnMut(String),
) {
    for _ in 0..max {
        match sub.take() {
            Ok(Some((m, _info))) => take(m),
            Ok(None) => break,
            Err(e) => bad(format!("{e:?}")),
        }
    }
}

/// How far DDS discovery reaches, as ROS 2 reads it from `ROS_AUTOMATIC_DISCOVERY_RANGE`
/// (Iron and later) or the older `ROS_LOCALHOST_ONLY`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// Every interface (`SUBNET`, `SYSTEM_DEFAULT`, or nothing set): ROS 2's default.
    Subnet,
    /// This machine only (`LOCALHOST`, or `ROS_LOCALHOST_ONLY=1`).
    Localhost,
}

/// The discovery range of `ROS_AUTOMATIC_DISCOVERY_RANGE` and `ROS_LOCALHOST_ONLY` (as `get`
/// reads the environment), the newer variable winning as in ROS 2.
///
/// # Errors
/// [`NodeError::Middleware`] for a value ROS 2 does not define, and for `OFF`: ROS 2 then
/// discovers only `ROS_STATIC_PEERS`, which this DDS client cannot restrict itself to, so the
/// node refuses to start rather than discover more widely than asked.
pub fn discovery_range(get: impl Fn(&str) -> Option<String>) -> Result<DiscoveryRange, NodeError> {
    let range = get("ROS_AUTOMATIC_DISCOVERY_RANGE").map(|v| v.trim().to_ascii_uppercase());
    match range.as_deref() {
        Some("SUBNET" | "SYSTEM_DEFAULT") => return Ok(DiscoveryRange::Subnet),
        Some("LOCALHOST") => return Ok(DiscoveryRange::Localhost),
        Some("OFF") => {
            return Err(NodeError::Middleware(
                "ROS_AUTOMATIC_DISCOVERY_RANGE=OFF: this node's DDS client cannot limit itself \
                 to ROS_STATIC_PEERS; use LOCALHOST, or dds.only_networks, and a firewall"
                    .into(),
            ));
        }
        Some("") | None => {}
        Some(other) => {
            return Err(NodeError::Middleware(format!(
                "ROS_AUTOMATIC_DISCOVERY_RANGE={other:?} is not SUBNET, LOCALHOST, OFF or \
                 SYSTEM_DEFAULT"
            )));
        }
    }
    match get("ROS_LOCALHOST_ONLY").as_deref().map(str::trim) {
        Some("1") => Ok(DiscoveryRange::Localhost),
        Some("0" | "") | None => Ok(DiscoveryRange::Subnet),
        Some(other) => Err(NodeError::Middleware(format!(
            "ROS_LOCALHOST_ONLY={other:?} is not 0 or 1"
        ))),
    }
}

/// The interfaces DDS may use: `only_networks` (empty: all) within `range`.
///
/// # Errors
/// [`NodeError::Middleware`] when `range` is [`DiscoveryRange::Localhost`] and
/// `only_networks` names an interface that is not loopback.
pub fn interfaces(
    range: DiscoveryRange,
    only_networks: &[std::net::IpAddr],
) -> Result<Vec<std::net::IpAddr>, NodeError> {
    match range {
        DiscoveryRange::Subnet => Ok(only_networks.to_vec()),
        DiscoveryRange::Localhost => {
            if let Some(a) = only_networks.iter().find(|a| !a.is_loopback()) {
                return Err(NodeError::Middleware(format!(
                    "discovery is limited to this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
                     or ROS_LOCALHOST_ONLY=1) but dds.only_networks names {a}"
                )));
            }
            Ok(vec![std::net::Ipv4Addr::LOCALHOST.into()])
        }
    }
}

/// DDS Security as SROS2 sets it up.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Security {
    /// Off: `ROS_SECURITY_ENABLE` is not `true`.
    Off,
    /// On, with the enclave folder that holds the participant's certificates, key,
    /// governance and permissions under SROS2's names (`cert.pem`, `key.pem`,
    /// `identity_ca.cert.pem`, `permissions_ca.cert.pem`, `governance.p7s`,
    /// `permissions.p7s`).
    On {
        /// `ROS_SECURITY_KEYSTORE/enclaves/<enclave>`.
        enclave: std::path::PathBuf,
    },
}

/// The files of an SROS2 enclave.
const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// DDS Security from ROS 2's variables (as `get` reads the environment):
/// `ROS_SECURITY_ENABLE=true` turns it on, with the enclave
/// `ROS_SECURITY_ENCLAVE_OVERRIDE` (default `/`) of the keystore `ROS_SECURITY_KEYSTORE`.
/// As in ROS 2, `ROS_SECURITY_STRATEGY=Enforce` refuses to start when the enclave's files are
/// missing; otherwise (`Permissive`, the default) the node runs without security and the
/// second value says why, for the log.
///
/// # Errors
/// [`NodeError::Middleware`] under `Enforce` for a keystore that is not set or an enclave
/// file that is missing, and for a strategy ROS 2 does not define.
pub fn security(
    get: impl Fn(&str) -> Option<String>,
) -> Result<(Security, Option<String>), NodeError> {
    if get("ROS_SECURITY_ENABLE").as_deref().map(str::trim) != Some("true") {
        return Ok((Security::Off, None));
    }
    let enforce = match get("ROS_SECURITY_STRATEGY").as_deref().map(str::trim) {
        Some("Enforce") => true,
        Some("Permissive" | "") | None => false,
        Some(other) => {
            return Err(NodeError::Middleware(format!(
                "ROS_SECURITY_STRATEGY={other:?} is not Enforce or Permissive"
            )));
        }
    };
    let missing = |why: String| {
        if enforce {
            Err(NodeError::Middleware(format!(
                "DDS Security (ROS_SECURITY_STRATEGY=Enforce): {why}"
            )))
        } else {
            Ok((
                Security::Off,
                Some(format!(
                    "DDS Security is off (ROS_SECURITY_STRATEGY is Permissive): {why}"
                )),
            ))
        }
    };
    let Some(keystore) = get("ROS_SECURITY_KEYSTORE").filter(|k| !k.trim().is_empty()) else {
        return missing("ROS_SECURITY_KEYSTORE is not set".into());
    };
    let enclave_name = get("ROS_SECURITY_ENCLAVE_OVERRIDE").unwrap_or_else(|| "/".into());
    let enclave = std::path::Path::new(&keystore)
        .join("enclaves")
        .join(enclave_name.trim_start_matches('/'));
    if let Some(f) = ENCLAVE_FILES.iter().find(|f| !enclave.join(f).is_file()) {
        return missing(format!("{} has no {f}", enclave.display()));
    }
    Ok((Security::On { enclave }, None))
}

/// A DDS participant on `domain` (on the interfaces `only_networks`, or all when empty) with
/// `security`, and a ROS 2 node named `name` in it.
///
/// # Errors
/// [`NodeError::Middleware`] when DDS cannot open its sockets, the name is not a ROS name, or
/// security is on in a build without the `security` feature.
pub fn open(
    name: &str,
    domain: u16,
    only_networks: &[std::net::IpAddr],
    security: &Security,
) -> Result<(Context, Node), NodeError> {
    open_in("/", name, domain, only_networks, security, false)
}

/// As [`open`], the node in namespace `namespace` (`/` or `/robot1`), with a `/rosout`
/// writer when `rosout` is set ([`rosout`] then publishes on it).
///
/// # Errors
/// As [`open`].
pub fn open_in(
    namespace: &str,
    name: &str,
    domain: u16,
    only_networks: &[std::net::IpAddr],
    security: &Security,
    rosout: bool,
) -> Result<(Context, Node), NodeError> {
    let mut participant = DomainParticipantBuilder::new(domain);
    if !only_networks.is_empty() {
        participant = participant.with_only_networks(only_networks.iter().copied());
    }
    if let Security::On { enclave } = security {
        #[cfg(feature = "security")]
        {
            // SROS2's keys are not encrypted: no password.
            let files =
                ros2_client::dds::rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                    enclave,
                    String::new(),
                );
            participant = participant.builtin_security(files);
        }
        #[cfg(not(feature = "security"))]
        return Err(NodeError::Middleware(format!(
            "ROS_SECURITY_ENABLE=true (enclave {}), but this build has no DDS Security: build \
             vern-ros2 with --features security",
            enclave.display()
        )));
    }
    let context = Context::from_domain_participant(
        participant.build().map_err(|e| mw("DDS participant", e))?,
    )
    .map_err(|e| mw("DDS participant", e))?;
    let node = context
        .new_node(
            NodeName::new(namespace, name).map_err(|e| mw("node name", e))?,
            NodeOptions::new().enable_rosout(rosout),
        )
        .map_err(|e| mw("node", e))?;
    Ok((context, node))
}

/// The logger name rcl gives a node: its namespace and name joined by dots (`robot1.vern`,
/// or `vern` in the root namespace), the name `/rosout` readers filter by.
pub fn logger_name(namespace: &str, name: &str) -> String {
    let ns: Vec<&str> = namespace.split('/').filter(|s| !s.is_empty()).collect();
    if ns.is_empty() {
        name.to_owned()
    } else {
        format!("{}.{name}", ns.join("."))
    }
}

/// Publishes `line` on `/rosout` through `handle` (nothing when the node was opened without
/// a `/rosout` writer), stamped with the wall clock. A failed write is the DDS library's to
/// report: a log line must never stop the node.
pub fn rosout(handle: &NodeLoggingHandle, logger: &str, line: &LogLine) {
    let level = match line.level {
        Level::Info => LogLevel::Info,
        Level::Warn => LogLevel::Warn,
    };
    handle.rosout_raw(
        ros2_client::builtin_interfaces::Time::now(),
        level,
        logger,
        &line.text,
        "",
        "",
        0,
    );
}

/// Publishes `msg` on `publisher`, the writer of `topic`.
///
/// # Errors
/// [`NodeError::Middleware`] naming the topic when DDS refuses the write.
pub fn send<M: Serialize>(publisher: &Publisher<M>, msg: M, topic: &str) -> Result<(), NodeError> {
    publisher
        .publish(msg)
        .map_err(|e| NodeError::Middleware(format!("publish {topic}: {e}")))
}

/// `/clock`: best effort, keep the last 1, which matches a simulator's reliable or best-effort
/// writer.
pub const CLOCK_QOS: QosProfile =
    QosProfile::subscription_default().history(History::KeepLast { depth: 1 });

/// The node's clock with `use_sim_time`: the latest simulated time on `/clock`, and when (wall
/// clock) it came. Between two messages the time stays, as rclcpp's does.
///
/// # Examples
/// ```
/// use std::time::{Duration, Instant};
/// use vern_ros2::msg::Time;
/// use vern_ros2::node::SimClock;
/// let mut clock = SimClock::default();
/// let t0 = Instant::now();
/// assert!(clock.now(t0, 0.5).is_err());
/// clock.take(Time::from_secs_f64(12.5), t0);
/// assert_eq!(clock.now(t0 + Duration::from_millis(100), 0.5), Ok(12.5));
/// assert!(clock.now(t0 + Duration::from_secs(1), 0.5).is_err());
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SimClock {
    latest: Option<(f64, Instant)>,
}

impl SimClock {
    /// A `/clock` message with `time` came at `at`.
    pub fn take(&mut self, time: Time, at: Instant) {
        self.latest = Some((time.as_secs_f64(), at));
    }

    /// The simulated time at `at`, or why there is none to drive by: no `/clock` yet, or none
    /// for longer than `silent_after_s` of wall time (a simulator stopped or paused).
    ///
    /// # Errors
    /// The status text saying which.
    pub fn now(&self, at: Instant, silent_after_s: f64) -> Result<f64, String> {
        match self.latest {
            None => Err("stopped: waiting for /clock (use_sim_time)".into()),
            Some((t, came)) => {
                let silent = at.saturating_duration_since(came).as_secs_f64();
                if silent > silent_after_s {
                    Err(format!(
                        "stopped: no /clock for {silent:.2} s (use_sim_time); the simulator is \
                         paused or gone"
                    ))
                } else {
                    Ok(t)
                }
            }
        }
    }
}

/// The wall clock as a ROS stamp.
pub fn now_stamp() -> Time {
    let t = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or_default();
    Time::from_secs_f64(t.as_secs_f64())
}

/// The node's clock, s since the epoch: ROS time, against which stamps are judged.
pub fn now_secs() -> f64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or_default()
        .as_secs_f64()
}

/// Zeros sent after the loop ends, `ZERO_SPACING` apart, so that a lossy link still carries
/// one; then DDS is given `FLUSH` to put them on the wire before the process goes.
const ZERO_REPEATS: usize = 3;
const ZERO_SPACING: Duration = Duration::from_millis(50);
const FLUSH: Duration = Duration::from_millis(150);

/// The node: a DDS participant with the controller's readers and writers, and the gate every
/// command leaves by.
pub struct VernNode {
    controller: Controller,
    gate: Arc<CommandGate>,
    // Kept alive: dropping the node ends its readers and writers.
    _node: Node,
    _context: Context,
    points: Subscription<PointCloud2>,
    image: Subscription<Image>,
    camera_info: Subscription<CameraInfo>,
    odom: Subscription<Odometry>,
    goal: Subscription<PoseStamped>,
    cancel: Subscription<Empty>,
    stop: Subscription<Bool>,
    tf: Subscription<TfMessage>,
    tf_static: Subscription<TfMessage>,
    /// `odom` to the body, with `tf.publish_odom`.
    tf_out: Option<Publisher<TfMessage>>,
    /// The simulator's clock, with `use_sim_time`.
    clock: Option<Subscription<Clock>>,
    follow_path: FollowPathServer,
    param_services: ParamServices,
    sim_clock: SimClock,
    costmap: Publisher<OccupancyGrid>,
    status: Publisher<StringMsg>,
    viz: Option<Viz>,
    tiles_image: Option<Publisher<Image>>,
}

/// The publishers of what RViz is shown.
struct Viz {
    guide_path: Publisher<Path>,
    rollout: Publisher<Path>,
    markers: Publisher<MarkerArray>,
}

impl core::fmt::Debug for VernNode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("VernNode")
            .field("controller", &self.controller)
            .field("gate", &self.gate)
            .finish_non_exhaustive()
    }
}

impl Drop for VernNode {
    fn drop(&mut self) {
        let _ = self.gate.close();
    }
}

impl VernNode {
    /// Joins DDS domain `domain` on the interfaces `ROS_AUTOMATIC_DISCOVERY_RANGE` (or
    /// `ROS_LOCALHOST_ONLY`) and `dds.only_networks` allow, and sets up the parameters'
    /// topics around a controller. From here on a panic anywhere sends zero on `cmd_vel`.
    ///
    /// # Errors
    /// As [`Controller::new`] and [`discovery_range`]; [`NodeError::Middleware`] when a
    /// participant, topic, reader or writer cannot be made (a topic name ROS 2 does not allow,
    /// no network interface).
    pub fn new(params: Params, domain: u16) -> Result<Self, NodeError> {
        Self::new_with_log(params, domain, &mut |_| {})
    }

    /// [`VernNode::new`], with what it decided at start (the discovery range, DDS Security)
    /// handed to `log`.
    ///
    /// # Errors
    /// As [`VernNode::new`].
    pub fn new_with_log(
        params: Params,
        domain: u16,
        log: &mut dyn FnMut(LogLine),
    ) -> Result<Self, NodeError> {
        let controller = Controller::new(params)?;
        let p = controller.params().clone();
        let range = discovery_range(|k| std::env::var(k).ok())?;
        let networks = interfaces(range, &p.dds.only_networks)?;
        let (secure, why) = security(|k| std::env::var(k).ok())?;
        let (context, mut node) = open_in(
            &p.namespace,
            &p.node_name,
            domain,
            &networks,
            &secure,
            p.logs.rosout,
        )?;
        let (handle, logger) = (
            node.logging_handle(),
            logger_name(&p.namespace, &p.node_name),
        );
        let log = &mut |line: LogLine| {
            rosout(&handle, &logger, &line);
            log(line);
        };
        let topics = p.resolved_topics();
        let t = &topics;
        let range_text = match range {
            DiscoveryRange::Subnet => "every interface",
            DiscoveryRange::Localhost => "this machine only",
        };
        log(LogLine {
            level: Level::Info,
            text: format!(
                "DDS discovery on {range_text}{}; DDS Security {}",
                if networks.is_empty() {
                    String::new()
                } else {
                    format!(" ({networks:?})")
                },
                match &secure {
                    Security::On { enclave } => format!("on, enclave {}", enclave.display()),
                    Security::Off => "off".into(),
                }
            ),
        });
        if let Some(why) = why {
            log(LogLine {
                level: Level::Warn,
                text: why,
            });
        }
        let r = p.rates;
        let offered = Duration::from_secs_f64(r.stale_after_s + 2.0 / r.control_hz);
        let cmd_vel: Publisher<Twist> = advertise(&mut node, &t.cmd_vel, command_qos(offered))?;
        let mapping = service_mapping(
            p.dds.service_mapping,
            std::env::var("RMW_IMPLEMENTATION").ok().as_deref(),
        );
        let fqn = node.fully_qualified_name();
        let gate = CommandGate::new(Box::new(cmd_vel));
        close_on_panic(&gate);
        Ok(Self {
            points: subscribe(&mut node, &t.points, SENSOR_QOS)?,
            image: subscribe(&mut node, &t.image, SENSOR_QOS)?,
            camera_info: subscribe(&mut node, &t.camera_info, SENSOR_QOS)?,
            odom: subscribe(&mut node, &t.odom, SENSOR_QOS)?,
            goal: subscribe(&mut node, &t.goal, RELIABLE_QOS)?,
            cancel: subscribe(&mut node, &t.cancel, RELIABLE_QOS)?,
            stop: subscribe(&mut node, &t.stop, RELIABLE_QOS)?,
            tf: subscribe(&mut node, &t.tf, TF_QOS)?,
            tf_static: subscribe(&mut node, &t.tf_static, TF_STATIC_QOS)?,
            clock: if p.use_sim_time {
                Some(subscribe(&mut node, &t.clock, CLOCK_QOS)?)
            } else {
                None
            },
            sim_clock: SimClock::default(),
            param_services: ParamServices::new(&mut node, mapping, &fqn)?,
            follow_path: FollowPathServer {
                server: node
                    .create_action_server(
                        mapping,
                        &topic_name(&t.follow_path)?,
                        &ActionTypeName::new("nav2_msgs", "FollowPath"),
                        ros2_client::action::ActionServerQosPolicies {
                            goal_service: ACTION_QOS,
                            result_service: ACTION_QOS,
                            cancel_service: ACTION_QOS,
                            feedback_publisher: ACTION_QOS,
                            status_publisher: ACTION_STATUS_QOS,
                        },
                    )
                    .map_err(|e| mw(&format!("action {}", t.follow_path), e))?,
                goals: Goals::default(),
            },
            tf_out: if p.tf.publish_odom {
                Some(advertise(&mut node, &t.tf, TF_QOS)?)
            } else {
                None
            },
            costmap: advertise(&mut node, &t.costmap, MAP_QOS)?,
            viz: if p.viz.enabled {
                Some(Viz {
                    guide_path: advertise(&mut node, &t.guide_path, RELIABLE_QOS)?,
                    rollout: advertise(&mut node, &t.rollout, RELIABLE_QOS)?,
                    markers: advertise(&mut node, &t.markers, RELIABLE_QOS)?,
                })
            } else {
                None
            },
            tiles_image: if p.viz.tiles_image {
                Some(advertise(&mut node, &t.tiles_image, SENSOR_QOS)?)
            } else {
                None
            },
            status: advertise(&mut node, &t.status, RELIABLE_QOS)?,
            gate,
            controller,
            _node: node,
            _context: context,
        })
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The gate `cmd_vel` leaves by: close it (from a signal handler, say) and only zero goes
    /// out from then on.
    pub fn gate(&self) -> Arc<CommandGate> {
        Arc::clone(&self.gate)
    }

    /// Answers the `FollowPath` action's goal, cancel and result requests at `now`; a failed
    /// reply is said in the result.
    fn serve_requests(&mut self, now: f64) -> Result<(), String> {
        let mut failed = Ok(());
        let mut note = |r: Result<(), String>| {
            if r.is_err() && failed.is_ok() {
                failed = r;
            }
        };
        for _ in 0..ACTION_PER_CYCLE {
            let (req_id, req) = match self.follow_path.server.receive_goal() {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(e) => {
                    note(Err(format!("goal request: {e:?}")));
                    break;
                }
            };
            let placed = self.controller.on_path(&req.goal.path, now);
            // A goal this one replaced ends first.
            let mut replies = self.report_ended();
            replies.extend(match placed {
                Ok(ticket) => self.follow_path.goals.accepted(req.goal_id, ticket, now),
                Err(e) => {
                    let code = match e {
                        PathRefusal::Transform(_) => crate::msg::follow_path::TF_ERROR,
                        PathRefusal::InvalidPath(_) => crate::msg::follow_path::INVALID_PATH,
                        PathRefusal::NoOdometry => crate::msg::follow_path::UNKNOWN,
                    };
                    let goals = &mut self.follow_path.goals;
                    goals.refused(req.goal_id, now, code, e.to_string())
                }
            });
            let response = ros2_client::action::SendGoalResponse {
                accepted: true,
                stamp: ros_time(now),
            };
            let sent = self.follow_path.server.send_goal_response(req_id, response);
            note(sent.map_err(|e| format!("goal response: {e:?}")));
            note(self.send_replies(replies));
        }
        for _ in 0..ACTION_PER_CYCLE {
            let (req_id, req) = match self.follow_path.server.receive_cancel_request() {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(e) => {
                    note(Err(format!("cancel request: {e:?}")));
                    break;
                }
            };
            let cancel = match cancel_target(&req) {
                Ok(target) => self.follow_path.goals.cancel(target),
                Err(e) => {
                    note(Err(format!("cancel request: {e}")));
                    continue;
                }
            };
            if cancel.ticket.is_some() && cancel.ticket == self.controller.goal_ticket() {
                self.controller.cancel();
            }
            let replies = self.report_ended();
            let response = CancelGoalResponse {
                return_code: cancel_code(cancel.code),
                goals_canceling: cancel
                    .canceling
                    .iter()
                    .map(|&(goal_id, at)| GoalInfo {
                        goal_id,
                        stamp: ros_time(at),
                    })
                    .collect(),
            };
            let sent = self
                .follow_path
                .server
                .send_cancel_response(req_id, response);
            note(sent.map_err(|e| format!("cancel response: {e:?}")));
            note(self.send_replies(replies));
        }
        for _ in 0..ACTION_PER_CYCLE {
            let (req_id, req) = match self.follow_path.server.receive_result_request() {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(e) => {
                    note(Err(format!("result request: {e:?}")));
                    break;
                }
            };
            if let Some(reply) = self.follow_path.goals.result_request(req.goal_id, req_id) {
                note(self.send_replies(vec![reply]));
            }
        }
        failed
    }

    /// Answers the parameter services' requests (`ros2 param list/get/set/describe`); a set
    /// that succeeds reaches the controller at once, and is logged.
    fn serve_params(&mut self) -> Result<(), String> {
        use crate::param_server as ps;
        let s = &self.param_services;
        let c = &mut self.controller;
        let mut failed = Ok(());
        let mut note = |r: Result<(), ()>, what: &str| {
            if r.is_err() && failed.is_ok() {
                failed = Err(format!("{what} response"));
            }
        };
        let flat = || ps::flatten(c.params());
        for _ in 0..ACTION_PER_CYCLE {
            let Ok(Some((id, req))) = s.list.receive_request() else {
                break;
            };
            let (names, prefixes) = ps::list(&flat(), &req.prefixes, req.depth);
            let result = rcl::ListParametersResult { names, prefixes };
            let r = s
                .list
                .send_response(id, rcl::ListParametersResponse { result });
            note(r.map_err(|_| ()), "list_parameters");
        }
        for _ in 0..ACTION_PER_CYCLE {
            let Ok(Some((id, req))) = s.get.receive_request() else {
                break;
            };
            let values = ps::get(&flat(), &req.names);
            let r = s
                .get
                .send_response(id, rcl::GetParametersResponse { values });
            note(r.map_err(|_| ()), "get_parameters");
        }
        for _ in 0..ACTION_PER_CYCLE {
            let Ok(Some((id, req))) = s.get_types.receive_request() else {
                break;
            };
            let values = ps::get(&flat(), &req.names)
                .iter()
                .map(|v| v.ptype)
                .collect();
            let r = s
                .get_types
                .send_response(id, rcl::GetParameterTypesResponse { values });
            note(r.map_err(|_| ()), "get_parameter_types");
        }
        for _ in 0..ACTION_PER_CYCLE {
            let Ok(Some((id, req))) = s.describe.receive_request() else {
                break;
            };
            let values = ps::describe(&flat(), &req.names);
            let r = s
                .describe
                .send_response(id, rcl::DescribeParametersResponse { values });
            note(r.map_err(|_| ()), "describe_parameters");
        }
        let mut changed: Vec<String> = Vec::new();
        for _ in 0..ACTION_PER_CYCLE {
            let Ok(Some((id, req))) = s.set.receive_request() else {
                break;
            };
            let (results, next) = set_each(c.params(), &req.parameter);
            for (p, r) in req.parameter.iter().zip(&results) {
                if r.successful {
                    changed.push(p.name.clone());
                }
            }
            c.set_runtime_params(&next);
            let r = s
                .set
                .send_response(id, rcl::SetParametersResponse { results });
            note(r.map_err(|_| ()), "set_parameters");
        }
        for _ in 0..ACTION_PER_CYCLE {
            let Ok(Some((id, req))) = s.set_atomically.receive_request() else {
                break;
            };
            let (results, next) = set_each(c.params(), &req.parameter);
            let refused: Vec<String> = results
                .iter()
                .zip(&req.parameter)
                .filter(|(r, _)| !r.successful)
                .map(|(r, p)| format!("{}: {}", p.name, r.reason))
                .collect();
            let result = if refused.is_empty() {
                c.set_runtime_params(&next);
                changed.extend(req.parameter.iter().map(|p| p.name.clone()));
                rcl_raw::SetParametersResult {
                    successful: true,
                    reason: String::new(),
                }
            } else {
                rcl_raw::SetParametersResult {
                    successful: false,
                    reason: refused.join("; "),
                }
            };
            let r = s
                .set_atomically
                .send_response(id, rcl::SetParametersAtomicallyResponse { result });
            note(r.map_err(|_| ()), "set_parameters_atomically");
        }
        if !changed.is_empty() {
            c.note_params_set(&changed);
        }
        failed
    }

    /// The goals the controller ended since the last call, told to the action's goals: the
    /// result replies due.
    fn report_ended(&mut self) -> Vec<Reply<RmwRequestId>> {
        let mut replies = Vec::new();
        for (ticket, outcome) in self.controller.take_ended() {
            replies.extend(self.follow_path.goals.on_outcome(ticket, &outcome));
        }
        replies
    }

    fn send_replies(&self, replies: Vec<Reply<RmwRequestId>>) -> Result<(), String> {
        let mut failed = Ok(());
        for (req_id, status, result) in replies {
            let response = ros2_client::action::GetResultResponse {
                status: goal_status(status),
                result,
            };
            if let Err(e) = self.follow_path.server.send_result(req_id, response) {
                failed = Err(format!("result response: {e:?}"));
            }
        }
        failed
    }

    /// After a cycle: the results of the goals that ended, the executing goal's feedback,
    /// and the goals' statuses when they changed.
    fn serve_progress(&mut self) -> Result<(), String> {
        let replies = self.report_ended();
        let mut failed = self.send_replies(replies);
        if let Some((goal_id, _)) = self.follow_path.goals.executing()
            && let Some((left, speed)) = self.controller.progress()
        {
            let feedback = FollowPathFeedback {
                distance_to_goal: left as f32,
                speed: speed as f32,
            };
            if let Err(e) = self.follow_path.server.send_feedback(goal_id, feedback) {
                failed = Err(format!("feedback: {e:?}"));
            }
        }
        if self.follow_path.goals.take_changed() {
            let status_list = self
                .follow_path
                .goals
                .statuses()
                .into_iter()
                .map(|(goal_id, at, status)| GoalStatus {
                    goal_info: GoalInfo {
                        goal_id,
                        stamp: ros_time(at),
                    },
                    status: goal_status(status),
                })
                .collect();
            let statuses = GoalStatusArray { status_list };
            if let Err(e) = self.follow_path.server.send_goal_statuses(statuses) {
                failed = Err(format!("status: {e:?}"));
            }
        }
        failed
    }

    /// The guide path, the rollout, the markers and the tiles image, each as enabled, stamped
    /// with the last cloud's stamp (`fallback` before any).
    fn publish_viz(&self, fallback: Time) -> Result<(), String> {
        let c = &self.controller;
        let stamp = if c.cloud_stamp().is_zero() {
            fallback
        } else {
            c.cloud_stamp()
        };
        let frames = &c.params().frames;
        let nav = c.navigator();
        let mut failed = Ok(());
        let mut note = |r: Result<(), String>| {
            if r.is_err() && failed.is_ok() {
                failed = r;
            }
        };
        if let Some(v) = &self.viz {
            let guide = crate::viz::guide_path(nav, &frames.base, stamp);
            note(v.guide_path.publish(guide).map_err(|e| e.to_string()));
            let rollout = crate::viz::rollout(nav, &frames.base, stamp);
            note(v.rollout.publish(rollout).map_err(|e| e.to_string()));
            let markers = crate::viz::markers(nav, &frames.base, &frames.odom, stamp);
            note(v.markers.publish(markers).map_err(|e| e.to_string()));
        }
        if let Some(p) = &self.tiles_image {
            let (image, frame) = c.image();
            if let Some(img) = crate::viz::tiles_image(nav, image, frame, stamp) {
                note(p.publish(img).map_err(|e| e.to_string()));
            }
        }
        failed
    }

    /// Takes what arrived on every input and hands it to the controller; with
    /// `tf.publish_odom`, publishes odometry's transform, and says when that failed.
    fn read_inputs(&mut self, now: f64) -> Result<(), String> {
        let mut published = Ok(());
        let c = &mut self.controller;
        macro_rules! take {
            ($sub:expr, $input:expr) => {
                latest(&$sub, |e| c.on_undecodable($input, &e, now))
            };
        }
        if let Some(m) = take!(self.stop, Input::Stop) {
            c.on_stop(&m, now);
        }
        // The transforms before what they place.
        let mut bad = Vec::new();
        each(
            &self.tf_static,
            TF_PER_CYCLE,
            |m| c.on_tf(&m, true, now),
            |e| bad.push((Input::TfStatic, e)),
        );
        each(
            &self.tf,
            TF_PER_CYCLE,
            |m| c.on_tf(&m, false, now),
            |e| bad.push((Input::Tf, e)),
        );
        for (input, e) in bad {
            c.on_undecodable(input, &e, now);
        }
        if take!(self.cancel, Input::Cancel).is_some() {
            c.on_cancel(now);
        }
        if let Some(m) = take!(self.odom, Input::Odom) {
            c.on_odom(&m, now);
            if let Some(tf) = &self.tf_out {
                let f = &c.params().frames;
                let t = convert::odom_transform(&m, &f.odom, &f.base);
                published = tf
                    .publish(TfMessage {
                        transforms: vec![t],
                    })
                    .map_err(|e| e.to_string());
            }
        }
        if let Some(m) = take!(self.goal, Input::Goal) {
            c.on_goal(&m, now);
        }
        if let Some(m) = take!(self.points, Input::Points) {
            c.on_cloud(&m, now);
        }
        if let Some(m) = take!(self.image, Input::Image) {
            c.on_image(&m, now);
        }
        if let Some(m) = take!(self.camera_info, Input::CameraInfo) {
            c.on_camera_info(&m, now);
        }
        published
    }

    /// Runs the control loop until `stop` is set, the gate is closed or `duration` has
    /// passed; every way out (those, an error, a panic) leaves zero as the last command.
    ///
    /// Each cycle reads the inputs, ticks the controller and sends its command, except that a
    /// cycle that took longer than `rates.stale_after_s` sends zero instead (its command was
    /// planned on data that has aged). A [`Watchdog`] sends zero while the loop is silent for
    /// that long. A publish that fails is logged (at most once a second a topic) and the loop
    /// goes on; the next cycle sends again. Every log line goes to `log`, and to `/rosout`
    /// under the node's logger name when `logs.rosout` is set.
    ///
    /// # Errors
    /// [`NodeError::Middleware`] when the watchdog thread cannot be started.
    pub fn run(
        &mut self,
        stop: &AtomicBool,
        duration: Option<Duration>,
        log: &mut dyn FnMut(LogLine),
    ) -> Result<(), NodeError> {
        let _zero_on_exit = CloseOnDrop(Arc::clone(&self.gate));
        let p = self.controller.params();
        let (handle, logger) = (
            self._node.logging_handle(),
            logger_name(&p.namespace, &p.node_name),
        );
        let log = &mut |line: LogLine| {
            rosout(&handle, &logger, &line);
            log(line);
        };
        let rates = self.controller.params().rates;
        let period = Duration::from_secs_f64(1.0 / rates.control_hz);
        let deadline = Duration::from_secs_f64(rates.stale_after_s);
        let _watchdog = Watchdog::spawn(Arc::clone(&self.gate), deadline, period)
            .map_err(|e| mw("watchdog thread", e))?;
        let start = Instant::now();
        let map_period = 1.0 / rates.costmap_hz;
        let mut next = start;
        let mut next_map = f64::NEG_INFINITY;
        let mut last_status = String::new();
        let mut last_status_at = f64::NEG_INFINITY;
        let mut overruns = 0usize;
        // When an overrun was last logged: at most once a `logs.repeat_s`.
        let mut overrun_logged: Option<f64> = None;
        let repeat = self.controller.params().logs.repeat_s;
        let topics = self.controller.params().topics.clone();
        let mut failed_at: HashMap<&'static str, f64> = HashMap::new();
        let mut sent = |r: Result<(), String>,
                        what: &'static str,
                        topic: &str,
                        log: &mut dyn FnMut(LogLine)| {
            if let Err(e) = r {
                let t = start.elapsed().as_secs_f64();
                if failed_at.get(what).is_none_or(|last| t - last >= 1.0) {
                    failed_at.insert(what, t);
                    log(LogLine {
                        level: Level::Warn,
                        text: format!("publish {topic}: {e} (sent again next cycle)"),
                    });
                }
            }
        };
        while !stop.load(Ordering::Relaxed)
            && !self.gate.is_closed()
            && duration.is_none_or(|d| start.elapsed() < d)
        {
            let cycle = Instant::now();
            let clock = match &self.clock {
                Some(sub) => {
                    each(
                        sub,
                        TF_PER_CYCLE,
                        |c: Clock| self.sim_clock.take(c.clock, cycle),
                        |_| {},
                    );
                    self.sim_clock.now(cycle, rates.stale_after_s)
                }
                None => Ok(now_secs()),
            };
            let tick = match &clock {
                &Ok(now) => {
                    let r = self.read_inputs(now);
                    sent(r, "tf", &topics.tf, log);
                    let r = self.serve_requests(now);
                    sent(r, "follow_path", &topics.follow_path, log);
                    let r = self.serve_params();
                    sent(r, "parameters", "parameter services", log);
                    self.controller.tick(now)
                }
                // No simulated time to judge the inputs by: nothing is read, and zero goes out.
                Err(why) => {
                    self.controller.command_withheld();
                    Tick {
                        command: Twist2::ZERO,
                        status: why.clone(),
                        planned: false,
                    }
                }
            };
            let command = if cycle.elapsed() > deadline {
                overruns += 1;
                self.controller.command_withheld();
                let t = start.elapsed().as_secs_f64();
                if overrun_logged.is_none_or(|at| t - at >= repeat) {
                    log(LogLine {
                        level: Level::Warn,
                        text: format!(
                            "cycle took {:.2} s, longer than rates.stale_after_s = {} s: zero \
                             sent ({} overruns in all)",
                            cycle.elapsed().as_secs_f64(),
                            rates.stale_after_s,
                            overruns
                        ),
                    });
                    overrun_logged = Some(t);
                }
                Twist2::ZERO
            } else {
                tick.command
            };
            sent(self.gate.send(command), "cmd_vel", &topics.cmd_vel, log);
            let r = self.serve_progress();
            sent(r, "follow_path", &topics.follow_path, log);
            let status = format!("{}{}", tick.status, self.node_suffix(overruns));
            // The status on every change, and once a second while it holds.
            let t = start.elapsed().as_secs_f64();
            if status != last_status || t - last_status_at >= 1.0 {
                let msg = StringMsg {
                    data: status.clone(),
                };
                let r = self.status.publish(msg).map_err(|e| e.to_string());
                sent(r, "status", &topics.status, log);
                last_status = status;
                last_status_at = t;
            }
            if let Ok(now) = clock
                && t >= next_map
            {
                let stamp = if self.clock.is_some() {
                    Time::from_secs_f64(now)
                } else {
                    now_stamp()
                };
                let map = self.controller.costmap(stamp);
                let r = self.costmap.publish(map).map_err(|e| e.to_string());
                sent(r, "costmap", &topics.costmap, log);
                let r = self.publish_viz(stamp);
                sent(r, "viz", &topics.markers, log);
                next_map = t + map_period;
            }
            for line in self.controller.take_logs() {
                log(line);
            }
            next += period;
            let wait = next.saturating_duration_since(Instant::now());
            if wait.is_zero() {
                // Behind by more than a cycle: start again from now rather than burst.
                next = Instant::now();
            } else {
                std::thread::sleep(wait);
            }
        }
        let closed = self.gate.close();
        sent(closed, "cmd_vel", &topics.cmd_vel, log);
        // A goal still executing is aborted, so that its client does not wait on.
        if let Some((_, ticket)) = self.follow_path.goals.executing() {
            let why = "the node is shutting down".to_owned();
            let outcome = GoalOutcome::Aborted(AbortReason::NodeStopped, why);
            let replies = self.follow_path.goals.on_outcome(ticket, &outcome);
            let r = self
                .send_replies(replies)
                .and_then(|()| self.serve_progress());
            sent(r, "follow_path", &topics.follow_path, log);
        }
        for _ in 1..ZERO_REPEATS {
            std::thread::sleep(ZERO_SPACING);
            sent(
                self.gate.send(Twist2::ZERO),
                "cmd_vel",
                &topics.cmd_vel,
                log,
            );
        }
        let status = StringMsg {
            data: "stopped: node shutting down".into(),
        };
        let r = self.status.publish(status).map_err(|e| e.to_string());
        sent(r, "status", &topics.status, log);
        std::thread::sleep(FLUSH);
        Ok(())
    }

    /// The node's own counts for the status: cycles that overran, the watchdog's zeros and
    /// failed commands.
    fn node_suffix(&self, overruns: usize) -> String {
        let mut s = String::new();
        for (label, n) in [
            ("overruns", overruns),
            ("watchdog zeros", self.gate.watchdog_zeros()),
            ("command sends failed", self.gate.failures()),
        ] {
            if n > 0 {
                s.push_str(&format!(" [{label}: {n}]"));
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_logger_name_joins_namespace_and_name_with_dots_as_rcl_does() {
        assert_eq!(logger_name("/", "vern"), "vern");
        assert_eq!(logger_name("", "vern"), "vern");
        assert_eq!(logger_name("/robot1", "vern"), "robot1.vern");
        assert_eq!(logger_name("/fleet/robot1/", "vern"), "fleet.robot1.vern");
    }

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let pairs: Vec<(String, String)> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| pairs.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone())
    }

    #[test]
    fn discovery_range_reads_ros_2s_variables() {
        use DiscoveryRange::*;
        assert_eq!(discovery_range(env(&[])).unwrap(), Subnet);
        assert_eq!(
            discovery_range(env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "localhost")])).unwrap(),
            Localhost
        );
        assert_eq!(
            discovery_range(env(&[("ROS_LOCALHOST_ONLY", "1")])).unwrap(),
            Localhost
        );
        // The newer variable wins.
        assert_eq!(
            discovery_range(env(&[
                ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"),
                ("ROS_LOCALHOST_ONLY", "1")
            ]))
            .unwrap(),
            Subnet
        );
        for bad in [
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LAN"),
            ("ROS_LOCALHOST_ONLY", "yes"),
        ] {
            let e = discovery_range(env(&[bad])).unwrap_err();
            assert!(e.to_string().contains(bad.0), "{e}");
        }
    }

    #[test]
    fn security_follows_sros2s_variables() {
        assert_eq!(security(env(&[])).unwrap(), (Security::Off, None));
        let dir = std::env::temp_dir().join(format!("vern-keystore-{}", std::process::id()));
        let enclave = dir.join("enclaves/robot1/vern");
        std::fs::create_dir_all(&enclave).unwrap();
        let keystore = dir.to_str().unwrap();
        let on = [
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_KEYSTORE", keystore),
            ("ROS_SECURITY_ENCLAVE_OVERRIDE", "/robot1/vern"),
        ];
        // Files missing: Permissive runs without, and says why; Enforce refuses.
        let (s, why) = security(env(&on)).unwrap();
        assert_eq!(s, Security::Off);
        assert!(why.unwrap().contains("has no identity_ca.cert.pem"));
        let enforce = [on.as_slice(), &[("ROS_SECURITY_STRATEGY", "Enforce")]].concat();
        let e = security(env(&enforce)).unwrap_err();
        assert!(e.to_string().contains("has no identity_ca.cert.pem"), "{e}");
        for f in ENCLAVE_FILES {
            std::fs::write(enclave.join(f), "x").unwrap();
        }
        assert_eq!(
            security(env(&enforce)).unwrap(),
            (
                Security::On {
                    enclave: enclave.clone()
                },
                None
            )
        );
        let _ = std::fs::remove_dir_all(&dir);
        assert!(
            security(env(&[
                ("ROS_SECURITY_ENABLE", "true"),
                ("ROS_SECURITY_STRATEGY", "Strict")
            ]))
            .is_err()
        );
    }

    /// Without the feature, a node asked for security must not start without it.
    #[cfg(not(feature = "security"))]
    #[test]
    fn security_asked_of_a_build_without_it_is_refused() {
        let on = Security::On {
            enclave: "/no/such/enclave".into(),
        };
        let Err(e) = open("vern", 0, &[], &on) else {
            panic!("a node without DDS Security started with it asked for");
        };
        assert!(e.to_string().contains("--features security"), "{e}");
    }

    /// With the feature, an enclave whose files are not certificates and signed documents
    /// stops the start: the node never falls back to an open participant.
    #[cfg(feature = "security")]
    #[test]
    fn an_enclave_of_bad_files_refuses_to_start() {
        let dir = std::env::temp_dir().join(format!("vern-bad-enclave-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for f in ENCLAVE_FILES {
            std::fs::write(dir.join(f), "not a certificate").unwrap();
        }
        let on = Security::On {
            enclave: dir.clone(),
        };
        let r = open("vern", 231, &[std::net::Ipv4Addr::LOCALHOST.into()], &on);
        let _ = std::fs::remove_dir_all(&dir);
        assert!(
            r.is_err(),
            "a participant started on files that are not an enclave"
        );
    }

    #[test]
    fn localhost_discovery_keeps_dds_on_loopback() {
        let lan: std::net::IpAddr = "192.168.1.5".parse().unwrap();
        let lo: std::net::IpAddr = "127.0.0.1".parse().unwrap();
        assert_eq!(
            interfaces(DiscoveryRange::Subnet, &[lan]).unwrap(),
            vec![lan]
        );
        assert!(interfaces(DiscoveryRange::Subnet, &[]).unwrap().is_empty());
        assert_eq!(
            interfaces(DiscoveryRange::Localhost, &[]).unwrap(),
            vec![lo]
        );
        assert_eq!(
            interfaces(DiscoveryRange::Localhost, &[lo]).unwrap(),
            vec![lo]
        );
        assert!(interfaces(DiscoveryRange::Localhost, &[lan]).is_err());
    }
}
