"""One local maximization of K from a start: SQP on the epigraph of min_F sigma_F.

The problem, for a distance interval [r_lo, r_hi] (r_lo = r_hi pins the
distance) and the grid's joint limits, is

    maximize K(q) = min_F sigma_F(q)   subject to   r_lo^2 <= |p(q)|^2 <= r_hi^2.

K is a minimum of smooth functions, nonsmooth where two failure sets tie,
which is exactly where its maxima usually sit: smoothing it would move them.
Its epigraph form is smooth,

    maximize t   subject to   sigma_F(q) >= t  (every F),  |p(q)|^2 in the interval,

and each iteration solves the prox-linear model of it from the current q,

    maximize t - |dq|^2 / (2 Delta)  (plus the curvature of the Lagrangian)
    subject to sigma_F + g_F . dq >= t,  linearized |p|^2 in [r_lo^2, r_hi^2]
               (or = r^2 when pinned),  joint limits,

a tiny QP (:mod:`ftws.maps.refine.qp`).  At a maximum where n_q + 1 pieces
are active (a vertex of the epigraph) this converges like Newton's method;
elsewhere like gradient ascent with an adaptive step Delta (x3 after a step
that raises K, /4 after one that does not), as in Levenberg-Marquardt.  A
second-order correction re-solves the QP with the constraint values at the
trial point, which bends the step along curved ridges where pieces tie.  A
step is kept only when, after a Gauss-Newton correction of |p|^2 back into
the interval, it strictly raises K evaluated by the same kernel as the grid,
so K never decreases and the result is a point the grid kernel agrees on.

The constraint on the tip is a parameter of the SQP (:class:`Constraint`,
:func:`maximize_subject_to`): the curves' distance interval here
(:class:`DistanceInterval`), the cells of a map in
:mod:`ftws.maps.refine.cells`.

Runs in float64 over fixed-size queues of starts (:func:`queued`), so that
one compilation serves every call for an arm: a fixed number of lanes run
at once, each taking the next start of the queue when its own stops.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel import measures
from ftws.maps.refine.model import JointSpace, sigmas, sigmas_and_gradients, squared_distance
from ftws.maps.refine.qp import cholesky, qp_interior_point

ITERATIONS = 60  # SQP steps per start
QP_ITERATIONS = 20  # interior-point steps per QP
STALL = 6  # rejected steps in a row that end a start
HESSIAN_STEP = 1e-5  # radians, central differences of the gradients
LANES = 128  # starts the SQP runs at once, each lane taking the next start of the queue when its own stops
QUEUE = 4096  # starts per compiled call (a fixed shape: one compilation serves every call for an arm)


class SQPState(NamedTuple):
    """The SQP's loop state for one start (a pytree, so ``lax.while_loop`` carries it)."""

    x: jax.Array  # (n_q,) the gridded angles, radians
    k: jax.Array  # () K at x (-inf while infeasible)
    delta: jax.Array  # () the prox step Delta, per length^2
    y_sig: jax.Array  # (C,) the multipliers of the rows sigma_F >= t
    y_con: jax.Array  # (m,) the multipliers of the constraint on the tip
    iteration: jax.Array  # () int32, steps taken
    stall: jax.Array  # () int32, rejected steps in a row
    c: jax.Array  # (m,) the constraint's values at x (carried: the end point needs no evaluation of its own)
    inside: jax.Array  # () bool, x is feasible


def _bounds(grid, dtype):
    lower = jnp.asarray(grid.lower, dtype)
    upper = jnp.asarray(grid.upper, dtype)
    bounded = ~jnp.asarray(grid.periodic)
    return lower, upper, bounded


