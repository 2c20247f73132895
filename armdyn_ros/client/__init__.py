"""Library clients of armdyn_node's services for Python programs (rclpy + numpy).

``inverse_dynamics`` (``InverseDynamicsClient``: numpy arrays in, torques as a
(k, n) array out, through ``~/inverse_dynamics_arrays``; ``request`` and
``result_of`` build and read its messages).  ``from armdyn_ros.client import InverseDynamicsClient``.
May import: ``armdyn_ros.wire``, ``armdyn_ros.core``, rclpy and the message
packages; not ``node``, ``sim``, ``demo``, ``recordings`` or ``cli``.
"""

from .inverse_dynamics import InverseDynamicsClient, InverseDynamicsResult, request, result_of

__all__ = ["InverseDynamicsClient", "InverseDynamicsResult", "request", "result_of"]
