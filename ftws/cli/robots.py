"""``ftws robots``: the catalog of named robots."""

from __future__ import annotations

import argparse

from ftws.cli.common import Command, out
from ftws.designs.catalog import catalog


# --------------------------------------------------------------- robots
def add_arguments(p: argparse.ArgumentParser) -> None:
    pass


def run(args) -> int:
    rows = [("name", "type", "n", "m", "k", "K_opt", "description")]
    for name, entry in catalog.items():
        robot = entry.robot
        rows.append(
            (
                name,
                type(robot).__name__,
                str(robot.n_joints),
                str(robot.task_dim),
                str(entry.failures),
                "-" if entry.k_opt is None else f"{entry.k_opt:.6g}",
                entry.description,
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    for row in rows:
        out("  ".join(cell.ljust(w) for cell, w in zip(row, widths)) + "  " + row[-1])
    out(
        "", "n joints, m task dimensions, k the failures (locked joints) the design is made for, K_opt its optimal K_k."
    )
    return 0


COMMAND = Command("robots", "list the robot catalog", add_arguments, run)
