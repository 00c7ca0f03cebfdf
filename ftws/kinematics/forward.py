"""Forward kinematics and manipulator Jacobians of planar arms, Denavit-Hartenberg arms and serial chains.

Every kernel is written for one configuration ``q`` of shape ``(n,)`` and
batched over any leading axes with ``jax.vmap`` by :func:`batched`.
"""

from __future__ import annotations

import functools
import math
from typing import cast

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ftws.kinematics.batches import MAX_EAGER_BUCKET, in_buckets
from ftws.kinematics.chain import ROBOTS, Chain
from ftws.kinematics.robots import DH, Planar


def batched(single):
    """Lift ``single(robot, q:(n,), *args)`` to ``q:(..., n)`` by flattening and vmapping."""

    @functools.wraps(single)
    def wrapper(robot, q, *args):
        lead = q.shape[:-1]
        flat = q.reshape((-1, q.shape[-1]))
        out = jax.vmap(lambda qi: single(robot, qi, *args))(flat)
        return jax.tree_util.tree_map(lambda x: x.reshape(lead + x.shape[1:]), out)

    return wrapper


# --------------------------------------------------------------- column form
# The kernels below work on per-joint lists of arrays of any broadcastable
# shapes: scalars for one configuration, or, for a block of a regular grid,
# each joint's values along its own axis.  Every product then stays as small
# as the joints it depends on, so a grid block pays for trigonometry once per
# grid line, not per point (angle addition builds the rest), and XLA
# vectorizes the per-point arithmetic across configurations.


def _rotate(c, s, ct, st):
    """cos and sin of phi + theta from those of phi and theta (angle addition)."""
    return c * ct - s * st, s * ct + c * st


def planar_columns(robot: Planar, q):
    """Jacobian columns and end-effector position of a planar arm, q a list of n joint angles.

    Returns ``(columns, (x, y))``; column i is a tuple of the m entries of J[:, i].
    """
    n = robot.n_joints
    assert len(q) == n, (len(q), n)
    a = jnp.asarray(robot.lengths, jnp.result_type(*q))
    c, s = jnp.cos(q[0]), jnp.sin(q[0])
    links = []
    for i in range(n):
        if i:
            c, s = _rotate(c, s, jnp.cos(q[i]), jnp.sin(q[i]))
        links.append((a[i] * c, a[i] * s))
    # p - p_i is the sum of the links from joint i outward.
    tails = [links[-1]]
    for lx, ly in links[-2::-1]:
        tails.append((lx + tails[-1][0], ly + tails[-1][1]))
    tails = tails[::-1]
    columns: list[tuple] = [(-ty, tx) for tx, ty in tails]  # R90 (p - p_i)
    if robot.task == "pose":
        columns = [col + (robot.length_scale,) for col in columns]
    return columns, tails[0]


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def dh_frames_columns(robot: DH, q):
    """Joint axes and the end effector (tuples of 3 arrays) for a list of n joint values.

    Returns ``(origins, axes, p)``: ``origins[i]`` a point on joint i+1's
    axis (the origin of frame i in the standard convention, of frame i+1
    in the modified one), ``axes[i]`` that axis's unit vector, ``p`` the
    end effector (frame n's origin plus the tool in frame n's axes).  Each
    elementary move is written on the frame's axes so that it is a few
    products: standard rows Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), modified
    rows Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i).
    """
    n = robot.n_joints
    assert len(q) == n, (len(q), n)
    dtype = jnp.result_type(*q)
    d_, a_, alpha, offset = (jnp.asarray(v, dtype) for v in (robot.d, robot.a, robot.alpha, robot.offset))
    modified = robot.convention == "modified"
    one, zero = 1.0, 0.0
    x: tuple = (one, zero, zero)
    y: tuple = (zero, one, zero)
    z: tuple = (zero, zero, one)
    o: tuple = (zero, zero, zero)
    origins, axes = [], []
    for i in range(n):
        theta = offset[i] if robot.prismatic[i] else q[i] + offset[i]
        d = d_[i] + q[i] if robot.prismatic[i] else d_[i]
        ct, st = jnp.cos(theta), jnp.sin(theta)
        ca, sa = jnp.cos(alpha[i]), jnp.sin(alpha[i])
        if modified:
            # Rx(alpha_{i-1}) Tx(a_{i-1}): the new z is joint i's axis.
            y, z = tuple(ca * yr + sa * zr for yr, zr in zip(y, z)), tuple(ca * zr - sa * yr for yr, zr in zip(y, z))
            o = tuple(orr + a_[i] * xr for orr, xr in zip(o, x))
            axes.append(z)
            # Rz(theta_i) Tz(d_i)
            x, y = tuple(ct * xr + st * yr for xr, yr in zip(x, y)), tuple(ct * yr - st * xr for xr, yr in zip(x, y))
            o = tuple(orr + d * zr for orr, zr in zip(o, z))
            origins.append(o)
            continue
        axes.append(z)
        origins.append(o)
        x_new = tuple(ct * xr + st * yr for xr, yr in zip(x, y))
        u = tuple(ct * yr - st * xr for xr, yr in zip(x, y))  # y turned by theta
        o = tuple(orr + d * zr + a_[i] * xn for orr, zr, xn in zip(o, z, x_new))
        y, z = tuple(ca * ur + sa * zr for ur, zr in zip(u, z)), tuple(ca * zr - sa * ur for ur, zr in zip(u, z))
        x = x_new
    if robot.tool is not None:
        t = jnp.asarray(robot.tool, dtype)
        o = tuple(orr + t[0] * xr + t[1] * yr + t[2] * zr for orr, xr, yr, zr in zip(o, x, y, z))
    return origins, axes, o


