"""``manipulability`` and its 3×3 eigensolver against independent references.

References are independent of the implementation (Eigen's solver through
eigenpy): numpy.linalg.eigh on the products Jv Jvᵀ, (Jv M⁻¹ W)(Jv M⁻¹ W)ᵀ and
Jv M⁻¹ Jvᵀ formed here, random, rank-deficient, at tiny and huge scales, on
the bundled robots and at an exact singularity.
"""

from __future__ import annotations

import numpy as np
import pytest

from armdyn_ros.core.dynamics.manipulability import manipulability, symmetric_eig3

TOL = 1e-6


# ----------------------------------------------------------------- references
def reference(jv, m_inverse, weights=None, tolerance=TOL):
    """Eigenvalues/axes of the three ellipsoids from numpy.linalg.eigh (+ clip, lift, invert)."""
    mob = jv @ m_inverse
    acc = mob if weights is None else mob * weights
    mats = [jv @ jv.T, acc @ acc.T, mob @ jv.T]
    values, axes = zip(*(np.linalg.eigh(m) for m in mats))
    vel, acc_v, mob_v = (np.maximum(v, 0.0) for v in values)
    lifted = np.maximum(mob_v, tolerance * max(mob_v[2], 1e-300))
    near = bool(mob_v[0] < tolerance * max(mob_v[2], 1e-300)
                or vel[0] < tolerance * max(vel[2], 1e-300))
    return dict(mats=mats, values=[vel, acc_v, 1.0 / lifted[::-1]],
                axes=[axes[0], axes[1], axes[2][:, ::-1]], near=near,
                kinematic=float(np.prod(np.sqrt(vel))), dynamic=float(np.prod(np.sqrt(acc_v))))


def canonical(axes):
    """numpy's eigenvectors with each column's largest-|component| (first on ties) positive."""
    idx = np.abs(axes).argmax(axis=0)
    return axes * np.sign(axes[idx, np.arange(axes.shape[1])])


def assert_same_axis(got, ref, atol, signs=True):
    """``got`` is the unit vector ``ref`` with the canonical sign; up to sign when two
    components of ``ref`` tie in magnitude (the sign is then rounding's choice) or when
    ``signs`` is False (Eigen's vectors have no sign convention)."""
    top = np.sort(np.abs(ref))
    if signs and top[2] - top[1] > 1e-9:
        np.testing.assert_allclose(got, canonical(ref[:, None])[:, 0], atol=atol)
    else:
        assert min(np.abs(got - ref).max(), np.abs(got + ref).max()) <= atol


def check_against_reference(res, ref, index_atol=0.0):
    assert res.near_singular == ref["near"]
    for name, expect in (("kinematic_index", ref["kinematic"]), ("dynamic_index", ref["dynamic"])):
        assert getattr(res, name) == pytest.approx(expect, rel=1e-9, abs=index_atol)
    for k, ell in enumerate((res.velocity, res.acceleration, res.inertia)):
        values = ref["values"][k]
        scale = max(values.max(), 1e-300)
        assert np.all(np.diff(ell.eigenvalues) >= 0)
        np.testing.assert_allclose(ell.eigenvalues, values, rtol=1e-9, atol=1e-12 * scale)
        np.testing.assert_allclose(ell.axes.T @ ell.axes, np.eye(3), atol=1e-13)
        idx = np.abs(ell.axes).argmax(axis=0)
        assert np.all(ell.axes[idx, np.arange(3)] > 0)
        gaps = np.diff(values) > 1e-6 * scale
        for j in range(3):
            if (j == 0 or gaps[j - 1]) and (j == 2 or gaps[j]):   # a unique axis
                assert_same_axis(ell.axes[:, j], ref["axes"][k][:, j], atol=1e-8)


def random_inputs(rng, n, scale=1.0):
    a = rng.normal(size=(n, n))
    return scale * rng.normal(size=(3, n)), a @ a.T + 0.1 * np.eye(n), rng.uniform(5, 150, n)


