"""Exact max-K envelopes: local refinement of a grid curve.

A grid gives a lower bound of M_k(d).  For each distance bin
[r_lo, r_hi] refinement solves, from the best grid configurations,

    maximize  K_k(q) = min_F sigma_F(q)   subject to   r_lo <= |p(q)| <= r_hi

(and the grid's joint limits), so the refined ``max_k`` of a bin is the
maximum of M_k over the *bin*, the exact counterpart of what the grid
reports (the best grid point whose distance falls in the bin).  It can
only rise, and it does not depend on the grid once the optimizer finds
the same local maximum.  :func:`max_k_at` solves the same problem with
the distance pinned (r_lo = r_hi), i.e. M_k(d) itself.

K is a min of smooth functions, nonsmooth where two failure sets tie,
which is exactly where its maxima usually sit.  So we do not smooth it:
each iteration is a prox-linear step on the epigraph form

    maximize t - |dq|^2 / (2 Delta)
    subject to sigma_F + g_F . dq >= t  (every F),  linearized |p|^2 in
    [r_lo^2, r_hi^2] (or = d^2), joint limits,

a tiny QP solved by a primal-dual interior point method.  At a maximum
where n_q + 1 pieces are active (a vertex) this converges like Newton's
method; elsewhere like gradient ascent with an adaptive step.  A step is
kept only when it stays in the bin (after a Gauss-Newton correction of
|p|^2) and strictly raises K evaluated by the same kernel as the grid,
so K never decreases.  The gradient g_F = tr(P_F dG_F) / (2 sigma_F),
G_F the reduced Gram matrix and P_F the projector on its smallest
eigenvalue, is the exact gradient where that eigenvalue is simple and a
valid subgradient where it is double, with no NaN from sqrt/hypot at 0.

Everything runs in float64 (x64 switched on locally), vmapped over bins
and starting points; the reported values are re-evaluated in the
curve's dtype by :func:`ftws.maps.curve.evaluate_at`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel import measures
from ftws.kernel.grid import joint_grid, wrap_angle
from ftws.kinematics import forward as kinematics
from ftws.kinematics.robots import Planar
from ftws.maps.curve_grid import evaluate_at, scan_grid

ITERATIONS = 60  # SQP steps per start
QP_ITERATIONS = 20  # interior-point steps per QP
STALL = 6  # rejected steps in a row that end a start
HESSIAN_STEP = 1e-5  # radians, central differences of the gradients
ROUNDS = 60  # at most this many rounds of propagation between neighbouring bins
CHUNK = 128  # starts per compiled call
KEEP = 3  # distinct local maxima kept per bin
DISTINCT_TOL = 1e-3  # radians: local maxima closer than this are one
COMPETITIVE = 0.02  # relative: branches this close to a bin's best restart its neighbours
HOP = 0.4  # radians, the hop of round 2 into neighbouring basins
DISCOVERY_SUB_BINS = 4  # sub-bins per bin of the discovery grid, at least
DISCOVERY_STARTS = 1024  # discovery starts in all, at least
DISCOVERY_POINTS = 1 << 15  # points of the discovery grid


# ---------------------------------------------------------- local model
class JointSpace(NamedTuple):
    """The joints refinement moves (a grid's, without its resolution, so grids share compiled code)."""

    joints: tuple[int, ...]
    fixed: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    periodic: tuple[bool, ...]

    @classmethod
    def of(cls, grid) -> JointSpace:
        return cls(tuple(grid.joints), tuple(grid.fixed), tuple(grid.lower), tuple(grid.upper), tuple(grid.periodic))


def _full_q(grid, x):
    """All n angles from the gridded ones; the others stay at the grid's fixed values."""
    q = jnp.asarray(grid.fixed, x.dtype)
    return q.at[jnp.asarray(grid.joints)].set(x)


def _min_eigenprojector(gram):
    """Projector on the eigenspace of the smallest eigenvalue of symmetric (m, m) matrices (C, m, m).

    For m = 2 in closed form; at a double eigenvalue I / 2, the average of
    the projectors, is an element of the subdifferential of lambda_min.
    """
    m = gram.shape[-1]
    if m == 2:
        a, b, c = gram[:, 0, 0], gram[:, 0, 1], gram[:, 1, 1]
        half_gap = jnp.hypot(0.5 * (a - c), b)
        lam_max = 0.5 * (a + c) + half_gap
        simple = half_gap > 1e-12 * (a + c)
        denom = jnp.where(simple, 2 * half_gap, 1.0)
        eye = jnp.eye(2, dtype=gram.dtype)
        proj = (lam_max[:, None, None] * eye - gram) / denom[:, None, None]
        return jnp.where(simple[:, None, None], proj, 0.5 * eye)
    _, vecs = jnp.linalg.eigh(gram)
    u = vecs[:, :, 0]
    return u[:, :, None] * u[:, None, :]


def sigmas_and_gradients(robot, grid, x, failures: int):
    """sigma_F (C,) by the grid's kernel and d sigma_F / dx (C, n_q) at gridded angles x (n_q,)."""
    n = robot.n_joints

    def jac_of(x):
        return kinematics.jacobian_single(robot, _full_q(grid, x))

    jac = jac_of(x)
    djac = jax.jacfwd(jac_of)(x)  # (m, n, n_q)
    sig = measures.reduced_sigma_min_single(jac, failures)
    keep = jnp.asarray(measures._keep_masks(n, failures, 1), x.dtype)  # (C, n)
    gram = jnp.einsum("ac,fc,bc->fab", jac, keep, jac)
    proj = _min_eigenprojector(gram)
    # d lambda_F = tr(P_F dG_F) = 2 sum P_ab dJ_bc w_c J_ac; d sigma = d lambda / (2 sigma).
    dlam = 2 * jnp.einsum("fab,bcj,fc,ac->fj", proj, djac, keep, jac)
    floor = 1e-12 * (1 + jnp.max(sig))
    grad = dlam / (2 * jnp.maximum(sig, floor))[:, None]
    assert grad.shape == (sig.shape[0], x.shape[0]), grad.shape
    return sig, grad


def _squared_distance(robot, grid, x):
    p = kinematics.position_single(robot, _full_q(grid, x))
    return jnp.sum(p * p)


# -------------------------------------------------------------- the QP
def _cholesky(a):
    """Lower Cholesky factor of a small (k, k) a, unrolled, and its smallest pivot (<= 0: not SPD).

    Unrolled, the factorization is a few dozen elementwise ops that vmap
    into vector ops over the batch; a LAPACK call per tiny matrix costs more.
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


def _solve_spd(a, b):
    """a^-1 b for a small SPD (k, k) a."""
    low, _ = _cholesky(a)
    k = a.shape[0]
    fwd = [None] * k
    for r in range(k):
        fwd[r] = (b[r] - sum(low[r][i] * fwd[i] for i in range(r))) / low[r][r]
    out = [None] * k
    for r in reversed(range(k)):
        out[r] = (fwd[r] - sum(low[i][r] * out[i] for i in range(r + 1, k))) / low[r][r]
    return jnp.stack(out)


def _qp_interior_point(hess, f, ineq, ineq_rhs, eq, eq_rhs, eq_active, iterations: int):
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
        sol = _solve_spd(lhs, jnp.stack([rhs, eq_row], axis=1))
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


# ------------------------------------------------------ one optimization
def _bounds(grid, dtype):
    lower = jnp.asarray(grid.lower, dtype)
    upper = jnp.asarray(grid.upper, dtype)
    bounded = ~jnp.asarray(grid.periodic)
    return lower, upper, bounded


def _maximize_single(robot, x0, lo2, hi2, scale, *, grid, failures: int, iterations: int):
    """Maximize K from gridded angles x0 with lo2 <= |p|^2 <= hi2: (x, K, |p|^2, feasible).

    ``scale`` is a length of the arm's size (its reach): step sizes and
    tolerances are relative to it.  Each step is an SQP step: the QP's
    curvature is the Hessian of the Lagrangian with the previous step's
    multipliers plus a prox term I / Delta, and Delta adapts (x3 after a
    step that raises K, /4 after one that does not or when that sum is not
    positive definite), as in Levenberg-Marquardt.
    """
    dtype = x0.dtype
    n_q = x0.shape[0]
    lower, upper, bounded = _bounds(grid, dtype)
    tol = 64 * jnp.finfo(dtype).eps * scale * scale
    pinned = hi2 - lo2 <= tol
    sq_dist = functools.partial(_squared_distance, robot, grid)

    def into_bin(x, steps):
        """Gauss-Newton on |p|^2 towards [lo2, hi2], then the joint limits."""

        def newton(_, x):
            s, ds = jax.value_and_grad(sq_dist)(x)
            target = jnp.clip(s, lo2, hi2)
            return x + ds * (target - s) / (jnp.dot(ds, ds) + 1e-30 * scale**2)

        x = jax.lax.fori_loop(0, steps, newton, x)
        return jnp.where(bounded, jnp.clip(x, lower, upper), x)

    def sigmas_at(x):
        return measures.reduced_sigma_min_single(kinematics.jacobian_single(robot, _full_q(grid, x)), failures)

    def k_of(x):
        s = sq_dist(x)
        inside = (s >= lo2 - tol) & (s <= hi2 + tol)
        inside &= jnp.all(~bounded | ((x >= lower) & (x <= upper)))
        sig = measures.reduced_sigma_min_single(kinematics.jacobian_single(robot, _full_q(grid, x)), failures)
        return jnp.where(inside, jnp.min(sig), -jnp.inf), s, inside

    eye = jnp.eye(n_q, dtype=dtype)
    zero_col = jnp.zeros((n_q, 1), dtype)
    limit_rows = jnp.concatenate([jnp.concatenate([eye, zero_col], 1), jnp.concatenate([-eye, zero_col], 1)])
    both = jnp.concatenate([bounded, bounded])
    f = jnp.concatenate([jnp.zeros(n_q, dtype), -jnp.ones(1, dtype)])

    def step(state):
        x, k, delta, y_sig, y_dist, it, stall = state
        s, ds = jax.value_and_grad(sq_dist)(x)
        # Curvature of the Lagrangian of  min -t  s.t.  t - sigma_F <= 0, |p|^2 in the bin.
        # Central differences of the exact gradients: forward mode through the
        # sigma kernel would cost several times the compile time, and the
        # curvature only shapes the step (acceptance uses K itself).
        offsets = jnp.concatenate([jnp.zeros((1, n_q), dtype), eye, -eye]) * HESSIAN_STEP
        sig_all, grad_all = jax.vmap(lambda xi: sigmas_and_gradients(robot, grid, xi, failures))(x + offsets)
        sig, grad = sig_all[0], grad_all[0]
        c = sig.shape[0]
        h_sig = jnp.moveaxis((grad_all[1 : n_q + 1] - grad_all[n_q + 1 :]) / (2 * HESSIAN_STEP), 0, -1)
        h_sig = jnp.where(jnp.isfinite(h_sig), 0.5 * (h_sig + jnp.swapaxes(h_sig, 1, 2)), 0.0)
        h_x = -jnp.einsum("f,fij->ij", y_sig, h_sig) + y_dist * jax.hessian(sq_dist)(x)
        # Where the Lagrangian is not convex enough the step is not trusted:
        # Delta shrinks (as on a rejected step) until I / Delta makes it so.
        curvature = h_x + eye / delta
        convex = _cholesky(curvature)[1] > 0
        hess = jnp.zeros((n_q + 1, n_q + 1), dtype).at[:n_q, :n_q].set(jnp.where(convex, curvature, eye / delta))
        # Rows over z = (dx, t):  t - g_F dx <= sigma_F;  the bin;  the joint limits.
        bin_row = jnp.concatenate([ds, jnp.zeros(1, dtype)])
        use_bin = ~pinned
        rows = jnp.concatenate(
            [
                jnp.concatenate([-grad, jnp.ones((c, 1), dtype)], axis=1),
                jnp.where(use_bin, jnp.stack([bin_row, -bin_row]), 0.0),
                jnp.where(both[:, None], limit_rows, 0.0),
            ]
        )
        rhs = jnp.concatenate(
            [
                sig,
                jnp.where(use_bin, jnp.stack([hi2 - s, s - lo2]), 1.0),
                jnp.where(both, jnp.concatenate([upper - x, x - lower]), 1.0),
            ]
        )
        z, y, nu = _qp_interior_point(hess, f, rows, rhs, bin_row, lo2 - s, pinned, QP_ITERATIONS)
        step = z[:n_q]
        # Second-order correction: along a curved ridge where pieces tie the
        # linear model loses the tie at second order and K drops; re-solving
        # with the values at x + step (minus their linear part) bends the step.
        sig_at, s_at = sigmas_at(x + step), sq_dist(x + step)
        rhs_soc = jnp.concatenate(
            [
                sig_at - grad @ step,
                jnp.where(use_bin, jnp.stack([hi2 - s_at + ds @ step, s_at - ds @ step - lo2]), 1.0),
                rhs[c + 2 :],
            ]
        )
        z_soc, _, _ = _qp_interior_point(hess, f, rows, rhs_soc, bin_row, lo2 - s_at + ds @ step, pinned, QP_ITERATIONS)
        trials = jax.vmap(lambda xi: into_bin(xi, 2))(x + jnp.stack([step, z_soc[:n_q]]))
        (k_plain, k_soc), _, _ = jax.vmap(k_of)(trials)
        trial, trial_soc = trials[0], trials[1]
        use_soc = jnp.all(jnp.isfinite(z_soc)) & (k_soc > k_plain)
        trial = jnp.where(use_soc, trial_soc, trial)
        k_trial = jnp.where(use_soc, k_soc, k_plain)
        better = convex & jnp.all(jnp.isfinite(trial)) & (k_trial > k)
        delta = jnp.where(better, jnp.minimum(3 * delta, 1e3 / scale), 0.25 * delta)
        ok = jnp.all(jnp.isfinite(y)) & jnp.isfinite(nu)
        y_sig = jnp.where(ok, y[:c], y_sig)
        y_dist = jnp.where(ok, y[c] - y[c + 1] + nu, y_dist)
        return (
            jnp.where(better, trial, x),
            jnp.where(better, k_trial, k),
            jnp.maximum(delta, 1e-14 / scale),
            y_sig,
            y_dist,
            it + 1,
            jnp.where(better, 0, stall + 1),
        )

    def going(state):
        # STALL rejections in a row shrink Delta by 4^STALL: converged.
        return (state[5] < iterations) & (state[6] < STALL)

    x = into_bin(x0, 8)
    k, _, _ = k_of(x)
    n_sets = math.comb(robot.n_joints, failures)
    state = (
        x,
        k,
        jnp.asarray(0.05, dtype) / scale,
        jnp.zeros(n_sets, dtype),
        jnp.zeros((), dtype),
        jnp.zeros((), jnp.int32),
        jnp.zeros((), jnp.int32),
    )
    x, k, *_ = jax.lax.while_loop(going, step, state)
    _, s, inside = k_of(x)
    return x, k, s, inside


@functools.partial(jax.jit, static_argnames=("grid", "failures", "iterations"))
def _maximize(robot, x0, lo2, hi2, scale, *, grid, failures, iterations):
    measures.TRACES["refine"] += 1
    return jax.vmap(
        lambda x, lo, hi: _maximize_single(robot, x, lo, hi, scale, grid=grid, failures=failures, iterations=iterations)
    )(x0, lo2, hi2)


def maximize_k(robot, failures: int, q0, lower, upper, *, grid, iterations: int = ITERATIONS):
    """Local maxima of K from configurations q0 (P, n) with lower <= |p| <= upper (P,), in float64.

    Returns q (P, n), K (P,) (-inf where no feasible point was found) and
    |p| (P,).  The non-gridded joints keep the grid's fixed values.
    """
    q0 = np.asarray(q0, np.float64)
    lower = np.asarray(lower, np.float64)
    upper = np.asarray(upper, np.float64)
    if q0.ndim != 2 or q0.shape[1] != robot.n_joints or lower.shape != (q0.shape[0],) or upper.shape != lower.shape:
        raise ValueError(
            f"expected q0 (P, {robot.n_joints}) and bounds (P,), got {q0.shape}, {lower.shape}, {upper.shape}"
        )
    joints = list(grid.joints)
    count = q0.shape[0]
    # Fixed-size chunks: one compilation serves every call for this arm, and
    # a slow start holds up only its own chunk.
    padded = -(-count // CHUNK) * CHUNK
    pad = lambda a: np.concatenate([a, np.repeat(a[-1:], padded - count, axis=0)])  # noqa: E731
    x0, lo2, hi2 = pad(q0[:, joints]), pad(lower**2), pad(upper**2)
    out = []
    with measures.precision(np.float64):
        for i in range(0, padded, CHUNK):
            part = slice(i, i + CHUNK)
            out.append(
                _maximize(
                    robot,
                    jnp.asarray(x0[part]),
                    jnp.asarray(lo2[part]),
                    jnp.asarray(hi2[part]),
                    jnp.asarray(float(robot.reach())),
                    grid=JointSpace.of(grid),
                    failures=failures,
                    iterations=int(iterations),
                )
            )
    x, k, s, inside = (np.concatenate([np.asarray(o[j]) for o in out])[:count] for j in range(4))
    q = np.broadcast_to(np.asarray(grid.fixed, np.float64), q0.shape).copy()
    q[:, joints] = x
    return q, np.where(inside, k, -np.inf), np.sqrt(s)


# ------------------------------------------------------------ the curve
def _nearest_filled(valid: np.ndarray) -> np.ndarray:
    """For every bin the index of the nearest bin with a configuration (ties: the lower one)."""
    idx = np.nonzero(valid)[0]
    if idx.size == 0:
        raise ValueError("the curve has no configuration in any bin; nothing to refine")
    pos = np.searchsorted(idx, np.arange(valid.size))
    below = idx[np.clip(pos - 1, 0, idx.size - 1)]
    above = idx[np.clip(pos, 0, idx.size - 1)]
    bins = np.arange(valid.size)
    return np.where(np.abs(bins - below) <= np.abs(above - bins), below, above)


def _discovery_starts(curve, sub_bins: int | None = None, points: int = DISCOVERY_POINTS):
    """Best configurations of a fixed coarse grid in ``sub_bins`` sub-bins of every bin: (B, S, n).

    They seed every run alike, whatever the curve's own grid, so two grids
    start from the same branches (NaN rows where a sub-bin has no point).
    The grid has about ``points`` points, offset by half a step from the
    usual grids so that it does not repeat their points.  ``sub_bins``
    defaults to at least DISCOVERY_SUB_BINS, more on curves of few (wide)
    bins, so that there are about DISCOVERY_STARTS starts in all.
    """
    if sub_bins is None:
        sub_bins = max(DISCOVERY_SUB_BINS, -(-DISCOVERY_STARTS // curve.bins))

    grid = curve.grid
    gridded = len(grid.joints)
    resolution = max(2, int(round(points ** (1.0 / gridded))))
    ranges = [None] * grid.n_joints
    for i, j in enumerate(grid.joints):
        if not grid.periodic[i]:
            ranges[j] = (grid.lower[i], grid.upper[i])
    aux = joint_grid(curve.robot, resolution, ranges)
    shift = tuple(lo + 0.5 * st if per else lo for lo, st, per in zip(aux.lower, aux.step, aux.periodic))
    upper = tuple(hi + 0.5 * st if per else hi for hi, st, per in zip(aux.upper, aux.step, aux.periodic))
    aux = dataclasses.replace(aux, lower=shift, upper=upper, fixed=grid.fixed)
    with measures.precision(np.float64):
        k, q = scan_grid(
            curve.robot,
            aux,
            curve.failures,
            curve.bins * sub_bins,
            float(curve.bin_edges[-1]),
            dtype=np.float64,
            chunk_size=min(1 << 15, aux.size),
            progress=False,
        )
    q = np.where(np.isfinite(k)[:, None], q, np.nan)
    return q.reshape(curve.bins, sub_bins, grid.n_joints)


def _canonical(robot, q):
    """Gridded angles wrapped to [-pi, pi); for a planar arm, of q and its mirror image -q
    (same K, same |p|) the one whose first clearly nonzero angle is positive."""
    q = wrap_angle(q)
    if isinstance(robot, Planar):
        lead = np.take_along_axis(q, np.argmax(np.abs(q) > 1e-6, axis=-1)[..., None], axis=-1)
        q = np.where(lead < 0, -q, q)
    return q


class _Branches:
    """Up to ``keep`` distinct local maxima per bin, best first, and which of them are new."""

    def __init__(self, robot, joints, bins: int, keep: int):
        self.robot, self.joints, self.keep = robot, list(joints), keep
        self.q = np.full((bins, keep, robot.n_joints), np.nan)
        self.k = np.full((bins, keep), -np.inf)
        self.fresh = np.zeros((bins, keep), bool)

    def merge(self, target, q, k, tol: float = DISTINCT_TOL) -> int:
        """Fold results (bin, q, K) in; returns the number of bins whose best K rose."""
        self.fresh[:] = False
        raised = 0
        ok = np.isfinite(k)
        target, q, k = target[ok], q[ok], k[ok]
        order = np.argsort(target, kind="stable")
        target, q, k = target[order], q[order], k[order]
        splits = np.nonzero(np.diff(target))[0] + 1
        for b, qs, ks in zip(np.split(target, splits), np.split(q, splits), np.split(k, splits)):
            if b.size == 0:
                continue
            b = b[0]
            old = np.isfinite(self.k[b])
            pool_q = np.concatenate([self.q[b][old], qs])
            pool_k = np.concatenate([self.k[b][old], ks])
            pool_new = np.r_[np.zeros(old.sum(), bool), np.ones(ks.size, bool)]
            canon = _canonical(self.robot, pool_q[:, self.joints])
            chosen = []
            # Hysteresis: a newcomer must beat a kept maximum by more than
            # rounding, or points of one plateau would displace each other forever.
            margin = 1e-12 * max(np.max(np.abs(pool_k)), 1e-300)
            for i in np.argsort(-(pool_k - margin * pool_new), kind="stable"):
                if all(np.max(np.abs(wrap_angle(canon[i] - canon[j]))) > tol for j in chosen):
                    chosen.append(i)
                    if len(chosen) == self.keep:
                        break
            best_before = self.k[b, 0]
            m = len(chosen)
            self.q[b, :m], self.k[b, :m], self.fresh[b, :m] = pool_q[chosen], pool_k[chosen], pool_new[chosen]
            self.q[b, m:], self.k[b, m:], self.fresh[b, m:] = np.nan, -np.inf, False
            scale = max(abs(self.k[b, 0]), 1e-300)
            raised += bool(self.k[b, 0] > best_before + 1e-14 * scale)
        return raised


def _hops(q: np.ndarray, joints, size: float) -> np.ndarray:
    """q moved by +-size along each gridded joint in turn: (B, 2 n_q, n)."""
    moves = np.zeros((2 * len(joints), q.shape[-1]))
    for i, j in enumerate(joints):
        moves[2 * i, j], moves[2 * i + 1, j] = size, -size
    return q[:, None, :] + moves[None]


def refine_curve(curve, *, iterations: int = ITERATIONS, rounds: int = ROUNDS, keep: int = KEEP, hop: float = HOP):
    """The curve with each bin's max_k raised to the best local maximum of K over the bin found.

    K has many local maxima on a distance shell, often of nearly equal
    value, so each bin is a multi-start local search that keeps ``keep``
    distinct local maxima (branches).  Round 1 starts bin b from the best
    grid configurations of bins b - 1, b, b + 1 (an empty bin borrows its
    nearest filled neighbour's, so empty bins get filled) and from a fixed
    discovery grid (about 2**15 points, the same whatever the curve's
    grid); round 2 also hops from each bin's best by +-``hop`` radians along
    each joint into neighbouring basins; every round restarts the
    neighbours of each bin from its new branches, so a branch spreads
    along the curve as long as it stays among the ``keep`` best and within
    2% of the best, until no branch is new or ``rounds`` is reached.  The
    result keeps the grid value and configuration wherever refinement does
    not strictly raise K as evaluated in the curve's dtype, so it never
    decreases.
    """
    start = time.perf_counter()
    robot, bins, joints = curve.robot, curve.bins, curve.grid.joints
    lo, hi = curve.bin_edges[:-1], curve.bin_edges[1:]
    grid_q = np.array(curve.argmax_q, np.float64)
    filled = _nearest_filled(np.isfinite(curve.max_k))
    branches = _Branches(robot, joints, bins, keep)
    solved = 0
    done = 0
    for done in range(1, rounds + 1):
        if done == 1:
            near = filled[np.clip(np.arange(bins)[:, None] + np.array([-1, 0, 1]), 0, bins - 1)]
            starts = np.concatenate([grid_q[near], _discovery_starts(curve)], axis=1)  # (B, S, n)
            target, which = np.nonzero(np.isfinite(starts[..., 0]))
            starts = starts[target, which]
        else:
            # New branches of bin b restart bins b - 1 and b + 1.  (Skipping
            # neighbours that hold a nearby branch would go wrong near |p| = 0,
            # where every branch closes up on the same few configurations.)
            # Only branches near the bin's best spread: one far below it is not
            # about to matter, and would crawl along the curve a bin per round.
            competitive = branches.k >= branches.k[:, :1] - COMPETITIVE * np.abs(branches.k[:, :1])
            src, slot = np.nonzero(branches.fresh & competitive)
            target = np.concatenate([src - 1, src + 1])
            starts = np.concatenate([branches.q[src, slot]] * 2)
            inside = (target >= 0) & (target < bins)
            target, starts = target[inside], starts[inside]
            if done == 2 and hop > 0:
                has = np.isfinite(branches.k[:, 0])
                hops = _hops(branches.q[:, 0], joints, hop)[has]
                target = np.concatenate([target, np.repeat(np.nonzero(has)[0], hops.shape[1])])
                starts = np.concatenate([starts, hops.reshape(-1, robot.n_joints)])
        if target.size == 0:
            break
        q, k, _ = maximize_k(
            robot, curve.failures, starts, lo[target], hi[target], grid=curve.grid, iterations=iterations
        )
        solved += target.size
        branches.merge(target, q, k)
        if not branches.fresh.any() and done >= 2:
            break
    best_k, best_q = branches.k[:, 0], branches.q[:, 0]
    dtype = np.dtype(curve.dtype)
    found = np.isfinite(best_k)
    sigmas, k_eval, dist = evaluate_at(
        robot, np.where(found[:, None], best_q, np.nan).astype(dtype), curve.failures, dtype
    )
    grid_k = np.where(np.isfinite(curve.max_k), curve.max_k, -np.inf)
    raised = found & (k_eval > grid_k)
    out = dataclasses.replace(
        curve,
        max_k=np.where(raised, k_eval, curve.max_k),
        argmax_q=np.where(raised[:, None], best_q, curve.argmax_q),
        argmax_distance=np.where(raised, dist, curve.argmax_distance),
        sigmas=np.where(raised[:, None], sigmas, curve.sigmas),
        metadata=dict(curve.metadata),
    )
    out.metadata.update(
        refined=True,
        refine_method="multi-start SQP (interior-point QP, second-order correction) on max t s.t. sigma_F >= t, "
        "|p| in the bin",
        refine_iterations=int(iterations),
        refine_rounds=int(done),
        refine_keep=int(keep),
        refine_hop=float(hop),
        refine_discovery_points=DISCOVERY_POINTS,
        refine_discovery_sub_bins=max(DISCOVERY_SUB_BINS, -(-DISCOVERY_STARTS // bins)),
        refine_starts=int(solved),
        refine_raised_bins=int(np.sum(raised & np.isfinite(curve.max_k))),
        refine_filled_bins=int(np.sum(raised & ~np.isfinite(curve.max_k))),
        refine_wall_time_s=time.perf_counter() - start,
    )
    return out


# ------------------------------------------------------- continuation
@functools.partial(jax.jit, static_argnames=("grid", "failures", "iterations"))
def _follow(robot, x0, lo2, hi2, scale, *, grid, failures, iterations):
    measures.TRACES["follow"] += 1

    def step(x, bounds):
        x, k, s, inside = _maximize_single(
            robot, x, bounds[0], bounds[1], scale, grid=grid, failures=failures, iterations=iterations
        )
        return x, (x, k, s, inside)

    _, out = jax.lax.scan(step, x0, (lo2, hi2))
    return out


def follow_branch(
    robot, failures: int, q0, lower, upper, *, grid, iterations: int = ITERATIONS, pad_to: int | None = None
):
    """Follow one local maximum of K through the distance intervals [lower_i, upper_i] in turn.

    Step i starts from step i - 1's optimum (step 0 from q0 (n,)), so the
    configuration moves continuously while it can: the branch of locally
    optimal configurations.  Returns q (L, n), K (L,) (-inf where the
    branch left its interval) and |p| (L,), in float64.  ``pad_to``: run
    that many steps (repeating the last interval), so that paths of other
    lengths share one compilation.
    """
    q0 = np.asarray(q0, np.float64)
    lower = np.asarray(lower, np.float64)
    upper = np.asarray(upper, np.float64)
    if q0.shape != (robot.n_joints,) or lower.ndim != 1 or upper.shape != lower.shape:
        raise ValueError(
            f"expected q0 ({robot.n_joints},) and bounds (L,), got {q0.shape}, {lower.shape}, {upper.shape}"
        )
    joints = list(grid.joints)
    steps = lower.shape[0]
    if pad_to is not None and pad_to > steps:
        lower, upper = (np.concatenate([a, np.repeat(a[-1:], pad_to - steps)]) for a in (lower, upper))
    with measures.precision(np.float64):
        x, k, s, inside = _follow(
            robot,
            jnp.asarray(q0[joints]),
            jnp.asarray(lower**2),
            jnp.asarray(upper**2),
            jnp.asarray(float(robot.reach())),
            grid=JointSpace.of(grid),
            failures=failures,
            iterations=int(iterations),
        )
    x, k, s, inside = (np.asarray(a)[:steps] for a in (x, k, s, inside))
    q = np.broadcast_to(np.asarray(grid.fixed, np.float64), (steps, robot.n_joints)).copy()
    q[:, joints] = x
    return q, np.where(inside, k, -np.inf), np.sqrt(s)


def max_k_at(curve, distances):
    """M_k(d) itself at given distances: the best local maximum of K with |p| = d exactly.

    ``distances`` (D,) in [0, reach], in the robot's length unit.  Starts
    from the curve's configurations of the bin holding each d and its two
    neighbours (refine the curve first for the exact envelope).  Returns
    ``(k, q)``: K (D,) and the configurations (D, n, radians), in float64.

    Example::

        k, q = ftws.max_k_at(curve, [np.sqrt(2 / 3)])  # M_1 at the design distance of a bg2014-3r design
    """
    d = np.atleast_1d(np.asarray(distances, np.float64))
    reach = float(curve.bin_edges[-1])
    if d.ndim != 1 or not np.all(np.isfinite(d)) or np.any(d < 0) or np.any(d > reach):
        raise ValueError(f"distances must be finite and within [0, reach = {reach:g}], got {distances!r}")
    filled = _nearest_filled(np.isfinite(curve.max_k))
    home = np.clip(np.searchsorted(curve.bin_edges, d, side="right") - 1, 0, curve.bins - 1)
    near = filled[np.clip(home[:, None] + np.array([-1, 0, 1]), 0, curve.bins - 1)]  # (D, 3)
    q, k, _ = maximize_k(
        curve.robot, curve.failures, curve.argmax_q[near.ravel()], np.repeat(d, 3), np.repeat(d, 3), grid=curve.grid
    )
    k, q = k.reshape(d.size, 3), q.reshape(d.size, 3, -1)
    pick = np.argmax(k, axis=1)
    return k[np.arange(d.size), pick], q[np.arange(d.size), pick]
