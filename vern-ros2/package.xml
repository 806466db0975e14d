<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- For colcon with colcon-ros-cargo (`colcon build --packages-select vern-ros2`): it builds the
     crate with cargo-ament-build, which installs the binary, the launch, params and rviz folders
     under the crate's own name. The name keeps the crate's hyphen so that the two agree;
     catkin_pkg warns of the hyphen and accepts it. -->
<package format="3">
  <name>vern-ros2</name>
  <version>0.1.0</version>
  <description>
    VERN-rs's ROS 2 node: drives a legged robot through vegetation from a lidar cloud, a
    camera, odometry and TF, on a pure-Rust DDS client.
  </description>
  <maintainer email="maintainers@vern-rs.invalid">The VERN-rs developers</maintainer>
  <license>MIT OR Apache-2.0</license>

  <buildtool_depend>cargo</buildtool_depend>
  <buildtool_depend>rustc</buildtool_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
