"""``ftws paper``: the planar study of Ben-Gharbia et al. (2014), its table and figures."""

from __future__ import annotations

import argparse

from ftws.cli.common import Command, UsageError, add_study_output_options, check_output_directory, out, positive_int
from ftws.designs.catalog import catalog, nearest_names
from ftws.study.planar import BINS, RESOLUTION_3R, RESOLUTION_4R, check_designs, run_study


# ---------------------------------------------------------------- paper
def add_arguments(p: argparse.ArgumentParser) -> None:
    add_study_output_options(p, "paper")
    p.add_argument(
        "--resolution-3r",
        type=positive_int,
        default=RESOLUTION_3R,
        metavar="R",
        help=f"grid points per joint for the 3R designs (default {RESOLUTION_3R})",
    )
    p.add_argument(
        "--resolution-4r",
        type=positive_int,
        default=RESOLUTION_4R,
        metavar="R",
        help=f"grid points per joint for the 4R designs (default {RESOLUTION_4R})",
    )
    p.add_argument("--bins", "-b", type=positive_int, default=BINS, metavar="B", help=f"distance bins (default {BINS})")
    p.add_argument(
        "--designs",
        nargs="+",
        metavar="NAME",
        default=None,
        help="only these planar catalog designs (default: bg2014-3r-1..4 and bg2014-4r-1..14)",
    )


def run(args) -> int:
    check_output_directory("paper", "--out", args.out)
    designs = [name for name, entry in catalog.items() if entry.k_opt is not None]
    for name in args.designs or ():
        if name not in designs:
            close = nearest_names(name, designs)
            hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
            raise UsageError(f"paper: --designs: {name!r} is not a catalog design with a known K_opt{hint}")
    try:
        check_designs(args.designs or ())  # the study takes only planar arms
    except ValueError as exc:
        raise UsageError(f"paper: --designs: {exc}") from None
    study = run_study(
        args.out,
        resolution_3r=args.resolution_3r,
        resolution_4r=args.resolution_4r,
        bins=args.bins,
        designs=args.designs,
        progress=not args.quiet,
        log=None if args.quiet else print,
    )
    out(*(str(p) if args.quiet else f"wrote {p}" for p in study.files))
    return 0


COMMAND = Command(
    "paper",
    "reproduce the planar study: every bg2014 design's curve, regions, path, one table",
    add_arguments,
    run,
    "The 3R (one failure) and 4R (two failures) designs of Ben-Gharbia, Maciejewski & Roberts 2014, named by "
    "the paper's Robot numbers: refined max-K curves, the fault-tolerant regions at K_opt (three tolerances) "
    "and 0.9 K_opt, every piece measured, the radial path across the largest piece (jumps outward and inward, "
    "the area one branch keeps without reconfiguration) and the least joint motion across it at max K; "
    "writes study.md/.csv and the figures. About a quarter of an hour on a 2-core CPU at the default "
    "resolutions.",
)
