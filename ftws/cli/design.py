"""``ftws design M N``: the most fault-tolerant M x N Jacobian, whether it meets the bounds, and its arm."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ftws.cli.common import (
    Command,
    UsageError,
    add_study_output_options,
    check_output_directory,
    check_output_file,
    out,
    out_rows,
    positive_int,
)
from ftws.designs.catalog import ROBOT_FILE_SUFFIXES, CatalogEntry, write_robot_file
from ftws.designs.optimal import DEFAULT_STARTS, JOINTS, optimal_jacobian, read_jacobian, write_jacobian
from ftws.io.atomic import atomic_write
from ftws.study.spatial import FULL, QUICK, run_study


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("m", type=positive_int, metavar="M", help="task coordinates, 1..6 (6: position and orientation)")
    p.add_argument("n", type=positive_int, metavar="N", help="joints, N > M")
    p.add_argument(
        "--failures", "-k", type=positive_int, default=1, metavar="K", help="locked joints to tolerate (default 1)"
    )
    p.add_argument(
        "--joints",
        choices=JOINTS,
        default="any",
        help="any: columns free (closed-form equal-norm tight frame for one failure); revolute (M = 6): every "
        "column a revolute joint's screw [v; L w], |w| = 1, v . w = 0, searched numerically (default any)",
    )
    p.add_argument(
        "--length-scale",
        type=float,
        default=1.0,
        metavar="L",
        help="revolute: length per radian L of the angular rows; the axes of an optimal design lie at distance L "
        "from the end effector (default 1.0)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the random starts (default 0)")
    p.add_argument(
        "--starts",
        type=positive_int,
        default=DEFAULT_STARTS,
        metavar="S",
        help=f"random starts of a numerical search (default {DEFAULT_STARTS})",
    )
    p.add_argument(
        "--output",
        "-o",
        type=Path,
        metavar="FILE.json",
        help="write the Jacobian, its measures and the evidence as JSON (read back by "
        "ftws.designs.optimal.read_jacobian, then ftws.arm_from_jacobian)",
    )
    p.add_argument(
        "--robot-file",
        type=Path,
        metavar="FILE",
        help="revolute: also write the arm (DH table, design configuration, K) as a .json or .toml robot file, "
        "a ROBOT for every other command",
    )
    p.add_argument("--name", default=None, help="the arm's name in the robot file (default optimal-MxN)")
    p.add_argument("--quiet", "-q", action="store_true", help="print only the files written")


def run(args) -> int:
    outputs = [path for path in (args.output, args.robot_file) if path is not None]
    if args.output is not None and args.output.suffix.lower() != ".json":
        raise UsageError(f"design: --output {args.output}: name a .json file")
    if args.robot_file is not None:
        if args.joints != "revolute":
            raise UsageError("design: --robot-file needs --joints revolute (only revolute columns are an arm)")
        if args.robot_file.suffix.lower() not in ROBOT_FILE_SUFFIXES:
            raise UsageError(f"design: --robot-file {args.robot_file}: name a .json or .toml file")
    if len(outputs) == 2 and args.output.resolve() == args.robot_file.resolve():
        raise UsageError("design: --output and --robot-file name the same file; name two files")
    for flag, path in (("--output", args.output), ("--robot-file", args.robot_file)):
        if path is not None:
            check_output_file("design", flag, path)
    try:
        result = optimal_jacobian(
            args.m,
            args.n,
            args.failures,
            joints=args.joints,
            length_scale=args.length_scale,
            seed=args.seed,
            starts=args.starts,
        )
    except (ValueError, TypeError) as exc:
        raise UsageError(f"design: {exc}") from None
    written = []
    if args.output is not None:
        with atomic_write(args.output, suffix=".json") as tmp:
            write_jacobian(result, tmp)
        written.append(args.output)
    if args.robot_file is not None:
        name = args.name or f"optimal-{args.m}x{args.n}"
        design = result.arm(name=name)
        entry = CatalogEntry(
            name,
            design.robot,
            failures=result.failures,
            k_opt=result.k,
            design_distance=float(np.linalg.norm(design.design_point)),
            design_q=tuple(float(x) for x in design.design_q),
            description=f"from ftws design {args.m} {args.n} --joints revolute: {result.method}; "
            f"K_{result.failures} = {result.k:.6g}"
            + ("" if result.k_bound is None else f" (bound {result.k_bound:.6g})"),
        )
        with atomic_write(args.robot_file, suffix=args.robot_file.suffix.lower()) as tmp:
            write_robot_file(entry, tmp)
        written.append(args.robot_file)
    if args.quiet:
        out(*(str(p) for p in written))
        return 0
    out_rows(result.summary())
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    out("  Jacobian (rows):", *(f"    {row}" for row in np.array2string(result.jacobian).splitlines()))
    out(*(f"wrote {p}" for p in written))
    return 0


COMMAND = Command(
    "design",
    "the most fault-tolerant M x N Jacobian (equal-norm tight frame, or revolute), its bounds and its arm",
    add_arguments,
    run,
    "An M x N Jacobian made as fault tolerant as --failures locked joints allow, measured against the bounds "
    "K_1 <= sigma sqrt((N - M)/N) and worst rho <= sqrt(C(N - K, M)/C(N, M)), with the residuals that certify "
    "it. --joints any, one failure: an equal-norm tight frame in closed form (the regular simplex for "
    "N = M + 1). --joints revolute (M = 6): columns that revolute joints can have, found from --starts random "
    "starts, e.g. `ftws design 6 7 --joints revolute -o J.json --robot-file arm.json` (then "
    "`ftws map arm.json`). Two or more failures: the worst rho maximized numerically, and its distance from "
    "equal fault tolerance.",
)


# --------------------------------------------------------- design-study
def add_study_arguments(p: argparse.ArgumentParser) -> None:
    add_study_output_options(p, "optimal")
    p.add_argument(
        "--quick",
        action="store_true",
        help=f"coarse grids ({QUICK.resolution} per joint), {QUICK.sample} orderings besides the identity, "
        "no branch: a check, not a result",
    )
    p.add_argument(
        "--jacobian",
        type=Path,
        metavar="FILE.json",
        help="a revolute 6 x n Jacobian written by `ftws design -o` (default: the published 6 x 8 of "
        "Ben-Gharbia et al. 2014)",
    )


def run_study_command(args) -> int:
    check_output_directory("design-study", "--out", args.out)
    jac = None
    if args.jacobian is not None:
        try:
            jac, scale = read_jacobian(args.jacobian)
        except ValueError as exc:
            raise UsageError(f"design-study: --jacobian: {exc}") from None
        if jac.shape[0] != 6 or scale != 1.0:
            raise UsageError(
                f"design-study: --jacobian {args.jacobian}: needs a 6 x n Jacobian with length scale 1, got "
                f"{jac.shape[0]} x {jac.shape[1]} with length scale {scale:g}"
            )
    try:
        files = run_study(args.out, quick=args.quick, jacobian=jac, log=None if args.quiet else print)
    except ValueError as exc:
        raise UsageError(f"design-study: {exc}") from None
    out(*(str(p) if args.quiet else f"wrote {p}" for p in files))
    return 0


STUDY_COMMAND = Command(
    "design-study",
    "the spatial design study: one arm per column ordering of an optimal 6 x n Jacobian, compared globally",
    add_study_arguments,
    run_study_command,
    "Every column ordering of an optimal full-pose Jacobian (all when few, else the identity and a random "
    f"sample of {FULL.sample}) read as an arm (ftws.arm_from_jacobian); each arm measured by r*, the distance "
    "from its design point out to which a lower bound of M(r) stays >= 0.9 K_opt (the (rho, z) max-K map, "
    "and the branch of local maxima through the design configuration), and by the volume of W(0.9 K_opt); "
    "writes spatial_study.md/.csv/.json, spatial_spread.png and spatial_arms.png. --quick for CI.",
)
