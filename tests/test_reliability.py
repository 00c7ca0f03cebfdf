"""Reliability of k-fault-tolerant arms of n modules (the binomial model of independent modules)."""

import itertools
import math

import numpy as np
import pytest
from helpers import assert_close

import ftws

R_VALUES = np.array([0.0, 0.05, 1 / 7, 0.3, 0.5, 0.9, 0.999, 1.0])


def brute_force(n, k, r):
    """Sum the probabilities of all 2^n working/failed patterns with at most k failures."""
    total = 0.0
    for failed in itertools.product((False, True), repeat=n):
        if sum(failed) <= k:
            total += math.prod((1 - r) if f else r for f in failed)
    return total


@pytest.mark.parametrize("n", [1, 2, 5, 8])
def test_matches_enumeration_of_failure_patterns(n):
    for k in range(n + 1):
        expected = [brute_force(n, k, r) for r in R_VALUES]
        assert_close(ftws.reliability(n, k, R_VALUES), expected, rtol=1e-12, atol=1e-15)


def test_matches_monte_carlo():
    rng = np.random.default_rng(0)
    n, k, r, trials = 8, 2, 0.8, 200_000
    failures = (rng.random((trials, n)) > r).sum(axis=1)
    estimate = np.mean(failures <= k)
    exact = ftws.reliability(n, k, r)
    assert abs(estimate - exact) < 5 * math.sqrt(exact * (1 - exact) / trials)


def test_eight_dof_single_fault_tolerant_beats_six_dof_exactly_above_one_seventh():
    """R^8 + 8 R^7 (1 - R) - R^6 = R^6 (7R - 1)(1 - R): positive exactly for 1/7 < R < 1."""
    r = np.concatenate([np.linspace(1e-3, 1 - 1e-3, 999), [1 / 7 - 1e-6, 1 / 7 + 1e-6]])
    gain = ftws.reliability(8, 1, r) - ftws.reliability(6, 0, r)
    assert_close(gain, r**6 * (7 * r - 1) * (1 - r), rtol=1e-9, atol=1e-18)
    assert np.all((gain > 0) == (r > 1 / 7))
    assert_close(ftws.reliability(8, 1, 1 / 7), ftws.reliability(6, 0, 1 / 7), rtol=1e-12)
    # The crossing from the polynomial's roots: -7 R^8 + 8 R^7 - R^6, roots 0 (x6), 1/7 and 1.
    roots = np.roots([-7, 8, -1, 0, 0, 0, 0, 0, 0])
    inside = np.sort(roots[(np.abs(roots.imag) < 1e-9) & (roots.real > 1e-3) & (roots.real < 1 - 1e-9)].real)
    assert_close(inside, [1 / 7])


def test_shapes_and_edge_values():
    r = np.linspace(0, 1, 6).reshape(2, 3)
    assert ftws.reliability(4, 1, r).shape == (2, 3)
    assert isinstance(ftws.reliability(4, 1, 0.5), float)
    assert_close(ftws.reliability(5, 5, r), np.ones((2, 3)))  # tolerating every failure
    assert ftws.reliability(5, 2, 0.0) == 0.0 and ftws.reliability(5, 2, 1.0) == 1.0
    assert_close(ftws.reliability(6, 0, r), r**6)


@pytest.mark.parametrize(
    "n, k, r, error, match",
    [
        (0, 0, 0.5, ValueError, "n"),
        (3, 4, 0.5, ValueError, "failures must be between 0 and n = 3, got 4"),
        (3, -1, 0.5, ValueError, "failures must be an integer >= 0, got -1"),
        (2.5, 1, 0.5, TypeError, "n"),
        (True, 0, 0.5, TypeError, "n"),
        (3, 1, 1.5, ValueError, "R"),
        (3, 1, [0.5, np.nan], ValueError, "R"),
        (3, 1, "high", TypeError, "R"),
    ],
)
def test_bad_input(n, k, r, error, match):
    with pytest.raises(error, match=match):
        ftws.reliability(n, k, r)