class Constraint(Protocol):
    """Where the SQP keeps the tip: lo <= c(x) <= hi for m smooth functions c of the moving joints.

    The SQP (:func:`maximize_subject_to`) linearizes c in its QP rows, adds
    the multipliers' curvature sum_i y_i Hess c_i to the Lagrangian, pulls
    trial points back by the constraint's own Gauss-Newton step and accepts
    only points the constraint contains.  ``lo`` and ``hi`` (m,) are what
    the rows aim at, which may lie a little inside the feasible set; with
    ``pinned`` (m = 1 only) c_0 = lo_0 is the QP's equality row instead.
    """

    @property
    def lo(self) -> jax.Array: ...

    @property
    def hi(self) -> jax.Array: ...

    @property
    def pinned(self) -> jax.Array | bool: ...

    def values(self, x: jax.Array) -> jax.Array:
        """c(x) (m,)."""
        ...

    def linearize(self, x: jax.Array) -> tuple[jax.Array, jax.Array]:
        """c(x) (m,) and its Jacobian (m, n_q)."""
        ...

    def curvature(self, x: jax.Array, y: jax.Array) -> jax.Array:
        """sum_i y_i Hess c_i(x) (n_q, n_q) for multipliers y (m,)."""
        ...

    def pull(self, x: jax.Array, steps: int) -> jax.Array:
        """x moved towards the feasible set by ``steps`` Gauss-Newton steps (joint limits aside)."""
        ...

    def contains(self, c: jax.Array) -> jax.Array:
        """Whether a point with constraint values c (m,) is feasible (joint limits aside)."""
        ...


class DistanceInterval:
    """lo2 <= |p(q) - c|^2 <= hi2, the curves' distance bin; pinned to |p - c|^2 = lo2 when empty to rounding.

    ``scale`` is a length of the arm's size: the tolerance of the interval,
    64 ulp of scale^2, is relative to it.  ``center`` c: the point distances
    are measured from, (2,) or (3,) like p, or 0.0 (the base origin, the
    default); data, not static, so one compilation serves every centre.
    """

    def __init__(self, robot, grid, lo2, hi2, scale, center=0.0):
        self.squared_distance = functools.partial(squared_distance, robot, grid, center)
        self.lo, self.hi, self.scale = lo2[None], hi2[None], scale
        self.tol = 64 * jnp.finfo(jnp.result_type(lo2)).eps * scale * scale
        self.pinned = hi2 - lo2 <= self.tol

    def values(self, x):
        return self.squared_distance(x)[None]

    def linearize(self, x):
        s, ds = jax.value_and_grad(self.squared_distance)(x)
        return s[None], ds[None]

    def curvature(self, x, y):
        return y[0] * jax.hessian(self.squared_distance)(x)

    def pull(self, x, steps):
        lo2, hi2 = self.lo[0], self.hi[0]

        def newton(_, x):
            s, ds = jax.value_and_grad(self.squared_distance)(x)
            target = jnp.clip(s, lo2, hi2)
            return x + ds * (target - s) / (jnp.dot(ds, ds) + 1e-30 * self.scale**2)

        return jax.lax.fori_loop(0, steps, newton, x)

    def contains(self, c):
        return (c[0] >= self.lo[0] - self.tol) & (c[0] <= self.hi[0] + self.tol)


