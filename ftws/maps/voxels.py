"""The 3-D max-K map of any spatial arm: M_k(x, y, z) = max { K_k(q) : tip of q in the voxel at (x, y, z) }.

The (rho, z) map (:mod:`ftws.maps.max_k_map`) leans on joint 1 turning the
whole arm about the base z axis without limits, so that the best K on a
circle about the axis is one number.  With limits on joint 1 (a real arm's
first joint rarely turns all the way), a base axis that is not z, or to see
the workspace as a solid, the map must be 3-D: every joint is gridded (joint
1 over its limits, else a full turn), and one streamed pass bins every
configuration's tip into a (B_x, B_y, B_z) grid of voxels, keeping per voxel
the best K and the configuration attaining it.  The engine's carry is the
voxel arrays; the joint grid is never materialized.
"""

from __future__ import annotations

import functools
import math
from typing import cast

import numpy as np

from ftws.kernel.grid import JointGrid, joint_grid
from ftws.kinematics.robots import DH, Planar
from ftws.maps import binned
from ftws.maps.options import CHUNK_SIZE, binned_map_bytes, check_options
from ftws.maps.refine.cells import ROUNDS
from ftws.maps.refine.sqp import ITERATIONS
from ftws.maps.request import MAX_CHUNKS, InvalidType, InvalidValue, integers, map_request
from ftws.results.binned import MaxKVoxels
from ftws.validation import check_result_size

DEFAULT_CHUNK = CHUNK_SIZE
DEFAULT_BINS = (32, 32, 32)


# ------------------------------------------------------------ the grid
def full_grid(robot, resolution, chunk_size: int) -> JointGrid:
    """The grid over every joint of ``robot``: joint 1 over its limits (else a full turn) as well.

    ``resolution``: an int, or one per joint (n entries).
    """
    n = robot.n_joints
    try:
        per_joint = (
            integers("resolution", resolution, 1, 1) * n
            if not isinstance(resolution, (tuple, list, np.ndarray))
            else integers("resolution", resolution, n, 1, "(one per joint)")
        )
    except InvalidType:
        raise InvalidType(
            "resolution", resolution, "{name} must be an integer or one integer per joint, got {value}"
        ) from None
    if not robot.free_first_joint:
        grid = joint_grid(robot, per_joint)
    else:
        rest = joint_grid(robot, per_joint[1:])
        first = (robot.limits or [None])[0]
        lo, hi, periodic = (-math.pi, math.pi, True) if first is None else (float(first[0]), float(first[1]), False)
        grid = JointGrid(
            n,
            (0,) + rest.joints,
            (per_joint[0],) + rest.resolution,
            (lo,) + rest.lower,
            (hi,) + rest.upper,
            (periodic,) + rest.periodic,
            (0.0,) * n,
        )
    if math.ceil(grid.size / chunk_size) > MAX_CHUNKS:
        raise InvalidValue(
            "resolution", resolution, f"{{name}} {{value}} gives {grid.size:,} configurations, too many; lower it"
        )
    return grid


def default_voxel_resolution(robot, target_points: int = 1 << 24, cap: int = 256) -> int:
    """Points per joint for a grid of about ``target_points`` over all n joints (at most ``cap``)."""
    return max(2, min(cap, int(round(target_points ** (1 / robot.n_joints)))))


# ------------------------------------------------------------ the scan
def xyz(p, reach):
    """The tips' (x, y, z), binned on [-R, R]^3: the ``coordinates`` of :func:`ftws.maps.binned.scan_bins`."""
    return tuple(p), ((-reach, reach),) * 3


