"""The refinement's interior-point QP against solutions known independently.

References: closed forms (an unconstrained minimum inside a box, projections
onto a box or a hyperplane, a two-variable problem solved by hand), numpy's
Cholesky factorization and solver, and random strictly convex problems
built around a chosen KKT point (so their unique solution and multipliers
are known), checked with numpy.
"""

import jax
import numpy as np
import pytest
from helpers import assert_close
from hypothesis import given, settings
from hypothesis import strategies as st

from ftws.maps.refine.qp import cholesky, qp_interior_point, solve_spd
from ftws.maps.refine.sqp import QP_ITERATIONS

solve = jax.jit(qp_interior_point, static_argnums=7)
ROWS = 6  # every random problem has this many inequality rows (zero rows pad), so few shapes compile
RANDOM = settings(max_examples=60, deadline=None, database=None)  # derandomized in CI (conftest)


def qp(hess, f, ineq, ineq_rhs, eq=None, eq_rhs=0.0, iterations=QP_ITERATIONS):
    """Solve in float64 with numpy in and out; ``eq=None``: no equality."""
    n = len(f)
    active = eq is not None
    eq = np.zeros(n) if eq is None else np.asarray(eq, float)
    args = (np.asarray(a, np.float64) for a in (hess, f, ineq, ineq_rhs, eq, eq_rhs))
    return tuple(np.asarray(a) for a in solve(*args, np.asarray(active), iterations))


def box(lower, upper):
    """Rows and right-hand sides of lower <= z <= upper: z <= upper, -z <= -lower."""
    n = len(lower)
    return np.concatenate([np.eye(n), -np.eye(n)]), np.concatenate([upper, -np.asarray(lower)])


def spd(rng, n, lowest=0.1):
    m = rng.normal(size=(n, n))
    return m @ m.T + lowest * np.eye(n)


def assert_kkt(hess, f, ineq, ineq_rhs, z, y, eq=None, eq_rhs=0.0, nu=0.0, tol=1e-9):
    """Stationarity, primal and dual feasibility, complementary slackness, by numpy."""
    scale = 1 + np.abs(f).max() + np.abs(ineq_rhs).max()
    grad = hess @ z + f + ineq.T @ y + (0 if eq is None else np.asarray(eq) * nu)
    slack = ineq_rhs - ineq @ z
    assert np.abs(grad).max() <= tol * scale, grad
    assert slack.min() >= -tol * scale, slack
    assert y.min() >= -tol * scale, y
    assert np.abs(y * slack).max() <= tol * scale, y * slack
    if eq is not None:
        assert abs(np.dot(eq, z) - eq_rhs) <= tol * scale


# ------------------------------------------------------------- factorization
@pytest.mark.parametrize("k", [1, 2, 3, 5])
def test_cholesky_and_solve_match_numpy(k):
    rng = np.random.default_rng(k)
    a = spd(rng, k)
    low, pivot = cholesky(a)
    low = np.array([[float(low[r][c]) if c <= r else 0.0 for c in range(k)] for r in range(k)])
    expected = np.linalg.cholesky(a)
    assert_close(low, expected, rtol=1e-12)
    assert float(pivot) == pytest.approx(np.min(np.diag(expected) ** 2), rel=1e-12)
    b = rng.normal(size=(k, 3))
    assert_close(solve_spd(a, b), np.linalg.solve(a, b), rtol=1e-10)
    assert_close(solve_spd(a, b[:, 0]), np.linalg.solve(a, b[:, 0]), rtol=1e-10)


def test_cholesky_flags_a_matrix_that_is_not_positive_definite():
    # [[1, 2], [2, 1]] has eigenvalues 3 and -1; the second pivot is 1 - 2^2 = -3.
    low, pivot = cholesky(np.array([[1.0, 2.0], [2.0, 1.0]]))
    assert float(pivot) == pytest.approx(-3.0)
    assert all(np.isfinite(float(low[r][c])) for r in range(2) for c in range(r + 1))


# ---------------------------------------------------------------- closed forms
def test_unconstrained_minimum_inside_the_box():
    rng = np.random.default_rng(0)
    hess = spd(rng, 3)
    inside = rng.uniform(-0.5, 0.5, 3)
    rows, rhs = box(-np.ones(3), np.ones(3))
    z, y, _ = qp(hess, -hess @ inside, rows, rhs)
    assert_close(z, inside, rtol=0, atol=1e-10)
    assert np.abs(y).max() < 1e-10


