"""The grid pass of a max-K curve: per distance bin, the best K_k on the joint grid and where.

The grid streams through a compiled step in fixed-size chunks; each step
bins its points by distance and folds the per-bin best (K, q) into a
running carry, so memory does not grow with the grid.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel import measures, sharding
from ftws.kernel.grid import JointGrid
from ftws.kernel.progress import progress_bar
from ftws.kinematics import forward as kinematics


# ------------------------------------------------------------- the kernel
def k_and_distance_block(robot, values, failures: int, dtype):
    """(K, |p|) on per-joint value arrays of broadcastable shapes (a grid block)."""
    columns, p = kinematics.jacobian_columns(robot, values)
    if robot.task_dim == 3:
        columns = measures.materialized(columns, dtype)
    k = measures.fault_tolerance_columns(columns, failures, dtype)
    dist = jnp.sqrt(functools.reduce(jnp.add, [c * c for c in p]))
    return k, dist


def bin_index(distance, reach, bins: int):
    return jnp.clip(jnp.floor(distance * (bins / reach)).astype(jnp.int32), 0, bins - 1)


def chunk_maxima(k, bins_of_points, valid, bins: int):
    """Per-bin maximum of k over one chunk (B,), and the flat index of the first point attaining it.

    k, bins_of_points and valid have one shape, any rank (a grid block keeps
    its own, so that XLA's loops over it stay vectorizable); the index is
    k.size in bins no valid point falls in.
    """
    k = jnp.where(valid, k, -jnp.inf)
    chunk_k = jnp.full((bins,), -jnp.inf, k.dtype).at[bins_of_points].max(k)
    local = jnp.arange(k.size, dtype=jnp.int32).reshape(k.shape)
    is_best = valid & (k == chunk_k[bins_of_points])
    first = jnp.full((bins,), k.size, jnp.int32).at[bins_of_points].min(jnp.where(is_best, local, k.size))
    return chunk_k, first


def fold_chunk(best_k, best_q, k, q, bins_of_points, valid, bins: int):
    """Fold one chunk's per-bin maxima into the running (best_k, best_q).

    Within a chunk ties go to the first point; across chunks to the earlier
    chunk (strict >), so the result does not depend on the chunk size.
    """
    chunk_k, first = chunk_maxima(k, bins_of_points, valid, bins)
    chunk_q = q[jnp.clip(first, 0, k.size - 1)]
    better = chunk_k > best_k
    return jnp.where(better, chunk_k, best_k), jnp.where(better[:, None], chunk_q, best_q)


def _grid_chunks(
    replicated, first_chunk, end_chunk, base_row_digits, carry, *, grid, failures, bins, chunk_size, chunks
):
    """Fold chunks first_chunk .. first_chunk + chunks - 1 (those below end_chunk) into the carry.

    A chunk is a block of the grid (:meth:`JointGrid.layout`): ``rows``
    settings of the outer joints times every setting of the inner ones.
    The carry is (best K (B,), its configuration (B, n), its chunk number
    (B,)); the number orders ties when devices' carries are merged.
    """
    measures.TRACES["grid_step"] += 1
    robot, reach = replicated
    best_k, best_q, best_chunk = carry
    dtype = best_k.dtype
    inner_axes, rows, inner_size = grid.layout(chunk_size)
    shape = (rows, inner_size)

    def evaluate(j):
        """K (invalid points -inf) and distance bin of every point of chunk first_chunk + j."""
        offsets = j * rows + jnp.arange(rows, dtype=jnp.int32)
        values, inside = grid.block_values(base_row_digits, offsets, inner_axes, dtype)
        k, dist = k_and_distance_block(robot, values, failures, dtype)
        valid = inside[:, None] & (first_chunk + j < end_chunk)
        k, dist, valid = (jnp.broadcast_to(x, shape) for x in (k, dist, valid))
        return jnp.where(valid, k, -jnp.inf), bin_index(dist, reach, bins)

    def fold(j, best, k, where):
        best_k, best_q, best_chunk = best
        chunk_k, first = chunk_maxima(k, where, k > -jnp.inf, bins)
        offsets = j * rows + jnp.arange(rows, dtype=jnp.int32)
        chunk_q = grid.block_angles(base_row_digits, offsets, jnp.clip(first, 0, k.size - 1), inner_axes, dtype)
        better = chunk_k > best_k
        return (
            jnp.where(better, chunk_k, best_k),
            jnp.where(better[:, None], chunk_q, best_q),
            jnp.where(better, first_chunk + j, best_chunk),
        )

    # Software pipelining: step j evaluates chunk j and folds chunk j - 1,
    # which it gets through the loop state.  That keeps XLA from fusing the
    # kernel into the scatters of the fold (it would then run the whole
    # kernel serially, point by point, inside the scatter loop).
    def step(j, state):
        best, k_prev, where_prev = state
        best = fold(j - 1, best, k_prev, where_prev)
        return (best,) + evaluate(j)

    k0, where0 = evaluate(0)
    best, k_last, where_last = jax.lax.fori_loop(1, chunks, step, ((best_k, best_q, best_chunk), k0, where0))
    return fold(chunks - 1, best, k_last, where_last)


def scan_grid(
    robot, grid: JointGrid, failures: int, bins: int, reach: float, *, dtype, chunk_size: int, progress: bool = True
):
    """Per-bin best K and its configuration over the whole grid: (B,), (B, n).

    Split across every device and process (:mod:`ftws.kernel.sharding`); the
    result does not depend on how.
    """
    inner_axes, rows, inner_size = grid.layout(chunk_size)
    n_rows = math.prod(grid.resolution[: len(grid.resolution) - inner_axes])
    n_chunks = math.ceil(n_rows / rows)
    carry = (np.full((bins,), -np.inf, dtype), np.zeros((bins, robot.n_joints), dtype), np.full((bins,), -1, np.int32))
    statics = dict(grid=grid, failures=failures, bins=bins, chunk_size=chunk_size)
    with progress_bar(n_chunks, progress, f"max-K k={failures}") as bar:
        best_k, best_q, best_chunk = sharding.scan_chunks(
            _grid_chunks,
            statics,
            (robot, np.asarray(reach, dtype)),
            carry,
            n_chunks,
            rows * inner_size,
            lambda first: (grid.row_digits(first * rows, inner_axes),),
            progress=bar,
        )
    best_k, best_q = sharding.best_per_bin(best_k, best_chunk, best_q)
    return best_k, best_q


# Jitted: run eagerly, the vmapped DH chain dispatches op by op (~0.1 s a call).
_distance = jax.jit(kinematics.distance)


def evaluate_at(robot, q, failures, dtype):
    """sigmas (B, C), K (B,) and |p| (B,) at configurations (B, n); NaN rows stay NaN."""
    finite = np.all(np.isfinite(q), axis=-1)
    safe = np.where(finite[:, None], q, 0.0)
    sigmas = np.array(measures.reduced_sigmas(robot, safe, failures, dtype=dtype), dtype=np.float64)
    with measures.precision(dtype):
        dist = np.array(_distance(robot, jnp.asarray(safe, dtype)), dtype=np.float64)
    sigmas[~finite] = np.nan
    dist[~finite] = np.nan
    k = sigmas.min(axis=-1)  # NaN rows (empty bins) stay NaN
    return sigmas, k, dist
