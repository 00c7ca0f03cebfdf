"""Max-K maps binned by tip position as results: :class:`MaxKMap` over (rho, z) cells, :class:`MaxKVoxels`
over (x, y, z) voxels, their regions W(tau) and their field tables (one for both, by their bin axes)."""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple, cast

import jax
import jax.numpy as jnp
import numpy as np

from ftws.io.hdf5 import CorruptResultError
from ftws.kernel import measures
from ftws.kernel.grid import JointGrid, grid_from_description
from ftws.kinematics import forward as kinematics
from ftws.kinematics.robots import DH
from ftws.results.fields import DTYPE, FAILURES, NAME, Array, Input, Layout, index_scale

# The one validator of the request module; it moves to the bottom validation module with the api work.
from ftws.validation import finite_number

LENGTH = "length unit of the robot"
SIGMA = "length unit of the robot per radian"
AXES = ("x", "y", "z")


class Region(NamedTuple):
    """W(tau) = { cells with M_k >= tau }: ``mask`` (cells, bool), ``volume`` (length^3) and ``fraction``
    (its volume over the reachable cells' volume; NaN when nothing is reached)."""

    tau: float
    mask: np.ndarray
    volume: float
    fraction: float


def region_of(max_k: np.ndarray, volumes: np.ndarray, tau) -> Region:
    """W(tau) of a map whose cells have ``volumes``; empty cells (NaN) belong to no region."""
    tau = finite_number("tau", tau, at_least=0)
    reachable = np.isfinite(max_k)
    mask = reachable & (np.where(reachable, max_k, -np.inf) >= tau)
    total = float(np.sum(volumes[reachable]))
    volume = float(np.sum(volumes[mask]))
    return Region(tau, mask, volume, volume / total if total > 0 else float("nan"))


def critical_failure(sigmas: np.ndarray, reachable: np.ndarray) -> np.ndarray:
    """Per bin the index of the failure set with the smallest sigma (the one attaining K), -1 where empty."""
    out = np.full(reachable.shape, -1)
    out[reachable] = np.argmin(sigmas[reachable], axis=-1)
    return out


class BinnedMaxK:
    """What a max-K map binned by tip position derives from its arrays, whatever its bins: the base of
    :class:`MaxKMap` ((rho, z) cells) and :class:`MaxKVoxels` ((x, y, z) voxels), which give ``cell_volumes``."""

    robot: Any
    failures: int
    max_k: np.ndarray
    sigmas: np.ndarray

    @property
    def cell_volumes(self) -> np.ndarray:
        raise NotImplementedError

    @property
    def bins(self) -> tuple[int, ...]:
        """The bins' shape: (B_rho, B_z) cells or (B_x, B_y, B_z) voxels."""
        return cast(tuple[int, ...], self.max_k.shape)

    @property
    def reachable(self) -> np.ndarray:
        """(bins): some configuration found puts the tip in the bin."""
        return np.isfinite(self.max_k)

    @property
    def failure_sets(self) -> tuple[tuple[int, ...], ...]:
        """The C(n, k) failure sets, the order of the last axis of ``sigmas``."""
        return measures.failure_sets(self.robot.n_joints, self.failures)

    @property
    def critical_failure(self) -> np.ndarray:
        """(bins): index into ``failure_sets`` of the set attaining K (-1 where empty)."""
        return critical_failure(self.sigmas, self.reachable)

    def region(self, tau: float) -> Region:
        """W(tau): the bins with M_k >= tau, their volume and share of the reachable bins' volume."""
        return region_of(self.max_k, self.cell_volumes, tau)


