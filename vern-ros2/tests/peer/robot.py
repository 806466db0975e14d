#!/usr/bin/env python3
"""A simulated robot for vern-ros2's end-to-end test, on Eclipse Cyclone DDS.

It speaks ROS 2's wire protocol as a ROS 2 robot would (topics `rt/...`, types
`pkg::msg::dds_::Type_`, CDR), independently of the node's RustDDS. It starts at the odom
origin, integrates the node's /cmd_vel into its pose, publishes /odom and a lidar cloud of its
world in the lidar's frame, sends one goal on /goal_pose, and ends by itself: at the goal, on
touching a wall, or at its time limit. The last line it prints is a JSON summary; the exit
status is 0 only when the node brought it to the goal without touching anything (or, for the
faults that must not reach it, when it did what they ask).

With --fault it also injects one fault once it has walked --fault-at metres, and measures, on
the commands it receives, how long the node took to stop:

- empty, nan, lag: for --fault-s seconds the cloud has no point (width 0), only NaN points, or
  stamps 2 s behind the clock; the robot must stop and reach the goal after;
- stop: /vern/stop true for --fault-s seconds, then false; the robot holds, then goes on;
- cancel: /vern/cancel; the robot must stop and stay stopped (outcome "canceled");
- far: the goal is 1 km away from the start; the robot must never move (outcome "refused");
- camera_info: two valid intrinsics alternate at the image rate for the whole walk;
- sigterm: prints FAULT on its own line (the harness then sends the node SIGTERM) and ends
  3 s later; the last command must be zero (outcome "stopped").
- clock (with --sim-time): /clock stops for --fault-s seconds, then goes on; the robot
  must stop and reach the goal after;
- cancel_action (with --follow-path): the FollowPath goal is canceled through the action; the
  robot must stop and the result be CANCELED (outcome "canceled").

With --follow-path the goal is a nav2_msgs/action/FollowPath goal, sent as Nav2's
bt_navigator sends it (rmw_cyclonedds's request header before each request): a path through
the gap; the peer asks for the result and reads the feedback and the goal statuses.

    python3 robot.py --domain 42 --world gap --timeout 60 [--fault empty]
"""

import argparse
import json
import math
import random
import struct
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import (array, float32, float64, int8, int32, int64, sequence, uint8, uint16,
                                   uint32, uint64)
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class PointField(IdlStruct, typename="sensor_msgs::msg::dds_::PointField_"):
    name: str
    offset: uint32
    datatype: uint8
    count: uint32


@dataclass
class PointCloud2(IdlStruct, typename="sensor_msgs::msg::dds_::PointCloud2_"):
    header: Header
    height: uint32
    width: uint32
    fields: sequence[PointField]
    is_bigendian: bool
    point_step: uint32
    row_step: uint32
    data: sequence[uint8]
    is_dense: bool


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Vector3
    orientation: Quaternion


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: array[float64, 36]


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: array[float64, 36]


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header
    pose: Pose


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


@dataclass
class Log(IdlStruct, typename="rcl_interfaces::msg::dds_::Log_"):
    stamp: Time
    level: uint8
    name: str
    msg: str
    file: str
    function: str
    line: uint32


@dataclass
class Empty(IdlStruct, typename="std_msgs::msg::dds_::Empty_"):
    structure_needs_at_least_one_member: uint8


@dataclass
class Bool(IdlStruct, typename="std_msgs::msg::dds_::Bool_"):
    data: bool


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header
    height: uint32
    width: uint32
    encoding: str
    is_bigendian: uint8
    step: uint32
    data: sequence[uint8]


@dataclass
class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
    x_offset: uint32
    y_offset: uint32
    height: uint32
    width: uint32
    do_rectify: bool


