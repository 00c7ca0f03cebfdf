"""Robot files: a catalog entry read from or written to JSON or TOML, and a URDF file's chain as an entry."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pathlib
import sys
from typing import Any

import numpy as np

from ftws.designs.catalog.entry import CatalogEntry
from ftws.kinematics.chain import AnyRobot, Chain
from ftws.kinematics.robots import DH, Planar, check_failures
from ftws.kinematics.urdf import load_urdf
from ftws.platforms.model import StewartPlatform
from ftws.validation import is_integer, is_real_number

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROBOT_FILE_SUFFIXES = (".json", ".toml")
_TOP_KEYS = (
    "name",
    "failures",
    "task",
    "length_scale",
    "limits",
    "k_opt",
    "design_distance",
    "design_q",
    "reference",
    "description",
    "dh",
    "planar",
    "urdf",
    "base",
    "tip",
    "platform",
)
_DH_KEYS = (
    "convention",
    "d",
    "a",
    "alpha",
    "alpha_deg",
    "offset",
    "offset_deg",
    "prismatic",
    "prismatic_range",
    "tool",
)
_PLANAR_KEYS = ("lengths",)
_PLATFORM_KEYS = ("base", "platform", "stroke", "home", "length_scale")


def _number(where: str, value, *, positive=False) -> float:
    if not is_real_number(value):
        raise ValueError(f"{where} must be a number, got {value!r}")
    if not math.isfinite(value) or (positive and value <= 0):
        raise ValueError(f"{where} must be a finite number{' > 0' if positive else ''}, got {value!r}")
    return float(value)


def _numbers(where: str, value, n: int | None = None) -> list[float]:
    if not isinstance(value, list):
        raise ValueError(f"{where} must be a list of numbers, got {value!r}")
    out = [_number(f"{where}[{i}]", v) for i, v in enumerate(value)]
    if n is not None and len(out) != n:
        raise ValueError(f"{where} must have {n} entries (one per joint), got {len(out)}: {value!r}")
    return out


def _text(where: str, value) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{where} must be a string, got {value!r}")
    return value


def _table(where: str, value, allowed) -> dict:
    if not isinstance(value, dict):
        raise ValueError(f"{where or 'the top level'} must be a table (JSON object), got {value!r}")
    unknown = [k for k in value if k not in allowed]
    if unknown:
        key = f"{where}.{unknown[0]}" if where else str(unknown[0])
        raise ValueError(f"unknown key {key!r}; allowed: {', '.join(allowed)}")
    # JSON null means "not given", as an absent key does in TOML.
    return {k: v for k, v in value.items() if v is not None}


def _angles(table: dict, key: str, n: int | None):
    """``key`` in radians or ``key_deg`` in degrees (not both)."""
    if key in table and key + "_deg" in table:
        raise ValueError(f"give dh.{key} (radians) or dh.{key}_deg (degrees), not both")
    if key + "_deg" in table:
        return [math.radians(x) for x in _numbers(f"dh.{key}_deg", table[key + "_deg"], n)]
    if key in table:
        return _numbers(f"dh.{key}", table[key], n)
    return None


def _limits(doc: dict) -> tuple | None:
    """``limits``: one [lo, hi] or "none" (JSON: also null) per joint; None when absent."""
    if "limits" not in doc:
        return None
    value = doc["limits"]
    if not isinstance(value, list):
        raise ValueError(f'limits must be a list of [lo, hi] or "none", one per joint, got {value!r}')
    out: list = []
    for j, entry in enumerate(value):
        if entry is None or (isinstance(entry, str) and entry.lower() == "none"):
            out.append(None)
        else:
            out.append(tuple(_numbers(f"limits[{j}] (joint {j + 1})", entry, 2)))
    return tuple(out)


def _robot_from_urdf(doc: dict, folder: pathlib.Path) -> Chain:
    """``urdf = "arm.urdf"`` (relative to the robot file), with optional ``base``, ``tip``, ``task``,
    ``length_scale`` and ``limits`` (which replace the URDF's)."""
    if "dh" in doc or "planar" in doc:
        raise ValueError("a robot file gives a urdf or a 'dh' / 'planar' table, not both")
    urdf = folder / _text("urdf", doc["urdf"])
    links = {key: _text(key, doc[key]) for key in ("base", "tip") if key in doc}
    robot = load_urdf(
        urdf,
        base_link=links.get("base"),
        tip_link=links.get("tip"),
        task=_text("task", doc.get("task", "position")),
        length_scale=_number("length_scale", doc["length_scale"], positive=True) if "length_scale" in doc else None,
    )
    limits = _limits(doc)
    return robot if limits is None else dataclasses.replace(robot, limits=limits)


def urdf_entry(path, base_link=None, tip_link=None) -> CatalogEntry:
    """A :class:`CatalogEntry` of a URDF file's chain (:func:`ftws.load_urdf`), named after its robot."""
    robot = load_urdf(path, base_link=base_link, tip_link=tip_link)
    name = robot.name or pathlib.Path(path).stem
    return CatalogEntry(name=name, robot=robot, description="; ".join(robot.notes), source=os.fspath(path))


def _platform_from_table(doc: dict) -> StewartPlatform:
    table = _table("platform", doc["platform"], _PLATFORM_KEYS)
    for key in ("base", "platform", "stroke"):
        if key not in table:
            raise ValueError(f"platform.{key} is missing")
    try:
        return StewartPlatform(
            base=table["base"],
            platform=table["platform"],
            stroke=tuple(table["stroke"]),
            home=table.get("home"),
            length_scale=table.get("length_scale", 1.0),
        )
    except (ValueError, TypeError) as exc:
        raise ValueError(f"platform: {exc}") from None


def _robot_from_table(doc: dict, folder: pathlib.Path | None = None) -> AnyRobot:
    if "platform" in doc:
        return _platform_from_table(doc)  # type: ignore[return-value]
    if "urdf" in doc and folder is not None:
        return _robot_from_urdf(doc, folder)
    for key in ("urdf", "base", "tip"):
        if key in doc:
            raise ValueError(f'{key!r} is a key of robot files that point to a URDF (urdf = "arm.urdf")')
    if ("dh" in doc) == ("planar" in doc):
        raise ValueError(
            "a robot file needs exactly one of the tables 'dh' or 'planar'" + (", got both" if "dh" in doc else "")
        )
    task = _text("task", doc.get("task", "position"))
    scale = _number("length_scale", doc["length_scale"], positive=True) if "length_scale" in doc else None
    limits = _limits(doc)
    if "planar" in doc:
        table = _table("planar", doc["planar"], _PLANAR_KEYS)
        if "lengths" not in table:
            raise ValueError("planar.lengths (the link lengths a_1..a_n) is missing")
        lengths = _numbers("planar.lengths", table["lengths"])
        try:
            return Planar(lengths, task=task, length_scale=1.0 if scale is None else scale, limits=limits)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"planar: {exc}") from None
    table = _table("dh", doc["dh"], _DH_KEYS)
    for key in ("d", "a"):
        if key not in table:
            raise ValueError(f"dh.{key} is missing")
    d = _numbers("dh.d", table["d"])
    n = len(d)
    a = _numbers("dh.a", table["a"], n)
    alpha = _angles(table, "alpha", n)
    if alpha is None:
        raise ValueError("dh.alpha (radians) or dh.alpha_deg (degrees) is missing")
    offset = _angles(table, "offset", n)
    prismatic = table.get("prismatic")
    if prismatic is not None:
        if not (isinstance(prismatic, list) and len(prismatic) == n and all(isinstance(p, bool) for p in prismatic)):
            raise ValueError(f"dh.prismatic must be {n} booleans (one per joint), got {prismatic!r}")
        prismatic = tuple(prismatic)
    prismatic_range = table.get("prismatic_range")
    if prismatic_range is not None:
        prismatic_range = tuple(_numbers("dh.prismatic_range", prismatic_range, 2))
    convention = _text("dh.convention", table.get("convention", "standard"))
    tool = table.get("tool")
    if tool is not None:
        tool = _numbers("dh.tool", tool, 3)
    try:
        return DH(
            d=d,
            a=a,
            alpha=alpha,
            offset=offset,
            prismatic=prismatic,
            task=task,
            length_scale=scale,
            prismatic_range=prismatic_range,
            convention=convention,
            tool=tool,
            limits=limits,
        )
    except (ValueError, TypeError) as exc:
        raise ValueError(f"dh: {exc}") from None