def geometric_columns(robot, origins, axes, p):
    """Jacobian columns from each joint's axis ``axes[i]``, a point ``origins[i]`` on it, and the end effector.

    Revolute: linear z_i x (p - o_i), angular z_i; prismatic: linear z_i,
    angular 0.  For ``task="full"`` the angular rows, times the robot's
    ``length_scale``, follow the linear ones.
    """
    columns = []
    for i, (zi, oi) in enumerate(zip(axes, origins)):
        if robot.prismatic[i]:
            linear, angular = zi, (0.0, 0.0, 0.0)
        else:
            linear, angular = _cross(zi, tuple(pr - orr for pr, orr in zip(p, oi))), zi
        if robot.task == "full":
            # Set for every full-pose arm (checked when it is built); a leaf, so a traced scalar in a kernel.
            scale = cast(float, robot.length_scale)
            linear = linear + (angular if robot.prismatic[i] else tuple(scale * w for w in angular))
        columns.append(linear)
    return columns


def dh_columns(robot: DH, q):
    """Jacobian columns and end-effector position of a DH arm, q a list of n joint values."""
    origins, axes, p = dh_frames_columns(robot, q)
    return geometric_columns(robot, origins, axes, p), p


def _combine(frame, coefficients):
    """sum_k coefficients[k] * frame[k], the frame a tuple of 3 columns (each a tuple of 3 arrays)."""
    return tuple(sum(c * col[r] for c, col in zip(coefficients, frame)) for r in range(3))


def _origin_rotations(rpy):
    """(n, 3, 3) Rz(yaw) Ry(pitch) Rx(roll) of each row (URDF origins), from the robot's leaves."""
    cr, cp, cy = (jnp.cos(rpy[:, k]) for k in range(3))
    sr, sp, sy = (jnp.sin(rpy[:, k]) for k in range(3))
    return jnp.stack(
        [
            jnp.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
            jnp.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
            jnp.stack([-sp, cp * sr, cp * cr], -1),
        ],
        -2,
    )


