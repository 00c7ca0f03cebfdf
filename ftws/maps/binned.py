"""Max-K maps binned by tip position: what the (rho, z) map and the voxel map share in computing.

A binned max-K map keeps, per bin of a few coordinates of the tip (the
cylindrical (rho, z) of :func:`ftws.max_k_map`, the Cartesian (x, y, z) of
:func:`ftws.max_k_voxels`), the largest K_k over the grid configurations
whose tip falls in the bin and a configuration attaining it.  A map module
gives its coordinates of the tip and their ranges (``coordinates``) and the
bins' shape; the one streamed scan of the joint grid, the values at the
winning configurations, the refinement's raising of bins and the check
against a coarser grid are the same for every such map and live here.  The
result types, their regions W(tau), summaries and files are in
:mod:`ftws.results.binned`.
"""

from __future__ import annotations

import dataclasses
import time

import jax.numpy as jnp
import numpy as np

from ftws.io.provenance import provenance
from ftws.kernel import engine, measures
from ftws.kernel.grid import JointGrid
from ftws.kinematics.robots import DH
from ftws.maps.critical import cell_index
from ftws.maps.curve_grid import k_and_tip_block, sigmas_at
from ftws.maps.refine.cells import refine_boxes
from ftws.results.kinds import obtained

GRID_CHECK_TOL = 1e-6  # relative to max(1, max K): refined cells of two grids that agree this well are one value


# ------------------------------------------------------------ the scan
def _binned_kernel(replicated, chunk, *, failures, bins, coordinates):
    """K_k and the bin of every point of a grid block (a kernel of :func:`ftws.kernel.engine.scan`).

    ``coordinates(p, reach)``: the binned coordinates of the tips p (3, ...) and their ranges.
    """
    robot, reach = replicated
    dtype = reach.dtype
    k, p = k_and_tip_block(robot, chunk.block(dtype), failures, dtype)
    values, ranges = coordinates(p, reach)
    k, *values = (jnp.broadcast_to(x, chunk.shape) for x in (k, *values))
    cell = cell_index(tuple(values), ranges, bins)
    return {"k": engine.Contribution(k, cell, lambda point: chunk.points_at(point, dtype))}


def scan_bins(robot, grid: JointGrid, failures: int, bins, reach: float, coordinates, *, dtype, chunk_size: int,
              progress: bool, desc: str, name: str):  # fmt: skip
    """Per bin the best K on the grid (-inf where empty) and its configuration: ``bins``, ``bins`` + (n,).

    ``coordinates``: as for the kernel, a module-level function (it is part of the compile key);
    ``name``: the compiled step's key in ``measures.counting()``.
    """
    best = engine.scan(
        _binned_kernel,
        {"k": engine.Max(tuple(bins), np.dtype(dtype), payload=(robot.n_joints,))},
        grid,
        chunk_size,
        (robot, np.asarray(reach, dtype)),
        statics=dict(failures=failures, bins=tuple(bins), coordinates=coordinates),
        blocks=True,
        progress=progress,
        desc=desc,
        name=name,
        lapack=measures.uses_lapack(robot.task_dim),
        cpu_chunk=measures.cpu_chunk_limit(robot.task_dim),
    )["k"]
    return best.value, best.payload


def grid_maximum(robot: DH, failures, grid, bins, coordinates, dtype, chunk_size, progress, desc, name) -> dict:
    """The grid's best K per bin, evaluated at its configurations: the fields every binned map shares.

    Returns ``robot``, ``failures``, ``max_k`` (NaN where empty), ``argmax_q``, ``sigmas``,
    ``sigma_min``, ``grid``, ``dtype`` and ``metadata`` (provenance, timing, chunking).
    """
    chunk_size = int(min(chunk_size, grid.size))
    reach = robot.reach()
    start = time.perf_counter()
    unit, scale = measures.unit_robot(robot, "k", dtype)  # too small or large for dtype: run at unit reach
    with measures.precision(dtype):
        best_k, best_q = scan_bins(
            unit, grid, failures, bins, reach / scale, coordinates, dtype=dtype, chunk_size=chunk_size,
            progress=progress, desc=desc, name=name,
        )  # fmt: skip
    empty = ~np.isfinite(best_k)
    argmax_q = np.where(empty[..., None], np.nan, best_q.astype(np.float64))
    sigmas, finite, safe = sigmas_at(robot, argmax_q.reshape(-1, robot.n_joints).astype(dtype), failures, dtype)
    sigma_min = np.array(measures.singular_values(robot, safe, dtype=dtype), dtype=np.float64)[:, -1]
    sigma_min[~finite] = np.nan
    meta = provenance(dtype, time.perf_counter() - start)
    # engine.describe()'s device count would hide the provenance's list of device names.
    where = {key: value for key, value in engine.describe().items() if key != "devices"}
    meta.update(
        chunk_size=engine.chunk_size_used(chunk_size, measures.cpu_chunk_limit(robot.task_dim)),
        grid_size=grid.size,
        refined=False,
        **where,
    )
    return dict(
        robot=robot,
        failures=failures,
        max_k=sigmas.min(axis=-1).reshape(bins),  # NaN where empty
        argmax_q=argmax_q,
        sigmas=sigmas.reshape(tuple(bins) + (-1,)),
        sigma_min=sigma_min.reshape(bins),
        grid=grid,
        dtype=str(np.dtype(dtype)),
        metadata=meta,
    )


