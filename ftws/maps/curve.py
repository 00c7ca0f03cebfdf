"""max-K versus distance: M_k(d) = max { K_k(q) : |p(q)| = d }.

The grid streams through a compiled step in fixed-size chunks; each step
bins its points by distance and folds the per-bin best (K, q) into a
running carry, so memory does not grow with the grid.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from contextlib import nullcontext

import numpy as np

from ftws.io.provenance import provenance
from ftws.kernel import engine, measures, stages
from ftws.kernel.grid import JointGrid
from ftws.kernel.measures import failure_label
from ftws.kinematics.robots import Planar, robot_label
from ftws.maps.curve_grid import evaluate_at, scan_grid
from ftws.maps.options import CHUNK_SIZE, check_options, curve_bytes
from ftws.maps.refine import refine_curve
from ftws.maps.refine.sqp import optimizer_ahead
from ftws.maps.request import (
    InvalidValue,
    MapRequest,
    dropped_joints,
    grid_for,
    gridded_joints,
    map_request,
    positive_int,
    resolution_per_joint,
)
from ftws.results.curve import MaxKCurve, never_tolerant
from ftws.results.kinds import obtained
from ftws.validation import check_result_size

DEFAULT_CHUNK = CHUNK_SIZE  # the name the CLI and benchmarks import


def max_k_curve(
    robot,
    failures: int | None = None,
    *,
    resolution=None,
    bins: int = 400,
    ranges=None,
    drop_idle: bool = True,
    refine: bool = False,
    dtype=None,
    chunk_size: int | None = DEFAULT_CHUNK,
    progress: bool = True,
    k_opt: float | None = None,
    name: str | None = None,
    cache=None,
    overwrite: bool = False,
    center=None,
) -> MaxKCurve:
    """The max-K-versus-distance curve M_k(d) = max { K_k(q) : |p(q)| = d } of ``robot`` on a regular joint grid.

    K_k(q) is the worst case, over the C(n, k) sets of k locked joints, of
    the smallest singular value of the Jacobian without those columns; d is
    the distance |p| of the end effector from the base (in the robot's
    length unit).

    ``robot``: a catalog entry (``ftws.catalog[name]``), a catalog name,
    ``"planar:a1,a2,..."``, a JSON/TOML robot file (one may point to a URDF),
    a ``.urdf`` file (the chain from its root to the default tip of
    :func:`ftws.load_urdf`), or an :class:`ftws.Planar` / :class:`ftws.DH` /
    :class:`ftws.Chain` (what :func:`ftws.load_urdf` returns).  ``failures``
    (k, 1 <= k <= n - m) defaults to the entry's design k, else 1; ``name``
    to the entry's (a URDF's ``<robot name>``, else its file's stem), else
    the robot's ``name``; ``k_opt`` (the
    design's optimal K, drawn and used for regions) to the entry's when k is
    the design's, else None.

    ``resolution``: grid points per gridded joint, an int or one per
    gridded joint (default :func:`default_resolution`: 256 for up to three
    gridded joints and fewer beyond, so that the grid stays near 2**24
    points); the first joint is not gridded when K and |p| do not depend on
    it.  ``ranges``: the grid's joint ranges, one ``None`` or ``(lo, hi)``
    per joint (radians, or length for a prismatic joint; see
    :func:`ftws.joint_grid`); default the robot's ``limits``, else full turns.
    ``drop_idle`` (default True): hold fixed, off the grid, every joint whose
    motion changes neither the task point nor the Jacobian (the last joint of
    a position task whose flange lies on its axis, a spherical wrist at the
    tip; :func:`ftws.joint_grid`): the curve is the same, on a grid with
    fewer axes.  ``metadata["dropped_joints"]`` lists the joints held fixed
    (1-based) and why.  A ``UserWarning`` says when K_k is zero on every
    configuration evaluated, and which failure sets make it so.

    The grid alone gives a lower bound of M_k(d) per bin; ``refine=True``
    raises it to the envelope by local optimization from the best grid
    configurations.  The result holds per bin (B = ``bins``): ``max_k``
    (B,), ``argmax_q`` (B, n) radians, ``argmax_distance`` (B,), ``sigmas``
    (B, C(n, k)).

    ``bins`` (default 400) distance bins of equal width on [0, reach].
    ``dtype``, ``chunk_size``, ``progress``, ``name``, ``k_opt``, ``cache``,
    ``overwrite``: the options every map takes (:mod:`ftws.maps.options`).

    ``center``: a point (2 coordinates for a planar arm, 3 for a DH arm,
    in the length unit) to measure the distance d = |p - center| from
    instead of the base; the bins then cover [0, reach + |center|].  When
    the centre is off the first joint's axis, d depends on theta_1, so every
    joint is gridded (``resolution``: an int or one per joint).  With
    ``refine=True`` the refinement constrains |p - center| to each bin in the
    same way, so the refined curve about a point is that of the arm with its
    base moved to -center.

    ``cache``: an HDF5 path.  When it holds the result of this same request
    it is loaded instead of computed (``overwrite=True`` recomputes); else
    the result is computed and written there.  The result's
    ``metadata["cache"]`` says which: ``"hit"``, ``"miss"`` or
    ``"overwrite"``.  A file holding another request is a ValueError naming
    what differs.  Bad arguments raise a ValueError or TypeError naming the
    parameter and the value.

    Example::

        curve = ftws.max_k_curve("bg2014-3r-1", resolution=128, bins=200, refine=True, cache="r3.h5")
        curve.max_k.shape, curve.metadata["cache"]  # (200,), "miss" (then "hit")
    """
    request = map_request(robot, failures, dtype=dtype, name=name, k_opt=k_opt)
    robot, failures, dtype = request.robot, request.failures, request.dtype
    bins = positive_int("bins", bins)
    check_result_size("bins", bins, curve_bytes(robot.n_joints, failures, bins))
    chunk_size = check_options(
        chunk_size=chunk_size, progress=progress, cache=cache, overwrite=overwrite, default_chunk=DEFAULT_CHUNK
    )
    drop_idle = bool(drop_idle)
    center = center_point(robot, center)
    every_joint = center is not None and not on_first_axis(robot, center)
    if resolution is None:
        resolution = default_resolution(
            robot, ranges=ranges, drop_idle=drop_idle, joints=robot.n_joints if every_joint else None
        )
    if every_joint:
        grid = grid_of_every_joint(robot, resolution, ranges, chunk_size)
        dropped = []
    else:
        grid = grid_for(robot, resolution, ranges, chunk_size=chunk_size, drop_idle=drop_idle)
        dropped = dropped_joints(robot, ranges, drop_idle=drop_idle)
    key = curve_request(robot, failures, grid, bins, dtype, bool(refine))
    if center is not None:
        key["center"] = center.tolist()  # absent without a centre: earlier files keep their keys

    def compute() -> MaxKCurve:
        ahead: dict = {}
        # The optimizer's program needs only the arm's structure, the grid's joint space and k: it compiles in
        # a second thread beside the grid pass, and the refinement runs it (bit for bit the same program).
        beside = optimizer_ahead(robot, failures, grid, center=center, into=ahead) if refine else nullcontext()
        with beside:
            curve = _grid_curve(
                robot, failures, grid, bins, dtype, chunk_size, progress, request.k_opt, request.name, center
            )
            curve.metadata["dropped_joints"] = dropped
            if refine:
                curve = refine_curve(curve, progress=progress)
        curve.metadata.update(ahead)
        return within_bounds(curve)

    curve = obtained(MaxKCurve, key, compute, cache=cache, overwrite=overwrite)
    warn_if_never_tolerant(curve)
    return curve


def within_bounds(curve: MaxKCurve) -> MaxKCurve:
    """The curve with ``argmax_q`` inside the grid's ranges and ``argmax_distance`` inside its bin, in float64.

    In float32 a grid's end points are the limits rounded to float32, up to 1e-7 rad outside them, and a
    refined distance can end a rounding past its bin's edge; both are moved onto the bound, a change at
    the level of the dtype's rounding, so that the promises "within the limits" and "in its bin" hold
    exactly.
    """
    q = np.array(curve.argmax_q, dtype=np.float64)
    for i, j in enumerate(curve.grid.joints):
        if not curve.grid.periodic[i]:
            q[:, j] = np.clip(q[:, j], curve.grid.lower[i], curve.grid.upper[i])
    edges = np.asarray(curve.bin_edges, dtype=np.float64)
    distance = np.clip(np.asarray(curve.argmax_distance, dtype=np.float64), edges[:-1], edges[1:])
    return dataclasses.replace(curve, argmax_q=q, argmax_distance=distance)


def warn_if_never_tolerant(curve: MaxKCurve) -> None:
    """Warn (one line) when K_k is zero on every configuration evaluated, naming the failure sets that cause it."""
    culprits = never_tolerant(curve)
    if culprits is None:
        return
    sets = ", ".join(failure_label(fs) for fs in culprits)
    warnings.warn(
        f"K_{curve.failures} is zero on every configuration evaluated: {robot_label(curve.robot)} is not "
        f"{curve.failures}-fault tolerant for the {getattr(curve.robot, 'task', 'position')} task (with {sets} "
        "locked, every reduced Jacobian is rank-deficient)",
        UserWarning,
        stacklevel=3,
    )


def default_resolution(
    robot,
    target_points: int = 1 << 24,
    cap: int = 256,
    *,
    ranges=None,
    drop_idle: bool = True,
    joints: int | None = None,
) -> int:
    """Points per gridded joint for a grid of about ``target_points`` (at most ``cap``) over ``joints`` joints
    (default: the robot's gridded joints)."""
    gridded = len(gridded_joints(robot, ranges, drop_idle=drop_idle)) if joints is None else joints
    return max(2, min(cap, int(round(target_points ** (1 / max(gridded, 1))))))


def center_point(robot, center) -> np.ndarray | None:
    """``center`` as a float64 point with the arm's workspace dimension (2 planar, 3 DH), or None."""
    if center is None:
        return None
    dim = 2 if isinstance(robot, Planar) else 3
    try:
        point = np.asarray(center, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidValue("center", center, f"{{name}} must be a point of {dim} numbers, got {{value}}") from None
    if point.shape != (dim,) or not np.all(np.isfinite(point)):
        raise InvalidValue("center", center, f"{{name}} must be a point of {dim} finite numbers, got {{value}}")
    return point


def on_first_axis(robot, center: np.ndarray) -> bool:
    """Whether ``center`` lies on a free first joint's axis (the base z axis): then |p - c| ignores theta_1."""
    if not robot.free_first_joint:
        return False
    return bool(np.all(center[:2] == 0.0))


def grid_of_every_joint(robot, resolution, ranges, chunk_size: int) -> JointGrid:
    """The grid over all n joints, joint 1 included even when it is free (its range: ``ranges``, limits, a turn)."""
    n = robot.n_joints
    if not robot.free_first_joint:
        return grid_for(robot, resolution, ranges, chunk_size=chunk_size, drop_idle=False)  # joint 1 is gridded
    entries = resolution_per_joint(resolution, range(n), 1, "joint", ": the centre is off joint 1's axis")
    first, rest = entries[0], entries[1:]
    others = grid_for(robot, rest, ranges, chunk_size=chunk_size, drop_idle=False)
    span = (ranges[0] if ranges is not None else None) or ((robot.limits or [None])[0])
    lo, hi, periodic = (-np.pi, np.pi, True) if span is None else (float(span[0]), float(span[1]), False)
    fixed = list(others.fixed)
    fixed[0] = 0.0
    return JointGrid(
        n,
        (0,) + others.joints,
        (int(first),) + others.resolution,
        (lo,) + others.lower,
        (hi,) + others.upper,
        (periodic,) + others.periodic,
        tuple(fixed),
    )


def curve_request(robot, failures, grid, bins, dtype, refine) -> dict:
    """Everything that determines a curve's values: the cache key of its file."""
    request = MapRequest(robot=robot, failures=failures, dtype=np.dtype(dtype))
    return request.key("max_k_curve", grid=grid.describe(), bins=bins, refine=refine)


def _grid_curve(robot, failures, grid, bins, dtype, chunk_size, progress, k_opt, name, center=None) -> MaxKCurve:
    chunk_size = int(min(chunk_size, grid.size))
    # |p - c| <= |p| + |c|: the farthest a tip can be from the centre.
    reach = robot.reach() + (0.0 if center is None else float(np.linalg.norm(center)))
    start = time.perf_counter()
    unit, scale = measures.unit_robot(robot, "k", dtype)  # too small or large for dtype: run at unit reach
    times: dict = {}
    with stages.timed("grid", times), measures.precision(dtype):
        best_k, best_q = scan_grid(
            unit,
            grid,
            failures,
            bins,
            reach / scale,
            dtype=dtype,
            chunk_size=chunk_size,
            progress=progress,
            center=None if center is None else center / scale,
        )
    empty = ~np.isfinite(best_k)
    argmax_q = np.where(empty[:, None], np.nan, best_q.astype(np.float64))
    sigmas, k, dist = evaluate_at(robot, argmax_q.astype(dtype), failures, dtype, center)
    meta = provenance(dtype, time.perf_counter() - start)
    meta.update(times)
    meta.update(chunk_size=engine.chunk_size_used(chunk_size, measures.cpu_chunk_limit(robot.task_dim)), refined=False)
    return MaxKCurve(
        robot=robot,
        failures=failures,
        bin_edges=np.linspace(0.0, reach, bins + 1),
        max_k=k,
        argmax_q=argmax_q,
        argmax_distance=dist,
        sigmas=sigmas,
        grid=grid,
        dtype=str(np.dtype(dtype)),
        metadata=meta,
        k_opt=k_opt,
        name=name,
        center=center,
    )
