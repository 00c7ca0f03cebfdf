"""The m >= 4 kernel (shared Gram eigensystem, secular roots, determinant refinement) against numpy SVD.

Random, graded, near-singular and exactly rank-deficient 6 x 7 and 6 x 8 Jacobians, k = 1 and 2,
all in one call per (n, k) (each call compiles the kernel once).
"""

import itertools

import numpy as np
import pytest

import ftws
from ftws.kernel import measures
from ftws.kernel.measures import batched, gram


def _svd_sigmas(jac, k):
    n = jac.shape[-1]
    kept = np.asarray([[c for c in range(n) if c not in f] for f in itertools.combinations(range(n), k)])
    return np.linalg.svd(np.moveaxis(jac[..., kept], -2, -3), compute_uv=False)[..., -1]


def _jacobians(n, count=400, seed=0):
    rng = np.random.default_rng(seed)
    random = rng.standard_normal((count, 6, n))
    graded = rng.standard_normal((count, 6, n)) * np.logspace(0, -3, 6)[:, None]  # rows over 3 decades
    near = rng.standard_normal((count, 6, n))
    # Column 0 a combination of columns 1..5 plus a perturbation of 1e-12 .. 1e-1: dropping any
    # other column leaves a nearly singular reduced Jacobian.
    near[:, :, 0] = near[:, :, 1:6] @ rng.standard_normal(5) + 10.0 ** rng.uniform(-12, -1, (count, 1)) * (
        rng.standard_normal((count, 6))
    )
    deficient = rng.standard_normal((count, 6, n))
    deficient[:, :, 0] = deficient[:, :, 1:6] @ rng.standard_normal(5)  # exactly rank-deficient sets
    deficient[:, 5] = deficient[:, 4]  # and a rank-deficient intact J (two equal rows)
    return np.concatenate([random, graded, near, deficient])


@pytest.mark.parametrize("n, k", [(7, 1), (8, 1), (8, 2)])
def test_float64_matches_numpy_svd(n, k):
    """Within 1e-9 relative where sigma_min >= 1e-6 sigma_max (numpy's own error is ~1e-16 sigma_max
    absolute, i.e. up to ~1e-10 relative there); below that, within 1e-12 sigma_max absolute."""
    jac = _jacobians(n)
    got = measures.reduced_sigmas_of(jac, k, dtype=np.float64)
    ref = _svd_sigmas(jac, k)
    sigma_max = np.linalg.svd(jac, compute_uv=False)[:, :1]
    above = ref >= 1e-6 * sigma_max
    assert above.sum() > 1000 and (~above).sum() > 100  # both regimes are exercised
    assert np.max(np.abs(got - ref)[above] / ref[above]) < 1e-9
    assert np.max(np.abs(got - ref) / sigma_max) < 1e-12
    # K_k is the smallest of them.
    np.testing.assert_array_equal(measures.fault_tolerance_of(jac, k, dtype=np.float64), got.min(axis=-1))


def test_float32_error_bound():
    """The documented float32 bound: |error| <= 1e-5 sigma_max (measured worst ~2e-6)."""
    jac = _jacobians(7)
    got = measures.reduced_sigmas_of(jac, 1, dtype=np.float32).astype(np.float64)
    ref = _svd_sigmas(jac.astype(np.float32).astype(np.float64), 1)
    sigma_max = np.linalg.svd(jac, compute_uv=False)[:, :1]
    assert np.max(np.abs(got - ref) / sigma_max) < 1e-5


def test_intact_sigma_min_matches_numpy():
    """k = 0 (the intact Jacobian, used by the singular image) through the same kernel."""
    jac = _jacobians(7, count=100)
    got = np.asarray(batched._jacobian_core(jac, 0, "sigmas"))[:, 0]
    ref = np.linalg.svd(jac, compute_uv=False)
    assert np.max(np.abs(got - ref[:, -1]) / ref[:, 0]) < 1e-12


def test_square_jacobian_has_no_null_space():
    """k = 0 of a square 6 x 6 Jacobian (a 6-strut platform's M^T, the hexapod's map with no failure):
    the determinant QR has no null space to build."""
    jac = _jacobians(6, count=50)
    got = np.asarray(batched._jacobian_core(jac, 0, "sigmas"))[:, 0]
    ref = np.linalg.svd(jac, compute_uv=False)
    assert np.max(np.abs(got - ref[:, -1]) / ref[:, 0]) < 1e-12


def test_full_pose_arm_from_q_matches_numpy_svd_of_its_jacobian():
    """The kernel from joint values (kinematics fused in) agrees with numpy SVD of ftws.jacobian."""
    arm = ftws.DH(
        d=[0.34, 0, 0.4, 0, 0.4, 0, 0.126],
        a=[0.05] * 7,
        alpha=[-np.pi / 2, np.pi / 2] * 3 + [0.0],
        task="full",
        length_scale=0.5,
    )
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (300, 7))
    jac = np.asarray(ftws.jacobian(arm, q))
    np.testing.assert_allclose(
        ftws.reduced_sigmas(arm, q, 1, dtype=np.float64), _svd_sigmas(jac, 1), rtol=1e-9, atol=1e-13
    )


@pytest.mark.parametrize("size", [4, 6, 8])
def test_round_robin_meets_every_pair_once_per_sweep(size):
    """The Jacobi's row permutation: rotating (0, 1), (2, 3), ... and permuting after each round visits
    every pair of original rows exactly once in size - 1 rounds and ends in the original order."""
    shift = gram._round_robin_shift(size)
    order = list(range(size))  # order[i]: the original row now at position i
    met = []
    for _ in range(size - 1):
        met += [frozenset(order[i : i + 2]) for i in range(0, size, 2)]
        order = [order[i] for i in shift]
    assert sorted(met, key=sorted) == sorted(map(frozenset, itertools.combinations(range(size), 2)), key=sorted)
    assert order == list(range(size))


@pytest.mark.parametrize("size", [4, 6, 8])
def test_round_robin_pairs_are_the_rounds_of_the_shift(size):
    """The Jacobi's pairs by name: each round pairs every row once, and a sweep meets every pair of rows once."""
    rounds = gram._round_robin_pairs(size)
    assert len(rounds) == size - 1
    for pairs in rounds:
        assert sorted(i for pair in pairs for i in pair) == list(range(size))
    met = sorted(tuple(sorted(pair)) for pairs in rounds for pair in pairs)
    assert met == list(itertools.combinations(range(size), 2))


def test_computed_once_returns_the_function_value():
    """The stage wrapper changes how XLA compiles, never what it computes (NaN input included)."""
    import jax
    import jax.numpy as jnp

    from ftws.kernel import fusion

    def fn(x, y):
        return {"a": jnp.sin(x) * y, "b": (x + y,)}

    x = jnp.asarray([np.nan, 0.5, 2.0])  # a NaN first: two trips
    y = jnp.asarray([1.0, 2.0, 3.0])
    for args in ((x, y), (x[1:], y[1:])):
        got = jax.jit(lambda *a: fusion.computed_once(fn, *a))(*args)
        want = fn(*args)
        np.testing.assert_array_equal(got["a"], want["a"])
        np.testing.assert_array_equal(got["b"][0], want["b"][0])


def test_no_m6_kernel_uses_lapack():
    assert not any(measures.uses_lapack(m) for m in (2, 3, 4, 5, 6))
