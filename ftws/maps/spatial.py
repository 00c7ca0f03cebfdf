"""Spatial arms in the (rho, z) cross-section: reachable set, critical curves, single-failure FTWS.

For a DH arm whose first joint turns about the base z axis, the reachable
set is a solid of revolution, drawn by its cross-section in the half-plane
(rho = sqrt(x^2 + y^2), z).  One streamed pass over a regular grid
of joints 2..n (joint 1 held at 0) gives all of:

* the intact arm's cross-section: the (rho, z) cells the grid reaches;
* for each joint j >= 2 and each grid value lambda of it, the cells reached
  with q_j = lambda: the cross-section of the arm with joint j locked there
  (joint 1 still turns, so it is a solid of revolution too);
* the 3-D set W_0 reached with joint 1 locked at 0, in (rho, phi, z) cells.
  Locked at lambda it is W_0 turned by lambda about z, so a point (rho, z)
  is reachable for every lock of joint 1 iff its whole circle lies in W_0.

The single-failure FTWS is the intersection, over the joints and their grid
lock values, of those sets.  A grid reaches a cell only if one of its points
lands in it, so every set is first dilated by ``dilation`` cells (in the
3-D set, by the same length along each circle; next to the axis, where grid
points thin out like rho, by one more cell): the FTWS found contains the
exact one's cells and its boundary is within about dilation + 1 cells of the
exact boundary.  The critical-value curves come from
:func:`ftws.singular_image`.  The grid is split across every device and
process as for :func:`ftws.max_k_curve` (:mod:`ftws.kernel.engine`).
"""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from ftws.io.provenance import provenance
from ftws.kernel import engine, fusion, measures
from ftws.kernel.grid import JointGrid
from ftws.kinematics import forward as kinematics
from ftws.kinematics.chain import SPATIAL_ROBOTS
from ftws.maps.critical import cell_index, singular_image
from ftws.maps.options import CHUNK_SIZE, check_options, spatial_bytes
from ftws.maps.request import InvalidValue, grid_for, integer_at_least, integers, map_request, positive_int
from ftws.results.kinds import obtained
from ftws.results.spatial import SpatialFTWS
from ftws.validation import check_result_size

DEFAULT_CHUNK = CHUNK_SIZE
# The most points a CPU chunk holds here: 2**14-point blocks ran about 20% faster than the default
# 2**15 (one CPU device, interleaved; docs/performance.md), the block's intermediates staying in cache.
CPU_CHUNK = 1 << 14


# ------------------------------------------------------------ the kernel
# Cells are marked along the chord from a grid point to its neighbour, not at the point
# alone: where the section is reached by few configurations (next to the axis, where a
# cell is a thin ring), the chords, a family of curves, leave fewer cells unmarked than
# the points at the same grid (about half as many lost cells on pk1996-5dof).
CHORD_SAMPLES = 3


def tip_block(robot, values, shape):
    """The tip's coordinates (x, y, z), each of ``shape``, on per-joint value arrays broadcastable to it."""

    def tip(*values):
        _, p = kinematics.jacobian_columns(robot, list(values))  # the columns are dead code: XLA drops them
        return jnp.stack([jnp.broadcast_to(c, shape) for c in p])

    # Computed once and kept: fused into each of its readers (the chord samples, the neighbours'
    # shifts), XLA would run the whole chain again for each.
    return list(fusion.computed_once(tip, *values))


def _next_value(grid: JointGrid, axis: int, value, dtype):
    """The next grid value of gridded ``axis`` after ``value`` (an array of its grid values): the first one
    again after the last of a full turn, the last one itself at the end of a closed range."""
    digit = jnp.round((value - grid.lower[axis]) / grid.step[axis]).astype(jnp.int32)
    after = digit + 1
    after = after % grid.resolution[axis] if grid.periodic[axis] else jnp.minimum(after, grid.resolution[axis] - 1)
    # The grid's own formula (JointGrid.block_values), so the value is the neighbour's bit for bit.
    return grid.lower[axis] + after.astype(dtype) * jnp.asarray(grid.step[axis], dtype)


