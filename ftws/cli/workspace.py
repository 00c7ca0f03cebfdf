"""``ftws workspace ROBOT --failures K``: the locked-joint fault-tolerant workspace (alias ``ftws ftws``).

A planar arm gets its FTWS annuli (:func:`ftws.locked_joint_ftws`), a DH arm
its (rho, z) cross-section (:func:`ftws.spatial_ftws`); both are cached in
an HDF5 file and drawn beside it.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from matplotlib.figure import Figure

from ftws.cli.common import (
    DEFAULT_RESULTS,
    ROBOT_OPTIONS,
    Command,
    UsageError,
    add_dtype_option,
    add_failures_option,
    add_output_options,
    add_robot_argument,
    cached_in,
    check_result_size,
    counts,
    dtype_of,
    file_stem,
    output_files,
    positive_int,
    report,
    usage_errors,
    warn,
)
from ftws.kinematics.chain import SPATIAL_ROBOTS
from ftws.maps.locked import locked_joint_ftws
from ftws.maps.options import locked_bytes, spatial_bytes
from ftws.maps.request import map_request
from ftws.maps.spatial import spatial_ftws
from ftws.plot.workspace import plot_locked_ftws, plot_spatial_ftws
from ftws.results.summaries import locked_summary, spatial_summary

# The Python parameters of locked_joint_ftws and spatial_ftws that an option sets.
PLANAR_OPTIONS = {**ROBOT_OPTIONS, "lock_resolution": "--lock-resolution", "radii": "--radii", "dtype": "--dtype"}
SPATIAL_OPTIONS = {**ROBOT_OPTIONS, "resolution": "--resolution", "bins": "--bins", "dtype": "--dtype"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot_argument(
        p, "the arm: a planar arm or a DH arm whose joint 1 turns about the base z axis; see ROBOT below"
    )
    add_failures_option(p, "number of locked joints (default: the design's, else 1; spatial arms: 1 only)")
    p.add_argument(
        "--lock-resolution",
        type=positive_int,
        default=None,
        metavar="G",
        help="planar: grid values per lock angle (default 1440, 240, 48, 24 for k = 1, 2, 3, 4+)",
    )
    p.add_argument(
        "--radii",
        type=positive_int,
        default=1024,
        metavar="R",
        help="planar: distances sampled on [0, reach], besides the critical values (default 1024)",
    )
    p.add_argument(
        "--resolution",
        "-r",
        type=positive_int,
        default=48,
        metavar="G",
        help="spatial: grid values per joint 2..n, also the lock angles (default 48)",
    )
    p.add_argument(
        "--bins",
        "-b",
        type=counts,
        nargs="+",
        default=[(48, 96)],
        metavar="B_RHO,B_Z",
        help="spatial: (rho, z) cells on [0, R] x [-R, R] (default 48,96; keep B_RHO <= G; '48 96' also works)",
    )
    add_dtype_option(p)
    add_output_options(p, "the HDF5 result file (default results/<name>-ftws-k<K>.h5); the plot goes beside it")


def run(args) -> int:
    entry = args.robot
    spatial = isinstance(entry.robot, SPATIAL_ROBOTS)
    options = SPATIAL_OPTIONS if spatial else PLANAR_OPTIONS
    dtype = dtype_of(args)
    with usage_errors("workspace", options):
        request = map_request(entry, args.failures, dtype=dtype, positions=True)
    failures = request.failures
    output, figures = output_files(
        "workspace", args, DEFAULT_RESULTS / f"{file_stem(entry.name)}-ftws-k{failures}.h5", inputs=[entry.source]
    )
    result: Any  # a SpatialFTWS or a LockedJointFTWS, and summary and draw the functions for it
    summary: Callable[[Any], list]
    draw: Callable[..., Figure]
    if spatial:
        bins = tuple(b for group in args.bins for b in group)
        if len(bins) != 2:
            raise UsageError(f"workspace: --bins takes B_RHO,B_Z, got {','.join(map(str, bins))}")
        check_result_size("workspace", "--bins", ",".join(map(str, bins)), spatial_bytes(request.robot.n_joints, bins))
        if bins[0] > args.resolution:
            warn(
                f"workspace: --bins B_RHO {bins[0]} is finer than the grid (--resolution {args.resolution}): "
                "cells the grid does not resolve may drop out of the FTWS (keep B_RHO <= --resolution)"
            )
    else:
        check_result_size(
            "workspace", "--radii", f"{args.radii:,}", locked_bytes(request.robot.n_joints, failures, args.radii)
        )
    with usage_errors("workspace", options):
        if spatial:
            result = spatial_ftws(
                entry,
                failures,
                resolution=args.resolution,
                bins=bins,
                dtype=dtype,
                **cached_in(output, args),
            )
            summary, draw = spatial_summary, plot_spatial_ftws
        else:
            result = locked_joint_ftws(
                entry,
                failures,
                lock_resolution=args.lock_resolution,
                radii=args.radii,
                dtype=dtype,
                **cached_in(output, args),
            )
            summary, draw = locked_summary, plot_locked_ftws
    for figure in figures:
        draw(result, figure)
    what = "(rho, z) cross-section" if spatial else "annuli"
    header = (
        f"{result.name or entry.name}: locked-joint FTWS, {failures} failure{'s' if failures > 1 else ''}, "
        f"{what}, {result.dtype}"
    )
    return report(args, result, output, figures, header, lambda: summary(result))


COMMAND = Command(
    "workspace",
    "compute the locked-joint fault-tolerant workspace of a robot (HDF5 + PNG, cached)",
    add_arguments,
    run,
    "The k-fault-tolerant workspace (Paredis & Khosla): the points every arm left after k joints lock, at any "
    "angles, still reaches. Planar arms: its annuli, boundaries snapped onto the critical circles "
    "|a1 +- ... +- an|; DH arms: the single-failure FTWS, reachable set and critical-value curves in the "
    "(rho, z) cross-section.",
    aliases=("ftws",),
    takes_robot=True,
)
