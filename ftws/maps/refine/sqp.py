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

The program holds the sigma kernel (values and derivatives) once.  An SQP
step needs it at points that depend on each other: the gradients' stencil
around x, then the second-order correction's point x + dx beside the plain
trial point, then the corrected trial point.  So one step is a few passes
of one loop, every pass evaluating the kernel at POINTS points per lane
(:func:`queued`), and what a pass does with the values (store stencil
gradients, solve the QP, accept a trial point, take a new start) depends on
the pass alone, a branch taken by all lanes together.  Held four times (the
gradients, the correction, the trials, the start), the kernel made the
program's compile nearly twice as long.
"""

from __future__ import annotations

import contextlib
import functools
import math
import threading
from collections.abc import Callable, Iterator
from typing import NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel import measures, stages
from ftws.maps.refine.model import JointSpace, kinematics_and_derivatives, sigma_gradients, squared_distance
from ftws.maps.refine.qp import cholesky, qp_interior_point

ITERATIONS = 60  # SQP steps per start
QP_ITERATIONS = 20  # interior-point steps per QP
STALL = 6  # steps in a row without progress (rejected, or raising K by at most STALL_RTOL) that end a start
STALL_RTOL = 1e-12  # relative: a kept step that raises K by no more than this is no progress
HESSIAN_STEP = 1e-5  # radians, forward differences of the gradients
LANES = 128  # starts the SQP runs at once, each lane taking the next start of the queue when its own stops
QUEUE = 4096  # starts per compiled call (a fixed shape: one compilation serves every call for an arm)
POINTS: int | None = 2  # points per lane at which each pass of the SQP's loop evaluates the kernel (see queued)


class Evaluation(NamedTuple):
    """The kernel at one point of the moving joints: all any pass of the SQP reads there."""

    sig: jax.Array  # (C,) sigma_F by the grid's kernel
    grad: jax.Array  # (C, n_q) d sigma_F / dx
    c: jax.Array  # (m,) the constraint's values
    dc: jax.Array  # (m, n_q) their Jacobian
    k: jax.Array  # () K, -inf where the point is not feasible
    inside: jax.Array  # () bool, the point is feasible (the constraint and the joint limits)


class SQPState(NamedTuple):
    """The SQP's state for one start (a pytree, so the loop carries it)."""

    x: jax.Array  # (n_q,) the gridded angles, radians
    at: Evaluation  # the kernel at x (carried: a step's QP and the end point need no evaluation of their own)
    delta: jax.Array  # () the prox step Delta, per length^2
    y_sig: jax.Array  # (C,) the multipliers of the rows sigma_F >= t
    y_con: jax.Array  # (m,) the multipliers of the constraint on the tip
    iteration: jax.Array  # () int32, steps taken
    stall: jax.Array  # () int32, rejected steps in a row


class Step(NamedTuple):
    """What one SQP step has computed so far, between the passes that evaluate the kernel for it."""

    grads: jax.Array  # (S, C, n_q) the gradients at the stencil's points
    dcs: jax.Array  # (S, m, n_q) the constraint's Jacobians there
    hess: jax.Array  # (n_q + 1, n_q + 1) the QP's curvature
    convex: jax.Array  # () bool, the Lagrangian's curvature plus I / Delta was positive definite
    dx: jax.Array  # (n_q,) the plain step
    y: jax.Array  # (rows,) the plain QP's inequality multipliers
    nu: jax.Array  # () its equality multiplier
    z_soc: jax.Array  # (n_q,) the corrected step
    plain: jax.Array  # (n_q,) the plain trial point
    at_plain: Evaluation  # the kernel there
    soc: jax.Array  # (n_q,) the corrected trial point


def _bounds(grid, dtype):
    lower = jnp.asarray(grid.lower, dtype)
    upper = jnp.asarray(grid.upper, dtype)
    bounded = ~jnp.asarray(grid.periodic)
    return lower, upper, bounded