def _entry_from_table(doc, default_name: str, folder: pathlib.Path | None = None) -> CatalogEntry:
    doc = _table("", doc, _TOP_KEYS)
    robot = _robot_from_table(doc, folder)
    if robot.name is not None and "name" not in doc:
        default_name = robot.name  # a URDF's robot name
    failures = doc.get("failures", 1)
    if not is_integer(failures):
        raise ValueError(f"failures must be an integer, got {failures!r}")

    def entry(**extra) -> CatalogEntry:
        """The entry, its texts checked after the robot's own checks (so a bad robot is named first)."""
        return CatalogEntry(
            name=_text("name", doc.get("name", default_name)),
            robot=robot,
            failures=failures,
            reference=_text("reference", doc.get("reference", "")),
            description=_text("description", doc.get("description", "")),
            **extra,
        )

    if isinstance(robot, StewartPlatform):
        if failures or robot.n_struts > 6:
            robot.check_failures(failures)
        return entry()
    if robot.n_joints <= robot.task_dim:
        raise ValueError(
            f"the arm is not redundant: {robot.n_joints} joint{'s' if robot.n_joints > 1 else ''} for a "
            f"{robot.task_dim}-dimensional task leave no joint to spare, so it tolerates no failure"
        )
    check_failures(robot, failures)
    design_q = doc.get("design_q")
    if design_q is not None:
        design_q = tuple(_numbers("design_q", design_q, robot.n_joints))
    optional: dict[str, Any] = {key: _number(key, doc[key]) for key in ("k_opt", "design_distance") if key in doc}
    return entry(design_q=design_q, **optional)