@dataclass
class CameraInfo(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    header: Header
    height: uint32
    width: uint32
    distortion_model: str
    d: sequence[float64]
    k: array[float64, 9]
    r: array[float64, 9]
    p: array[float64, 12]
    binning_x: uint32
    binning_y: uint32
    roi: RegionOfInterest


@dataclass
class MapMetaData(IdlStruct, typename="nav_msgs::msg::dds_::MapMetaData_"):
    map_load_time: Time
    resolution: float32
    width: uint32
    height: uint32
    origin: Pose


@dataclass
class UUID(IdlStruct, typename="unique_identifier_msgs::msg::dds_::UUID_"):
    uuid: array[uint8, 16]


@dataclass
class PathMsg(IdlStruct, typename="nav_msgs::msg::dds_::Path_"):
    header: Header
    poses: sequence[PoseStamped]


@dataclass
class FollowPathGoal(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_Goal_"):
    path: PathMsg
    controller_id: str
    goal_checker_id: str
    progress_checker_id: str


# Requests and replies as rmw_cyclonedds puts them on the wire: its 16-byte header (8 bytes of
# the client's GUID, a 64-bit sequence number) before the service's own fields.
@dataclass
class SendGoalRequest(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_SendGoal_Request_"):
    client: uint64
    seq: int64
    goal_id: UUID
    goal: FollowPathGoal


@dataclass
class SendGoalResponse(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_SendGoal_Response_"):
    client: uint64
    seq: int64
    accepted: bool
    stamp: Time


@dataclass
class GetResultRequest(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_GetResult_Request_"):
    client: uint64
    seq: int64
    goal_id: UUID


@dataclass
class FollowPathResult(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_Result_"):
    result: Empty
    error_code: uint16
    error_msg: str


@dataclass
class GetResultResponse(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_GetResult_Response_"):
    client: uint64
    seq: int64
    status: int8
    result: FollowPathResult


@dataclass
class FollowPathFeedback(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_Feedback_"):
    distance_to_goal: float32
    speed: float32


@dataclass
class FeedbackMessage(IdlStruct, typename="nav2_msgs::action::dds_::FollowPath_FeedbackMessage_"):
    goal_id: UUID
    feedback: FollowPathFeedback


@dataclass
class GoalInfo(IdlStruct, typename="action_msgs::msg::dds_::GoalInfo_"):
    goal_id: UUID
    stamp: Time


@dataclass
class CancelGoalRequest(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Request_"):
    client: uint64
    seq: int64
    goal_info: GoalInfo


@dataclass
class CancelGoalResponse(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Response_"):
    client: uint64
    seq: int64
    return_code: int8
    goals_canceling: sequence[GoalInfo]


@dataclass
class GoalStatus(IdlStruct, typename="action_msgs::msg::dds_::GoalStatus_"):
    goal_info: GoalInfo
    status: int8


@dataclass
class GoalStatusArray(IdlStruct, typename="action_msgs::msg::dds_::GoalStatusArray_"):
    status_list: sequence[GoalStatus]


@dataclass
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8
    bool_value: bool
    integer_value: int64
    double_value: float64
    string_value: str
    byte_array_value: sequence[uint8]
    bool_array_value: sequence[bool]
    integer_array_value: sequence[int64]
    double_array_value: sequence[float64]
    string_array_value: sequence[str]


@dataclass
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str
    value: ParameterValue


@dataclass
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool
    reason: str


@dataclass
class ListParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::ListParametersResult_"):
    names: sequence[str]
    prefixes: sequence[str]


@dataclass
class ListParametersRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Request_"):
    client: uint64
    seq: int64
    prefixes: sequence[str]
    depth: uint64


@dataclass
class ListParametersResponse(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Response_"):
    client: uint64
    seq: int64
    result: ListParametersResult


@dataclass
class GetParametersRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"):
    client: uint64
    seq: int64
    names: sequence[str]


@dataclass
class GetParametersResponse(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Response_"):
    client: uint64
    seq: int64
    values: sequence[ParameterValue]


@dataclass
class SetParametersRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Request_"):
    client: uint64
    seq: int64
    parameters: sequence[Parameter]


@dataclass
class SetParametersResponse(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Response_"):
    client: uint64
    seq: int64
    results: sequence[SetParametersResult]


def double_value(x):
    return ParameterValue(type=3, bool_value=False, integer_value=0, double_value=x, string_value="",
                          byte_array_value=[], bool_array_value=[], integer_array_value=[],
                          double_array_value=[], string_array_value=[])


@dataclass
class Duration(IdlStruct, typename="builtin_interfaces::msg::dds_::Duration_"):
    sec: int32
    nanosec: uint32


@dataclass
class ColorRGBA(IdlStruct, typename="std_msgs::msg::dds_::ColorRGBA_"):
    r: float32
    g: float32
    b: float32
    a: float32


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    header: Header
    format: str
    data: sequence[uint8]


@dataclass
class UVCoordinate(IdlStruct, typename="visualization_msgs::msg::dds_::UVCoordinate_"):
    u: float32
    v: float32


@dataclass
class MeshFile(IdlStruct, typename="visualization_msgs::msg::dds_::MeshFile_"):
    filename: str
    data: sequence[uint8]


@dataclass
class Marker(IdlStruct, typename="visualization_msgs::msg::dds_::Marker_"):
    header: Header
    ns: str
    id: int32
    type: int32
    action: int32
    pose: Pose
    scale: Vector3
    color: ColorRGBA
    lifetime: Duration
    frame_locked: bool
    points: sequence[Vector3]
    colors: sequence[ColorRGBA]
    texture_resource: str
    texture: CompressedImage
    uv_coordinates: sequence[UVCoordinate]
    text: str
    mesh_resource: str
    mesh_file: MeshFile
    mesh_use_embedded_materials: bool


@dataclass
class MarkerArray(IdlStruct, typename="visualization_msgs::msg::dds_::MarkerArray_"):
    markers: sequence[Marker]


@dataclass
class Clock(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


@dataclass
class OccupancyGrid(IdlStruct, typename="nav_msgs::msg::dds_::OccupancyGrid_"):
    header: Header
    info: MapMetaData
    data: sequence[int8]


FLOAT32 = 7
# The body: Spot's 1.1 x 0.5 m, the lidar 0.9 m above the ground at its centre.
BODY_LENGTH, BODY_WIDTH = 1.1, 0.5
LIDAR_HEIGHT = 0.9
# With TF, the lidar sits 0.15 m ahead of the body's centre, turned 1 rad to the left, which
# only TF tells the node; without TF it sits at the centre facing forward, as the node's
# lidar.mount says.
TF_LIDAR_X, TF_LIDAR_YAW = 0.15, 1.0
# map -> odom with --tf map: odom's origin at (3, -2) in map, turned 0.6 rad.
MAP_X, MAP_Y, MAP_YAW = 3.0, -2.0, 0.6
# A VLP-16: 16 rings from -15 to +15 degrees; 1 degree azimuth steps keep Python at 10 Hz.
RINGS = [math.radians(-15 + 2 * i) for i in range(16)]
AZIMUTHS = 360
MAX_RANGE = 30.0


def world(name):
    """Boxes (x0, y0, x1, y1, height) and the goal."""
    goal = (5.0, 0.0)
    if name == "open":
        return [], goal
    if name == "gap":
        # A 0.2 m wall 2.5 m ahead across the whole way, with a 1.2 m gap left of the straight
        # line: a body on the straight line would touch the wall's edge.
        centre, half = 0.7, 0.6
        return [
            (2.5, -8.0, 2.7, centre - half, 1.0),
            (2.5, centre + half, 2.7, 8.0, 1.0),
        ], goal
    raise SystemExit(f"unknown world {name}")


# With --sim-time, the robot's time is a simulator's: it starts at SIM_T0 s when the peer
# starts and runs at the wall clock's rate, on /clock.
SIM_T0 = 1000.0
SIM_START = None


def now_s():
    return SIM_T0 + time.monotonic() - SIM_START if SIM_START is not None else time.time()


def stamp(lag=0.0):
    t = now_s() - lag
    return Time(sec=int(t), nanosec=int((t - int(t)) * 1e9))


def ray_box(ox, oy, dx, dy, box):
    """Distance along the 2D ray to the box (slab method), or None."""
    x0, y0, x1, y1, _ = box
    tmin, tmax = 0.0, MAX_RANGE
    for o, d, lo, hi in ((ox, dx, x0, x1), (oy, dy, y0, y1)):
        if abs(d) < 1e-12:
            if o < lo or o > hi:
                return None
        else:
            t0, t1 = (lo - o) / d, (hi - o) / d
            if t0 > t1:
                t0, t1 = t1, t0
            tmin, tmax = max(tmin, t0), min(tmax, t1)
            if tmin > tmax:
                return None
    return tmin


def quaternion(yaw):
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def quaternion_product(a, b):
    """a b, each (w, x, y, z)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def scan(pose, boxes, rng, mount_x=0.0, mount_yaw=0.0):
    """One organised cloud (16 rings x AZIMUTHS, ring-major) in the lidar frame (a lidar
    `mount_x` ahead of the body's centre, turned `mount_yaw`): x, y, z, intensity; NaN where a
    ray returns nothing."""
    bx, by, byaw = pose
    px = bx + mount_x * math.cos(byaw)
    py = by + mount_x * math.sin(byaw)
    yaw = byaw + mount_yaw
    # The boxes each azimuth's vertical plane meets: (horizontal distance, box height).
    hits = []
    for k in range(AZIMUTHS):
        a = yaw + 2 * math.pi * k / AZIMUTHS
        dx, dy = math.cos(a), math.sin(a)
        hits.append([(d, b[4]) for b in boxes if (d := ray_box(px, py, dx, dy, b)) is not None])
    data = bytearray()
    nan = float("nan")
    for elevation in RINGS:
        tan_e = math.tan(elevation)
        ground = LIDAR_HEIGHT / -tan_e if tan_e < 0 else None
        for k in range(AZIMUTHS):
            best = ground
            for d, height in hits[k]:
                if 0.0 <= LIDAR_HEIGHT + d * tan_e <= height and (best is None or d < best):
                    best = d
            if best is None or best > MAX_RANGE:
                data += struct.pack("<4f", nan, nan, nan, 0.0)
                continue
            r = best / math.cos(elevation) + rng.gauss(0.0, 0.01)
            h = r * math.cos(elevation)
            a = 2 * math.pi * k / AZIMUTHS
            data += struct.pack("<4f", h * math.cos(a), h * math.sin(a), r * math.sin(elevation), 100.0)
    return data


def body_outline(pose, n=12):
    """Points along the body's rectangle, world frame."""
    px, py, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = BODY_LENGTH / 2, BODY_WIDTH / 2
    pts = []
    for i in range(n + 1):
        f = -1 + 2 * i / n
        for bx, by in ((f * hl, hw), (f * hl, -hw), (hl, f * hw), (-hl, f * hw)):
            pts.append((px + c * bx - s * by, py + s * bx + c * by))
    return pts


def clearance(pose, boxes):
    """Smallest distance from the body's outline to a box; negative when they overlap."""
    px, py, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    best = float("inf")
    for box in boxes:
        x0, y0, x1, y1, _ = box
        for qx, qy in body_outline(pose):
            dx = max(x0 - qx, 0.0, qx - x1)
            dy = max(y0 - qy, 0.0, qy - y1)
            d = math.hypot(dx, dy)
            if d == 0.0:
                return -1.0
            best = min(best, d)
        # A box corner inside the body (the end of a wall poking into it).
        for cx, cy in ((x0, y0), (x0, y1), (x1, y0), (x1, y1)):
            lx = c * (cx - px) + s * (cy - py)
            ly = -s * (cx - px) + c * (cy - py)
            if abs(lx) <= BODY_LENGTH / 2 and abs(ly) <= BODY_WIDTH / 2:
                return -1.0
    return best


FAULTS = ["none", "empty", "nan", "lag", "stop", "cancel", "far", "camera_info", "sigterm", "clock",
          "cancel_action"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--world", default="open", choices=["open", "gap"])
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds before giving up")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--fault", default="none", choices=FAULTS)
    ap.add_argument("--fault-at", type=float, default=1.0, help="metres walked before the fault")
    ap.add_argument("--fault-s", type=float, default=3.0, help="seconds the fault lasts")
    ap.add_argument("--tf", default="static", choices=["none", "static", "map"],
                    help="none: no TF (the node's parameters place the sensors); static: the "
                         "sensors' mounts on /tf_static; map: also map -> odom and odom -> "
                         "base_link on /tf, and the goal in map")
    ap.add_argument("--ns", default="", help="the robot's namespace (/robot1); /tf stays global")
    ap.add_argument("--sim-time", action="store_true",
                    help="stamp everything with a simulated time published on /clock")
    ap.add_argument("--params-check", action="store_true",
                    help="once the node is up, list, get and set its parameters through ROS 2's "
                         "parameter services, as ros2 param does")
    ap.add_argument("--follow-path", action="store_true",
                    help="send the goal as a nav2_msgs/action/FollowPath goal, a path through the "
                         "world's gap, instead of on goal_pose")
    args = ap.parse_args()
    global SIM_START
    if args.sim_time:
        SIM_START = time.monotonic()
    rng = random.Random(args.seed)
    boxes, goal = world(args.world)
    if args.fault == "far":
        goal = (1000.0, 0.0)

    dp = DomainParticipant(args.domain)
    ns = args.ns.strip("/")

    def rt(name):
        return f"rt/{ns}/{name}" if ns else f"rt/{name}"

    sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
    reliable = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(10))
    points_w = DataWriter(dp, Topic(dp, rt("points"), PointCloud2), qos=sensor)
    odom_w = DataWriter(dp, Topic(dp, rt("odom"), Odometry), qos=sensor)
    goal_w = DataWriter(dp, Topic(dp, rt("goal_pose"), PoseStamped), qos=reliable)
    cancel_w = DataWriter(dp, Topic(dp, rt("vern/cancel"), Empty), qos=reliable)
    stop_w = DataWriter(dp, Topic(dp, rt("vern/stop"), Bool), qos=reliable)
    cmd_r = DataReader(dp, Topic(dp, rt("cmd_vel"), Twist), qos=reliable)
    status_r = DataReader(dp, Topic(dp, rt("vern/status"), String), qos=reliable)
    image_w = DataWriter(dp, Topic(dp, rt("image"), Image), qos=sensor)
    info_w = DataWriter(dp, Topic(dp, rt("camera_info"), CameraInfo), qos=sensor)
    latched = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                  Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
    map_r = DataReader(dp, Topic(dp, rt("vern/costmap"), OccupancyGrid), qos=latched)
    # /rosout as rqt_console reads it: reliable, the writer's last line kept for late readers.
    logged = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                 Policy.Durability.TransientLocal, Policy.History.KeepLast(100))
    rosout_r = DataReader(dp, Topic(dp, "rt/rosout", Log), qos=logged)
    rosout = []
    tf_w = DataWriter(dp, Topic(dp, "rt/tf", TFMessage),
                      qos=Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                              Policy.History.KeepLast(100)))
    static_w = DataWriter(dp, Topic(dp, "rt/tf_static", TFMessage),
                          qos=Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                                  Policy.Durability.TransientLocal, Policy.History.KeepLast(1)))
    # The FollowPath action's client, as rmw_cyclonedds maps it.
    def action_name(kind, name):
        base = f"{ns}/follow_path/_action/{name}" if ns else f"follow_path/_action/{name}"
        return f"{kind}/{base}"

    act_qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(10))
    act_status_qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                         Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
    goal_rq = DataWriter(dp, Topic(dp, action_name("rq", "send_goalRequest"), SendGoalRequest), qos=act_qos)
    goal_rr = DataReader(dp, Topic(dp, action_name("rr", "send_goalReply"), SendGoalResponse), qos=act_qos)
    result_rq = DataWriter(dp, Topic(dp, action_name("rq", "get_resultRequest"), GetResultRequest), qos=act_qos)
    result_rr = DataReader(dp, Topic(dp, action_name("rr", "get_resultReply"), GetResultResponse), qos=act_qos)
    cancel_rq = DataWriter(dp, Topic(dp, action_name("rq", "cancel_goalRequest"), CancelGoalRequest), qos=act_qos)
    cancel_rr = DataReader(dp, Topic(dp, action_name("rr", "cancel_goalReply"), CancelGoalResponse), qos=act_qos)
    feedback_r = DataReader(dp, Topic(dp, action_name("rt", "feedback"), FeedbackMessage), qos=act_qos)
    status_ar = DataReader(dp, Topic(dp, action_name("rt", "status"), GoalStatusArray), qos=act_status_qos)
    client_id = rng.getrandbits(64)
    request_seq = 0
    action = {"accepted": None, "goals_sent": 0, "result_status": None, "error_code": None,
              "error_msg": None, "feedback": 0, "last_distance": None, "cancel_code": None,
              "canceling": None, "statuses": []}
    goal_uuid = None
    # Sent once the node is up (its status came) and again, with a new id, if unanswered.
    goal_sent_at = None
    result_asked = False

    def new_request():
        nonlocal request_seq
        request_seq += 1
        return request_seq

    def gap_path():
        # Through the middle of the gap (y 0.1 to 1.3 at x 2.5 to 2.7) to the goal.
        points = [(0.0, 0.0), (1.5, 0.7), (3.7, 0.7), (5.0, 0.0)]
        dense = []
        for (x0, y0), (x1, y1) in zip(points, points[1:]):
            n = max(1, int(math.hypot(x1 - x0, y1 - y0) / 0.1))
            dense += [(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n) for k in range(n)]
        dense.append(points[-1])
        q = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
        t = stamp()
        return PathMsg(header=Header(stamp=t, frame_id="odom"), poses=[
            PoseStamped(header=Header(stamp=t, frame_id="odom"),
                        pose=Pose(position=Vector3(x=x, y=y, z=0.0), orientation=q))
            for x, y in dense])

    # ros2 param's calls on the node /vern (rmw_cyclonedds's mapping).
    def param_service(name, req_t, resp_t):
        base = f"{ns}/vern/{name}" if ns else f"vern/{name}"
        return (DataWriter(dp, Topic(dp, f"rq/{base}Request", req_t), qos=act_qos),
                DataReader(dp, Topic(dp, f"rr/{base}Reply", resp_t), qos=act_qos))

    list_w, list_r = param_service("list_parameters", ListParametersRequest, ListParametersResponse)
    get_w, get_r = param_service("get_parameters", GetParametersRequest, GetParametersResponse)
    set_w, set_r = param_service("set_parameters", SetParametersRequest, SetParametersResponse)
    params_check = {"listed": None, "got": None, "set": None, "got_after": None}
    params_asked_at = None

    # What RViz would be shown.
    markers_r = DataReader(dp, Topic(dp, rt("vern/markers"), MarkerArray), qos=reliable)
    guide_r = DataReader(dp, Topic(dp, rt("vern/guide_path"), PathMsg), qos=reliable)
    rollout_r = DataReader(dp, Topic(dp, rt("vern/rollout"), PathMsg), qos=reliable)
    viz = {"marker_arrays": 0, "solid_markers": 0, "starts_with_delete_all": True,
           "guide_poses": 0, "rollout_poses": 0, "frames": []}

    clock_w = DataWriter(dp, Topic(dp, "rt/clock", Clock),
                         qos=Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1)))
    next_clock = time.monotonic()
    # The newest stamp of the cost maps received, s.
    costmap_stamp = None
    use_tf = args.tf != "none"
    lidar_frame = "lidar_link" if use_tf else "lidar"
    camera_frame = "camera_optical_frame" if use_tf else "camera"
    mount_x, mount_yaw = (TF_LIDAR_X, TF_LIDAR_YAW) if use_tf else (0.0, 0.0)

    def transform(parent, child, x, y, z, q, t):
        return TransformStamped(header=Header(stamp=t, frame_id=parent), child_frame_id=child,
                                transform=Transform(translation=Vector3(x=x, y=y, z=z), rotation=q))

    if use_tf:
        # The camera's optical frame (z forward, x right, y down) 0.4 m ahead and 0.85 m up,
        # pitched 20 degrees down: the pitch about the body's y after the turn from body axes
        # to optical ones.
        h = math.radians(20.0) / 2
        pitch = (math.cos(h), 0.0, math.sin(h), 0.0)
        w, x, y, z = quaternion_product(pitch, (0.5, -0.5, 0.5, -0.5))
        optical = Quaternion(x=x, y=y, z=z, w=w)
        static_w.write(TFMessage(transforms=[
            transform("base_link", lidar_frame, mount_x, 0.0, LIDAR_HEIGHT,
                      quaternion(mount_yaw), Time(sec=0, nanosec=0)),
            transform("base_link", camera_frame, 0.4, 0.0, 0.85, optical, Time(sec=0, nanosec=0)),
        ]))
    # A small camera: 160 x 120 at 80 px focal length, rows padded to 488 bytes, bgr8.
    cam_w, cam_h, cam_step = 160, 120, 160 * 3 + 8
    pixels = bytes((30, 140, 50)[i % 3] for i in range(cam_step * cam_h))

    def camera_info(focal):
        return CameraInfo(
            header=Header(stamp=Time(sec=0, nanosec=0), frame_id="camera"), height=cam_h,
            width=cam_w, distortion_model="plumb_bob", d=[0.0] * 5,
            k=[focal, 0.0, 80.0, 0.0, focal, 60.0, 0.0, 0.0, 1.0],
            r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p=[focal, 0.0, 80.0, 0.0, 0.0, focal, 60.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x=0, binning_y=0,
            roi=RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))

    costmaps = 0
    costmap_ok = True
    lethal_cells = 0
    images = 0
    next_image = time.monotonic()

    fields = [
        PointField(name="x", offset=0, datatype=FLOAT32, count=1),
        PointField(name="y", offset=4, datatype=FLOAT32, count=1),
        PointField(name="z", offset=8, datatype=FLOAT32, count=1),
        PointField(name="intensity", offset=12, datatype=FLOAT32, count=1),
    ]
    nan_data = struct.pack("<4f", *([float("nan")] * 3), 0.0) * (len(RINGS) * AZIMUTHS)
    pose = [0.0, 0.0, 0.0]
    cmd = (0.0, 0.0, 0.0)
    status = ""
    goal_taken = False
    min_clear = float("inf")
    commands = 0
    path = 0.0
    start = time.monotonic()
    last = start
    next_odom = next_scan = start
    # The goal after the first odometry, which the node needs to measure its distance.
    next_goal = start + 0.2
    outcome = "timeout"
    # The fault: when it began and ended, the first zero command after it began, and the
    # non-zero commands received from 0.5 s after it began until it ended.
    fault_t = None
    fault_end = None
    first_zero_s = None
    moving_during = 0
    moved_after_cancel = 0.0
    max_speed = 0.0
    released = False
    while True:
        now = time.monotonic()
        dt, last = now - last, now
        # Integrate the last command, body frame.
        x, y, yaw = pose
        vx, vy, wz = cmd
        nx = x + (vx * math.cos(yaw) - vy * math.sin(yaw)) * dt
        ny = y + (vx * math.sin(yaw) + vy * math.cos(yaw)) * dt
        step = math.hypot(nx - x, ny - y)
        path += step
        if fault_t is not None and args.fault in ("cancel", "cancel_action"):
            moved_after_cancel += step if now - fault_t > 0.5 else 0.0
        pose = [nx, ny, math.atan2(math.sin(yaw + wz * dt), math.cos(yaw + wz * dt))]
        if boxes:
            c = clearance(pose, boxes)
            min_clear = min(min_clear, c)
            if c < 0:
                outcome = "collision"
                break
        for s in cmd_r.take(N=20):
            # A writer that went away leaves an invalid sample (no data) behind.
            if not isinstance(s, Twist):
                continue
            cmd = (s.linear.x, s.linear.y, s.angular.z)
            commands += 1
            speed = math.hypot(cmd[0], cmd[1]) + abs(cmd[2])
            max_speed = max(max_speed, speed)
            if fault_t is not None and (fault_end is None or now < fault_end):
                if speed == 0.0 and first_zero_s is None:
                    first_zero_s = now - fault_t
                # A silent clock is only known as one after rates.stale_after_s (0.5 s) and a
                # cycle; the other faults show in the message that brings them.
                grace = 0.8 if args.fault == "clock" else 0.5
                if speed > 0.0 and now - fault_t > grace:
                    moving_during += 1
        for m in map_r.take(N=5):
            if not isinstance(m, OccupancyGrid):
                continue
            costmaps += 1
            i = m.info
            costmap_ok &= (len(m.data) == i.width * i.height and i.width > 0
                           and abs(i.resolution - 0.05) < 1e-6
                           and m.header.frame_id == "base_link"
                           and all(v == -1 or 0 <= v <= 100 for v in m.data))
            lethal_cells = max(lethal_cells, sum(1 for v in m.data if v == 100))
            costmap_stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        if args.params_check:
            if status and params_asked_at is None:
                params_asked_at = now
                list_w.write(ListParametersRequest(client=client_id, seq=new_request(),
                                                   prefixes=["goal"], depth=1))
                get_w.write(GetParametersRequest(client=client_id, seq=new_request(),
                                                 names=["goal.timeout_s", "no.such"]))
                set_w.write(SetParametersRequest(client=client_id, seq=new_request(), parameters=[
                    Parameter(name="goal.timeout_s", value=double_value(45.0)),
                    Parameter(name="rates.control_hz", value=double_value(20.0))]))
            for r in list_r.take(N=5):
                if isinstance(r, ListParametersResponse) and r.client == client_id:
                    params_check["listed"] = list(r.result.names)
            for r in get_r.take(N=5):
                if isinstance(r, GetParametersResponse) and r.client == client_id:
                    got = [[v.type, v.double_value] for v in r.values]
                    key = "got" if params_check["got"] is None else "got_after"
                    params_check[key] = got
            for r in set_r.take(N=5):
                if isinstance(r, SetParametersResponse) and r.client == client_id:
                    params_check["set"] = [[x.successful, x.reason[:60]] for x in r.results]
                    get_w.write(GetParametersRequest(client=client_id, seq=new_request(),
                                                     names=["goal.timeout_s"]))
        for m in markers_r.take(N=5):
            if isinstance(m, MarkerArray):
                viz["marker_arrays"] += 1
                viz["starts_with_delete_all"] &= bool(m.markers) and m.markers[0].action == 3
                viz["solid_markers"] = max(viz["solid_markers"],
                                           sum(1 for k in m.markers if k.ns == "solids"))
        for reader, key in ((guide_r, "guide_poses"), (rollout_r, "rollout_poses")):
            for p_ in reader.take(N=5):
                if isinstance(p_, PathMsg):
                    viz[key] = max(viz[key], len(p_.poses))
                    if p_.header.frame_id not in viz["frames"]:
                        viz["frames"].append(p_.header.frame_id)
        for m in rosout_r.take(N=20):
            if isinstance(m, Log) and len(rosout) < 50:
                rosout.append({"name": m.name, "level": m.level, "msg": m.msg[:120]})
        for s in status_r.take(N=20):
            if not isinstance(s, String):
                continue
            status = s.data
            if not status.startswith("idle"):
                goal_taken = True
        # With the action, the result says when the goal was reached.
        if not args.follow_path and goal_taken and status.startswith("reached"):
            outcome = "reached"
            break
        if now - start > args.timeout:
            break
        # The fault begins once the robot has walked far enough (at once for far).
        if fault_t is None and args.fault != "none" and (path >= args.fault_at or args.fault == "far"):
            fault_t = now
            # A cloud fault starts with a cloud sent now.
            next_scan = now
            if args.fault in ("empty", "nan", "lag", "stop", "clock"):
                fault_end = now + args.fault_s
            if args.fault == "stop":
                stop_w.write(Bool(data=True))
            if args.fault == "cancel":
                cancel_w.write(Empty(structure_needs_at_least_one_member=0))
            if args.fault == "cancel_action":
                cancel_rq.write(CancelGoalRequest(client=client_id, seq=new_request(),
                                                  goal_info=GoalInfo(goal_id=goal_uuid,
                                                                     stamp=Time(sec=0, nanosec=0))))
            if args.fault == "sigterm":
                print("FAULT", flush=True)
        in_fault = fault_t is not None and (fault_end is None or now < fault_end)
        if args.fault == "stop" and fault_end is not None and now >= fault_end and not released:
            stop_w.write(Bool(data=False))
            released = True
        if args.fault == "far" and now - fault_t > 5.0:
            outcome = "refused" if path == 0.0 and max_speed == 0.0 and "refused" in status else outcome
            break
        if args.fault == "cancel_action" and fault_t is not None and now - fault_t > 3.0:
            outcome = ("canceled" if action["result_status"] == 5 and action["cancel_code"] == 0
                       and status.startswith("idle: goal canceled") else outcome)
            break
        if args.fault == "cancel" and fault_t is not None and now - fault_t > 3.0:
            outcome = "canceled" if status.startswith("idle: goal canceled") else outcome
            break
        if args.fault == "sigterm" and fault_t is not None and now - fault_t > 3.0:
            outcome = "stopped" if cmd == (0.0, 0.0, 0.0) else outcome
            break
        header = lambda frame, lag=0.0: Header(stamp=stamp(lag), frame_id=frame)
        # The simulator's clock at 100 Hz; the clock fault pauses it.
        if args.sim_time and now >= next_clock:
            if not (in_fault and args.fault == "clock"):
                clock_w.write(Clock(clock=stamp()))
            next_clock = now + 0.01
        if args.follow_path:
            for r in goal_rr.take(N=5):
                if isinstance(r, SendGoalResponse) and r.client == client_id:
                    action["accepted"] = r.accepted
                    if r.accepted and not result_asked:
                        result_rq.write(GetResultRequest(client=client_id, seq=new_request(),
                                                         goal_id=goal_uuid))
                        result_asked = True
            for r in result_rr.take(N=5):
                if isinstance(r, GetResultResponse) and r.client == client_id:
                    action["result_status"] = r.status
                    action["error_code"] = r.result.error_code
                    action["error_msg"] = r.result.error_msg
            for f in feedback_r.take(N=20):
                if (isinstance(f, FeedbackMessage) and goal_uuid is not None
                        and list(f.goal_id.uuid) == list(goal_uuid.uuid)):
                    action["feedback"] += 1
                    action["last_distance"] = round(f.feedback.distance_to_goal, 3)
            for r in cancel_rr.take(N=5):
                if isinstance(r, CancelGoalResponse) and r.client == client_id:
                    action["cancel_code"] = r.return_code
                    action["canceling"] = len(r.goals_canceling)
            for a in status_ar.take(N=5):
                if isinstance(a, GoalStatusArray):
                    action["statuses"] = [g.status for g in a.status_list][:8]
            if action["result_status"] == 4 and status.startswith("reached"):
                outcome = "reached"
                break
            unanswered = goal_sent_at is not None and action["accepted"] is None and now - goal_sent_at > 2.0
            if status and now >= next_goal and (goal_sent_at is None or unanswered):
                goal_uuid = UUID(uuid=[rng.getrandbits(8) for _ in range(16)])
                goal_rq.write(SendGoalRequest(client=client_id, seq=new_request(), goal_id=goal_uuid,
                                              goal=FollowPathGoal(path=gap_path(), controller_id="",
                                                                  goal_checker_id="",
                                                                  progress_checker_id="")))
                goal_sent_at = now
                action["goals_sent"] += 1
        if not args.follow_path and not goal_taken and now >= next_goal:
            q = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
            if args.tf == "map":
                # The goal's true position in odom, given in map.
                c, s_ = math.cos(MAP_YAW), math.sin(MAP_YAW)
                gx = MAP_X + c * goal[0] - s_ * goal[1]
                gy = MAP_Y + s_ * goal[0] + c * goal[1]
                goal_w.write(PoseStamped(header=header("map"), pose=Pose(
                    position=Vector3(x=gx, y=gy, z=0.0), orientation=q)))
            else:
                goal_w.write(PoseStamped(header=header("odom"), pose=Pose(
                    position=Vector3(x=goal[0], y=goal[1], z=0.0), orientation=q)))
            next_goal = now + 0.5
        if now >= next_odom:
            half = pose[2] / 2
            odom_w.write(Odometry(
                header=header("odom"),
                child_frame_id="base_link",
                pose=PoseWithCovariance(
                    pose=Pose(position=Vector3(x=pose[0], y=pose[1], z=0.0),
                              orientation=Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))),
                    covariance=[0.0] * 36),
                twist=TwistWithCovariance(
                    twist=Twist(linear=Vector3(x=cmd[0], y=cmd[1], z=0.0),
                                angular=Vector3(x=0.0, y=0.0, z=cmd[2])),
                    covariance=[0.0] * 36)))
            if args.tf == "map":
                t = stamp()
                tf_w.write(TFMessage(transforms=[
                    transform("map", "odom", MAP_X, MAP_Y, 0.0, quaternion(MAP_YAW), t),
                    transform("odom", "base_link", pose[0], pose[1], 0.0, quaternion(pose[2]), t),
                ]))
            next_odom = now + 0.05
        if now >= next_image:
            focal = 84.0 if args.fault == "camera_info" and images % 2 == 1 else 80.0
            info = camera_info(focal)
            info.header = header(camera_frame)
            info_w.write(info)
            image_w.write(Image(header=header(camera_frame), height=cam_h, width=cam_w,
                                encoding="bgr8", is_bigendian=0, step=cam_step, data=pixels))
            images += 1
            next_image = now + 0.5
        if now >= next_scan:
            lag = 2.0 if in_fault and args.fault == "lag" else 0.0
            if in_fault and args.fault == "empty":
                cloud = PointCloud2(header=header(lidar_frame), height=len(RINGS), width=0, fields=fields,
                                    is_bigendian=False, point_step=16, row_step=0, data=b"",
                                    is_dense=False)
            else:
                data = (nan_data if in_fault and args.fault == "nan"
                        else scan(pose, boxes, rng, mount_x, mount_yaw))
                cloud = PointCloud2(
                    header=header(lidar_frame, lag), height=len(RINGS), width=AZIMUTHS, fields=fields,
                    is_bigendian=False, point_step=16, row_step=16 * AZIMUTHS, data=bytes(data),
                    is_dense=False)
            points_w.write(cloud)
            next_scan = now + 0.1
        time.sleep(0.005)

    to_goal = math.hypot(pose[0] - goal[0], pose[1] - goal[1])
    summary = {
        "world": args.world,
        "fault": args.fault,
        "outcome": outcome,
        "time_s": round(time.monotonic() - start, 2),
        "pose": [round(v, 3) for v in pose],
        "distance_to_goal_m": round(to_goal, 3),
        "path_m": round(path, 3),
        "min_clearance_m": None if min_clear == float("inf") else round(min_clear, 3),
        "commands": commands,
        "costmaps": costmaps,
        "costmap_ok": costmap_ok,
        "most_lethal_cells": lethal_cells,
        "last_status": status,
        "last_command": list(cmd),
        "first_zero_s": None if first_zero_s is None else round(first_zero_s, 3),
        "moving_during_fault": moving_during,
        "moved_after_cancel_m": round(moved_after_cancel, 3),
        "rosout": rosout,
        "costmap_stamp_s": costmap_stamp,
        "action": action if args.follow_path else None,
        "viz": viz,
        "params_check": params_check if args.params_check else None,
    }
    print(json.dumps(summary), flush=True)
    if args.fault in ("far", "cancel", "sigterm", "cancel_action"):
        wanted = {"far": "refused", "cancel": "canceled", "sigterm": "stopped",
                  "cancel_action": "canceled"}[args.fault]
        return 0 if outcome == wanted else 1
    return 0 if outcome == "reached" and to_goal < 0.6 and costmaps > 0 and costmap_ok else 1


if __name__ == "__main__":
    sys.exit(main())
