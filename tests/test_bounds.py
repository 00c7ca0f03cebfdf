"""The optimal-design bounds against brute-force numpy determinants and singular values."""

import itertools
import math

import numpy as np
import pytest

import ftws
from tests.helpers import PUBLISHED_6X8


def _rho_np(jac, k):
    """Every ^F rho of ``jac`` for |F| = k, from numpy determinants."""
    n = jac.shape[1]
    full = np.linalg.det(jac @ jac.T)
    out = []
    for failed in itertools.combinations(range(n), k):
        kept = jac[:, [i for i in range(n) if i not in failed]]
        out.append(math.sqrt(np.linalg.det(kept @ kept.T) / full))
    return np.array(out)


@pytest.mark.parametrize(("m", "n", "k"), [(2, 3, 1), (3, 5, 2), (6, 7, 1), (6, 8, 2), (6, 9, 3)])
def test_bound_is_the_equal_share_of_the_binet_cauchy_sum(m, n, k):
    rng = np.random.default_rng(m * 100 + n * 10 + k)
    bound = ftws.optimal_relative_manipulability(n, m, k)
    for _ in range(5):
        rho = _rho_np(rng.normal(size=(m, n)), k)
        np.testing.assert_allclose(np.sum(rho**2), math.comb(n - m, k), rtol=1e-10)
        assert rho.min() <= bound + 1e-12
    np.testing.assert_allclose(bound**2 * math.comb(n, k), math.comb(n - m, k), rtol=1e-12)


def test_published_6x8_meets_both_bounds():
    rho = _rho_np(PUBLISHED_6X8, 1)
    np.testing.assert_allclose(rho, ftws.optimal_relative_manipulability(8, 6), atol=2e-3)
    sigma = np.linalg.svd(PUBLISHED_6X8, compute_uv=False)
    k1 = min(np.linalg.svd(np.delete(PUBLISHED_6X8, i, axis=1), compute_uv=False).min() for i in range(8))
    np.testing.assert_allclose(k1, ftws.optimal_fault_tolerance(8, 6, sigma.mean()), rtol=2e-3)


def test_simplex_meets_the_fault_tolerance_bound():
    jac = np.sqrt(2 / 3) * np.array([[1, -0.5, -0.5], [0, np.sqrt(3) / 2, -np.sqrt(3) / 2]])
    k1 = min(np.linalg.svd(np.delete(jac, i, axis=1), compute_uv=False).min() for i in range(3))
    np.testing.assert_allclose(k1, ftws.optimal_fault_tolerance(3, 2), rtol=1e-12)


@pytest.mark.parametrize(
    ("args", "error", "names"),
    [
        ((6, 6, 1), ValueError, "n must exceed m"),
        ((8, 6, 3), ValueError, r"failures must be between 1 and n - m = 2 for a 6 x 8 Jacobian, got 3"),
        ((8, 6, True), TypeError, "failures"),
        ((8.0, 6, 1), TypeError, "n must be an integer"),
        ((8, 0, 1), ValueError, "m must be an integer >= 1"),
    ],
)
def test_bad_arguments_name_the_value(args, error, names):
    with pytest.raises(error, match=names):
        ftws.optimal_relative_manipulability(*args)


def test_bad_sigma_is_refused():
    with pytest.raises(ValueError, match="sigma"):
        ftws.optimal_fault_tolerance(3, 2, sigma=-1.0)
