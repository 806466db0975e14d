"""Starts vern-ros2 as a Nav2 bringup starts its nodes: a parameter file, a namespace, and the
remaps of a namespaced robot.

    ros2 launch vern-ros2 vern.launch.py
    ros2 launch vern-ros2 vern.launch.py namespace:=robot1 params_file:=/path/to/robot.yaml
    ros2 launch vern-ros2 vern.launch.py rviz:=true

Include it from a bringup launch file in place of Nav2's controller_server (see the package's
README). The parameter file may name only what it changes; `vern-ros2 --print-params
--ros-layout` writes one with every parameter and its default.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    namespace = LaunchConfiguration("namespace")
    params_file = LaunchConfiguration("params_file")
    log_level = LaunchConfiguration("log_level")
    cmd_vel = LaunchConfiguration("cmd_vel_topic")
    share = FindPackageShare("vern-ros2")
    return LaunchDescription([
        DeclareLaunchArgument(
            "namespace", default_value="",
            description="The robot's namespace: the node's relative topics resolve in it."),
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution([share, "params", "vern.yaml"]),
            description="A ROS parameter file for the node (the `/**` or `vern` section)."),
        DeclareLaunchArgument(
            "cmd_vel_topic", default_value="cmd_vel",
            description="Where the node's velocity commands go (a Nav2 bringup often routes "
                        "them through velocity_smoother or collision_monitor)."),
        DeclareLaunchArgument(
            "log_level", default_value="info", description="ROS's --log-level."),
        DeclareLaunchArgument(
            "rviz", default_value="false",
            description="Start RViz with the package's rviz/vern.rviz (the root namespace's topics)."),
        Node(
            package="vern-ros2",
            executable="vern-ros2",
            name="vern",
            namespace=namespace,
            output="screen",
            parameters=[params_file],
            arguments=["--ros-args", "--log-level", log_level],
            # As Nav2's bringup does: a namespaced robot's TF lives under its namespace.
            remappings=[("/tf", "tf"), ("/tf_static", "tf_static"), ("cmd_vel", cmd_vel)],
        ),
        Node(
            package="rviz2",
            executable="rviz2",
            arguments=["-d", PathJoinSubstitution([share, "rviz", "vern.rviz"])],
            condition=IfCondition(LaunchConfiguration("rviz")),
            output="screen",
        ),
    ])