def neighbour_tips(robot, chunk, values, tip, axis: int, dtype):
    """The tips one grid step further along gridded ``axis``, shaped as ``tip`` (``chunk.shape``).

    Along an inner joint of the block the neighbour is another point of the same block: its tip is
    ``tip`` shifted by one along that joint's axis (a full turn wraps round, a closed range keeps
    its last point), so the kinematics run once per point.  Along an outer joint it is in the next
    row, or in another block: the kinematics run again at the next grid value.
    """
    grid, layout = chunk.grid, chunk.layout
    outer = len(grid.joints) - layout.inner_axes
    if layout.blocks and axis >= outer:
        inner = grid.resolution[outer:]
        k = 1 + axis - outer  # the joint's axis in (rows, *inner)
        r = grid.resolution[axis]
        wrap = slice(0, 1) if grid.periodic[axis] else slice(r - 1, r)

        def shifted(x):
            x = jnp.broadcast_to(x, chunk.shape).reshape((chunk.shape[0],) + inner)
            head = (slice(None),) * k
            x = jnp.concatenate([x[head + (slice(1, r),)], x[head + (wrap,)]], axis=k)
            return x.reshape(chunk.shape)

        return [shifted(c) for c in tip]
    moved = list(values)
    joint = grid.joints[axis]
    moved[joint] = _next_value(grid, axis, values[joint], dtype)
    return tip_block(robot, moved, chunk.shape)


# Up to this many phi cells the cell is found by counting the cell edges below the point (phi_bins / 2
# multiply-adds); at 64 cells arctan2, which XLA's CPU code computes with many branches, cost more
# than all the rest of the kernel (docs/performance.md).
COUNTED_PHI_BINS = 64


def phi_cell(x, y, phi_bins: int):
    """The cell of phi = arctan2(y, x) among ``phi_bins`` equal cells of [-pi, pi), as arrays of x, y (int32).

    For an even ``phi_bins`` up to :data:`COUNTED_PHI_BINS`: by half-plane tests against each cell
    edge's direction, which agree with the floor of arctan2 except for points within rounding of an
    edge (arctan2's choices at +-0 and the origin are kept).  Otherwise by arctan2.
    """
    if phi_bins % 2 or phi_bins > COUNTED_PHI_BINS:
        return cell_index((jnp.arctan2(y, x),), ((-math.pi, math.pi),), (phi_bins,))
    half, width = phi_bins // 2, 2 * math.pi / phi_bins
    # arctan2's lower half, phi in [-pi, 0): there the point turned by pi (an exact negation) lies in
    # the upper half, among the same edge directions.
    lower = (y < 0) | (jnp.signbit(y) & jnp.signbit(x))
    xs, ys = jnp.where(lower, -x, x), jnp.where(lower, -y, y)
    count = jnp.zeros(jnp.shape(x), jnp.int32)
    for i in range(1, half):
        # phi >= i w (both in [0, pi]) iff the point is on the left of (or on) the edge's direction.
        count = count + (math.cos(i * width) * ys - math.sin(i * width) * xs >= 0).astype(jnp.int32)
    cell = jnp.where(lower, count, half + count)
    origin = (x == 0) & (y == 0)  # arctan2(+-0, +0) = +-0, (+0, -0) = pi, (-0, -0) = -pi
    at_origin = jnp.where(jnp.signbit(x), jnp.where(jnp.signbit(y), 0, phi_bins - 1), half)
    return jnp.where(origin, at_origin, cell)


def _chord_points(tip, other):
    """The S chord samples p + t (p' - p), t = 0, 1/S, ..., each a list of 3 coordinate arrays."""
    points = [tip]
    for s in range(1, CHORD_SAMPLES):
        t = s / CHORD_SAMPLES
        points.append([p + t * (q - p) for p, q in zip(tip, other)])
    return points


def block_cells(robot, reach, chunk, bins, phi_bins):
    """Cells along the chords of every point of a grid block, each (*chunk.shape, S): the (rho, z) cells
    along the last gridded joint, the (rho, phi, z) cells along it, the (rho, z) cells along the one
    before (the point itself for a one-joint grid), and the grid digit of each gridded joint
    (a list of arrays broadcastable to ``chunk.shape``)."""
    grid = chunk.grid
    dtype = reach.dtype
    values = chunk.block(dtype)
    tip = tip_block(robot, values, chunk.shape)
    last = len(grid.joints) - 1

    def cells(points, with_phi):
        cell2, cell3 = [], []
        for x, y, z in points:
            i_rho = cell_index((jnp.hypot(x, y),), ((0.0, reach),), bins[:1])
            i_z = cell_index((z,), ((-reach, reach),), bins[1:])
            cell2.append(i_rho * bins[1] + i_z)
            if with_phi:
                cell3.append((i_rho * phi_bins + phi_cell(x, y, phi_bins)) * bins[1] + i_z)
        return jnp.stack(cell2, axis=-1), (jnp.stack(cell3, axis=-1) if with_phi else None)

    cell2, cell3 = cells(_chord_points(tip, neighbour_tips(robot, chunk, values, tip, last, dtype)), True)
    if last >= 1:
        previous, _ = cells(_chord_points(tip, neighbour_tips(robot, chunk, values, tip, last - 1, dtype)), False)
    else:
        previous = jnp.broadcast_to(cell2[..., :1], cell2.shape)
    digits = []
    for i, joint in enumerate(grid.joints):
        d = jnp.round((values[joint] - grid.lower[i]) / grid.step[i]).astype(jnp.int32)
        digits.append(jnp.clip(d, 0, grid.resolution[i] - 1))
    return cell2, cell3, previous, digits


