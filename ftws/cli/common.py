"""What every subcommand shares: the argument types, the ROBOT text, the options of the commands that compute a
result file (ROBOT, --failures, --dtype, -o, --force, --quiet, --no-plot), errors, output checks and helpers."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import re
import sys
import tempfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ftws.designs.catalog import resolve, urdf_entry
from ftws.kernel.stages import stage_line
from ftws.kinematics.urdf import URDF_SUFFIX
from ftws.maps.request import RequestError
from ftws.validation import byte_text

ROBOT_HELP = """\
ROBOT is one of:
  a catalog name        e.g. bg2014-3r-1 or equal-4r (list them with `ftws robots`)
  planar:a1,a2,...      a planar nR arm with these link lengths, e.g. planar:1.0,0.8,0.5
  a JSON or TOML file   a robot description, e.g. a Denavit-Hartenberg table
  a URDF file           arm.urdf: the chain from --base LINK (default: the root link)
                        to --tip LINK (default: the end of the longest chain of moving
                        joints, said in a warning)
A robot is named (in plots, summaries and the default file names) by its catalog
name, a robot file's name key (default: the file's stem, or a URDF's robot name),
or a URDF's <robot name> (default: the file's stem); --name NAME sets another.
"""


DEFAULT_ROBOT = "bg2014-3r-1"


DEFAULT_RESULTS = Path("results")


FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


# The Python parameters that ROBOT and --failures set, for usage_errors.
ROBOT_OPTIONS = {"robot": "ROBOT", "failures": "--failures"}


# A request whose result file would be larger than this is refused before anything is computed.
MAX_RESULT_BYTES = 1 << 29


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class Parser(argparse.ArgumentParser):
    def error(self, message):
        # argparse would print the usage and exit; one line is enough, and the
        # subcommand's name tells the user which --help to read.
        sub = self.prog.split(" ", 1)[1] if " " in self.prog else ""
        raise UsageError(f"{sub + ': ' if sub else ''}{message} (see `{self.prog} --help`)")


@dataclasses.dataclass(frozen=True)
class Command:
    """One subcommand: its name, help line, argument adder, runner (returns the exit status), the longer
    description of its ``--help``, other names it answers to, and whether it takes a ROBOT argument."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    description: str = ""
    aliases: tuple[str, ...] = ()
    takes_robot: bool = False


# ------------------------------------------------------- argument types
def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def counts(text: str) -> tuple[int, ...]:
    """Comma-separated positive integers: 64,128."""
    parts = [p.strip() for p in text.split(",")]
    if not all(parts):
        raise argparse.ArgumentTypeError(f"expected positive integers separated by commas, got {text!r}")
    return tuple(positive_int(p) for p in parts)


def resolution(text: str):
    """One int for every gridded joint, or one per joint: 64 or 64,32,32."""
    parts = [p for p in text.split(",") if p.strip()]
    if not parts:
        raise argparse.ArgumentTypeError(f"expected a positive integer or a list like 64,32,32, got {text!r}")
    values = tuple(positive_int(p.strip()) for p in parts)
    return values[0] if len(values) == 1 and "," not in text else values


def joint_ranges(text: str) -> tuple:
    """One entry per joint, ``lo:hi`` or ``none`` (a full turn): -1.5:1.5,none,0:3.14."""
    entries: list = []
    for j, part in enumerate(text.split(",")):
        part = part.strip()
        if part.lower() == "none":
            entries.append(None)
            continue
        bounds = part.split(":")
        try:
            lo, hi = (float(b) for b in bounds)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"joint {j + 1}: expected lo:hi or none, got {part!r} (in {text!r}, e.g. -1.5:1.5,none,0:3.14)"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise argparse.ArgumentTypeError(f"joint {j + 1}: expected finite lo < hi, got {part!r} (in {text!r})")
        entries.append((lo, hi))
    return tuple(entries)


@dataclasses.dataclass(frozen=True)
class UrdfPath:
    """A ``.urdf`` ROBOT, read once ``--base`` and ``--tip`` are known (:func:`finish_robot`)."""

    path: str