def load_robot_file(path) -> CatalogEntry:
    """A :class:`CatalogEntry` from a JSON or TOML robot file.

    Format (JSON shown; TOML has the same keys, with ``[dh]`` / ``[planar]``
    tables and no nulls)::

        {"name": "my-arm",                  # optional, default: the file name without suffix
         "failures": 1,                     # optional, default 1
         "task": "position",                # optional: "position" | "full" (DH), "position" | "pose" (planar)
         "length_scale": 1.0,               # DH task "full": length per radian; planar "pose": orientation row
         "limits": [[lo, hi], "none", ...], # optional: joint limits (rad; length if prismatic), "none": full turn
         "dh": {"convention": "standard",                   # optional: "standard" | "modified" (Craig)
                "d": [...], "a": [...],
                "alpha": [...] or "alpha_deg": [...],
                "offset": [...] or "offset_deg": [...],         # optional
                "prismatic": [false, ...],                      # optional
                "prismatic_range": [lo, hi],                    # needed with a prismatic joint
                "tool": [x, y, z]},                             # optional: end effector in the last frame
         "k_opt": ..., "design_distance": ..., "design_q": [...],  # optional, what is known
         "reference": "...", "description": "..."}

    or ``"planar": {"lengths": [a_1, ..., a_n]}`` instead of ``"dh"``, or
    ``"urdf": "arm.urdf"`` (a path relative to the robot file; needs
    ``ftws[urdf]``) with optional ``"base"`` and ``"tip"`` link names: the
    chain of :func:`ftws.load_urdf`, named after the URDF's robot unless
    ``"name"`` is given; ``task``, ``length_scale`` and ``limits`` (which
    replace the URDF's) apply to it too.  A Gough-Stewart platform is
    ``"platform": {"base": [[x, y, z], ...], "platform": [[x, y, z], ...],
    "stroke": [l_min, l_max], "home": [x, y, z, roll, pitch, yaw] or a 4 x 4
    transform, "length_scale": 1.0}`` (home and length_scale optional; each
    stroke bound a number or one per strut) instead of ``"dh"``, with
    ``"failures"`` the struts lost (0 for a 6-strut platform).
    Any malformed file raises a ValueError naming the file and the bad key
    or value.
    """
    path = pathlib.Path(path)
    suffix = path.suffix.lower()
    if suffix not in ROBOT_FILE_SUFFIXES:
        raise ValueError(f"robot file {path}: expected a .json or .toml file, got suffix {path.suffix!r}")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"robot file {path}: cannot read it ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
        doc = json.loads(text) if suffix == ".json" else tomllib.loads(text)
    except (UnicodeDecodeError, ValueError) as exc:  # JSONDecodeError and TOMLDecodeError are ValueErrors
        kind = "JSON" if suffix == ".json" else "TOML"
        raise ValueError(f"robot file {path}: not valid {kind}: {exc}") from None
    try:
        entry = _entry_from_table(doc, path.stem, path.parent)
    except (ValueError, TypeError) as exc:  # ours, and the robot constructors' own checks
        raise ValueError(f"robot file {path}: {exc}") from None
    return dataclasses.replace(entry, source=str(path))


