"""Robot models: planar nR arms and Denavit-Hartenberg arms (standard or modified convention).

Both are JAX pytrees (``jax.tree_util.register_dataclass``): the kinematic
parameters are array leaves, so a jitted kernel is traced once per robot
*structure* (joint count, task, joint types) and reused for any parameter
values.  Validation runs only on concrete values, never on tracers, because
JAX rebuilds these objects with tracer leaves inside transformations.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, TypeAlias, cast

import jax
import numpy as np
from numpy.typing import ArrayLike

from ftws.validation import (
    as_length_scale,
    as_spatial_length_scale,
    as_vector,
    check_name,
    check_reach,
    check_task,
    describe_limits,
    failure_count,
    is_concrete,
    joint_limits,
    limits_from_description,
)

_PLANAR_TASKS = ("position", "pose")
_DH_TASKS = ("position", "full")
_DH_CONVENTIONS = ("standard", "modified")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Planar:
    """A planar nR arm with link lengths ``a_1..a_n``: all joints revolute, about parallel axes.

    ``lengths`` (n,), >= 0, in any length unit (results inherit it); joint
    angles q_i are relative, in radians.  ``task="position"`` (default) uses
    the 2 x n positional Jacobian (m = 2); ``task="pose"`` adds the
    orientation row (``length_scale`` times a row of ones, m = 3;
    ``length_scale`` default 1.0, length per radian).  ``limits``: joint
    limits, one ``(lo, hi)`` (radians) or None (a full turn) per joint,
    default None (every joint turns fully); the grids of the maps run over
    them unless given other ``ranges``.

    Example::

        arm = ftws.Planar([1.0, 0.8, 0.5])
        ftws.position(arm, np.zeros(3))  # [2.3, 0.0]
    """

    lengths: ArrayLike  # (n,)
    task: str = dataclasses.field(default="position", metadata=dict(static=True))
    # A leaf (data), like the lengths: a scaled arm or another length per radian reuses the compiled programs.
    length_scale: float = 1.0
    # Joint limits shape the grids (static, like their resolution), not the kinematics.
    limits: tuple | None = dataclasses.field(default=None, metadata=dict(static=True))
    # A label for plots, summaries and result files (a catalog key, a URDF's robot name); no kinematics.
    name: str | None = dataclasses.field(default=None, metadata=dict(static=True))

    def __post_init__(self):
        if not is_concrete(self.lengths):
            return
        check_name(self.name)
        check_task(self.task, _PLANAR_TASKS, "planar arm")
        lengths = as_vector("lengths", self.lengths)
        if lengths.shape[0] < 1:
            raise ValueError("lengths must name at least one link, got []")
        if (lengths < 0).any():
            raise ValueError(f"link lengths must be >= 0, got {lengths[lengths < 0][0]} in {lengths.tolist()}")
        if not lengths.any():
            raise ValueError(f"link lengths must not all be zero, got {lengths.tolist()}")
        object.__setattr__(self, "length_scale", as_length_scale(self.length_scale))
        object.__setattr__(self, "lengths", lengths)
        object.__setattr__(self, "limits", joint_limits(self.limits, lengths.shape[0]))
        check_reach(self, f"link lengths {lengths.tolist()}")

    @property
    def n_joints(self) -> int:
        return int(np.shape(self.lengths)[0])

    @property
    def task_dim(self) -> int:
        return 2 if self.task == "position" else 3

    @property
    def free_first_joint(self) -> bool:
        """K and |p| are invariant under theta_1 (a rotation of the whole arm), whatever its limits."""
        return True

    def reach(self) -> float:
        with np.errstate(over="ignore"):  # an overflowing sum is inf, which the constructor refuses
            return float(np.sum(self.lengths))

    def scaled(self, factor: float) -> Planar:
        """This arm with every length (and ``length_scale``) times ``factor``: J and K scale by ``factor``."""
        return Planar(
            np.asarray(self.lengths) * factor,
            task=self.task,
            length_scale=self.length_scale * factor,
            limits=self.limits,
            name=self.name,
        )

    def describe(self) -> dict:
        """Plain parameters, for result files and cache keys; ``limits`` and ``name`` only when given."""
        desc = {
            "type": "Planar",
            "lengths": np.asarray(self.lengths).tolist(),
            "task": self.task,
            "length_scale": self.length_scale,
        }
        if self.limits is not None:
            desc["limits"] = describe_limits(self.limits)
        if self.name is not None:
            desc["name"] = self.name
        return desc

    def __repr__(self) -> str:
        lengths = ", ".join(f"{x:.6g}" for x in np.asarray(self.lengths))
        extra = "" if self.task == "position" else f", task={self.task!r}, length_scale={self.length_scale:g}"
        return f"Planar([{lengths}]{extra})"


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class DH:
    """A serial arm given by a Denavit-Hartenberg table, standard (default) or modified (Craig) convention.

    ``d``, ``a`` (n,) in any length unit; ``alpha``, ``offset`` (n,) radians
    (``offset`` default 0); ``prismatic`` n bools (default all revolute),
    and for a prismatic joint ``prismatic_range`` = (lo, hi), the range its
    grids run over.  Joint i's value q_i enters as theta_i = q_i + offset_i
    (revolute) or d_i + q_i (prismatic).

    ``convention="standard"``: row i holds (d_i, a_i, alpha_i, offset_i) and
    link i transforms by Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i); joint i
    turns about the z axis of frame i-1 (joint 1 about the base z axis) and
    the end effector is the origin of frame n.

    ``convention="modified"`` (Craig): row i holds (a_{i-1}, alpha_{i-1},
    d_i, offset_i), as Craig's table prints them on one line, and link i
    transforms by Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i); joint i
    turns about the z axis of frame i itself, and the end effector is again
    the origin of frame n.  So ``a[0]`` and ``alpha[0]`` place joint 1
    relative to the base, and the last row's a, alpha only move joint n's
    axis; nothing after joint n is part of the table.

    ``tool`` (3,), optional, in the length unit: a fixed translation of the
    end effector in frame n's axes (after the last row), for either
    convention; e.g. the Franka Panda's flange is ``tool=(0, 0, 0.107)``.
    Default None (the end effector is frame n's origin).

    ``limits``: joint limits, one ``(lo, hi)`` (radians; length for a
    prismatic joint) or None (a full turn; ``prismatic_range`` for a
    prismatic joint) per joint, default None; the grids of the maps run
    over them unless given other ``ranges``.

    ``task="position"`` gives the 3 x n positional Jacobian;
    ``task="full"`` the 6 x n geometric Jacobian (column i from joint i's
    axis and a point on it) whose angular rows are multiplied by
    ``length_scale`` (length per radian), so that both halves share one
    unit and singular values mean something (required there).

    Example (the 5-DOF arm of Paredis & Khosla)::

        arm = ftws.DH(d=[0, 0, 0, 0, 0], a=[1, 1, 1, 1, 1], alpha=[np.pi / 2, 0, np.pi / 2, 0, 0])
    """

    d: ArrayLike  # (n,)
    a: ArrayLike  # (n,)
    alpha: ArrayLike  # (n,) radians
    offset: ArrayLike | None = None  # (n,)
    # n bools once constructed; given as None (all revolute) or any sequence of n bools.
    prismatic: Any = dataclasses.field(default=None, metadata=dict(static=True))
    task: str = dataclasses.field(default="position", metadata=dict(static=True))
    length_scale: float | None = None  # a leaf (data) where it is a number, as for Planar
    # Ranges of prismatic joints for grids: static, they are grid structure.
    prismatic_range: tuple | None = dataclasses.field(default=None, metadata=dict(static=True))
    convention: str = dataclasses.field(default="standard", metadata=dict(static=True))
    tool: ArrayLike | None = None  # (3,), or None for none
    limits: tuple | None = dataclasses.field(default=None, metadata=dict(static=True))
    name: str | None = dataclasses.field(default=None, metadata=dict(static=True))

    def __post_init__(self):
        if not is_concrete(self.d):
            return
        check_name(self.name)
        if self.convention not in _DH_CONVENTIONS:
            raise ValueError(f"unknown DH convention {self.convention!r}; expected one of {_DH_CONVENTIONS}")
        check_task(self.task, _DH_TASKS, "DH arm")
        d = as_vector("d", self.d)
        n = d.shape[0]
        if n < 1:
            raise ValueError("a DH table needs at least one row, got d=[]")
        a = as_vector("a", self.a, n)
        alpha = as_vector("alpha", self.alpha, n)
        offset = np.zeros(n) if self.offset is None else as_vector("offset", self.offset, n)
        if self.prismatic is None:
            prismatic = (False,) * n
        else:
            prismatic = tuple(self.prismatic)
            if len(prismatic) != n or not all(isinstance(p, (bool, np.bool_)) for p in prismatic):
                raise ValueError(f"prismatic must be {n} booleans (one per joint), got {self.prismatic!r}")
            prismatic = tuple(bool(p) for p in prismatic)
        object.__setattr__(self, "length_scale", as_spatial_length_scale(self.task, self.length_scale))
        if self.prismatic_range is not None:
            lo, hi = (float(v) for v in self.prismatic_range)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"prismatic_range must be (lo, hi) with lo < hi, got {self.prismatic_range!r}")
            object.__setattr__(self, "prismatic_range", (lo, hi))
        elif any(prismatic):
            raise ValueError("a DH arm with prismatic joints needs prismatic_range=(lo, hi) for its grids")
        tool = None if self.tool is None else as_vector("tool", self.tool)
        if tool is not None and tool.shape[0] != 3:
            raise ValueError(f"tool must be a translation (x, y, z) in the last frame, got {self.tool!r}")
        # A zero tool is no tool: one description (and cache key) for one arm.
        object.__setattr__(self, "tool", None if tool is None or not tool.any() else tool)
        for name, value in (("d", d), ("a", a), ("alpha", alpha), ("offset", offset)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "prismatic", prismatic)
        object.__setattr__(self, "limits", joint_limits(self.limits, n))
        check_reach(self, f"d = {d.tolist()}, a = {a.tolist()}, prismatic_range = {self.prismatic_range}")

    @property
    def n_joints(self) -> int:
        return int(np.shape(self.d)[0])

    @property
    def task_dim(self) -> int:
        return 3 if self.task == "position" else 6

    @property
    def free_first_joint(self) -> bool:
        """Joint 1 is revolute about the base z axis, so |p| and K do not depend on it.

        In the modified convention that takes a[0] = alpha[0] = 0 (otherwise
        joint 1's axis is not the base z axis, and |p| can change with q_1).
        """
        if self.prismatic[0]:
            return False
        if self.convention == "modified":
            return bool(np.asarray(self.a)[0] == 0 and np.asarray(self.alpha)[0] == 0)
        return True

    def reach(self) -> float:
        """An upper bound of |p| over all configurations (exact for many arms)."""
        d = np.abs(np.asarray(self.d, dtype=float))
        a = np.abs(np.asarray(self.a, dtype=float))
        total = 0.0
        for i, is_prismatic in enumerate(self.prismatic):
            if is_prismatic:
                lo, hi = cast(tuple, self.prismatic_range)  # required with any prismatic joint
                total += a[i] + max(abs(d[i] + lo), abs(d[i] + hi))
            else:
                total += math.hypot(a[i], d[i])
        if self.tool is not None:
            total += float(np.linalg.norm(np.asarray(self.tool, dtype=float)))
        return float(total)

    def scaled(self, factor: float) -> DH:
        """This arm with every length times ``factor`` (``d``, ``a``, ``tool``, ``length_scale``, ``prismatic_range``,
        a prismatic joint's limits).

        Revolute columns of J scale by ``factor``; prismatic ones (unit joint axes) do not.
        """
        return dataclasses.replace(
            self,
            d=np.asarray(self.d) * factor,
            a=np.asarray(self.a) * factor,
            tool=None if self.tool is None else np.asarray(self.tool) * factor,
            length_scale=None if self.length_scale is None else self.length_scale * factor,
            prismatic_range=None if self.prismatic_range is None else tuple(v * factor for v in self.prismatic_range),
            limits=scaled_limits(self.limits, self.prismatic, factor),
        )

    def describe(self) -> dict:
        """Plain parameters, for result files and cache keys; ``convention`` and ``tool`` only when not the default."""
        desc = {
            "type": "DH",
            "d": np.asarray(self.d).tolist(),
            "a": np.asarray(self.a).tolist(),
            "alpha": np.asarray(self.alpha).tolist(),
            "offset": np.asarray(self.offset).tolist(),
            "prismatic": list(self.prismatic),
            "task": self.task,
            "length_scale": self.length_scale,
            "prismatic_range": None if self.prismatic_range is None else list(self.prismatic_range),
        }
        # Absent for a standard arm without a tool, so its description (and cache key) is as before.
        if self.convention != "standard":
            desc["convention"] = self.convention
        if self.tool is not None:
            desc["tool"] = np.asarray(self.tool).tolist()
        if self.limits is not None:
            desc["limits"] = describe_limits(self.limits)
        if self.name is not None:
            desc["name"] = self.name
        return desc

    def __repr__(self) -> str:
        extra = "" if self.convention == "standard" else f", convention={self.convention!r}"
        return f"DH(n={self.n_joints}, task={self.task!r}{extra})"


# The models defined here; ftws.kinematics.chain builds on this module and widens the union with Chain.
Robot: TypeAlias = Planar | DH


def scaled_limits(limits: tuple | None, prismatic, factor: float) -> tuple | None:
    """Joint limits of the arm with every length times ``factor``: a prismatic joint's limits are lengths and
    scale with it, a revolute joint's are angles and stay."""
    if limits is None:
        return None
    return tuple(
        (lim[0] * factor, lim[1] * factor) if lim is not None and pr else lim for lim, pr in zip(limits, prismatic)
    )


def unit_scale(robot) -> float:
    """The power of two nearest the arm's reach: dividing every length by it is exact in floating point.

    K and the singular values scale linearly with the arm's lengths, so the
    kernels can run on ``robot.scaled(1 / unit_scale(robot))`` (reach in
    [0.7, 1.5)) and multiply back, exactly, which keeps float32 from
    overflowing or underflowing for arms of any size.  Only for arms without
    prismatic joints, whose Jacobian columns are all lengths.
    """
    return math.ldexp(1.0, round(math.log2(robot.reach())))


def kinematic_description(robot) -> dict:
    """``robot.describe()`` without the name, notes and joint names: what determines every map's values
    (cache keys, catalog matches)."""
    desc = robot.describe()
    desc.pop("name", None)
    desc.pop("notes", None)
    desc.pop("joint_names", None)
    return desc


def robot_label(robot) -> str:
    """The robot's name for titles and summaries, or a plain description ("7-joint DH arm"), never a repr."""
    if robot.name is not None:
        return robot.name
    if isinstance(robot, Planar):
        return f"planar {robot.n_joints}R arm"
    if not isinstance(robot, DH):
        return f"{robot.n_joints}-joint serial chain"
    kind = "modified-DH" if getattr(robot, "convention", "standard") == "modified" else "DH"
    return f"{robot.n_joints}-joint {kind} arm"


def has_prismatic(robot) -> bool:
    return any(getattr(robot, "prismatic", None) or ())


# Robot models defined in later modules (ftws.kinematics.chain) add their ``type`` here.
_FROM_DESCRIPTION: dict[str, Callable[[dict], Any]] = {}


def register_description(kind: str, from_description: Callable[[dict], Any]) -> None:
    """Let :func:`robot_from_description` rebuild robots whose description has ``"type": kind``."""
    _FROM_DESCRIPTION[kind] = from_description


def robot_from_description(desc: dict):
    """Inverse of ``robot.describe()``; used when loading result files."""
    desc = dict(desc)
    kind = desc.pop("type", None)
    if kind in _FROM_DESCRIPTION:
        return _FROM_DESCRIPTION[kind](desc)
    if kind == "Planar":
        return Planar(
            desc["lengths"],
            task=desc.get("task", "position"),
            length_scale=desc.get("length_scale", 1.0),
            limits=limits_from_description(desc.get("limits")),
            name=desc.get("name"),
        )
    if kind == "DH":
        pr = desc.get("prismatic_range")
        return DH(
            d=desc["d"],
            a=desc["a"],
            alpha=desc["alpha"],
            offset=desc.get("offset"),
            prismatic=tuple(desc.get("prismatic") or ()) or None,
            task=desc.get("task", "position"),
            length_scale=desc.get("length_scale"),
            prismatic_range=None if pr is None else tuple(pr),
            convention=desc.get("convention", "standard"),
            tool=desc.get("tool"),
            limits=limits_from_description(desc.get("limits")),
            name=desc.get("name"),
        )
    raise ValueError(f"unknown robot type {kind!r} in description")


def check_failures(robot, failures) -> int:
    """Validate the number of locked joints k: 1 <= k <= n - m, so that every reduced Jacobian can keep rank m."""
    return failure_count(failures, robot.n_joints, robot.task_dim)