# ------------------------------------------------------------------ public
def max_k_voxels(
    robot,
    failures: int | None = None,
    *,
    resolution=None,
    bins=DEFAULT_BINS,
    refine: bool = False,
    grid_check: bool = True,
    dtype=None,
    chunk_size: int | None = DEFAULT_CHUNK,
    progress: bool = True,
    name: str | None = None,
    k_opt: float | None = None,
    cache=None,
    overwrite: bool = False,
) -> MaxKVoxels:
    """The 3-D max-K map M_k(x, y, z) = max { K_k(q) : tip of q in the voxel } of any spatial arm.

    K_k(q) is the worst case, over the C(n, k) sets of k locked joints, of
    the smallest singular value of the Jacobian without those columns.
    Every joint is gridded (joint 1 over its limits when it has them, else a
    full turn), so limits on joint 1 are respected and nothing is assumed
    about the base axis; for an arm whose joint 1 turns freely about z,
    :func:`ftws.max_k_map` gives the same information as a (rho, z) map on
    a grid with one joint fewer.

    ``robot``: an :class:`ftws.DH`, a catalog entry or name, or a robot
    file; a planar arm is refused.  ``task="full"``: the best K over every
    orientation at the tip position.  ``failures`` (k) defaults to the
    entry's design k, else 1.  ``resolution``: grid points per joint, an int
    or one per joint (n entries; default about 2**24 points in all);
    ``bins`` = (B_x, B_y, B_z) (default (32, 32, 32)) on [-R, R]^3, R =
    ``robot.reach()``.  ``refine`` and ``grid_check`` as for
    :func:`ftws.max_k_map` (refinement holds the tip in its voxel, and may
    move every joint); the other options are the options every map takes (:mod:`ftws.maps.options`).

    Example::

        v = ftws.max_k_voxels("pk1996-5dof", resolution=12, bins=(16, 16, 16))
        v.max_k.shape, v.region(0.5).fraction  # (16, 16, 16), the share of the reachable volume with K >= 0.5
    """
    request = map_request(robot, failures, dtype=dtype, name=name, k_opt=k_opt)
    robot, failures, dtype, name = request.robot, request.failures, request.dtype, request.name
    if isinstance(robot, Planar):
        raise InvalidValue(
            "robot", name or robot, "{name} {value} is a planar arm: its K depends on |p| only, use ftws.max_k_curve"
        )
    voxels = integers("bins", bins, 3, 1, "(B_x, B_y, B_z)")
    check_result_size("bins", bins, binned_map_bytes(robot.n_joints, failures, voxels))
    chunk_size = check_options(
        chunk_size=chunk_size, progress=progress, cache=cache, overwrite=overwrite, default_chunk=DEFAULT_CHUNK
    )
    if resolution is None:
        resolution = default_voxel_resolution(robot)
    grid = full_grid(robot, resolution, chunk_size)
    extra = dict(refine=True, grid_check=bool(grid_check)) if refine else {}
    key = request.key("max_k_voxels", grid=grid.describe(), voxels=list(voxels), **extra)
    grid_map = functools.partial(_compute, cast(DH, robot), failures, voxels, dtype, chunk_size, request.k_opt, name)
    return binned.computed(
        grid_map, refine_voxels, grid, key, MaxKVoxels, refine=refine, grid_check=grid_check, progress=progress,
        cache=cache, overwrite=overwrite,
    )  # fmt: skip


def _compute(robot: DH, failures, voxels, dtype, chunk_size, k_opt, name, grid, progress) -> MaxKVoxels:
    desc = f"max-K voxels k={failures}"
    best = binned.grid_maximum(robot, failures, grid, voxels, xyz, dtype, chunk_size, progress, desc, "voxel_step")
    reach = robot.reach()
    x_edges, y_edges, z_edges = (np.linspace(-reach, reach, b + 1) for b in voxels)
    return MaxKVoxels(x_edges=x_edges, y_edges=y_edges, z_edges=z_edges, k_opt=k_opt, name=name, **best)


def voxel_boxes(result: MaxKVoxels) -> tuple[np.ndarray, np.ndarray]:
    """Per voxel the bounds of (x, y, z): lower, upper (B_x, B_y, B_z, 3)."""
    lower = np.stack(np.meshgrid(*(e[:-1] for e in result.edges), indexing="ij"), axis=-1)
    upper = np.stack(np.meshgrid(*(e[1:] for e in result.edges), indexing="ij"), axis=-1)
    return lower, upper


def refine_voxels(result: MaxKVoxels, *, rounds: int = ROUNDS, iterations: int = ITERATIONS) -> MaxKVoxels:
    """The voxel map with each voxel raised to the best local maximum of K with the tip in the voxel found."""
    lower, upper = voxel_boxes(result)
    return binned.refine_bins(result, lower, upper, "xyz", "x, y, z", rounds, iterations)
