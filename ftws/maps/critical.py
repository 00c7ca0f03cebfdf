"""Critical values (Burdick): end-effector positions reachable in a singular configuration.

For a planar positional nR arm the singular configurations are those with
every link on one line, so the critical values are the circles of radius
|a_1 +- a_2 +- ... +- a_n| (:func:`critical_radii`, closed form).  For any
arm, :func:`singular_image` finds them numerically: a streamed joint grid
keeps, per cell of the workspace cross-section (distance bins for a planar
arm, (rho, z) cells for a spatial one), the configuration with the smallest
sigma_min(J); the cells where that is small are then pulled onto the
singular set by Gauss-Newton on the maximal minors of J, which all vanish
exactly where J loses rank.
"""

from __future__ import annotations

import functools
import itertools
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from ftws.io.provenance import provenance
from ftws.kernel import engine, measures
from ftws.kinematics import forward as kinematics
from ftws.kinematics.robots import Planar
from ftws.maps.options import CHUNK_SIZE, check_options
from ftws.maps.request import (
    InvalidType,
    finite_number,
    grid_for,
    integer_at_least,
    integers,
    map_request,
    robot_entry,
)
from ftws.results.critical import SingularImage
from ftws.validation import check_result_size

DEFAULT_CHUNK = CHUNK_SIZE


# ------------------------------------------------------------ closed form
def signed_sums(lengths) -> np.ndarray:
    """a_1 + s_2 a_2 + ... + s_n a_n over all 2**(n-1) signs s_i = +-1 (first sign fixed)."""
    lengths = np.asarray(lengths, dtype=np.float64)
    n = lengths.shape[0]
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=n - 1)), dtype=np.float64).reshape(2 ** (n - 1), n - 1)
    return lengths[0] + signs @ lengths[1:]


def critical_radii(robot, *, tol: float = 1e-12) -> np.ndarray:
    """The critical circles of a planar positional arm: sorted distinct |a_1 +- ... +- a_n| (R,), length units.

    ``robot``: an :class:`ftws.Planar`, or anything :func:`ftws.resolve`
    takes that is one.  Values closer than ``tol`` times the reach are
    merged.
    """
    entry = robot_entry(robot)
    robot = robot if entry is None else entry.robot
    if not isinstance(robot, Planar):
        raise InvalidType(
            "robot",
            robot,
            "critical_radii is the closed form for planar arms; for a DH arm use ftws.singular_image "
            "(numerical critical values in the (rho, z) cross-section); {name} is {value}",
        )
    values = np.sort(np.abs(signed_sums(robot.lengths)))
    keep = np.concatenate([[True], np.diff(values) > tol * robot.reach()])
    return values[keep]


# --------------------------------------------------------------- numerics
def maximal_minors_single(jac):
    """All m x m minors of an m x n Jacobian, (C(n, m),): all zero iff rank J < m."""
    m, n = jac.shape
    cols = np.asarray(list(itertools.combinations(range(n), m)), dtype=np.int32)  # (C, m)
    if m == 2:
        ci, cj = jac[:, cols[:, 0]], jac[:, cols[:, 1]]
        return ci[0] * cj[1] - ci[1] * cj[0]
    if m == 3:
        a, b, c = (jac[:, cols[:, i]].T for i in range(3))
        return jnp.sum(a * jnp.cross(b, c), axis=-1)
    return jnp.linalg.det(jnp.moveaxis(jac[:, cols], 1, 0))


def sigma_min_single(robot, q):
    """sigma_m of the intact Jacobian (the k = 0 case of the reduced-sigma kernel)."""
    return measures.reduced_sigma_min_single(kinematics.jacobian_single(robot, q), 0)[0]


def section_coordinates_single(robot, q):
    """Where the end effector sits in the map's cross-section: (|p|,) planar, (rho, z) spatial."""
    p = kinematics.position_single(robot, q)
    if isinstance(robot, Planar):
        return jnp.linalg.norm(p)[None]
    return jnp.stack([jnp.hypot(p[0], p[1]), p[2]])


def section_bounds(robot) -> tuple[tuple[float, float], ...]:
    """The cross-section's extent: distance on [0, reach]; (rho, z) on [0, R] x [-R, R] (R the reach bound)."""
    reach = robot.reach()
    if isinstance(robot, Planar):
        return ((0.0, reach),)
    return ((0.0, reach), (-reach, reach))


def cell_index(coords, bounds, bins):
    """Flat cell index of cross-section coordinates (last axis fastest), clipped to the section."""
    index = jnp.zeros((), jnp.int32)
    for x, (lo, hi), b in zip(coords, bounds, bins):
        i = jnp.clip(jnp.floor((x - lo) * (b / (hi - lo))).astype(jnp.int32), 0, b - 1)
        index = index * b + i
    return index


