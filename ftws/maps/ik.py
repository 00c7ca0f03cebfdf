"""Batched inverse kinematics with locked joints: can the arm still reach a pose when some joints are stuck?

:func:`reach_with_locked` solves, for every target, the nonlinear least
squares problem min_q |r(q)|^2 over the free joints (the locked ones held
at their angles, every joint within its limits) by Levenberg-Marquardt:
the step solves (J^T J + lambda I) dq = -J^T r, lambda shrinks after a
step that lowers |r| and grows after one that does not (the step is then
not taken).  The residual r stacks the position error p(q) - p* and, for a
full-pose target, the orientation error as the chordal difference
length_scale (R(q) - R*) / sqrt(2) (9 entries, smooth everywhere and zero
only at R = R*; its norm is length_scale * 2 sin(angle / 2), the angle of
R*^T R(q)).  J = dr/dq comes from forward-mode differentiation of the
forward kinematics (:func:`ftws.pose`).  Every target starts from several
seeds (random configurations within the joint ranges, or given ones) and
keeps the best; all (target, seed) problems run at once under ``jax.vmap``
with a fixed iteration count (``jax.lax.fori_loop``), in float64.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel import measures
from ftws.kernel.grid import wrap_angle
from ftws.kinematics import forward
from ftws.kinematics.robots import DH, Planar
from ftws.maps.request import InvalidType, InvalidValue, finite_number, is_integer, positive_int, robot_entry

ITERATIONS = 100
SEEDS = 16
TARGET_CHUNK = 256  # targets per compiled call: a fixed shape, so that N does not recompile


@dataclasses.dataclass
class LockedReach:
    """What :func:`reach_with_locked` found, per target (N targets, n joints).

    ``q`` (N, n) the best configuration found (radians; the locked joints at
    their angles); ``error`` (N,) = ``position_error`` + ``length_scale`` *
    ``orientation_error`` (length unit); ``position_error`` (N,) |p(q) - p*|;
    ``orientation_error`` (N,) the angle (radians) of R*^T R(q), zeros for
    position targets; ``reached`` (N,) ``error <= tol``.  ``locked`` the
    locked joints {0-based index: angle}, ``task`` "full" (pose targets) or
    "position", ``length_scale`` the weight of the orientation error.
    """

    q: np.ndarray
    reached: np.ndarray
    error: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    locked: dict
    task: str
    length_scale: float
    tol: float

    @property
    def fraction_reached(self) -> float:
        return float(np.mean(self.reached)) if self.reached.size else float("nan")


def _rotation_angle(rot):
    """The angle of a rotation matrix, accurate near 0 and pi (atan2 of sin and cos)."""
    skew = jnp.stack([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    return jnp.arctan2(0.5 * jnp.linalg.norm(skew), 0.5 * (jnp.trace(rot) - 1.0))


def _residual(robot, q, target, *, full: bool, scale):
    pose = forward.pose_single(robot, q)
    r_pos = pose[:3, 3] - target[:3, 3]
    if not full:
        return r_pos
    r_rot = scale * (pose[:3, :3] - target[:3, :3]).reshape(-1) / math.sqrt(2.0)
    return jnp.concatenate([r_pos, r_rot])


def _solve_one(robot, q, target, free, lower, upper, *, full, scale, iterations):
    """Levenberg-Marquardt from one seed q (n,) towards one target (4, 4); returns the final q."""
    residual = functools.partial(_residual, robot, target=target, full=full, scale=scale)
    jac_of = jax.jacfwd(residual)
    n = q.shape[0]
    eye = jnp.eye(n, dtype=q.dtype)

    def step(_, state):
        q, cost, lam = state
        r = residual(q)
        jac = jac_of(q) * free  # locked columns out: their step is 0
        gram = jac.T @ jac
        # lambda I on the free joints, 1 on the locked ones (so the system stays regular).
        system = gram + eye * (lam * free + (1.0 - free))
        dq = jnp.linalg.solve(system, jac.T @ r)
        trial = jnp.clip(q - dq * free, lower, upper)
        trial_cost = jnp.sum(residual(trial) ** 2)
        better = trial_cost < cost
        return (
            jnp.where(better, trial, q),
            jnp.where(better, trial_cost, cost),
            jnp.where(better, jnp.maximum(lam / 3.0, 1e-12), jnp.minimum(lam * 4.0, 1e8)),
        )

    start = (q, jnp.sum(residual(q) ** 2), jnp.asarray(1e-2, q.dtype))
    q, _, _ = jax.lax.fori_loop(0, iterations, step, start)
    return q


@functools.partial(jax.jit, static_argnames=("full", "iterations"))
def _solve_batch(robot, seeds, targets, free, lower, upper, scale, *, full, iterations):
    """q (T, S, n) and the errors (T, S) for T targets (T, 4, 4) from S seeds each (T, S, n)."""

    def per_target(target, seeds_t):
        def per_seed(q):
            q = _solve_one(robot, q, target, free, lower, upper, full=full, scale=scale, iterations=iterations)
            pose = forward.pose_single(robot, q)
            pos_err = jnp.linalg.norm(pose[:3, 3] - target[:3, 3])
            rot_err = _rotation_angle(target[:3, :3].T @ pose[:3, :3]) if full else jnp.zeros((), q.dtype)
            return q, pos_err, rot_err

        return jax.vmap(per_seed)(seeds_t)

    return jax.vmap(per_target)(targets, seeds)


def _joint_ranges(robot) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper) for clipping (+-inf where a revolute joint turns freely) and (lo, hi) for seeding."""
    n = robot.n_joints
    prismatic = getattr(robot, "prismatic", None) or (False,) * n
    limits = robot.limits or (None,) * n
    lower, upper = np.full(n, -np.inf), np.full(n, np.inf)
    seed_lo, seed_hi = np.full(n, -np.pi), np.full(n, np.pi)
    for j in range(n):
        span = limits[j] if limits[j] is not None else (robot.prismatic_range if prismatic[j] else None)
        if span is not None:
            lower[j], upper[j] = span
            seed_lo[j], seed_hi[j] = span
    return lower, upper, seed_lo, seed_hi


