"""The critical-value set of an arm as a result: :class:`SingularImage`."""

from __future__ import annotations

import dataclasses

import numpy as np

from ftws.kernel.grid import JointGrid


@dataclasses.dataclass
class SingularImage:
    """Points of the critical-value set (end-effector positions of singular configurations), found numerically.

    ``points`` are cross-section coordinates of end-effector positions in
    singular configurations: ``(P, 1)`` distances |p| for a planar arm,
    ``(P, 2)`` (rho, z) for a spatial one; ``q`` the configurations (P, n)
    and ``sigma_min`` the smallest singular value of J there after the
    refinement (all below ``tolerance``).  ``grid_sigma`` is the per-cell
    smallest sigma_min on the grid over the ``bins`` cells of the
    cross-section with extents ``bounds`` (``+inf`` for cells no grid point
    reached).
    """

    robot: object
    points: np.ndarray
    q: np.ndarray
    sigma_min: np.ndarray
    grid_sigma: np.ndarray
    bins: tuple
    bounds: tuple
    grid: JointGrid
    tolerance: float
    dtype: str
    metadata: dict = dataclasses.field(default_factory=dict)
    name: str | None = None

    @property
    def radii(self) -> np.ndarray:
        """Distinct critical radii found (planar arms), sorted, merged within ``tolerance``."""
        if self.points.shape[1] != 1:
            raise ValueError("radii are defined for planar arms; a spatial arm's image is points (rho, z)")
        values = np.sort(self.points[:, 0])
        if values.size == 0:
            return values
        keep = np.concatenate([[True], np.diff(values) > max(self.tolerance, 1e-9 * self.bounds[0][1])])
        return values[keep]
