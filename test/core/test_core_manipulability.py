"""Manipulability of the UR5e and the Panda against independent formulas.

Jv (linear rows of the tip Jacobian) and M⁻¹ = inv(M) are recomputed here;
the ellipsoids are Jv Jvᵀ, A = Jv M⁻¹ W Wᵀ M⁻ᵀ Jvᵀ and Mx = (Jv M⁻¹ Jvᵀ)⁻¹.
The acceleration ellipsoid is checked for its meaning too: the tip
accelerations a = Jv M⁻¹ τ reachable with ‖τ‖ ≤ 1 have the support function
h(u) = max uᵀa = √(uᵀAu), smallest along axes[0].
"""

from __future__ import annotations

import numpy as np
import pytest

from armdyn_ros.core import LivePipeline, manipulability
from armdyn_ros.core.dynamics.manipulability import damped_inverse_eigenvalues


def reference(dyn, q, weights=None):
    jv = dyn.jacobian(q)[:3]
    m_inv = np.linalg.inv(dyn.mass_matrix(q))
    mob = jv @ m_inv
    w = mob if weights is None else mob * weights
    return jv, m_inv, jv @ jv.T, w @ w.T, np.linalg.inv(mob @ jv.T)


def check_ellipsoid(ell, matrix, rtol=1e-9):
    scale = np.abs(matrix).max()
    assert np.all(np.diff(ell.eigenvalues) >= 0)
    np.testing.assert_allclose(ell.axes.T @ ell.axes, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(ell.eigenvalues, np.linalg.eigvalsh(matrix), atol=rtol * scale)
    np.testing.assert_allclose(matrix @ ell.axes, ell.axes * ell.eigenvalues, atol=rtol * scale)
    # stable signs: the largest component of each axis is positive
    idx = np.argmax(np.abs(ell.axes), axis=0)
    assert np.all(ell.axes[idx, np.arange(3)] > 0)


@pytest.mark.parametrize("weighting", ["none", "effort_limits"])
def test_ellipsoids_and_indices_against_the_formulas(arm, rng, weighting):
    dyn = arm.dynamics()
    weights = arm.robot.effort_limits if weighting == "effort_limits" else None
    for _ in range(20):
        q, _, _ = arm.random_state(rng)
        res = dyn.manipulability(q, torque_weighting=weighting)
        _, _, vel, acc, mx = reference(dyn, q, weights)
        check_ellipsoid(res.velocity, vel)
        check_ellipsoid(res.acceleration, acc)
        check_ellipsoid(res.inertia, mx)
        assert res.kinematic_index == pytest.approx(np.sqrt(np.linalg.det(vel)), rel=1e-9)
        assert res.dynamic_index == pytest.approx(np.sqrt(np.linalg.det(acc)), rel=1e-9)
        np.testing.assert_allclose(res.hardest_direction, res.acceleration.axes[:, 0])
        np.testing.assert_allclose(res.tip_position, dyn.frame_pose(q)[0], atol=1e-14)
        assert not res.near_singular


def test_effort_weighting_changes_the_acceleration_ellipsoid_only(ur5e, rng):
    dyn = ur5e.dynamics()
    q, _, _ = ur5e.random_state(rng)
    plain, weighted = dyn.manipulability(q), dyn.manipulability(q, torque_weighting="effort_limits")
    np.testing.assert_allclose(plain.velocity.eigenvalues, weighted.velocity.eigenvalues)
    np.testing.assert_allclose(plain.inertia.eigenvalues, weighted.inertia.eigenvalues)
    assert weighted.dynamic_index > 100 * plain.dynamic_index  # W = diag(150, …, 28) N·m


def test_hardest_direction_has_the_least_tip_acceleration(arm, rng):
    dyn = arm.dynamics()
    n = arm.robot.n
    for _ in range(5):
        q, _, _ = arm.random_state(rng)
        res = dyn.manipulability(q)
        jv, m_inv, _, acc, _ = reference(dyn, q)
        taus = rng.normal(size=(20000, n))
        taus /= np.linalg.norm(taus, axis=1, keepdims=True)
        tip_acc = taus @ (jv @ m_inv).T   # (samples, 3): a = Jv M⁻¹ τ for unit τ
        dirs = rng.normal(size=(500, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        dirs = np.vstack([res.acceleration.axes.T, dirs])
        sampled = (tip_acc @ dirs.T).max(axis=0)                   # max over τ of uᵀa
        exact = np.sqrt(np.einsum("ki,ij,kj->k", dirs, acc, dirs))  # √(uᵀ A u)
        assert np.all(sampled <= exact * (1 + 1e-12))
        assert np.all(sampled >= 0.9 * exact)
        assert exact[0] == pytest.approx(np.sqrt(res.acceleration.eigenvalues[0]), rel=1e-9)
        assert exact[2] == pytest.approx(np.sqrt(res.acceleration.eigenvalues[2]), rel=1e-9)
        assert np.all(exact[0] <= exact * (1 + 1e-12))   # axes[0]: the least support
        # from the samples alone: every clearly easier direction reached more than axes[0]
        clear = exact > exact[0] / 0.9
        assert clear.sum() > 100 and np.all(sampled[clear] > sampled[0])
        # the torque that attains the support along axes[0]
        grad = m_inv.T @ jv.T @ res.acceleration.axes[:, 0]
        best = grad / np.linalg.norm(grad)
        assert res.acceleration.axes[:, 0] @ (jv @ m_inv @ best) == pytest.approx(exact[0], rel=1e-9)


@pytest.mark.parametrize("q", [
    [0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0],  # stretched upright, wrist axes aligned
    [0.3, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 1.0],
])
def test_exact_singularity_gives_no_nan(ur5e, q):
    dyn = ur5e.dynamics()
    for weighting in ("none", "effort_limits"):
        res = dyn.manipulability(q, torque_weighting=weighting)
        assert res.near_singular
        assert res.kinematic_index < 1e-12 and res.dynamic_index < 1e-9
        for ell in (res.velocity, res.acceleration, res.inertia):
            assert np.isfinite(ell.eigenvalues).all() and np.isfinite(ell.axes).all()
            assert np.all(ell.eigenvalues >= 0)
            np.testing.assert_allclose(ell.axes.T @ ell.axes, np.eye(3), atol=1e-12)
        # the one direction the tip can still move in keeps its exact value
        _, _, vel, _, _ = reference(dyn, q)
        assert res.velocity.eigenvalues[2] == pytest.approx(np.linalg.eigvalsh(vel)[2], rel=1e-12)


def test_elbow_singularity_of_the_wrist_point(ur5e):
    """The wrist-1 origin only moves with joints 1-3: stretched elbow = rank 2."""
    dyn = ur5e.dynamics()
    res = dyn.manipulability(np.zeros(6), frame="wrist_1_link")
    assert res.near_singular and res.kinematic_index < 1e-12
    assert np.isfinite(res.inertia.eigenvalues).all()


def test_damped_inverse_is_exact_above_the_threshold():
    inv, near = damped_inverse_eigenvalues(np.array([1e-3, 0.5, 2.0]))
    np.testing.assert_allclose(inv, [1e3, 2.0, 0.5])
    assert not near
    inv, near = damped_inverse_eigenvalues(np.array([-1e-18, 1e-9, 2.0]), tolerance=1e-6)
    assert near and np.allclose(inv, [1 / 2e-6, 1 / 2e-6, 0.5])


def test_free_function_matches_dynamics_and_live_pipeline(arm, rng):
    dyn = arm.dynamics()
    pipe = LivePipeline(dyn, acceleration_mode="zero")
    for k in range(10):
        q, qd, _ = arm.random_state(rng)
        pipe.compute(q, qd, 1.0 + k)
        for weighting in ("none", "effort_limits"):
            a = dyn.manipulability(q, torque_weighting=weighting)
            b = pipe.manipulability(weighting)
            jv, m_inv, _, _, _ = reference(dyn, q)
            w = None if weighting == "none" else arm.robot.effort_limits
            c = manipulability(jv, m_inv, dyn.frame_pose(q)[0], w)
            for other in (b, c):
                np.testing.assert_allclose(other.tip_position, a.tip_position, atol=1e-13)
                assert other.kinematic_index == pytest.approx(a.kinematic_index, rel=1e-10)
                assert other.dynamic_index == pytest.approx(a.dynamic_index, rel=1e-9)
                assert other.near_singular == a.near_singular
                for name in ("velocity", "acceleration", "inertia"):
                    ea, eo = getattr(a, name), getattr(other, name)
                    np.testing.assert_allclose(eo.eigenvalues, ea.eigenvalues, rtol=1e-9,
                                               atol=1e-12 * ea.eigenvalues.max())
                    np.testing.assert_allclose(eo.axes, ea.axes, atol=1e-8)


# --------------------------------------------------------------- the 3×3 eigensolver
def random_rotation(rng):
    quat, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return quat


def symmetric_cases(rng):
    """Random, badly scaled, rank-deficient and exactly/nearly degenerate symmetric 3×3s."""
    cases = []
    for scale in (1e-9, 1e-3, 1.0, 1e4):
        for _ in range(30):
            a = rng.normal(size=(3, 3))
            cases.append(scale * (a + a.T))
    for eig in ([0, 0, 1], [0, 1, 1], [1, 1, 1], [2, 2, 5], [0, 0, 0], [1e-20, 1, 2],
                [1, 1 + 1e-12, 3], [-1, 0, 1], [1e-3, 1e-3, 1e3]):
        for _ in range(10):
            r = random_rotation(rng)
            cases.append(r @ np.diag(eig) @ r.T)
    cases += [np.eye(3), np.diag([3.0, 1.0, 2.0]), np.zeros((3, 3)),
              np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.0]])]
    return cases


