"""The HDF5 format of result files, shared by every kind of result.

Layout of every file (any kind of result)::

    /                   attrs  ftws_format = "ftws-result", ftws_format_version,
                               kind, request (JSON: the cache key),
                               ftws_revision (the numerics that computed it),
                               ftws_digest, ftws_digest_parts (see "Trust")
    /inputs             attrs  every input of the computation (kind-specific)
    /provenance         attrs  what produced it: versions, devices, wall time ...
    /<datasets>                the arrays of the result (kind-specific)

Attributes are native HDF5 scalars (str, int, float, bool) where the value
is one; anything nested (dicts, lists, None) is stored as a JSON string and
its name listed in the object's ``json_attrs`` attribute, so
:func:`read_attrs` restores exactly what :func:`write_attrs` was given.

Each kind of result describes its own ``inputs`` and datasets with a
:class:`ResultKind`, built from the kind's field table in :mod:`ftws.results`;
the table of all kinds is :data:`ftws.results.kinds.KINDS`.

Trust: every non-empty array dataset carries HDF5's Fletcher-32 checksum
filter, which HDF5 verifies whenever it is read; :func:`read_result` reads
every dataset once and checks cheap invariants of the values (``max_k`` is
the row minimum of ``sigmas``, K >= 0).  Fletcher-32 covers dataset chunks
only, and h5py rewrites it with any edit, so format 3 adds a digest: a
SHA-256 of every part of the file (the attributes of each group, each
dataset's dtype, shape, values and attributes) in ``ftws_digest_parts``
(JSON, part name -> hex digest) and one SHA-256 over those in
``ftws_digest``, computed from the file as written and checked on every
read (:func:`digest_differences` names the parts that differ).  The digest
guards against damage and careless edits, not against someone who rewrites
it on purpose.  A damaged file is a :class:`CorruptResultError` (a
ValueError naming the file), never a result.  Files of formats 1 and 2 have
no digest: :func:`read_result` reads them with an
:class:`UnverifiedResultWarning` saying what was not verified.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ftws.io.atomic import atomic_write

FORMAT = "ftws-result"
# 2: Fletcher-32 checksums on the datasets, the ftws_revision attribute.  3: the digest over every attribute
# and dataset.  Files of versions 1 and 2 still load, unverified.
FORMAT_VERSION = 3
DIGEST_VERSION = 3  # the first format version that carries a digest
# The revision of the numerics behind stored values: bump it whenever a change to a kernel, the
# refinement or a map changes the numbers a request gives (not for speed-ups that keep them).
# It is part of the cache key: a file of another revision is recomputed, never reused.
RESULT_REVISION = 1
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


class CorruptResultError(ValueError):
    """A file that is an ftws result, or starts as one, but whose contents cannot be trusted."""


class UnverifiedResultWarning(UserWarning):
    """A result file was read without a digest (formats 1 and 2): its attributes could not be verified."""


# ------------------------------------------------------- kinds of result
@dataclasses.dataclass(frozen=True)
class ResultKind:
    """How one kind of result goes to and comes from an HDF5 file.

    ``to_h5(result, root)`` writes the ``inputs`` group and the datasets
    into the open root group; ``from_h5(root, metadata)`` rebuilds the
    result (``metadata`` is the provenance dict, with ``request`` put back).
    ``summary(result)`` gives (label, text) lines for ``ftws info``.
    ``request(result)`` is the cache key stored at the root.
    """

    kind: str
    cls: type
    to_h5: Callable[[Any, h5py.Group], None]
    from_h5: Callable[[h5py.Group, dict], Any]
    summary: Callable[[Any], list] | None = None
    request: Callable[[Any], dict | None] = lambda result: getattr(result, "metadata", {}).get("request")
    metadata: Callable[[Any], dict] = lambda result: dict(getattr(result, "metadata", {}))


# ------------------------------------------------------------- attributes
def _jsonable(value):
    """json.dumps default: numpy scalars and arrays become Python values."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, set, frozenset)):
        return list(value)
    raise TypeError(f"cannot store {value!r} ({type(value).__name__}) in a result file attribute")


def to_json(value) -> str:
    return json.dumps(value, default=_jsonable, sort_keys=True)


