"""What every subcommand shares: the argument types, the ROBOT text, errors, output helpers."""

from __future__ import annotations

import argparse
import dataclasses
import re
from collections.abc import Callable
from pathlib import Path

from ftws.designs.catalog import catalog, resolve

ROBOT_HELP = """\
ROBOT is one of:
  a catalog name        e.g. bg2014-3r-1 or equal-4r (list them with `ftws robots`)
  planar:a1,a2,...      a planar nR arm with these link lengths, e.g. planar:1.0,0.8,0.5
  a JSON or TOML file   a robot description, e.g. a Denavit-Hartenberg table
"""


DEFAULT_ROBOT = "bg2014-3r-1"


DEFAULT_RESULTS = Path("results")


FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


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


def resolution(text: str):
    """One int for every gridded joint, or one per joint: 64 or 64,32,32."""
    parts = [p for p in text.split(",") if p.strip()]
    if not parts:
        raise argparse.ArgumentTypeError(f"expected a positive integer or a list like 64,32,32, got {text!r}")
    values = tuple(positive_int(p.strip()) for p in parts)
    return values[0] if len(values) == 1 and "," not in text else values


def robot(text: str):
    try:
        return resolve(text)
    except (ValueError, TypeError, OSError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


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


def design_distance(curve):
    """The design distance of a catalog robot, if the curve is of one (same arm, same k)."""
    entry = catalog.get(curve.name or "")
    if entry is None or entry.failures != curve.failures or entry.robot.describe() != curve.robot.describe():
        return None
    return entry.design_distance
