"""max-K versus distance: M_k(d) = max { K_k(q) : |p(q)| = d }.

The grid streams through a compiled step in fixed-size chunks; each step
bins its points by distance and folds the per-bin best (K, q) into a
running carry, so memory does not grow with the grid.
"""

from __future__ import annotations

import collections
import dataclasses
import time
import warnings

import h5py
import numpy as np

from ftws.io import hdf5
from ftws.io.cache import cached
from ftws.io.hdf5 import dataset_reader, read_attrs, write_dataset, write_inputs
from ftws.io.provenance import provenance
from ftws.kernel import engine, measures, stages
from ftws.kernel.grid import JointGrid, grid_from_description
from ftws.kernel.joints import singular_failure_sets
from ftws.kernel.measures import failure_label
from ftws.kinematics.robots import DH, Planar, robot_from_description, robot_label
from ftws.maps.curve_grid import evaluate_at, scan_grid
from ftws.maps.refine import refine_curve
from ftws.maps.regions import write_regions
from ftws.maps.request import (
    InvalidValue,
    MapRequest,
    dropped_joints,
    grid_for,
    gridded_joints,
    map_request,
    positive_int,
)

DEFAULT_CHUNK = 1 << 15


@dataclasses.dataclass
class MaxKCurve:
    """A max-K curve over ``bins`` distance bins of equal width on [0, reach].

    Per bin: ``max_k`` (NaN where no grid point falls in the bin), the
    configuration ``argmax_q`` (all n angles) attaining it, its exact
    distance ``argmax_distance``, and ``sigmas``, the per-failure-set
    sigma_min at ``argmax_q`` (columns in ``failure_sets`` order).
    ``max_k`` is K evaluated at ``argmax_q``, not a separate estimate.

    Shapes, for B bins, n joints and C = C(n, k) failure sets:
    ``bin_edges`` (B + 1,) and ``distance`` (B,, the bin centres) in the
    robot's length unit; ``max_k`` (B,) and ``sigmas`` (B, C) in length per
    radian; ``argmax_q`` (B, n) radians (NaN rows for empty bins);
    ``argmax_distance`` (B,); ``critical_failure`` (B,) the row of
    ``failure_sets`` attaining K (-1 for an empty bin).  ``center`` the
    point the distances are measured from (None: the base origin).  ``grid`` the
    :class:`ftws.JointGrid` scanned, ``dtype`` the precision, ``k_opt`` and
    ``name`` the catalog's when known; ``metadata`` the provenance (versions,
    devices, wall time, refinement settings) and, after a ``cache=`` call,
    ``metadata["cache"]``: ``"hit"``, ``"miss"`` or ``"overwrite"``.
    """

    robot: Planar | DH
    failures: int
    bin_edges: np.ndarray  # (B + 1,)
    max_k: np.ndarray  # (B,)
    argmax_q: np.ndarray  # (B, n)
    argmax_distance: np.ndarray  # (B,)
    sigmas: np.ndarray  # (B, C)
    grid: JointGrid
    dtype: str
    metadata: dict = dataclasses.field(default_factory=dict)
    k_opt: float | None = None  # the design's optimal K, when known
    name: str | None = None  # catalog name, when it has one
    # The point distances are measured from (2 or 3 coordinates); None: the base origin.
    center: np.ndarray | None = None

    @property
    def bins(self) -> int:
        return self.max_k.shape[0]

    @property
    def distance(self) -> np.ndarray:
        """Bin centres."""
        return 0.5 * (self.bin_edges[:-1] + self.bin_edges[1:])

    @property
    def failure_sets(self) -> tuple[tuple[int, ...], ...]:
        return measures.failure_sets(self.robot.n_joints, self.failures)

    @property
    def critical_failure(self) -> np.ndarray:
        """Index into ``failure_sets`` of the set attaining K per bin (-1 where empty)."""
        valid = np.isfinite(self.max_k)
        out = np.full(self.bins, -1)
        out[valid] = np.argmin(self.sigmas[valid], axis=1)
        return out


