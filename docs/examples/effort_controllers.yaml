# ros2_control controller_manager parameters for the gravity feed-forward recipe
# (docs/recipes.md): a joint_state_broadcaster (joint_states for armdyn_node) and the
# effort controller docs/examples/gravity_relay.py commands, named effort_controller so that
# its topic is /effort_controller/commands (std_msgs/Float64MultiArray, the relay's default).
# The joints are the UR5e's of config/ur5e.yaml in the order the relay's `joints` parameter
# must list them. Needs a hardware interface with an "effort" command interface for each
# joint (ros2 control list_hardware_interfaces shows what yours exports).
#
# Load it with your driver's launch file (controller_manager's params), then:
#   ros2 control load_controller --set-state active joint_state_broadcaster
#   ros2 control load_controller --set-state active effort_controller
controller_manager:
  ros__parameters:
    update_rate: 500  # Hz

    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster

    effort_controller:
      # effort_controllers/JointGroupEffortController in Jazzy; from Kilted on the same as
      # forward_command_controller/ForwardCommandController with interface_name: effort
      type: effort_controllers/JointGroupEffortController

effort_controller:
  ros__parameters:
    joints:
      - shoulder_pan_joint
      - shoulder_lift_joint
      - elbow_joint
      - wrist_1_joint
      - wrist_2_joint
      - wrist_3_joint
