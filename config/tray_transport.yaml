# tray_transport parameters: the one source of truth for robot models, tray mount,
# motion limits, objects and node settings. ROS 2 parameters-file layout, so the same file
# works with `tray_transport_node --params-file FILE` and `--ros-args --params-file FILE`.
# SI units and radians everywhere.
tray_transport_node:
  ros__parameters:
    # --- robot -----------------------------------------------------------------------
    robot_model: fr3            # key into `robots` below: fr3 | panda
    joint_prefix: ""            # "" = the model's own prefix (fr3_ / panda_); else e.g. "left_fr3_"
    # --- planning --------------------------------------------------------------------
    default_object: obj2
    default_planner: sampling   # sampling | scurve | dp
    sample_time: 0.001          # s, output sample period (1 kHz as commanded on the FCI)
    # Tray motion limits (paper Sec. V-A experiment values).
    limits:
      jerk_max: 6500.0                  # m/s^3, translational jerk j_max
      acceleration_max: 13.0            # m/s^2, translational acceleration a_max
      velocity_max: 0.6                 # m/s, translational velocity v_max
      rotation_jerk_max: 4500.0         # rad/s^3, j_rm
      rotation_acceleration_max: 9.0    # rad/s^2, alpha_rm
      rotation_velocity_max: 2.5        # rad/s, omega_rm
      tilt_max: 0.2                     # rad, largest tray tilt theta_max
    # Objects: slender uniform aluminium cylinders of Table II; pressure_center_offset is
    # the r0 of Fig. 6. Mass from aluminium density 2700 kg/m^3; friction is an assumption
    # (the paper gives none) and only matters for sliding, which Eq. 1 rules out here.
    objects:
      obj1: {height: 0.20, radius: 0.0075, mass: 0.0954, friction: 0.5, pressure_center_offset: 0.003}
      obj2: {height: 0.18, radius: 0.010,  mass: 0.1527, friction: 0.5, pressure_center_offset: 0.006}
      obj3: {height: 0.16, radius: 0.010,  mass: 0.1357, friction: 0.5, pressure_center_offset: 0.0075}
    # --- node ------------------------------------------------------------------------
    state_rate: 50.0            # Hz, /tray_state and /object_state (preview playback and FK of /joint_states)
    base_frame: ""              # frame_id of published messages; "" = the robot's <prefix>link0 (fr3_link0)
    dds_interfaces: ""          # comma-separated interface IPs for DDS, e.g. "127.0.0.1"; "" = all
                                # (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST or ROS_LOCALHOST_ONLY=1 also mean 127.0.0.1)
