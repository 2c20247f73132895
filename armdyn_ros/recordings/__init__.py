"""Recorded bags: the dynamics of every recorded joint state, offline (``armdyn bag analyze``).

Owns reading rosbag2 recordings (MCAP, SQLite3), decoding ``joint_states``,
computing over arrays what armdyn_node would publish for each message (τ with
the node's q̈ estimate, G, base wrench, manipulability, residual against
recorded efforts, momentum-observer external torques), the summary of one or
many recordings, the time-series table, the plots, the output bag, and
running many recordings in parallel (process pool or Dask).

It may import ``armdyn_ros.core`` (the ROS-free dynamics),
``armdyn_ros.figures`` (the figures it shares with the demo),
``armdyn_ros.ros.config`` (the params-file reader and ``urdf_path`` rule of
the node; no rclpy), the bag library ``rosbags`` and
numpy/PyYAML/matplotlib; never rclpy or the node's modules, so it runs
without a ROS installation.  Model and settings loading is isolated in
``model.load_dynamics``.

Modules: ``storage`` (find and read recordings), ``joint_states`` (CDR →
arrays), ``model`` (URDF/YAML → ``Dynamics`` + settings), ``compute`` (the
node's outputs over arrays), ``summary``, ``outputs`` (table, plots),
``output_bag``, ``analyze`` (one recording end to end), ``fleet`` (many, in
parallel), ``cli`` (``armdyn bag analyze``).
"""
