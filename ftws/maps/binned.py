"""Max-K maps binned by tip position: what the (rho, z) map and the voxel map share.

A binned max-K map keeps, per bin of a few coordinates of the tip (the
cylindrical (rho, z) of :func:`ftws.max_k_map`, the Cartesian (x, y, z) of
:func:`ftws.max_k_voxels`), the largest K_k over the grid configurations
whose tip falls in the bin and a configuration attaining it.  A map module
gives its coordinates of the tip and their ranges (``coordinates``) and the
bins' shape; the one streamed scan of the joint grid, the values at the
winning configurations, the refinement's raising of bins and the check
against a coarser grid, the regions W(tau), the summary's common lines and
the HDF5 arrays are the same for every such map and live here.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import NamedTuple

import h5py
import jax
import jax.numpy as jnp
import numpy as np

from ftws.io import hdf5
from ftws.io.cache import cached
from ftws.io.hdf5 import dataset_reader, read_attrs, write_dataset, write_inputs
from ftws.io.provenance import provenance
from ftws.kernel import engine, measures
from ftws.kernel.grid import JointGrid, grid_from_description
from ftws.kernel.measures import failure_label
from ftws.kinematics import forward as kinematics
from ftws.kinematics.robots import DH, robot_from_description
from ftws.maps.critical import cell_index
from ftws.maps.curve_grid import k_and_tip_block, sigmas_at
from ftws.maps.refine.cells import refine_boxes
from ftws.maps.request import finite_number

GRID_CHECK_TOL = 1e-6  # relative to max(1, max K): refined cells of two grids that agree this well are one value
LENGTH = "length unit of the robot"
SIGMA = "length unit of the robot per radian"


class Region(NamedTuple):
    """W(tau) = { cells with M_k >= tau }: ``mask`` (cells, bool), ``volume`` (length^3) and ``fraction``
    (its volume over the reachable cells' volume; NaN when nothing is reached)."""

    tau: float
    mask: np.ndarray
    volume: float
    fraction: float


def region_of(max_k: np.ndarray, volumes: np.ndarray, tau) -> Region:
    """W(tau) of a map whose cells have ``volumes``; empty cells (NaN) belong to no region."""
    tau = finite_number("tau", tau, at_least=0)
    reachable = np.isfinite(max_k)
    mask = reachable & (np.where(reachable, max_k, -np.inf) >= tau)
    total = float(np.sum(volumes[reachable]))
    volume = float(np.sum(volumes[mask]))
    return Region(tau, mask, volume, volume / total if total > 0 else float("nan"))


def critical_failure(sigmas: np.ndarray, reachable: np.ndarray) -> np.ndarray:
    """Per bin the index of the failure set with the smallest sigma (the one attaining K), -1 where empty."""
    out = np.full(reachable.shape, -1)
    out[reachable] = np.argmin(sigmas[reachable], axis=-1)
    return out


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
    ``name``: the compiled step's key in ``measures.TRACES``.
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


def computed(grid_map, refine_map, grid: JointGrid, key: dict, kind, *, refine, grid_check, progress, cache,
             overwrite):  # fmt: skip
    """The map of ``grid`` (``grid_map(grid, progress)``), refined (``refine_map(result)`` raises its bins)
    and checked against the refined map of a coarser grid as asked, from ``cache`` when it holds ``key``."""

    def compute():
        result = grid_map(grid, progress)
        if refine:
            result = refine_map(result)
            if grid_check:
                rough = grid_map(coarser_grid(grid), False)
                result = with_grid_check(result, refine_map(rough), GRID_CHECK_TOL)
        result.metadata["request"] = key
        return result

    if cache is None:
        return compute()
    return cached(cache, key, compute, kind, overwrite=overwrite)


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


# Jitted: run eagerly, the vmapped DH chain dispatches op by op.
_position = jax.jit(kinematics.position)


def tip_position(robot, q, dtype=np.float64) -> np.ndarray:
    """The tip (..., 3) at configurations q (..., n), evaluated in ``dtype``, as float64; NaN rows stay NaN."""
    q = np.asarray(q, dtype=np.float64)
    finite = np.all(np.isfinite(q), axis=-1)
    with measures.precision(dtype):
        p = np.array(_position(robot, jnp.asarray(np.where(finite[..., None], q, 0.0), dtype)), dtype=np.float64)
    p[~finite] = np.nan
    return p


# ------------------------------------------------------------ summary
def summary_lines(result, first: tuple[str, str], word: str, where) -> list[tuple[str, str]]:
    """The summary of a binned map: ``first`` (its bins), the best K, ``where(index)`` it is (index of
    the best bin), at which q and which failure set is critical, the regions W(tau) and the refinement."""
    lines = [first]
    if not result.reachable.any():
        return lines + [("max K", f"none: no {word} holds a grid point")]
    index = np.unravel_index(int(np.nanargmax(result.max_k)), result.bins)
    best = float(result.max_k[index])
    lines.append(
        (
            "max K",
            f"{best:.6g} at {where(index)}, critical "
            f"{failure_label(result.failure_sets[result.critical_failure[index]])}",
        )
    )
    lines.append(kinematics.configuration_text(result.robot, result.argmax_q[index]))
    if result.k_opt is not None:
        lines.append(("K_opt", f"{result.k_opt:.6g} (max K / K_opt = {best / result.k_opt:.6f})"))
    return lines + region_lines(result) + refine_lines(result)


def refine_lines(result) -> list[tuple[str, str]]:
    """Summary lines of a refined map (cells or voxels): what refinement did, and the grid check."""
    meta = result.metadata
    if not meta.get("refined"):
        return []
    lines = [
        (
            "refined",
            f"{meta['refine_raised_cells']} cells raised (by up to {meta['refine_max_gain']:.3g}), "
            f"{meta['refine_filled_cells']} filled, {meta['refine_starts']:,} starts",
        )
    ]
    if "grid_check_cells" in meta:
        coarse = "x".join(str(r) for r in meta["grid_check_grid"]["resolution"])
        lines.append(
            (
                "grid check",
                f"refined from grid {coarse}: {meta['grid_check_agree']} of {meta['grid_check_cells']} cells agree "
                f"to {meta['grid_check_tol']:g} (max diff {meta['grid_check_max_diff']:.3g}, "
                f"finer grid higher in {meta['grid_check_finer_better']})",
            )
        )
    return lines


def region_lines(result) -> list[tuple[str, str]]:
    """W(tau) for tau = 0.9 max K and K_opt (when known): cells, volume and share of the reachable volume."""
    if not result.reachable.any():
        return []
    best = float(np.nanmax(result.max_k))
    taus = [("W(0.9 max K)", 0.9 * best)]
    if result.k_opt is not None:
        taus.append(("W(K_opt)", float(result.k_opt)))
    lines = []
    for label, tau in taus:
        w = result.region(tau)
        lines.append(
            (
                label,
                f"tau = {tau:.4g}: {int(w.mask.sum())} of {int(result.reachable.sum())} reached cells, volume "
                f"{w.volume:.4g} ({100 * w.fraction:.3g}% of the reachable volume)",
            )
        )
    return lines


# ------------------------------------------------------------------ HDF5
def write_scales(root: h5py.Group, scales: dict) -> dict:
    """Dimension scales ``{name: (values, description, units)}``: datasets that name an axis.

    Tools that read netCDF-like HDF5 (xarray with h5netcdf) see every array
    with named dimensions, the scales as its coordinates and ``units``.
    """
    out = {}
    for label, (values, description, units) in scales.items():
        ds = write_dataset(root, label, values, description)
        if units is not None:
            ds.attrs["units"] = units
        ds.make_scale(label)
        out[label] = ds
    return out


def write_labelled(root: h5py.Group, scales: dict, name, data, description, units, dims) -> h5py.Dataset:
    """A dataset whose axes are the named ``dims`` (keys of ``scales``), with ``units`` when given."""
    ds = write_dataset(root, name, data, description)
    if units is not None:
        ds.attrs["units"] = units
    for axis, label in enumerate(dims):
        ds.dims[axis].attach_scale(scales[label])
        ds.dims[axis].label = label
    return ds


def failure_scales(result) -> dict:
    """The scales of the joint, failure-set and failure axes of a map's arrays."""
    n, k = result.robot.n_joints, result.failures
    return {
        "joint": (np.arange(1, n + 1), "joint number (1-based), the last axis of argmax_q, (n,)", None),
        "failure_set": (
            np.arange(len(result.failure_sets)),
            "index of a failure set in failure_sets (itertools.combinations order), (C,)",
            None,
        ),
        "failure": (np.arange(k), "position of a joint within a failure set, (k,)", None),
    }


def write_failure_sets(root, scales, result) -> None:
    write_labelled(
        root,
        scales,
        "failure_sets",
        np.asarray(result.failure_sets, dtype=np.int64).reshape(-1, result.failures),
        "the C(n, k) failure sets, 0-based joint indices, in itertools.combinations order, (C, k)",
        None,
        ("failure_set", "failure"),
    )


def write_binned(root: h5py.Group, result, bins_key: str, bin_scales: dict, dims: tuple, text: dict) -> None:
    """A binned map under ``root``: its inputs (the bins' shape under ``bins_key``), the scales of the bin
    axes ``dims`` (``bin_scales``, as for :func:`write_scales`) and of the failure axes, and its arrays.

    ``text`` words the descriptions: ``bin`` (cell, voxel), ``shape`` (the bins' axes, "B_rho, B_z"),
    ``max_k`` (the whole description of max_k) and ``joints`` (which joints argmax_q holds).
    """
    write_inputs(
        root,
        result.robot,
        {
            "task_dim": result.robot.task_dim,
            "failures": result.failures,
            "grid": result.grid.describe(),
            "grid_size": result.grid.size,
            bins_key: list(result.bins),
            "dtype": result.dtype,
            "name": result.name,
            "k_opt": result.k_opt,
        },
    )
    scales = write_scales(root, {**bin_scales, **failure_scales(result)})
    put = functools.partial(write_labelled, root, scales)
    shape = text["shape"]
    put("max_k", result.max_k, text["max_k"], SIGMA, dims)
    put(
        "argmax_q",
        result.argmax_q,
        f"the configuration ({text['joints']}) attaining max_k, NaN where empty, ({shape}, n)",
        "rad",
        dims + ("joint",),
    )
    put(
        "sigmas",
        result.sigmas,
        f"^F sigma_m at argmax_q for every failure set F (last axis in failure_sets order), ({shape}, C)",
        SIGMA,
        dims + ("failure_set",),
    )
    put("sigma_min", result.sigma_min, f"sigma_m of the intact Jacobian at argmax_q, ({shape})", SIGMA, dims)
    put(
        "reachable",
        result.reachable,
        f"some configuration found has its tip in the {text['bin']}, ({shape})",
        None,
        dims,
    )
    if result.grid_max_k is not None:
        put("grid_max_k", result.grid_max_k, f"max_k on the grid, before refinement, ({shape})", SIGMA, dims)
    if result.coarse_max_k is not None:
        put(
            "coarse_max_k",
            result.coarse_max_k,
            f"max_k refined from the grid of half the resolution (the grid check), ({shape})",
            SIGMA,
            dims,
        )
    write_failure_sets(root, scales, result)


def optional_array(root: h5py.Group, name: str):
    return np.asarray(root[name][()]) if name in root else None


def read_binned(root: h5py.Group, metadata: dict, edges: tuple[str, ...]) -> dict:
    """The fields of a binned map written by :func:`write_binned`, with the bin ``edges`` arrays named.

    Raises :class:`ftws.io.hdf5.CorruptResultError` where max_k is not the minimum of sigmas.
    """
    inputs = read_attrs(root["inputs"])
    array = dataset_reader(root)
    fields = dict(
        robot=robot_from_description(inputs["robot"]),
        failures=int(inputs["failures"]),
        **{name: array(name) for name in edges},
        max_k=array("max_k"),
        argmax_q=array("argmax_q"),
        sigmas=array("sigmas"),
        sigma_min=array("sigma_min"),
        grid=grid_from_description(inputs["grid"]),
        dtype=str(inputs["dtype"]),
        metadata=metadata,
        k_opt=inputs["k_opt"],
        name=inputs["name"],
        grid_max_k=optional_array(root, "grid_max_k"),
        coarse_max_k=optional_array(root, "coarse_max_k"),
    )
    if not np.array_equal(fields["sigmas"].min(axis=-1), fields["max_k"], equal_nan=True):
        raise hdf5.CorruptResultError(
            "max_k is not the minimum of sigmas: the values were changed after they were computed"
        )
    return fields
