"""The result of a platform's pose-workspace map: :class:`PlatformMap`, its HDF5 codec and its summary.

A platform is not a serial arm (no joints, no kinematic description), so this
kind writes and reads its own groups instead of a :class:`ftws.results.fields.Layout`;
the digest, checksums and request check of every result file still apply
(:mod:`ftws.io.hdf5`).
"""

from __future__ import annotations

import dataclasses
import functools

import h5py
import numpy as np

from ftws.designs.bounds import optimal_relative_manipulability
from ftws.io import hdf5
from ftws.io.hdf5 import read_attrs, write_attrs, write_dataset
from ftws.kernel import measures
from ftws.kernel.grid import JointGrid, grid_from_description
from ftws.kernel.measures import failure_label
from ftws.platforms.model import AXES, RANK_RHO, StewartPlatform, as_pose, tilt_matrix

WORKSPACES = ("position", "orientation", "total-orientation")
UNITS = ("length unit of the platform",) * 3 + ("rad",) * 3
M_UNIT = "unit of M (rows [u, (R b) x u / length_scale]: unitless)"


def write_scales(root: h5py.Group, scales: dict) -> dict:
    """Dimension scales ``{name: (values, description, units)}``: datasets that name an axis (netCDF-like
    readers, xarray with h5netcdf, see every array with named dimensions)."""
    out = {}
    for label, (values, description, units) in scales.items():
        ds = write_dataset(root, label, values, description)
        if units is not None:
            ds.attrs["units"] = units
        ds.make_scale(label)
        out[label] = ds
    return out


def write_labelled(root: h5py.Group, scales: dict, name, data, description, units, dims) -> h5py.Dataset:
    """A dataset whose axes are the named ``dims`` (keys of ``scales``), with ``units`` when given."""
    ds = write_dataset(root, name, data, description)
    if units is not None:
        ds.attrs["units"] = units
    for axis, label in enumerate(dims):
        ds.dims[axis].attach_scale(scales[label])
        ds.dims[axis].label = label
    return ds


@dataclasses.dataclass(frozen=True)
class PlatformRegion:
    """W(tau): the cells whose worst case ``measure`` ("rho" or "k") is >= ``tau``; ``mask`` (cells, bool),
    ``volume`` (the cells' volume: length^3 over positions, rad^3 over orientations) and ``fraction`` (of the
    reachable cells' volume; NaN when nothing is reachable)."""

    measure: str
    tau: float
    mask: np.ndarray
    volume: float
    fraction: float


