"""ROS-free dynamics core of armdyn_ros (numpy in, numpy out; Pinocchio inside).

Owns the robot model, the dynamics, friction, manipulability, the live
pipeline, forward simulation and its worker process, the settings builder
(``settings``: every parameter's default) and the C kernel loader
(``native``).  Imports only numpy, Pinocchio and the standard library,
never rclpy or another armdyn_ros subpackage.

Units are SI; joint vectors are in ``RobotModel.joint_names`` order; Cartesian
quantities are in the base frame.
"""

from .contact import Contact, ContactSamples, ContactSurface
from .dynamics import Dynamics, EffortCheck, ExternalWrench, TorqueTerms
from .friction import FrictionModel
from .live import AccelerationEstimator, LivePipeline
from .manipulability import Ellipsoid, Manipulability, manipulability
from .model import Payload, RobotModel, as_batch, as_vector
from .opspace import OperationalSpace, operational_space
from .urdf_checks import UrdfSummary, inspect_urdf, read_urdf_file

__all__ = [
    "AccelerationEstimator", "Contact", "ContactSamples", "ContactSurface", "Dynamics",
    "EffortCheck", "Ellipsoid", "ExternalWrench", "FrictionModel", "LivePipeline", "Manipulability", "OperationalSpace", "Payload",
    "RobotModel", "TorqueTerms", "UrdfSummary", "as_batch", "as_vector", "inspect_urdf",
    "manipulability", "operational_space", "read_urdf_file",
]
