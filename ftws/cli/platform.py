"""``ftws platform ROBOT``: a Gough-Stewart platform's fault tolerance over its pose workspace, cached in HDF5 and
drawn beside it (``ftws map PLATFORM`` runs the same map over positions)."""

from __future__ import annotations

import argparse
import math

import numpy as np

from ftws.cli.common import (
    DEFAULT_RESULTS,
    Command,
    UsageError,
    add_dtype_option,
    add_failures_option,
    add_output_options,
    add_robot_argument,
    cached_in,
    check_result_size,
    dtype_of,
    file_stem,
    output_files,
    positive_int,
    report,
)
from ftws.platforms.maps import DEFAULT_CELLS, DEFAULT_SAMPLES, platform_map
from ftws.platforms.model import StewartPlatform
from ftws.plot.platform import plot_platform_3d, plot_platform_slices
from ftws.results.platform import WORKSPACES, platform_summary


def _three(text: str, kind, what: str) -> tuple:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3 or not all(parts):
        raise argparse.ArgumentTypeError(f"expected three {what} separated by commas, got {text!r}")
    return tuple(kind(p) for p in parts)


def counts(text: str) -> tuple[int, ...]:
    """Three positive integers: 16,16,16."""
    return _three(text, positive_int, "positive integers")


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def numbers(text: str) -> tuple[float, ...]:
    """Three numbers: 0,0,1.2."""
    return _three(text, _number, "numbers")


def _range(text: str) -> tuple[float, float]:
    bounds = text.split(":")
    if len(bounds) != 2:
        raise argparse.ArgumentTypeError(f"expected lo:hi, got {text!r}")
    return (_number(bounds[0]), _number(bounds[1]))


def ranges(text: str) -> tuple:
    """Three ranges lo:hi: -0.5:0.5,-0.5:0.5,0.8:1.4."""
    return _three(text, _range, "ranges lo:hi")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot_argument(p, "the platform: a catalog name (ogsp-4-4, ogsp-5-3, ogsp-4-3, ...) or a robot file")
    add_failures_option(p, "number of struts lost k, 0 <= k <= n - 6 (default: the design's, else 1; 0 for a "
                        "6-strut platform: the intact platform's reachability and sigma_6)")  # fmt: skip
    p.add_argument(
        "--workspace",
        choices=WORKSPACES,
        default="position",
        help="position: cells over (x, y, z) at one orientation (default); orientation: cells over (roll, pitch, "
        "yaw) at one position; total-orientation: cells over (x, y, z), each the worst case over a set of "
        "orientations (--orientations, --samples)",
    )
    cells = ",".join(map(str, DEFAULT_CELLS))
    p.add_argument("-b", "--bins", "--cells", dest="cells", type=counts, default=DEFAULT_CELLS, metavar="B1,B2,B3",
                   help=f"cells along the three binned axes (default {cells})")  # fmt: skip
    p.add_argument("--box", type=ranges, default=None, metavar="XLO:XHI,YLO:YHI,ZLO:ZHI",
                   help="the box of positions (default: one that holds every reachable position)")  # fmt: skip
    p.add_argument("--orientation", type=numbers, default=None, metavar="ROLL,PITCH,YAW",
                   help="the orientation of a position map, degrees (default: the home pose's)")  # fmt: skip
    p.add_argument("--position", type=numbers, default=None, metavar="X,Y,Z",
                   help="the position of an orientation map (default: the home pose's)")  # fmt: skip
    p.add_argument(
        "--orientations",
        type=ranges,
        default=None,
        metavar="LO:HI,LO:HI,LO:HI",
        help="roll, pitch, yaw ranges in degrees: the cells of an orientation map (default -30:30 each), the box of "
        "orientations of a total-orientation map (default -10:10,-10:10,0:0)",
    )
    p.add_argument(
        "--tilt",
        type=_number,
        default=None,
        metavar="DEG",
        help="a total-orientation map over the tilt cone instead of a box: every orientation tilted by at most DEG "
        "degrees (0 < DEG < 90) about any horizontal axis through the platform centre, from --orientation (default "
        "the home pose's); --samples are then S_TILT,S_AZIMUTH,S_TORSION (tilts 0..DEG ends included, azimuths "
        "over a full turn; default 3,8,1)",
    )
    p.add_argument(
        "--torsion",
        type=_range,
        default=None,
        metavar="LO:HI",
        help="with --tilt: the torsion about the platform's normal, degrees (default 0:0)",
    )
    samples = ",".join(map(str, DEFAULT_SAMPLES))
    p.add_argument(
        "--samples",
        type=counts,
        default=None,
        metavar="S1,S2,S3",
        help=f"orientations per angle in a total-orientation map, ends included (default {samples}; with --tilt 3,8,1)",
    )
    add_dtype_option(p)
    add_output_options(p, "the HDF5 result file (default results/<name>-platform-<workspace>-k<K>.h5); the plots "
                       "(slices, -3d) go beside it as .png", replaces=True)  # fmt: skip