def computed(grid_map, refine_map, grid: JointGrid, key: dict, kind: type, *, refine, grid_check, progress, cache,
             overwrite):  # fmt: skip
    """The map of ``grid`` (``grid_map(grid, progress)``, a result of type ``kind``), refined
    (``refine_map(result)`` raises its bins) and checked against the refined map of a coarser grid as
    asked, from ``cache`` when it holds ``key``."""

    def compute():
        result = grid_map(grid, progress)
        if refine:
            result = refine_map(result)
            if grid_check:
                rough = grid_map(coarser_grid(grid), False)
                result = with_grid_check(result, refine_map(rough), GRID_CHECK_TOL)
        return result

    return obtained(kind, key, compute, cache=cache, overwrite=overwrite)


# ------------------------------------------------------------ refinement
def coarser_grid(grid: JointGrid) -> JointGrid:
    """The grid with half the points per gridded joint (at least 2): the grid-independence check's."""
    return dataclasses.replace(grid, resolution=tuple(max(2, r // 2) for r in grid.resolution))


def refine_bins(result, lower, upper, coordinates: str, box: str, rounds: int, iterations: int):
    """``result`` with each bin raised to the best local maximum of K found with the tip in its box.

    ``lower``, ``upper`` (bins + (d,)): each bin's box in the refinement's ``coordinates``
    (:func:`ftws.maps.refine.cells.refine_boxes`); ``box`` names them in the metadata.
    """
    start = time.perf_counter()
    q, k, solved, rounds = refine_boxes(
        result.robot, result.failures, result.grid, result.argmax_q, lower, upper, coordinates=coordinates,
        rounds=rounds, iterations=iterations,
    )  # fmt: skip
    return raise_cells(result, q, k, solved, rounds, iterations, time.perf_counter() - start, box)


def raise_cells(result, q, k, solved, rounds, iterations, seconds, box):
    """``result`` with the cells whose refined K (in its dtype) beats the grid's replaced (maps and voxels)."""
    dtype = np.dtype(result.dtype)
    n = result.robot.n_joints
    found = np.isfinite(k)
    flat_q = np.where(found[..., None], q, np.nan).reshape(-1, n)
    sigmas, _, safe = sigmas_at(result.robot, flat_q.astype(dtype), result.failures, dtype)
    k_eval = sigmas.min(axis=-1).reshape(k.shape)
    grid_k = np.where(result.reachable, result.max_k, -np.inf)
    raised = found & (k_eval > grid_k)
    sigma_min = np.array(measures.singular_values(result.robot, safe, dtype=dtype), dtype=np.float64)[:, -1]
    out = dataclasses.replace(
        result,
        max_k=np.where(raised, k_eval, result.max_k),
        argmax_q=np.where(raised[..., None], q, result.argmax_q),
        sigmas=np.where(raised[..., None], sigmas.reshape(k.shape + (-1,)), result.sigmas),
        sigma_min=np.where(raised, sigma_min.reshape(k.shape), result.sigma_min),
        grid_max_k=np.array(result.max_k),
        metadata=dict(result.metadata),
    )
    gain = (out.max_k - result.max_k)[result.reachable]
    out.metadata.update(
        refined=True,
        refine_method=f"SQP (interior-point QP, second-order correction) on max t s.t. sigma_F >= t, ({box}) "
        "in the cell, joints in the grid's ranges; starts: the cell's and its face neighbours' best",
        refine_rounds=int(rounds),
        refine_iterations=int(iterations),
        refine_starts=int(solved),
        refine_raised_cells=int(np.sum(raised & result.reachable)),
        refine_filled_cells=int(np.sum(raised & ~result.reachable)),
        refine_max_gain=float(gain.max()) if gain.size else 0.0,
        refine_wall_time_s=seconds,
    )
    return out


def with_grid_check(result, coarse, tol: float = GRID_CHECK_TOL):
    """``result`` with the refined map of a coarser grid stored beside it, and how far they agree."""
    both = result.reachable & coarse.reachable
    diff = np.abs(result.max_k - coarse.max_k)[both]
    out = dataclasses.replace(result, coarse_max_k=np.array(coarse.max_k), metadata=dict(result.metadata))
    out.metadata.update(
        grid_check_grid=coarse.grid.describe(),
        grid_check_tol=tol,
        grid_check_cells=int(both.sum()),
        grid_check_agree=int(np.sum(diff <= tol * max(1.0, float(np.nanmax(result.max_k))))),
        grid_check_max_diff=float(diff.max()) if diff.size else 0.0,
        grid_check_finer_better=int(np.sum((result.max_k - coarse.max_k)[both] > tol)),
    )
    return out
