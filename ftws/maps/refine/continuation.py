"""Refining a whole curve: local maxima propagated between neighbouring bins (continuation).

A grid gives a lower bound of the envelope M_k(d) = max { K(q) : |p(q)| = d }:
per distance bin [r_lo, r_hi], the best grid point whose distance falls in
the bin.  Refinement solves, per bin, the exact counterpart

    maximize  K(q) = min_F sigma_F(q)   subject to   r_lo <= |p(q)| <= r_hi

(and the grid's joint limits) by local optimization
(:mod:`ftws.maps.refine.sqp`), so a refined bin holds the maximum of M_k over
the bin.  It can only rise, and it does not depend on the grid once the
optimizer finds the same local maximum.

Why continuation: a local maximum of K moves continuously with the distance,
so the optimum of bin b is an excellent start for bins b - 1 and b + 1, in
the same basin, where a start from the grid may sit in a lower one.  Each
round restarts the neighbours of every bin from its new branches, so a good
branch found anywhere spreads along the curve until it is beaten.
:func:`follow_branch` does the same along a sequence of intervals for one
branch (the configuration moving continuously with the distance), and
:func:`max_k_at` solves the problem with the distance pinned
(r_lo = r_hi), i.e. M_k(d) itself.

Everything runs in float64 (x64 switched on locally), vmapped over bins and
starting points; the reported values are re-evaluated in the curve's dtype
by :func:`ftws.maps.curve_grid.evaluate_at`.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel import measures, stages
from ftws.kernel.progress import note, progress_bar
from ftws.kinematics import forward as kinematics
from ftws.maps.curve_grid import evaluate_at
from ftws.maps.refine.discovery import (
    DISCOVERY_POINTS,
    DISCOVERY_STARTS,
    DISCOVERY_SUB_BINS,
    HOP,
    KEEP,
    Branches,
    discovery_starts,
    hop_starts,
)
from ftws.maps.refine.model import JointSpace
from ftws.maps.refine.sqp import ITERATIONS, LANES, maximize_k, maximize_single

ROUNDS = 60  # at most this many rounds of propagation between neighbouring bins
COMPETITIVE = 0.02  # relative: branches this close to a bin's best restart its neighbours
SPREAD = 4  # bins each way a new branch restarts in one round at most, where the queue's lanes would idle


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


def _distinct(target: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each (bin, start) pair once, in the order of its first appearance: the SQP is deterministic, so a
    repeated pair (an empty bin borrows the same neighbour's grid point three times) only repeats a result."""
    _, first = np.unique(np.column_stack([target, starts]), axis=0, return_index=True)
    first = np.sort(first)
    return target[first], starts[first]


def refine_curve(
    curve,
    *,
    iterations: int = ITERATIONS,
    rounds: int = ROUNDS,
    keep: int = KEEP,
    hop: float = HOP,
    progress: bool = False,
):
    """The curve with each bin's max_k raised to the best local maximum of K over the bin found.

    K has many local maxima on a distance shell, often of nearly equal
    value, so each bin is a multi-start local search that keeps ``keep``
    distinct local maxima (branches).  Round 1 starts bin b from the best
    grid configurations of bins b - 1, b, b + 1 (an empty bin borrows its
    nearest filled neighbour's, so empty bins get filled) and from a fixed
    discovery grid (:func:`~ftws.maps.refine.discovery.discovery_starts`, the same whatever the curve's
    grid); round 2 also hops from each bin's best by +-``hop`` radians along
    each joint into neighbouring basins; every round restarts the
    neighbours of each bin from its new branches (in a round of few starts
    the bins up to SPREAD away on either side), so a branch spreads
    along the curve as long as it stays among the ``keep`` best and within
    2% of the best, until no branch is new or ``rounds`` is reached.  The
    result keeps the grid value and configuration wherever refinement does
    not strictly raise K as evaluated in the curve's dtype, so it never
    decreases.  ``progress``: a bar over the rounds (at most ``rounds``), whose first round compiles the SQP
    (or waits for :func:`ftws.maps.refine.sqp.optimizer_ahead` to).

    The metadata gains ``refine_wall_time_s``, ``refine_cpu_time_s`` and ``refine_compile_time_s``
    (:func:`ftws.kernel.stages.timed`), and ``wall_time_s`` becomes the grid's and the refinement's together.
    """
    times: dict = {}
    with stages.timed("refine", times):
        out = _refine_curve(curve, iterations, rounds, keep, hop, progress)
    out.metadata.update(times)
    out.metadata["wall_time_s"] = float(curve.metadata.get("wall_time_s", 0.0)) + times["refine_wall_time_s"]
    return out