def chain_frames_columns(robot: Chain, q, rotation: bool = False):
    """Joint axes and the end effector (tuples of 3 arrays) of a chain, q a list of n joint values.

    Returns ``(origins, axes, p)`` as :func:`dh_frames_columns` (``origins[i]``
    joint i+1's frame origin, on its axis), and with ``rotation=True`` also
    the end effector's frame (its x, y, z axes, tool included).  The frame is
    carried as three columns: an origin's fixed rotation is applied before the
    joint's own motion (so on arrays that do not yet vary with q_i), and a
    joint about a coordinate axis turns only the two other columns.
    """
    n = robot.n_joints
    assert len(q) == n, (len(q), n)
    dtype = jnp.result_type(*q)
    xyz, axis = (jnp.asarray(v, dtype) for v in (robot.xyz, robot.axis))
    fixed = _origin_rotations(jnp.asarray(robot.rpy, dtype))
    structure = cast(tuple, robot.structure)
    one, zero = 1.0, 0.0
    frame: tuple = ((one, zero, zero), (zero, one, zero), (zero, zero, one))
    o: tuple = (zero, zero, zero)
    if robot.base is not None:
        base = jnp.asarray(robot.base, dtype)
        frame = tuple(tuple(base[r, c] for r in range(3)) for c in range(3))
        o = tuple(base[r, 3] for r in range(3))
    origins, axes = [], []
    for i in range(n):
        code, plain = structure[i]
        o = tuple(orr + t for orr, t in zip(o, _combine(frame, [xyz[i, k] for k in range(3)])))
        if not plain:
            frame = tuple(_combine(frame, [fixed[i, k, c] for k in range(3)]) for c in range(3))
        if code is None:
            w = _combine(frame, [axis[i, k] for k in range(3)])
        else:
            k, sign = code
            w = tuple(sign * e for e in frame[k])
        axes.append(w)
        origins.append(o)
        if robot.prismatic[i]:
            o = tuple(orr + q[i] * e for orr, e in zip(o, w))
            continue
        if i == n - 1 and robot.tool is None and not rotation:
            break  # the last frame's orientation moves nothing that is asked for
        ct, st = jnp.cos(q[i]), jnp.sin(q[i])
        if code is not None:
            k, sign = code
            st = sign * st
            # Rotation about e_k by theta: the next column turns toward the one after it.
            a, b = (k + 1) % 3, (k + 2) % 3
            turned = [None, None, None]
            turned[k] = frame[k]
            turned[a] = tuple(ct * ar + st * br for ar, br in zip(frame[a], frame[b]))
            turned[b] = tuple(ct * br - st * ar for ar, br in zip(frame[a], frame[b]))
            frame = tuple(turned)
        else:
            # Rodrigues: R(u, theta) = c I + s [u]x + (1 - c) u u^T, in the joint's frame, applied to the columns.
            u = [axis[i, r] for r in range(3)]
            vc = 1.0 - ct
            rot = [[vc * u[r] * u[c] + (ct if r == c else 0.0) for c in range(3)] for r in range(3)]
            rot[0][1], rot[1][0] = rot[0][1] - st * u[2], rot[1][0] + st * u[2]
            rot[0][2], rot[2][0] = rot[0][2] + st * u[1], rot[2][0] - st * u[1]
            rot[1][2], rot[2][1] = rot[1][2] - st * u[0], rot[2][1] + st * u[0]
            frame = tuple(_combine(frame, [rot[r][c] for r in range(3)]) for c in range(3))
    if robot.tool is not None:
        tool = jnp.asarray(robot.tool, dtype)
        o = tuple(orr + t for orr, t in zip(o, _combine(frame, [tool[r, 3] for r in range(3)])))
        if rotation:
            frame = tuple(_combine(frame, [tool[r, c] for r in range(3)]) for c in range(3))
    if rotation:
        return origins, axes, o, frame
    return origins, axes, o


def chain_columns(robot: Chain, q):
    """Jacobian columns and end-effector position of a chain, q a list of n joint values."""
    origins, axes, p = chain_frames_columns(robot, q)
    return geometric_columns(robot, origins, axes, p), p


def jacobian_columns(robot, q):
    """``(columns, position)`` for a list of joint values (see :func:`planar_columns`)."""
    if isinstance(robot, Planar):
        return planar_columns(robot, q)
    if isinstance(robot, DH):
        return dh_columns(robot, q)
    if isinstance(robot, Chain):
        return chain_columns(robot, q)
    raise TypeError(f"expected ftws.Planar, ftws.DH or ftws.Chain, got {type(robot).__name__}")


def stack_columns(columns, dtype):
    """(m, n, *batch) from column form, broadcasting the entries to one shape."""
    entries = jnp.broadcast_arrays(*[jnp.asarray(e, dtype) for col in columns for e in col])
    m = len(columns[0])
    # Stacked straight into (m, n, ...): stacking (n m, ...) and transposing made XLA recompute
    # the kinematics for every entry (3.5x slower for a 7-DOF arm).
    return jnp.stack([jnp.stack(entries[c * m : (c + 1) * m]) for c in range(len(columns))], axis=1)


def _split(q):
    return [q[i] for i in range(q.shape[0])]


