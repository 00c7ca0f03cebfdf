"""The grid pass of a max-K curve: per distance bin, the best K_k on the joint grid and where.

The kernel evaluates K and |p| on a block of the joint grid and bins its
points by distance; the streaming engine (:mod:`ftws.kernel.engine`) folds
the per-bin best (K, q) into a running carry, so memory does not grow with
the grid.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel import engine, measures
from ftws.kernel.grid import JointGrid
from ftws.kinematics import forward as kinematics


# ------------------------------------------------------------- the kernel
def k_and_tip_block(robot, values, failures: int, dtype):
    """(K, tip position as a list of coordinate arrays) on per-joint value arrays of broadcastable shapes."""
    return measures.fault_tolerance_and_tip(robot, values, failures, dtype)


def k_and_distance_block(robot, values, failures: int, dtype, center=None):
    """(K, |p - center|) on per-joint value arrays of broadcastable shapes (a grid block); center None: the base."""
    k, p = k_and_tip_block(robot, values, failures, dtype)
    if center is not None:
        p = [c - center[i] for i, c in enumerate(p)]
    return k, jnp.sqrt(functools.reduce(jnp.add, [c * c for c in p]))


def bin_index(distance, reach, bins: int):
    return jnp.clip(jnp.floor(distance * (bins / reach)).astype(jnp.int32), 0, bins - 1)


def _max_k_kernel(replicated, chunk, *, failures, bins):
    """K and distance bin of every point of a grid block (a kernel of :func:`ftws.kernel.engine.scan`)."""
    # (robot, reach) measures from the base, (robot, reach, center) from a point.
    robot, reach, *center = replicated
    dtype = reach.dtype
    k, dist = k_and_distance_block(robot, chunk.block(dtype), failures, dtype, center[0] if center else None)
    k, dist = (jnp.broadcast_to(x, chunk.shape) for x in (k, dist))
    return {"k": engine.Contribution(k, bin_index(dist, reach, bins), lambda point: chunk.points_at(point, dtype))}


def scan_grid(
    robot,
    grid: JointGrid,
    failures: int,
    bins: int,
    reach: float,
    *,
    dtype,
    chunk_size: int,
    progress: bool = True,
    center=None,
):
    """Per-bin best K and its configuration over the whole grid: (B,), (B, n).

    The bins cover distances |p - center| in [0, reach] (``center`` None: |p|).

    The carry is one per-bin maximum with the configuration attaining it; the
    engine (:mod:`ftws.kernel.engine`) splits the grid across every device and
    process, and the result does not depend on how.
    """
    best = engine.scan(
        _max_k_kernel,
        {"k": engine.Max((bins,), np.dtype(dtype), payload=(robot.n_joints,))},
        grid,
        chunk_size,
        (robot, np.asarray(reach, dtype)) + (() if center is None else (np.asarray(center, dtype),)),
        statics=dict(failures=failures, bins=bins),
        blocks=True,
        progress=progress,
        desc=f"max-K k={failures}",
        name="grid_step",
        lapack=measures.uses_lapack(robot.task_dim),
        cpu_chunk=measures.cpu_chunk_limit(robot.task_dim),
    )["k"]
    return best.value, best.payload


# Jitted: run eagerly, the vmapped DH chain dispatches op by op (~0.1 s a call).
_distance = jax.jit(kinematics.distance)
_position = jax.jit(kinematics.position)


EVALUATE_CHUNK = 4096  # configurations per compiled call of :func:`sigmas_at` and :func:`evaluate_at`


def _in_fixed_chunks(fn, safe):
    """``fn`` over rows of ``safe`` (B, n) in padded chunks of EVALUATE_CHUNK rows, concatenated: one compiled
    program serves every batch size (a curve's bins, the refinement's discovery grid, the refined curve)."""
    count = safe.shape[0]
    padded = max(1, -(-count // EVALUATE_CHUNK)) * EVALUATE_CHUNK
    full = np.zeros((padded,) + safe.shape[1:], safe.dtype)
    full[:count] = safe
    parts = [np.asarray(fn(full[i : i + EVALUATE_CHUNK])) for i in range(0, padded, EVALUATE_CHUNK)]
    return np.concatenate(parts)[:count]


def sigmas_at(robot, q, failures, dtype):
    """^F sigma_m (B, C) in ``dtype`` at configurations (B, n), as float64; NaN rows (empty bins) stay NaN."""
    finite = np.all(np.isfinite(q), axis=-1)
    safe = np.where(finite[:, None], q, 0.0)
    sigmas = _in_fixed_chunks(lambda part: measures.reduced_sigmas(robot, part, failures, dtype=dtype), safe)
    sigmas = np.array(sigmas, dtype=np.float64)
    sigmas[~finite] = np.nan
    return sigmas, finite, safe


def evaluate_at(robot, q, failures, dtype, center=None):
    """sigmas (B, C), K (B,) and |p - center| (B,) (center None: |p|) at configurations (B, n); NaN rows stay NaN."""
    sigmas, finite, safe = sigmas_at(robot, q, failures, dtype)
    robot = measures.structure_only(robot)  # another arm of the same structure: no new trace
    with measures.precision(dtype):
        if center is None:
            dist = _in_fixed_chunks(lambda part: _distance(robot, jnp.asarray(part, dtype)), safe)
        else:
            tip = _in_fixed_chunks(lambda part: _position(robot, jnp.asarray(part, dtype)), safe)
            dist = np.linalg.norm(np.asarray(tip, np.float64) - np.asarray(center, np.float64), axis=-1)
    dist = np.array(dist, dtype=np.float64)
    dist[~finite] = np.nan
    k = sigmas.min(axis=-1)  # NaN rows (empty bins) stay NaN
    return sigmas, k, dist
