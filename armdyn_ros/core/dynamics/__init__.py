"""The robot model and its dynamics (ROS-free; numpy and Pinocchio).

Owns the URDF reading and checks (``urdf_checks``), the model and payload
(``model``), joint friction (``friction``), inverse dynamics, the dynamics
terms, base wrench and effort checks (``rigid_body``), manipulability and the
Cartesian inertia (``manipulability``, ``opspace``) and the per-message live
pipeline (``live``).  Imports only ``core.native`` of the rest of the package;
simulation and estimation build on this room, never the other way round.
"""
