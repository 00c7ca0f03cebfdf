"""Where the local searches start, and which local maxima a bin keeps.

K has many local maxima on a distance shell, often of nearly equal value,
and the local optimizer (:mod:`ftws.maps.refine.sqp`) climbs only the one
whose basin holds its start.  Two things make the search find the best one
and find it whatever the curve's own grid:

- discovery starts (:func:`discovery_starts`): the best configurations of a
  fixed coarse grid, offset by half a step from the usual grids, in a few
  sub-bins of every bin, seed every curve alike;
- hops (:func:`hop_starts`): each bin's best moved by +-h radians along each
  joint, into the neighbouring basins.

A bin keeps a few distinct local maxima (branches, :class:`Branches`), best
first.  Two maxima are the same when their angles agree to DISTINCT_TOL
after wrapping to [-pi, pi) and, for a planar arm, after identifying q with
its mirror image -q (same K, same |p|).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ftws.kernel.grid import joint_grid, wrap_angle
from ftws.kinematics.robots import Planar
from ftws.maps.curve_grid import evaluate_at

KEEP = 3  # distinct local maxima kept per bin
DISTINCT_TOL = 1e-3  # radians: local maxima closer than this are one
HOP = 0.4  # radians, the hop of round 2 into neighbouring basins
DISCOVERY_SUB_BINS = 4  # sub-bins per bin of the discovery grid, at least
DISCOVERY_STARTS = 1024  # discovery starts in all, at least
DISCOVERY_POINTS = 1 << 15  # points of the discovery grid


def discovery_starts(curve, sub_bins: int | None = None, points: int = DISCOVERY_POINTS):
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
    # The points as one batch through the kernel that evaluates the curve's own bins (in its dtype, in the
    # fixed chunks of :func:`~ftws.maps.curve_grid.evaluate_at`), then binned here: a grid step of its own
    # would be a second compile as costly as the curve's.  Starts need no more precision than that.
    axes = np.meshgrid(*[aux.axis(i) for i in range(len(aux.joints))], indexing="ij")
    configs = np.broadcast_to(np.asarray(grid.fixed, np.float64), (aux.size, grid.n_joints)).copy()
    configs[:, list(aux.joints)] = np.stack([a.ravel() for a in axes], axis=-1)
    dtype = np.dtype(curve.dtype)
    _, k_configs, dist = evaluate_at(curve.robot, configs.astype(dtype), curve.failures, dtype)
    k_configs = np.where(np.isfinite(k_configs), k_configs, -np.inf)
    sub = curve.bins * sub_bins
    reach = float(curve.bin_edges[-1])
    which = np.clip(np.floor(dist * (sub / reach)), 0, sub - 1).astype(np.int64)
    # Per sub-bin the best point, ties to the lowest point number (as the grid's engine breaks them).
    order = np.lexsort((np.arange(aux.size), -k_configs, which))
    first = order[np.r_[True, np.diff(which[order]) != 0]]
    k = np.full(sub, -np.inf)
    q = np.full((sub, grid.n_joints), np.nan)
    k[which[first]], q[which[first]] = k_configs[first], configs[first]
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


class Branches:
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
            chosen: list[int] = []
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


def hop_starts(q: np.ndarray, joints, size: float) -> np.ndarray:
    """q moved by +-size along each gridded joint in turn: (B, 2 n_q, n)."""
    moves = np.zeros((2 * len(joints), q.shape[-1]))
    for i, j in enumerate(joints):
        moves[2 * i, j], moves[2 * i + 1, j] = size, -size
    return q[:, None, :] + moves[None]