def robot(text: str):
    if text.lower().endswith(URDF_SUFFIX):
        return UrdfPath(text)
    try:
        return resolve(text)
    except (ValueError, TypeError, OSError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_link_options(parser: argparse.ArgumentParser) -> None:
    """``--base`` / ``--tip``: the links a URDF ROBOT's chain runs between; ``--name``: what the robot is called."""
    parser.add_argument("--base", metavar="LINK", help="a URDF ROBOT's base link (default: its root link)")
    parser.add_argument(
        "--tip",
        metavar="LINK",
        help="a URDF ROBOT's tip link (default: the end of the longest chain of moving joints, said in a warning)",
    )
    parser.add_argument(
        "--name",
        metavar="NAME",
        help="the robot's name in plots, summaries and the default file names (default: see ROBOT below)",
    )


def finish_robot(args: argparse.Namespace) -> None:
    """Read a URDF ROBOT with its ``--base`` / ``--tip``; refuse those options for any other ROBOT; ``--name``."""
    if not hasattr(args, "robot"):
        return
    base, tip = getattr(args, "base", None), getattr(args, "tip", None)
    if isinstance(args.robot, UrdfPath):
        try:
            args.robot = urdf_entry(args.robot.path, base_link=base, tip_link=tip)
        except (ValueError, TypeError, OSError, ImportError) as exc:
            raise UsageError(f"{args.command}: ROBOT {args.robot.path}: {exc}") from None
    elif base is not None or tip is not None:
        raise UsageError(f"{args.command}: --base/--tip name links of a .urdf ROBOT, got ROBOT {args.robot.name!r}")
    name = getattr(args, "name", None)
    if name is not None:
        if not name.strip():
            raise UsageError(f"{args.command}: --name must not be empty, got {name!r}")
        args.robot = dataclasses.replace(args.robot, name=name)


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite positive number, got {text!r}")
    return value


def add_task_options(p: argparse.ArgumentParser) -> None:
    """``--task`` and ``--length-scale``: the task the Jacobian maps to, for any ROBOT (read with :func:`with_task`)."""
    p.add_argument(
        "--task",
        choices=("position", "full", "pose"),
        default=None,
        help="the task: position (the tip point), full (spatial arms: tip position and orientation, m = 6; needs "
        "--length-scale) or pose (planar arms: tip position and angle, m = 3); default the robot's own",
    )
    p.add_argument(
        "--length-scale",
        type=positive_float,
        default=None,
        metavar="L",
        help="length per radian weighing the orientation rows of --task full or pose against the position rows, "
        "in the robot's length unit (e.g. 0.5 for 0.5 m/rad); default the robot's own",
    )


def with_task(command: str, entry, args: argparse.Namespace):
    """The ROBOT entry with the ``--task`` / ``--length-scale`` it was given (the entry itself without them).

    Another task is another Jacobian, so a design's K_opt and design configuration no longer apply and are
    dropped, and its default result files get the task in their name (unless ``--name`` is given)."""
    task, scale = args.task, args.length_scale
    if task is None and scale is None:
        return entry
    robot = entry.robot
    task = robot.task if task is None else task
    if task == "position" and scale is not None:
        raise UsageError(f"{command}: --length-scale weighs orientation rows: give it with --task full or pose")
    if scale is None and task != "position":
        scale = robot.length_scale if task == robot.task else None
        if scale is None:
            raise UsageError(
                f"{command}: --task {task} mixes lengths and radians: give --length-scale L (length per radian)"
            )
    try:
        changed = dataclasses.replace(robot, task=task, length_scale=None if task == "position" else scale)
    except (ValueError, TypeError) as exc:
        raise UsageError(f"{command}: --task {task}: {one_line(str(exc))}") from None
    if task == robot.task:
        return dataclasses.replace(entry, robot=changed)
    name = entry.name if getattr(args, "name", None) is not None else f"{entry.name}-{task}"
    return dataclasses.replace(entry, robot=changed, name=name, k_opt=None, design_q=None)


# ------------------------------------------- options of the computing commands
def add_robot_argument(p: argparse.ArgumentParser, help: str, *, default: str | None = None) -> None:
    """The ROBOT positional; with a ``default`` it may be left out."""
    nargs = None if default is None else "?"
    p.add_argument("robot", metavar="ROBOT", nargs=nargs, default=default, type=robot, help=help)


def add_failures_option(
    p: argparse.ArgumentParser,
    help: str = "number of locked joints k, 1 <= k <= n - m (default: the design's, else 1)",
    *,
    default: int | None = None,
) -> None:
    """``--failures/-k K``: how many joints lock."""
    p.add_argument("--failures", "-k", type=positive_int, default=default, metavar="K", help=help)


def add_dtype_option(p: argparse.ArgumentParser) -> None:
    """``--dtype``: the floating point precision of the computation (read it with :func:`dtype_of`)."""
    p.add_argument(
        "--dtype", choices=("float32", "float64"), default=None, help="floating point precision (default float32)"
    )


def add_output_options(p: argparse.ArgumentParser, output_help: str, *, replaces: bool = False) -> None:
    """``-o FILE``, ``--force``, ``--quiet`` and ``--no-plot``: where the result file goes and what is printed.

    ``replaces`` says in ``--force``'s help that it also replaces a FILE holding another result.
    """
    p.add_argument("-o", "--output", metavar="FILE", default=None, help=output_help)
    p.add_argument(
        "--force",
        action="store_true",
        help="recompute even when FILE already holds this result"
        + (", and replace a FILE that holds another" if replaces else ""),
    )
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar; print only the files written")
    p.add_argument("--no-plot", action="store_true", help="write the HDF5 file only")


def add_study_output_options(p: argparse.ArgumentParser, folder: str) -> None:
    """``--out DIR`` (default ``results/FOLDER``) and ``--quiet``: where a study's table and figures go, and
    what it prints (check the folder with :func:`check_output_directory`)."""
    p.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        default=DEFAULT_RESULTS / folder,
        help=f"where the table and figures go (default results/{folder})",
    )
    p.add_argument("--quiet", "-q", action="store_true", help="print only the files written")


