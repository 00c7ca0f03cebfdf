"""The (rho, z) max-K map of a spatial arm: M_k(rho, z) = max { K_k(q) : tip at (rho, z) }.

For a DH arm whose joint 1 is revolute (it turns the whole arm about the
base z axis, without limits), K_k and the tip's (rho, z) = (sqrt(x^2 + y^2),
z) do not depend on theta_1, so the best K over the tip positions on a
circle about the axis is one number per point of the half-plane.  One
streamed pass over the grid of joints 2..n (the grid of
:func:`ftws.max_k_curve`) bins every configuration into its (rho, z) cell
and keeps per cell the best K and the configuration attaining it: the
spatial analogue of the max-K curve, which bins by |p| only.
"""

from __future__ import annotations

import functools
from typing import cast

import jax.numpy as jnp
import numpy as np

from ftws.kinematics.robots import DH, Planar
from ftws.maps import binned
from ftws.maps.curve import default_resolution
from ftws.maps.options import CHUNK_SIZE, binned_map_bytes, check_options
from ftws.maps.refine.cells import ROUNDS
from ftws.maps.refine.sqp import ITERATIONS
from ftws.maps.request import InvalidValue, grid_for, integers, map_request
from ftws.results.binned import MaxKMap
from ftws.validation import check_result_size

DEFAULT_CHUNK = CHUNK_SIZE
DEFAULT_BINS = (64, 128)


# ------------------------------------------------------------ the scan
def rho_z(p, reach):
    """The tips' (rho, z), binned on [0, R] x [-R, R]: the ``coordinates`` of :func:`ftws.maps.binned.scan_bins`."""
    return (jnp.hypot(p[0], p[1]), p[2]), ((0.0, reach), (-reach, reach))