class Constraint(Protocol):
    """Where the SQP keeps the tip: lo <= c(p(x)) <= hi for m smooth functions c of the tip p.

    The SQP (:func:`maximize_subject_to`) linearizes c in its QP rows, adds
    the multipliers' curvature sum_i y_i Hess c_i to the Lagrangian (by
    forward differences of the Jacobians, as for the sigmas), pulls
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

    def at_tip(self, p: jax.Array, dp: jax.Array) -> tuple[jax.Array, jax.Array]:
        """c (m,) and its Jacobian (m, n_q) from the tip p (d,) and dp/dx (d, n_q), which the SQP's
        evaluation of the kernel computes with the Jacobian's derivatives (one pass through the kinematics)."""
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
        self.center = center
        self.lo, self.hi, self.scale = lo2[None], hi2[None], scale
        self.tol = 64 * jnp.finfo(jnp.result_type(lo2)).eps * scale * scale
        self.pinned = hi2 - lo2 <= self.tol

    def at_tip(self, p, dp):
        r = p - self.center
        return jnp.dot(r, r)[None], 2 * (r @ dp)[None]

    def pull(self, x, steps):
        lo2, hi2 = self.lo[0], self.hi[0]

        def newton(_, x):
            s, ds = jax.value_and_grad(self.squared_distance)(x)
            target = jnp.clip(s, lo2, hi2)
            return x + ds * (target - s) / (jnp.dot(ds, ds) + 1e-30 * self.scale**2)

        return jax.lax.fori_loop(0, steps, newton, x)

    def contains(self, c):
        return (c[0] >= self.lo[0] - self.tol) & (c[0] <= self.hi[0] + self.tol)


class SQP(NamedTuple):
    """The SQP for one start's constraint, per lane, in the pieces the passes of :func:`queued` call."""

    evaluate: Callable  # x (n_q,) -> Evaluation: the one place the program reads the sigma kernel
    into: Callable  # (x, steps) -> x: the constraint's Gauss-Newton pull, then the joint limits
    begin: Callable  # (x, at) -> SQPState: a start at a pulled x, at its evaluation
    stencil: np.ndarray  # (S, n_q) the gradients' points around x, as offsets (radians)
    model: Callable  # (state, grads (S, C, n_q), dcs (S, m, n_q)) -> (hess, convex): the QP's curvature
    solve: Callable  # (state, hess, plain, at_dx, dx) -> (z, y, nu): the plain QP, or the corrected one
    accept: Callable  # (state, step, at_soc) -> SQPState: the better trial point, if it raises K
    going: Callable  # state -> bool: the start has not stopped
    sets: int  # C, the failure sets
    m: int  # the constraint's functions


