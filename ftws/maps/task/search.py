"""The fault-tolerant trajectory and its joint intervals on a task map: the search, exact postures, bisection.

The search is a dynamic program over alpha through cells of positive margin
(:mod:`ftws.maps.task`, "Trajectory search"); the trajectory's postures are
then solved exactly at its beta, and the acceptable run of beta around it at
every path point gives the joint intervals ("Intervals").
"""

from __future__ import annotations

from typing import cast

import jax.numpy as jnp
import numpy as np

from ftws.kernel import measures
from ftws.kernel.grid import wrap_angle
from ftws.kinematics.robots import Planar
from ftws.maps.task.closed_form import cells_3r
from ftws.maps.task.continuation import continuation_state
from ftws.results.task import TaskFaultTolerance


def _shifted(values, offsets):
    """(len(offsets), B): values[b - d] for each offset d (beta is periodic)."""
    return np.stack([np.roll(values, d) for d in offsets])


def _bottleneck(score, offsets):
    """Largest achievable smallest margin per end cell, and the first path index the front does not reach."""
    value = np.where(score[0] > 0, score[0], -np.inf)
    if not np.isfinite(value).any():
        return value, 0
    for i in range(1, score.shape[0]):
        value = np.where(score[i] > 0, np.minimum(_shifted(value, offsets).max(axis=0), score[i]), -np.inf)
        if not np.isfinite(value).any():
            return value, i
    return value, None


def _widest(score, floor, offsets):
    """Among trajectories through cells with score >= floor, the one with the largest sum: beta indices (A,)."""
    allowed = score >= floor
    total = np.where(allowed[0], score[0], -np.inf)
    back = np.zeros(score.shape, dtype=np.int64)
    columns = np.arange(score.shape[1])
    for i in range(1, score.shape[0]):
        candidates = _shifted(total, offsets)
        pick = np.argmax(candidates, axis=0)
        back[i] = (columns - np.asarray(offsets)[pick]) % score.shape[1]
        total = np.where(allowed[i], candidates[pick, columns] + score[i], -np.inf)
    cells = np.empty(score.shape[0], dtype=np.int64)
    cells[-1] = int(np.argmax(total))
    for i in range(score.shape[0] - 1, 0, -1):
        cells[i - 1] = back[i, cells[i]]
    return cells


def search_trajectory(margin, max_step: int):
    """The trajectory search on the (S, A, B, n) margins (module doc).

    Returns (sheet, beta cells (A,), bottleneck, failure index, blocked index); sheet None when no
    trajectory exists, the indices None when not applicable.
    """
    score = np.nan_to_num(np.min(margin, axis=-1), nan=-np.inf)  # (S, A, B)
    offsets = list(range(-max_step, max_step + 1))
    blocked = [i for i in range(score.shape[1]) if not (score[:, i] > 0).any()]
    best, reached = None, -1
    for s in range(score.shape[0]):
        value, dead = _bottleneck(score[s], offsets)
        if dead is None and np.isfinite(value).any():
            if best is None or value.max() > best[1]:
                best = (s, float(value.max()))
        elif dead is not None:
            reached = max(reached, dead)
    if best is None:
        return None, None, None, (0 if reached < 0 else reached), (blocked[0] if blocked else None)
    s, floor = best
    return s, _widest(score[s], floor, offsets), floor, None, (blocked[0] if blocked else None)


def cell_state(result: TaskFaultTolerance, sheet: int, index, beta):
    """(theta (N, n), margin (N, n)) at path indices ``index`` (N,) and any angles ``beta`` (N,) on a sheet.

    The closed form evaluates exactly; continuation starts Newton from the nearest grid cell's posture
    and follows the locked arms again.
    """
    index = np.asarray(index, dtype=np.int64)
    beta = np.asarray(beta, dtype=np.float64)
    count, block = index.shape[0], result.alpha.shape[0]
    if count % block:  # batches padded to whole multiples of A: one compiled shape for every caller
        pad = block - count % block
        theta, margin = cell_state(result, sheet, np.pad(index, (0, pad)), np.pad(beta, (0, pad)))
        return theta[:count], margin[:count]
    with measures.precision(np.float64):
        if result.method == "closed_form":
            theta, margin, _, ok = cells_3r(
                jnp.asarray(cast(Planar, result.robot).lengths),
                jnp.asarray(result.path),
                jnp.full(index.shape, float(sheet)),
                jnp.asarray(index),
                jnp.asarray(beta),
            )
            theta, margin = np.array(theta), np.array(margin)
            theta[~np.asarray(ok)] = np.nan
            margin[~np.isfinite(margin)] = np.nan
            return theta, margin
        return continuation_state(result, sheet, index, beta)


