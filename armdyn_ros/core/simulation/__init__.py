"""Forward simulation (ROS-free): integrators, stick-slip joint friction, contact.

Owns the integrators and the stick-slip step (``integrators``), contact
geometry and scenes (``contact``), the step's constraint problem — joint
friction, stops and contacts, one solver — and its kernels (``contact_solver``,
``contact_kernel``, the C kernel ``_native_contact.c``), the request/result simulator and the live stepper
(``simulator``) and the worker process (``worker``).  Imports ``core.dynamics``
and ``core.native``; never ``core.estimation``.
"""
