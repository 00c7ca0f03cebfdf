"""``ftws curve ROBOT``: the max-K curve of a robot, cached in HDF5 and drawn beside it."""

from __future__ import annotations

import argparse

from ftws.cli.common import (
    DEFAULT_RESULTS,
    DEFAULT_ROBOT,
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
    dtype_of,
    file_stem,
    joint_ranges,
    output_files,
    positive_int,
    report,
    resolution,
    usage_errors,
    warn,
    with_task,
)
from ftws.maps.curve import DEFAULT_CHUNK, center_point, default_resolution, max_k_curve
from ftws.maps.options import curve_bytes
from ftws.maps.request import RequestError, grid_for, map_request
from ftws.plot.regions import plot_curve_regions
from ftws.results.regions import ft_regions
from ftws.results.summaries import curve_summary

# The Python parameters of max_k_curve that an option sets.
OPTIONS = {
    **ROBOT_OPTIONS,
    "resolution": "--resolution",
    "bins": "--bins",
    "dtype": "--dtype",
    "center": ("--center", " "),
}


# ---------------------------------------------------------------- curve
def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot_argument(p, f"the arm (default {DEFAULT_ROBOT}); see ROBOT below", default=DEFAULT_ROBOT)
    add_failures_option(p)
    add_task_options(p)
    p.add_argument(
        "--resolution",
        "-r",
        type=resolution,
        default=None,
        metavar="R",
        help="grid points per gridded joint, or one per joint: 64,32,32 (default 256 for up "
        "to three gridded joints, fewer beyond: about 2^24 points)",
    )
    p.add_argument(
        "--ranges",
        type=joint_ranges,
        default=None,
        metavar="RANGES",
        help="the joint ranges the grid runs over, one per joint, lo:hi (radians; length for a prismatic joint) "
        "or none (a full turn): --ranges=-1.5:1.5,none,0:3.14 (write it with '=' when it starts with '-'; "
        "default the robot's joint limits, else full turns)",
    )
    p.add_argument(
        "--bins", "-b", type=positive_int, default=400, metavar="B", help="distance bins on [0, reach] (default 400)"
    )
    p.add_argument(
        "--center",
        type=float,
        nargs="+",
        default=None,
        metavar="C",
        help="measure the distance from the point X Y (planar arm) or X Y Z (spatial arm), in the robot's length "
        "unit, instead of from the base: M_k(d) = max { K_k(q) : |p(q) - c| = d }; every joint is gridded when "
        "the point is off joint 1's axis, and --refine works about it too (default: the base)",
    )
    add_dtype_option(p)
    p.add_argument(
        "--refine",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="raise the grid's lower bound to the exact envelope by local optimization from the "
        "best grid configurations (default: --refine; --no-refine keeps the grid's values)",
    )
    add_output_options(
        p, "the HDF5 result file (default results/<name>-k<K>.h5); the plot goes beside it as .png", replaces=True
    )


def run(args) -> int:
    entry = with_task("curve", args.robot, args)
    dtype = dtype_of(args)
    with usage_errors("curve", OPTIONS):
        request = map_request(entry, args.failures, dtype=dtype)
        center = center_point(request.robot, args.center)
        n = request.robot.n_joints
        if args.ranges is not None and len(args.ranges) != n:
            raise UsageError(f"curve: --ranges needs one entry per joint ({n}), got {len(args.ranges)}")
        try:
            grid = grid_for(
                request.robot,
                default_resolution(request.robot) if args.resolution is None else args.resolution,
                args.ranges,
                chunk_size=DEFAULT_CHUNK,
            )
        except ValueError as exc:
            if args.ranges is None or isinstance(exc, RequestError):
                raise  # the front door's own errors, which usage_errors words
            raise UsageError(f"curve: --ranges: {exc}") from None
    failures = request.failures
    about = "" if center is None else "-center"  # another request than the curve about the base: another file
    output, figures = output_files(
        "curve", args, DEFAULT_RESULTS / f"{file_stem(entry.name)}{about}-k{failures}.h5", inputs=[entry.source]
    )
    check_result_size("curve", "--bins", f"{args.bins:,}", curve_bytes(request.robot.n_joints, failures, args.bins))
    if args.bins > grid.size:
        warn(
            f"curve: --bins {args.bins:,} is more than the grid's {grid.size:,} configurations: at least "
            f"{args.bins - grid.size:,} bins hold no grid point (raise --resolution or lower --bins)"
        )
    curve = max_k_curve(
        entry,
        failures=failures,
        resolution=args.resolution,
        bins=args.bins,
        ranges=args.ranges,
        dtype=dtype,
        refine=args.refine,
        center=center,
        **cached_in(output, args),
    )
    for figure in figures:
        plot_curve_regions(curve, figure, design_distance=request.design_distance)  # plot_curve without K_opt
    grid = curve.grid
    header = (
        f"{curve.name or entry.name}: {curve.failures} locked joint{'s' if curve.failures > 1 else ''}, grid "
        + "x".join(map(str, grid.resolution))
        + f" = {grid.size:,} configurations, {curve.bins} bins, "
        f"{curve.dtype}{', refined' if curve.metadata.get('refined') else ''}"
    )
    return report(
        args,
        curve,
        output,
        figures,
        header,
        lambda: curve_summary(curve) + _region_lines(curve, request.design_distance),
        devices=True,
    )


def _region_lines(curve, design_distance) -> list:
    """W(K_opt) in one line, when the curve knows K_opt."""
    if curve.k_opt is None or not any(v == v for v in curve.max_k):
        return []
    regions = ft_regions(curve, design_distance=design_distance)
    annuli = ", ".join(f"{a:.4g}..{b:.4g}" for a, b in regions.annuli) or "none"
    return [
        (
            "W(K_opt)",
            f"{regions.pieces} annul{'us' if regions.pieces == 1 else 'i'} ({annuli}), "
            f"{regions.area_fraction:.1%} of the reach disk by area, {regions.radial_fraction:.1%} "
            f"radially" + ("" if curve.metadata.get("refined") else "; grid only: --refine for the exact envelope"),
        )
    ]


COMMAND = Command(
    "curve",
    "compute the max-K-versus-distance curve of a robot (HDF5 + PNG, cached)",
    add_arguments,
    run,
    "The max-K curve M_k(d) = max { K_k(q) : |p(q)| = d } on a regular joint grid (|p(q) - c| = d about a "
    "point c with --center), with the maximizing configuration and the per-failure sigma_min per distance bin. "
    "The result is cached: the same inputs load "
    "the file instead of recomputing.",
    takes_robot=True,
)
