"""Regular joint grids, generated chunk by chunk inside compiled code.

A grid is never materialized: a chunk is named by the mixed-radix digits
of its first point (computed on the host with Python integers, so grids
larger than 2**31 points are fine) and each point's joint angles are built
from its digits in the kernel.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Sequence

import jax.numpy as jnp
import numpy as np

from ftws.kernel.joints import held_value, idle_joints
from ftws.validation import resolution_per_joint


@dataclasses.dataclass(frozen=True)
class JointGrid:
    """A regular grid over some joints of an n-joint arm; the others are fixed.

    ``joints`` the gridded joints (0-based), ``resolution`` points per
    gridded joint, ``lower`` / ``upper`` their ranges (radians, or length
    for prismatic joints), ``fixed`` the value of every one of the n joints
    that is not gridded (n entries).  ``periodic`` joints run over
    [lower, upper) with the endpoint left out (a full turn), the others over
    the closed interval [lower, upper].  The grid is never materialized:
    maps stream it in chunks.
    """

    n_joints: int
    joints: tuple[int, ...]
    resolution: tuple[int, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    periodic: tuple[bool, ...]
    fixed: tuple[float, ...]  # (n,) values of the joints not on the grid

    @property
    def size(self) -> int:
        return math.prod(self.resolution)

    @property
    def step(self) -> tuple[float, ...]:
        return tuple(
            (hi - lo) / (r if per else max(r - 1, 1))
            for lo, hi, r, per in zip(self.lower, self.upper, self.resolution, self.periodic)
        )

    def axis(self, i: int) -> np.ndarray:
        """The values of the i-th gridded joint."""
        return self.lower[i] + np.arange(self.resolution[i]) * self.step[i]

    def digits(self, flat_index: int) -> np.ndarray:
        """Mixed-radix digits of a flat point index (last joint fastest)."""
        out = []
        for r in reversed(self.resolution):
            flat_index, digit = divmod(flat_index, r)
            out.append(digit)
        return np.asarray(out[::-1], dtype=np.int32)

    def chunks(self, chunk_size: int) -> Iterator[tuple[np.ndarray, int]]:
        """(digits of the first point, number of valid points) per chunk."""
        for start in range(0, self.size, chunk_size):
            yield self.digits(start), min(chunk_size, self.size - start)

    def points(self, base_digits, chunk_size: int, dtype, offset=0):
        """Joint angles (chunk_size, n) of the points base + offset, base + offset + 1, ... (jittable).

        Adds the local offset to the base digits with carries, so every
        intermediate stays far below 2**31 (offset + chunk_size must too).
        """
        local = offset + jnp.arange(chunk_size, dtype=jnp.int32)
        digits, _ = _add_with_carry(base_digits, local, self.resolution)
        return self.angles(digits, dtype)

    def angles(self, digits, dtype):
        """Joint angles (batch, n) from per-axis digit arrays (batch,) (jittable)."""
        batch = jnp.shape(digits[0])
        q = jnp.broadcast_to(jnp.asarray(self.fixed, dtype), batch + (self.n_joints,))
        for i, joint in enumerate(self.joints):
            q = q.at[..., joint].set(self._axis_values(i, digits[i], dtype))
        return q

    def _axis_values(self, i, digits, dtype):
        return self.lower[i] + digits.astype(dtype) * jnp.asarray(self.step[i], dtype)

    # ------------------------------------------------------------ blocks
    # A chunk is a block: the last ``inner_axes`` gridded joints run over
    # their whole range in every chunk (so their values are 1-D tables along
    # their own array axes), the outer ones over ``rows`` consecutive settings.
    # Kernels written on broadcastable per-joint arrays then pay for anything
    # that depends on a joint once per value of that joint, not per point.

    def layout(self, chunk_size: int) -> tuple[int, int, int]:
        """(inner_axes, rows, inner_size) of the blocks of about ``chunk_size`` points."""
        inner_axes, inner_size = 0, 1
        for r in reversed(self.resolution):
            if inner_size * r > chunk_size:
                break
            inner_axes, inner_size = inner_axes + 1, inner_size * r
        n_rows = math.prod(self.resolution[: len(self.resolution) - inner_axes])
        rows = max(1, min(chunk_size // inner_size, n_rows))
        return inner_axes, rows, inner_size

    def block_values(self, base_row_digits, row_offsets, inner_axes: int, dtype):
        """Per-joint values of the block of rows base + row_offsets (jittable).

        Returns the n joint values as arrays broadcastable to
        ``(rows, inner_size)``: an outer joint's as (rows, 1), an inner one's
        as (1, inner_size) (the same for every block), a fixed joint's as a
        scalar; and a (rows,) mask of the rows inside the grid.  Two axes, not
        one per inner joint: XLA vectorizes along the last axis, which must
        not be a short one.
        """
        outer = len(self.resolution) - inner_axes
        digits, carry = _add_with_carry(base_row_digits, row_offsets, self.resolution[:outer])
        inner = self._inner_digits(jnp.arange(math.prod(self.resolution[outer:]), dtype=jnp.int32), inner_axes)
        values = [jnp.asarray(f, dtype) for f in self.fixed]
        for i, joint in enumerate(self.joints):
            if i < outer:
                values[joint] = self._axis_values(i, digits[i], dtype)[:, None]
            else:
                values[joint] = self._axis_values(i, inner[i - outer], dtype)[None, :]
        return values, carry == 0

    def _inner_digits(self, flat, inner_axes: int):
        inner_res = self.resolution[len(self.resolution) - inner_axes :]
        digits = [None] * inner_axes
        for i in reversed(range(inner_axes)):
            flat, digits[i] = flat // inner_res[i], flat % inner_res[i]
        return digits

    def block_angles(self, base_row_digits, row_offsets, local, inner_axes: int, dtype):
        """Joint angles (batch, n) of points given by their flat index ``local`` in a block."""
        outer = len(self.resolution) - inner_axes
        inner_size = math.prod(self.resolution[outer:])
        row, rest = local // inner_size, local % inner_size
        outer_digits, _ = _add_with_carry(base_row_digits, row_offsets[row], self.resolution[:outer])
        return self.angles(list(outer_digits) + self._inner_digits(rest, inner_axes), dtype)

    def describe(self) -> dict:
        return {
            "joints": list(self.joints),
            "resolution": list(self.resolution),
            "lower": list(self.lower),
            "upper": list(self.upper),
            "periodic": list(self.periodic),
            "fixed": list(self.fixed),
        }


def _add_with_carry(base_digits, offsets, radix):
    """Digits of base + offsets (offsets an int32 array), and the carry out of the top digit."""
    carry = offsets
    digits = [None] * len(radix)
    for i in reversed(range(len(radix))):
        total = base_digits[i] + carry
        digits[i] = total % radix[i]
        carry = total // radix[i]
    return digits, carry


def wrap_angle(angle):
    """Angles (radians, any shape) wrapped to [-pi, pi): the one convention for joint angles on the host."""
    wrapped = np.mod(np.asarray(angle, dtype=np.float64) + np.pi, 2 * np.pi) - np.pi
    # mod can round a tiny negative angle + pi up to 2 pi: keep the interval half-open.
    return np.where(wrapped >= np.pi, wrapped - 2 * np.pi, wrapped)


def grid_joints(robot, ranges: Sequence | None = None, *, drop_idle: bool = True) -> tuple[tuple[int, ...], dict]:
    """The joints a grid of ``robot`` runs over (0-based), and those it drops with the reason.

    Dropped: a free first joint (one turning the whole arm about the base
    axis: K and |p| do not depend on it), and with ``drop_idle`` every joint
    whose motion changes neither the task point nor the Jacobian
    (:func:`ftws.kernel.joints.idle_joints`, within ``ranges``).
    """
    dropped = {}
    if robot.free_first_joint:
        dropped[0] = FREE_FIRST
    if drop_idle:
        for j, why in idle_joints(robot, ranges).items():
            dropped.setdefault(j, why)
    return tuple(j for j in range(robot.n_joints) if j not in dropped), dropped


FREE_FIRST = "it turns the whole arm about the base axis: K and |p| do not depend on it"


def _range_of(j: int, rng) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in rng)
    except (TypeError, ValueError):
        raise ValueError(f"range of joint {j + 1} must be None or (lo, hi), got {rng!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ValueError(f"range of joint {j + 1} must have finite lo <= hi, got {rng!r}")
    return lo, hi


def joint_grid(robot, resolution, ranges: Sequence | None = None, *, drop_idle: bool = True) -> JointGrid:
    """The grid for ``robot``: every joint but those whose motion cannot change |p| or K.

    Example::

        ftws.joint_grid(ftws.Planar([1, 1, 1]), 64).resolution  # (64, 64): joints 2 and 3

    ``resolution`` is an int (all gridded joints) or one int per gridded
    joint.  ``ranges`` has one entry per joint of the arm, each ``None``
    (a full turn for a revolute joint, ``robot.prismatic_range`` for a
    prismatic one) or ``(lo, hi)``; default the robot's ``limits`` (all
    None when it has none).  Off the grid (:func:`grid_joints`): a free first
    joint, whatever its range, and (``drop_idle``, the default) every joint
    that moves neither the task point nor the Jacobian, such as the last
    joint of a position task whose flange lies on its axis.  Each is held at
    0, or at the end of its range nearest 0 when 0 is outside it, so that
    every configuration of the grid lies within the ranges.
    """
    n = robot.n_joints
    if ranges is not None:
        ranges = list(ranges)
        if len(ranges) != n:
            raise ValueError(f"ranges needs one entry per joint ({n}), got {len(ranges)}: {ranges!r}")
        for j, rng in enumerate(ranges):
            if rng is not None:
                _range_of(j, rng)
    joints, _ = grid_joints(robot, ranges, drop_idle=drop_idle)
    if not joints:
        raise ValueError(f"a {n}-joint arm whose joints cannot change |p| or K has no joints to grid")
    resolution = resolution_per_joint(resolution, joints)
    if ranges is None:
        ranges = list(getattr(robot, "limits", None) or [None] * n)
    fixed = [0.0] * n
    for j in range(n):
        if j not in joints and ranges[j] is not None:
            # 0 stays 0 (and today's grids keep their descriptions) whenever the range holds it.
            fixed[j] = held_value(*_range_of(j, ranges[j]))
    prismatic = getattr(robot, "prismatic", None) or (False,) * n
    lower, upper, periodic = [], [], []
    for j in joints:
        rng = ranges[j]
        if rng is None and prismatic[j]:
            rng = robot.prismatic_range
        if rng is None:
            lower.append(-math.pi)
            upper.append(math.pi)
            periodic.append(True)
            continue
        lo, hi = _range_of(j, rng)
        lower.append(lo)
        upper.append(hi)
        periodic.append(False)
    return JointGrid(n, joints, resolution, tuple(lower), tuple(upper), tuple(periodic), tuple(fixed))


# ------------------------------------------------------- kind: MaxKCurve
def grid_from_description(desc: dict) -> JointGrid:
    """Inverse of ``JointGrid.describe()`` (the arm's joint count is len(fixed))."""
    return JointGrid(
        n_joints=len(desc["fixed"]),
        joints=tuple(int(j) for j in desc["joints"]),
        resolution=tuple(int(r) for r in desc["resolution"]),
        lower=tuple(float(x) for x in desc["lower"]),
        upper=tuple(float(x) for x in desc["upper"]),
        periodic=tuple(bool(p) for p in desc["periodic"]),
        fixed=tuple(float(x) for x in desc["fixed"]),
    )
