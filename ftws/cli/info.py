"""``ftws info FILE``: what a result file holds: inputs, provenance, summary numbers, datasets."""

from __future__ import annotations

import argparse
import json

from ftws.cli.common import Command, out
from ftws.io.results import KINDS, load, read_header


# ----------------------------------------------------------------- info
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", help="an ftws HDF5 result file")


def _format_value(value) -> str:
    if isinstance(value, float):
        return f"{value:.10g}"
    if isinstance(value, (dict, list)):
        return json.dumps(value, separators=(", ", ": "))
    return str(value)


def run(args) -> int:
    header = read_header(args.file)
    out(f"{header.path}: ftws result of kind {header.kind!r} (format version {header.format_version})")
    out("inputs:")
    for key, value in header.inputs.items():
        out(f"  {key + ':':<16} {_format_value(value)}")
    out("provenance:")
    for key, value in header.metadata.items():
        out(f"  {key + ':':<16} {_format_value(value)}")
    entry = KINDS.get(header.kind)
    if entry is not None and entry.summary is not None:
        out("summary:")
        for label, text in entry.summary(load(args.file)):
            out(f"  {label + ':':<16} {text}")
    out("datasets:")
    for name, (shape, dtype) in header.datasets.items():
        out(f"  {name + ':':<16} {dtype} {shape}")
    return 0


COMMAND = Command("info", "describe a result file: inputs, provenance, summary numbers", add_arguments, run)