def _targets(robot, poses) -> tuple[np.ndarray, bool]:
    """Targets as (N, 4, 4) homogeneous transforms and whether they are full poses."""
    try:
        arr = np.asarray(poses, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidType("poses", poses, "{name} must be an array of (4, 4) poses or of points, got {value}") from None
    dim = 2 if isinstance(robot, Planar) else 3
    if arr.ndim == 3 and arr.shape[1:] == (4, 4):
        rot = arr[:, :3, :3]
        if not np.allclose(rot @ np.swapaxes(rot, -1, -2), np.eye(3), atol=1e-9) or not np.allclose(
            np.linalg.det(rot), 1.0, atol=1e-9
        ):
            raise InvalidValue("poses", "(N, 4, 4) array", "{name}: every pose's rotation block must be a rotation")
        full = True
        out = arr.copy()
    elif arr.ndim == 2 and arr.shape[1] == dim:
        full = False
        out = np.broadcast_to(np.eye(4), (arr.shape[0], 4, 4)).copy()
        out[:, :dim, 3] = arr
    else:
        raise InvalidValue(
            "poses",
            f"array of shape {arr.shape}",
            f"{{name}} must be (N, 4, 4) poses or (N, {dim}) points, got {{value}}",
        )
    if not np.all(np.isfinite(out)):
        raise InvalidValue("poses", "array", "{name} must be finite")
    return out, full


def _locked(robot, locked, lower, upper) -> dict:
    if locked is None:
        return {}
    if not isinstance(locked, dict):
        raise InvalidType("locked", locked, "{name} must be a dict {joint index (0-based): angle}, got {value}")
    n = robot.n_joints
    out = {}
    for joint, angle in locked.items():
        if not is_integer(joint) or not 0 <= joint < n:
            raise InvalidValue("locked", locked, f"{{name}} keys must be joint indices 0..{n - 1}, got {{value}}")
        value = finite_number(f"locked[{joint}]", angle)
        if not lower[joint] <= value <= upper[joint]:
            raise InvalidValue(
                "locked",
                locked,
                f"{{name}}: joint {joint} locked at {value:g}, outside its range [{lower[joint]:g}, {upper[joint]:g}]",
            )
        out[int(joint)] = value
    if len(out) >= n:
        raise InvalidValue("locked", locked, "{name} locks every joint: nothing is left to move")
    return out


def reach_with_locked(
    robot,
    poses,
    locked: dict | None = None,
    *,
    seeds=SEEDS,
    iterations: int = ITERATIONS,
    tol: float = 1e-6,
    length_scale: float | None = None,
    rng=0,
) -> LockedReach:
    """Whether ``robot`` reaches each target with the joints in ``locked`` stuck at their angles.

    ``robot``: an :class:`ftws.Planar` / :class:`ftws.DH`, a catalog entry
    or name, or a robot file.  ``poses``: (N, 4, 4) homogeneous end-effector
    poses (rotation and position in the base frame, as :func:`ftws.pose`
    gives them) for a full-pose task, or (N, 3) points (N, 2 for a planar
    arm) for a position task.  ``locked``: {joint: angle}, 0-based joint
    indices as in :func:`ftws.failure_sets`, angles in radians (length for
    a prismatic joint), within the joint's limits; default none.

    ``seeds``: the number S of random starting configurations per target
    (uniform within the joint limits, full turns where there are none;
    ``rng`` seeds numpy's generator), or an (S, n) array of them; the locked
    joints are set to their angles in every seed.  ``iterations``
    Levenberg-Marquardt steps per seed (fixed; module docstring).  Joint
    limits are kept by clipping every step.  ``tol`` (length unit): a target
    is reached when position error + ``length_scale`` * orientation error
    (radians) <= tol.  ``length_scale`` (length per radian) weighs
    orientation against position; default the robot's (1 when it has none).

    Returns a :class:`LockedReach` with ``q`` (N, n), ``reached`` (N,) and
    ``error`` (N,).  A target left unreached may still be reachable (a local
    method from finitely many seeds); a reached one is verified: its error
    is that of the returned ``q`` by forward kinematics.

    Example::

        arm = ftws.catalog["pk1996-8dof"].robot
        target = ftws.pose(arm, np.full(8, 0.3))[None]
        ftws.reach_with_locked(arm, target, locked={2: 1.0}).reached  # [True]
    """
    entry = robot_entry(robot)
    arm = robot if entry is None else entry.robot
    if not isinstance(arm, (Planar, DH)):
        raise InvalidType("robot", arm, "{name} must be an ftws.Planar or ftws.DH, got {value}")
    iterations = positive_int("iterations", iterations)
    tol = finite_number("tol", tol, above=0)
    if length_scale is None:
        length_scale = arm.length_scale if arm.length_scale is not None else 1.0
    length_scale = finite_number("length_scale", length_scale, above=0)
    targets, full = _targets(arm, poses)
    lower, upper, seed_lo, seed_hi = _joint_ranges(arm)
    locks = _locked(arm, locked, lower, upper)
    n = arm.n_joints
    if is_integer(seeds):
        count = positive_int("seeds", seeds)
        start = np.random.default_rng(rng).uniform(seed_lo, seed_hi, (count, n))
    else:
        try:
            start = np.array(seeds, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidType("seeds", seeds, "{name} must be an integer or an (S, n) array, got {value}") from None
        if start.ndim != 2 or start.shape[1] != n or start.shape[0] < 1 or not np.all(np.isfinite(start)):
            raise InvalidValue("seeds", seeds, f"{{name}} must be an (S, {n}) array of finite values, got {{value}}")
        start = np.clip(start, lower, upper)
    free = np.ones(n)
    for joint, angle in locks.items():
        start[:, joint] = angle
        free[joint] = 0.0
    count = targets.shape[0]
    qs, pos_errs, rot_errs = [], [], []
    with measures.precision(np.float64):
        for begin in range(0, count, TARGET_CHUNK):
            chunk = targets[begin : begin + TARGET_CHUNK]
            pad = TARGET_CHUNK - chunk.shape[0] if count > TARGET_CHUNK else 0
            if pad:
                chunk = np.concatenate([chunk, np.repeat(chunk[-1:], pad, axis=0)])
            q, pos_err, rot_err = _solve_batch(
                arm,
                jnp.asarray(np.broadcast_to(start, (chunk.shape[0],) + start.shape)),
                jnp.asarray(chunk),
                jnp.asarray(free),
                jnp.asarray(lower),
                jnp.asarray(upper),
                jnp.asarray(length_scale),
                full=full,
                iterations=iterations,
            )
            keep = chunk.shape[0] - pad
            qs.append(np.asarray(q)[:keep])
            pos_errs.append(np.asarray(pos_err)[:keep])
            rot_errs.append(np.asarray(rot_err)[:keep])
    q = np.concatenate(qs) if qs else np.zeros((0, start.shape[0], n))
    pos_err = np.concatenate(pos_errs) if pos_errs else np.zeros((0, start.shape[0]))
    rot_err = np.concatenate(rot_errs) if rot_errs else np.zeros((0, start.shape[0]))
    error = pos_err + length_scale * rot_err
    best = np.argmin(np.where(np.isfinite(error), error, np.inf), axis=1)
    rows = np.arange(count)
    q_best = q[rows, best]
    turning = np.isinf(lower) & np.isinf(upper)  # revolute joints without limits: angles mod 2 pi
    q_best[:, turning] = wrap_angle(q_best[:, turning])
    for joint, angle in locks.items():
        q_best[:, joint] = angle  # exactly (the solver never moves them; clipping could only round)
    return LockedReach(
        q=q_best,
        reached=error[rows, best] <= tol,
        error=error[rows, best],
        position_error=pos_err[rows, best],
        orientation_error=rot_err[rows, best],
        locked=locks,
        task="full" if full else "position",
        length_scale=float(length_scale),
        tol=tol,
    )