# ------------------------------------------------------------------ public
def joint_positions_single(robot, q):
    """:func:`joint_positions` of one configuration q of shape (n,)."""
    if isinstance(robot, Planar):
        # Joint i sits at p - (p - p_i); the columns hold R90 (p - p_i).
        columns, (px, py) = planar_columns(robot, _split(q))
        points = [(px - col[1], py + col[0]) for col in columns] + [(px, py)]
        return jnp.stack([jnp.stack(jnp.broadcast_arrays(*pt)) for pt in points]).astype(q.dtype)
    frames = chain_frames_columns if isinstance(robot, Chain) else dh_frames_columns
    origins, _, p = frames(robot, _split(q))
    points = origins + [p]
    return jnp.stack([jnp.stack([jnp.asarray(c, q.dtype) for c in jnp.broadcast_arrays(*o)]) for o in points])


def chain_pose_single(robot: Chain, q):
    """The end effector's pose (4, 4) (rotation and position, tool included) of a chain, q of shape (n,)."""
    _, _, p, frame = chain_frames_columns(robot, _split(q), rotation=True)
    rows = [[frame[c][r] for c in range(3)] + [p[r]] for r in range(3)]
    entries = [jnp.asarray(e, q.dtype) for row in rows for e in row]
    top = jnp.stack(jnp.broadcast_arrays(*entries)).reshape(3, 4)
    return jnp.concatenate([top, jnp.asarray([[0.0, 0.0, 0.0, 1.0]], q.dtype)])


def position_single(robot, q: Float[Array, " n"]) -> Float[Array, " d"]:
    """:func:`position` of one configuration q of shape (n,)."""
    _, p = jacobian_columns(robot, _split(q))
    return jnp.stack([jnp.asarray(c, q.dtype) for c in p])


def jacobian_single(robot, q: Float[Array, " n"]) -> Float[Array, "m n"]:
    """:func:`jacobian` of one configuration q of shape (n,)."""
    columns, _ = jacobian_columns(robot, _split(q))
    jac = stack_columns(columns, q.dtype)
    assert jac.shape == (robot.task_dim, robot.n_joints), jac.shape
    return jac


def position_and_jacobian_single(robot, q: Float[Array, " n"]) -> tuple[Float[Array, " d"], Float[Array, "m n"]]:
    """:func:`position_single` and :func:`jacobian_single` from one pass through the kinematics."""
    columns, p = jacobian_columns(robot, _split(q))
    return jnp.stack([jnp.asarray(c, q.dtype) for c in p]), stack_columns(columns, q.dtype)


def distance_single(robot, q: Float[Array, " n"]) -> Float[Array, ""]:
    """:func:`distance` of one configuration q of shape (n,)."""
    return jnp.linalg.norm(position_single(robot, q))


def as_joint_values(robot, q):
    """q as a float array of shape (..., n): integer and bool angles become the working float type.

    Lists and tuples are accepted; a wrong last axis is a ValueError (not an
    assertion, which ``python -O`` would drop).  Works on tracers too.
    """
    if not isinstance(robot, ROBOTS):
        raise TypeError(f"expected ftws.Planar, ftws.DH or ftws.Chain, got {type(robot).__name__}")
    if not isinstance(q, (jax.Array, jax.core.Tracer)):
        try:
            q = np.asarray(q)
        except (TypeError, ValueError):
            raise TypeError(f"q must be an array of joint values, got {q!r}") from None
    if np.dtype(q.dtype).kind not in "biuf":
        raise TypeError(f"q must hold real numbers, got dtype {q.dtype}")
    q = jnp.asarray(q)
    if not jnp.issubdtype(q.dtype, jnp.floating):
        # Cast before the kinematics: lengths, cos and sin would otherwise be cast to the integer dtype.
        q = q.astype(jnp.result_type(float))
    n = robot.n_joints
    if q.ndim < 1 or q.shape[-1] != n:
        raise ValueError(f"q must have shape (..., {n}) for this {n}-joint arm, got {q.shape}")
    return q


def configuration_text(robot, q) -> tuple[str, str]:
    """(label, text) of a configuration ``q`` (n,) as a summary prints it, each joint in its own unit.

    Revolute joints in degrees; a prismatic joint (a torso, a finger) in the robot's length unit, which
    degrees would turn from 0.261 into "15.0".
    """
    q = np.asarray(q, dtype=np.float64)
    slides = tuple(getattr(robot, "prismatic", ()) or ()) or (False,) * q.shape[-1]
    if not any(slides):
        return "at q (deg)", np.array2string(np.degrees(q), precision=2, separator=", ", suppress_small=True)
    values = [f"{v:.4g}" if slide else f"{math.degrees(v):.2f} deg" for v, slide in zip(q, slides)]
    joints = ", ".join(str(j + 1) for j, slide in enumerate(slides) if slide)
    return "at q", f"[{', '.join(values)}] (prismatic joint{'s' if joints.count(',') else ''} {joints} in length)"