def _refine_curve(curve, iterations, rounds, keep, hop, progress):
    robot, bins, joints = curve.robot, curve.bins, curve.grid.joints
    center = getattr(curve, "center", None)  # the bins measure |p - center| (None: |p|)
    lo, hi = curve.bin_edges[:-1], curve.bin_edges[1:]
    grid_q = np.array(curve.argmax_q, np.float64)
    filled = _nearest_filled(np.isfinite(curve.max_k))
    branches = Branches(robot, joints, bins, keep)
    solved = 0
    done = 0
    note(f"refine: {bins} bins by multi-start SQP; its first round compiles the optimizer (or waits for it)", progress)
    bar = progress_bar(rounds, progress, "refine (compiling)", unit="round")
    for done in range(1, rounds + 1):
        if done == 1:
            near = filled[np.clip(np.arange(bins)[:, None] + np.array([-1, 0, 1]), 0, bins - 1)]
            starts = np.concatenate([grid_q[near], discovery_starts(curve)], axis=1)  # (B, S, n)
            target, which = np.nonzero(np.isfinite(starts[..., 0]))
            starts = starts[target, which]
            if center is not None:
                # The discovery grid bins by |p|: each of its starts goes to the bin of its |p - center|.
                found = which >= near.shape[1]
                tip = np.asarray(kinematics.position(robot, starts[found], dtype=np.float64))
                away = np.linalg.norm(tip - center, axis=-1)
                target[found] = np.clip(np.searchsorted(curve.bin_edges, away, side="right") - 1, 0, bins - 1)
        else:
            # New branches of bin b restart bins b - 1 and b + 1.  (Skipping
            # neighbours that hold a nearby branch would go wrong near |p| = 0,
            # where every branch closes up on the same few configurations.)
            # Only branches near the bin's best spread: one far below it is not
            # about to matter, and would crawl along the curve a bin per round.
            competitive = branches.k >= branches.k[:, :1] - COMPETITIVE * np.abs(branches.k[:, :1])
            src, slot = np.nonzero(branches.fresh & competitive)
            # A round costs one pass of the queue's LANES lanes however few starts it has, and a new
            # branch spreads a bin per round: where lanes would idle, it restarts bins up to ``reach``
            # away at once, so that the tail of rounds a few starts each is shorter.
            reach = int(np.clip(LANES // max(1, 2 * src.size), 1, SPREAD))
            offsets = np.concatenate([-np.arange(1, reach + 1), np.arange(1, reach + 1)])
            target = (src[None, :] + offsets[:, None]).ravel()
            starts = np.tile(branches.q[src, slot], (offsets.size, 1))
            inside = (target >= 0) & (target < bins)
            target, starts = target[inside], starts[inside]
            if done == 2 and hop > 0:
                has = np.isfinite(branches.k[:, 0])
                hops = hop_starts(branches.q[:, 0], joints, hop)[has]
                target = np.concatenate([target, np.repeat(np.nonzero(has)[0], hops.shape[1])])
                starts = np.concatenate([starts, hops.reshape(-1, robot.n_joints)])
        target, starts = _distinct(target, starts)
        if target.size == 0:
            break
        q, k, _ = maximize_k(
            robot, curve.failures, starts, lo[target], hi[target], grid=curve.grid, iterations=iterations, center=center
        )
        solved += target.size
        branches.merge(target, q, k)
        bar.set_description("refine", refresh=False)
        bar.update()
        if not branches.fresh.any() and done >= 2:
            break
    bar.close()
    best_k, best_q = branches.k[:, 0], branches.q[:, 0]
    dtype = np.dtype(curve.dtype)
    found = np.isfinite(best_k)
    sigmas, k_eval, dist = evaluate_at(
        robot, np.where(found[:, None], best_q, np.nan).astype(dtype), curve.failures, dtype, center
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
        + ("|p|" if center is None else "|p - center|")
        + " in the bin",
        refine_iterations=int(iterations),
        refine_rounds=int(done),
        refine_keep=int(keep),
        refine_hop=float(hop),
        refine_discovery_points=DISCOVERY_POINTS,
        refine_discovery_sub_bins=max(DISCOVERY_SUB_BINS, -(-DISCOVERY_STARTS // bins)),
        refine_starts=int(solved),
        refine_raised_bins=int(np.sum(raised & np.isfinite(curve.max_k))),
        refine_filled_bins=int(np.sum(raised & ~np.isfinite(curve.max_k))),
    )
    return out


@functools.partial(jax.jit, static_argnames=("failures", "iterations"))
def _follow(robot, x0, lo2, hi2, scale, *, grid, failures, iterations, center=0.0):
    measures.traced("follow")

    def step(x, bounds):
        x, k, s, inside = maximize_single(
            robot, x, bounds[0], bounds[1], scale, grid=grid, failures=failures, iterations=iterations, center=center
        )
        return x, (x, k, s, inside)

    _, out = jax.lax.scan(step, x0, (lo2, hi2))
    return out


def follow_branch(
    robot,
    failures: int,
    q0,
    lower,
    upper,
    *,
    grid,
    iterations: int = ITERATIONS,
    pad_to: int | None = None,
    center=None,
):
    """Follow one local maximum of K through the distance intervals [lower_i, upper_i] in turn.

    Step i starts from step i - 1's optimum (step 0 from q0 (n,)), so the
    configuration moves continuously while it can: the branch of locally
    optimal configurations.  The distance is |p - center| (``center``: a
    point like p, length units; default None, the base origin).  Returns q
    (L, n), K (L,) (-inf where the branch left its interval) and that
    distance (L,), in float64.  ``pad_to``: run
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
        x, k, s, inside = (_follow if center is None else functools.partial(_follow, center=np.asarray(center)))(
            measures.structure_only(robot),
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

    ``distances`` (D,) in [0, reach], in the robot's length unit, from the
    curve's ``center`` when it has one (|p - center| = d).  Starts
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
        curve.robot,
        curve.failures,
        curve.argmax_q[near.ravel()],
        np.repeat(d, 3),
        np.repeat(d, 3),
        grid=curve.grid,
        center=getattr(curve, "center", None),
    )
    k, q = k.reshape(d.size, 3), q.reshape(d.size, 3, -1)
    pick = np.argmax(k, axis=1)
    return k[np.arange(d.size), pick], q[np.arange(d.size), pick]
