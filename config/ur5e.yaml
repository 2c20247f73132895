# armdyn parameters for the Universal Robots UR5e (config/ur5e.urdf).
#
# Joint names are UR's standard ones, so joint_states from a real UR5e
# (ur_robot_driver) match by name. Kinematics, link masses and centres of
# mass are UR's published values; inertia tensors, the base mass and the
# friction below are estimates (see ur5e.urdf and config/README.md).
/**:
  ros__parameters:
    # URDF file. Resolved relative to this YAML's folder when not absolute.
    # Ignored when the parameter robot_description (URDF XML) is given.
    urdf_path: "ur5e.urdf"
    # base_link is UR's DH base frame ("base" in UR's own ROS description,
    # which is rotated 180 deg about z from that description's base_link).
    base_frame: base_link
    tip_frame: tool0
    gravity: [0.0, 0.0, -9.81]                    # m/s^2 in base_frame (arm mounted upright)
    payload:
      mass: 0.0                                   # kg (UR5e rated payload 5 kg)
      com: [0.0, 0.0, 0.0]                        # m, in payload.frame
      inertia: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]     # kg m^2 about the COM: ixx, ixy, ixz, iyy, iyz, izz
      frame: tool0
    # Friction per joint (viscous + Coulomb + static/Stribeck model of armdyn):
    # viscous [N m s/rad], coulomb [N m], static (breakaway) [N m], stribeck_velocity [rad/s].
    #
    # ESTIMATE, not an identification: Universal Robots publishes no friction
    # data. The values are an order-of-magnitude estimate for strain-wave
    # (harmonic) drive joints of this size, referred to the joint output:
    # total friction at full speed (pi rad/s) of about 13 N m (~9 % of the
    # 150 N m rating) for the three large joints and about 4.6 N m (~16 % of
    # 28 N m) for the wrist joints, breakaway torque 20-25 % above Coulomb,
    # Stribeck velocity 0.05 rad/s. Joint friction of UR arms has been
    # identified in, e.g., N. Kovincic, A. Mueller, H. Gattringer et al.,
    # "Dynamic parameter identification of the Universal Robots UR5" (c. 2019);
    # P. Raviola et al., "Effects of Temperature and Mounting Configuration on
    # the Dynamic Parameters Identification of Industrial Robots", Robotics
    # 10(3):83, 2021 (UR3, UR5: viscous coefficients drop by about 17-20 % as
    # the joints warm up); E. Clochiatti, L. Scalera, P. Boscariol,
    # A. Gasparetto, "Electro-mechanical modeling and identification of the
    # UR5 e-series robot", Robotica, 2024. Replace these numbers with an
    # identification of your own arm when friction accuracy matters.
    friction:
      shoulder_pan_joint:  {viscous: 3.0, coulomb: 4.0, static: 5.0, stribeck_velocity: 0.05}
      shoulder_lift_joint: {viscous: 3.0, coulomb: 4.0, static: 5.0, stribeck_velocity: 0.05}
      elbow_joint:         {viscous: 3.0, coulomb: 4.0, static: 5.0, stribeck_velocity: 0.05}
      wrist_1_joint:       {viscous: 1.0, coulomb: 1.5, static: 1.8, stribeck_velocity: 0.05}
      wrist_2_joint:       {viscous: 1.0, coulomb: 1.5, static: 1.8, stribeck_velocity: 0.05}
      wrist_3_joint:       {viscous: 1.0, coulomb: 1.5, static: 1.8, stribeck_velocity: 0.05}
    # armdyn_sim only (armdyn_node ignores it): the start pose, at rest, in joint order (rad).
    # Upper arm 1.2 rad up from horizontal, elbow bent 1.0 rad, wrist_2 at -pi/2: away from
    # the shoulder, elbow and wrist singularities (translational Jacobian singular values
    # 0.86, 0.66, 0.26 m), G = [0, -34.9, -19.9, -1.8, 0, 0] N m, at least 1.57 rad from every
    # limit. armdyn_sim's controller (controller.mode hold, the default) holds it; with
    # controller.mode none and no command the arm falls from here. The straight-up pose
    # [0, -1.5708, 0, -1.5708, 0, 0] (G = 0) is singular: its manipulability is ~1e-12.
    initial_positions: [0.0, -1.2, 1.0, -1.4, -1.5708, 0.0]
    acceleration:
      mode: differentiate
      filter_cutoff_hz: 20.0
    manipulability:
      max_rate_hz: 10.0
      torque_weighting: none
    qos:
      joint_states: best_effort
    simulation:
      time_step: 0.001
      integrator: stick_slip
    limits:
      max_trajectory_points: 100000
      max_simulation_steps: 10000000