def working_dtype(dtype) -> np.dtype:
    """``dtype=`` of the kinematics and the measures: float32 or float64; None is JAX's default float type
    (float32, or float64 when x64 mode is on)."""
    if dtype is None:
        return np.dtype(jnp.result_type(float))
    try:
        out = np.dtype(dtype)
    except TypeError:
        raise TypeError(f"dtype must be float32 or float64, got {dtype!r}") from None
    if out not in (np.float32, np.float64):
        raise ValueError(f"dtype must be float32 or float64, got {out}")
    return out


def _evaluate(single, robot, q, dtype):
    """``single`` over q of shape (..., n), in ``dtype`` (see :func:`position`).

    Concrete q runs in the canonical batch sizes of :func:`~ftws.kinematics.batches.in_buckets`, so that
    the eager operations compile for a few shapes, not for every batch size; padding changed no row's
    value, bit for bit (tests/test_batches.py).  Under a trace (jit, grad, vmap) q is
    lifted as it is: the caller's program fixes its shape, and a host loop cannot run on a tracer.
    """
    lifted = batched(single)

    def rows(flat):
        # A JAX array once: a numpy one would be copied to the device by every operation that reads it.
        return lifted(robot, jnp.asarray(flat))

    if dtype is None:
        q = as_joint_values(robot, q)
        if isinstance(q, jax.core.Tracer):
            return lifted(robot, q)
        return jnp.asarray(in_buckets(rows, q, ceiling=MAX_EAGER_BUCKET))
    dtype = working_dtype(dtype)
    # A numpy array, as the measures return: a float64 JAX array outside x64 mode would be cut back to
    # float32 by the next JAX operation on it.
    if dtype == np.float32:
        # The robot's numbers follow q's dtype in the kernels, so float32 q is a float32 computation even
        # when x64 mode is on.
        return in_buckets(rows, as_joint_values(robot, q).astype(dtype), ceiling=MAX_EAGER_BUCKET)
    with jax.enable_x64(True):
        return in_buckets(rows, as_joint_values(robot, q).astype(dtype), ceiling=MAX_EAGER_BUCKET)


def position(robot, q: Float[ArrayLike, "*batch n"], *, dtype=None) -> Float[Array | np.ndarray, "*batch d"]:
    """End-effector position p(q): (..., 2) planar or (..., 3) spatial, in the robot's length unit.

    ``q``: a numpy or JAX array of joint values, shape (..., n) (radians;
    length for prismatic joints).
    ``dtype``: default None, JAX's default float type (float32, or float64
    in x64 mode), returning a JAX array that jit, grad and vmap can trace;
    float32 or float64 computes in that precision (float64 switches x64 on
    for this call only) and returns a numpy array, as the measures do.
    """
    return _evaluate(position_single, robot, q, dtype)


def jacobian(robot, q: Float[ArrayLike, "*batch n"], *, dtype=None) -> Float[Array | np.ndarray, "*batch m n"]:
    """The task Jacobian J(q) = dp/dq (with orientation rows for the pose and full tasks): (..., m, n).

    ``q`` of shape (..., n); positional rows in length per radian, angular
    rows scaled by the robot's ``length_scale``.
    ``dtype``: default None, JAX's default float type (float32, or float64
    in x64 mode), returning a JAX array that jit, grad and vmap can trace;
    float32 or float64 computes in that precision (float64 switches x64 on
    for this call only) and returns a numpy array, as the measures do.

    Example::

        ftws.jacobian(ftws.Planar([1.0, 1.0]), np.zeros((1, 2)))  # (1, 2, 2): [[[0, 0], [2, 1]]]
    """
    return _evaluate(jacobian_single, robot, q, dtype)