@dataclasses.dataclass
class PlatformMap:
    """A platform's fault tolerance per cell of its pose workspace, the worst case over each cell's set of poses.

    ``workspace``: ``"position"`` (cells over (x, y, z) at one orientation:
    the constant-orientation workspace), ``"orientation"`` (cells over
    (roll, pitch, yaw) at one position) or ``"total-orientation"`` (cells
    over (x, y, z), each with the set of orientations ``grid`` samples: the
    positions reachable at every orientation of the set; :meth:`orientations`
    lists them).  ``cone`` = (alpha, (sigma_lo, sigma_hi), (roll, pitch,
    yaw) of R_0) when that set is a tilt cone, whose grid's last three
    coordinates are then (tilt, azimuth, torsion) (:func:`ftws.platform_map`);
    None for a roll-pitch-yaw box.  ``grid`` is the
    :class:`ftws.JointGrid` over the six pose coordinates [x, y, z, roll,
    pitch, yaw] (a "joint" per coordinate) whose points were evaluated:
    the cell centres of the ``binned`` axes (3 of the 6) times the samples of
    the others.  ``edges`` (3 arrays, B_a + 1 each) bound the cells.

    Per cell, for the C = C(n, k) sets of ``failures`` = k struts lost:
    ``reachable`` (bool) every pose of the cell's set has all struts within
    their strokes and on their home side (:meth:`StewartPlatform.within_strokes`);
    ``reachable_any`` some pose has; ``k_worst`` the smallest
    K_k over the set (NaN where not ``reachable``), attained at
    ``worst_pose`` (..., 6), where ``sigmas`` (..., C) are the reduced
    sigma_6 (``k_worst`` their minimum) and ``critical_failure`` indexes
    the set attaining it; ``k_best`` the largest K_k over the reachable
    poses of the set (at ``best_pose``; NaN where none is reachable);
    ``rho_worst`` / ``rho_best`` the smallest / largest over the set of the
    worst-case relative manipulability min_F ^F rho.  K in the unit of M
    (unitless with ``length_scale`` L), rho unitless.  ``bound`` is
    :func:`ftws.optimal_relative_manipulability` (n, 6, k).
    """

    platform: StewartPlatform
    failures: int
    workspace: str
    grid: JointGrid
    binned: tuple[int, ...]
    edges: tuple[np.ndarray, ...]
    reachable: np.ndarray
    reachable_any: np.ndarray
    k_worst: np.ndarray
    k_best: np.ndarray
    rho_worst: np.ndarray
    rho_best: np.ndarray
    worst_pose: np.ndarray
    best_pose: np.ndarray
    sigmas: np.ndarray
    dtype: str
    metadata: dict = dataclasses.field(default_factory=dict)
    name: str | None = None
    cone: tuple | None = None

    def orientations(self) -> np.ndarray:
        """(S, 3, 3): the orientations each cell's set holds (one for a position map), in grid order.

        Of a tilt cone (``cone`` = (alpha, (torsion lo, hi), centre roll-pitch-yaw)) the rotations
        :func:`ftws.platforms.model.tilt_matrix` of the sampled (tilt, azimuth, torsion); else those of
        the sampled roll, pitch, yaw.  An orientation map's cells are its orientations: all of them.
        """
        axes = [self.grid.axis(a) for a in (3, 4, 5)]
        a, b, c = (x.ravel() for x in np.meshgrid(*axes, indexing="ij"))
        if self.cone is None:
            return as_pose(np.stack([np.zeros_like(a)] * 3 + [a, b, c], axis=-1))[1]
        centre = as_pose(np.concatenate([np.zeros(3), self.cone[2]]))[1]
        return tilt_matrix(a, b, c, centre)

    @property
    def bins(self) -> tuple[int, ...]:
        return tuple(self.k_worst.shape)

    @property
    def axes(self) -> tuple[str, ...]:
        """The names of the binned axes: ("x", "y", "z") or ("roll", "pitch", "yaw")."""
        return tuple(AXES[a] for a in self.binned)

    @property
    def centres(self) -> tuple[np.ndarray, ...]:
        return tuple(0.5 * (e[1:] + e[:-1]) for e in self.edges)

    @property
    def failure_sets(self) -> tuple[tuple[int, ...], ...]:
        return measures.failure_sets(self.platform.n_struts, self.failures)

    @property
    def critical_failure(self) -> np.ndarray:
        """Index into ``failure_sets`` of the set attaining ``k_worst`` per cell (-1 where not reachable)."""
        out = np.full(self.bins, -1)
        out[self.reachable] = np.argmin(self.sigmas[self.reachable], axis=-1)
        return out

    @property
    def cell_volumes(self) -> np.ndarray:
        d = [np.diff(e) for e in self.edges]
        return d[0][:, None, None] * d[1][None, :, None] * d[2][None, None, :]

    @property
    def bound(self) -> float:
        """The best worst-case relative manipulability any n-strut platform keeps after k failures (1 for k = 0)."""
        if self.failures == 0:
            return 1.0
        return optimal_relative_manipulability(self.platform.n_struts, 6, self.failures)

    def region(self, tau: float, measure: str = "rho") -> PlatformRegion:
        """W(tau): the reachable cells whose worst case ``measure`` ("rho": min_F ^F rho, "k": K_k) is >= tau."""
        if measure not in ("rho", "k"):
            raise ValueError(f"measure must be 'rho' or 'k', got {measure!r}")
        if isinstance(tau, bool) or not isinstance(tau, (int, float, np.floating)) or not np.isfinite(tau):
            raise ValueError(f"tau must be a finite number, got {tau!r}")
        values = self.rho_worst if measure == "rho" else self.k_worst
        mask = self.reachable & (np.where(self.reachable, values, -np.inf) >= tau)
        volumes = self.cell_volumes
        total = float(volumes[self.reachable].sum())
        volume = float(volumes[mask].sum())
        return PlatformRegion(measure, float(tau), mask, volume, volume / total if total > 0 else float("nan"))

    def keeps_rank(self) -> PlatformRegion:
        """The reachable cells where rank 6 survives any k strut failures: min_F ^F rho >= RANK_RHO (1e-3)."""
        return self.region(RANK_RHO, "rho")


