"""A general serial chain: per joint a fixed transform (URDF origin), an axis, and a joint type.

Where a Denavit-Hartenberg table packs each link into four numbers, a chain
keeps what a URDF file has: joint i sits at the fixed transform
``T(xyz_i) R(rpy_i)`` from the frame of joint i-1 (URDF convention,
R = Rz(yaw) Ry(pitch) Rx(roll)), and then turns about (revolute,
continuous) or slides along (prismatic) its unit axis, given in its own
frame.  A ``base`` transform places joint 1's parent frame in the world and
a ``tool`` transform places the end effector (the task point) in the frame
of the last joint.  Fixed joints, as URDF files have between the links
that move, are folded into the next joint's transform (or the tool) when
the chain is built.

Like :class:`ftws.DH` it is a JAX pytree: the numbers are array leaves, the
joint types and everything that shapes a grid are static.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TypeAlias, cast

import jax
import numpy as np
from numpy.typing import ArrayLike

from ftws import validation
from ftws.kinematics import robots
from ftws.kinematics.robots import DH, scaled_limits

JOINT_TYPES = ("revolute", "continuous", "prismatic")
_CHAIN_TASKS = ("position", "full")
# How far from exact a rotation given as a matrix may be (|R^T R - I|): rounding of printed values, not a shear.
_ROTATION_TOL = 1e-9
# A joint 1 axis within this of the base z axis (and through the origin, relative to the reach) is free.
_FREE_TOL = 1e-12


# ------------------------------------------------------------- rotations
def rpy_matrix(rpy) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for ``rpy = (roll, pitch, yaw)`` (radians), as URDF's ``origin rpy``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_rpy(rotation) -> np.ndarray:
    """(roll, pitch, yaw) with ``rpy_matrix(matrix_rpy(R)) == R`` up to rounding; pitch in [-pi/2, pi/2]."""
    m = np.asarray(rotation, dtype=np.float64)
    pitch = math.atan2(-m[2, 0], math.hypot(m[0, 0], m[1, 0]))
    if math.hypot(m[0, 0], m[1, 0]) < 1e-12:
        # Gimbal lock: only yaw - roll (or yaw + roll) is defined; put it all in yaw.
        return np.array([0.0, pitch, math.atan2(-m[0, 1], m[1, 1])])
    return np.array([math.atan2(m[2, 1], m[2, 2]), pitch, math.atan2(m[1, 0], m[0, 0])])


def transform(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The 4 x 4 homogeneous transform T(xyz) R(rpy) (URDF ``<origin xyz rpy>``)."""
    out = np.eye(4)
    out[:3, :3] = rpy_matrix(rpy)
    out[:3, 3] = np.asarray(xyz, dtype=np.float64)
    return out


def _as_transform(name: str, value) -> np.ndarray | None:
    """A 4 x 4 rigid transform from a 4 x 4 matrix, (x, y, z, roll, pitch, yaw) or (x, y, z); None stays None."""
    if value is None:
        return None
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(
            f"{name} must be a 4 x 4 transform, (x, y, z, roll, pitch, yaw) or (x, y, z), got {value!r}"
        ) from None
    if arr.shape == (3,):
        arr = transform(arr)
    elif arr.shape == (6,):
        arr = transform(arr[:3], arr[3:])
    elif arr.shape != (4, 4):
        raise ValueError(
            f"{name} must be a 4 x 4 transform, (x, y, z, roll, pitch, yaw) or (x, y, z), got shape {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {value!r}")
    rot = arr[:3, :3]
    if (
        np.abs(rot.T @ rot - np.eye(3)).max() > _ROTATION_TOL
        or np.linalg.det(rot) < 0
        or np.any(arr[3] != (0, 0, 0, 1))
    ):
        raise ValueError(
            f"{name} must be a rigid transform (a rotation, a translation, last row 0 0 0 1), got {value!r}"
        )
    return arr


def _axis_code(axis) -> tuple | None:
    """(k, sign) when ``axis`` is exactly +-e_k, so the kernel turns two frame columns instead of three."""
    nonzero = np.flatnonzero(axis)
    if nonzero.size == 1 and abs(axis[nonzero[0]]) == 1.0:
        return int(nonzero[0]), float(np.sign(axis[nonzero[0]]))
    return None