def write_attrs(obj: h5py.HLObject, values: dict) -> None:
    """Set ``values`` as attributes of ``obj``; nested ones as JSON (see module doc)."""
    encoded = []
    for key, value in values.items():
        if isinstance(value, (str, bool, np.bool_)):
            obj.attrs[key] = value
        elif isinstance(value, (int, np.integer)):
            obj.attrs[key] = np.int64(value)
        elif isinstance(value, (float, np.floating)):
            obj.attrs[key] = np.float64(value)
        else:
            obj.attrs[key] = to_json(value)
            encoded.append(key)
    obj.attrs["json_attrs"] = to_json(sorted(encoded))


def read_attrs(obj: h5py.HLObject) -> dict:
    """The dict :func:`write_attrs` stored on ``obj``."""
    encoded = set(json.loads(obj.attrs["json_attrs"])) if "json_attrs" in obj.attrs else set()
    out = {}
    for key, value in obj.attrs.items():
        if key == "json_attrs":
            continue
        if key in encoded:
            value = json.loads(value)
        elif isinstance(value, bytes):
            value = value.decode()
        elif isinstance(value, np.generic):
            value = value.item()
        out[key] = value
    return out


def write_dataset(group: h5py.Group, name: str, data, description: str) -> h5py.Dataset:
    """A dataset with a one-line ``description`` attribute: what it holds, in the terms of the docs, and its shape.

    Checksummed (Fletcher-32) where HDF5 allows a filter: arrays of at least one element.
    """
    data = np.asarray(data)
    checksum = data.ndim > 0 and data.size > 0
    ds = group.create_dataset(name, data=data, fletcher32=checksum, chunks=True if checksum else None)
    ds.attrs["description"] = description
    return ds


# ------------------------------------------------------------ save / load
@dataclasses.dataclass(frozen=True)
class Header:
    """What a result file says about itself, without reading its arrays."""

    path: Path
    kind: str
    format_version: int
    request: dict | None
    inputs: dict
    metadata: dict
    datasets: dict  # name -> (shape, dtype)
    revision: int | None = None  # RESULT_REVISION of the ftws that wrote it; None before format 2
    digest: str | None = None  # the file's SHA-256 digest (ftws_digest); None before format 3


def write_result(result, path, entry: ResultKind) -> Path:
    """Write ``result`` as a result of kind ``entry`` to the HDF5 file ``path`` (atomically).

    The file is written under a temporary name in the same folder and moved
    over ``path`` only when complete, so an existing file is never left
    half-written, whatever happens during the write.  An existing file that
    is not HDF5 (a robot file, notes) is never replaced.
    """
    path = Path(path).expanduser()
    path.parent.mkdir(parents=True, exist_ok=True)
    refuse_non_hdf5(path)
    metadata = entry.metadata(result)
    request = entry.request(result)
    metadata.pop("request", None)  # stored once, at the root
    metadata.pop("cache", None)  # how this copy was obtained, not what produced it
    with atomic_write(path, suffix=".tmp") as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["ftws_format"] = FORMAT
            f.attrs["ftws_format_version"] = np.int64(FORMAT_VERSION)
            f.attrs["kind"] = entry.kind
            f.attrs["request"] = to_json(request)
            f.attrs["ftws_revision"] = np.int64(RESULT_REVISION)
            write_attrs(f.create_group("provenance"), metadata)
            entry.to_h5(result, f)
            write_digest(f)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
    return path


