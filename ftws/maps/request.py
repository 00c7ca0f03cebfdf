"""The front door of the maps: what a caller asks for, resolved and checked in one place.

Every map (:func:`ftws.max_k_curve`, :func:`ftws.locked_joint_ftws`,
:func:`ftws.spatial_ftws`, :func:`ftws.singular_image`, and the regions and
paths read from a curve) is asked for a *robot*, a number of failures *k*
(joints that lock), a floating-point precision and sizes of its own.
:func:`map_request` turns the robot argument (a catalog entry, a catalog
name, ``"planar:a1,a2,..."``, a robot file, or an :class:`ftws.Planar` /
:class:`ftws.DH`) into a :class:`MapRequest`: the robot, its name, k, the
dtype, and what is known about the design.  The checks are those of
:mod:`ftws.validation` (re-exported here for the maps): each failure is an
``InvalidValue`` (a ValueError) or an ``InvalidType`` (a TypeError) that
names the parameter and the value given.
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
from ftws.validation import (  # noqa: F401  (the maps import their checks from here too)
    InvalidType,
    InvalidValue,
    RequestError,
    failure_count,
    finite_number,
    integer_at_least,
    integers,
    is_integer,
    positive_int,
    resolution_per_joint,
)

# Chunk indices are int32 on the device, so a streamed grid has fewer than 2**31 chunks.
MAX_CHUNKS = 2**31 - 1


def dtype_of(dtype) -> np.dtype:
    """The precision of a map: float32 or float64 (``None``: float32, or float64 when JAX runs in x64 mode)."""
    try:
        return measures.kernel_dtype(dtype)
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
    return failure_count(failures, n, m)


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
    resolution_per_joint(resolution, joints, minimum)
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