# ------------------------------------------------------------------ public
def max_k_map(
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
) -> MaxKMap:
    """The (rho, z) max-K map M_k(rho, z) = max { K_k(q) : tip of q at (rho, z) } of a spatial arm.

    K_k(q) is the worst case, over the C(n, k) sets of k locked joints, of
    the smallest singular value of the Jacobian without those columns;
    rho = sqrt(x^2 + y^2) and z are the tip's cylindrical coordinates.
    Joint 1 must be revolute: it turns the arm about the base z axis, so K
    and (rho, z) do not depend on it, and the map is the best K over the
    whole circle of tip positions about the axis.

    ``robot``: an :class:`ftws.DH`, a catalog entry, a catalog name or a
    robot file.  A planar arm is refused (its max-K curve,
    :func:`ftws.max_k_curve`, is the whole story), and so is an arm with a
    prismatic joint 1.  With ``task="position"`` K uses the 3-row positional
    Jacobian; with ``task="full"`` the 6-row one, so a cell's value is the
    best K over every configuration placing the tip in the cell, whatever
    the orientation: the maximum over orientations at that tip position.
    ``failures`` (k, 1 <= k <= n - m) defaults to the entry's design k, else
    1; ``name`` and ``k_opt`` to the entry's.

    ``resolution``: grid points per joint 2..n, an int or one per joint
    (default as for :func:`ftws.max_k_curve`: about 2**24 points);
    ``bins`` = (B_rho, B_z) (integers >= 1, default (64, 128)) on
    [0, R] x [-R, R], R = ``robot.reach()``.

    The grid's values are a lower bound of M_k per cell.  ``refine=True``
    raises each cell by a local constrained maximization of K (the curves'
    SQP on the epigraph of min_F sigma_F, the tip held in the cell, the
    joints within the grid's ranges) from the best grid configurations of
    the cell and of its four neighbours (so cells the grid missed may be
    filled), then rounds from the neighbours' optima while some cell rises; a cell keeps
    its grid value where that does not strictly raise K as evaluated in
    ``dtype``, so no cell goes down.  ``grid_max_k`` then holds the grid's
    values, and with ``grid_check`` (default) the same refinement from a
    grid of half the resolution per joint is stored as ``coarse_max_k``:
    where the two agree, the refined value does not depend on the grid
    (the summary and ``metadata["refine_*"]`` say how many cells do).
    ``dtype``, ``chunk_size``, ``progress``, ``name``, ``k_opt``, ``cache``,
    ``overwrite``: the options every map takes (:mod:`ftws.maps.options`).  Bad arguments raise a
    ValueError or TypeError naming the parameter and the value.

    Example::

        m = ftws.max_k_map("pk1996-5dof", resolution=24, bins=(32, 64))
        m.max_k.shape, np.nanmax(m.max_k)  # (32, 64), the best K on the grid
    """
    request = map_request(robot, failures, dtype=dtype, name=name, k_opt=k_opt)
    robot, failures, dtype, name = request.robot, request.failures, request.dtype, request.name
    if isinstance(robot, Planar):
        raise InvalidValue(
            "robot",
            name or robot,
            "{name} {value} is a planar arm: its K depends on the distance |p| only, so use ftws.max_k_curve",
        )
    if not robot.free_first_joint:
        raise InvalidValue(
            "robot",
            name or robot,
            "{name} {value} has a prismatic joint 1: the (rho, z) map needs a revolute first joint "
            "(turning the arm about the base z axis)",
        )
    cells = integers("bins", bins, 2, 1, "(B_rho, B_z)")
    check_result_size("bins", bins, binned_map_bytes(robot.n_joints, failures, cells))
    chunk_size = check_options(
        chunk_size=chunk_size, progress=progress, cache=cache, overwrite=overwrite, default_chunk=DEFAULT_CHUNK
    )
    if resolution is None:
        resolution = default_resolution(robot)
    grid = grid_for(robot, resolution, chunk_size=chunk_size)
    # Grid-only requests keep the key they always had, so their files stay valid.
    extra = dict(refine=True, grid_check=bool(grid_check)) if refine else {}
    key = request.key("max_k_map", grid=grid.describe(), cells=list(cells), **extra)
    grid_map = functools.partial(_compute, cast(DH, robot), failures, cells, dtype, chunk_size, request.k_opt, name)
    return binned.computed(
        grid_map, refine_map, grid, key, MaxKMap, refine=refine, grid_check=grid_check, progress=progress,
        cache=cache, overwrite=overwrite,
    )  # fmt: skip


def _compute(robot: DH, failures, cells, dtype, chunk_size, k_opt, name, grid, progress) -> MaxKMap:
    desc = f"max-K map k={failures}"
    best = binned.grid_maximum(robot, failures, grid, cells, rho_z, dtype, chunk_size, progress, desc, "rho_z_step")
    reach = robot.reach()
    return MaxKMap(
        rho_edges=np.linspace(0.0, reach, cells[0] + 1),
        z_edges=np.linspace(-reach, reach, cells[1] + 1),
        k_opt=k_opt,
        name=name,
        **best,
    )


# ------------------------------------------------------------ refinement
def cell_boxes(result: MaxKMap) -> tuple[np.ndarray, np.ndarray]:
    """Per cell the bounds of (rho^2, z): lower, upper (B_rho, B_z, 2)."""
    rho2 = result.rho_edges**2
    shape = result.bins + (2,)
    lower = np.empty(shape)
    upper = np.empty(shape)
    lower[..., 0], upper[..., 0] = rho2[:-1, None], rho2[1:, None]
    lower[..., 1], upper[..., 1] = result.z_edges[None, :-1], result.z_edges[None, 1:]
    return lower, upper


def refine_map(result: MaxKMap, *, rounds: int = ROUNDS, iterations: int = ITERATIONS) -> MaxKMap:
    """The map with each cell raised to the best local maximum of K with the tip in the cell found.

    See :func:`max_k_map` (``refine=True``).  All (cell, start) pairs of a
    round are one batched, vmapped computation (:mod:`ftws.maps.refine.cells`).
    """
    lower, upper = cell_boxes(result)
    return binned.refine_bins(result, lower, upper, "rho2_z", "rho^2, z", rounds, iterations)
