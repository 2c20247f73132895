# armdyn parameters for the two-link planar test arm (config/two_link_planar.urdf).
#
# The parameters of this arm are chosen, not measured: see the table at the top
# of two_link_planar.urdf. Friction is zero so that the torques equal the
# textbook rigid-body closed forms exactly.
/**:
  ros__parameters:
    # URDF file. Resolved relative to this YAML's folder when not absolute.
    # Ignored when the parameter robot_description (URDF XML) is given.
    urdf_path: "two_link_planar.urdf"
    base_frame: base_link
    tip_frame: tool
    # The arm moves in the x-y plane (both joint axes are +z), so gravity is
    # put in that plane, along -y, for the planar closed forms to apply:
    #   G1 = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 g cos(q1 + q2),  G2 = m2 lc2 g cos(q1 + q2).
    # With the default [0, 0, -9.81] the gravity torques of this arm are zero.
    gravity: [0.0, -9.81, 0.0]
    payload:
      mass: 0.0                                   # kg
      com: [0.0, 0.0, 0.0]                        # m, in payload.frame
      inertia: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]     # kg m^2 about the COM: ixx, ixy, ixz, iyy, iyz, izz
      frame: tool
    # Friction model per joint: viscous [N m s/rad], coulomb [N m],
    # static (breakaway) [N m], stribeck_velocity [rad/s].
    # All zero here (stribeck_velocity is then irrelevant; it is kept positive).
    friction:
      joint1: {viscous: 0.0, coulomb: 0.0, static: 0.0, stribeck_velocity: 0.1}
      joint2: {viscous: 0.0, coulomb: 0.0, static: 0.0, stribeck_velocity: 0.1}
    # armdyn_sim only (armdyn_node ignores it): the start pose, at rest, in joint order (rad).
    # Upper link 1.0 rad below horizontal, elbow bent 0.8 rad: away from the straight-arm
    # singularity (q2 = 0), G = [7.22, 1.92] N m, 2.1 rad from the limits. armdyn_sim's
    # controller (controller.mode hold, the default) holds it; with controller.mode none
    # and no command the arm swings down from here.
    initial_positions: [-1.0, 0.8]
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