# ------------------------------------------------------------------ summary
def platform_summary(result: PlatformMap) -> list[tuple[str, str]]:
    """What the map holds, the reachable volume, the best worst-case K and rho and where, W(0.5) and W(0.9 bound)."""
    unit = "rad^3" if result.workspace == "orientation" else "length^3"
    bins = "x".join(str(b) for b in result.bins)
    lines = [
        ("workspace", f"{result.workspace}: {bins} cells over ({', '.join(result.axes)}), {result.grid.size:,} poses"),
        (
            "failures",
            f"k = {result.failures} of {result.platform.n_struts} struts, {len(result.failure_sets)} sets"
            if result.failures
            else f"none (k = 0: the intact {result.platform.n_struts}-strut platform)",
        ),
    ]
    if result.cone is not None:
        alpha, (lo, hi), _ = result.cone
        lines.append(("orientations", f"tilt cone: tilt <= {np.degrees(alpha):.4g} deg about any horizontal axis, "
                      f"torsion {np.degrees(lo):.4g} .. {np.degrees(hi):.4g} deg, {len(result.orientations())} "
                      "samples"))  # fmt: skip
    if not result.reachable.any():
        return lines + [("reachable", "no cell: every pose is outside the strokes")]
    volumes = result.cell_volumes
    lines.append(
        ("reachable", f"{int(result.reachable.sum())} cells, volume {volumes[result.reachable].sum():.4g} {unit}")
    )
    index = np.unravel_index(int(np.nanargmax(result.k_worst)), result.bins)
    pose = result.worst_pose[index]
    if result.failures == 0:
        # No failure: K_0 is the intact M's sigma_6, and rho is 1 wherever M has rank 6.
        lines.append(("max sigma_6", f"{result.k_worst[index]:.6g} (the intact M's, no strut failure) at pose "
                      f"{np.round(pose, 4).tolist()}"))  # fmt: skip
        rank = result.keeps_rank()
        lines.append(("rank 6", f"{100 * rank.fraction:.3g}% of the reachable volume"))
        for tau in (0.1, 0.5 * float(np.nanmax(result.k_worst))):
            w = result.region(tau, "k")
            lines.append((f"W(sigma_6 {tau:.3g})", f"{int(w.mask.sum())} cells, volume {w.volume:.4g} {unit} "
                          f"({100 * w.fraction:.3g}% of the reachable)"))  # fmt: skip
        return lines
    failed = failure_label(result.failure_sets[result.critical_failure[index]]).replace("F = ", "struts ")
    lines.append(("max K_k", f"{result.k_worst[index]:.6g} at pose {np.round(pose, 4).tolist()}, critical {failed}"))
    lines.append(("max rho", f"{np.nanmax(result.rho_worst):.6g} (the bound for n = {result.platform.n_struts}, "
                  f"k = {result.failures}: {result.bound:.6g})"))  # fmt: skip
    rank = result.keeps_rank()
    lines.append(("rank 6 kept", f"after any {result.failures}: {100 * rank.fraction:.3g}% of the reachable volume"))
    for tau in (0.5, 0.9 * result.bound):
        w = result.region(tau)
        lines.append(
            (
                f"W(rho {tau:.3g})",
                f"{int(w.mask.sum())} cells, volume {w.volume:.4g} {unit} ({100 * w.fraction:.3g}% of the reachable)",
            )
        )
    return lines