def sqp_parts(robot, constraint: Constraint, scale, *, grid, failures: int, iterations: int) -> SQP:
    """The SQP of :func:`maximize_subject_to` for one start's ``constraint``, in pieces (:class:`SQP`), so that
    one loop (:func:`queued`) may run the steps of many starts through one evaluation of the kernel."""
    lower, upper, bounded = _bounds(grid, scale.dtype)
    dtype = lower.dtype
    n_q = lower.shape[0]
    m = constraint.lo.shape[0]
    sets = math.comb(robot.n_joints, failures)

    def into(x, steps):
        x = constraint.pull(x, steps)
        return jnp.where(bounded, jnp.clip(x, lower, upper), x)

    def evaluate(x):
        p, jac, dp, djac = kinematics_and_derivatives(robot, grid, x)
        sig, grad = sigma_gradients(jac, djac, failures)
        c, dc = constraint.at_tip(p, dp)
        inside = constraint.contains(c) & jnp.all(~bounded | ((x >= lower) & (x <= upper)))
        return Evaluation(sig, grad, c, dc, jnp.where(inside, jnp.min(sig), -jnp.inf), inside)

    eye = jnp.eye(n_q, dtype=dtype)
    zero_col = jnp.zeros((n_q, 1), dtype)
    limit_rows = jnp.concatenate([jnp.concatenate([eye, zero_col], 1), jnp.concatenate([-eye, zero_col], 1)])
    both = jnp.concatenate([bounded, bounded])
    f = jnp.concatenate([jnp.zeros(n_q, dtype), -jnp.ones(1, dtype)])
    pinned = constraint.pinned
    lo, hi = constraint.lo, constraint.hi
    # Forward differences of the exact gradients, from the gradient at x that the state carries: forward
    # mode through the sigma kernel would cost several times the compile time, and the curvature only
    # shapes the step (acceptance uses K itself).  Central differences took twice the kernel's passes
    # (measured: the UR5's refinement ran 1.6x as long) for the same maxima to within 3e-5 of K.  The
    # constraint's curvature comes from the same points' Jacobians: its own jax.hessian (forward over
    # reverse through the kinematics) was a fifth of the program's compile time.
    stencil = np.eye(n_q) * HESSIAN_STEP

    def differenced(jacobians, at):
        """Symmetric forward-difference Hessians (..., n_q, n_q) from the Jacobians (S, ..., n_q) at the
        stencil and ``at`` (..., n_q) at x; 0 where not finite."""
        h = jnp.moveaxis((jacobians[:n_q] - at) / HESSIAN_STEP, 0, -1)
        return jnp.where(jnp.isfinite(h), 0.5 * (h + jnp.swapaxes(h, -1, -2)), 0.0)

    def model(state: SQPState, grads, dcs):
        # Curvature of the Lagrangian of  min -t  s.t.  t - sigma_F <= 0, lo <= c <= hi.
        h_x = -jnp.einsum("f,fij->ij", state.y_sig, differenced(grads, state.at.grad)) + jnp.einsum(
            "i,ijk->jk", state.y_con, differenced(dcs, state.at.dc)
        )
        # Where the Lagrangian is not convex enough the step is not trusted:
        # Delta shrinks (as on a rejected step) until I / Delta makes it so.
        curvature = h_x + eye / state.delta
        convex = cholesky(curvature)[1] > 0
        hess = jnp.zeros((n_q + 1, n_q + 1), dtype)
        return hess.at[:n_q, :n_q].set(jnp.where(convex, curvature, eye / state.delta)), convex

    def solve(state: SQPState, hess, plain, at_dx: Evaluation, dx):
        # The plain step (``plain``), or the second-order correction: along a curved ridge where pieces
        # tie the linear model loses the tie at second order and K drops; re-solving with the values at
        # x + dx (minus their linear part) bends the step.  The plain QP reads the values at x itself.
        x, at = state.x, state.at
        n_sets = at.sig.shape[0]
        # Rows over z = (dx, t):  t - g_F dx <= sigma_F;  c + dc dx <= hi;  -(c + dc dx) <= -lo;  the joint
        # limits.  Pinned, the two rows of c give way to the equality c + dc dx = lo.
        c_rows = jnp.concatenate([at.dc, jnp.zeros((m, 1), dtype)], axis=1)
        rows = jnp.concatenate(
            [
                jnp.concatenate([-at.grad, jnp.ones((n_sets, 1), dtype)], axis=1),
                jnp.where(pinned, 0.0, jnp.concatenate([c_rows, -c_rows])),
                jnp.where(both[:, None], limit_rows, 0.0),
            ]
        )
        c_at = jnp.where(plain, at.c, at_dx.c)
        lin = jnp.where(plain, 0.0, at.dc @ dx)
        rhs = jnp.concatenate(
            [
                jnp.where(plain, at.sig, at_dx.sig - at.grad @ dx),
                jnp.where(pinned, 1.0, jnp.concatenate([hi - c_at + lin, c_at - lin - lo])),
                jnp.where(both, jnp.concatenate([upper - x, x - lower]), 1.0),
            ]
        )
        eq = lo[0] - c_at[0] + lin[0]
        return qp_interior_point(hess, f, rows, rhs, c_rows[0], eq, pinned, QP_ITERATIONS)

    def accept(state: SQPState, step: Step, at_soc: Evaluation) -> SQPState:
        use_soc = jnp.all(jnp.isfinite(step.z_soc)) & (at_soc.k > step.at_plain.k)
        trial = jnp.where(use_soc, step.soc, step.plain)
        at_trial = _where(use_soc, at_soc, step.at_plain)
        better = step.convex & jnp.all(jnp.isfinite(trial)) & (at_trial.k > state.at.k)
        # At a converged maximum the trial points' K differ from x's in the last bits, about half of them
        # higher: kept, they reset the stall count and ran a start on for many steps.  So a step counts
        # as progress only when it raises K by more than STALL_RTOL (from an infeasible x any kept step).
        progress = better & ~(at_trial.k - state.at.k <= STALL_RTOL * jnp.abs(state.at.k))
        delta = jnp.where(better, jnp.minimum(3 * state.delta, 1e3 / scale), 0.25 * state.delta)
        ok = jnp.all(jnp.isfinite(step.y)) & jnp.isfinite(step.nu)
        # The multiplier of c_i: its upper row's minus its lower row's, or the equality's when pinned.
        y_con = step.y[sets : sets + m] - step.y[sets + m : sets + 2 * m] + step.nu
        return SQPState(
            x=jnp.where(better, trial, state.x),
            at=_where(better, at_trial, state.at),
            delta=jnp.maximum(delta, 1e-14 / scale),
            y_sig=jnp.where(ok, step.y[:sets], state.y_sig),
            y_con=jnp.where(ok, y_con, state.y_con),
            iteration=state.iteration + 1,
            stall=jnp.where(progress, 0, state.stall + 1),
        )

    def going(state: SQPState):
        # STALL steps in a row without progress: converged (rejections alone shrink Delta by 4^STALL).
        return (state.iteration < iterations) & (state.stall < STALL)

    def begin(x, at: Evaluation) -> SQPState:
        return SQPState(
            x=x,
            at=at,
            delta=jnp.asarray(0.05, dtype) / scale,
            y_sig=jnp.zeros(sets, dtype),
            y_con=jnp.zeros(m, dtype),
            iteration=jnp.zeros((), jnp.int32),
            stall=jnp.zeros((), jnp.int32),
        )

    return SQP(evaluate, into, begin, stencil, model, solve, accept, going, sets, m)


