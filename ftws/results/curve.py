"""The max-K curve M_k(d) as a result: :class:`MaxKCurve`, what it says about tolerance, and its field table."""

from __future__ import annotations

import dataclasses

import numpy as np

from ftws.kernel import measures
from ftws.kernel.grid import JointGrid, grid_from_description
from ftws.kernel.joints import singular_failure_sets
from ftws.kinematics.robots import DH, Planar
from ftws.results.fields import DTYPE, FAILURES, NAME, Array, Input, Layout
from ftws.results.regions import write_regions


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
    radian; ``argmax_q`` (B, n) radians, length for a prismatic joint (NaN
    rows for empty bins), within the grid's ranges exactly, in any dtype;
    ``argmax_distance`` (B,), within its bin exactly (float32 rounding put
    back on the bound); ``critical_failure`` (B,)
    the row of ``failure_sets`` attaining K (-1 for an empty bin).  ``center`` the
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


def _failure_sets(result) -> np.ndarray:
    return np.asarray(result.failure_sets, dtype=np.int64).reshape(-1, result.failures)


LAYOUT = Layout(
    "max_k_curve",
    MaxKCurve,
    inputs=(
        Input("task_dim", lambda curve: curve.robot.task_dim, field=None),
        FAILURES,
        Input("grid", lambda curve: curve.grid.describe(), read=grid_from_description),
        Input("grid_size", lambda curve: curve.grid.size, field=None),
        Input("bins", field=None),
        DTYPE,
        NAME,
        Input("k_opt"),
        Input(
            "center",
            lambda curve: None if curve.center is None else np.asarray(curve.center).tolist(),
            read=lambda value: np.asarray(value, np.float64),
            optional=True,
            omit_none=True,
        ),
    ),
    arrays=(
        Array(
            "bin_edges",
            "edges of the distance bins on [0, reach] (reach + |center| with a center), (B + 1,)",
            ("B+1",),
        ),
        Array("distance", "bin centres d, (B,)", ("B",), field=None),
        Array(
            "max_k",
            "M_k(d): the largest K_k = min_F sigma_min(^F J) over the grid points in the bin; NaN "
            "where the bin holds no grid point, (B,)",
            ("B",),
        ),
        Array("argmax_q", "the configuration (all n joint angles, rad) attaining max_k, (B, n)", ("B", "n")),
        Array("argmax_distance", "|p| at argmax_q, inside its bin, (B,)", ("B",)),
        Array(
            "sigmas",
            "^F sigma_m at argmax_q for every failure set F (columns in failure_sets order), (B, C)",
            ("B", "C"),
        ),
        Array(
            "failure_sets",
            "the C(n, k) failure sets, 0-based joint indices, in itertools.combinations order, (C, k)",
            ("C", "k"),
            value=_failure_sets,
            field=None,
        ),
        Array(
            "critical_failure",
            "index into failure_sets of the set attaining K at argmax_q; -1 for empty bins, (B,)",
            ("B",),
            field=None,
        ),
    ),
    sizes=lambda inputs: {"B": int(inputs["bins"])},
    matches=("grid", "bins", "center"),
    extra=write_regions,  # W(K_opt), W(0.9 K_opt) under /ft_regions, when K_opt is known
)