# ------------------------------------------------------------ the 3×3 solver
def symmetric_cases(rng):
    """Random (any sign), tiny/huge scales, repeated, rank-deficient, exact and near ties."""
    cases = []
    for scale in (1e-300, 1e-150, 1e-9, 1.0, 1e6, 1e150, 1e300):
        for _ in range(20):
            a = rng.normal(size=(3, 3))
            cases.append(scale * (a + a.T) / 4)
    for eig in ([0, 0, 1], [0, 1, 1], [1, 1, 1], [2, 2, 5], [0, 0, 0], [1e-20, 1, 2],
                [1, 1 + 1e-12, 3], [-1, 0, 1], [1e-3, 1e-3, 1e3], [-5, -5, 2], [1e-16, 1e-8, 1]):
        for _ in range(10):
            q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            cases.append(q @ np.diag(eig) @ q.T)
    cases += [np.eye(3), np.diag([3.0, 1.0, 2.0]), np.zeros((3, 3)), np.diag([5e-324, 0, 1e-310]),
              np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.0]]),
              np.array([[0.0, 1.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 0.0]])]
    return cases


def check_eigh(values, vectors, matrix, signs=True):
    scale = np.abs(matrix).max()
    ref_values, ref_vectors = np.linalg.eigh(matrix)
    assert np.all(np.diff(values) >= 0)
    np.testing.assert_allclose(values, ref_values, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(vectors.T @ vectors, np.eye(3), atol=1e-13)
    np.testing.assert_allclose((vectors * values) @ vectors.T, matrix, rtol=0,
                               atol=1e-13 * scale)
    if scale > 0 and np.all(np.diff(ref_values) > 1e-6 * scale):   # unique axes
        for j in range(3):
            assert_same_axis(vectors[:, j], ref_vectors[:, j], atol=1e-10, signs=signs)


def test_eigensolver_matches_numpy_eigh(rng):
    solver = symmetric_eig3
    cases = symmetric_cases(rng)
    assert len(cases) > 250
    signs = False    # Eigen's eigenvectors have no sign convention (manipulability sets one)
    for matrix in cases:
        values, vectors = solver(matrix)
        check_eigh(values, vectors, matrix, signs)
        upper = matrix + np.triu(rng.normal(size=(3, 3)) * np.abs(matrix).max(), 1)
        check_eigh(*solver(upper), np.tril(upper) + np.tril(upper, -1).T, signs)  # lower read


# ------------------------------------------------------------- the ellipsoids
@pytest.mark.parametrize("n", [1, 2, 3, 6, 7, 12, 64])
def test_against_eigh_random_and_rank_deficient(rng, n):
    for trial in range(40):
        jv, m_inv, w = random_inputs(rng, n, scale=10.0 ** rng.uniform(-3, 3))
        kind = trial % 4
        if kind == 1:
            jv[2] = 0.0                              # rank 2
        elif kind == 2:
            jv[1:] = jv[0] * rng.normal(size=(2, 1))  # rank 1
        elif kind == 3 and n >= 3:
            jv[2] = jv[0] - 0.5 * jv[1]              # rank 2, no zero row
        for weights in (None, w):
            ref = reference(jv, m_inv, weights)
            lmax = max(np.linalg.eigvalsh(ref["mats"][0])[-1], np.linalg.eigvalsh(ref["mats"][1])[-1])
            res = manipulability(jv, m_inv, np.zeros(3), weights)
            # at a singularity λ0 is rounding (≈1e-16 λmax), so an index is ≈ √1e-16 λmax^1.5
            check_against_reference(res, ref, index_atol=1e-7 * lmax ** 1.5)


@pytest.mark.parametrize("scale", [1e-120, 1e-60, 1e-8, 1e8, 1e60, 1e90])
def test_at_tiny_and_huge_scales(rng, scale):
    for _ in range(10):
        jv, m_inv, w = random_inputs(rng, 7)
        for weights in (None, w):
            ref = reference(jv * scale, m_inv, weights)
            res = manipulability(jv * scale, m_inv, np.zeros(3), weights)
            check_against_reference(res, ref)
            # exact power-of-two-free scaling law: λ(s² A) = s² λ(A), axes unchanged
            unit = manipulability(jv, m_inv, np.zeros(3), weights)
            np.testing.assert_allclose(res.velocity.eigenvalues,
                                       unit.velocity.eigenvalues * scale ** 2, rtol=1e-12)
            np.testing.assert_allclose(res.velocity.axes, unit.velocity.axes, atol=1e-12)


def test_zero_jacobian_and_non_finite_inputs(rng):
    _, m_inv, w = random_inputs(rng, 7)
    res = manipulability(np.zeros((3, 7)), m_inv, np.zeros(3), w)
    assert res.near_singular and res.kinematic_index == 0.0 and res.dynamic_index == 0.0
    np.testing.assert_array_equal(res.velocity.eigenvalues, 0.0)
    np.testing.assert_array_equal(res.velocity.axes, np.eye(3))
    assert np.isfinite(res.inertia.eigenvalues).all()
    jv = rng.normal(size=(3, 7))
    jv[1, 3] = np.nan
    res = manipulability(jv, m_inv, np.zeros(3))
    for ell in (res.velocity, res.acceleration, res.inertia):
        assert np.isnan(ell.eigenvalues).all() and np.isnan(ell.axes).all()
    assert np.isnan(res.kinematic_index) and not res.near_singular


@pytest.mark.parametrize("weighting", ["none", "effort_limits"])
def test_bundled_robots_against_eigh(arm, rng, weighting):
    dyn = arm.dynamics()
    weights = dyn.effort_weights(weighting)
    for _ in range(30):
        q, _, _ = arm.random_state(rng)
        jv, m_inv = dyn.jacobian(q)[:3], dyn.mass_matrix_inverse(q)
        tip = dyn.frame_pose(q)[0]
        res = manipulability(jv, m_inv, tip, weights)
        np.testing.assert_array_equal(res.tip_position, tip)
        check_against_reference(res, reference(jv, m_inv, weights))


@pytest.mark.parametrize("q", [
    [0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0],   # UR5e stretched upright: exactly singular
    [0.3, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 1.0],
])
def test_singular_stretched_arm(ur5e, q):
    dyn = ur5e.dynamics()
    jv, m_inv = dyn.jacobian(q)[:3], dyn.mass_matrix_inverse(q)
    for weights in (None, dyn.effort_weights("effort_limits")):
        res = manipulability(jv, m_inv, np.zeros(3), weights)
        assert res.near_singular and res.kinematic_index < 1e-12
        for ell in (res.velocity, res.acceleration, res.inertia):
            assert np.isfinite(ell.eigenvalues).all() and np.all(ell.eigenvalues >= 0)
            np.testing.assert_allclose(ell.axes.T @ ell.axes, np.eye(3), atol=1e-13)
        ref = reference(jv, m_inv, weights)
        # rank 1: the one direction the tip can still move in keeps its exact value
        assert res.velocity.eigenvalues[2] == pytest.approx(ref["values"][0][2], rel=1e-12)
        assert res.inertia.eigenvalues[2] == pytest.approx(ref["values"][2][2], rel=1e-9)


def test_strided_and_converted_inputs_give_the_same(rng):
    jv, m_inv, w = random_inputs(rng, 7)
    base = manipulability(jv, m_inv, np.zeros(3), w)
    wide = np.zeros((6, 14))
    wide[::2, ::2] = jv
    variants = [
        (wide[::2, ::2], np.asfortranarray(m_inv), w),               # non-contiguous, F order
        (jv.tolist(), m_inv.tolist(), w.tolist()),                    # lists: converted
        (np.asfortranarray(jv), m_inv, np.repeat(w, 2)[::2]),         # strided weights
    ]
    assert not variants[0][0].flags.c_contiguous
    for a, b, c in variants:
        res = manipulability(a, b, [0, 0, 0], c)
        np.testing.assert_allclose(res.velocity.eigenvalues, base.velocity.eigenvalues, rtol=1e-15)
        np.testing.assert_allclose(res.acceleration.axes, base.acceleration.axes, atol=1e-15)
    ints = (np.arange(21).reshape(3, 7) % 5, np.eye(7, dtype=int), np.arange(1, 8))
    res = manipulability(*ints[:2], np.zeros(3), ints[2])
    ref = manipulability(*(x.astype(float) for x in ints[:2]), np.zeros(3), ints[2] * 1.0)
    np.testing.assert_array_equal(res.acceleration.eigenvalues, ref.acceleration.eigenvalues)


def test_results_own_their_arrays(rng):
    jv, m_inv, _ = random_inputs(rng, 7)
    tip = np.array([0.1, 0.2, 0.3])
    first = manipulability(jv, m_inv, tip)
    kept = first.velocity.eigenvalues.copy(), first.inertia.axes.copy()
    second = manipulability(2 * jv, m_inv, tip)
    np.testing.assert_array_equal(first.velocity.eigenvalues, kept[0])
    np.testing.assert_array_equal(first.inertia.axes, kept[1])
    assert not np.shares_memory(first.velocity.eigenvalues, second.velocity.eigenvalues)
    assert first.tip_position is not tip
    np.testing.assert_array_equal(first.hardest_direction, first.acceleration.axes[:, 0])


def test_shape_errors_are_value_errors(rng):
    jv, m_inv, _ = random_inputs(rng, 7)
    with pytest.raises(ValueError):
        manipulability(jv, m_inv[:6, :6], np.zeros(3))