def maximize_subject_to(robot, x0, constraint: Constraint, scale, *, grid, failures: int, iterations: int):
    """Maximize K from gridded angles x0 subject to ``constraint``: (x, K, c, feasible).

    ``scale`` is a length of the arm's size (its reach): step sizes and
    tolerances are relative to it.  Each step is an SQP step: the QP's
    curvature is the Hessian of the Lagrangian with the previous step's
    multipliers plus a prox term I / Delta, and Delta adapts (x3 after a
    step that raises K, /4 after one that does not or when that sum is not
    positive definite), as in Levenberg-Marquardt.  K never decreases; c
    (m,) are the constraint's values at the returned x.  :func:`queued` with one lane and one start.
    """
    sqp = sqp_parts(robot, constraint, scale, grid=grid, failures=failures, iterations=iterations)
    x0 = jnp.asarray(x0, scale.dtype)[None]
    bounds = jnp.zeros(1, scale.dtype)
    x, k, c, inside = queued(lambda lo, hi: sqp, x0, bounds, bounds, jnp.asarray(1, jnp.int32), 1)
    return x[0], k[0], c[0], inside[0]


class Queue(NamedTuple):
    """The loop state of :func:`queued`: the lanes' starts, the step they are in, and the queue."""

    state: SQPState  # (L, ...) each lane's start
    step: Step  # (L, ...) its step so far
    points: jax.Array  # (L, POINTS, n_q) where the next pass evaluates the kernel
    phase: jax.Array  # () int32, the pass of the step: the stencil's, the QP's, the correction's, the trial's
    position: jax.Array  # (L,) int32, the queue position of each lane's start
    active: jax.Array  # (L,) bool, the lane runs a start
    loading: jax.Array  # (L,) bool, the lane takes a new start in this pass
    taken: jax.Array  # () int32, the starts taken from the queue
    out: tuple  # (x, K, c, feasible) per queue position


