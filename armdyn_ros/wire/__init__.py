"""Messages <-> numpy, the wire format of every topic and service (rclpy message types, no nodes).

Live half: ``messages`` (JointState readers/writers on serialised bytes,
WrenchStamped, Manipulability) and ``live_io`` with its C kernel
``_native_live_io``.  Request half: ``trajectory`` (JointTrajectory <-> arrays),
``fast_srv_types`` with its C kernel ``_native_srv_codec`` and
``fast_srv_check`` (the start-up self-check and the checked types).
May import: ``armdyn_ros.core``, message packages, ``rclpy.serialization``.
"""
