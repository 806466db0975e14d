# vern-ros2's parameters in the layout of Nav2's parameter files: pass it with
#   vern-ros2 --ros-args --params-file vern_params.yaml
# (or as a launch file's `parameters=[...]`). The sections `/**` and the node's name apply;
# a key names only what it changes from the defaults (`vern-ros2 --print-params` lists them
# all), nested or dotted.
/**:
  ros__parameters:
    frames:
      odom: odom
      base: base_link
vern:
  ros__parameters:
    preset: vern
    topics:
      points: /points
      image: /camera/image_raw
      camera_info: /camera/camera_info
      odom: /odom
      cmd_vel: /cmd_vel
    rates.control_hz: 10.0
    goal.max_distance_m: 30.0
    classifier:
      weights: weights/vern-small
      device: cpu