# ------------------------------------------------------------------ HDF5
def _to_h5(result: PlatformMap, root: h5py.Group) -> None:
    write_attrs(
        root.create_group("inputs"),
        {
            "platform": result.platform.describe(),
            "robot_type": "StewartPlatform",
            "n_struts": result.platform.n_struts,
            "failures": result.failures,
            "workspace": result.workspace,
            "grid": result.grid.describe(),
            "grid_size": result.grid.size,
            "binned": list(result.binned),
            "cells": list(result.bins),
            "dtype": result.dtype,
            "name": result.name,
            "pose_coordinates": "x, y, z (base frame), roll, pitch, yaw (rad, R = Rz(yaw) Ry(pitch) Rx(roll))",
            **(
                {}
                if result.cone is None
                else {
                    "cone": {"tilt": result.cone[0], "torsion": list(result.cone[1]), "centre": list(result.cone[2])},
                    "grid_coordinates": "x, y, z, then the cone's tilt, azimuth, torsion (rad, R = Rz(azimuth) "
                    "Ry(tilt) Rz(torsion - azimuth) R_centre)",
                }
            ),
        },
    )
    scales: dict = {}
    for axis, centres, edges in zip(result.binned, result.centres, result.edges):
        label, unit = AXES[axis], UNITS[axis]
        scales[label] = (centres, f"cell centres in {label}, (B_{label},)", unit)
        scales[f"{label}_edges"] = (edges, f"cell edges in {label}, (B_{label} + 1,)", unit)
    c = len(result.failure_sets)
    scales["coordinate"] = (np.arange(6), "pose coordinate: x, y, z, roll, pitch, yaw, (6,)", None)
    scales["failure_set"] = (np.arange(c), "index of a failure set in failure_sets, (C,)", None)
    scales["failure"] = (np.arange(result.failures), "position of a strut within a failure set, (k,)", None)
    h5 = write_scales(root, scales)
    put = functools.partial(write_labelled, root, h5)
    dims = result.axes
    shape = ", ".join(f"B_{a}" for a in dims)
    put("reachable", result.reachable, f"every pose of the cell's set within the strokes, ({shape})", None, dims)
    put("reachable_any", result.reachable_any, f"some pose of the cell's set within the strokes, ({shape})", None,
        dims)  # fmt: skip
    worst = "NaN where not reachable"
    put("k_worst", result.k_worst, f"min over the cell's poses of K_k (min over F of sigma_6 of ^F M); {worst}, "
        f"({shape})", M_UNIT, dims)  # fmt: skip
    put("k_best", result.k_best, f"max over the cell's reachable poses of K_k; NaN where none, ({shape})", M_UNIT, dims)
    put("rho_worst", result.rho_worst, f"min over the cell's poses of min_F ^F rho; {worst}, ({shape})", None, dims)
    put("rho_best", result.rho_best, f"max over the cell's reachable poses of min_F ^F rho, ({shape})", None, dims)
    put("worst_pose", result.worst_pose, f"the pose attaining k_worst, ({shape}, 6)", None, dims + ("coordinate",))
    put("best_pose", result.best_pose, f"the pose attaining k_best, ({shape}, 6)", None, dims + ("coordinate",))
    put("sigmas", result.sigmas, f"^F sigma_6 at worst_pose per failure set (k_worst their minimum), ({shape}, C)",
        M_UNIT, dims + ("failure_set",))  # fmt: skip
    put("failure_sets", np.asarray(result.failure_sets, dtype=np.int64).reshape(c, result.failures),
        "the C(n, k) failure sets, 0-based strut indices, itertools.combinations order, (C, k)", None,
        ("failure_set", "failure"))  # fmt: skip


def _from_h5(root: h5py.Group, metadata: dict) -> PlatformMap:
    inputs = read_attrs(root["inputs"])

    def array(name):
        return np.asarray(root[name][()])

    binned = tuple(int(a) for a in inputs["binned"])
    fields = {name: array(name) for name in ("k_worst", "k_best", "rho_worst", "rho_best", "sigmas")}
    if not np.array_equal(np.where(array("reachable"), fields["sigmas"].min(axis=-1), np.nan), fields["k_worst"],
                          equal_nan=True):  # fmt: skip
        raise hdf5.CorruptResultError(
            "k_worst is not the minimum of sigmas: the values were changed after they were computed"
        )
    return PlatformMap(
        platform=StewartPlatform.from_description(inputs["platform"], name=inputs["name"]),
        failures=int(inputs["failures"]),
        workspace=str(inputs["workspace"]),
        grid=grid_from_description(inputs["grid"]),
        binned=binned,
        edges=tuple(array(f"{AXES[a]}_edges") for a in binned),
        reachable=array("reachable"),
        reachable_any=array("reachable_any"),
        worst_pose=array("worst_pose"),
        best_pose=array("best_pose"),
        dtype=str(inputs["dtype"]),
        metadata=metadata,
        name=inputs["name"],
        cone=_cone_of(inputs.get("cone")),
        **fields,
    )


def _cone_of(stored) -> tuple | None:
    if stored is None:
        return None
    return (float(stored["tilt"]), tuple(map(float, stored["torsion"])), tuple(map(float, stored["centre"])))


RESULT_KIND = hdf5.ResultKind("platform_map", PlatformMap, _to_h5, _from_h5, summary=platform_summary)