def sqp_parts(robot, constraint: Constraint, scale, *, grid, failures: int, iterations: int):
    """The SQP of :func:`maximize_subject_to` in pieces: ``start(x0) -> state``, ``step(state) -> state``
    and ``going(state) -> bool``, so that a loop may run it per start (a while loop) or over a queue of
    starts (:func:`queued`)."""
    lower, upper, bounded = _bounds(grid, scale.dtype)
    dtype = lower.dtype
    n_q = lower.shape[0]
    m = constraint.lo.shape[0]

    def into(x, steps):
        """The constraint's Gauss-Newton pull, then the joint limits."""
        x = constraint.pull(x, steps)
        return jnp.where(bounded, jnp.clip(x, lower, upper), x)

    def k_of(x):
        c = constraint.values(x)
        inside = constraint.contains(c)
        inside &= jnp.all(~bounded | ((x >= lower) & (x <= upper)))
        sig = sigmas(robot, grid, x, failures)
        return jnp.where(inside, jnp.min(sig), -jnp.inf), c, inside

    eye = jnp.eye(n_q, dtype=dtype)
    zero_col = jnp.zeros((n_q, 1), dtype)
    limit_rows = jnp.concatenate([jnp.concatenate([eye, zero_col], 1), jnp.concatenate([-eye, zero_col], 1)])
    both = jnp.concatenate([bounded, bounded])
    f = jnp.concatenate([jnp.zeros(n_q, dtype), -jnp.ones(1, dtype)])
    pinned = constraint.pinned
    lo, hi = constraint.lo, constraint.hi

    def step(state: SQPState) -> SQPState:
        x, k, delta, y_sig, y_con = state.x, state.k, state.delta, state.y_sig, state.y_con
        c, dc = constraint.linearize(x)
        # Curvature of the Lagrangian of  min -t  s.t.  t - sigma_F <= 0, lo <= c <= hi.
        # Central differences of the exact gradients: forward mode through the
        # sigma kernel would cost several times the compile time, and the
        # curvature only shapes the step (acceptance uses K itself).
        offsets = jnp.concatenate([jnp.zeros((1, n_q), dtype), eye, -eye]) * HESSIAN_STEP
        sig_all, grad_all = jax.vmap(lambda xi: sigmas_and_gradients(robot, grid, xi, failures))(x + offsets)
        sig, grad = sig_all[0], grad_all[0]
        n_sets = sig.shape[0]
        h_sig = jnp.moveaxis((grad_all[1 : n_q + 1] - grad_all[n_q + 1 :]) / (2 * HESSIAN_STEP), 0, -1)
        h_sig = jnp.where(jnp.isfinite(h_sig), 0.5 * (h_sig + jnp.swapaxes(h_sig, 1, 2)), 0.0)
        h_x = -jnp.einsum("f,fij->ij", y_sig, h_sig) + constraint.curvature(x, y_con)
        # Where the Lagrangian is not convex enough the step is not trusted:
        # Delta shrinks (as on a rejected step) until I / Delta makes it so.
        curvature = h_x + eye / delta
        convex = cholesky(curvature)[1] > 0
        hess = jnp.zeros((n_q + 1, n_q + 1), dtype).at[:n_q, :n_q].set(jnp.where(convex, curvature, eye / delta))
        # Rows over z = (dx, t):  t - g_F dx <= sigma_F;  c + dc dx <= hi;  -(c + dc dx) <= -lo;  the joint
        # limits.  Pinned, the two rows of c give way to the equality c + dc dx = lo.
        c_rows = jnp.concatenate([dc, jnp.zeros((m, 1), dtype)], axis=1)
        rows = jnp.concatenate(
            [
                jnp.concatenate([-grad, jnp.ones((n_sets, 1), dtype)], axis=1),
                jnp.where(pinned, 0.0, jnp.concatenate([c_rows, -c_rows])),
                jnp.where(both[:, None], limit_rows, 0.0),
            ]
        )
        limits_rhs = jnp.where(both, jnp.concatenate([upper - x, x - lower]), 1.0)

        # The plain step, then the second-order correction: along a curved ridge where pieces tie the
        # linear model loses the tie at second order and K drops; re-solving with the values at x + dx
        # (minus their linear part) bends the step.  One loop of two solves, so that the program holds
        # the QP and the sigma kernel of the correction once: the first pass reads the values at x
        # itself (dx = 0), which makes its right-hand side the plain one.
        def solve(i, carry):
            dx, _, y_plain, nu_plain = carry
            plain = i == 0
            sig_at = jnp.where(plain, sig, sigmas(robot, grid, x + dx, failures))
            c_at = jnp.where(plain, c, constraint.values(x + dx))
            lin = jnp.where(plain, 0.0, dc @ dx)
            rhs = jnp.concatenate(
                [
                    jnp.where(plain, sig, sig_at - grad @ dx),
                    jnp.where(pinned, 1.0, jnp.concatenate([hi - c_at + lin, c_at - lin - lo])),
                    limits_rhs,
                ]
            )
            eq = lo[0] - c_at[0] + lin[0]
            z, y, nu = qp_interior_point(hess, f, rows, rhs, c_rows[0], eq, pinned, QP_ITERATIONS)
            # The plain step's dx and multipliers are kept; the correction's z is the second solve's.
            return jnp.where(plain, z[:n_q], dx), z[:n_q], jnp.where(plain, y, y_plain), jnp.where(plain, nu, nu_plain)

        zeros = jnp.zeros(n_q, dtype)
        carry = (zeros, zeros, jnp.zeros(rows.shape[0], dtype), jnp.zeros((), dtype))
        dx, z_soc, y, nu = jax.lax.fori_loop(0, 2, solve, carry)
        trials = jax.vmap(lambda xi: into(xi, 2))(x + jnp.stack([dx, z_soc]))
        (k_plain, k_soc), (c_plain, c_soc), (in_plain, in_soc) = jax.vmap(k_of)(trials)
        use_soc = jnp.all(jnp.isfinite(z_soc)) & (k_soc > k_plain)
        trial = jnp.where(use_soc, trials[1], trials[0])
        k_trial = jnp.where(use_soc, k_soc, k_plain)
        better = convex & jnp.all(jnp.isfinite(trial)) & (k_trial > k)
        delta = jnp.where(better, jnp.minimum(3 * delta, 1e3 / scale), 0.25 * delta)
        ok = jnp.all(jnp.isfinite(y)) & jnp.isfinite(nu)
        y_sig = jnp.where(ok, y[:n_sets], y_sig)
        # The multiplier of c_i: its upper row's minus its lower row's, or the equality's when pinned.
        y_con = jnp.where(ok, y[n_sets : n_sets + m] - y[n_sets + m : n_sets + 2 * m] + nu, y_con)
        return SQPState(
            x=jnp.where(better, trial, x),
            k=jnp.where(better, k_trial, k),
            delta=jnp.maximum(delta, 1e-14 / scale),
            y_sig=y_sig,
            y_con=y_con,
            iteration=state.iteration + 1,
            stall=jnp.where(better, 0, state.stall + 1),
            c=jnp.where(better, jnp.where(use_soc, c_soc, c_plain), state.c),
            inside=jnp.where(better, jnp.where(use_soc, in_soc, in_plain), state.inside),
        )

    def going(state: SQPState):
        # STALL rejections in a row shrink Delta by 4^STALL: converged.
        return (state.iteration < iterations) & (state.stall < STALL)

    def start(x0):
        x = into(jnp.asarray(x0, dtype), 8)
        k, c, inside = k_of(x)
        return SQPState(
            x=x,
            k=k,
            delta=jnp.asarray(0.05, dtype) / scale,
            y_sig=jnp.zeros(math.comb(robot.n_joints, failures), dtype),
            y_con=jnp.zeros(m, dtype),
            iteration=jnp.zeros((), jnp.int32),
            stall=jnp.zeros((), jnp.int32),
            c=c,
            inside=inside,
        )

    return start, step, going