def _occupancy_kernel(replicated, chunk, *, bins, phi_bins):
    """The cells hit along the chords of every point of a grid block (a kernel of :func:`ftws.kernel.engine.scan`).

    Two cell sets, each an OR over the grid: the (rho, phi, z) cells of joint 1
    locked at 0, and per gridded joint and grid value of it the (rho, z) cells
    with that joint locked there (the intact arm's cells are their union over
    the lock values of any joint but the last: :func:`occupancy`).
    """
    robot, reach = replicated
    n_cells = bins[0] * bins[1]
    cell2, cell3, previous, digits = block_cells(robot, reach, chunk, bins, phi_bins)
    stride = max(chunk.grid.resolution)
    n_grid = len(digits)
    # A slice with joint j locked must not move joint j: the last joint's slice takes the
    # chords along the joint before it.
    locked = jnp.stack(
        [
            (j * stride + jnp.broadcast_to(d, chunk.shape)[..., None]) * n_cells
            + (previous if j == n_grid - 1 else cell2)
            for j, d in enumerate(digits)
        ],
        axis=-2,
    )  # (*shape, J, S)
    out = {"base": engine.Contribution(bins=cell3), "locked": engine.Contribution(bins=locked)}
    if n_grid == 1:
        out["reachable"] = engine.Contribution(bins=cell2)
    return out


# ---------------------------------------------------------- dilation
def dilate2(cells: np.ndarray, width: int) -> np.ndarray:
    """Binary dilation of (..., B_rho, B_z) by a (2 width + 1)^2 square (edges not wrapped)."""
    out = cells.copy()
    for _ in range(width):
        grown = out.copy()
        grown[..., 1:, :] |= out[..., :-1, :]
        grown[..., :-1, :] |= out[..., 1:, :]
        grown[..., :, 1:] |= grown[..., :, :-1].copy()
        grown[..., :, :-1] |= grown[..., :, 1:].copy()
        out = grown
    return out


def dilate_rings(cells: np.ndarray, width: int, rho_centres: np.ndarray, d_rho: float) -> np.ndarray:
    """Dilation of (B_rho, B_phi, B_z) cells: ``width`` cells in rho and z, the same length along phi.

    A phi cell of ring i is rho_i * d_phi long, so ``width`` cells of d_rho
    are ceil(width d_rho / (rho_i d_phi)) phi cells (phi is periodic).
    """
    b_phi = cells.shape[1]
    d_phi = 2 * np.pi / b_phi
    out = dilate2(np.moveaxis(cells, 1, 0), width)  # (B_phi, B_rho, B_z): rho and z first
    out = np.moveaxis(out, 0, 1)
    grown = out.copy()
    for i, rho in enumerate(rho_centres):  # one pass per ring: post-processing, not a hot path
        span = b_phi if rho <= 0 else min(b_phi, math.ceil(width * d_rho / (rho * d_phi)))
        ring = out[i]
        for shift in range(1, span + 1):
            grown[i] |= np.roll(ring, shift, axis=0) | np.roll(ring, -shift, axis=0)
    return grown