def test_identity_hessian_projects_onto_the_box():
    # min 1/2 |z - c|^2 over [lower, upper]: z = clip(c), and the multiplier of
    # a bound is how far c lies beyond it.
    rng = np.random.default_rng(1)
    lower, upper = np.array([-1.0, 0.0, -2.0, 0.5]), np.array([1.0, 0.5, -1.0, 3.0])
    c = rng.uniform(-3, 3, 4)
    rows, rhs = box(lower, upper)
    z, y, _ = qp(np.eye(4), -c, rows, rhs)
    assert_close(z, np.clip(c, lower, upper), rtol=0, atol=1e-10)
    assert_close(y, np.concatenate([np.maximum(c - upper, 0), np.maximum(lower - c, 0)]), rtol=0, atol=1e-10)


def test_two_variables_with_one_active_constraint_solved_by_hand():
    # min (z1 - 1)^2 + (z2 - 2)^2  s.t.  z1 + z2 <= 1,  z1 - z2 <= 5.
    # The first is active: z = (1, 2) - 1 * (1, 1) = (0, 1); stationarity
    # 2 (z - (1, 2)) + y (1, 1) = 0 gives y = 2.  The second has slack 6.
    rows, rhs = np.array([[1.0, 1.0], [1.0, -1.0]]), np.array([1.0, 5.0])
    z, y, _ = qp(2 * np.eye(2), [-2.0, -4.0], rows, rhs)
    assert_close(z, [0.0, 1.0], rtol=0, atol=1e-10)
    assert_close(y, [2.0, 0.0], rtol=0, atol=1e-10)


def test_equality_projects_onto_the_hyperplane():
    # min 1/2 |z - c|^2  s.t.  a . z = d:  z = c + (d - a . c) a / |a|^2, nu = -(d - a . c) / |a|^2.
    c, a, d = np.array([0.3, -0.2, 0.5]), np.array([1.0, 2.0, -1.0]), 0.7
    rows, rhs = box(-10 * np.ones(3), 10 * np.ones(3))  # far away: inactive
    z, y, nu = qp(np.eye(3), -c, rows, rhs, eq=a, eq_rhs=d)
    gap = (d - a @ c) / (a @ a)
    assert_close(z, c + gap * a, rtol=0, atol=1e-10)
    assert float(nu) == pytest.approx(-gap, abs=1e-10)
    assert np.abs(y).max() < 1e-10


def test_equality_with_an_active_bound():
    # min 1/2 |z - (2, 0)|^2  s.t.  z1 + z2 = 1,  z1 <= 0.  The projection onto
    # the line, (1.5, -0.5), breaks the bound, so z = (0, 1); stationarity
    # z - c + y e1 + nu (1, 1) = 0 gives nu = -1, y = 3.
    z, y, nu = qp(np.eye(2), [-2.0, 0.0], np.array([[1.0, 0.0]]), [0.0], eq=[1.0, 1.0], eq_rhs=1.0)
    assert_close(z, [0.0, 1.0], rtol=0, atol=1e-10)
    assert_close(y, [3.0], rtol=0, atol=1e-9)
    assert float(nu) == pytest.approx(-1.0, abs=1e-9)


def test_zero_rows_and_a_switched_off_equality_are_ignored():
    # The box projection again, padded with rows of zeros (right-hand side 1)
    # and given an equality row that is not active.
    c = np.array([2.0, -0.3])
    rows, rhs = box(-np.ones(2), np.ones(2))
    rows, rhs = np.concatenate([rows, np.zeros((3, 2))]), np.concatenate([rhs, np.ones(3)])
    hess, f = np.eye(2), -c
    args = (hess, f, rows, rhs, np.array([1.0, 1.0]), 5.0)
    z, y, nu = (np.asarray(a) for a in solve(*args, np.asarray(False), QP_ITERATIONS))
    assert_close(z, np.clip(c, -1, 1), rtol=0, atol=1e-10)
    assert np.abs(y[4:]).max() < 1e-10 and float(nu) == 0.0


def test_vmapped_over_a_batch_each_problem_gets_its_own_projection():
    rng = np.random.default_rng(2)
    c = rng.uniform(-3, 3, (50, 3))
    rows, rhs = box(-np.ones(3), np.ones(3))
    batch = jax.jit(
        jax.vmap(qp_interior_point, in_axes=(None, 0, None, None, None, None, None, None)), static_argnums=7
    )
    z, _, _ = batch(np.eye(3), -c, rows, rhs, np.zeros(3), 0.0, False, QP_ITERATIONS)
    assert_close(z, np.clip(c, -1, 1), rtol=0, atol=1e-10)


