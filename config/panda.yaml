# armdyn parameters for the Franka Emika Panda (config/panda.urdf).
#
# Kinematics and limits are Franka's published values; link inertial
# parameters and friction are the identification of Gaz et al., IEEE RA-L
# 2019 (see panda.urdf for the full citations). The base (panda_link0) mass
# is an estimate.
/**:
  ros__parameters:
    # URDF file. Resolved relative to this YAML's folder when not absolute.
    # Ignored when the parameter robot_description (URDF XML) is given.
    urdf_path: "panda.urdf"
    base_frame: panda_link0
    tip_frame: panda_link8                        # the flange
    gravity: [0.0, 0.0, -9.81]                    # m/s^2 in base_frame (arm mounted upright)
    # No end effector by default. With a Franka Hand mounted, set e.g.
    #   mass: 0.73 (the Franka Hand's nominal mass in Franka's own robot
    #         description; the datasheet gives approx. 0.7 kg),
    #   com: [0.0, 0.0, 0.04] (ESTIMATE: on the flange axis, ~4 cm out),
    #   inertia: [0.0017, 0.0, 0.0, 0.0017, 0.0, 0.0027] (ESTIMATE: a 0.06 x
    #            0.20 x 0.08 m box of that mass, turned 45 deg about z as the
    #            hand is on the flange; products of inertia neglected),
    # or better the values configured for your end effector in Franka Desk.
    payload:
      mass: 0.0                                   # kg (Panda rated payload 3 kg)
      com: [0.0, 0.0, 0.0]                        # m, in payload.frame
      inertia: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]     # kg m^2 about the COM: ixx, ixy, ixz, iyy, iyz, izz
      frame: panda_link8
    # Friction per joint (viscous + Coulomb + static/Stribeck model of armdyn):
    # viscous [N m s/rad], coulomb [N m], static (breakaway) [N m], stribeck_velocity [rad/s].
    #
    # Source: the friction identified by Gaz et al. (IEEE RA-L 2019), as
    # published in the authors' repository FrankaEmikaPandaDynModel
    # (matlab/dyn_model_panda/get_FrictionTorque.m):
    #   tau_f(qd) = phi1 / (1 + exp(-phi2 (qd + phi3))) - phi1 / (1 + exp(-phi2 phi3))
    #   joint:   1         2         3         4         5         6          7
    #   phi1  0.54615   0.87224   0.64068   1.2794    0.83904   0.30301    0.56489   [N m]
    #   phi2  5.1181    9.0657    10.136    5.5903    8.3469    17.133     10.336    [s/rad]
    #   phi3  0.039533  0.025882 -0.04607   0.036194  0.026226 -0.021047   0.0035526 [rad/s]
    # Mapping to armdyn's model (how each number below was obtained):
    #   * The sigmoid equals (phi1/2) tanh(phi2 (qd + phi3) / 2) + const: a
    #     smoothed Coulomb friction of amplitude phi1/2 that saturates, so
    #     coulomb = phi1 / 2 (mean of the magnitudes of its two asymptotes);
    #   * its slope vanishes at speed, so viscous = 0 (the slope phi1 phi2 / 4
    #     at the centre is the width of the smoothing, not a viscous term);
    #   * it has no breakaway peak, so static = coulomb (the Stribeck term is
    #     then inactive);
    #   * stribeck_velocity = 2 / phi2, the velocity scale of that tanh. With
    #     static = coulomb it has no effect in armdyn's model
    #     F = (Fc + (Fs - Fc) exp(-(qd/vs)^2)) sign(qd) + b qd, which switches
    #     sign sharply at qd = 0 where the sigmoid is smooth over ~|qd| < 2/phi2;
    #     it records the published transition width;
    #   * dropped: the small asymmetry of the fit (the sigmoid is centred at
    #     qd = -phi3, so the moving-joint friction is offset by
    #     phi1 (1/2 - 1/(1 + exp(-phi2 phi3))) = -0.028, -0.051, +0.073,
    #     -0.064, -0.046, +0.027, -0.005 N m), which a symmetric model cannot hold.
    friction:
      panda_joint1: {viscous: 0.0, coulomb: 0.273075, static: 0.273075, stribeck_velocity: 0.39077}
      panda_joint2: {viscous: 0.0, coulomb: 0.43612,  static: 0.43612,  stribeck_velocity: 0.220612}
      panda_joint3: {viscous: 0.0, coulomb: 0.32034,  static: 0.32034,  stribeck_velocity: 0.197317}
      panda_joint4: {viscous: 0.0, coulomb: 0.6397,   static: 0.6397,   stribeck_velocity: 0.357763}
      panda_joint5: {viscous: 0.0, coulomb: 0.41952,  static: 0.41952,  stribeck_velocity: 0.23961}
      panda_joint6: {viscous: 0.0, coulomb: 0.151505, static: 0.151505, stribeck_velocity: 0.116734}
      panda_joint7: {viscous: 0.0, coulomb: 0.282445, static: 0.282445, stribeck_velocity: 0.193498}
    # armdyn_sim only (armdyn_node ignores it): the start pose, at rest, in joint order (rad).
    # The Panda's zero pose is outside panda_joint4's limits [-3.0718, -0.0698]. This is
    # Franka's "ready" pose (joint4 = -3 pi/4, joint6 = pi/2, joint7 = pi/4): away from
    # singular poses (translational Jacobian singular values ratio 0.44), at least 0.71 rad
    # from every limit, G(panda_joint4) = 18.6 N m. armdyn_sim's controller
    # (controller.mode hold, the default) holds it.
    initial_positions: [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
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