def joint_positions(
    robot, q: Float[ArrayLike, "*batch n"], *, dtype=None
) -> Float[Array | np.ndarray, "*batch n_plus_1 d"]:
    """Positions of joint 1 .. joint n and the end effector: (..., n + 1, dim), dim 2 (planar) or 3 (spatial).

    A DH joint's position is the origin of the frame on its axis: frame i-1
    for joint i in the standard convention, frame i in the modified one.

    ``q`` of shape (..., n) (radians; length for prismatic joints);
    positions in the robot's length unit.
    ``dtype``: default None, JAX's default float type (float32, or float64
    in x64 mode), returning a JAX array that jit, grad and vmap can trace;
    float32 or float64 computes in that precision (float64 switches x64 on
    for this call only) and returns a numpy array, as the measures do.
    """
    return _evaluate(joint_positions_single, robot, q, dtype)


def distance(robot, q: Float[ArrayLike, "*batch n"], *, dtype=None) -> Float[Array | np.ndarray, "*batch"]:
    """|p|, the distance of the end effector from the base origin: (...), in the robot's length unit.

    ``q`` of shape (..., n).
    ``dtype``: default None, JAX's default float type (float32, or float64
    in x64 mode), returning a JAX array that jit, grad and vmap can trace;
    float32 or float64 computes in that precision (float64 switches x64 on
    for this call only) and returns a numpy array, as the measures do.
    """
    return _evaluate(distance_single, robot, q, dtype)


# ------------------------------------------------------------------- pose
def _homogeneous(rot, trans):
    top = jnp.concatenate([rot, trans[:, None]], axis=1)
    return jnp.concatenate([top, jnp.asarray([[0.0, 0.0, 0.0, 1.0]], rot.dtype)], axis=0)


def _rot_z(theta):
    c, s = jnp.cos(theta), jnp.sin(theta)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, -s, zero]), jnp.stack([s, c, zero]), jnp.stack([zero, zero, one])])


def _rot_x(alpha):
    c, s = jnp.cos(alpha), jnp.sin(alpha)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([one, zero, zero]), jnp.stack([zero, c, -s]), jnp.stack([zero, s, c])])


def pose_single(robot, q):
    """:func:`pose` of one configuration q of shape (n,)."""
    dtype = q.dtype
    if isinstance(robot, Planar):
        phi = jnp.cumsum(q)
        a = jnp.asarray(robot.lengths, dtype)
        p = jnp.stack([jnp.sum(a * jnp.cos(phi)), jnp.sum(a * jnp.sin(phi)), jnp.zeros((), dtype)])
        return _homogeneous(_rot_z(phi[-1]), p)
    if isinstance(robot, Chain):
        return chain_pose_single(robot, q)
    d_, a_, alpha, offset = (jnp.asarray(v, dtype) for v in (robot.d, robot.a, robot.alpha, robot.offset))
    rot, trans = jnp.eye(3, dtype=dtype), jnp.zeros(3, dtype)
    for i in range(robot.n_joints):
        theta = offset[i] if robot.prismatic[i] else q[i] + offset[i]
        d = d_[i] + q[i] if robot.prismatic[i] else d_[i]
        if robot.convention == "modified":
            trans = trans + a_[i] * rot[:, 0]
            rot = rot @ _rot_x(alpha[i]) @ _rot_z(theta)
            trans = trans + d * rot[:, 2]
        else:
            rot = rot @ _rot_z(theta)
            trans = trans + d * rot[:, 2] + a_[i] * rot[:, 0]
            rot = rot @ _rot_x(alpha[i])
    if robot.tool is not None:
        trans = trans + rot @ jnp.asarray(robot.tool, dtype)
    return _homogeneous(rot, trans)


def pose(robot, q: Float[ArrayLike, "*batch n"], *, dtype=None) -> Float[Array | np.ndarray, "*batch 4 4"]:
    """The end-effector pose T(q): (..., 4, 4), rotation and position of the last frame in the base frame.

    A DH arm's last frame is frame n (the tool translation, if any, moves
    its origin, not its axes); a chain's is its tool frame; a planar arm's is the last link's frame (x
    along the link, z along the joint axes, the plane z = 0).  Built as the
    product of the elementary transforms of the DH rows (standard:
    Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i); modified: Rx(alpha_{i-1})
    Tx(a_{i-1}) Rz(theta_i) Tz(d_i)), independently of the Jacobian kernels.

    ``q`` of shape (..., n); positions in the robot's length unit.
    ``dtype``: default None, JAX's default float type (float32, or float64
    in x64 mode), returning a JAX array that jit, grad and vmap can trace;
    float32 or float64 computes in that precision (float64 switches x64 on
    for this call only) and returns a numpy array, as the measures do.
    """
    return _evaluate(pose_single, robot, q, dtype)
