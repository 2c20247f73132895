"""What armdyn_node and armdyn_sim share on the ROS side.

``params`` (declaring and validating the parameters on a node; values and
defaults come from ``core.settings``), ``config`` (the one config-folder
finder, ``urdf_path`` resolution), ``model_source`` (the robot model of an
executable: description input, reload, generation, snapshot), ``spin``
(the spin loop and ``run_main`` with a quiet SIGINT/SIGTERM stop) and
``graph_checks`` (the start-up warning when the node's name is taken).
May import: ``armdyn_ros.core``, ``armdyn_ros.wire``, rclpy.
"""