def _singular_kernel(replicated, chunk, *, bounds, bins):
    """sigma_min(J) and cross-section cell of every point of a grid block (a kernel of :func:`ftws.kernel.engine.scan`).

    On the block's per-joint arrays, as the max-K kernels: a joint's trigonometry is paid once per value,
    and the closed forms are elementwise over the block (vmapped per configuration, it ran at numpy's speed).
    """
    robot, reach = replicated
    dtype = reach.dtype
    (sigma,), p = measures.reduced_sigmas_and_tip(robot, chunk.block(dtype), 0, dtype)
    if isinstance(robot, Planar):
        coords = (jnp.hypot(p[0], p[1]),)
    else:
        coords = (jnp.hypot(p[0], p[1]), p[2])
    sigma, *coords = (jnp.broadcast_to(jnp.asarray(x, dtype), chunk.shape) for x in (sigma, *coords))
    cells = cell_index(tuple(coords), bounds, bins)
    return {"sigma": engine.Contribution(sigma, cells, lambda point: chunk.points_at(point, dtype))}


def scan_sigma(robot, grid, bounds, bins, dtype, chunk_size, progress):
    """Per cross-section cell, the smallest sigma_min(J) on the grid (+inf where no point lands) and its q."""
    best = engine.scan(
        _singular_kernel,
        {"sigma": engine.Min((math.prod(bins),), np.dtype(dtype), payload=(robot.n_joints,))},
        grid,
        chunk_size,
        (robot, np.asarray(robot.reach(), dtype)),
        statics=dict(bounds=bounds, bins=bins),
        blocks=True,
        progress=progress,
        desc="singular image",
        name="singular_step",
        lapack=measures.uses_lapack(robot.task_dim),
        cpu_chunk=measures.cpu_chunk_limit(robot.task_dim),
    )["sigma"]
    return best.value, best.payload


def _minor_residual(robot, q, scale):
    return maximal_minors_single(kinematics.jacobian_single(robot, q)) / scale


@functools.partial(jax.jit, static_argnames=("iterations",))
def _project_onto_singular_set(robot, q, scale, iterations):
    """Gauss-Newton on the minors: the nearby configurations where all of them vanish.

    Returns the refined q (B, n), J there (B, m, n) and the cross-section
    coordinates.  The minors' derivatives are central differences (their
    error only slows the convergence to the exact zero of the exact minors,
    and it compiles much faster than differentiating the kinematics).
    """
    measures.traced("singular_refine")
    n = q.shape[-1]
    h = jnp.asarray(1e-6 if q.dtype == jnp.float64 else 1e-3, q.dtype)
    probes = jnp.concatenate(
        [jnp.zeros((1, n), q.dtype), h * jnp.eye(n, dtype=q.dtype), -h * jnp.eye(n, dtype=q.dtype)]
    )

    def newton(qi):
        def step(_, qi):
            r = jax.vmap(lambda dq: _minor_residual(robot, qi + dq, scale))(probes)  # (2n + 1, C)
            jr = ((r[1 : n + 1] - r[n + 1 :]) / (2 * h)).T  # (C, n)
            # Levenberg-Marquardt with a tiny damping: nearly the minimum-norm step, since the
            # singular set of a spatial arm is a manifold, along which (and along a free first
            # joint) the minors do not change, so the normal matrix is singular there.
            normal = jr.T @ jr
            damping = 1e-12 * jnp.trace(normal) + jnp.finfo(qi.dtype).tiny
            delta = jnp.linalg.solve(normal + damping * jnp.eye(n, dtype=qi.dtype), -jr.T @ r[0])
            return qi + delta

        qi = jax.lax.fori_loop(0, iterations, step, qi)
        return qi, kinematics.jacobian_single(robot, qi), section_coordinates_single(robot, qi)

    return jax.vmap(newton)(q)


def _bucket(size: int) -> int:
    return max(64, 1 << (size - 1).bit_length())