def _degrees(value):
    return None if value is None else tuple(np.radians(np.asarray(value, dtype=float)).tolist())


def run_map(args, *, cells, workspace: str, box=None, orientation=None, position=None, orientations=None,
            samples=None, tilt=None, torsion=None, command: str = "platform") -> int:  # fmt: skip
    """Compute, plot and report a platform map for the options of ``command`` (``platform`` or ``map``)."""
    entry = args.robot
    if not isinstance(entry.robot, StewartPlatform):
        raise UsageError(f"{command}: ROBOT {entry.name!r} is a {type(entry.robot).__name__}, not a Gough-Stewart "
                         "platform (see `ftws robots`)")  # fmt: skip
    gsp = entry.robot
    default = entry.failures if entry.failures is not None else min(1, gsp.n_struts - 6)
    failures = args.failures if args.failures is not None else default
    try:
        failures = gsp.check_failures(failures)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"{command}: --failures: {exc}") from None
    stem = f"{file_stem(entry.name)}-platform-{workspace}{'-tilt' if tilt is not None else ''}-k{failures}"
    output, figures = output_files(command, args, DEFAULT_RESULTS / f"{stem}.h5", inputs=[entry.source],
                                   figures=("", "-3d"))  # fmt: skip
    nbytes = math.prod(cells) * 8 * (8 + 12 + math.comb(gsp.n_struts, failures))
    check_result_size(command, "--bins", ",".join(map(str, cells)), nbytes)
    try:
        result = platform_map(
            entry, failures, workspace, bins=cells, box=box, orientation=orientation, position=position,
            orientations=orientations, tilt=tilt, torsion=torsion, samples=samples, dtype=dtype_of(args),
            **cached_in(output, args),
        )  # fmt: skip
    except (TypeError, ValueError) as exc:
        if "holds a different result" in str(exc):
            raise
        raise UsageError(f"{command}: {exc}") from None
    if figures:
        if failures == 0:  # nothing lost, rho is 1: draw the intact platform's sigma_6
            plot_platform_slices(result, figures[0], measure="k", threshold=None)
            plot_platform_3d(result, figures[1], measure="k")
        else:
            plot_platform_slices(result, figures[0])
            plot_platform_3d(result, figures[1], threshold=0.5 * result.bound)
    lost = "no strut failure" if failures == 0 else f"{failures} strut failure{'s' if failures > 1 else ''}"
    header = (
        f"{result.name or entry.name}: {workspace} workspace, {lost}, "
        + "x".join(map(str, result.bins))
        + f" cells, {result.grid.size:,} poses, {result.dtype}"
    )
    return report(args, result, output, figures, header, lambda: platform_summary(result), devices=True)


def run_from_map(args) -> int:
    """``ftws map PLATFORM``: the position map on ``--voxels`` (or ``--bins``); ``ftws platform`` has the rest."""
    for flag, given in (("--resolution", args.resolution is not None), ("--refine", args.refine)):
        if given:
            raise UsageError(f"map: {flag} does not apply to a platform (its grid is its cells: --voxels BX,BY,BZ)")
    if args.bins is not None and len(args.bins) != 3:
        raise UsageError(f"map: --bins of a platform are three counts BX,BY,BZ, got {args.bins}")
    cells = args.voxels or args.bins or DEFAULT_CELLS
    if len(cells) != 3:
        raise UsageError(f"map: --voxels needs three counts BX,BY,BZ, got {cells}")
    return run_map(args, cells=tuple(cells), workspace="position", command="map")


def run(args) -> int:
    return run_map(
        args,
        cells=args.cells,
        workspace=args.workspace,
        box=args.box,
        orientation=_degrees(args.orientation),
        position=args.position,
        orientations=_degrees(args.orientations),
        samples=args.samples,
        tilt=None if args.tilt is None else math.radians(args.tilt),
        torsion=_degrees(args.torsion),
    )


COMMAND = Command(
    "platform",
    "map a Gough-Stewart platform's fault tolerance over its pose workspace (HDF5 + PNG, cached)",
    add_arguments,
    run,
    "Per cell of the pose workspace (positions at one orientation, orientations at one position, or positions "
    "with a whole set of orientations), the worst case after any k strut failures (a failed strut's actuator is "
    "lost, the strut passive) of K_k (the smallest singular value of the reduced inverse Jacobian) and of the "
    "relative manipulability rho, whether the struts stay within their strokes, and the critical struts; the "
    "summary gives the share of the reachable volume that keeps rank 6 and rho >= 0.5. Angles on the command "
    "line are in degrees. The result is cached: the same inputs load the file instead of recomputing.",
    takes_robot=True,
)