# --------------------------------------------------------- random problems
@st.composite
def convex_problems(draw):
    """A strictly convex QP built around a chosen KKT point (z*, y*, nu*), strictly complementary.

    Multipliers are of order one, as in the refinement, where those of the
    rows sigma_F + g_F . dx >= t sum to one.
    """
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(1, 4))
    rows = draw(st.integers(1, ROWS))
    with_eq = draw(st.booleans()) and n > 1
    n_active = draw(st.integers(0, min(rows, n - with_eq)))
    hess = spd(rng, n, lowest=rng.uniform(0.1, 2))
    z_star = rng.normal(size=n)
    ineq = np.zeros((ROWS, n))
    ineq[:rows] = rng.normal(size=(rows, n))
    y_star = np.zeros(ROWS)
    y_star[:n_active] = rng.uniform(0.1, 1.0, n_active)
    slack = np.ones(ROWS)  # zero rows: 0 . z <= 1
    slack[:rows] = np.where(np.arange(rows) < n_active, 0.0, rng.uniform(0.1, 2.0, rows))
    rhs = ineq @ z_star + slack
    eq, eq_rhs, nu_star = None, 0.0, 0.0
    f = -(hess @ z_star + ineq.T @ y_star)
    if with_eq:
        eq, nu_star = rng.normal(size=n), rng.uniform(-1, 1)
        eq_rhs = float(eq @ z_star)
        f = f - nu_star * eq
    return hess, f, ineq, rhs, eq, eq_rhs, z_star, y_star, nu_star


@RANDOM
@given(convex_problems())
def test_random_strictly_convex_problems_reach_their_kkt_point(problem):
    hess, f, ineq, rhs, eq, eq_rhs, z_star, y_star, nu_star = problem
    z, y, nu = qp(hess, f, ineq, rhs, eq=eq, eq_rhs=eq_rhs)
    assert_kkt(hess, f, ineq, rhs, z, y, eq=eq, eq_rhs=eq_rhs, nu=nu)
    assert_close(z, z_star, rtol=0, atol=1e-8)
    assert_close(y, y_star, rtol=0, atol=1e-8)
    if eq is not None:
        assert float(nu) == pytest.approx(nu_star, abs=1e-8)


@st.composite
def epigraph_steps(draw):
    """One refinement step's QP over z = (dx, t): max t - 1/2 dx^T H dx s.t. t <= sigma_F + g_F . dx, |dx_i| <= L_i."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n_q = draw(st.integers(1, 3))
    pieces = draw(st.integers(1, 4))
    hess = np.zeros((n_q + 1, n_q + 1))
    hess[:n_q, :n_q] = spd(rng, n_q, lowest=rng.uniform(0.1, 10))
    grad = rng.normal(size=(pieces, n_q))
    sigma = rng.uniform(0, 1, pieces)
    limit = rng.uniform(0.05, 3, n_q)
    ineq = np.concatenate(
        [
            np.concatenate([-grad, np.ones((pieces, 1))], axis=1),
            np.concatenate([np.eye(n_q), np.zeros((n_q, 1))], axis=1),
            np.concatenate([-np.eye(n_q), np.zeros((n_q, 1))], axis=1),
        ]
    )
    rhs = np.concatenate([sigma, limit, limit])
    f = np.concatenate([np.zeros(n_q), [-1.0]])
    return hess, f, ineq, rhs, sigma, grad


@RANDOM
@given(epigraph_steps())
def test_epigraph_steps_meet_the_kkt_conditions(problem):
    hess, f, ineq, rhs, sigma, grad = problem
    z, y, _ = qp(hess, f, ineq, rhs)
    assert_kkt(hess, f, ineq, rhs, z, y)
    # Consequences: t is the linearized K at the step (the epigraph is tight),
    # and stationarity in t makes the multipliers of the pieces sum to one.
    dx, t = z[:-1], z[-1]
    assert t == pytest.approx(np.min(sigma + grad @ dx), abs=1e-9)
    assert np.sum(y[: sigma.size]) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.xfail(reason="known: multipliers much larger than 1 stall the interior point", strict=False)
def test_scaling_the_objective_does_not_move_the_minimizer():
    # min 1000 ((z1 - 1)^2 + (z2 - 2)^2)  s.t.  z1 + z2 <= 1: z = (0, 1) as for
    # the unscaled problem, y = 2000.  From w = y = 1 the slack shrinks about
    # 100-fold per step while y at most doubles, so w reaches 0 (and the
    # iterate freezes) with y still far below 2000 and z short of (0, 1).
    z, y, _ = qp(2000 * np.eye(2), [-2000.0, -4000.0], np.array([[1.0, 1.0]]), [1.0])
    assert_close(z, [0.0, 1.0], rtol=0, atol=1e-8)
    assert_close(y, [2000.0], rtol=1e-8)