def _has_hdf5_signature(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(len(_HDF5_SIGNATURE)) == _HDF5_SIGNATURE
    except OSError:
        return False


def refuse_non_hdf5(path: Path) -> None:
    target = path.resolve() if path.is_symlink() else path
    if target.is_file() and target.stat().st_size > 0 and not _has_hdf5_signature(target):
        raise ValueError(
            f"{path} exists and is not an HDF5 file (a robot file? notes?); refusing to replace it with a "
            "result: choose another file, or delete it first"
        )


def _open(path) -> h5py.File:
    path = Path(path).expanduser()
    if not path.exists():
        raise ValueError(f"{path}: no such file")
    if path.is_dir():
        raise ValueError(f"{path} is a directory, not an ftws result file")
    if not os.access(path, os.R_OK):  # else h5py's OSError would read as "not an HDF5 file"
        raise PermissionError(f"{path}: permission denied (it cannot be read)")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        if _has_hdf5_signature(path):  # an HDF5 file that does not open: truncated or damaged
            raise CorruptResultError(f"{path} is a corrupt or incomplete HDF5 file ({exc})") from None
        raise ValueError(f"{path} is not an ftws result file: not readable as HDF5 ({exc})") from None
    try:
        marker = f.attrs.get("ftws_format")
        if marker != FORMAT:
            raise ValueError(f"{path} is an HDF5 file but not an ftws result (no ftws_format={FORMAT!r} attribute)")
        version = int(f.attrs.get("ftws_format_version", -1))
        if not 1 <= version <= FORMAT_VERSION:
            raise ValueError(
                f"{path} has ftws result format version {version}; this ftws reads versions "
                f"1..{FORMAT_VERSION} (upgrade ftws)"
            )
    except BaseException:
        f.close()
        raise
    return f


def _corrupt(path, exc) -> CorruptResultError:
    return CorruptResultError(f"{path} is a corrupt or incomplete ftws result file ({type(exc).__name__}: {exc})")


def read_header(path) -> Header:
    """The kind, request, inputs, provenance and dataset shapes of a result file."""
    path = Path(path).expanduser()
    with _open(path) as f:
        try:
            request = json.loads(f.attrs["request"])
            metadata = read_attrs(f["provenance"])
            inputs = read_attrs(f["inputs"]) if "inputs" in f else {}
            datasets = {}

            def note(name, obj):
                if isinstance(obj, h5py.Dataset):
                    datasets[name] = (obj.shape, str(obj.dtype))

            f.visititems(note)
            revision = int(f.attrs["ftws_revision"]) if "ftws_revision" in f.attrs else None
            digest = str(f.attrs[DIGEST]) if DIGEST in f.attrs else None
            return Header(
                path,
                str(f.attrs["kind"]),
                int(f.attrs["ftws_format_version"]),
                request,
                inputs,
                metadata,
                datasets,
                revision,
                digest,
            )
        except (KeyError, OSError, TypeError, json.JSONDecodeError) as exc:
            raise _corrupt(path, exc) from None


def read_result(path, kinds: dict[str, ResultKind]):
    """The result stored in ``path``, read by its entry in ``kinds`` (a ValueError naming the path if it is
    not an ftws result or of a kind not in ``kinds``, or if it fails its checks: checksums, invariants,
    digest, the kind's own checks of shapes and inputs).

    A file without a digest (formats 1 and 2) is read with an :class:`UnverifiedResultWarning`.
    """
    path = Path(path).expanduser()
    with _open(path) as f:
        kind = f.attrs.get("kind")
        if kind not in kinds:
            if len(kinds) == 1:  # the cache, asking for one kind: say which, not "cannot read"
                raise ValueError(
                    f"{path} holds a result of kind {kind!r}, not the {next(iter(kinds))} asked for; "
                    "overwrite=True (CLI: --force) replaces it, or choose another file"
                )
            known = ", ".join(sorted(kinds))
            differences = _safe_differences(f)
            if differences:  # a damaged kind attribute, not a kind from another ftws
                failed = "; ".join(differences)
                raise CorruptResultError(
                    f"{path} is a corrupt or incomplete ftws result file: it fails its digest ({failed})"
                )
            raise ValueError(f"{path} holds a result of kind {kind!r}, which this ftws cannot read (known: {known})")
        try:
            verify(f)
            differences = digest_differences(f)
            if differences:
                raise CorruptResultError(f"corrupt or incomplete: it fails its digest ({'; '.join(differences)})")
            if DIGEST not in f.attrs:
                warnings.warn(
                    f"{path} has no digest (result format {int(f.attrs['ftws_format_version'])}, before "
                    f"{DIGEST_VERSION}): its datasets' checksums and invariants were verified, its attributes "
                    "(robot, inputs, request, provenance) were not; re-save it to add one "
                    "(ftws.save(ftws.load(path), path))",
                    UnverifiedResultWarning,
                    stacklevel=3,
                )
            metadata = read_attrs(f["provenance"])
            request = json.loads(f.attrs["request"])
            if request is not None:
                metadata["request"] = request
            return kinds[kind].from_h5(f, metadata)
        except CorruptResultError as exc:
            raise CorruptResultError(f"{path}: {exc}") from None
        except (KeyError, OSError, TypeError, ValueError, json.JSONDecodeError) as exc:
            raise _corrupt(path, exc) from None


# ------------------------------------------------------------------ digest
DIGEST = "ftws_digest"
DIGEST_PARTS = "ftws_digest_parts"
# Attributes that only link dimension scales to datasets (object references, which have no stable bytes).
_LINKS = frozenset({"DIMENSION_LIST", "REFERENCE_LIST"})


def _framed(hasher, data: bytes) -> None:
    """Feed ``data`` with its length first, so that no two different sequences of pieces hash alike."""
    hasher.update(len(data).to_bytes(8, "little"))
    hasher.update(data)


def _value_bytes(hasher, value) -> None:
    if isinstance(value, str):
        _framed(hasher, b"str:" + value.encode())
    elif isinstance(value, bytes):
        _framed(hasher, b"bytes:" + value)
    else:
        array = np.asarray(value)
        _framed(hasher, f"{array.dtype.str}{array.shape}".encode())
        if array.dtype.kind == "O":  # variable-length strings (or bytes)
            for item in array.ravel():
                _value_bytes(hasher, item.decode() if isinstance(item, bytes) else str(item))
        else:
            _framed(hasher, np.ascontiguousarray(array).tobytes())


def _attrs_digest(hasher, obj, skip=frozenset()) -> None:
    for key in sorted(obj.attrs.keys()):
        if key in skip or key in _LINKS:
            continue
        _framed(hasher, key.encode())
        _value_bytes(hasher, obj.attrs[key])


def digest_parts(f: h5py.File) -> dict[str, str]:
    """The SHA-256 of every part of an open result file: each group's attributes, each dataset whole.

    Part names are HDF5 paths ("/", "/inputs", "/max_k", ...).  The digest
    attributes themselves are left out, and so are the attributes that only
    link dimension scales (``DIMENSION_LIST``, ``REFERENCE_LIST``).
    """
    parts = {}
    root = hashlib.sha256()
    _attrs_digest(root, f, skip=frozenset({DIGEST, DIGEST_PARTS}))
    parts["/"] = root.hexdigest()

    def visit(name, obj):
        hasher = hashlib.sha256()
        if isinstance(obj, h5py.Dataset):
            _framed(hasher, b"dataset")
            _value_bytes(hasher, obj[()])
        else:
            _framed(hasher, b"group")
        _attrs_digest(hasher, obj)
        parts["/" + name] = hasher.hexdigest()

    f.visititems(visit)
    return dict(sorted(parts.items()))


def digest_of(parts: dict[str, str]) -> str:
    """The one digest of a file: the SHA-256 of its parts' digests."""
    return hashlib.sha256(to_json(parts).encode()).hexdigest()


def write_digest(f: h5py.File) -> None:
    """Store the digest of an open result file, computed from the file as written (module doc)."""
    parts = digest_parts(f)
    f.attrs[DIGEST_PARTS] = to_json(parts)
    f.attrs[DIGEST] = digest_of(parts)


def _part_name(name: str) -> str:
    if name == "/":
        return "the root attributes (kind, request, format)"
    return f"{name[1:]!r}"


def digest_differences(f: h5py.File) -> list[str]:
    """What in an open result file differs from its digest: one line per part (empty when it matches).

    A file of a format before the digest has nothing to check (empty); a
    format-3 file without its digest is one difference.
    """
    version = int(f.attrs.get("ftws_format_version", 1))
    if DIGEST not in f.attrs and DIGEST_PARTS not in f.attrs:
        return [] if version < DIGEST_VERSION else ["the digest is missing (it was removed after writing)"]
    try:
        stored = json.loads(f.attrs[DIGEST_PARTS])
        total = str(f.attrs[DIGEST])
    except (KeyError, TypeError, ValueError):
        return ["the digest attributes are damaged"]
    if not isinstance(stored, dict):
        return ["the digest attributes are damaged"]
    found = digest_parts(f)
    out = []
    for name in sorted(set(stored) | set(found)):
        if name not in found:
            out.append(f"{_part_name(name)} is missing")
        elif name not in stored:
            out.append(f"{_part_name(name)} was added after writing")
        elif stored[name] != found[name]:
            out.append(f"{_part_name(name)} differs from what was written")
    if not out and digest_of(stored) != total:
        out.append("the digest of the parts (ftws_digest) differs from what was written")
    return out


def file_digest_differences(path) -> list[str]:
    """:func:`digest_differences` of the result file ``path`` (empty when it matches, or has no digest)."""
    with _open(Path(path).expanduser()) as f:
        return _safe_differences(f)


def check_file(path, kinds: dict[str, ResultKind]) -> list[tuple[str, str]]:
    """Every check of a result file, one (check, outcome) line each, for ``ftws info --verify``.

    The outcome starts with "ok", "not checked" or "FAILED".  Checked: the
    datasets' checksums and invariants, the digest (part by part), and the
    kind's own reading (shapes, inputs against the request).
    """
    path = Path(path).expanduser()
    lines: list[tuple[str, str]] = []
    with _open(path) as f:
        try:
            verify(f)
            lines.append(("checksums", "ok: every dataset reads back whole and its values are consistent"))
        except (CorruptResultError, OSError, KeyError, TypeError, ValueError) as exc:
            lines.append(("checksums", f"FAILED: {exc}"))
        if DIGEST not in f.attrs and int(f.attrs.get("ftws_format_version", 1)) < DIGEST_VERSION:
            lines.append(
                (
                    "digest",
                    f"not checked: format {int(f.attrs.get('ftws_format_version', 1))} files have none, so the "
                    "attributes (robot, inputs, request, provenance) are unverified",
                )
            )
        else:
            differences = _safe_differences(f)
            if differences:
                lines.extend(("digest", f"FAILED: {line}") for line in differences)
            else:
                lines.append(("digest", f"ok: {len(json.loads(f.attrs[DIGEST_PARTS]))} parts, {f.attrs[DIGEST]}"))
    if any(outcome.startswith("FAILED") for _, outcome in lines):
        lines.append(("contents", "not checked: the file failed the checks above"))
        return lines
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnverifiedResultWarning)  # said above, line "digest"
            read_result(path, kinds)
        lines.append(("contents", "ok: shapes agree with the grid and failure sets, inputs with the request"))
    except ValueError as exc:
        lines.append(("contents", f"FAILED: {exc}"))
    return lines