def max_k_curve(
    robot,
    failures: int | None = None,
    resolution=None,
    bins: int = 400,
    *,
    ranges=None,
    drop_idle: bool = True,
    refine: bool = False,
    dtype=None,
    chunk_size: int = DEFAULT_CHUNK,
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
    ``"planar:a1,a2,..."``, a JSON/TOML robot file, or an :class:`ftws.Planar`
    / :class:`ftws.DH`.  ``failures`` (k, 1 <= k <= n - m) defaults to the
    entry's design k, else 1; ``name`` to the entry's; ``k_opt`` (the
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
    ``bins`` (default 400): distance bins of equal width on [0, reach].
    ``dtype``: float32 (default) or float64.  ``chunk_size`` (default 2**15):
    grid points per compiled step.

    The grid alone gives a lower bound of M_k(d) per bin; ``refine=True``
    raises it to the envelope by local optimization from the best grid
    configurations.  The result holds per bin (B = ``bins``): ``max_k``
    (B,), ``argmax_q`` (B, n) radians, ``argmax_distance`` (B,), ``sigmas``
    (B, C(n, k)).

    ``bins`` (default 400) distance bins of equal width on [0, reach];
    ``dtype`` float32 (default; float64 when JAX's x64 mode is on) or
    float64; ``chunk_size`` grid points per compiled step (default 2**15;
    it does not change the values); ``progress`` shows a bar on long runs.

    ``center``: a point (2 coordinates for a planar arm, 3 for a DH arm,
    in the length unit) to measure the distance d = |p - center| from
    instead of the base; the bins then cover [0, reach + |center|].  When
    the centre is off the first joint's axis, d depends on theta_1, so every
    joint is gridded (``resolution``: an int or one per joint).  Not with
    ``refine=True`` (the refinement constrains |p|).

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
    chunk_size = positive_int("chunk_size", chunk_size)
    drop_idle = bool(drop_idle)
    center = center_point(robot, center)
    if center is not None and refine:
        raise InvalidValue("refine", refine, "{name}={value} does not take center= yet: it constrains |p|, not |p - c|")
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
        curve = _grid_curve(
            robot, failures, grid, bins, dtype, chunk_size, progress, request.k_opt, request.name, center
        )
        curve.metadata["request"] = key
        curve.metadata["dropped_joints"] = dropped
        if refine:
            curve = refine_curve(curve, progress=progress)
        return curve

    if cache is None:
        curve = compute()
    else:
        curve = cached(cache, key, compute, RESULT_KIND, overwrite=overwrite)
    warn_if_never_tolerant(curve)
    return curve


def never_tolerant(curve: MaxKCurve) -> tuple[tuple[int, ...], ...] | None:
    """The failure sets that make K_k zero everywhere, when it is zero in every bin and that is structural.

    max_k is the largest K of the grid points in each bin, so zero in every
    bin is zero on every configuration evaluated (up to the rounding of a
    singular value in the curve's dtype, relative to the reach).  A coarse
    grid can hit only singular configurations, so the sets are confirmed at
    random configurations within the grid's ranges
    (:func:`ftws.kernel.joints.singular_failure_sets`); None when K is not
    zero everywhere or no set is singular everywhere.
    """
    valid = np.isfinite(curve.max_k)
    if not valid.any():
        return None
    tol = 8 * np.sqrt(np.finfo(np.dtype(curve.dtype)).eps) * float(curve.bin_edges[-1])
    if np.nanmax(curve.max_k) > tol:
        return None
    return singular_failure_sets(curve.robot, curve.failures, grid_ranges(curve.grid)) or None


def grid_ranges(grid: JointGrid) -> list:
    """Per joint, the (lo, hi) a grid runs over (None: a full turn or a joint held fixed)."""
    ranges: list = [None] * grid.n_joints
    for i, j in enumerate(grid.joints):
        if not grid.periodic[i]:
            ranges[j] = (grid.lower[i], grid.upper[i])
    return ranges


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
    if isinstance(resolution, (int, np.integer)) and not isinstance(resolution, bool):
        entries: tuple = (resolution,) * n
    else:
        try:
            entries = tuple(resolution)
        except TypeError:
            raise InvalidValue(
                "resolution", resolution, "{name} must be an integer or one integer per joint, got {value}"
            ) from None
        if len(entries) != n:
            raise InvalidValue(
                "resolution",
                resolution,
                f"{{name}} needs one entry per joint ({n}: the centre is off joint 1's axis) or one integer, "
                "got {value}",
            )
    first, rest = entries[0], entries[1:]
    positive_int("resolution", first)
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


def _curve_to_h5(curve: MaxKCurve, root: h5py.Group) -> None:
    robot = curve.robot
    write_inputs(
        root,
        robot,
        {
            "task_dim": robot.task_dim,
            "failures": curve.failures,
            "grid": curve.grid.describe(),
            "grid_size": curve.grid.size,
            "bins": curve.bins,
            "dtype": curve.dtype,
            "name": curve.name,
            "k_opt": curve.k_opt,
            **({} if curve.center is None else {"center": np.asarray(curve.center).tolist()}),
        },
    )
    write_dataset(
        root,
        "bin_edges",
        curve.bin_edges,
        "edges of the distance bins on [0, reach] (reach + |center| with a center), (B + 1,)",
    )
    write_dataset(root, "distance", curve.distance, "bin centres d, (B,)")
    write_dataset(
        root,
        "max_k",
        curve.max_k,
        "M_k(d): the largest K_k = min_F sigma_min(^F J) over the grid points in the bin; NaN "
        "where the bin holds no grid point, (B,)",
    )
    write_dataset(
        root, "argmax_q", curve.argmax_q, "the configuration (all n joint angles, rad) attaining max_k, (B, n)"
    )
    write_dataset(root, "argmax_distance", curve.argmax_distance, "|p| at argmax_q, inside its bin, (B,)")
    write_dataset(
        root,
        "sigmas",
        curve.sigmas,
        "^F sigma_m at argmax_q for every failure set F (columns in failure_sets order), (B, C)",
    )
    write_dataset(
        root,
        "failure_sets",
        np.asarray(curve.failure_sets, dtype=np.int64).reshape(-1, curve.failures),
        "the C(n, k) failure sets, 0-based joint indices, in itertools.combinations order, (C, k)",
    )
    write_dataset(
        root,
        "critical_failure",
        curve.critical_failure,
        "index into failure_sets of the set attaining K at argmax_q; -1 for empty bins, (B,)",
    )

    write_regions(curve, root)  # W(K_opt), W(0.9 K_opt) under /ft_regions, when K_opt is known


def _curve_from_h5(root: h5py.Group, metadata: dict) -> MaxKCurve:
    inputs = read_attrs(root["inputs"])

    array = dataset_reader(root)

    return MaxKCurve(
        robot=robot_from_description(inputs["robot"]),
        failures=int(inputs["failures"]),
        bin_edges=array("bin_edges"),
        max_k=array("max_k"),
        argmax_q=array("argmax_q"),
        argmax_distance=array("argmax_distance"),
        sigmas=array("sigmas"),
        grid=grid_from_description(inputs["grid"]),
        dtype=str(inputs["dtype"]),
        metadata=metadata,
        k_opt=inputs["k_opt"],
        name=inputs["name"],
        center=None if inputs.get("center") is None else np.asarray(inputs["center"], np.float64),
    )


def curve_summary(curve: MaxKCurve) -> list[tuple[str, str]]:
    """The numbers a user reads first: max K, where it peaks, which failure is critical."""
    valid = np.isfinite(curve.max_k)
    lines = [("bins", f"{curve.bins} on [0, {curve.bin_edges[-1]:.6g}], {int(valid.sum())} hold grid points")]
    if not valid.any():
        return lines + [("max K", "none: no bin holds a grid point")]
    best = int(np.nanargmax(curve.max_k))
    lines.append(
        (
            "max K",
            f"{curve.max_k[best]:.6g} at |p| = {curve.argmax_distance[best]:.6g} "
            f"(bin {curve.bin_edges[best]:.4g}..{curve.bin_edges[best + 1]:.4g}), "
            f"critical {failure_label(curve.failure_sets[curve.critical_failure[best]])}",
        )
    )
    lines.append(("at q (deg)", np.array2string(np.degrees(curve.argmax_q[best]), precision=2, separator=", ")))
    if curve.k_opt is not None:
        lines.append(("K_opt", f"{curve.k_opt:.6g} (max K / K_opt = {curve.max_k[best] / curve.k_opt:.6f})"))
    for entry in curve.metadata.get("dropped_joints", []):
        lines.append((f"joint {entry['joint']} off the grid", entry["reason"]))
    culprits = never_tolerant(curve)
    if culprits is not None:
        sets = ", ".join(failure_label(fs) for fs in culprits)
        lines.append(("not tolerant", f"K is zero everywhere: with {sets} locked the Jacobian is rank-deficient"))
    counts = collections.Counter(curve.critical_failure[valid].tolist())
    lines.append(
        (
            "critical sets",
            ", ".join(
                f"{failure_label(curve.failure_sets[i])}: {c} bin{'s' if c > 1 else ''}"
                for i, c in sorted(counts.items())
            ),
        )
    )
    return lines


RESULT_KIND = hdf5.ResultKind("max_k_curve", MaxKCurve, _curve_to_h5, _curve_from_h5, summary=curve_summary)
