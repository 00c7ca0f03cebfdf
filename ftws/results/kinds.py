"""The table of result kinds, saving and loading any result, and the compute-or-load step of every map.

Every kind of result has a field table (:class:`ftws.results.fields.Layout`)
next to its class; :data:`KINDS` makes each one an
:class:`ftws.io.hdf5.ResultKind` with its summary, so that :func:`load`
reads any file whatever the caller has imported, and :func:`obtained` is
what every map's ``cache=`` and ``overwrite=`` go through.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ftws.io import hdf5
from ftws.io.cache import cached
from ftws.io.hdf5 import ResultKind
from ftws.results import binned, curve, locked, platform, spatial, summaries, task
from ftws.results.fields import Layout, read_layout, write_layout


def result_kind(layout: Layout, summary: Callable[[Any], list] | None = None) -> ResultKind:
    """The :class:`ftws.io.hdf5.ResultKind` of a field table: written and read by :mod:`ftws.results.fields`."""
    return ResultKind(
        layout.kind,
        layout.cls,
        functools.partial(_write, layout=layout),
        functools.partial(_read, layout=layout),
        summary=summary,
    )


def _write(result, root, *, layout: Layout) -> None:
    write_layout(result, root, layout)


def _read(root, metadata, *, layout: Layout):
    return read_layout(root, metadata, layout)


KINDS: dict[str, ResultKind] = {
    entry.kind: entry
    for entry in (
        result_kind(curve.LAYOUT, summaries.curve_summary),
        result_kind(locked.LAYOUT, summaries.locked_summary),
        result_kind(spatial.LAYOUT, summaries.spatial_summary),
        result_kind(binned.MAP_LAYOUT, summaries.map_summary),
        result_kind(binned.VOXELS_LAYOUT, summaries.voxels_summary),
        result_kind(task.LAYOUT, summaries.task_summary),
        result_kind(platform.LAYOUT, platform.platform_summary),
    )
}


def kind_of(result) -> ResultKind:
    """The entry of :data:`KINDS` for ``result``'s type (a TypeError for a type no entry has)."""
    return kind_for(type(result))


def kind_for(cls: type) -> ResultKind:
    """The entry of :data:`KINDS` for results of type ``cls`` (a TypeError for a type no entry has)."""
    for entry in KINDS.values():
        if cls is entry.cls:
            return entry
    for entry in KINDS.values():
        if issubclass(cls, entry.cls):
            return entry
    known = ", ".join(sorted(e.cls.__name__ for e in KINDS.values()))
    raise TypeError(f"cannot save a {cls.__name__}: not a result type ftws stores ({known})")


def save(result, path) -> Path:
    """Write ``result`` (any result ftws stores: a :class:`ftws.MaxKCurve`, :class:`ftws.MaxKMap`, ...) to the
    HDF5 file ``path``, atomically, and return the path.

    Missing folders are created.  The file is written under a temporary name
    beside ``path`` and moved over it only when complete, so an existing file
    is never left half-written.  The file carries a digest of everything in
    it, checked whenever it is read.  The format: ``docs/hdf5.md``.
    """
    return hdf5.write_result(result, path, kind_of(result))


def load(path):
    """The result stored in the HDF5 file ``path`` (a :class:`ftws.MaxKCurve`, :class:`ftws.MaxKMap`, ...).

    A missing file, a file that is not HDF5, an HDF5 file that is not an ftws
    result, or one that fails its checks (checksums, digest, shapes, inputs
    against the stored request) is a ValueError naming the path and what
    failed.  A file written before the digest (formats 1 and 2) loads with an
    :class:`ftws.io.hdf5.UnverifiedResultWarning` saying what was not
    verified.  The result's ``metadata`` holds the file's provenance.
    """
    return hdf5.read_result(path, KINDS)


def read_header(path) -> hdf5.Header:
    """What a result file says about itself (kind, request, inputs, provenance, dataset shapes, digest)."""
    return hdf5.read_header(path)


def obtained(cls: type, request: dict, compute: Callable[[], Any], *, cache=None, overwrite: bool = False) -> Any:
    """The result of ``request``: ``compute()``, or loaded from the HDF5 file ``cache`` when it holds it.

    The result's ``metadata["request"]`` is ``request`` (the cache key).
    With ``cache`` (a path) the file is reused when it holds this request
    and passes its checks, else the result is computed and written there
    (:func:`ftws.io.cache.cached`: ``overwrite=True`` recomputes; the
    result's ``metadata["cache"]`` says "hit", "miss" or "overwrite").
    ``cls`` is the type of result ``compute`` returns: its entry of
    :data:`KINDS` says how it is stored.
    """

    def computed():
        result = compute()
        result.metadata["request"] = request
        return result

    if cache is None:
        return computed()
    return cached(cache, request, computed, kind_for(cls), overwrite=overwrite)