def singular_image(
    robot,
    *,
    resolution=None,
    bins=None,
    threshold: float | None = None,
    iterations: int = 30,
    tol: float | None = None,
    dtype=None,
    chunk_size: int | None = DEFAULT_CHUNK,
    progress: bool = True,
) -> SingularImage:
    """The numerical image of the singular configurations, in the arm's cross-section.

    ``robot``: a redundant arm (more joints than task dimensions), as an
    :class:`ftws.Planar` / :class:`ftws.DH`, a catalog entry, a catalog name,
    ``"planar:a1,a2,..."`` or a robot file.  The cross-section is the
    distance |p| on [0, reach] for a planar arm, (rho, z) on [0, R] x [-R, R]
    for a spatial one (length units).

    A joint grid (``resolution`` per gridded joint, an int or one per
    gridded joint; default 64 planar, 40 spatial; the first joint is
    dropped when it is free) is streamed in chunks of ``chunk_size`` points
    (default 2**15, as every map); per cross-section cell (``bins``: an int for a planar
    arm, default 512, (B_rho, B_z) for a spatial one, default (96, 192)) the
    configuration of smallest sigma_min(J) is kept.  Cells whose smallest
    sigma_min is below ``threshold`` (default: the change of sigma_min
    across half a grid cell, ~ reach * step * sqrt(joints)) are refined by
    ``iterations`` (default 30) Gauss-Newton steps onto the set where every
    maximal minor of J vanishes; the refined points with sigma_min <=
    ``tol`` (default reach * 1e-9 in float64, reach * 1e-4 in float32)
    are returned: ``points`` (P, 1) distances or (P, 2) (rho, z), ``q``
    (P, n) radians.  ``dtype``: float32 (default) or float64.  Bad
    arguments raise a ValueError or TypeError naming the parameter and the
    value.
    """
    request = map_request(robot, dtype=dtype)
    robot, name, dtype = request.robot, request.name, request.dtype
    planar = isinstance(robot, Planar)
    if resolution is None:
        resolution = 64 if planar else 40
    chunk_size = check_options(chunk_size=chunk_size, progress=progress, default_chunk=DEFAULT_CHUNK)
    iterations = integer_at_least("iterations", iterations, 0)
    grid = grid_for(robot, resolution, chunk_size=chunk_size)
    if bins is None:
        bins = 512 if planar else (96, 192)
    bounds = section_bounds(robot)
    bins = integers("bins", bins, len(bounds), 1, "for this arm's cross-section")
    check_result_size("bins", bins, 8 * (2 + robot.n_joints) * math.prod(bins))  # per cell a sigma and a q
    if threshold is not None:
        threshold = finite_number("threshold", threshold, at_least=0)
    tolerance = None if tol is None else finite_number("tol", tol, at_least=0)
    reach = robot.reach()
    if threshold is None:
        threshold = 0.5 * reach * max(grid.step) * math.sqrt(len(grid.joints))
    if tolerance is None:
        tolerance = reach * (1e-9 if dtype == np.float64 else 1e-4)
    chunk_size = int(min(chunk_size, grid.size))
    start = time.perf_counter()
    with measures.precision(dtype):
        grid_sigma, best_q = scan_sigma(robot, grid, bounds, bins, dtype, chunk_size, progress)
        grid_sigma = np.asarray(grid_sigma, dtype=np.float64)
        seeds = np.asarray(best_q)[grid_sigma <= threshold]
        if seeds.shape[0]:
            # Padded to a power of two so that calls share compiled shapes.
            padded = np.concatenate([seeds, np.repeat(seeds[:1], _bucket(seeds.shape[0]) - seeds.shape[0], 0)])
            q, jac, coords = _project_onto_singular_set(
                robot, jnp.asarray(padded, dtype), jnp.asarray(reach**robot.task_dim, dtype), int(iterations)
            )
            q, coords = (np.asarray(x, np.float64)[: seeds.shape[0]] for x in (q, coords))
            jac = np.asarray(jac, np.float64)[: seeds.shape[0]]
            finite = np.all(np.isfinite(jac), axis=(1, 2))
            sigma = np.full(seeds.shape[0], np.inf)
            sigma[finite] = np.linalg.svd(jac[finite], compute_uv=False)[:, -1]
        else:
            q, sigma, coords = np.zeros((0, robot.n_joints)), np.zeros(0), np.zeros((0, len(bins)))
    on_set = np.isfinite(sigma) & (sigma <= tolerance)
    meta = provenance(dtype, time.perf_counter() - start)
    meta.update(
        chunk_size=chunk_size, threshold=float(threshold), iterations=int(iterations), seeds=int(seeds.shape[0])
    )
    return SingularImage(
        robot=robot,
        points=coords[on_set],
        q=q[on_set],
        sigma_min=sigma[on_set],
        grid_sigma=grid_sigma.reshape(bins),
        bins=bins,
        bounds=bounds,
        grid=grid,
        tolerance=float(tolerance),
        dtype=str(np.dtype(dtype)),
        metadata=meta,
        name=name,
    )