# ------------------------------------------------------------- the model
@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Chain:
    """A serial arm given joint by joint as URDF has it: origin (xyz, rpy), axis, type.

    ``xyz`` (n, 3), in any length unit, and ``rpy`` (n, 3), radians: joint
    i's frame is ``T(xyz_i) Rz(yaw_i) Ry(pitch_i) Rx(roll_i)`` in joint
    i-1's frame moved by joint i-1 (joint 1's: in the base frame).
    ``axis`` (n, 3): joint i's axis in its own frame (normalized when
    built).  ``joint_types``: n of "revolute" (default), "continuous",
    "prismatic" or "fixed"; a fixed joint is folded into the next joint's
    origin (or the tool) when the chain is built, so the chain you get has
    only the joints that move.  Joint values: radians (revolute,
    continuous) or length (prismatic).

    ``base``: where joint 1's parent frame lies in the world; ``tool``:
    the end effector (the task point) in the last joint's frame.  Each a
    4 x 4 transform, (x, y, z, roll, pitch, yaw) or (x, y, z); default
    None (the identity).  Positions and |p| are measured in the world.

    ``limits``: one ``(lo, hi)`` or None per joint (given rows, fixed ones
    included, which take None); None for a revolute joint is a full turn,
    a continuous joint always turns fully (its limits must be None), a
    prismatic joint needs limits (its grids run over them).  The grids of
    the maps run over the limits unless given other ``ranges``.

    ``task="position"`` (3 x n positional Jacobian) or ``"full"`` (6 x n
    geometric Jacobian with its angular rows times ``length_scale``, length
    per radian, required there), as for :class:`ftws.DH`.  ``name``: a
    label; ``notes``: what an import left out (see :func:`ftws.load_urdf`);
    ``joint_names``: one name per given row (a URDF's joint names), or None.
    None of these three changes a map's values (they stay out of cache keys).

    Example (a planar 2R arm in the x-z plane, the end effector 0.5 past joint 2)::

        arm = ftws.Chain(xyz=[[0, 0, 0], [1, 0, 0]], rpy=[[0, 0, 0]] * 2, axis=[[0, 1, 0]] * 2,
                         tool=(0.5, 0, 0))
    """

    xyz: ArrayLike  # (n, 3)
    rpy: ArrayLike  # (n, 3) radians
    axis: ArrayLike  # (n, 3) unit vectors, each in its joint's frame
    joint_types: tuple | None = dataclasses.field(default=None, metadata=dict(static=True))
    base: ArrayLike | None = None  # (4, 4) or None
    tool: ArrayLike | None = None  # (4, 4) or None
    task: str = dataclasses.field(default="position", metadata=dict(static=True))
    length_scale: float | None = None  # a leaf (data) where it is a number: other scales share the programs
    limits: tuple | None = dataclasses.field(default=None, metadata=dict(static=True))
    name: str | None = dataclasses.field(default=None, metadata=dict(static=True))
    notes: tuple = dataclasses.field(default=(), metadata=dict(static=True))
    joint_names: tuple | None = dataclasses.field(default=None, metadata=dict(static=True))
    # Derived when built (from the values): which joints turn about a coordinate axis, which origins do
    # not rotate.  Static, so that the kernel is specialized for them; not part of the description.
    structure: tuple | None = dataclasses.field(default=None, metadata=dict(static=True), repr=False)

    def __post_init__(self):
        if not validation.is_concrete(self.xyz):
            return
        validation.check_name(self.name)
        validation.check_task(self.task, _CHAIN_TASKS, "chain")
        xyz, rpy, axis = (self._rows(key) for key in ("xyz", "rpy", "axis"))
        rows = xyz.shape[0]
        if rpy.shape[0] != rows or axis.shape[0] != rows:
            raise ValueError(
                f"xyz, rpy and axis need one row per joint: got {rows}, {rpy.shape[0]} and {axis.shape[0]} rows"
            )
        types = ("revolute",) * rows if self.joint_types is None else tuple(self.joint_types)
        if len(types) != rows:
            raise ValueError(f"joint_types must have {rows} entries (one per joint), got {len(types)}: {types!r}")
        for j, kind in enumerate(types):
            if kind not in JOINT_TYPES + ("fixed",):
                raise ValueError(
                    f"joint {j + 1}: unknown joint type {kind!r}; expected one of {JOINT_TYPES + ('fixed',)}"
                )
        names = None if self.joint_names is None else tuple(self.joint_names)
        if names is not None and (len(names) != rows or not all(isinstance(s, str) for s in names)):
            raise ValueError(f"joint_names must be {rows} strings (one per joint), got {self.joint_names!r}")
        limits = [None] * rows if self.limits is None else self.limits
        limits = validation.joint_limits(limits, rows) or (None,) * rows
        norms = np.linalg.norm(axis, axis=1)
        for j, kind in enumerate(types):
            if kind != "fixed" and not norms[j] > 0:
                raise ValueError(f"joint {j + 1}: the axis must be a nonzero vector, got {axis[j].tolist()}")
            if kind in ("fixed", "continuous") and limits[j] is not None:
                raise ValueError(f"joint {j + 1} is {kind}: its limits must be None, got {limits[j]}")
            if kind == "prismatic" and limits[j] is None:
                raise ValueError(f"joint {j + 1} is prismatic: it needs limits (lo, hi) for its grids")
        tool = _as_transform("tool", self.tool)
        base = _as_transform("base", self.base)
        if "fixed" in types:
            if names is not None:
                names = tuple(s for s, kind in zip(names, types) if kind != "fixed")
            xyz, rpy, axis, types, limits, tool = _fold_fixed(xyz, rpy, axis, types, limits, tool)
            norms = np.linalg.norm(axis, axis=1)
        if not types:
            raise ValueError("the chain has no joint that moves (every joint is fixed)")
        # Unit already (to rounding) stays as given, so that rebuilding a chain from its fields changes no bit.
        unit = np.abs(norms - 1.0) <= 4 * np.finfo(np.float64).eps
        axis = np.where(unit[:, None], axis, axis / norms[:, None])
        # An identity base or tool is none: one description (and cache key) for one arm.
        if base is not None and np.array_equal(base, np.eye(4)):
            base = None
        if tool is not None and np.array_equal(tool, np.eye(4)):
            tool = None
        object.__setattr__(self, "length_scale", validation.as_spatial_length_scale(self.task, self.length_scale))
        notes = tuple(self.notes)
        if not all(isinstance(s, str) for s in notes):
            raise TypeError(f"notes must be strings, got {self.notes!r}")
        for key, value in (("xyz", xyz), ("rpy", rpy), ("axis", axis), ("base", base), ("tool", tool)):
            object.__setattr__(self, key, value)
        object.__setattr__(self, "joint_types", tuple(types))
        object.__setattr__(self, "limits", None if all(e is None for e in limits) else tuple(limits))
        object.__setattr__(self, "notes", notes)
        object.__setattr__(self, "joint_names", names)
        structure = tuple((_axis_code(axis[j]), not rpy[j].any()) for j in range(len(types)))
        object.__setattr__(self, "structure", structure)
        validation.check_reach(self, f"xyz = {xyz.tolist()}, limits = {self.limits}")

    def _rows(self, key: str) -> np.ndarray:
        value = getattr(self, key)
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"{key} must be rows of 3 numbers, one per joint, got {value!r}") from None
        if arr.ndim == 1 and arr.shape[0] == 0:
            arr = arr.reshape(0, 3)
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ValueError(f"{key} must have shape (n, 3), one row per joint, got shape {arr.shape}")
        for row in arr:
            validation.as_vector(key, row)  # finite
        return arr

    # ------------------------------------------------------------ facts
    @property
    def n_joints(self) -> int:
        return int(np.shape(self.xyz)[0])

    @property
    def task_dim(self) -> int:
        return 3 if self.task == "position" else 6

    @property
    def prismatic(self) -> tuple:
        """One bool per joint: does it slide (its Jacobian column is a unit axis, not a length)?"""
        return tuple(t == "prismatic" for t in cast(tuple, self.joint_types))

    @property
    def prismatic_range(self) -> tuple | None:
        """The hull of the prismatic joints' limits: their grid range when ``ranges`` gives None."""
        ranges = [lim for lim, pr in zip(self.limits or (), self.prismatic) if pr]
        if not ranges:
            return None
        return (min(lo for lo, _ in ranges), max(hi for _, hi in ranges))

    @property
    def free_first_joint(self) -> bool:
        """Joint 1 is revolute about the base z axis through the base origin, so |p| and K do not depend on it."""
        if self.prismatic[0]:
            return False
        base = np.eye(4) if self.base is None else np.asarray(self.base)
        rot = base[:3, :3] @ rpy_matrix(np.asarray(self.rpy)[0])
        axis = rot @ np.asarray(self.axis)[0]
        point = base[:3, 3] + base[:3, :3] @ np.asarray(self.xyz)[0]
        return bool(
            math.hypot(axis[0], axis[1]) <= _FREE_TOL and math.hypot(point[0], point[1]) <= _FREE_TOL * self.reach()
        )

    def reach(self) -> float:
        """An upper bound of |p| over all configurations: every translation of the chain at its longest."""
        total = float(np.sum(np.linalg.norm(np.asarray(self.xyz, dtype=float), axis=1)))
        for lim, pr in zip(self.limits or (None,) * self.n_joints, self.prismatic):
            if pr:
                assert lim is not None, "a prismatic joint has limits (checked at construction)"
                total += max(abs(lim[0]), abs(lim[1]))
        for frame in (self.base, self.tool):
            if frame is not None:
                total += float(np.linalg.norm(np.asarray(frame, dtype=float)[:3, 3]))
        return total

    def scaled(self, factor: float) -> Chain:
        """This arm with every length times ``factor`` (translations, prismatic limits, ``length_scale``)."""

        def frame(t):
            if t is None:
                return None
            out = np.array(t, dtype=float)
            out[:3, 3] *= factor
            return out

        return dataclasses.replace(
            self,
            xyz=np.asarray(self.xyz) * factor,
            base=frame(self.base),
            tool=frame(self.tool),
            length_scale=None if self.length_scale is None else self.length_scale * factor,
            limits=scaled_limits(self.limits, self.prismatic, factor),
        )

    def describe(self) -> dict:
        """Plain parameters, for result files and cache keys; ``base``, ``tool``, ``limits``, ``name``, ``notes``
        and ``joint_names`` only when given."""
        desc: dict = {
            "type": "Chain",
            "xyz": np.asarray(self.xyz).tolist(),
            "rpy": np.asarray(self.rpy).tolist(),
            "axis": np.asarray(self.axis).tolist(),
            "joint_types": list(cast(tuple, self.joint_types)),
            "task": self.task,
            "length_scale": self.length_scale,
        }
        for key in ("base", "tool"):
            if getattr(self, key) is not None:
                desc[key] = np.asarray(getattr(self, key)).tolist()
        if self.limits is not None:
            desc["limits"] = validation.describe_limits(self.limits)
        if self.name is not None:
            desc["name"] = self.name
        if self.notes:
            desc["notes"] = list(self.notes)
        if self.joint_names is not None:
            desc["joint_names"] = list(self.joint_names)
        return desc

    @classmethod
    def from_description(cls, desc: dict) -> Chain:
        """Inverse of :meth:`describe`."""
        return cls(
            xyz=desc["xyz"],
            rpy=desc["rpy"],
            axis=desc["axis"],
            joint_types=tuple(desc["joint_types"]),
            base=desc.get("base"),
            tool=desc.get("tool"),
            task=desc.get("task", "position"),
            length_scale=desc.get("length_scale"),
            limits=validation.limits_from_description(desc.get("limits")),
            name=desc.get("name"),
            notes=tuple(desc.get("notes") or ()),
            joint_names=None if desc.get("joint_names") is None else tuple(desc["joint_names"]),
        )

    def __repr__(self) -> str:
        name = "" if self.name is None else f", name={self.name!r}"
        return f"Chain(n={self.n_joints}, task={self.task!r}{name})"


