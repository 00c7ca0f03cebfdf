"""``ftws task ROBOT PATHFILE``: task-specific fault tolerance along a path (HDF5 + PNG, cached)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ftws.cli.common import (
    DEFAULT_RESULTS,
    ROBOT_OPTIONS,
    Command,
    UsageError,
    add_failures_option,
    add_output_options,
    add_robot_argument,
    cached_in,
    check_result_size,
    file_stem,
    output_files,
    positive_int,
    report,
    usage_errors,
)
from ftws.maps.options import task_bytes
from ftws.maps.task import DEFAULT_BETA, DEFAULT_MAX_STEP, METHODS, task_fault_tolerance
from ftws.plot.task import plot_task
from ftws.results.summaries import task_summary

# The Python parameters of task_fault_tolerance that an argument sets.
OPTIONS = {
    **ROBOT_OPTIONS,
    "path": "PATHFILE",
    "resolution": "--beta-bins",
    "max_step": "--max-step",
    "method": "--method",
    "sigma_threshold": "--sigma-threshold",
    "beta_joint": "--beta-joint",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_robot_argument(p, "an arm with one degree of redundancy; see ROBOT below")
    p.add_argument(
        "pathfile",
        metavar="PATHFILE",
        help="the path: task points in order, one per row (m columns): a .csv (',' or blanks; '#' comments, "
        "one header line allowed) or a .npy array of shape (A, m)",
    )
    p.add_argument(
        "--beta-bins",
        "-b",
        "--beta-cells",
        dest="beta_bins",
        type=positive_int,
        default=DEFAULT_BETA,
        metavar="B",
        help=f"cells of the self-motion angle beta on [-180, 180) deg (default {DEFAULT_BETA})",
    )
    p.add_argument(
        "--max-step",
        type=positive_int,
        default=DEFAULT_MAX_STEP,
        metavar="CELLS",
        help=f"beta cells a trajectory may move per path point (default {DEFAULT_MAX_STEP})",
    )
    p.add_argument("--method", choices=METHODS, default=None, help="default: closed_form for a planar 3R")
    p.add_argument(
        "--sigma-threshold",
        type=float,
        default=None,
        metavar="S",
        help="continuation: the smallest sigma_min of a reduced Jacobian that counts as regular (default 1e-3 reach)",
    )
    p.add_argument(
        "--beta-joint",
        type=positive_int,
        default=1,
        metavar="J",
        help="continuation: the joint whose angle parametrises the self-motion (default 1)",
    )
    add_failures_option(p, "locked joints (1 only)", default=1)
    add_output_options(
        p, "the HDF5 result file (default results/<robot>-task-<pathfile>.h5); the plot goes beside it as .png"
    )


def read_path(text: str) -> np.ndarray:
    """The (A, m) task points of PATHFILE (a UsageError in one line when it cannot be read)."""
    path = Path(text)
    if not path.is_file():
        raise UsageError(f"task: PATHFILE {path}: no such file")
    try:
        if path.suffix.lower() == ".npy":
            points = np.load(path, allow_pickle=False)
        else:
            lines = [
                line for line in path.read_text().splitlines() if line.strip() and not line.lstrip().startswith("#")
            ]
            rows = [line.replace(",", " ").split() for line in lines]
            try:
                points = np.asarray(rows, dtype=np.float64)
            except ValueError:  # a header line of column names
                points = np.asarray(rows[1:], dtype=np.float64)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise UsageError(f"task: PATHFILE {path} is not a table of numbers ({exc})") from None
    if points.ndim != 2 or points.shape[0] < 2:
        raise UsageError(f"task: PATHFILE {path} must hold at least 2 rows of task points, got shape {points.shape}")
    return points


def run(args) -> int:
    entry = args.robot
    points = read_path(args.pathfile)
    output, figures = output_files(
        "task",
        args,
        DEFAULT_RESULTS / f"{file_stem(entry.name)}-task-{file_stem(Path(args.pathfile).stem)}.h5",
        inputs=[entry.source, args.pathfile],
        beside="goes beside it",
    )
    n = entry.robot.n_joints
    check_result_size("task", "--beta-bins", args.beta_bins, task_bytes(n, points.shape[0], args.beta_bins))
    with usage_errors("task", OPTIONS):
        result = task_fault_tolerance(
            entry,
            points,
            failures=args.failures,
            resolution=args.beta_bins,
            max_step=args.max_step,
            method=args.method,
            sigma_threshold=args.sigma_threshold,
            beta_joint=args.beta_joint,
            **cached_in(output, args),
        )
    for figure in figures:
        plot_task(result, figure)
    header = f"{entry.name}: {points.shape[0]} path points from {args.pathfile}"
    return report(args, result, output, figures, header, lambda: task_summary(result))


COMMAND = Command(
    "task",
    "fault-tolerant joint trajectory and joint intervals along a path (HDF5 + PNG, cached)",
    add_arguments,
    run,
    "For an arm with one degree of redundancy and a path of task points: which postures on the path "
    "survive any one joint locking for the rest of the path (the acceptable postures on the (alpha, beta) "
    "map), a continuous trajectory through them if one exists, and its fault-tolerant joint intervals.",
    takes_robot=True,
)
