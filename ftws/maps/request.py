"""The front door of the maps: what a caller asks for, resolved and checked in one place.

Every map (:func:`ftws.max_k_curve`, :func:`ftws.locked_joint_ftws`,
:func:`ftws.spatial_ftws`, :func:`ftws.singular_image`, and the regions and
paths read from a curve) is asked for a *robot*, a number of failures *k*
(joints that lock), a floating-point precision and sizes of its own.
:func:`map_request` turns the robot argument (a catalog entry, a catalog
name, ``"planar:a1,a2,..."``, a robot file, or an :class:`ftws.Planar` /
:class:`ftws.DH`) into a :class:`MapRequest`: the robot, its name, k, the
dtype, and what is known about the design.  The validators below check
the sizes.  Each failure is an :class:`InvalidValue` (a ValueError) or an
:class:`InvalidType` (a TypeError) that names the parameter and the value
given, so that the command line can say the same thing with its own
option names (``--lock-resolution`` for ``lock_resolution``).
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

from ftws.designs.catalog import CatalogEntry, resolve
from ftws.kernel import measures
from ftws.kernel.grid import JointGrid, grid_joints, joint_grid
from ftws.kinematics.chain import ROBOTS, AnyRobot
from ftws.kinematics.robots import Planar, kinematic_description
from ftws.results.catalog import catalog_design  # noqa: F401  (where callers of the request module look)

# Chunk indices are int32 on the device, so a streamed grid has fewer than 2**31 chunks.
MAX_CHUNKS = 2**31 - 1


# ------------------------------------------------------------------ errors
class RequestError(Exception):
    """A bad argument of a map request.

    ``parameter`` names it, ``value`` is what was passed, ``template`` the
    message with ``{name}`` and ``{value}`` left to fill in (see
    :meth:`message`), ``hint`` advice that only applies to Python callers
    (such as a keyword the command line does not have).
    """

    def __init__(self, parameter: str, value, template: str, hint: str = ""):
        self.parameter, self.value, self.template, self.hint = parameter, value, template, hint
        super().__init__(self.message(parameter, repr(value)) + hint)

    def message(self, name: str, shown: str) -> str:
        """The message with the parameter called ``name`` and its value written ``shown``."""
        # str.replace, not str.format: the template may hold braces (a robot's repr, a dict).
        return self.template.replace("{name}", name).replace("{value}", shown)


class InvalidValue(RequestError, ValueError):
    """An argument of the right type with a value the map cannot use."""


class InvalidType(RequestError, TypeError):
    """An argument of a type the map does not take."""


# --------------------------------------------------------------- validators
def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def integer_at_least(name: str, value, minimum: int) -> int:
    """``value`` as an int, if it is an integer >= ``minimum``."""
    if not _is_int(value):
        raise InvalidType(name, value, f"{{name}} must be an integer >= {minimum}, got {{value}}")
    if value < minimum:
        raise InvalidValue(name, value, f"{{name}} must be an integer >= {minimum}, got {{value}}")
    return int(value)


def positive_int(name: str, value) -> int:
    """``value`` as an int, if it is an integer >= 1."""
    return integer_at_least(name, value, 1)


def finite_number(name: str, value, *, above=None, at_least=None, below=None) -> float:
    """``value`` as a float, if it is a finite number (and > ``above``, >= ``at_least``, < ``below``)."""
    bounds = [f"> {above:g}"] if above is not None else []
    bounds += [f">= {at_least:g}"] if at_least is not None else []
    bounds += [f"< {below:g}"] if below is not None else []
    template = f"{{name}} must be a finite number{' ' + ' and '.join(bounds) if bounds else ''}, got {{value}}"
    if not _is_number(value):
        raise InvalidType(name, value, template)
    number = float(value)
    if (
        not math.isfinite(number)
        or (above is not None and not number > above)
        or (at_least is not None and not number >= at_least)
        or (below is not None and not number < below)
    ):
        raise InvalidValue(name, value, template)
    return number


def integers(name: str, value, length: int, minimum: int, meaning: str = "") -> tuple[int, ...]:
    """``value`` as a tuple of ``length`` integers >= ``minimum`` (an int counts as one when length is 1)."""
    what = f"{length} integer{'s' if length > 1 else ''} >= {minimum}{' ' + meaning if meaning else ''}"
    template = f"{{name}} must be {what}, got {{value}}"
    try:
        items = (value,) if _is_int(value) and length == 1 else tuple(value)
    except TypeError:
        raise InvalidType(name, value, template) from None
    if len(items) != length or not all(_is_int(v) for v in items) or min(items) < minimum:
        raise InvalidValue(name, value, template)
    return tuple(int(v) for v in items)


def dtype_of(dtype) -> np.dtype:
    """The precision of a map: float32 or float64 (``None``: float32, or float64 when JAX runs in x64 mode)."""
    try:
        return measures._dtype_for(dtype)
    except (TypeError, ValueError):
        raise InvalidValue("dtype", dtype, "{name} must be float32 or float64, got {value}") from None


def failures_for(robot: AnyRobot, failures, label: str | None = None) -> int:
    """The number of failures k for ``robot``: an integer with 1 <= k <= n - m.

    n is the robot's joint count and m its task dimension; an arm with
    n <= m has no redundancy, so no joint may fail: that is said as such.
    ``label`` names the robot in that message (default: its repr).
    """
    n, m = robot.n_joints, robot.task_dim
    if n <= m:
        joints = f"{n}-link planar arm" if isinstance(robot, Planar) else f"{n}-joint arm"
        raise InvalidValue(
            "robot",
            label or robot,
            f"{{name}} {{value}} is not redundant: a {joints} with a {m}-dimensional task has no joint to "
            "spare, so it tolerates no failure (that needs more joints than task dimensions)",
        )
    if not _is_int(failures):
        raise InvalidType("failures", failures, "{name} must be an integer, got {value}")
    if not 1 <= failures <= n - m:
        raise InvalidValue(
            "failures",
            failures,
            f"{{name}} must be between 1 and n - m = {n - m} for this {n}-joint arm with a {m}-dimensional "
            "task, got {value}",
        )
    return int(failures)


def gridded_joints(robot, ranges=None, *, drop_idle: bool = True) -> tuple[int, ...]:
    """The joints a grid runs over (0-based): all but those :func:`ftws.kernel.grid.grid_joints` drops."""
    return grid_joints(robot, ranges, drop_idle=drop_idle)[0]


def dropped_joints(robot, ranges=None, *, drop_idle: bool = True) -> list[dict]:
    """The joints a grid holds fixed, 1-based, with the reason: for summaries and result files."""
    _, dropped = grid_joints(robot, ranges, drop_idle=drop_idle)
    return [{"joint": j + 1, "reason": why} for j, why in sorted(dropped.items())]


def grid_for(
    robot,
    resolution,
    ranges=None,
    *,
    chunk_size: int | None = None,
    minimum: int = 1,
    drop_idle: bool = True,
) -> JointGrid:
    """The joint grid of a map (:func:`ftws.joint_grid`), its ``resolution`` checked first.

    ``resolution``: an integer >= ``minimum`` for every gridded joint, or one
    per gridded joint.  With ``chunk_size`` the grid must stream in at most
    ``MAX_CHUNKS`` chunks of that many points.  ``drop_idle``: leave off the
    joints that move neither the task point nor the Jacobian (see
    :func:`ftws.joint_grid`).
    """
    joints = gridded_joints(robot, ranges, drop_idle=drop_idle)
    listed = ", ".join(str(j + 1) for j in joints)
    if _is_int(resolution):
        integer_at_least("resolution", resolution, minimum)
    else:
        try:
            entries = tuple(resolution)
        except TypeError:
            raise InvalidType(
                "resolution",
                resolution,
                "{name} must be an integer or one integer per gridded joint, got {value}",
            ) from None
        if len(entries) != len(joints):
            raise InvalidValue(
                "resolution",
                resolution,
                f"{{name}} needs one entry per gridded joint ({len(joints)}, for joints {listed}) or a single "
                "integer, got {value}",
            )
        for r in entries:
            if not _is_int(r) or r < minimum:
                raise InvalidValue(
                    "resolution", resolution, f"{{name}} entries must be integers >= {minimum}, got {{value}}"
                )
    grid = joint_grid(robot, resolution, ranges, drop_idle=drop_idle)
    if chunk_size is not None and math.ceil(grid.size / chunk_size) > MAX_CHUNKS:
        raise InvalidValue(
            "resolution",
            resolution,
            f"{{name}} {{value}} gives a grid of {grid.size:,} configurations, more than the "
            f"{MAX_CHUNKS * chunk_size:,} one map can stream; lower {{name}}",
            hint=f" (or raise chunk_size from {chunk_size})",
        )
    return grid


# ----------------------------------------------------------------- request
@dataclasses.dataclass(frozen=True)
class MapRequest:
    """What a map is computed for.

    ``robot`` (:class:`ftws.Planar` or :class:`ftws.DH`), ``failures`` the
    number k of joints that lock, ``dtype`` the precision, ``name`` the
    catalog or robot-file name (None for a bare robot).  What is known about
    the design holds for the design's own k only, and is None otherwise:
    ``k_opt`` its optimal K_k (the largest worst-case sigma_min over the k
    failures any configuration reaches), ``design_distance`` the distance
    |p| of its design point, ``design_q`` (n,) a configuration there, in
    radians.
    """

    robot: AnyRobot
    failures: int
    dtype: np.dtype
    name: str | None = None
    k_opt: float | None = None
    design_distance: float | None = None
    design_q: tuple[float, ...] | None = None

    def key(self, kind: str, **fields) -> dict:
        """The cache key of a map of kind ``kind``: everything that determines its values.

        The name and the known design facts do not change a map's values,
        so they are not in it.
        """
        return {
            "kind": kind,
            "robot": kinematic_description(self.robot),
            "failures": self.failures,
            **fields,
            "dtype": str(np.dtype(self.dtype)),
        }


def positional(robot: AnyRobot) -> AnyRobot:
    """The same arm with the position task: a workspace is a set of positions, whatever the task.

    Everything but the task (convention, tool, joint limits, ...) carries over.
    """
    if isinstance(robot, Planar):
        return Planar(robot.lengths, limits=robot.limits, name=robot.name)
    return dataclasses.replace(robot, task="position", length_scale=None)


def robot_entry(robot) -> CatalogEntry | None:
    """The catalog entry (or robot-file entry) that ``robot`` names; None for a bare Planar or DH."""
    if isinstance(robot, ROBOTS):
        return None
    if isinstance(robot, (CatalogEntry, str, os.PathLike)):
        return resolve(robot)
    raise InvalidType(
        "robot",
        robot,
        "{name} must be a catalog entry, a catalog name, 'planar:a1,a2,...', a robot file, or an ftws.Planar "
        "or ftws.DH, got {value}",
    )


def map_request(
    robot,
    failures=None,
    *,
    dtype=None,
    name: str | None = None,
    k_opt: float | None = None,
    positions: bool = False,
    kind: type | tuple | None = None,
    other: str = "",
    map_name: str = "this map",
) -> MapRequest:
    """Resolve and check what a map is asked for.

    ``robot``: anything :func:`robot_entry` takes.  For an entry,
    ``failures`` defaults to the design's k and ``name`` to its name, and
    the known design facts (``k_opt``, design distance, design
    configuration) come with it when k is the design's; otherwise
    ``failures`` defaults to 1.  Explicit ``name`` and ``k_opt`` win.
    ``positions=True`` replaces the robot by its position-task self
    (:func:`positional`) before k is checked against it.  ``kind``
    (``Planar`` or ``DH``): the map ``map_name`` takes only that kind of
    arm; ``other`` says what to use for the other kind.
    """
    entry = robot_entry(robot)
    arm = robot if entry is None else entry.robot
    if kind is not None and not isinstance(arm, kind):
        what = "a planar arm (ftws.Planar)" if kind is Planar else "a spatial arm (ftws.DH or ftws.Chain)"
        raise InvalidType(
            "robot", arm, f"{{name}} must be {what} for {map_name}{'; ' + other if other else ''}, got {{value}}"
        )
    if positions:
        arm = positional(arm)
    if name is None:
        name = entry.name if entry is not None else arm.name
    if name is not None and not isinstance(name, str):
        raise InvalidType("name", name, "{name} must be a string, got {value}")
    if failures is None:
        failures = entry.failures if entry is not None else 1
    failures = failures_for(arm, failures, label=name)
    facts: dict = {}
    if (
        entry is not None
        and failures == entry.failures
        and kinematic_description(arm) == kinematic_description(entry.robot)
    ):
        facts = dict(k_opt=entry.k_opt, design_distance=entry.design_distance, design_q=entry.design_q)
    if k_opt is not None:
        facts["k_opt"] = finite_number("k_opt", k_opt, above=0)
    return MapRequest(robot=arm, failures=failures, dtype=dtype_of(dtype), name=name, **facts)
