"""armdyn_ros: manipulator dynamics (Pinocchio) served over ROS 2.

Parts, along the data flow (each imports only the parts after it):

* ``demo``, ``cli`` — armdyn_demo; the armdyn command line and numpy client;
* ``node``, ``sim`` — armdyn_node; armdyn_sim;
* ``ros`` — what both executables share: parameters, model source, spin loop;
* ``wire`` — messages <-> numpy (live topics and service requests, C codecs);
* ``core`` — ROS-free dynamics (numpy in, numpy out), settings, simulation.
"""

__version__ = "0.1.0"
