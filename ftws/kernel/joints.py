"""Joints that do not matter: their motion changes neither the task point nor any Jacobian.

A grid over such a joint repeats every value of |p| and K once per grid
value of it, so the maps hold it fixed instead.  For a position task that is
a joint whose axis passes through the task point in every configuration
(its Jacobian column is zero), provided no joint after it is turned by it in
a way that matters: the last joint of an arm whose flange lies on the last
axis, or all three joints of a spherical wrist at the tip.  For the full
task it is the last joint when the task point lies on its axis: it only
spins the end effector about that axis, which leaves every Jacobian column
(z_i x (p - o_i) and z_i) as it was.

Found numerically, through the public kinematics only (``ftws.position``,
``ftws.jacobian``), so that it holds for every robot model: joint j is idle
when replacing q_j by another value within its range changes neither p nor
J, to a tolerance relative to the arm's reach, at random configurations
within the ranges, in float64.  Both are analytic in q, so agreement at
random points means agreement everywhere (up to that tolerance).
"""

from __future__ import annotations

import json
import math

import jax
import numpy as np

from ftws.kernel import measures
from ftws.kinematics import forward
from ftws.kinematics.robots import kinematic_description

# Random configurations per test; the seed is fixed so that a robot's grid never changes between runs.
SAMPLES = 16
SEED = 0x5EED
# Relative to the reach (and to the largest Jacobian entry): far above float64 rounding of the
# kinematics (~1e-15), far below any motion a grid could resolve.
RTOL = 1e-9

ZERO_COLUMN = "its axis passes through the task point in every configuration (a zero Jacobian column)"
ON_AXIS = "the task point lies on its axis: neither p nor the Jacobian depends on its angle"


def joint_ranges(robot, ranges=None) -> list[tuple[float, float]]:
    """(lo, hi) per joint: ``ranges`` (default the robot's limits), a full turn [-pi, pi] where None.

    A prismatic joint without a range runs over ``robot.prismatic_range``.
    """
    n = robot.n_joints
    if ranges is None:
        ranges = getattr(robot, "limits", None) or [None] * n
    prismatic = getattr(robot, "prismatic", None) or (False,) * n
    out = []
    for j, rng in enumerate(ranges):
        if rng is None and prismatic[j]:
            rng = robot.prismatic_range
        out.append((-math.pi, math.pi) if rng is None else (float(rng[0]), float(rng[1])))
    return out


def held_value(lo: float, hi: float) -> float:
    """Where a joint off the grid is held: 0, or the end of its range nearest 0."""
    return min(max(0.0, lo), hi)


_FOUND: dict[str, dict[int, str]] = {}


def idle_joints(robot, ranges=None) -> dict[int, str]:
    """The joints (0-based) whose motion changes neither p nor J, each with the reason (module doc).

    ``ranges``: one None or (lo, hi) per joint, default the robot's limits;
    the test configurations lie within them.  The first joint is never
    idle by this test when it moves p (a free first joint is a separate case:
    it moves p, but not |p| or K).  Cached per robot description and ranges.
    """
    bounds = joint_ranges(robot, ranges)
    key = json.dumps([kinematic_description(robot), bounds], sort_keys=True, default=str)
    if key not in _FOUND:
        _FOUND[key] = _find_idle(robot, bounds)
    return dict(_FOUND[key])


@jax.jit
def _kinematics(robot, q, moved):
    # Compiled once per robot structure (robots are pytrees), not once per robot.
    return (
        forward.position(robot, q),
        forward.jacobian(robot, q),
        forward.position(robot, moved),
        forward.jacobian(robot, moved),
    )


def _find_idle(robot, bounds) -> dict[int, str]:
    n = robot.n_joints
    rng = np.random.default_rng(SEED)
    lo, hi = np.asarray(bounds, dtype=np.float64).T
    q = lo + (hi - lo) * rng.random((SAMPLES, n))
    other = lo + (hi - lo) * rng.random((SAMPLES, n))
    # Configuration s with joint j moved to another value within its range: (n, SAMPLES, n).
    moved = np.broadcast_to(q, (n, SAMPLES, n)).copy()
    moved[np.arange(n), :, np.arange(n)] = other.T
    with measures.precision(np.float64):
        arrays = _kinematics(measures.structure_only(robot), q, moved)
        p, jac, p_moved, jac_moved = (np.asarray(x, dtype=np.float64) for x in arrays)
    scale = max(float(robot.reach()), float(np.abs(jac).max(initial=0.0)), np.finfo(np.float64).tiny)
    tol = RTOL * scale
    still_p = np.abs(p_moved - p[None]).max(axis=(1, 2)) <= tol
    still_jac = np.abs(jac_moved - jac[None]).max(axis=(1, 2, 3)) <= tol
    zero_column = np.abs(jac).max(axis=(0, 1)) <= tol
    found = {}
    for j in np.flatnonzero(still_p & still_jac):
        found[int(j)] = ZERO_COLUMN if zero_column[j] else ON_AXIS
    return found


def singular_failure_sets(robot, failures: int, ranges=None) -> tuple[tuple[int, ...], ...]:
    """The failure sets (0-based joints) whose reduced Jacobian is rank-deficient at every test configuration.

    With k = ``failures`` joints locked, the reduced Jacobian (m, n - k) is
    rank-deficient everywhere when its m-th singular value is zero (to
    ``RTOL`` of the largest Jacobian entry, in float64) at random
    configurations within the ranges: the arm is then structurally not
    k-fault tolerant for its task, whatever grid a map uses.
    """
    bounds = joint_ranges(robot, ranges)
    n, m = robot.n_joints, robot.task_dim
    rng = np.random.default_rng(SEED)
    lo, hi = np.asarray(bounds, dtype=np.float64).T
    q = lo + (hi - lo) * rng.random((4 * SAMPLES, n))
    with measures.precision(np.float64):
        jac = np.asarray(_jacobian(measures.structure_only(robot), q), dtype=np.float64)
    tol = RTOL * max(float(np.abs(jac).max(initial=0.0)), float(robot.reach()), np.finfo(np.float64).tiny)
    out = []
    for failed in measures.failure_sets(n, failures):
        kept = [j for j in range(n) if j not in failed]
        if len(kept) < m:
            out.append(tuple(failed))
            continue
        sigma = np.linalg.svd(jac[..., kept], compute_uv=False)[..., m - 1]
        if np.all(sigma <= tol):
            out.append(tuple(failed))
    return tuple(out)


_jacobian = jax.jit(forward.jacobian)