@dataclasses.dataclass
class MaxKMap(BinnedMaxK):
    """Per (rho, z) cell, the largest K_k on the joint grid and a configuration attaining it.

    Cells cover rho in [0, R] and z in [-R, R] (``rho_edges``, ``z_edges``,
    R the arm's reach bound ``robot.reach()``, as for :func:`ftws.spatial_ftws`),
    B_rho x B_z of them, ``bins`` = (B_rho, B_z).  For n joints and
    C = C(n, k) failure sets: ``max_k`` (B_rho, B_z), length per radian, NaN
    where no grid point's tip falls in the cell; ``argmax_q`` (B_rho, B_z, n)
    radians, NaN where empty; ``sigmas`` (B_rho, B_z, C) the sigma_min of the
    Jacobian without each failure set at ``argmax_q`` (columns in
    ``failure_sets`` order), ``max_k`` their minimum; ``sigma_min``
    (B_rho, B_z) the intact Jacobian's smallest singular value there.  All
    are evaluated in the map's ``dtype`` at ``argmax_q``.  ``reachable``
    (B_rho, B_z) bool: a grid point's tip lies in the cell (not dilated, so a
    cell the arm reaches only through a thin set of configurations may be
    missed at a coarse grid).  ``grid`` the :class:`ftws.JointGrid` scanned
    (joint 1 held at 0), ``k_opt`` and ``name`` the catalog's when known,
    ``metadata`` the provenance and, after a ``cache=`` call,
    ``metadata["cache"]``.
    """

    robot: DH
    failures: int
    rho_edges: np.ndarray  # (B_rho + 1,)
    z_edges: np.ndarray  # (B_z + 1,)
    max_k: np.ndarray  # (B_rho, B_z)
    argmax_q: np.ndarray  # (B_rho, B_z, n)
    sigmas: np.ndarray  # (B_rho, B_z, C)
    sigma_min: np.ndarray  # (B_rho, B_z)
    grid: JointGrid
    dtype: str
    metadata: dict = dataclasses.field(default_factory=dict)
    k_opt: float | None = None
    name: str | None = None
    grid_max_k: np.ndarray | None = None  # (B_rho, B_z): the grid's values, when refined
    coarse_max_k: np.ndarray | None = None  # (B_rho, B_z): refined from a coarser grid, when checked

    @property
    def cell_volumes(self) -> np.ndarray:
        """(B_rho, B_z): the volume of the ring each cell sweeps about the z axis, 2 pi rho_centre d_rho d_z
        (the volume a region counts: a solid of revolution)."""
        rho, _ = self.centres
        return np.outer(2 * np.pi * rho * np.diff(self.rho_edges), np.diff(self.z_edges))

    @property
    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell centres rho (B_rho,), z (B_z,)."""
        return 0.5 * (self.rho_edges[1:] + self.rho_edges[:-1]), 0.5 * (self.z_edges[1:] + self.z_edges[:-1])


@dataclasses.dataclass
class MaxKVoxels(BinnedMaxK):
    """Per (x, y, z) voxel, the largest K_k found and a configuration attaining it.

    Voxels cover [-R, R]^3 (``x_edges``, ``y_edges``, ``z_edges``, R the
    arm's reach bound ``robot.reach()``), ``bins`` = (B_x, B_y, B_z) of them,
    in the base frame.  For n joints and C = C(n, k) failure sets:
    ``max_k`` (B_x, B_y, B_z), length per radian, NaN where no configuration
    found has its tip in the voxel; ``argmax_q`` (..., n) radians (all n
    joints, joint 1 included), NaN where empty; ``sigmas`` (..., C) the
    sigma_min of the Jacobian without each failure set at ``argmax_q``
    (``failure_sets`` order), ``max_k`` their minimum; ``sigma_min`` the
    intact Jacobian's smallest singular value there; ``reachable`` (bool)
    where ``max_k`` is a number.  ``grid`` the :class:`ftws.JointGrid`
    scanned (every joint), ``grid_max_k`` and ``coarse_max_k`` as for
    :class:`ftws.MaxKMap` after refinement.
    """

    robot: DH
    failures: int
    x_edges: np.ndarray
    y_edges: np.ndarray
    z_edges: np.ndarray
    max_k: np.ndarray
    argmax_q: np.ndarray
    sigmas: np.ndarray
    sigma_min: np.ndarray
    grid: JointGrid
    dtype: str
    metadata: dict = dataclasses.field(default_factory=dict)
    k_opt: float | None = None
    name: str | None = None
    grid_max_k: np.ndarray | None = None
    coarse_max_k: np.ndarray | None = None

    @property
    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.x_edges, self.y_edges, self.z_edges

    @property
    def centres(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Voxel centres x (B_x,), y (B_y,), z (B_z,)."""
        return cast(tuple[np.ndarray, np.ndarray, np.ndarray], tuple(0.5 * (e[1:] + e[:-1]) for e in self.edges))

    @property
    def cell_volumes(self) -> np.ndarray:
        """(B_x, B_y, B_z): each voxel's volume dx dy dz."""
        dx, dy, dz = (np.diff(e) for e in self.edges)
        return dx[:, None, None] * dy[None, :, None] * dz[None, None, :]


# Jitted: run eagerly, the vmapped DH chain dispatches op by op.
_position = jax.jit(kinematics.position)


def tip_position(robot, q, dtype=np.float64) -> np.ndarray:
    """The tip (..., 3) at configurations q (..., n), evaluated in ``dtype``, as float64; NaN rows stay NaN."""
    q = np.asarray(q, dtype=np.float64)
    finite = np.all(np.isfinite(q), axis=-1)
    with measures.precision(dtype):
        p = np.array(_position(robot, jnp.asarray(np.where(finite[..., None], q, 0.0), dtype)), dtype=np.float64)
    p[~finite] = np.nan
    return p


def tip_rho_z(robot, q, dtype=np.float64) -> np.ndarray:
    """(rho, z) of the tip at configurations q (..., n): (..., 2), NaN rows stay NaN."""
    p = tip_position(robot, q, dtype)
    return np.stack([np.hypot(p[..., 0], p[..., 1]), p[..., 2]], axis=-1)


def tip_xyz(robot, q) -> np.ndarray:
    """The tip (..., 3) at configurations q (..., n), float64; NaN rows stay NaN."""
    return tip_position(robot, q, np.float64)


# ------------------------------------------------------------------ HDF5
def _failure_scales() -> tuple[Array, ...]:
    """The scales of the joint, failure-set and failure axes of a map's arrays."""
    return (
        index_scale(
            "joint",
            "joint number (1-based), the last axis of argmax_q, (n,)",
            "n",
            lambda result: result.robot.n_joints,
            start=1,
        ),
        index_scale(
            "failure_set",
            "index of a failure set in failure_sets (itertools.combinations order), (C,)",
            "C",
            lambda result: len(result.failure_sets),
        ),
        index_scale("failure", "position of a joint within a failure set, (k,)", "k", lambda result: result.failures),
    )


def _check_min(result, arrays: dict) -> None:
    if not np.array_equal(arrays["sigmas"].min(axis=-1), arrays["max_k"], equal_nan=True):
        raise CorruptResultError("max_k is not the minimum of sigmas: the values were changed after they were computed")


def binned_layout(kind: str, cls: type, bins_key: str, bin_scales: tuple[Array, ...], dims: tuple[str, ...],
                  text: dict) -> Layout:  # fmt: skip
    """The field table of a binned map: its inputs (the bins' shape under ``bins_key``), the scales of the
    bin axes ``dims`` (``bin_scales``) and of the failure axes, and its arrays.

    ``text`` words the descriptions: ``bin`` (cell, voxel), ``shape`` (the bins' axes, "B_rho, B_z"),
    ``max_k`` (the whole description of max_k) and ``joints`` (which joints argmax_q holds).
    """
    shape = text["shape"]
    symbols = tuple(f"B_{axis}" for axis in dims)
    return Layout(
        kind,
        cls,
        inputs=(
            Input("task_dim", lambda result: result.robot.task_dim, field=None),
            FAILURES,
            Input("grid", lambda result: result.grid.describe(), read=grid_from_description),
            Input("grid_size", lambda result: result.grid.size, field=None),
            Input(bins_key, lambda result: list(result.bins), field=None),
            DTYPE,
            NAME,
            Input("k_opt"),
        ),
        arrays=(
            *bin_scales,
            *_failure_scales(),
            Array("max_k", text["max_k"], symbols, units=SIGMA, dims=dims),
            Array(
                "argmax_q",
                f"the configuration ({text['joints']}) attaining max_k, NaN where empty, ({shape}, n)",
                symbols + ("n",),
                units="rad",
                dims=dims + ("joint",),
            ),
            Array(
                "sigmas",
                f"^F sigma_m at argmax_q for every failure set F (last axis in failure_sets order), ({shape}, C)",
                symbols + ("C",),
                units=SIGMA,
                dims=dims + ("failure_set",),
            ),
            Array(
                "sigma_min",
                f"sigma_m of the intact Jacobian at argmax_q, ({shape})",
                symbols,
                units=SIGMA,
                dims=dims,
            ),
            Array(
                "reachable",
                f"some configuration found has its tip in the {text['bin']}, ({shape})",
                symbols,
                field=None,
                dims=dims,
            ),
            Array(
                "grid_max_k",
                f"max_k on the grid, before refinement, ({shape})",
                symbols,
                optional=True,
                units=SIGMA,
                dims=dims,
            ),
            Array(
                "coarse_max_k",
                f"max_k refined from the grid of half the resolution (the grid check), ({shape})",
                symbols,
                optional=True,
                units=SIGMA,
                dims=dims,
            ),
            Array(
                "failure_sets",
                "the C(n, k) failure sets, 0-based joint indices, in itertools.combinations order, (C, k)",
                ("C", "k"),
                value=lambda result: np.asarray(result.failure_sets, dtype=np.int64).reshape(-1, result.failures),
                field=None,
                dims=("failure_set", "failure"),
            ),
        ),
        sizes=lambda inputs: dict(zip(symbols, map(int, inputs[bins_key]))),
        matches=("grid", bins_key),
        check=_check_min,
    )


def _scale(name: str, description: str, symbol: str, value) -> Array:
    return Array(name, description, (symbol,), value=value, field=None if value else "", units=LENGTH, scale=True)


MAP_LAYOUT = binned_layout(
    "max_k_map",
    MaxKMap,
    "cells",
    (
        _scale("rho", "cell centres in rho, (B_rho,)", "B_rho", lambda result: result.centres[0]),
        _scale("z", "cell centres in z, (B_z,)", "B_z", lambda result: result.centres[1]),
        _scale("rho_edges", "cell edges in rho = sqrt(x^2 + y^2) on [0, R], (B_rho + 1,)", "B_rho+1", None),
        _scale("z_edges", "cell edges in z on [-R, R], (B_z + 1,)", "B_z+1", None),
    ),
    ("rho", "z"),
    dict(
        bin="cell",
        shape="B_rho, B_z",
        joints="all n joint angles; joint 1 held at 0",
        max_k="M_k(rho, z): the largest K_k = min_F sigma_min(^F J) over the configurations found whose tip lies in "
        "the cell, evaluated at argmax_q; NaN where none falls in the cell, (B_rho, B_z)",
    ),
)


def _voxel_scales() -> tuple[Array, ...]:
    out: list[Array] = []
    for i, axis in enumerate(AXES):
        out.append(
            _scale(
                axis,
                f"voxel centres in {axis} (base frame), (B_{axis},)",
                f"B_{axis}",
                lambda result, i=i: result.centres[i],
            )
        )
        out.append(_scale(f"{axis}_edges", f"voxel edges in {axis} on [-R, R], (B_{axis} + 1,)", f"B_{axis}+1", None))
    return tuple(out)


VOXELS_LAYOUT = binned_layout(
    "max_k_voxels",
    MaxKVoxels,
    "voxels",
    _voxel_scales(),
    AXES,
    dict(
        bin="voxel",
        shape="B_x, B_y, B_z",
        joints="all n joint angles",
        max_k="M_k(x, y, z): the largest K_k = min_F sigma_min(^F J) over the configurations found whose tip lies in "
        "the voxel, evaluated at argmax_q; NaN where none does, (B_x, B_y, B_z)",
    ),
)
