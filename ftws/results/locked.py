"""The locked-joint FTWS of a planar arm as a result: :class:`LockedJointFTWS` and its field table."""

from __future__ import annotations

import dataclasses

import numpy as np

from ftws.kernel import measures
from ftws.kinematics.robots import Planar
from ftws.results.fields import DTYPE, FAILURES, NAME, Array, Input, Layout


@dataclasses.dataclass
class LockedJointFTWS:
    """The k-fault-tolerant workspace of a planar arm: a union of annuli.

    ``annuli`` (P, 2): each piece (r_in, r_out), r_in <= r_out, boundaries
    snapped onto critical or closure values; r_in = r_out is a single circle
    (no area); r_in = 0 is a disk (0 is then its centre, not a boundary).
    ``raw_annuli`` the same pieces as the grid gave them, before snapping;
    ``boundary_kind`` (P, 2) what each boundary was snapped to: "critical"
    (a critical value of the intact arm), "closure" (see the module doc),
    "centre" (a disk's r_in = 0) or "grid" (nothing within ``snap_tol``, a
    dict of the window per kind: left as the grid gave it).
    ``critical_radii`` the closed-form critical values, ``closure_values``
    the closure values that are not critical values.

    ``radii`` (R,) the radii sampled and ``margin`` (C, R) per failure set F
    (``failure_sets`` order) the smallest signed margin over the lock-angle
    grid: >= 0 where every lock of F leaves the radius reachable.
    ``binding_locks`` (C, R, k) the lock angles (rad, in F's joint order)
    attaining it.  The FTWS is where min over F of ``margin`` >= 0.
    """

    robot: Planar
    failures: int
    annuli: np.ndarray
    raw_annuli: np.ndarray
    boundary_kind: np.ndarray
    critical_radii: np.ndarray
    closure_values: np.ndarray
    radii: np.ndarray
    margin: np.ndarray
    binding_locks: np.ndarray
    lock_resolution: int
    snap_tol: dict
    dtype: str
    metadata: dict = dataclasses.field(default_factory=dict)
    name: str | None = None

    @property
    def failure_sets(self) -> tuple[tuple[int, ...], ...]:
        return measures.failure_sets(self.robot.n_joints, self.failures)

    @property
    def reach(self) -> float:
        return self.robot.reach()

    @property
    def workspace(self) -> tuple[float, float]:
        """The intact arm's annulus (r_min, r_max)."""
        a = np.asarray(self.robot.lengths, dtype=np.float64)
        return max(0.0, 2 * a.max() - a.sum()), float(a.sum())

    @property
    def pieces(self) -> int:
        return int(self.annuli.shape[0])

    @property
    def area(self) -> float:
        """pi sum (r_out^2 - r_in^2)."""
        return float(np.pi * np.sum(self.annuli[:, 1] ** 2 - self.annuli[:, 0] ** 2))

    @property
    def area_fraction(self) -> float:
        """FTWS area over the area of the full reach disk."""
        return self.area / (np.pi * self.reach**2)

    @property
    def has_area(self) -> bool:
        return bool(np.any(self.annuli[:, 1] > self.annuli[:, 0]))

    @property
    def boundary_radii(self) -> np.ndarray:
        """Distinct boundary radii of the FTWS (a disk's centre r = 0 excluded)."""
        values = self.annuli.ravel()
        centre = np.zeros_like(self.annuli, dtype=bool)
        centre[:, 0] = self.annuli[:, 0] == 0
        return np.unique(values[~centre.ravel()])

    @property
    def snapped(self) -> np.ndarray:
        """(P, 2) whether each boundary sits on an exact value (critical, closure or a disk's centre)."""
        return self.boundary_kind != "grid"

    @property
    def snap_distance(self) -> float:
        """Largest move of a boundary onto its critical value (0 when there is none)."""
        moved = np.abs(self.annuli - self.raw_annuli)[self.snapped]
        return float(moved.max()) if moved.size else 0.0

    @property
    def binding_failure(self) -> np.ndarray:
        """Per sampled radius, the index into ``failure_sets`` of the set with the smallest margin."""
        return np.argmin(self.margin, axis=0)

    def contains(self, r) -> np.ndarray:
        """Whether distances ``r`` lie in the FTWS (by its snapped annuli)."""
        r = np.asarray(r, dtype=np.float64)
        lo, hi = self.annuli[:, 0], self.annuli[:, 1]
        return np.any((r[..., None] >= lo) & (r[..., None] <= hi), axis=-1)

    def describe(self) -> str:
        if not self.pieces:
            return "empty"
        parts = []
        for lo, hi in self.annuli:
            if lo == hi:
                parts.append(f"circle r = {lo:.6g}")
            elif lo == 0:
                parts.append(f"disk r <= {hi:.6g}")
            else:
                parts.append(f"annulus {lo:.6g} <= r <= {hi:.6g}")
        return ", ".join(parts)


def _pairs(values: np.ndarray) -> np.ndarray:
    return values.reshape(-1, 2)


LAYOUT = Layout(
    "locked_joint_ftws",
    LockedJointFTWS,
    inputs=(FAILURES, Input("lock_resolution", read=int), Input("snap_tol", read=dict), DTYPE, NAME),
    arrays=(
        Array(
            "annuli",
            "the FTWS: pieces (r_in, r_out) of |p|, boundaries snapped onto critical or closure values; "
            "r_in = r_out a single circle, r_in = 0 a disk, (P, 2)",
            ("P", "2"),
            read=_pairs,
        ),
        Array("raw_annuli", "the same pieces as the lock grid gave them, (P, 2)", ("P", "2"), read=_pairs),
        Array(
            "boundary_kind",
            "what each boundary sits on: critical (|a_1 +- ... +- a_n|), closure (a run of links "
            "closing), centre (a disk's r = 0) or grid (nothing near: left as found), (P, 2)",
            ("P", "2"),
            value=lambda result: np.asarray(result.boundary_kind, dtype="S8"),
            read=lambda values: _pairs(values.astype(str)),
        ),
        Array(
            "critical_radii",
            "critical values of the intact arm, the circles |a_1 +- ... +- a_n|, sorted",
            ("V",),
        ),
        Array(
            "closure_values",
            "closure values that are not critical values (possible boundaries for k >= 2), sorted",
            ("W",),
        ),
        Array("radii", "the distances |p| sampled, (R,)", ("R",)),
        Array(
            "margin",
            "per failure set, the smallest signed reach margin over the lock grid: >= 0 where every "
            "lock leaves the distance reachable, (C, R)",
            ("C", "R"),
        ),
        Array(
            "binding_locks",
            "the lock angles (rad, in the set's joint order) attaining the margin, (C, R, k)",
            ("C", "R", "k"),
        ),
        Array(
            "failure_sets",
            "the C(n, k) failure sets, 0-based joint indices, (C, k)",
            ("C", "k"),
            value=lambda result: np.asarray(result.failure_sets, dtype=np.int64).reshape(-1, result.failures),
            field=None,
        ),
    ),
    matches=("lock_resolution",),
)
