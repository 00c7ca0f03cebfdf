"""Saving and loading any result: the table of result kinds.

Every kind of result defines its :class:`ftws.io.hdf5.ResultKind` next to
its class; :data:`KINDS` lists them all, so :func:`load` reads any file
whatever the caller has imported.
"""

from __future__ import annotations

from pathlib import Path

from ftws.io import hdf5
from ftws.io.hdf5 import ResultKind
from ftws.maps import curve, locked, max_k_map, spatial, task, voxels
from ftws.platforms import results as platform_results

KINDS: dict[str, ResultKind] = {
    entry.kind: entry for entry in (curve.RESULT_KIND, locked.RESULT_KIND, spatial.RESULT_KIND, max_k_map.RESULT_KIND)
}
KINDS[voxels.RESULT_KIND.kind] = voxels.RESULT_KIND
KINDS[task.RESULT_KIND.kind] = task.RESULT_KIND
KINDS[platform_results.RESULT_KIND.kind] = platform_results.RESULT_KIND


def kind_of(result) -> ResultKind:
    """The entry of :data:`KINDS` for ``result``'s type (a TypeError for a type no entry has)."""
    for entry in KINDS.values():
        if type(result) is entry.cls:
            return entry
    for entry in KINDS.values():
        if isinstance(result, entry.cls):
            return entry
    known = ", ".join(sorted(e.cls.__name__ for e in KINDS.values()))
    raise TypeError(f"cannot save a {type(result).__name__}: not a result type ftws stores ({known})")


def save(result, path) -> Path:
    """Write ``result`` (a :class:`ftws.MaxKCurve`, :class:`ftws.LockedJointFTWS` or
    :class:`ftws.SpatialFTWS`) to the HDF5 file ``path``, atomically, and return the path.

    Missing folders are created.  The file is written under a temporary name
    beside ``path`` and moved over it only when complete, so an existing file
    is never left half-written.  The format: ``docs/hdf5.md``.
    """
    return hdf5.write_result(result, path, kind_of(result))


def load(path):
    """The result stored in the HDF5 file ``path``: a MaxKCurve, LockedJointFTWS or SpatialFTWS.

    A missing file, a file that is not HDF5, an HDF5 file that is not an ftws
    result, or a corrupt one is a ValueError naming the path.  The result's
    ``metadata`` holds the file's provenance.
    """
    return hdf5.read_result(path, KINDS)


def read_header(path) -> hdf5.Header:
    """What a result file says about itself (kind, request, inputs, provenance, dataset shapes)."""
    return hdf5.read_header(path)
