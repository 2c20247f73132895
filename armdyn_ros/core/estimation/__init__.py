"""Estimation from measured efforts (ROS-free).

Owns the momentum observer, collision detection and wrench estimation
(``observer``), payload identification (``payload_identification``) and their
per-message live form (``live_estimation``).  Imports ``core.dynamics``; never
``core.simulation``.
"""
