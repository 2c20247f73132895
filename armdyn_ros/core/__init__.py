"""ROS-free dynamics core of armdyn_ros (numpy in, numpy out; Pinocchio inside).

Three rooms and two modules: ``dynamics`` (the model, inverse dynamics,
friction, manipulability, the live pipeline), ``simulation`` (integrators,
stick-slip friction, contact, the simulator and its worker) and ``estimation``
(observer, collision detection, payload identification), with ``settings``
(every parameter's default; values + robot -> settings) above all three and
``native`` (the C kernel loader) below them.  Simulation and estimation never
import each other.  Imports only numpy, Pinocchio and the standard library,
never rclpy or another armdyn_ros subpackage.

Units are SI; joint vectors are in ``RobotModel.joint_names`` order; Cartesian
quantities are in the base frame.
"""

from .simulation.contact import Contact, ContactSamples, ContactSurface
from .dynamics.rigid_body import Dynamics, EffortCheck, ExternalWrench, TorqueTerms
from .dynamics.friction import FrictionModel
from .dynamics.live import AccelerationEstimator, LivePipeline
from .dynamics.manipulability import Ellipsoid, Manipulability, manipulability
from .dynamics.model import Payload, RobotModel, as_batch, as_vector
from .dynamics.opspace import OperationalSpace, operational_space
from .dynamics.urdf_checks import UrdfSummary, inspect_urdf, read_urdf_file

__all__ = [
    "AccelerationEstimator", "Contact", "ContactSamples", "ContactSurface", "Dynamics",
    "EffortCheck", "Ellipsoid", "ExternalWrench", "FrictionModel", "LivePipeline", "Manipulability", "OperationalSpace", "Payload",
    "RobotModel", "TorqueTerms", "UrdfSummary", "as_batch", "as_vector", "inspect_urdf",
    "manipulability", "operational_space", "read_urdf_file",
]
