"""Messages <-> numpy, the wire format of every topic and service (rclpy message types, no nodes).

Live half: ``messages`` (JointState readers/writers on serialised bytes,
WrenchStamped, Manipulability) and ``live_io`` with its C kernel
``_native_live_io``.  Request half: ``trajectory`` (JointTrajectory and the
flat arrays of InverseDynamicsArrays <-> checked (k, n) arrays).
May import: ``armdyn_ros.core``, message packages, ``rclpy.serialization``.
"""