# ------------------------------------------------------------------ public
def spatial_ftws(
    robot,
    failures: int | None = None,
    *,
    resolution: int = 48,
    bins=(48, 96),
    phi_bins: int = 64,
    dilation: int = 1,
    critical: bool = True,
    critical_resolution: int | None = None,
    dtype=None,
    chunk_size: int | None = DEFAULT_CHUNK,
    progress: bool = True,
    name: str | None = None,
    cache=None,
    overwrite: bool = False,
) -> SpatialFTWS:
    """Reachable set, critical curves and single-failure FTWS of a DH arm in the (rho, z) cross-section.

    ``robot``: a DH arm whose joint 1 turns about the base z axis, as an
    :class:`ftws.DH`, a catalog entry, a catalog name or a robot file (only
    positions count, whatever its task).  ``failures`` must be 1 (the
    default); ``name`` defaults to the entry's.

    ``resolution`` (integer >= 2, default 48): grid values per joint 2..n,
    on [-pi, pi) for a revolute joint, or on its closed range [lo, hi] when
    the robot has joint limits (these are also the lock angles: a joint
    locks only inside its range, and the others move only inside theirs);
    joints that cannot move the tip are held off the grid
    (:func:`ftws.joint_grid`).  Joint 1 must turn fully (no limit, or a
    range of at least a full turn): the cross-section describes a solid of
    revolution;
    ``bins`` = (B_rho, B_z) (integers >= 2, default (48, 96)) cells on
    [0, R] x [-R, R], R an upper bound of the reach (length units);
    ``phi_bins`` (integer >= 4, default 64) cells per turn for the set
    reached with joint 1 locked; ``dilation`` (integer >= 0, default 1) in
    cells (module doc).  ``critical`` adds the critical-value curves from
    :func:`ftws.singular_image` on a grid of ``critical_resolution``
    (default: ``resolution``).  ``dtype``, ``chunk_size``, ``progress``,
    ``name``, ``cache``, ``overwrite``: the options every map takes
    (:mod:`ftws.maps.options`).

    The result holds boolean cell sets ``reachable`` and ``ftws``
    (B_rho, B_z), ``tolerant`` (n, B_rho, B_z) per locked joint, and the
    critical points ``critical`` (P, 2) as (rho, z).  Bad arguments raise a
    ValueError or TypeError naming the parameter and the value.

    Keep B_rho at most about ``resolution``: with cells finer than the grid
    resolves, a region the arm reaches through only a thin set of
    configurations (for pk1996-5dof with joint 2 locked: near the axis at
    |z| ~ 1.4) is missed in some lock slices, and its cells drop out of the
    FTWS.  Only ``failures=1`` is computed.

    Example::

        s = ftws.spatial_ftws(ftws.catalog["pk1996-5dof"], resolution=64, bins=(64, 128))
        s.ftws.shape, s.volume_fraction  # (64, 128), FTWS volume / reachable volume
    """
    request = map_request(
        robot,
        failures,
        dtype=dtype,
        name=name,
        positions=True,
        kind=SPATIAL_ROBOTS,
        other="for a planar arm use ftws.locked_joint_ftws",
        map_name="spatial_ftws",
    )
    robot, failures, dtype, name = request.robot, request.failures, request.dtype, request.name
    if not robot.free_first_joint:
        raise InvalidValue(
            "robot",
            name or robot,
            "{name} {value} has a prismatic joint 1: the spatial FTWS needs a revolute first joint "
            "(turning about the base z axis)",
        )
    if failures != 1:
        raise InvalidValue(
            "failures", failures, "{name} must be 1 for a spatial arm (the single-failure FTWS only), got {value}"
        )
    first = (robot.limits or (None,))[0]
    if first is not None and first[1] - first[0] < 2 * math.pi:
        raise InvalidValue(
            "robot",
            name or robot,
            f"{{name}} {{value}} has joint 1 limited to [{first[0]:g}, {first[1]:g}] rad: its workspace is then "
            "no solid of revolution, so it has no (rho, z) cross-section; give joint 1 no limit (or a full turn) "
            "to map the arm as if its base turned freely",
        )
    bins = integers("bins", bins, 2, 2, "(B_rho, B_z)")
    check_result_size("bins", bins, spatial_bytes(robot.n_joints, bins))
    resolution = integer_at_least("resolution", resolution, 2)
    phi_bins = integer_at_least("phi_bins", phi_bins, 4)
    dilation = integer_at_least("dilation", dilation, 0)
    chunk_size = check_options(
        chunk_size=chunk_size, progress=progress, cache=cache, overwrite=overwrite, default_chunk=DEFAULT_CHUNK
    )
    if critical_resolution is not None:
        critical_resolution = positive_int("critical_resolution", critical_resolution)
    grid = grid_for(robot, resolution, chunk_size=chunk_size)
    key = request.key(
        "spatial_ftws",
        grid=grid.describe(),
        bins=list(bins),
        phi_bins=phi_bins,
        dilation=dilation,
        critical=bool(critical),
        critical_resolution=critical_resolution,
    )

    def compute():
        return _compute(
            robot,
            grid,
            bins,
            phi_bins,
            dilation,
            critical,
            critical_resolution,
            dtype,
            chunk_size,
            progress,
            name,
        )

    return obtained(SpatialFTWS, key, compute, cache=cache, overwrite=overwrite)


