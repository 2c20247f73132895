"""The controller's reference (sim/controller.py, no ROS): the polynomials through a trajectory's points.

Checked against what the segments must satisfy, not against the code's own numbers: at every
knot the reference takes the given positions (and velocities, and accelerations when given),
is continuous in position and velocity between segments, a minimum-jerk motion sampled with
its derivatives is reproduced between the samples (a quintic through the samples of a
quintic is that quintic), and outside the trajectory the reference rests at its ends.
"""

from __future__ import annotations

import numpy as np

from armdyn_ros.sim.controller import Reference, estimated_velocities, trajectory_reference


def min_jerk(t, q0, q1, T):
    u = np.clip(t / T, 0.0, 1.0)[..., None]
    d = q1 - q0
    return (q0 + d * (10 * u**3 - 15 * u**4 + 6 * u**5), d * (30 * u**2 - 60 * u**3 + 30 * u**4) / T,
            d * (60 * u - 180 * u**2 + 120 * u**3) / T**2)


def test_quintic_through_samples_of_a_quintic_is_that_quintic():
    q0, q1, T = np.array([0.1, -0.4]), np.array([0.9, 0.3]), 2.0
    knots = np.linspace(0.0, T, 5)
    q, qd, qdd = min_jerk(knots, q0, q1, T)
    ref = trajectory_reference(knots, q, qd, qdd, q0, np.zeros(2))
    for t in np.linspace(0.0, T, 97):
        want = [x[0] for x in min_jerk(np.array([t]), q0, q1, T)]
        for got, w in zip(ref.at(t), want):
            np.testing.assert_allclose(got, w, atol=1e-12)


def test_cubic_and_estimated_velocities_meet_the_points_and_are_continuous():
    times = np.array([0.5, 1.0, 2.0])
    q = np.array([[0.2, 0.0], [0.6, -0.3], [0.1, 0.4]])
    start, start_v = np.array([0.0, 0.1]), np.array([0.3, 0.0])
    ref = trajectory_reference(times, q, None, None, start, start_v)
    np.testing.assert_allclose(ref.at(0.0)[0], start)        # from the arm's state at t = 0 ...
    eps = 1e-7
    np.testing.assert_allclose(ref.at(eps)[1], start_v, atol=1e-5)   # ... with its velocity
    v = estimated_velocities(np.concatenate([[0.0], times]), np.vstack([start, q]), start_v)
    np.testing.assert_allclose(v[2], 0.5 * ((q[1] - q[0]) / 0.5 + (q[2] - q[1]) / 1.0))
    for k, t in enumerate(times):
        if k < len(times) - 1:
            before, after = ref.at(t - eps), ref.at(t + eps)
            np.testing.assert_allclose(before[0], q[k], atol=1e-6)
            np.testing.assert_allclose(after[0], q[k], atol=1e-6)
            np.testing.assert_allclose(before[1], after[1], atol=1e-5)   # C1 at the knots
    np.testing.assert_allclose(ref.at(5.0)[0], q[-1])         # after the end: the last point,
    np.testing.assert_allclose(ref.at(5.0)[1], 0.0)           # at rest


def test_hold_is_a_point_at_rest():
    ref = Reference.hold([0.3, -0.2])
    for t in (-1.0, 0.0, 3.0):
        q, qd, qdd = ref.at(t)
        np.testing.assert_allclose(q, [0.3, -0.2])
        assert not qd.any() and not qdd.any()
