"""``task_fault_tolerance``: the request of a task map, its scan by either method, and the result.

The terms are defined in :mod:`ftws.maps.task`.
"""

from __future__ import annotations

import time
import warnings

import jax.numpy as jnp
import numpy as np

from ftws.io.provenance import provenance
from ftws.kernel import engine, measures
from ftws.kinematics.robots import Planar, has_prismatic
from ftws.maps.options import check_options, task_bytes
from ftws.maps.request import InvalidType, InvalidValue, finite_number, integer_at_least, is_integer, map_request
from ftws.maps.task.closed_form import cell_grid, cells_3r, closed_form_kernel
from ftws.maps.task.continuation import continuation_kernel, continuation_postures
from ftws.maps.task.search import joint_intervals, refined_trajectory, search_trajectory
from ftws.results.kinds import obtained
from ftws.results.task import TaskFaultTolerance
from ftws.validation import check_result_size

DEFAULT_ALPHA = 128  # path points a callable path is sampled at
DEFAULT_BETA = 360  # beta cells
DEFAULT_MAX_STEP = 3  # beta cells per path step
METHODS = ("closed_form", "continuation")
POINTS_PER_CALL = 1 << 20  # (grid posture, path point) pairs per chunk


def _path_points(path, resolution, m):
    """(path (A, m) float64, B) from the path argument and the resolution."""
    if is_integer(resolution):
        points, cells = None, integer_at_least("resolution", resolution, 2)
    elif resolution is None:
        points, cells = None, DEFAULT_BETA
    else:
        try:
            points, cells = resolution
        except (TypeError, ValueError):
            raise InvalidValue(
                "resolution", resolution, "{name} must be B or (A, B) (path points, beta cells), got {value}"
            ) from None
        if points is not None:
            points = integer_at_least("resolution", points, 2)
        cells = integer_at_least("resolution", cells, 2)
    if callable(path):
        points = DEFAULT_ALPHA if points is None else points
        try:
            values = np.asarray([np.asarray(path(float(a)), dtype=np.float64) for a in np.linspace(0, 1, points)])
        except (TypeError, ValueError) as exc:
            raise InvalidValue("path", path, f"{{name}} {{value}} could not be evaluated: {exc}") from None
    else:
        try:
            values = np.asarray(path, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidType("path", path, "{name} must be an (A, m) array of task points or a callable") from None
        if points is not None and values.ndim == 2 and values.shape[0] != points:
            raise InvalidValue(
                "resolution",
                resolution,
                f"{{name}} {{value}} asks for {points} path points, but the path has {values.shape[0]} "
                "(the path's points are the alpha grid)",
            )
    if values.ndim != 2 or values.shape[1] != m or values.shape[0] < 2:
        raise InvalidValue(
            "path", values.shape, f"{{name}} must hold at least 2 task points of dimension {m}: (A, {m}), got {{value}}"
        )
    if not np.isfinite(values).all():
        raise InvalidValue("path", "non-finite points", "{name} must be finite, got {value}")
    return values, cells


def _method_for(robot, method):
    closed = isinstance(robot, Planar) and robot.n_joints == 3 and robot.task == "position"
    if method is None:
        method = "closed_form" if closed and np.all(np.asarray(robot.lengths) > 0) else "continuation"
    if method not in METHODS:
        raise InvalidValue("method", method, f"{{name}} must be one of {METHODS}, got {{value}}")
    if method == "closed_form":
        if not closed:
            raise InvalidValue("method", method, "{name} {value} is for a planar 3R arm with the position task")
        if not np.all(np.asarray(robot.lengths) > 0):
            raise InvalidValue("method", method, "{name} {value} needs link lengths > 0")
    elif robot.task != "position" or has_prismatic(robot):
        # The Newton step matches the tip position with the positional Jacobian; beta and the jump test
        # are angles.
        raise InvalidValue(
            "robot", robot, "{name} {value}: continuation takes an all-revolute arm with the position task"
        )
    return method


def task_fault_tolerance(
    robot,
    waypoints,
    failures: int = 1,
    *,
    resolution=None,
    max_step: int = DEFAULT_MAX_STEP,
    method: str | None = None,
    sigma_threshold: float | None = None,
    beta_joint: int = 1,
    chunk_size: int | None = None,
    progress: bool = True,
    name: str | None = None,
    cache=None,
    overwrite: bool = False,
) -> TaskFaultTolerance:
    """The acceptable-posture map of ``robot`` along the path through ``waypoints``, a fault-tolerant trajectory.

    A posture on the path is *acceptable* when, whichever joint locks there, the other joints can still
    follow the rest of the path without a singularity; a *fault-tolerant joint trajectory* runs through
    acceptable postures only (module :mod:`ftws.maps.task` and the docs page "Task-specific fault
    tolerance" define the terms).  ``robot``: an arm with one degree of redundancy (n = m + 1): a
    planar 3R (closed form), or any other arm by numerical continuation; anything
    :func:`ftws.max_k_curve` takes.  ``waypoints``: an (A, m) array of task points in order, or a callable
    alpha -> p sampled at A points of [0, 1].  ``failures``: 1 (k = 2 is not done).  ``resolution``: B
    (beta cells, default 360) or (A, B) (A: points of a callable path, default 128; for an array path
    None or its length).  ``max_step``: beta cells a trajectory may move per path step (default 3).
    ``method``: "closed_form" (planar 3R) or "continuation" (default: the closed form where it applies).
    ``sigma_threshold``: for continuation, the smallest sigma_min of a reduced Jacobian that counts as
    regular (default 1e-3 times the reach); ``beta_joint``: the joint (1-based, default 1) whose angle
    parametrises the self-motion (pick one whose angle runs over a wide range at the path's points: for
    an arm whose joint 1 turns it about the base, theta_1 is nearly fixed by the tip's azimuth and the
    sheets are narrow).  ``chunk_size`` (default None: the map's own), ``progress``, ``name``, ``cache``,
    ``overwrite``: the options every map takes (:mod:`ftws.maps.options`); the map runs in float64.

    Example::

        waypoints = np.column_stack([np.linspace(0.8, 1.8, 64), np.full(64, 0.5)])
        result = ftws.task_fault_tolerance(ftws.Planar([1, 1, 1]), waypoints, resolution=180)
        result.trajectory.shape, result.intervals.shape  # (64, 3), (64, 3, 2)
    """
    request = map_request(robot, failures, dtype=np.float64, name=name)
    robot, failures = request.robot, request.failures
    n, m = robot.n_joints, robot.task_dim
    if failures != 1:
        raise InvalidValue(
            "failures", failures, "{name} must be 1 (k = 2 needs two degrees of redundancy), got {value}"
        )
    if n != m + 1:
        raise InvalidValue(
            "robot",
            request.name or robot,
            f"{{name}} {{value}} has {n} joints for a {m}-dimensional task; task fault tolerance needs one "
            "degree of redundancy (n = m + 1)",
        )
    limited = [j + 1 for j, lim in enumerate(robot.limits or ()) if lim is not None and lim[1] - lim[0] < 2 * np.pi]
    if limited:
        # The acceptable-posture test lets every joint turn fully (a locked arm's annulus, a continuation
        # around the whole beta circle): with limits it would accept postures the arm cannot take.
        raise InvalidValue(
            "robot",
            request.name or robot,
            f"{{name}} {{value}} has joint limits (joints {', '.join(map(str, limited))}); task fault tolerance "
            "maps arms whose joints turn fully: give those joints no limit to map the arm without them",
        )
    method = _method_for(robot, method)
    points, cells = _path_points(waypoints, resolution, m)
    check_result_size("resolution", resolution, task_bytes(n, points.shape[0], cells))
    chunk_size = check_options(chunk_size=chunk_size, progress=progress, cache=cache, overwrite=overwrite)
    max_step = integer_at_least("max_step", max_step, 1)
    threshold, joint = None, None
    if method == "continuation":
        joint = integer_at_least("beta_joint", beta_joint, 1) - 1
        if joint >= n:
            raise InvalidValue("beta_joint", beta_joint, f"{{name}} must be a joint 1..{n}, got {{value}}")
        threshold = (
            1e-3 * robot.reach()
            if sigma_threshold is None
            else finite_number("sigma_threshold", sigma_threshold, above=0)
        )
    key = request.key(
        "task_fault_tolerance",
        path=points.tolist(),
        beta_cells=cells,
        max_step=max_step,
        method=method,
        sigma_threshold=threshold,
        beta_joint=joint,
    )

    def compute() -> TaskFaultTolerance:
        return _compute(robot, points, cells, max_step, method, threshold, joint, chunk_size, progress, request.name)

    result = obtained(TaskFaultTolerance, key, compute, cache=cache, overwrite=overwrite)
    warn_if_out_of_reach(result)
    return result


def warn_if_out_of_reach(result: TaskFaultTolerance) -> None:
    """A UserWarning naming the waypoints no posture reaches: there the path leaves the workspace."""
    out = np.flatnonzero(~result.reachable.any(axis=(0, 2)))
    if out.size:
        first = np.array2string(result.path[out[0]], precision=4)
        warnings.warn(
            f"{out.size} of {result.path.shape[0]} waypoints are out of the arm's reach (no posture puts the tip "
            f"there; the first is waypoint {out[0] + 1}, {first}): no trajectory follows this path",
            UserWarning,
            stacklevel=3,
        )


def _compute(
    robot, path, cells, max_step, method, threshold, beta_joint, chunk_size, progress, name
) -> TaskFaultTolerance:
    start = time.perf_counter()
    n, n_path = robot.n_joints, path.shape[0]
    beta = -np.pi + np.arange(cells) * (2 * np.pi / cells)
    dtype = np.float64
    chunk = chunk_size or max(1, POINTS_PER_CALL // n_path)
    replicated: tuple
    with measures.precision(dtype):
        if method == "closed_form":
            lengths = jnp.asarray(robot.lengths, dtype)
            shape = (2, n_path, cells)
            sheet, index, b = (g.ravel() for g in np.meshgrid(*(np.arange(s) for s in shape), indexing="ij"))
            theta, _, _, ok = cells_3r(lengths, jnp.asarray(path, dtype), sheet.astype(dtype), index, beta[b])
            theta = np.where(np.asarray(ok)[:, None], np.asarray(theta, np.float64), np.nan).reshape(shape + (n,))
            kernel, replicated, lapack = closed_form_kernel, (lengths, jnp.asarray(path, dtype)), False
        else:
            tolerance = 1e-9 * robot.reach()
            theta = continuation_postures(robot, path, beta, beta_joint, tolerance, threshold, dtype)
            shape = theta.shape[:3]
            replicated = (
                robot,
                jnp.asarray(path, dtype),
                jnp.asarray(theta.reshape(-1, n), dtype),
                tolerance,
                threshold,
            )
            kernel, lapack = continuation_kernel, True
            chunk = chunk_size or 256
        carry = engine.scan(
            kernel,
            {name_: engine.Max(shape + (n,), np.dtype(dtype)) for name_ in ("margin", "local")},
            cell_grid(shape),
            chunk,
            replicated,
            statics=dict(shape=shape),
            cost=n_path,
            progress=progress,
            desc="task fault tolerance",
            name=f"task_{method}_step",
            lapack=lapack,
        )
    margin = np.where(np.isfinite(carry["margin"].value), carry["margin"].value, np.nan)
    local = np.where(np.isfinite(carry["local"].value), carry["local"].value, np.nan)
    margin[~np.isfinite(theta).all(-1)] = np.nan
    local[~np.isfinite(theta).all(-1)] = np.nan
    alpha = np.linspace(0.0, 1.0, n_path)
    result = TaskFaultTolerance(
        robot=robot,
        failures=1,
        path=path,
        alpha=alpha,
        beta=beta,
        theta=theta,
        margin=margin,
        local_margin=local,
        method=method,
        max_step=max_step,
        sigma_threshold=threshold,
        beta_joint=beta_joint,
        name=name,
    )
    sheet, cells_b, floor, dead, blocked = search_trajectory(margin, max_step)
    result.blocked_alpha = None if blocked is None else float(alpha[blocked])
    if sheet is None:
        result.failure_alpha = float(alpha[dead])
    else:
        result.sheet, result.bottleneck = int(sheet), float(floor)
        result.trajectory_beta, result.trajectory = refined_trajectory(result, cells_b)
        result.intervals = joint_intervals(result, cells_b)
    meta = provenance(dtype, time.perf_counter() - start)
    meta.update(chunk_size=chunk, **engine.describe())
    result.metadata = meta
    return result
