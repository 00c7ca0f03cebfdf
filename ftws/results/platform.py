"""The result of a platform's pose-workspace map: :class:`PlatformMap`, its field table and its summary.

A platform is not a serial arm (no joints, no kinematic description): its
:class:`ftws.results.fields.Layout` stores it by :data:`PLATFORM`
(``inputs.platform``, its description), and its datasets are named by its
workspace: the cell centres and edges of the binned axes (``x``, ``x_edges``,
...  or ``roll``, ``roll_edges``, ...) are dimension scales, and every
per-cell array names them as its dimensions.  The one reader and writer
(:mod:`ftws.results.fields`) checks the shapes, the inputs against the stored
request and ``k_worst`` against ``sigmas``, as for every kind.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ftws.designs.bounds import optimal_relative_manipulability
from ftws.io.hdf5 import CorruptResultError
from ftws.kernel import measures
from ftws.kernel.grid import JointGrid, grid_from_description
from ftws.kernel.measures import failure_label
from ftws.platforms.model import AXES, RANK_RHO, StewartPlatform, as_pose, tilt_matrix
from ftws.results.fields import DTYPE, FAILURES, NAME, Array, Input, Layout, Machine, index_scale

WORKSPACES = ("position", "orientation", "total-orientation")
UNITS = ("length unit of the platform",) * 3 + ("rad",) * 3
M_UNIT = "unit of M (rows [u, (R b) x u / length_scale]: unitless)"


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
PLATFORM = Machine(
    "platform",
    attrs=lambda gsp: {"platform": gsp.describe(), "robot_type": "StewartPlatform", "n_struts": gsp.n_struts},
    read=lambda inputs: StewartPlatform.from_description(inputs["platform"], name=inputs["name"]),
    sizes=lambda gsp: {"n": gsp.n_struts},
    coordinates=lambda gsp: 6,
    description="platform",
    describe=lambda gsp: gsp.describe(),
)
POSE_COORDINATES = "x, y, z (base frame), roll, pitch, yaw (rad, R = Rz(yaw) Ry(pitch) Rx(roll))"
CONE_COORDINATES = (
    "x, y, z, then the cone's tilt, azimuth, torsion (rad, R = Rz(azimuth) Ry(tilt) Rz(torsion - azimuth) R_centre)"
)


def _cone_input(cone) -> dict | None:
    return None if cone is None else {"tilt": cone[0], "torsion": list(cone[1]), "centre": list(cone[2])}


def _cone_of(stored) -> tuple | None:
    if stored is None:
        return None
    return (float(stored["tilt"]), tuple(map(float, stored["torsion"])), tuple(map(float, stored["centre"])))


def _axis_arrays(i: int, axis: int) -> tuple[Array, Array]:
    """The dimension scales of binned axis ``axis`` (the i-th): its cell centres and its cell edges."""
    label, unit = AXES[axis], UNITS[axis]
    return (
        Array(
            label,
            f"cell centres in {label}, (B_{label},)",
            (f"B_{label}",),
            value=lambda result: result.centres[i],
            field=None,
            units=unit,
            scale=True,
        ),  # fmt: skip
        Array(
            f"{label}_edges",
            f"cell edges in {label}, (B_{label} + 1,)",
            (f"B_{label}+1",),
            value=lambda result: result.edges[i],
            field=None,
            units=unit,
            scale=True,
        ),  # fmt: skip
    )


def _arrays(inputs: dict) -> tuple[Array, ...]:
    """The datasets of a map whose binned axes ``inputs["binned"]`` name its dimensions."""
    dims = tuple(AXES[int(a)] for a in inputs["binned"])
    cells = tuple(f"B_{a}" for a in dims)
    shape = ", ".join(cells)
    worst = "NaN where not reachable"
    scales = tuple(array for i, axis in enumerate(inputs["binned"]) for array in _axis_arrays(i, int(axis)))
    return scales + (
        index_scale("coordinate", "pose coordinate: x, y, z, roll, pitch, yaw, (6,)", "6", lambda result: 6),
        index_scale(
            "failure_set", "index of a failure set in failure_sets, (C,)", "C", lambda result: len(result.failure_sets)
        ),
        index_scale("failure", "position of a strut within a failure set, (k,)", "k", lambda result: result.failures),
        Array("reachable", f"every pose of the cell's set within the strokes, ({shape})", cells, dims=dims),
        Array("reachable_any", f"some pose of the cell's set within the strokes, ({shape})", cells, dims=dims),
        Array(
            "k_worst",
            f"min over the cell's poses of K_k (min over F of sigma_6 of ^F M); {worst}, ({shape})",
            cells,
            units=M_UNIT,
            dims=dims,
        ),  # fmt: skip
        Array(
            "k_best",
            f"max over the cell's reachable poses of K_k; NaN where none, ({shape})",
            cells,
            units=M_UNIT,
            dims=dims,
        ),  # fmt: skip
        Array("rho_worst", f"min over the cell's poses of min_F ^F rho; {worst}, ({shape})", cells, dims=dims),
        Array("rho_best", f"max over the cell's reachable poses of min_F ^F rho, ({shape})", cells, dims=dims),
        Array(
            "worst_pose", f"the pose attaining k_worst, ({shape}, 6)", cells + ("6",), dims=dims + ("coordinate",)
        ),  # fmt: skip
        Array("best_pose", f"the pose attaining k_best, ({shape}, 6)", cells + ("6",), dims=dims + ("coordinate",)),
        Array(
            "sigmas",
            f"^F sigma_6 at worst_pose per failure set (k_worst their minimum), ({shape}, C)",
            cells + ("C",),
            units=M_UNIT,
            dims=dims + ("failure_set",),
        ),  # fmt: skip
        Array(
            "failure_sets",
            "the C(n, k) failure sets, 0-based strut indices, itertools.combinations order, (C, k)",
            ("C", "k"),
            value=lambda result: np.asarray(result.failure_sets, dtype=np.int64).reshape(
                len(result.failure_sets), result.failures
            ),
            field=None,
            dims=("failure_set", "failure"),
        ),  # fmt: skip
    )


def _edges(arrays: dict, inputs: dict) -> dict:
    return {"edges": tuple(arrays[f"{AXES[int(a)]}_edges"] for a in inputs["binned"])}


def _check(result: PlatformMap, arrays: dict) -> None:
    if not np.array_equal(np.where(result.reachable, result.sigmas.min(axis=-1), np.nan), result.k_worst,
                          equal_nan=True):  # fmt: skip
        raise CorruptResultError(
            "k_worst is not the minimum of sigmas: the values were changed after they were computed"
        )


LAYOUT = Layout(
    "platform_map",
    PlatformMap,
    inputs=(
        FAILURES,
        Input("workspace", read=str),
        Input("grid", lambda result: result.grid.describe(), read=grid_from_description),
        Input("grid_size", lambda result: result.grid.size, field=None),
        Input("binned", lambda result: list(result.binned), read=lambda value: tuple(int(a) for a in value)),
        Input("cells", lambda result: list(result.bins), field=None),
        DTYPE,
        NAME,
        Input("pose_coordinates", lambda result: POSE_COORDINATES, field=None),
        Input("cone", lambda result: _cone_input(result.cone), read=_cone_of, optional=True, omit_none=True),
        Input(
            "grid_coordinates",
            lambda result: None if result.cone is None else CONE_COORDINATES,
            field=None,
            omit_none=True,
        ),  # fmt: skip
    ),
    arrays=_arrays,
    sizes=lambda inputs: {f"B_{AXES[int(a)]}": int(c) for a, c in zip(inputs["binned"], inputs["cells"])},
    matches=("workspace", "grid"),
    check=_check,
    machine=PLATFORM,
    collect=_edges,
)