def maximize_subject_to(robot, x0, constraint: Constraint, scale, *, grid, failures: int, iterations: int):
    """Maximize K from gridded angles x0 subject to ``constraint``: (x, K, c, feasible).

    ``scale`` is a length of the arm's size (its reach): step sizes and
    tolerances are relative to it.  Each step is an SQP step: the QP's
    curvature is the Hessian of the Lagrangian with the previous step's
    multipliers plus a prox term I / Delta, and Delta adapts (x3 after a
    step that raises K, /4 after one that does not or when that sum is not
    positive definite), as in Levenberg-Marquardt.  K never decreases; c
    (m,) are the constraint's values at the returned x.
    """
    start, step, going = sqp_parts(robot, constraint, scale, grid=grid, failures=failures, iterations=iterations)
    final = jax.lax.while_loop(going, step, start(x0))
    return final.x, final.k, final.c, final.inside


def queued(parts, x0, lo, hi, count, lanes: int):
    """The SQP over a queue of starts x0 (Q, n_q) with bounds lo, hi (Q, ...), ``lanes`` at a time:
    (x, K, c, feasible) per start, as :func:`maximize_subject_to` gives them one by one.

    ``parts(lo, hi)`` gives (start, step, going) of :func:`sqp_parts` for one start's bounds.  Only the
    first ``count`` starts run.  Each lane runs one start until it stops, then takes the next start of
    the queue, so a start that converges early frees its lane at once and padding costs nothing: a
    vmapped while loop over a fixed chunk would step every start as long as its slowest one.
    """
    size = x0.shape[0]

    def start_at(i):
        return parts(lo[i], hi[i])[0](x0[i])

    def step_at(state, i):
        return parts(lo[i], hi[i])[1](state)

    going = jax.vmap(lambda state: parts(lo[0], hi[0])[2](state))
    shapes = jax.eval_shape(jax.vmap(start_at), jnp.zeros(lanes, jnp.int32))
    idle = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), shapes)
    out = (
        jnp.zeros_like(x0),
        jnp.zeros(size, shapes.k.dtype),
        jnp.zeros((size,) + shapes.c.shape[1:], shapes.c.dtype),
        jnp.zeros(size, bool),
    )

    def body(carry):
        state, index, active, taken, out = carry
        # Free lanes take the next starts of the queue, in lane order.
        free = ~active
        new = taken + jnp.cumsum(free, dtype=jnp.int32) - 1
        load = free & (new < count)
        fresh = jax.vmap(start_at)(jnp.minimum(new, size - 1))
        state = jax.tree_util.tree_map(lambda a, b: jnp.where(_lanes(load, a), a, b), fresh, state)
        index = jnp.where(load, new, index)
        active = active | load
        taken = taken + jnp.sum(load, dtype=jnp.int32)
        run = active & going(state)
        stepped = jax.vmap(step_at)(state, index)
        state = jax.tree_util.tree_map(lambda a, b: jnp.where(_lanes(run, a), a, b), stepped, state)
        # Lanes whose start stopped hand in its result and are free again.
        done = active & ~going(state)
        slot = jnp.where(done, index, size)  # out of range: dropped
        out = tuple(o.at[slot].set(v, mode="drop") for o, v in zip(out, (state.x, state.k, state.c, state.inside)))
        return state, index, active & ~done, taken, out

    def more(carry):
        _, _, active, taken, _ = carry
        return jnp.any(active) | (taken < count)

    lane = jnp.zeros(lanes, jnp.int32)
    carry = (idle, lane, jnp.zeros(lanes, bool), jnp.zeros((), jnp.int32), out)
    return jax.lax.while_loop(more, body, carry)[-1]


