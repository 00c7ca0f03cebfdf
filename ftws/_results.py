"""Result files: one HDF5 file per result, and the cache built on them.

Layout of every file (any kind of result)::

    /                   attrs  ftws_format = "ftws-result", ftws_format_version,
                               kind, request (JSON: the cache key)
    /inputs             attrs  every input of the computation (kind-specific)
    /provenance         attrs  what produced it: versions, devices, wall time ...
    /<datasets>                the arrays of the result (kind-specific)

Attributes are native HDF5 scalars (str, int, float, bool) where the value
is one; anything nested (dicts, lists, None) is stored as a JSON string and
its name listed in the object's ``json_attrs`` attribute, so
:func:`read_attrs` restores exactly what :func:`write_attrs` was given.

Kinds of result register here (:func:`register`) with a writer and a reader
of their ``inputs`` and datasets; :func:`save`, :func:`load` and
:func:`cached` are generic over them.  ``MaxKCurve`` is the first kind.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

import h5py
import numpy as np

from ._curve import MaxKCurve
from ._grid import JointGrid
from ._robots import robot_from_description

FORMAT = "ftws-result"
FORMAT_VERSION = 1

# How often cached() served a file ("hit"), computed a missing one ("miss")
# or recomputed over an existing one ("overwrite"); the CLI reports it.
CACHE_EVENTS: collections.Counter = collections.Counter()


# ------------------------------------------------------------ the registry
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


KINDS: dict[str, ResultKind] = {}


def register(kind: str, cls: type, to_h5, from_h5, *, summary=None, request=None, metadata=None) -> ResultKind:
    """Make results of class ``cls`` savable and loadable as ``kind``."""
    if not isinstance(kind, str) or not kind:
        raise ValueError(f"a result kind must be a non-empty string, got {kind!r}")
    for other in KINDS.values():
        if other.cls is cls and other.kind != kind:
            raise ValueError(f"{cls.__name__} is already registered as result kind {other.kind!r}")
    extra = {k: v for k, v in (("request", request), ("metadata", metadata)) if v is not None}
    entry = ResultKind(kind, cls, to_h5, from_h5, summary, **extra)
    KINDS[kind] = entry
    return entry


def kind_of(result) -> ResultKind:
    for entry in KINDS.values():
        if type(result) is entry.cls:
            return entry
    for entry in KINDS.values():
        if isinstance(result, entry.cls):
            return entry
    known = ", ".join(sorted(e.cls.__name__ for e in KINDS.values()))
    raise TypeError(f"cannot save a {type(result).__name__}: not a registered result type ({known})")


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
    """A dataset with a one-line ``description`` attribute (what it means in SPEC terms)."""
    ds = group.create_dataset(name, data=np.asarray(data))
    ds.attrs["description"] = description
    return ds


def dataset_reader(group: h5py.Group) -> Callable[[str], np.ndarray]:
    """``read(name)``: the dataset ``name`` of ``group``, read whole into a numpy array."""
    return lambda name: np.asarray(group[name][()])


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


@contextlib.contextmanager
def atomic_write(path: Path, suffix: str = ""):
    """Yield a temporary path beside ``path``; on success it replaces ``path``, on any error it is removed.

    So an interrupted or failed write never leaves a half-written file, and never touches the old one.
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        yield tmp
        # mkstemp makes the file private (0600); give it the usual permissions.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def save(result, path) -> Path:
    """Write ``result`` to the HDF5 file ``path`` (atomically) and return the path.

    The file is written under a temporary name in the same folder and moved
    over ``path`` only when complete, so an existing file is never left
    half-written, whatever happens during the write.
    """
    entry = kind_of(result)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    metadata = entry.metadata(result)
    request = entry.request(result)
    metadata.pop("request", None)  # stored once, at the root
    with atomic_write(path, suffix=".tmp") as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["ftws_format"] = FORMAT
            f.attrs["ftws_format_version"] = np.int64(FORMAT_VERSION)
            f.attrs["kind"] = entry.kind
            f.attrs["request"] = to_json(request)
            write_attrs(f.create_group("provenance"), metadata)
            entry.to_h5(result, f)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
    return path


