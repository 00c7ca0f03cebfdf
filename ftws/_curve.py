"""max-K versus distance (SPEC §3): M_k(d) = max { K_k(q) : |p(q)| = d }.

The grid streams through a compiled step in fixed-size chunks; each step
bins its points by distance and folds the per-bin best (K, q) into a
running carry, so memory does not grow with the grid.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

from . import _kinematics as kinematics, _measures as measures, _sharding as sharding
from ._catalog import CatalogEntry, resolve
from ._grid import JointGrid, joint_grid
from ._robots import check_failures

DEFAULT_CHUNK = 1 << 15


@dataclasses.dataclass
class MaxKCurve:
    """A max-K curve over ``bins`` distance bins of equal width on [0, reach].

    Per bin: ``max_k`` (NaN where no grid point falls in the bin), the
    configuration ``argmax_q`` (all n angles) attaining it, its exact
    distance ``argmax_distance``, and ``sigmas``, the per-failure-set
    sigma_min at ``argmax_q`` (columns in ``failure_sets`` order).
    ``max_k`` is K evaluated at ``argmax_q``, not a separate estimate.
    """

    robot: object
    failures: int
    bin_edges: np.ndarray  # (B + 1,)
    max_k: np.ndarray  # (B,)
    argmax_q: np.ndarray  # (B, n)
    argmax_distance: np.ndarray  # (B,)
    sigmas: np.ndarray  # (B, C)
    grid: JointGrid
    dtype: str
    metadata: dict = dataclasses.field(default_factory=dict)
    k_opt: float | None = None  # the design's optimal K, when known
    name: str | None = None  # catalog name, when it has one

    @property
    def bins(self) -> int:
        return self.max_k.shape[0]

    @property
    def distance(self) -> np.ndarray:
        """Bin centres."""
        return 0.5 * (self.bin_edges[:-1] + self.bin_edges[1:])

    @property
    def failure_sets(self) -> tuple[tuple[int, ...], ...]:
        return measures.failure_sets(self.robot.n_joints, self.failures)

    @property
    def critical_failure(self) -> np.ndarray:
        """Index into ``failure_sets`` of the set attaining K per bin (-1 where empty)."""
        valid = np.isfinite(self.max_k)
        out = np.full(self.bins, -1)
        out[valid] = np.argmin(self.sigmas[valid], axis=1)
        return out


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


def _grid_chunks(replicated, first_chunk, end_chunk, base_row_digits, carry, *, grid, failures, bins, chunk_size,
                 chunks):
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
        return (jnp.where(better, chunk_k, best_k), jnp.where(better[:, None], chunk_q, best_q),
                jnp.where(better, first_chunk + j, best_chunk))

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


def _progress(total, enabled, desc):
    import sys

    from tqdm.auto import tqdm

    # delay: the bar appears only on runs that take more than a few seconds;
    # off a terminal (logs, CI) it redraws rarely so as not to flood them.
    interactive = sys.stderr.isatty()
    return tqdm(total=total, disable=not enabled, delay=2.0, desc=desc, unit="chunk", leave=False,
                mininterval=0.1 if interactive else 30.0)


def scan_grid(robot, grid: JointGrid, failures: int, bins: int, reach: float, *, dtype, chunk_size: int,
              progress: bool = True):
    """Per-bin best K and its configuration over the whole grid: (B,), (B, n).

    Split across every device and process (:mod:`ftws._sharding`); the
    result does not depend on how.
    """
    inner_axes, rows, inner_size = grid.layout(chunk_size)
    n_rows = math.prod(grid.resolution[:len(grid.resolution) - inner_axes])
    n_chunks = math.ceil(n_rows / rows)
    carry = (np.full((bins,), -np.inf, dtype), np.zeros((bins, robot.n_joints), dtype), np.full((bins,), -1, np.int32))
    statics = dict(grid=grid, failures=failures, bins=bins, chunk_size=chunk_size)
    with _progress(n_chunks, progress, f"max-K k={failures}") as bar:
        best_k, best_q, best_chunk = sharding.scan_chunks(
            _grid_chunks, statics, (robot, np.asarray(reach, dtype)), carry, n_chunks, rows * inner_size,
            lambda first: (grid.row_digits(first * rows, inner_axes),), progress=bar)
    best_k, best_q = sharding.best_per_bin(best_k, best_chunk, best_q)
    return best_k, best_q


def provenance(dtype, wall_time: float) -> dict:
    from . import __version__

    return {"ftws_version": __version__, "jax_version": jax.__version__, "numpy_version": np.__version__,
            "devices": [str(d) for d in jax.devices()], "backend": jax.default_backend(),
            "processes": jax.process_count(),
            "dtype": str(np.dtype(dtype)), "wall_time_s": wall_time,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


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


def max_k_curve(robot, failures: int | None = None, resolution=None, bins: int = 400, *, ranges=None,
                refine: bool = False, dtype=None, chunk_size: int = DEFAULT_CHUNK, progress: bool = True,
                k_opt: float | None = None, name: str | None = None, cache=None,
                overwrite: bool = False) -> MaxKCurve:
    """The max-K-versus-distance curve of ``robot`` on a regular joint grid.

    ``resolution`` points per gridded joint (an int, or one per joint; by
    default :func:`default_resolution`, 256 for up to three gridded joints and
    fewer beyond, so that the grid stays near 2**24 points), the first joint dropped when K and |p| do not depend on it; ``ranges`` joint
    limits (see :func:`ftws.joint_grid`).  The grid alone gives a lower bound
    of the true envelope M_k(d); ``refine=True`` raises it by local
    optimization from the best grid configurations.

    ``robot`` may be a catalog entry (``ftws.catalog[name]``), or anything
    :func:`ftws.resolve` accepts (a catalog name, ``"planar:1,0.8,0.5"``, a
    robot file); for an entry
    ``failures``, ``k_opt`` and ``name`` default to the entry's.
    ``failures`` defaults to 1 otherwise.

    ``cache``: an HDF5 path.  When it holds the result of this same request
    it is loaded instead of computed (``overwrite=True`` recomputes); else
    the result is computed and written there.
    """
    if isinstance(robot, (str, os.PathLike)):
        robot = resolve(robot)
    if isinstance(robot, CatalogEntry):
        entry, robot = robot, robot.robot
        failures = entry.failures if failures is None else failures
        if failures == entry.failures and k_opt is None:
            k_opt = entry.k_opt
        name = entry.name if name is None else name
    failures = check_failures(robot, 1 if failures is None else failures)
    if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 1:
        raise ValueError(f"bins must be an integer >= 1, got {bins!r}")
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    dtype = measures._dtype_for(dtype)
    if resolution is None:
        resolution = default_resolution(robot)
    grid = joint_grid(robot, resolution, ranges)
    request = curve_request(robot, failures, grid, int(bins), dtype, bool(refine))

    def compute() -> MaxKCurve:
        curve = _grid_curve(robot, failures, grid, int(bins), dtype, chunk_size, progress, k_opt, name)
        curve.metadata["request"] = request
        if refine:
            from ._refine import refine_curve

            curve = refine_curve(curve)
        return curve

    if cache is None:
        return compute()
    from ._results import cached

    return cached(cache, request, compute, overwrite=overwrite)


def default_resolution(robot, target_points: int = 1 << 24, cap: int = 256) -> int:
    """Points per gridded joint for a grid of about ``target_points`` (at most ``cap``)."""
    gridded = robot.n_joints - (1 if robot.free_first_joint else 0)
    return max(2, min(cap, int(round(target_points ** (1 / max(gridded, 1))))))


def curve_request(robot, failures, grid, bins, dtype, refine) -> dict:
    """Everything that determines a curve's values: the cache key of its file."""
    return {"kind": "max_k_curve", "robot": robot.describe(), "failures": failures, "grid": grid.describe(),
            "bins": bins, "dtype": str(np.dtype(dtype)), "refine": refine}


def _grid_curve(robot, failures, grid, bins, dtype, chunk_size, progress, k_opt, name) -> MaxKCurve:
    chunk_size = int(min(chunk_size, grid.size))
    reach = robot.reach()
    start = time.perf_counter()
    with measures.precision(dtype):
        best_k, best_q = scan_grid(robot, grid, failures, bins, reach, dtype=dtype,
                                   chunk_size=chunk_size, progress=progress)
    empty = ~np.isfinite(best_k)
    argmax_q = np.where(empty[:, None], np.nan, best_q.astype(np.float64))
    sigmas, k, dist = evaluate_at(robot, argmax_q.astype(dtype), failures, dtype)
    meta = provenance(dtype, time.perf_counter() - start)
    meta.update(chunk_size=chunk_size, refined=False)
    return MaxKCurve(robot=robot, failures=failures, bin_edges=np.linspace(0.0, reach, bins + 1),
                     max_k=k, argmax_q=argmax_q, argmax_distance=dist, sigmas=sigmas, grid=grid,
                     dtype=str(np.dtype(dtype)), metadata=meta, k_opt=k_opt, name=name)