def occupancy(robot, grid, bins, phi_bins, dtype, chunk_size, progress):
    """Stream the grid: (reachable (B_rho, B_z), base (B_rho, B_phi, B_z), locked (J, G, B_rho, B_z)) cells hit.

    Split across every device and process (:mod:`ftws.kernel.engine`); a cell
    set is the union of the workers' sets, so it does not depend on how.
    """
    n_grid = len(grid.joints)
    folds = {
        "base": engine.Or((bins[0], phi_bins, bins[1])),
        "locked": engine.Or((n_grid, max(grid.resolution)) + tuple(bins)),
    }
    if n_grid == 1:
        folds["reachable"] = engine.Or((bins[0] * bins[1],))
    with measures.precision(dtype):
        cells = engine.scan(
            _occupancy_kernel,
            folds,
            grid,
            chunk_size,
            (robot, np.asarray(robot.reach(), dtype)),
            statics=dict(bins=bins, phi_bins=phi_bins),
            blocks=True,
            cost=CHORD_SAMPLES * (n_grid + 1),
            progress=progress,
            desc="cross-section",
            name="occupancy_step",
            cpu_chunk=CPU_CHUNK,
        )
    base, locked = cells["base"], cells["locked"]
    # Every slice but the last joint's takes the chords along the last joint, as the intact arm's
    # cells do: their union over the lock values of the first gridded joint is the intact arm's set.
    reachable = cells["reachable"].reshape(bins) if n_grid == 1 else locked[0, : grid.resolution[0]].any(axis=0)
    return reachable, base, locked, int(min(engine.chunk_size_used(chunk_size, CPU_CHUNK), grid.size))


def _compute(robot, grid, bins, phi_bins, dilation, critical, critical_resolution, dtype, chunk_size, progress, name):
    start = time.perf_counter()
    reach = robot.reach()
    rho_edges, z_edges = np.linspace(0.0, reach, bins[0] + 1), np.linspace(-reach, reach, bins[1] + 1)
    reachable, base, locked, chunk_size = occupancy(robot, grid, bins, phi_bins, dtype, chunk_size, progress)
    rho_centres = 0.5 * (rho_edges[1:] + rho_edges[:-1])
    tolerant = np.zeros((robot.n_joints,) + bins, bool)
    # Joint 1 locked at any angle: the whole circle of (rho, z) must lie in W_0.
    tolerant[0] = dilate_rings(base, dilation, rho_centres, rho_edges[1]).all(axis=1)
    # A joint held off the grid because it moves neither the tip nor anything else (an idle joint,
    # ftws.kernel.joints): locked anywhere, the arm reaches what it reached.
    for joint in set(range(1, robot.n_joints)) - set(grid.joints):
        tolerant[joint] = dilate2(reachable, dilation)
    for i, joint in enumerate(grid.joints):
        slices = dilate2(locked[i, : grid.resolution[i]], dilation)
        if dilation:
            # Grid points thin out like rho towards the axis (a cell there is a thin cylinder),
            # so the first column also takes what the dilation brought to the second.
            slices[:, 0, :] |= slices[:, 1, :]
        tolerant[joint] = slices.all(axis=0)
    ftws = tolerant.all(axis=0)
    points = np.zeros((0, 2))
    image = None
    if critical:
        image = singular_image(
            robot, resolution=critical_resolution or grid.resolution[0], bins=bins, dtype=dtype, progress=progress
        )
        points = image.points
    meta = provenance(dtype, time.perf_counter() - start)
    meta.update(chunk_size=chunk_size, grid_size=grid.size, devices_used=len(jax.devices()), **engine.describe())
    if image is not None:
        meta["critical_grid"] = image.grid.describe()
    return SpatialFTWS(
        robot=robot,
        failures=1,
        rho_edges=rho_edges,
        z_edges=z_edges,
        reachable=dilate2(reachable, dilation),
        tolerant=tolerant,
        ftws=ftws,
        critical=points,
        grid=grid,
        phi_bins=phi_bins,
        dilation=dilation,
        dtype=str(np.dtype(dtype)),
        metadata=meta,
        name=name,
    )
