"""A small dense convex QP solver that vmaps: a primal-dual interior point method.

Each step of the refinement (see :mod:`ftws.maps.refine.sqp`) solves

    minimize    1/2 z^T H z + f^T z
    subject to  A z <= b          (r inequality rows)
                a^T z = c         (at most one equality row, switched on or off)

with a handful of unknowns (the moving joints plus the epigraph variable t)
and a few dozen rows, for thousands of starting points at once.  Active-set
methods take a data-dependent number of pivots, which does not vmap; an
interior point method takes a fixed number of Newton steps on the perturbed
KKT conditions

    H z + f + A^T y + a nu = 0,   A z + w - b = 0,   a^T z = c,
    w_i y_i = sigma mu,   w, y > 0,

(slacks w, multipliers y and nu, mu = w^T y / r the duality measure,
sigma = 0.1 the centring), so every point of the batch runs the same
instructions.  Eliminating w and y leaves the SPD system
(H + A^T diag(y / w) A) dz = ..., bordered by the equality row, solved by
the Schur complement.  The matrices are so small that the Cholesky
factorization is unrolled into elementwise operations: under vmap they become
vector operations over the batch, cheaper than one LAPACK call per matrix.

Everything here is a pure function of arrays.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def cholesky(a):
    """Lower Cholesky factor of a small (k, k) a, unrolled, and its smallest pivot (<= 0: not SPD).

    The factor is returned as nested lists of scalars, ``low[r][c]`` for
    c <= r (None above the diagonal), ready for the unrolled substitutions of
    :func:`solve_spd`.  A non-positive pivot is clamped to the smallest
    positive float so that the factor stays finite; the returned pivot says
    whether that happened.
    """
    k = a.shape[0]
    low = [[None] * k for _ in range(k)]
    pivots = []
    for j in range(k):
        diag = a[j, j] - sum(low[j][i] * low[j][i] for i in range(j))
        pivots.append(diag)
        low[j][j] = jnp.sqrt(jnp.maximum(diag, jnp.finfo(a.dtype).tiny))
        for r in range(j + 1, k):
            low[r][j] = (a[r, j] - sum(low[r][i] * low[j][i] for i in range(j))) / low[j][j]
    return low, jnp.min(jnp.stack(pivots))


def solve_spd(a, b):
    """a^-1 b for a small SPD (k, k) a and b (k,) or (k, m), by forward and back substitution."""
    low, _ = cholesky(a)
    k = a.shape[0]
    fwd = [None] * k
    for r in range(k):
        fwd[r] = (b[r] - sum(low[r][i] * fwd[i] for i in range(r))) / low[r][r]
    out = [None] * k
    for r in reversed(range(k)):
        out[r] = (fwd[r] - sum(low[i][r] * out[i] for i in range(r + 1, k))) / low[r][r]
    return jnp.stack(out)


def qp_interior_point(hess, f, ineq, ineq_rhs, eq, eq_rhs, eq_active, iterations: int):
    """min 1/2 z^T hess z + f^T z  s.t.  ineq z <= ineq_rhs,  eq z = eq_rhs (when active).

    Infeasible-start primal-dual path following; every shape is fixed so it
    vmaps.  A row of zeros with right-hand side 1 is an inactive constraint.
    ``hess`` must be positive definite on the null space of the active rows.
    Returns z and the multipliers (inequalities, equality).
    """
    nz = f.shape[0]
    r = ineq.shape[0]
    z = jnp.zeros(nz, f.dtype)
    w = jnp.ones(r, f.dtype)  # slacks
    y = jnp.ones(r, f.dtype)  # inequality multipliers
    nu = jnp.zeros((), f.dtype)
    eq_row = jnp.where(eq_active, eq, 0.0)
    mu_floor = 1e-15 * jnp.max(jnp.abs(ineq_rhs))

    def step(_, state):
        z, w, y, nu = state
        r_d = hess @ z + f + ineq.T @ y + eq_row * nu
        r_p = ineq @ z + w - ineq_rhs
        r_e = jnp.where(eq_active, eq_row @ z - eq_rhs, 0.0)
        mu = jnp.dot(w, y) / r
        r_c = 0.1 * mu - w * y
        lhs = hess + ineq.T @ ((y / w)[:, None] * ineq) + 1e-14 * jnp.eye(nz, dtype=f.dtype)
        rhs = -r_d - ineq.T @ ((r_c + y * r_p) / w)
        # [lhs a; a^T 0] [dz; dnu] = [rhs; -r_e] by the Schur complement of the SPD block.
        sol = solve_spd(lhs, jnp.stack([rhs, eq_row], axis=1))
        dnu = jnp.where(eq_active, (eq_row @ sol[:, 0] + r_e) / jnp.where(eq_active, eq_row @ sol[:, 1], 1.0), 0.0)
        dz = sol[:, 0] - dnu * sol[:, 1]
        dw = -r_p - ineq @ dz
        dy = (r_c - y * dw) / w
        # Fraction to the boundary keeps w, y > 0.
        ratio = jnp.minimum(jnp.min(jnp.where(dw < 0, -w / dw, jnp.inf)), jnp.min(jnp.where(dy < 0, -y / dy, jnp.inf)))
        alpha = jnp.minimum(1.0, 0.99 * ratio)
        # Once converged the scaled system degenerates (w -> 0 on active rows):
        # freeze the iterate rather than let 0/0 in.
        moving = (mu > mu_floor) & jnp.isfinite(alpha) & jnp.all(jnp.isfinite(dz)) & jnp.isfinite(dnu)
        new = (z + alpha * dz, w + alpha * dw, y + alpha * dy, nu + alpha * dnu)
        return jax.tree_util.tree_map(lambda a, b: jnp.where(moving, a, b), new, state)

    z, _, y, nu = jax.lax.fori_loop(0, iterations, step, (z, w, y, nu))
    return z, y, nu