def dtype_of(args: argparse.Namespace) -> np.dtype | None:
    """The precision ``--dtype`` asks for, None for the default."""
    return None if args.dtype is None else np.dtype(args.dtype)


def cached_in(output: Path, args: argparse.Namespace) -> dict[str, Any]:
    """The keywords of a cached computation that the options set: the result file, ``--force`` to recompute it,
    and a progress bar unless ``--quiet``."""
    return {"cache": output, "overwrite": args.force, "progress": not args.quiet}


def output_files(
    command: str,
    args: argparse.Namespace,
    default: Path,
    inputs: Sequence,
    *,
    figures: Sequence[str] = ("",),
    beside: str = "is written beside it",
) -> tuple[Path, list[Path]]:
    """The HDF5 result file (``-o``, else ``default``) and the figures drawn beside it, checked before anything is
    computed (:func:`check_output_file`).

    A figure is the result file's name with one of ``figures`` added to its stem and ``.png`` for its suffix; there
    are none with ``--no-plot``.  ``-o`` naming a figure is refused: the plot ``beside`` the result file.  Folders
    that ``-o`` names but that do not exist are made when the file is written, with a warning now.
    """
    output = Path(args.output) if args.output else default
    if output.suffix.lower() in FIGURE_SUFFIXES:
        raise UsageError(
            f"{command}: -o names the HDF5 result file (e.g. {output.with_suffix('.h5')}); the plot {beside}"
        )
    drawn = [] if args.no_plot else [output.with_name(output.stem + name + ".png") for name in figures]
    if output.is_file() and not getattr(args, "force", False) and not _takes_files(output.parent):
        # A result on read-only media is served from the cache (reading needs no lock); only the figures
        # beside it cannot be drawn.  A file that does not hold this request fails when it is written.
        if drawn:
            warn(f"{command}: {output.parent} is read-only: {output} is read from the cache, no figure is drawn")
        return output, []
    for path in [output, *drawn]:
        check_output_file(command, "-o", path, inputs=inputs)
    if args.output and not output.parent.exists():
        missing = output.parent
        while not missing.parent.exists():
            missing = missing.parent
        # a typo in -o would otherwise leave a new folder tree behind without a word
        warn(
            f"{command}: -o {output}: creating the missing folder {missing}"
            + ("" if missing == output.parent else f" and the folders in it down to {output.parent}")
        )
    return output, drawn


def report(
    args: argparse.Namespace,
    result,
    output: Path,
    figures: Sequence[Path],
    header: str,
    rows: Callable[[], Iterable],
    *,
    devices: bool = False,
) -> int:
    """Say what a computing command wrote; returns its exit status, 0.

    With ``--quiet`` only the files written; else the ``header`` line, whether the result was loaded from the
    cache or computed (in how long, and on which ``devices`` if asked), the summary ``rows`` (only called then)
    and the figures.
    """
    if args.quiet:
        out(*(str(p) for p in (output, *figures)))
        return 0
    out(header)
    if result.metadata.get("cache") == "hit":
        out(f"  loaded from cache {output} (same inputs; --force recomputes)")
    else:
        where = f" on {', '.join(result.metadata.get('devices', []))}" if devices else ""
        out(f"  computed in {result.metadata.get('wall_time_s', float('nan')):.2f} s{where}; wrote {output}")
        line = stage_line(result.metadata)
        if line:
            out(f"  stages: {line}")
    out_rows(rows())
    for path in figures:
        out(f"  wrote {path}")
    return 0