def robot_file_dict(entry: CatalogEntry) -> dict:
    """The robot-file document of an entry (angles in radians); :func:`load_robot_file` inverts it."""
    robot = entry.robot
    if isinstance(robot, StewartPlatform):
        desc = robot.describe()
        table = {key: desc[key] for key in ("base", "platform", "home", "length_scale")}
        table["stroke"] = [desc["l_min"], desc["l_max"]]
        about = {key: getattr(entry, key) for key in ("reference", "description") if getattr(entry, key)}
        return {"name": entry.name, "failures": entry.failures, "platform": table, **about}
    if isinstance(robot, Chain):
        raise ValueError(
            f"{entry.name}: a serial chain is not written as a robot file; write one that points to its URDF "
            '(urdf = "arm.urdf", base, tip)'
        )
    doc: dict = {"name": entry.name, "failures": entry.failures, "task": robot.task}
    if robot.limits is not None:
        # "none" rather than null: TOML has no null.
        doc["limits"] = ["none" if lim is None else list(lim) for lim in robot.limits]
    if isinstance(robot, Planar):
        if robot.task != "position":
            doc["length_scale"] = robot.length_scale
        doc["planar"] = {"lengths": np.asarray(robot.lengths).tolist()}
    else:
        if robot.length_scale is not None:
            doc["length_scale"] = robot.length_scale
        dh: dict = {"convention": robot.convention} if robot.convention != "standard" else {}
        dh.update({key: np.asarray(getattr(robot, key)).tolist() for key in ("d", "a", "alpha", "offset")})
        dh["prismatic"] = list(robot.prismatic)
        if robot.prismatic_range is not None:
            dh["prismatic_range"] = list(robot.prismatic_range)
        if robot.tool is not None:
            dh["tool"] = np.asarray(robot.tool).tolist()
        doc["dh"] = dh
    for key in ("k_opt", "design_distance"):
        if getattr(entry, key) is not None:
            doc[key] = getattr(entry, key)
    if entry.design_q is not None:
        doc["design_q"] = list(entry.design_q)
    for key in ("reference", "description"):
        if getattr(entry, key):
            doc[key] = getattr(entry, key)
    return doc


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def write_entry(entry: CatalogEntry, path) -> pathlib.Path:
    """Write ``entry`` as a JSON or TOML robot file, by the suffix of ``path`` (the body of ``write_robot_file``)."""
    path = pathlib.Path(path)
    doc = robot_file_dict(entry)
    if path.suffix.lower() == ".json":
        text = json.dumps(doc, indent=2) + "\n"
    elif path.suffix.lower() == ".toml":
        tables = {k: doc.pop(k) for k in ("dh", "planar", "platform") if k in doc}
        lines = [f"{key} = {_toml_value(value)}" for key, value in doc.items()]
        for name, table in tables.items():
            lines += ["", f"[{name}]"] + [f"{key} = {_toml_value(value)}" for key, value in table.items()]
        text = "\n".join(lines) + "\n"
    else:
        raise ValueError(f"robot file {path}: expected a .json or .toml file, got suffix {path.suffix!r}")
    path.write_text(text, encoding="utf-8")
    return path
