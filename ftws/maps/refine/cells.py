"""One local maximization of K with the tip held in a box of task coordinates: the cells of a map.

The curves' optimizer (:mod:`ftws.maps.refine.sqp`) keeps |p| in a distance
interval.  A (rho, z) map keeps the tip in a cell [rho_lo, rho_hi] x
[z_lo, z_hi] and a voxel map in a box [x_lo, x_hi] x [y_lo, y_hi] x
[z_lo, z_hi]: the same epigraph problem with m coordinate constraints,

    maximize t   subject to   sigma_F(q) >= t  (every F),   lo_i <= c_i(q) <= hi_i,   joint limits,

with c = (rho^2, z) (``coordinates="rho2_z"``; rho^2 rather than rho, which
is not differentiable on the axis) or c = (x, y, z) (``"xyz"``).  It is
solved by the curves' SQP (:func:`ftws.maps.refine.sqp.maximize_subject_to`)
with the box as its constraint (:class:`TipBox`): the coordinate rows of
its QP linearized at the current q, a Gauss-Newton pull of c back into the
box after each step, and a step kept only when K (by the grid's kernel)
strictly rises with the tip in the closed box and the joints within their
limits: K never decreases, and every accepted point is one the map may
report for the cell.

Runs in float64 over (cell, start) pairs in fixed-size queues (:func:`~ftws.maps.refine.sqp.queued`).
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel import measures
from ftws.kinematics import forward as kinematics
from ftws.maps.refine.model import full_q
from ftws.maps.refine.qp import solve_spd
from ftws.maps.refine.sqp import ITERATIONS, LANES, in_chunks, maximize_subject_to, queued, sqp_parts

COORDINATES = ("rho2_z", "xyz")
# Gauss-Newton and the QP aim this fraction of the box's width inside it, so that rounding
# does not put an accepted point just outside the closed box.
MARGIN = 1e-7
ROUNDS = 20  # at most this many rounds of restarts from neighbouring cells


def coordinates_of_tip(p, coordinates: str):
    """The constrained coordinates of a tip p (3,): (rho^2, z) or (x, y, z)."""
    if coordinates == "rho2_z":
        return jnp.stack([p[0] * p[0] + p[1] * p[1], p[2]])
    return p


def tip_coordinates(robot, grid, x, coordinates: str):
    """The constrained coordinates of the tip at gridded angles x (n_q,) (:func:`coordinates_of_tip`)."""
    return coordinates_of_tip(kinematics.position_single(robot, full_q(grid, x)), coordinates)


class TipBox:
    """lo <= c(q) <= hi for the tip's coordinates c (:func:`tip_coordinates`): a cell of a map.

    The QP's rows and the Gauss-Newton pull aim MARGIN of the box's width
    inside it (``self.lo``, ``self.hi``); feasible is the closed box itself.
    """

    pinned = False  # a cell has width in every coordinate: inequality rows only

    def __init__(self, robot, grid, lo, hi, scale, coordinates: str):
        self.coordinates = functools.partial(tip_coordinates, robot, grid, coordinates=coordinates)
        self.of_tip = functools.partial(coordinates_of_tip, coordinates=coordinates)
        self.box_lo, self.box_hi, self.scale = lo, hi, scale
        margin = MARGIN * (hi - lo)
        self.lo, self.hi = lo + margin, hi - margin

    def at_tip(self, p, dp):
        return self.of_tip(p), jax.jacfwd(self.of_tip)(p) @ dp

    def linearize(self, x):
        return self.coordinates(x), jax.jacfwd(self.coordinates)(x)  # (m,), (m, n_q)

    def pull(self, x, steps):
        """Gauss-Newton towards the box, each step the least-norm dx with dc dx = the residual.

        The ridge keeps the step finite where dc loses rank (the tip at a singularity)."""
        m = self.lo.shape[0]

        def newton(_, x):
            c, dc = self.linearize(x)
            r = jnp.clip(c, self.lo, self.hi) - c
            gram = dc @ dc.T
            ridge = 1e-20 * (jnp.trace(gram) + self.scale**2) * jnp.eye(m, dtype=x.dtype)
            return x + dc.T @ solve_spd(gram + ridge, r)

        return jax.lax.fori_loop(0, steps, newton, x)

    def contains(self, c):
        return jnp.all((c >= self.box_lo) & (c <= self.box_hi))


def maximize_in_box_single(robot, x0, lo, hi, scale, *, grid, failures: int, coordinates: str, iterations: int):
    """Maximize K from gridded angles x0 with lo <= c(q) <= hi (m,): (x, K, c, feasible).

    :func:`~ftws.maps.refine.sqp.maximize_subject_to` with a :class:`TipBox`.
    """
    box = TipBox(robot, grid, lo, hi, scale, coordinates)
    return maximize_subject_to(robot, x0, box, scale, grid=grid, failures=failures, iterations=iterations)


@functools.partial(jax.jit, static_argnames=("failures", "coordinates", "iterations"))
def _maximize(robot, x0, lo, hi, scale, count, *, grid, failures, coordinates, iterations):
    measures.traced("refine_cells")

    def parts(a, b):
        box = TipBox(robot, grid, a, b, scale, coordinates)
        return sqp_parts(robot, box, scale, grid=grid, failures=failures, iterations=iterations)

    return queued(parts, x0, lo, hi, count, LANES)


def maximize_in_boxes(robot, failures: int, q0, lower, upper, *, grid, coordinates: str, iterations: int = ITERATIONS):
    """Local maxima of K from configurations q0 (P, n), the tip's coordinates in [lower, upper] (P, m).

    ``coordinates``: ``"rho2_z"`` (bounds on rho^2 and z) or ``"xyz"``.
    Returns q (P, n), K (P,) (-inf where no feasible point was found) and
    the coordinates c (P, m) at q, in float64.  The joints the grid does
    not run over keep its fixed values.
    """
    if coordinates not in COORDINATES:
        raise ValueError(f"coordinates must be one of {COORDINATES}, got {coordinates!r}")
    q0 = np.asarray(q0, np.float64)
    lower = np.asarray(lower, np.float64)
    upper = np.asarray(upper, np.float64)
    m = 2 if coordinates == "rho2_z" else 3
    count = q0.shape[0]
    if q0.ndim != 2 or q0.shape[1] != robot.n_joints or lower.shape != (count, m) or upper.shape != lower.shape:
        raise ValueError(
            f"expected q0 (P, {robot.n_joints}) and bounds (P, {m}), got {q0.shape}, {lower.shape}, {upper.shape}"
        )
    return in_chunks(
        _maximize, robot, grid, q0, lower, upper, failures=failures, coordinates=coordinates, iterations=int(iterations)
    )


def neighbour_starts(best_q: np.ndarray) -> np.ndarray:
    """Per cell of a (B_1, ..., B_d) grid of cells, the configurations of itself and its 2 d face neighbours.

    ``best_q`` (B_1, ..., B_d, n), NaN rows where a cell holds none; returns
    (B_1, ..., B_d, 2 d + 1, n), NaN where a neighbour is missing or empty.
    A local maximum moves continuously with the tip, so a neighbour's best
    is a start in the same basin, and it fills cells the grid missed.
    """
    axes = best_q.ndim - 1
    padded = np.pad(best_q, [(1, 1)] * axes + [(0, 0)], constant_values=np.nan)
    centre = tuple(slice(1, -1) for _ in range(axes))
    out = [best_q]
    for axis in range(axes):
        for shift in (-1, 1):
            index = list(centre)
            index[axis] = slice(1 + shift, padded.shape[axis] - 1 + shift)
            out.append(padded[tuple(index)])
    return np.stack(out, axis=-2)


def refine_boxes(robot, failures: int, grid, best_q, lower, upper, *, coordinates: str, rounds: int = ROUNDS, **kw):
    """The best local maximum of K found per cell: (q (B..., n), K (B...), starts, rounds), float64.

    ``best_q`` (B..., n) the grid's best configuration per cell (NaN where
    empty); ``lower``, ``upper`` (B..., m) the cell's box in ``coordinates``.
    Round 1 starts every cell from its own and its face neighbours' grid
    configurations (:func:`neighbour_starts`); each later round from the
    neighbours' optima of the round before, where they rose, so a better
    branch spreads across the map, until no cell rises or after ``rounds``
    rounds.  K is -inf where nothing feasible was found.  Every (cell,
    start) pair of a round is one batched call.
    """
    cells = best_q.shape[:-1]
    n = best_q.shape[-1]
    size = math.prod(cells)
    m = lower.shape[-1]
    lower, upper = lower.reshape(size, m), upper.reshape(size, m)
    best_k = np.full(size, -np.inf)
    found = np.full((size, n), np.nan)
    seeds = best_q
    solved = done = 0
    for done in range(rounds):
        starts = neighbour_starts(seeds)
        if done:
            starts[..., 0, :] = np.nan  # a cell's own optimum is where its last search ended
        starts = starts.reshape(size, -1, n)
        target, which = np.nonzero(np.all(np.isfinite(starts), axis=-1))
        if target.size == 0:
            break
        q, k, _ = maximize_in_boxes(
            robot, failures, starts[target, which], lower[target], upper[target], grid=grid,
            coordinates=coordinates, **kw,
        )  # fmt: skip
        solved += target.size
        # Per cell the best of its starts (first on ties): sort by (cell, -K).
        order = np.lexsort((-k, target))
        first = np.r_[True, np.diff(target[order]) != 0]
        cell, pick = target[order][first], order[first]
        rose = k[pick] > best_k[cell]
        best_k[cell[rose]], found[cell[rose]] = k[pick][rose], q[pick][rose]
        seeds = np.full((size, n), np.nan)
        seeds[cell[rose]] = q[pick][rose]
        seeds = seeds.reshape(cells + (n,))
        if not rose.any():
            break
    return found.reshape(cells + (n,)), best_k.reshape(cells), solved, done + 1