def _fold_fixed(xyz, rpy, axis, types, limits, tool):
    """The chain without its fixed joints: each folded into the next joint's origin, the last ones into the tool."""
    pending = None  # the fixed transforms since the last moving joint, composed
    out_xyz, out_rpy, out_axis, out_types, out_limits = [], [], [], [], []
    for j, kind in enumerate(types):
        step = transform(xyz[j], rpy[j])
        if kind == "fixed":
            pending = step if pending is None else pending @ step
            continue
        if pending is None:
            # Untouched: rpy -> matrix -> rpy would round the values a user typed.
            out_xyz.append(xyz[j])
            out_rpy.append(rpy[j])
        else:
            folded = pending @ step
            out_xyz.append(folded[:3, 3])
            out_rpy.append(matrix_rpy(folded[:3, :3]))
            pending = None
        out_axis.append(axis[j])
        out_types.append(kind)
        out_limits.append(limits[j])
    if pending is not None:
        tool = pending if tool is None else pending @ tool
    shape = (len(out_types), 3)
    return (
        np.asarray(out_xyz, dtype=float).reshape(shape),
        np.asarray(out_rpy, dtype=float).reshape(shape),
        np.asarray(out_axis, dtype=float).reshape(shape),
        tuple(out_types),
        tuple(out_limits),
        tool,
    )