def refined_trajectory(result: TaskFaultTolerance, cells_b) -> tuple[np.ndarray, np.ndarray]:
    """beta(alpha) (A,) and the exact postures (A, n) of the trajectory through grid cells ``cells_b``."""
    sheet = cast(int, result.sheet)
    step = 2 * np.pi / result.beta.shape[0]
    grid_beta = np.unwrap(result.beta[cells_b])
    index = np.arange(result.alpha.shape[0])
    width = result.max_step
    padded = np.pad(grid_beta, width, mode="edge")
    smooth = np.convolve(padded, np.ones(2 * width + 1) / (2 * width + 1), mode="valid")
    # Smoothing must not leave the cells the search chose by more than their width, nor the acceptable set.
    smooth = np.clip(smooth, grid_beta - step, grid_beta + step)
    theta_s, margin_s = cell_state(result, sheet, index, wrap_angle(smooth))
    theta_g, _ = cell_state(result, sheet, index, wrap_angle(grid_beta))
    keep = np.all(margin_s > 0, axis=-1) & np.isfinite(theta_s).all(-1)
    beta = np.where(keep, smooth, grid_beta)
    theta = np.where(keep[:, None], theta_s, theta_g)
    return wrap_angle(beta), theta


def _bisect(result, sheet, index, inside, outside, steps=40):
    """The boundary of the acceptable set between angles ``inside`` (acceptable) and ``outside`` (A,)."""
    for _ in range(steps):
        middle = 0.5 * (inside + outside)
        _, margin = cell_state(result, sheet, index, wrap_angle(middle))
        ok = np.all(margin > 0, axis=-1)
        inside, outside = np.where(ok, middle, inside), np.where(ok, outside, middle)
    return inside


def joint_intervals(result: TaskFaultTolerance, cells_b) -> np.ndarray:
    """(A, n, 2): per path point and joint, theta_j's range over the acceptable run of beta around the trajectory."""
    sheet, n_beta = cast(int, result.sheet), result.beta.shape[0]
    acceptable = result.acceptable[sheet]  # (A, B)
    step = 2 * np.pi / n_beta
    n_path, n = acceptable.shape[0], result.robot.n_joints
    lo_cell, hi_cell, whole = np.zeros(n_path, np.int64), np.zeros(n_path, np.int64), np.zeros(n_path, bool)
    for i in range(n_path):
        row, b = acceptable[i], int(cells_b[i])
        if row.all():
            whole[i] = True
            continue
        lo = 0
        while row[(b - lo - 1) % n_beta]:
            lo += 1
        hi = 0
        while row[(b + hi + 1) % n_beta]:
            hi += 1
        lo_cell[i], hi_cell[i] = b - lo, b + hi
    index = np.arange(n_path)
    base = result.beta[0]
    lo_beta = _bisect(result, sheet, index, base + lo_cell * step, base + (lo_cell - 1) * step)
    hi_beta = _bisect(result, sheet, index, base + hi_cell * step, base + (hi_cell + 1) * step)
    reference = cast(np.ndarray, result.trajectory)
    out = np.empty((n_path, n, 2))
    for i in range(n_path):
        if whole[i]:
            thetas = result.theta[sheet, i]
        else:
            run = np.arange(lo_cell[i], hi_cell[i] + 1) % n_beta
            ends, _ = cell_state(result, sheet, np.array([i, i]), np.array([lo_beta[i], hi_beta[i]]))
            thetas = np.concatenate([result.theta[sheet, i, run], ends])
        thetas = thetas[np.isfinite(thetas).all(-1)]
        offsets = wrap_angle(thetas - reference[i])
        out[i, :, 0] = reference[i] + offsets.min(axis=0)
        out[i, :, 1] = reference[i] + np.minimum(offsets.max(axis=0), offsets.min(axis=0) + 2 * np.pi)
    return out