def file_stem(name: str) -> str:
    """A catalog or robot name made safe for a file name."""
    return re.sub(r"[^A-Za-z0-9._+-]+", "_", name).strip("._") or "robot"


def one_line(text: str) -> str:
    return " ".join(str(text).split())


def out(*lines: str) -> None:
    for line in lines:
        print(line)


def out_rows(rows) -> None:
    """A result summary: (label, text) rows, labels aligned."""
    for label, text in rows:
        out(f"  {label + ':':<15} {text}")


def warn(message: str) -> None:
    """A one-line warning on stderr; the command goes on."""
    print(f"ftws: warning: {one_line(message)}", file=sys.stderr)


# ----------------------------------------------------- front-door errors
def _shown(value, separator: str) -> str:
    """A value as it was typed on the command line."""
    if isinstance(value, (tuple, list)):
        return separator.join(str(v) for v in value)
    return str(value)


@contextlib.contextmanager
def usage_errors(command: str, options: dict):
    """Turn a bad argument found by the maps' front door into a UsageError in the CLI's words.

    ``options`` maps a Python parameter name to the option that sets it
    (``{"lock_resolution": "--lock-resolution"}``), or to (option, separator
    of its values) for an option with several values.  An error about a
    parameter the command line does not set is left as it is.
    """
    try:
        yield
    except RequestError as exc:
        option = options.get(exc.parameter)
        if option is None:
            raise
        flag, separator = option if isinstance(option, tuple) else (option, ",")
        raise UsageError(f"{command}: {exc.message(flag, _shown(exc.value, separator))}") from None


# --------------------------------------------------------- output checks
def _takes_files(directory: Path) -> bool:
    """Whether a new file can be written in ``directory`` (a real write: it also sees read-only media, and root)."""
    try:
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".ftws-probe-"):
            return True
    except OSError:
        return False


def _writable_directory(command: str, flag: str, path: Path, directory: Path) -> None:
    """The directory ``directory`` (made if missing) for ``path`` can take new files."""
    ancestor = directory
    while not ancestor.exists():  # mkdir -p would start at the nearest existing ancestor
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UsageError(f"{command}: {flag} {path}: {ancestor} is not a directory")
    try:
        # A real write, not os.access: it also sees read-only file systems, and root.
        with tempfile.NamedTemporaryFile(dir=ancestor, prefix=".ftws-probe-"):
            pass
    except OSError as exc:
        raise UsageError(f"{command}: {flag} {path}: cannot write in {ancestor} ({exc.strerror or exc})") from None


def check_output_file(command: str, flag: str, path: Path, inputs=()) -> None:
    """Refuse, before anything is computed, an output file that cannot or must not be written.

    ``path`` must be a regular file or not exist (not a directory, FIFO or
    device), must not be one of ``inputs`` (the files the command reads),
    and its directory must take new files.
    """
    if path.is_dir():
        raise UsageError(f"{command}: {flag} {path} is a directory; name a file (e.g. {path / 'result.h5'})")
    if path.exists() and not path.is_file():
        raise UsageError(f"{command}: {flag} {path} is not a regular file (a FIFO, device or socket); name a file")
    for source in inputs:
        if source is not None and path.exists() and Path(source).exists() and path.samefile(source):
            raise UsageError(f"{command}: {flag} {path} is the input file {source}; name another file")
    _writable_directory(command, flag, path, path.parent)


def check_output_directory(command: str, flag: str, path: Path) -> None:
    """Refuse, before anything is computed, an output directory that is a file or cannot be written."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"{command}: {flag} {path} exists and is not a directory; name a directory")
    _writable_directory(command, flag, path, path)


def check_result_size(command: str, flag: str, value, nbytes: float) -> None:
    """Refuse a request whose result file would hold about ``nbytes``, above MAX_RESULT_BYTES."""
    if nbytes > MAX_RESULT_BYTES:
        raise UsageError(
            f"{command}: {flag} {value} would write a result file of about {byte_text(nbytes)}, more than the "
            f"{byte_text(MAX_RESULT_BYTES)} allowed; lower {flag}"
        )