def chain_from_dh(robot: DH, *, name: str | None = None) -> Chain:
    """The :class:`Chain` of a DH arm (either convention): the same positions, Jacobians and limits.

    Standard rows Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i): joint i turns
    about z of frame i-1, so its origin is row i-1's Tz Tx Rx (then the
    offset Rz(offset_i)), and the last row goes into the tool.  Modified
    rows Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i): Tz(d_i) commutes
    with the joint's own Rz, so the whole row except the joint is joint i's
    origin.  Prismatic joints slide along z and take the DH arm's
    ``prismatic_range`` as their limits unless they have their own.
    """
    n = robot.n_joints
    d, a, alpha, offset = (np.asarray(v, dtype=float) for v in (robot.d, robot.a, robot.alpha, robot.offset))
    rows = []
    for i in range(n):
        if robot.convention == "modified":
            step = _rx(alpha[i]) @ _translate(a[i], 0, 0) @ _translate(0, 0, d[i])
        elif i == 0:
            step = np.eye(4)
        else:
            step = _translate(0, 0, d[i - 1]) @ _translate(a[i - 1], 0, 0) @ _rx(alpha[i - 1])
        rows.append(step @ _rz(offset[i]))
    tool = np.eye(4)
    if robot.convention == "standard":
        tool = _translate(0, 0, d[-1]) @ _translate(a[-1], 0, 0) @ _rx(alpha[-1])
    if robot.tool is not None:
        tool = tool @ _translate(*np.asarray(robot.tool, dtype=float))
    limits = list(robot.limits or (None,) * n)
    for i, pr in enumerate(robot.prismatic):
        if pr and limits[i] is None:
            limits[i] = robot.prismatic_range
    return Chain(
        xyz=[r[:3, 3] for r in rows],
        rpy=[matrix_rpy(r[:3, :3]) for r in rows],
        axis=[[0.0, 0.0, 1.0]] * n,
        joint_types=tuple("prismatic" if pr else "revolute" for pr in robot.prismatic),
        tool=tool,
        task=robot.task,
        length_scale=robot.length_scale,
        limits=tuple(limits),
        name=robot.name if name is None else name,
    )


def _translate(x, y, z) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


def _rx(angle) -> np.ndarray:
    return transform(rpy=(angle, 0.0, 0.0))


def _rz(angle) -> np.ndarray:
    return transform(rpy=(0.0, 0.0, angle))


# Arms with a 3-D task point: the maps that take one take either model.
SPATIAL_ROBOTS = (DH, Chain)
SpatialRobot = DH | Chain
ROBOTS = (robots.Planar, DH, Chain)
# Every robot model, for annotations (robots.Robot holds the two defined before Chain).
AnyRobot: TypeAlias = robots.Robot | Chain

robots.register_description("Chain", Chain.from_description)
