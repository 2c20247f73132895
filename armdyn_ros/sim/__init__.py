"""armdyn_sim: a simulated arm publishing joint_states in real time.

May import: ``armdyn_ros.ros``, ``armdyn_ros.wire``, ``armdyn_ros.core``; not ``node``, ``cli`` or ``demo``.
"""