def check_against_numpy(values, vectors, matrix):
    scale = max(np.abs(matrix).max(), 1e-300)
    ref_values, ref_vectors = np.linalg.eigh(matrix)
    assert np.all(np.diff(values) >= 0)
    np.testing.assert_allclose(values, ref_values, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(vectors.T @ vectors, np.eye(3), atol=1e-13)
    np.testing.assert_allclose((vectors * values) @ vectors.T, matrix, rtol=0, atol=1e-13 * scale)
    # same invariant subspaces: compare projectors on clusters of (numerically) equal eigenvalues
    start = 0
    for k in range(1, 4):
        if k == 3 or ref_values[k] - ref_values[k - 1] > 1e-6 * scale:
            mine = vectors[:, start:k] @ vectors[:, start:k].T
            ref = ref_vectors[:, start:k] @ ref_vectors[:, start:k].T
            gap = min([ref_values[start] - ref_values[start - 1]] if start else [np.inf]
                      + ([ref_values[k] - ref_values[k - 1]] if k < 3 else [np.inf]))
            np.testing.assert_allclose(mine, ref, atol=max(1e-12, 1e-14 * scale / gap))
            start = k


def test_eigensolver_matches_numpy_eigh(rng):
    from armdyn_ros.core.dynamics.manipulability import symmetric_eig3

    cases = symmetric_cases(rng)
    assert len(cases) > 200
    for matrix in cases:
        check_against_numpy(*symmetric_eig3(matrix), matrix)
        # only the lower triangle is read, as numpy.linalg.eigh does by default
        skewed = matrix + np.triu(rng.normal(size=(3, 3)), 1)
        values, vectors = symmetric_eig3(skewed)
        check_against_numpy(values, vectors, np.tril(skewed) + np.tril(skewed, -1).T)


def _canonical_axes(axes: np.ndarray) -> np.ndarray:
    """Flip eigenvector signs so each axis' largest component is positive (first one on ties)."""
    idx = np.argmax(np.abs(axes), axis=-2)
    signs = np.sign(np.take_along_axis(axes, idx[..., None, :], axis=-2))
    signs[signs == 0] = 1.0
    return axes * signs


def reference_manipulability(jv, m_inverse, tip, weights=None, tolerance=1e-6):
    """The first implementation (numpy eigh on a (3, 3, 3) stack), kept as the specification."""
    mobility = jv @ m_inverse
    weighted = mobility if weights is None else mobility * weights
    stack = np.stack([jv @ jv.T, weighted @ weighted.T, mobility @ jv.T])
    values, axes = np.linalg.eigh(stack)
    axes = _canonical_axes(axes)
    clipped = np.maximum(values, 0.0)
    roots = np.sqrt(clipped)
    inv_values, singular_mob = damped_inverse_eigenvalues(values[2], tolerance)
    near = singular_mob or clipped[0, 0] < tolerance * max(clipped[0, 2], 1e-300)
    return dict(kinematic=roots[0].prod(), dynamic=roots[1].prod(), near=bool(near),
                ellipsoids=[(clipped[0], axes[0], stack[0]), (clipped[1], axes[1], stack[1]),
                            (inv_values[::-1], axes[2][:, ::-1], np.linalg.pinv(stack[2]))])


def test_manipulability_equals_the_reference_implementation(arm, rng):
    dyn = arm.dynamics()
    n = arm.robot.n
    inputs = []
    for _ in range(40):
        q, _, _ = arm.random_state(rng)
        inputs.append((dyn.jacobian(q)[:3], dyn.mass_matrix_inverse(q)))
    for _ in range(20):  # synthetic: random, rank-deficient and zero Jacobians
        a = rng.normal(size=(n, n))
        m_inv = a @ a.T + 0.1 * np.eye(n)
        jv = rng.normal(size=(3, n))
        kind = rng.integers(4)
        if kind == 1:
            jv[2] = 0.0
        elif kind == 2:
            jv[1:] = jv[0] * rng.normal(size=(2, 1))
        elif kind == 3:
            jv[:] = 0.0
        inputs.append((jv, m_inv))
    tip = np.array([0.1, 0.2, 0.3])
    for jv, m_inv in inputs:
        for weights in (None, arm.robot.effort_limits):
            got = manipulability(jv, m_inv, tip, weights)
            ref = reference_manipulability(jv, m_inv, tip, weights)
            assert got.near_singular == ref["near"]
            # an index is √(λ0 λ1 λ2): at a singularity λ0 is rounding (±1e-14 λmax for either
            # solver), so both indices agree to √(1e-14 λmax) λmax, not better
            for index, (_, _, matrix) in (("kinematic", ref["ellipsoids"][0]),
                                          ("dynamic", ref["ellipsoids"][1])):
                lmax = np.linalg.eigvalsh(matrix)[-1]
                assert getattr(got, f"{index}_index") == pytest.approx(
                    ref[index], rel=1e-9, abs=1e-7 * lmax ** 1.5 + 1e-300)
            np.testing.assert_array_equal(got.tip_position, tip)
            assert got.tip_position is not tip
            for ell, (values, axes, _) in zip((got.velocity, got.acceleration, got.inertia),
                                              ref["ellipsoids"]):
                scale = max(values.max(), 1e-300)
                np.testing.assert_allclose(ell.eigenvalues, values, rtol=1e-9, atol=1e-12 * scale)
                np.testing.assert_allclose(ell.axes.T @ ell.axes, np.eye(3), atol=1e-12)
                distinct = np.diff(values) > 1e-6 * scale
                for k in range(3):
                    separated = (k == 0 or distinct[k - 1]) and (k == 2 or distinct[k])
                    if separated:  # a unique axis: the same vector, same canonical sign
                        np.testing.assert_allclose(ell.axes[:, k], axes[:, k], atol=1e-8)