def queued(parts, x0, lo, hi, count, lanes: int, width: int | None = None):
    """The SQP over a queue of starts x0 (Q, n_q) with bounds lo, hi (Q, ...), ``lanes`` at a time:
    (x, K, c, feasible) per start, as :func:`maximize_subject_to` gives them one by one.

    ``parts(lo, hi)`` gives the :class:`SQP` of :func:`sqp_parts` for one start's bounds.  Only the first
    ``count`` starts run.  Each lane runs one start until it stops, then takes the next start of the
    queue, so a start that converges early frees its lane and padding costs nothing: a vmapped while
    loop over a fixed chunk would step every start as long as its slowest one.

    One SQP step is S / width + 2 passes of one loop, each evaluating the kernel at ``width`` points per
    lane (default POINTS; the whole stencil where that is None): the gradients' stencil (S points),
    ``width`` at a time, the last of them followed by the plain QP; the
    correction's point x + dx beside the plain trial point, followed by the corrected QP; then the
    corrected trial point, followed by the choice of the step, where a stopped start hands in its
    result and a free lane's new start is evaluated in the same pass.  All lanes are in the same pass,
    so what a pass does is one branch (``lax.switch``), and the kernel is in the program once.
    """
    size, n_q = x0.shape
    dtype = x0.dtype
    first = parts(lo[0], hi[0])
    stencil = first.stencil
    width = width or POINTS or stencil.shape[0]
    passes = -(-stencil.shape[0] // width)  # the stencil's; then the correction's and the trial's
    padded = np.concatenate([stencil, np.zeros((passes * width - stencil.shape[0], n_q))])
    offsets = jnp.asarray(padded, dtype)
    trial = passes + 1

    def sqp_of(i):
        return parts(lo[i], hi[i])

    # Every start pulled into its constraint once, before the loop.
    starts = jax.vmap(lambda i: sqp_of(i).into(x0[i], 8))(jnp.arange(size))

    def lanes_of(f, *args):
        return jax.vmap(lambda i, *a: f(sqp_of(i), *a))(*args)

    def gradients(q: Queue, ev: Evaluation) -> Queue:
        grads = jax.lax.dynamic_update_slice_in_dim(q.step.grads, ev.grad, q.phase * width, axis=1)
        dcs = jax.lax.dynamic_update_slice_in_dim(q.step.dcs, ev.dc, q.phase * width, axis=1)
        near = jax.lax.dynamic_slice_in_dim(offsets, (q.phase + 1) * width, width)
        step = q.step._replace(grads=grads, dcs=dcs)
        return q._replace(step=step, points=q.state.x[:, None] + near, phase=q.phase + 1)

    def solve(q: Queue, ev: Evaluation) -> Queue:
        plain = q.phase == passes - 1  # else the correction's pass
        grads = jnp.where(plain, q.step.grads.at[:, (passes - 1) * width :].set(ev.grad), q.step.grads)
        dcs = jnp.where(plain, q.step.dcs.at[:, (passes - 1) * width :].set(ev.dc), q.step.dcs)

        def lane(sqp, state, step, grads, dcs, at_dx):
            hess, convex = jax.lax.cond(plain, lambda: sqp.model(state, grads, dcs), lambda: (step.hess, step.convex))
            z, y, nu = sqp.solve(state, hess, plain, at_dx, step.dx)
            return hess, convex, z[:n_q], y, nu, sqp.into(state.x + z[:n_q], 2)

        at_dx = jax.tree_util.tree_map(lambda a: a[:, 0], ev)
        hess, convex, z, y, nu, pulled = lanes_of(lane, q.position, q.state, q.step, grads, dcs, at_dx)
        s = q.step
        step = Step(
            grads=grads,
            dcs=dcs,
            hess=hess,
            convex=convex,
            dx=jnp.where(plain, z, s.dx),
            y=jnp.where(plain, y, s.y),
            nu=jnp.where(plain, nu, s.nu),
            z_soc=jnp.where(plain, s.z_soc, z),
            plain=jnp.where(plain, pulled, s.plain),
            at_plain=_where(plain, s.at_plain, jax.tree_util.tree_map(lambda a: a[:, 1], ev)),
            soc=jnp.where(plain, s.soc, pulled),
        )
        # After the correction, free lanes take the next starts of the queue, in lane order: the trial's
        # pass evaluates them.
        free = ~q.active
        new = q.taken + jnp.cumsum(free, dtype=jnp.int32) - 1
        load = ~plain & free & (new < count)
        corrected = jnp.where(load[:, None], starts[jnp.minimum(new, size - 1)], pulled)
        points = jnp.where(plain, _row([q.state.x + z, pulled], width), _row([corrected], width))
        return q._replace(
            step=step,
            points=points,
            phase=q.phase + 1,
            position=jnp.where(load, new, q.position),
            loading=load,
            taken=q.taken + jnp.sum(load, dtype=jnp.int32),
        )

    def choose(q: Queue, ev: Evaluation) -> Queue:
        def lane(sqp, state, step, at, x, loading):
            return _where(loading, sqp.begin(x, at), sqp.accept(state, step, at))

        at = jax.tree_util.tree_map(lambda a: a[:, 0], ev)
        state = lanes_of(lane, q.position, q.state, q.step, at, q.points[:, 0], q.loading)
        active = q.active | q.loading
        state = _where(active, state, q.state)
        # Lanes whose start stopped hand in its result and are free again.
        done = active & ~jax.vmap(first.going)(state)
        slot = jnp.where(done, q.position, size)  # out of range: dropped
        values = (state.x, state.at.k, state.at.c, state.at.inside)
        out = tuple(o.at[slot].set(v, mode="drop") for o, v in zip(q.out, values))
        points = state.x[:, None] + offsets[None, :width]
        return q._replace(
            state=state,
            points=points,
            phase=jnp.zeros((), jnp.int32),
            active=active & ~done,
            loading=jnp.zeros(lanes, bool),
            out=out,
        )

    def body(q: Queue) -> Queue:
        # The one evaluation of the kernel: width points per lane, under each lane's constraint.
        ev = lanes_of(lambda sqp, p: jax.vmap(sqp.evaluate)(p), q.position, q.points)
        branch = jnp.where(q.phase < passes - 1, 0, jnp.where(q.phase < trial, 1, 2))
        return jax.lax.switch(branch, (gradients, solve, choose), q, ev)

    def more(q: Queue):
        return jnp.any(q.active | q.loading) | (q.taken < count)

    sets, m = first.sets, first.m

    def zeros(*shape, kind=dtype):
        return jnp.zeros((lanes,) + shape, kind)

    at = Evaluation(zeros(sets), zeros(sets, n_q), zeros(m), zeros(m, n_q), zeros(), zeros(kind=bool))
    idle = SQPState(zeros(n_q), at, zeros(), zeros(sets), zeros(m), zeros(kind=jnp.int32), zeros(kind=jnp.int32))
    rows = sets + 2 * m + 2 * n_q
    blank = Step(
        zeros(passes * width, sets, n_q), zeros(passes * width, m, n_q), zeros(n_q + 1, n_q + 1), zeros(kind=bool),
        zeros(n_q), zeros(rows), zeros(), zeros(n_q), zeros(n_q), at, zeros(n_q),
    )  # fmt: skip
    out = (jnp.zeros_like(x0), jnp.zeros(size, dtype), jnp.zeros((size, m), dtype), jnp.zeros(size, bool))
    lane = jnp.arange(lanes, dtype=jnp.int32)
    index = jnp.minimum(lane, size - 1)
    load = lane < count
    # The first pass is a trial's: every lane that has a start evaluates it.
    q = Queue(
        state=idle,
        step=blank,
        points=_row([starts[index]], width),
        phase=jnp.asarray(trial, jnp.int32),
        position=index,
        active=jnp.zeros(lanes, bool),
        loading=load,
        taken=jnp.sum(load, dtype=jnp.int32),
        out=out,
    )
    return jax.lax.while_loop(more, body, q).out


def _row(points, width):
    """Points (L, n_q) each, as the (L, width, n_q) points of a pass (the last repeated)."""
    return jnp.stack(points + [points[-1]] * (width - len(points)), 1)


def _where(mask, a, b):
    """``a`` where ``mask`` else ``b``, leaf by leaf of two pytrees; ``mask`` () or (L,) over leading lanes."""
    return jax.tree_util.tree_map(
        lambda u, v: jnp.where(mask.reshape(mask.shape + (1,) * (u.ndim - mask.ndim)), u, v), a, b
    )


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
    _await_ahead()
    maximize = _maximize if center is None else functools.partial(_maximize, center=np.asarray(center, np.float64))
    q, k, s = in_chunks(maximize, robot, grid, q0, lower**2, upper**2, failures=failures, iterations=int(iterations))
    return q, k, np.sqrt(s)


# The threads of :func:`optimizer_ahead` still compiling; maximize_k waits for them rather than compiling the
# same program a second time beside them (JAX would: the executable is cached only once compiled).
_AHEAD: set[threading.Thread] = set()
_AHEAD_LOCK = threading.Lock()


def _await_ahead() -> None:
    with _AHEAD_LOCK:
        pending = [t for t in _AHEAD if t is not threading.current_thread()]
    for thread in pending:
        thread.join()


def compile_maximize_k(robot, failures: int, grid, *, iterations: int = ITERATIONS, center=None, cancel=None) -> None:
    """Compile the program that :func:`maximize_k` runs for this arm, joint space (``grid``), ``failures``,
    ``iterations`` and ``center`` (None or a point), without running it.

    The program depends on the arm's structure, not on the starts or the bounds, so a later
    ``maximize_k`` with these arguments runs this executable (JAX's caches of the jitted ``_maximize`` hold
    it, as after a first call), bit for bit the one it would have compiled.  ``cancel``: a
    :class:`threading.Event`; when it is set once the program is lowered, XLA's compile is skipped.
    """
    zeros = np.zeros(QUEUE)
    with measures.precision(np.float64):
        args, static = queue_arguments(robot, grid, np.zeros((QUEUE, len(grid.joints))), zeros, zeros, 0)
        if center is not None:  # passed only when given, as maximize_k does: the call signature is in the key
            static["center"] = np.asarray(center, np.float64)
        lowered = _maximize.lower(*args, **static, failures=failures, iterations=int(iterations))
        if cancel is None or not cancel.is_set():
            lowered.compile()


@contextlib.contextmanager
def optimizer_ahead(robot, failures: int, grid, *, center=None, into: dict | None = None) -> Iterator[None]:
    """Compile :func:`maximize_k`'s program (:func:`compile_maximize_k`) in a second thread while the block runs.

    The optimizer's program depends only on what is known before a curve's grid pass (the arm's
    structure, its joint space, the failure count), and XLA's backend compile releases the GIL, so it
    compiles beside the grid step's compile and run; a ``maximize_k`` in the block (or after it) waits for
    it instead of compiling it again.  The thread ends with the block: on an error or a
    KeyboardInterrupt the compile is skipped if it has not begun and waited for if it has (XLA cannot
    stop it), so no thread outlives the call.  An error in the thread is dropped: ``maximize_k`` then
    compiles the program itself, and raises what it raises.  ``into``: gains
    ``refine_ahead_wall_time_s`` and ``refine_ahead_compile_time_s`` (this thread's tracing and
    compiling, :mod:`ftws.kernel.stages`).
    """
    cancel = threading.Event()
    times: dict = {}

    def work() -> None:
        try:
            with stages.timed("refine_ahead", times):
                compile_maximize_k(robot, failures, grid, center=center, cancel=cancel)
        except Exception:  # noqa: BLE001 (maximize_k compiles it again and reports its own error)
            times.clear()
        finally:
            with _AHEAD_LOCK:
                _AHEAD.discard(threading.current_thread())

    thread = threading.Thread(target=work, name="ftws-compile-optimizer")
    with _AHEAD_LOCK:
        _AHEAD.add(thread)
    thread.start()
    try:
        yield
    except BaseException:
        cancel.set()
        raise
    finally:
        thread.join()
        if into is not None and times:
            into["refine_ahead_wall_time_s"] = times["refine_ahead_wall_time_s"]
            into["refine_ahead_compile_time_s"] = times["refine_ahead_compile_time_s"]


def in_chunks(maximize, robot, grid, q0, lower, upper, **static):
    """A compiled ``maximize`` over fixed-size queues of starts: q (P, n), K (P,), c (P, ...), float64.

    ``maximize(robot, x0, lower, upper, scale, count, grid=..., **static)`` takes a
    queue of gridded starts and their bounds, of which the first ``count`` are real, and returns (x, K, c,
    feasible) (:func:`queued`); K is -inf where the result is not feasible, and the joints
    the grid does not run over keep its fixed values.  It runs on one device: on several CPU devices
    the queue ran no faster (measured, docs/performance.md), XLA already spreads one device's program
    over the cores.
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
            args, space = queue_arguments(robot, grid, x0[part], lo[part], hi[part], min(QUEUE, count - i))
            out.append(maximize(*args, **space, **static))
    x, k, c, inside = (np.concatenate([np.asarray(o[j]) for o in out])[:count] for j in range(4))
    q = np.broadcast_to(np.asarray(grid.fixed, np.float64), q0.shape).copy()
    q[:, joints] = x
    return q, np.where(inside, k, -np.inf), c


def queue_arguments(robot, grid, x0, lower, upper, count: int) -> tuple[tuple, dict]:
    """The arguments of a compiled ``maximize`` of :func:`in_chunks` for one queue: (robot, x0, lower, upper,
    scale, count) and ``{"grid": ...}``, built one way for the calls and for :func:`compile_maximize_k`, so
    that both have one compile key.  Call it with float64 on (:func:`ftws.kernel.measures.precision`)."""
    args = (
        measures.structure_only(robot),  # another arm of the same structure reuses the program
        jnp.asarray(x0),
        jnp.asarray(lower),
        jnp.asarray(upper),
        jnp.asarray(float(robot.reach())),
        jnp.asarray(count, jnp.int32),
    )
    return args, {"grid": JointSpace.of(grid)}
