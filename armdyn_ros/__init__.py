"""armdyn_ros: manipulator dynamics (Pinocchio) served over ROS 2.

Parts, along the data flow (each imports only the parts after it):

* ``cli`` — the armdyn command line;
* ``recordings``, ``demo`` — armdyn bag analyze (ROS-free); armdyn_demo;
* ``figures`` — the figures both draw;
* ``node``, ``sim``, ``client`` — armdyn_node; armdyn_sim; the numpy service client;
* ``ros`` — what both executables share: parameters, model source, params files, spin loop;
* ``wire`` — messages <-> numpy (live topics with their C kernel, service requests);
* ``core`` — ROS-free dynamics (numpy in, numpy out), settings, simulation, estimation
  (docs/layout.md).
"""

__version__ = "0.1.0"
