"""``ftws plot FILE``: the figure of a result file (max-K curves with their regions and path)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ftws.cli.common import Command, UsageError, check_output_file, out, usage_errors
from ftws.maps.paths import radial_path
from ftws.plot.paths import plot_path
from ftws.plot.regions import plot_curve_regions
from ftws.plot.results import plot
from ftws.results.catalog import design_distance_of
from ftws.results.curve import MaxKCurve
from ftws.results.kinds import load
from ftws.results.regions import ft_regions


# ----------------------------------------------------------------- plot
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", help="an ftws HDF5 result file")
    p.add_argument(
        "-o", "--output", metavar="FIG", default=None, help="the figure (.png, .pdf or .svg; default FILE with .png)"
    )
    regions = p.add_mutually_exclusive_group()
    regions.add_argument(
        "--threshold",
        type=float,
        default=None,
        metavar="TAU",
        help="max-K curves: draw the fault-tolerant region W(TAU) (default: W(K_opt) when the design's K_opt is known)",
    )
    regions.add_argument(
        "--fraction", type=float, default=None, metavar="F", help="max-K curves: draw W(F K_opt), e.g. 0.9"
    )
    p.add_argument(
        "--radial",
        "--path",
        dest="radial",
        action="store_true",
        help="planar max-K curves: also draw the arm along the radial path from the design point "
        "outward (FIG with -path before the suffix)",
    )


def run(args) -> int:
    output = Path(args.output) if args.output else Path(args.file).with_suffix(".png")
    check_output_file("plot", "-o", output, inputs=[args.file])
    if args.radial:
        check_output_file("plot", "-o", output.with_name(output.stem + "-path" + output.suffix), inputs=[args.file])
    result = load(args.file)
    if not isinstance(result, MaxKCurve):
        if args.threshold is not None or args.fraction is not None or args.radial:
            raise UsageError("plot: --threshold, --fraction and --radial apply to max-K curve files")
        plot(result, output)
        out(f"wrote {output}")
        return 0
    design = design_distance_of(result)
    if args.fraction is not None and result.k_opt is None:
        raise UsageError(f"plot: --fraction needs the design's K_opt, which {args.file} does not hold; use --threshold")
    regions = None
    if args.threshold is not None or args.fraction is not None or result.k_opt is not None:
        with usage_errors("plot", {"threshold": "--threshold", "fraction": "--fraction"}):
            regions = ft_regions(result, args.threshold, fraction=args.fraction, design_distance=design)
    if args.radial and regions is None:
        raise UsageError("plot: --radial needs a threshold (--threshold TAU: this curve has no K_opt)")
    plot_curve_regions(result, output, regions=regions, design_distance=design)
    out(f"wrote {output}")
    if args.radial:
        figure = output.with_name(output.stem + "-path" + output.suffix)
        plot_path(result, radial_path(result, regions, design_distance=design), figure)
        out(f"wrote {figure}")
    return 0


COMMAND = Command("plot", "draw the figure of a result file", add_arguments, run)