def _open(path) -> h5py.File:
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such file")
    if path.is_dir():
        raise ValueError(f"{path} is a directory, not an ftws result file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ValueError(f"{path} is not an ftws result file: not readable as HDF5 ({exc})") from None
    try:
        marker = f.attrs.get("ftws_format")
        if marker != FORMAT:
            raise ValueError(f"{path} is an HDF5 file but not an ftws result (no ftws_format={FORMAT!r} "
                             "attribute)")
        version = int(f.attrs.get("ftws_format_version", -1))
        if not 1 <= version <= FORMAT_VERSION:
            raise ValueError(f"{path} has ftws result format version {version}; this ftws reads versions "
                             f"1..{FORMAT_VERSION} (upgrade ftws)")
    except BaseException:
        f.close()
        raise
    return f


def _corrupt(path, exc) -> ValueError:
    return ValueError(f"{path} is a corrupt or incomplete ftws result file ({type(exc).__name__}: {exc})")


def read_header(path) -> Header:
    """The kind, request, inputs, provenance and dataset shapes of a result file."""
    path = Path(path)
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
            return Header(path, str(f.attrs["kind"]), int(f.attrs["ftws_format_version"]), request, inputs,
                          metadata, datasets)
        except (KeyError, OSError, TypeError, json.JSONDecodeError) as exc:
            raise _corrupt(path, exc) from None


def load(path):
    """The result stored in ``path`` (a ValueError naming the path if it is not one)."""
    path = Path(path)
    with _open(path) as f:
        kind = f.attrs.get("kind")
        if kind not in KINDS:
            known = ", ".join(sorted(KINDS))
            raise ValueError(f"{path} holds a result of kind {kind!r}, which this ftws cannot read (known: "
                             f"{known})")
        try:
            metadata = read_attrs(f["provenance"])
            request = json.loads(f.attrs["request"])
            if request is not None:
                metadata["request"] = request
            return KINDS[kind].from_h5(f, metadata)
        except (KeyError, OSError, TypeError, ValueError, json.JSONDecodeError) as exc:
            raise _corrupt(path, exc) from None


# ------------------------------------------------------------------ cache
def _canonical(value):
    """The value as JSON gives it back (tuples become lists, numpy scalars Python)."""
    return json.loads(to_json(value))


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
    same = stored == wanted or (isinstance(stored, float) and isinstance(wanted, float)
                                and math.isnan(stored) and math.isnan(wanted))
    return [] if same else [f"{prefix or 'request'}: file has {stored!r}, requested {wanted!r}"]


def cached(path, request: dict, compute: Callable[[], Any], overwrite: bool = False):
    """The result of ``request``: loaded from ``path`` if it holds it, else computed and saved there.

    A file at ``path`` that holds a different request, or that is not an
    ftws result, is an error (naming the path and what differs) unless
    ``overwrite=True``, which recomputes and replaces it.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        header = read_header(path)
        differences = _differences(header.request, _canonical(request))
        if differences:
            raise ValueError(f"{path} holds a different result ({'; '.join(differences)}); pass "
                             "overwrite=True (CLI: --force) to replace it, or choose another file")
        CACHE_EVENTS["hit"] += 1
        return load(path)
    CACHE_EVENTS["overwrite" if path.exists() else "miss"] += 1
    result = compute()
    save(result, path)
    return result


# ------------------------------------------------------- kind: MaxKCurve
def _grid_from_description(desc: dict) -> JointGrid:
    """Inverse of ``JointGrid.describe()`` (the arm's joint count is len(fixed))."""
    return JointGrid(n_joints=len(desc["fixed"]), joints=tuple(int(j) for j in desc["joints"]),
                     resolution=tuple(int(r) for r in desc["resolution"]),
                     lower=tuple(float(x) for x in desc["lower"]), upper=tuple(float(x) for x in desc["upper"]),
                     periodic=tuple(bool(p) for p in desc["periodic"]),
                     fixed=tuple(float(x) for x in desc["fixed"]))


def _curve_to_h5(curve: MaxKCurve, root: h5py.Group) -> None:
    robot = curve.robot
    write_attrs(root.create_group("inputs"), {
        "robot": robot.describe(), "robot_type": type(robot).__name__, "n_joints": robot.n_joints,
        "task_dim": robot.task_dim, "failures": curve.failures, "grid": curve.grid.describe(),
        "grid_size": curve.grid.size, "bins": curve.bins, "dtype": curve.dtype, "name": curve.name,
        "k_opt": curve.k_opt})
    write_dataset(root, "bin_edges", curve.bin_edges, "edges of the distance bins on [0, reach], (B + 1,)")
    write_dataset(root, "distance", curve.distance, "bin centres d, (B,)")
    write_dataset(root, "max_k", curve.max_k,
                  "M_k(d): the largest K_k = min_F sigma_min(^F J) over the grid points in the bin; NaN "
                  "where the bin holds no grid point, (B,)")
    write_dataset(root, "argmax_q", curve.argmax_q,
                  "the configuration (all n joint angles, rad) attaining max_k, (B, n)")
    write_dataset(root, "argmax_distance", curve.argmax_distance, "|p| at argmax_q, inside its bin, (B,)")
    write_dataset(root, "sigmas", curve.sigmas,
                  "^F sigma_m at argmax_q for every failure set F (columns in failure_sets order), (B, C)")
    write_dataset(root, "failure_sets", np.asarray(curve.failure_sets, dtype=np.int64).reshape(-1, curve.failures),
                  "the C(n, k) failure sets, 0-based joint indices, in itertools.combinations order, (C, k)")
    write_dataset(root, "critical_failure", curve.critical_failure,
                  "index into failure_sets of the set attaining K at argmax_q; -1 for empty bins, (B,)")
    from ._regions import write_regions

    write_regions(curve, root)  # W(K_opt), W(0.9 K_opt) under /ft_regions, when K_opt is known


def _curve_from_h5(root: h5py.Group, metadata: dict) -> MaxKCurve:
    inputs = read_attrs(root["inputs"])

    array = dataset_reader(root)

    return MaxKCurve(robot=robot_from_description(inputs["robot"]), failures=int(inputs["failures"]),
                     bin_edges=array("bin_edges"), max_k=array("max_k"), argmax_q=array("argmax_q"),
                     argmax_distance=array("argmax_distance"), sigmas=array("sigmas"),
                     grid=_grid_from_description(inputs["grid"]), dtype=str(inputs["dtype"]), metadata=metadata,
                     k_opt=inputs["k_opt"], name=inputs["name"])


def failure_label(failed) -> str:
    """A failure set as in SPEC terms, with 1-based joint numbers: F = {1, 3}."""
    return "F = {" + ", ".join(str(j + 1) for j in failed) + "}"


def curve_summary(curve: MaxKCurve) -> list[tuple[str, str]]:
    """The numbers a user reads first: max K, where it peaks, which failure is critical."""
    valid = np.isfinite(curve.max_k)
    lines = [("bins", f"{curve.bins} on [0, {curve.bin_edges[-1]:.6g}], {int(valid.sum())} hold grid points")]
    if not valid.any():
        return lines + [("max K", "none: no bin holds a grid point")]
    best = int(np.nanargmax(curve.max_k))
    lines.append(("max K", f"{curve.max_k[best]:.6g} at |p| = {curve.argmax_distance[best]:.6g} "
                           f"(bin {curve.bin_edges[best]:.4g}..{curve.bin_edges[best + 1]:.4g}), "
                           f"critical {failure_label(curve.failure_sets[curve.critical_failure[best]])}"))
    lines.append(("at q (deg)", np.array2string(np.degrees(curve.argmax_q[best]), precision=2, separator=", ")))
    if curve.k_opt is not None:
        lines.append(("K_opt", f"{curve.k_opt:.6g} (max K / K_opt = {curve.max_k[best] / curve.k_opt:.6f})"))
    counts = collections.Counter(curve.critical_failure[valid].tolist())
    lines.append(("critical sets", ", ".join(f"{failure_label(curve.failure_sets[i])}: {c} bin{'s' if c > 1 else ''}"
                                             for i, c in sorted(counts.items()))))
    return lines


register("max_k_curve", MaxKCurve, _curve_to_h5, _curve_from_h5, summary=curve_summary)
