"""The result cache: a request's result is loaded from its HDF5 file when the file holds that request.

The cache key is the request (everything that determines the values) and
:data:`ftws.io.hdf5.RESULT_REVISION` (the numerics that computed them).  A
file is reused only when both match and it passes every check of
:func:`ftws.io.hdf5.read_result` (checksums, invariants, its digest, the
shapes and the inputs against the request); a damaged file, one of another
revision or one without a digest (formats 1 and 2) is recomputed with a
:class:`CacheWarning`, a file holding another request is an error.
"""

from __future__ import annotations

import collections
import json
import math
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ftws.io import hdf5
from ftws.io.atomic import target_lock

# How often cached() served a file ("hit"), computed a missing one ("miss")
# or recomputed over an existing one ("overwrite"); the CLI reports it.
CACHE_EVENTS: collections.Counter = collections.Counter()


class CacheWarning(UserWarning):
    """A cached file could not be reused (damaged, or from other numerics) and is being recomputed."""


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


def _reuse(path: Path, request: dict, kind: hdf5.ResultKind):
    """The result stored at ``path`` if it may be reused, else the reason why not (a str).

    A file holding a different request, or that is not an ftws result, is a
    ValueError: it is not this cache's to replace.
    """
    try:
        header = hdf5.read_header(path)
    except hdf5.CorruptResultError as exc:
        return str(exc)
    differences = _differences(header.request, _canonical(request))
    if differences:
        raise ValueError(
            f"{path} holds a different result ({'; '.join(differences)}); pass "
            "overwrite=True (CLI: --force) to replace it, or choose another file"
        )
    if header.revision != hdf5.RESULT_REVISION:
        return (
            f"{path} was computed by an ftws of result revision {header.revision or 'before 1'}, this one "
            f"computes revision {hdf5.RESULT_REVISION}"
        )
    if header.digest is None:
        return (
            f"{path} has no digest (result format {header.format_version}, before {hdf5.DIGEST_VERSION}), so its "
            "attributes (robot, inputs, request) cannot be verified"
        )
    try:
        return hdf5.read_result(path, {kind.kind: kind})
    except hdf5.CorruptResultError as exc:
        return str(exc)


def _hit(result):
    CACHE_EVENTS["hit"] += 1
    result.metadata["cache"] = "hit"
    return result


def cached(path, request: dict, compute: Callable[[], Any], kind: hdf5.ResultKind, overwrite: bool = False):
    """The result of ``request``: loaded from ``path`` if it holds it, else computed and saved there.

    ``kind`` says how a result of this request is stored.  The result says
    what happened in ``result.metadata["cache"]``: ``"hit"`` (loaded from
    the file), ``"miss"`` (computed; there was no file) or ``"overwrite"``
    (computed and written over the file); this entry is never stored.

    A file at ``path`` that holds a different request, or that is not an
    ftws result, is an error (naming the path and what differs) unless
    ``overwrite=True``, which recomputes and replaces it; a file that is not
    HDF5 at all (a robot file, say) is never replaced.  A file that holds
    this request but is damaged, or was computed by other numerics
    (another result revision), is recomputed with a :class:`CacheWarning`.

    Reading needs no lock, so a valid file on read-only media is served.
    Otherwise the file's lock is held from the check to the write, so a
    second run on the same file is refused
    (:class:`ftws.io.atomic.ConcurrentWriteError`) rather than racing this
    one.
    """
    path = Path(path).expanduser()
    hdf5.refuse_non_hdf5(path)  # before computing: not even overwrite=True replaces a robot file
    if path.exists() and not overwrite:
        found = _reuse(path, request, kind)  # an atomic write replaces a file whole: no lock to read it
        if not isinstance(found, str):
            return _hit(found)
    with target_lock(path):
        hdf5.refuse_non_hdf5(path)
        if path.exists() and not overwrite:
            found = _reuse(path, request, kind)  # again under the lock: another run may have written it
            if not isinstance(found, str):
                return _hit(found)
            warnings.warn(f"{found}; recomputing it", CacheWarning, stacklevel=2)
        status = "overwrite" if path.exists() else "miss"
        CACHE_EVENTS[status] += 1
        result = compute()
        hdf5.write_result(result, path, kind)
        result.metadata["cache"] = status
        return result
