"""The result cache: a request's result is loaded from its HDF5 file when the file holds that request."""

from __future__ import annotations

import collections
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ftws.io import hdf5

# How often cached() served a file ("hit"), computed a missing one ("miss")
# or recomputed over an existing one ("overwrite"); the CLI reports it.
CACHE_EVENTS: collections.Counter = collections.Counter()


def _canonical(value):
    """The value as JSON gives it back (tuples become lists, numpy scalars Python)."""
    return json.loads(hdf5.to_json(value))


def _differences(stored, wanted, prefix="") -> list[str]:
    if isinstance(stored, dict) and isinstance(wanted, dict):
        out = []
        for key in sorted(set(stored) | set(wanted), key=str):
            name = f"{prefix}.{key}" if prefix else str(key)
            if key not in stored:
                out.append(f"{name}: not in the file, requested {wanted[key]!r}")
            elif key not in wanted:
                out.append(f"{name}: file has {stored[key]!r}, not in the request")
            else:
                out.extend(_differences(stored[key], wanted[key], name))
        return out
    same = stored == wanted or (
        isinstance(stored, float) and isinstance(wanted, float) and math.isnan(stored) and math.isnan(wanted)
    )
    return [] if same else [f"{prefix or 'request'}: file has {stored!r}, requested {wanted!r}"]


def cached(path, request: dict, compute: Callable[[], Any], kind: hdf5.ResultKind, overwrite: bool = False):
    """The result of ``request``: loaded from ``path`` if it holds it, else computed and saved there.

    ``kind`` says how a result of this request is stored.  The result says
    what happened in ``result.metadata["cache"]``: ``"hit"`` (loaded from
    the file), ``"miss"`` (computed; there was no file) or ``"overwrite"``
    (computed and written over the file); this entry is never stored.

    A file at ``path`` that holds a different request, or that is not an
    ftws result, is an error (naming the path and what differs) unless
    ``overwrite=True``, which recomputes and replaces it.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        header = hdf5.read_header(path)
        differences = _differences(header.request, _canonical(request))
        if differences:
            raise ValueError(
                f"{path} holds a different result ({'; '.join(differences)}); pass "
                "overwrite=True (CLI: --force) to replace it, or choose another file"
            )
        CACHE_EVENTS["hit"] += 1
        result = hdf5.read_result(path, {kind.kind: kind})
        result.metadata["cache"] = "hit"
        return result
    status = "overwrite" if path.exists() else "miss"
    CACHE_EVENTS[status] += 1
    result = compute()
    hdf5.write_result(result, path, kind)
    result.metadata["cache"] = status
    return result