def _lanes(mask, a):
    """``mask`` (L,) broadcast over the trailing axes of a (L, ...)."""
    return mask.reshape(mask.shape + (1,) * (a.ndim - 1))


def maximize_single(robot, x0, lo2, hi2, scale, *, grid, failures: int, iterations: int, center=0.0):
    """Maximize K from gridded angles x0 with lo2 <= |p - center|^2 <= hi2: (x, K, |p - center|^2, feasible).

    :func:`maximize_subject_to` with a :class:`DistanceInterval`.
    """
    interval = DistanceInterval(robot, grid, lo2, hi2, scale, center)
    x, k, c, inside = maximize_subject_to(
        robot, x0, interval, scale, grid=grid, failures=failures, iterations=iterations
    )
    return x, k, c[0], inside


@functools.partial(jax.jit, static_argnames=("failures", "iterations"))
def _maximize(robot, x0, lo2, hi2, scale, count, *, grid, failures, iterations, center=0.0):
    measures.traced("refine")

    def parts(lo, hi):
        interval = DistanceInterval(robot, grid, lo, hi, scale, center)
        return sqp_parts(robot, interval, scale, grid=grid, failures=failures, iterations=iterations)

    x, k, c, inside = queued(parts, x0, lo2, hi2, count, LANES)
    return x, k, c[:, 0], inside


