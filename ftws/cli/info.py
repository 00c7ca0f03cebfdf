"""``ftws info FILE``: what a result file holds: inputs, provenance, summary numbers, datasets; ``--verify``."""

from __future__ import annotations

import argparse
import json

from ftws.cli.common import Command, out
from ftws.io.hdf5 import check_file, file_digest_differences
from ftws.results.kinds import KINDS, load, read_header


# ----------------------------------------------------------------- info
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", help="an ftws HDF5 result file")
    p.add_argument(
        "--verify",
        action="store_true",
        help="check the file and say what each check found: the datasets' checksums and invariants, the digest "
        "part by part (which attribute group or dataset differs from what was written), the shapes and the "
        "inputs against the stored request; exit status 1 when a check fails",
    )


def _format_value(value) -> str:
    if isinstance(value, float):
        return f"{value:.10g}"
    if isinstance(value, (dict, list)):
        return json.dumps(value, separators=(", ", ": "))
    return str(value)


def run(args) -> int:
    if args.verify:
        return _verify(args.file)
    header = read_header(args.file)
    out(f"{header.path}: ftws result of kind {header.kind!r} (format version {header.format_version})")
    out("inputs:")
    for key, value in header.inputs.items():
        out(f"  {key + ':':<16} {_format_value(value)}")
    out("provenance:")
    for key, value in header.metadata.items():
        out(f"  {key + ':':<16} {_format_value(value)}")
    entry = KINDS.get(header.kind)
    if entry is None:  # a kind of another ftws: its digest is still checked
        differences = file_digest_differences(args.file)
        if differences:
            raise ValueError(f"{header.path} fails its digest ({'; '.join(differences)})")
    else:
        result = load(args.file)  # every check of the file (a ValueError naming what failed)
        if entry.summary is not None:
            out("summary:")
            for label, text in entry.summary(result):
                out(f"  {label + ':':<16} {text}")
    out("datasets:")
    for name, (shape, dtype) in header.datasets.items():
        out(f"  {name + ':':<16} {dtype} {shape}")
    out(f"digest:           {header.digest or 'none (written before format 3): attributes not verified'}")
    return 0


def _verify(path) -> int:
    lines = check_file(path, KINDS)
    out(f"{path}:")
    for label, outcome in lines:
        out(f"  {label + ':':<16} {outcome}")
    failed = [f"{label}: {outcome[len('FAILED: ') :]}" for label, outcome in lines if outcome.startswith("FAILED")]
    if failed:
        raise ValueError(f"{path} fails verification ({'; '.join(failed)})")
    return 0


COMMAND = Command(
    "info",
    "describe a result file: inputs, provenance, summary numbers; --verify checks it part by part",
    add_arguments,
    run,
)
