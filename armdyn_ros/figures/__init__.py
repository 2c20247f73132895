"""Figures that the demo and the recordings both draw (Matplotlib ``Figure`` objects to PNG).

``time_series`` (the per-joint grid, the base wrench and the manipulability
over time, saving and shading helpers).  Imports only numpy and Matplotlib,
no other armdyn_ros part, so ``demo`` and ``recordings`` (which runs without
ROS) may both use it.
"""