def _safe_differences(f: h5py.File) -> list[str]:
    try:
        return digest_differences(f)
    except (KeyError, OSError, TypeError, ValueError) as exc:
        return [f"it cannot be read whole ({type(exc).__name__}: {exc})"]


def verify(f: h5py.File) -> None:
    """Read every dataset (HDF5 checks its checksum on the way) and check the values' invariants.

    A format-2 file must carry a checksum on every array that can have one.
    An OSError (a checksum mismatch, a damaged chunk) or a
    :class:`CorruptResultError` says what is wrong.
    """
    checked = int(f.attrs.get("ftws_format_version", 1)) >= 2
    arrays = {}

    def read(name, obj):
        if isinstance(obj, h5py.Dataset):
            if checked and obj.ndim > 0 and obj.size > 0 and not obj.fletcher32:
                raise CorruptResultError(f"dataset {name!r} has lost its checksum")
            arrays[name] = obj[()]

    f.visititems(read)
    _check_invariants(arrays)


def _check_invariants(arrays: dict) -> None:
    """K is a minimum of singular values: >= 0, and ``max_k`` is the row minimum of ``sigmas``."""
    for name in ("max_k", "sigmas"):
        values = arrays.get(name)
        if values is not None and np.issubdtype(values.dtype, np.floating) and np.any(values < 0):
            raise CorruptResultError(f"{name} holds negative values ({values[values < 0][:3]}), but K >= 0")
    max_k, sigmas = arrays.get("max_k"), arrays.get("sigmas")
    if max_k is None or sigmas is None or sigmas.ndim != 2 or max_k.shape != sigmas.shape[:1] or not sigmas.size:
        return
    row_min = sigmas.min(axis=1)  # NaN where the bin is empty, as when it was computed
    same = (max_k == row_min) | (np.isnan(max_k) & np.isnan(row_min))
    if not same.all():
        bad = int(np.argmin(same))
        raise CorruptResultError(
            f"max_k is not the minimum of sigmas in bin {bad} ({max_k[bad]!r} vs {row_min[bad]!r}): the values "
            "were changed after they were computed"
        )
