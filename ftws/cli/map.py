"""``ftws map ROBOT``: the max-K map of a spatial arm over (rho, z) cells or (x, y, z) voxels, cached in HDF5
and drawn beside it."""

from __future__ import annotations

import argparse

import numpy as np

from ftws.cli import platform as platform_command
from ftws.cli.common import (
    DEFAULT_RESULTS,
    ROBOT_OPTIONS,
    Command,
    UsageError,
    add_dtype_option,
    add_failures_option,
    add_output_options,
    add_robot_argument,
    add_task_options,
    cached_in,
    check_result_size,
    counts,
    dtype_of,
    file_stem,
    output_files,
    report,
    resolution,
    usage_errors,
    with_task,
)
from ftws.maps.max_k_map import DEFAULT_BINS as DEFAULT_CELLS
from ftws.maps.max_k_map import max_k_map
from ftws.maps.options import binned_map_bytes
from ftws.maps.request import map_request
from ftws.maps.voxels import DEFAULT_BINS as DEFAULT_VOXELS
from ftws.maps.voxels import max_k_voxels
from ftws.platforms.model import StewartPlatform
from ftws.plot.max_k_map import plot_max_k_map, plot_voxel_scatter, plot_voxel_slices
from ftws.results.binned import MaxKVoxels
from ftws.results.summaries import map_summary, voxels_summary

# The Python parameters of max_k_map / max_k_voxels that an option sets.
OPTIONS = {**ROBOT_OPTIONS, "resolution": "--resolution", "bins": "--bins", "dtype": "--dtype"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot_argument(p, "the spatial arm; see ROBOT below")
    add_failures_option(p)
    add_task_options(p)
    cells = ",".join(map(str, DEFAULT_CELLS))
    voxels = ",".join(map(str, DEFAULT_VOXELS))
    p.add_argument(
        "--bins",
        "-b",
        "--cells",
        dest="bins",
        type=counts,
        default=None,
        metavar="B_RHO,B_Z",
        help=f"the (rho, z) map on B_RHO x B_Z cells of [0, R] x [-R, R] (default {cells}); joint 1 must be "
        f"revolute (it turns the arm about the base z axis); with --voxels: BX,BY,BZ voxels (default {voxels})",
    )
    p.add_argument(
        "--voxels",
        type=counts,
        nargs="?",
        const=(),
        default=None,
        metavar="BX,BY,BZ",
        help="the 3-D map on voxels of [-R, R]^3 instead, every joint gridded (joint 1 over its limits); the "
        "voxel counts here or in --bins",
    )
    p.add_argument(
        "--resolution",
        "-r",
        type=resolution,
        default=None,
        metavar="N",
        help="grid points per gridded joint, or one per joint: 32,24,24,24 (default: about 2^24 points)",
    )
    p.add_argument(
        "--refine",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="raise every cell by local optimization with the tip held in it, and check the result against a "
        "grid of half the resolution (default: --no-refine, the grid's values)",
    )
    add_dtype_option(p)
    add_output_options(
        p,
        "the HDF5 result file (default results/<name>-max-k-map-k<K>.h5, -max-k-voxels- for voxels, "
        "-refined added with --refine); the plot goes beside it as .png",
        replaces=True,
    )


def run(args) -> int:
    if isinstance(args.robot.robot, StewartPlatform):  # a platform's position map; `ftws platform` has every option
        return platform_command.run_from_map(args)
    entry = with_task("map", args.robot, args)
    dtype = dtype_of(args)
    voxels = args.voxels is not None
    if args.voxels and args.bins:
        raise UsageError("map: give the voxel counts once, in --bins or after --voxels")
    bins = args.voxels or args.bins or (DEFAULT_VOXELS if voxels else DEFAULT_CELLS)
    flag = "--voxels" if args.voxels else "--bins"
    options = {**OPTIONS, "bins": flag}
    with usage_errors("map", OPTIONS):
        request = map_request(entry, args.failures, dtype=dtype)
    failures = request.failures
    kind = "max-k-voxels" if voxels else "max-k-map"
    stem = f"{file_stem(entry.name)}-{kind}-k{failures}{'-refined' if args.refine else ''}"
    # voxels are drawn twice: as slices and as a 3-D scatter
    output, figures = output_files(
        "map", args, DEFAULT_RESULTS / f"{stem}.h5", inputs=[entry.source], figures=("", "-3d") if voxels else ("",)
    )
    check_result_size("map", flag, ",".join(map(str, bins)), binned_map_bytes(request.robot.n_joints, failures, bins))
    compute = max_k_voxels if voxels else max_k_map
    with usage_errors("map", options):
        result = compute(
            entry,
            failures,
            resolution=args.resolution,
            bins=bins,
            refine=args.refine,
            dtype=dtype,
            **cached_in(output, args),
        )
    if figures:
        tau = 0.9 * float(np.nanmax(result.max_k)) if result.reachable.any() else None
        if isinstance(result, MaxKVoxels):
            plot_voxel_slices(result, figures[0], threshold=tau)
            plot_voxel_scatter(result, figures[1], threshold=tau)
        else:
            plot_max_k_map(result, figures[0], threshold=tau)
    grid = result.grid
    header = (
        f"{result.name or entry.name}: {failures} locked joint{'s' if failures > 1 else ''}, grid "
        + "x".join(map(str, grid.resolution))
        + f" = {grid.size:,} configurations, {'voxels' if voxels else 'cells'} "
        + "x".join(map(str, result.bins))
        + f", {result.dtype}{', refined' if result.metadata.get('refined') else ''}"
    )
    rows = (lambda: voxels_summary(result)) if isinstance(result, MaxKVoxels) else (lambda: map_summary(result))
    return report(args, result, output, figures, header, rows, devices=True)


COMMAND = Command(
    "map",
    "compute the max-K map of a spatial arm over (rho, z) cells or 3-D voxels (HDF5 + PNG, cached)",
    add_arguments,
    run,
    "The max-K map M_k = max { K_k(q) : the tip of q in the cell } of a spatial (DH) arm: over (rho, z) cells of "
    "the half-plane when joint 1 turns the arm about the base z axis (--bins), or over (x, y, z) voxels with "
    "every joint gridded (--voxels). Per cell: the best K, its configuration, the per-failure sigma_min and the "
    "intact sigma_min; the summary gives W(tau), the cells with M_k >= tau, with its volume. The result is cached: "
    "the same inputs load the file instead of recomputing.",
    takes_robot=True,
)
