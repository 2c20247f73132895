"""armdyn_node: the live path, its services (including the simulation services), diagnostics, markers.

May import: ``armdyn_ros.ros``, ``armdyn_ros.wire``, ``armdyn_ros.core``; not ``sim``, ``cli`` or ``demo``.
"""