def maximize_k(robot, failures: int, q0, lower, upper, *, grid, iterations: int = ITERATIONS, center=None):
    """Local maxima of K from configurations q0 (P, n) with lower <= |p - center| <= upper (P,), in float64.

    ``center``: the point distances are measured from ((2,) planar, (3,)
    spatial, length units; default None, the base origin).  Returns q (P, n),
    K (P,) (-inf where no feasible point was found) and |p - center| (P,).
    The non-gridded joints keep the grid's fixed values.
    """
    q0 = np.asarray(q0, np.float64)
    lower = np.asarray(lower, np.float64)
    upper = np.asarray(upper, np.float64)
    if q0.ndim != 2 or q0.shape[1] != robot.n_joints or lower.shape != (q0.shape[0],) or upper.shape != lower.shape:
        raise ValueError(
            f"expected q0 (P, {robot.n_joints}) and bounds (P,), got {q0.shape}, {lower.shape}, {upper.shape}"
        )
    maximize = _maximize if center is None else functools.partial(_maximize, center=np.asarray(center, np.float64))
    q, k, s = in_chunks(maximize, robot, grid, q0, lower**2, upper**2, failures=failures, iterations=int(iterations))
    return q, k, np.sqrt(s)


def in_chunks(maximize, robot, grid, q0, lower, upper, **static):
    """A compiled ``maximize`` over fixed-size queues of starts: q (P, n), K (P,), c (P, ...), float64.

    ``maximize(robot, x0, lower, upper, scale, count, grid=..., **static)`` takes a
    queue of gridded starts and their bounds, of which the first ``count`` are real, and returns (x, K, c,
    feasible) (:func:`queued`); K is -inf where the result is not feasible, and the joints
    the grid does not run over keep its fixed values.
    """
    joints = list(grid.joints)
    count = q0.shape[0]
    if count == 0:  # nothing to refine (every bin empty): empty results, nothing compiled
        q = np.broadcast_to(np.asarray(grid.fixed, np.float64), q0.shape).copy()
        return q, np.zeros(0), np.zeros((0,) + np.shape(lower)[1:])
    # Fixed-size queues: one compilation serves every call for this arm, and the padding is never run.
    padded = -(-count // QUEUE) * QUEUE
    pad = lambda a: np.concatenate([a, np.repeat(a[-1:], padded - count, axis=0)])  # noqa: E731
    x0, lo, hi = pad(q0[:, joints]), pad(lower), pad(upper)
    out = []
    with measures.precision(np.float64):
        for i in range(0, padded, QUEUE):
            part = slice(i, i + QUEUE)
            out.append(
                maximize(
                    measures.structure_only(robot),  # another arm of the same structure reuses the program
                    jnp.asarray(x0[part]),
                    jnp.asarray(lo[part]),
                    jnp.asarray(hi[part]),
                    jnp.asarray(float(robot.reach())),
                    jnp.asarray(min(QUEUE, count - i), jnp.int32),
                    grid=JointSpace.of(grid),
                    **static,
                )
            )
    x, k, c, inside = (np.concatenate([np.asarray(o[j]) for o in out])[:count] for j in range(4))
    q = np.broadcast_to(np.asarray(grid.fixed, np.float64), q0.shape).copy()
    q[:, joints] = x
    return q, np.where(inside, k, -np.inf), c
