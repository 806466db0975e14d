# Every parameter of vern-ros2 with its default, in the layout of ROS 2 parameter files (the
# `/**` section applies whatever the node is named or namespaced). Copy it, change what your
# robot needs and pass it as a launch file's `params_file` or with
#   vern-ros2 --ros-args --params-file vern.yaml
# A file may also name only what it changes. `vern-ros2 --print-params --ros-layout` writes
# this file; a test keeps the two equal.
/**:
  ros__parameters:
    preset: vern
    node_name: vern
    namespace: /
    use_sim_time: false
    dds:
      only_networks: []
      service_mapping: auto
    topics:
      points: points
      image: image
      camera_info: camera_info
      odom: odom
      goal: goal_pose
      cancel: vern/cancel
      stop: vern/stop
      cmd_vel: cmd_vel
      costmap: vern/costmap
      status: vern/status
      tf: /tf
      tf_static: /tf_static
      clock: /clock
      follow_path: follow_path
      guide_path: vern/guide_path
      rollout: vern/rollout
      markers: vern/markers
      tiles_image: vern/tiles/image
    frames:
      odom: odom
      base: base_link
    rates:
      control_hz: 10.0
      costmap_hz: 2.0
      stale_after_s: 0.5
      image_stale_after_s: 1.0
      freshness: auto
      max_clock_offset_s: 3600.0
    goal:
      max_distance_m: 30.0
      timeout_s: 30.0
      progress_m: 0.25
    odom:
      max_jump_m: 1.0
      max_jump_rad: 0.5
    logs:
      repeat_s: 10.0
      rosout: true
    tf:
      cache_s: 10.0
      tolerance_s: 0.2
      publish_odom: false
    viz:
      enabled: true
      tiles_image: true
    lidar:
      mount: null
      min_points: 100
      max_points: 524288
    camera:
      use_camera_info: true
      mount_from_tf: true
      info_tolerance: 0.005
      info_settle_s: 2.0
    classifier:
      weights: weights/vern-small
      device: cpu
    navigator:
      body:
        footprint: !rect
          length: 1.1
          width: 0.5
        height: 0.9
        margin: 0.05
      grid:
        width: 200
        height: 200
        resolution: 0.05
        origin:
        - -5.0
        - -5.0
      slices:
        low:
          z_min: 0.05
          z_max: 0.5
        mid:
          z_min: 0.5
          z_max: 1.0
        high:
          z_min: 1.55
          z_max: 3.0
        min_hits: 1
        lidar:
          sensor:
          - 0.0
          - 0.0
          - 0.9
          min_range: 0.3
      obstacle_memory:
        blind_radius: 3.2
        record_radius: 4.0
        fade_s: 30.0
      solids:
        vertical:
          band:
            z_min: 1.35
            z_max: 2.2
          min_rings: 2
          max_spread: 0.08
          max_range: 9.0
        continuous:
          band:
            z_min: 0.06
            z_max: 1.2
          min_points: 16
          max_step: 0.05
          max_range: 6.0
          min_width: 0.2
        permeability: null
        rings: 16
        trunk_radius: 0.1
        surface_radius: 0.0
        fade: 60.0
        reach: 1.5
        capacity: 65536
      camera:
        intrinsics:
          fx: 320.0
          fy: 320.0
          cx: 320.0
          cy: 240.0
          width: 640
          height: 480
        position:
        - 0.4
        - 0.0
        - 0.85
        roll: 0.0
        pitch: 0.34906585039886584
        yaw: 0.0
        max_range: 5.0
      tiles:
        rows: 2
        cols: 2
      confidence: classifier
      body_height: 0.3
      vegetation:
        weights:
          w_s: 0.3
          w_d: 0.6
          w_npv: 1.0
          b_npv: 3.0
        use_height: true
        memory_fade_s: 60.0
      plan_on: vegetation
      classify_period: 0.5
      goal_tolerance: 0.5
      window_from_command: true
      guide:
        lethal_penalty: 30.0
        inflation: 0.4
        inflation_penalty: 8.0
        cost_weight: 0.05
        lookahead: 3.0
        hysteresis: 0.2
        replan_period: 0.3
      occlusion:
        cost: 10.0
        speed: 0.25
        latency: 0.2
        margin: 0.1
        solid_margin: 0.3
        doubt_tall_solids: true
      bumps:
        radius: 0.2
        fade: 60.0
        capacity: 64
      planner:
        form: unicycle
        v_min: 0.0
        v_max: 1.0
        vy_max: 0.5
        w_max: 1.0
        acc_v: 1.5
        acc_vy: 1.0
        acc_w: 3.0
        brake_accel: 1.5
        control_period: 0.1
        sim_time: 2.5
        dt: 0.1
        rollout_steps: null
        sampling: !count
          v: 11
          w: 21
          vy: 5
        critics:
        - critic: heading
          weight: 1.0
        - critic: obstacle
          weight: 0.5
        - critic: velocity
          weight: 1.0
        - critic: clearance
          weight: 0.5
        - critic: path_progress
          weight: 1.0
        normalize: true
        cautious_threshold: 20.0
        cautious_floor: 0.3
        stall: null
        prefer_later_ties: false
      recovery:
        monitor:
          freeze_window: 5.0
          min_progress: 0.3
          trap_window: 1.0
          trap_motion: 0.03
          trap_rotation: 0.03
          trap_ratio: 0.15
          command_eps: 0.05
          jump: 1.0
          capacity: 4096
          frozen_for: 0.25
          stand_window: 2.5
          reach: 0.6
          collisions: true
        memory:
          safe_spacing: 0.5
          safe_capacity: 1000
          unsafe_capacity: 64
          unsafe_radius: 0.3
          merge_radius: 0.4
        fallbacks:
        - !step_aside
          phenomena:
            freezing: true
            entrapment: true
            collision: true
          straight_back:
            freezing: false
            entrapment: false
            collision: true
          last_resort: false
          over_own_spots: false
          k_p: 1.0
          v_max: 0.5
          tolerance: 0.15
          stall: 1.5
          clearance: 0.3
        - !return_to_safe
          phenomena:
            freezing: true
            entrapment: true
            collision: false
          k_p: 1.0
          v_max: 0.5
          tolerance: 0.15
          timeout: 10.0
          stall: 1.5
          retry: true
          clearance: 0.3
          min_distance: 0.3
        - !step_aside
          phenomena:
            freezing: false
            entrapment: true
            collision: false
          straight_back:
            freezing: false
            entrapment: true
            collision: false
          last_resort: true
          over_own_spots: true
          k_p: 1.0
          v_max: 0.5
          tolerance: 0.15
          stall: 1.5
          clearance: 0.3
        - !back_off
          speed: 0.5
          distance: 0.5
          tolerance: 0.15
          timeout: 4.0
          k_turn: 1.5
          w_max: 0.6
          clearance: 0.3
        - !back_up
          speed: 0.3
          distance: 1.0
          tolerance: 0.15
          timeout: 8.0
          k_turn: 1.5
          w_max: 0.6
          clearance: 0.3
        - !wait
          seconds: 2.0
      experience: null
