"""Spatial cross-sections (rho, z) as a result: :class:`SpatialFTWS` and its field table."""

from __future__ import annotations

import dataclasses

import numpy as np

from ftws.kernel.grid import JointGrid, grid_from_description
from ftws.kinematics.robots import DH
from ftws.results.fields import DTYPE, FAILURES, NAME, Array, Input, Layout


@dataclasses.dataclass
class SpatialFTWS:
    """Cross-sections (rho, z) of a spatial arm's workspaces on a ``bins`` = (B_rho, B_z) cell grid.

    Cells cover rho in [0, R], z in [-R, R] (``rho_edges``, ``z_edges``; R
    an upper bound of the reach).  ``reachable`` (B_rho, B_z): the intact
    arm reaches the cell (its grid points' cells, dilated like the others);
    ``tolerant`` (n, B_rho, B_z): it still does with joint j (row j - 1)
    locked at any grid angle; ``ftws``: with any one joint locked at any angle (the single-failure FTWS, = all of
    ``tolerant``).  ``critical`` (P, 2): (rho, z) points of the critical-value
    curves (end-effector positions of singular configurations).  All cell
    sets are bool arrays; edges and points in the robot's length unit.
    """

    robot: DH
    failures: int
    rho_edges: np.ndarray
    z_edges: np.ndarray
    reachable: np.ndarray
    tolerant: np.ndarray
    ftws: np.ndarray
    critical: np.ndarray
    grid: JointGrid
    phi_bins: int
    dilation: int
    dtype: str
    metadata: dict = dataclasses.field(default_factory=dict)
    name: str | None = None

    @property
    def bins(self) -> tuple[int, int]:
        return self.ftws.shape

    @property
    def cell(self) -> tuple[float, float]:
        """Cell size (d rho, d z)."""
        return float(self.rho_edges[1] - self.rho_edges[0]), float(self.z_edges[1] - self.z_edges[0])

    @property
    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell centres rho (B_rho,), z (B_z,)."""
        return 0.5 * (self.rho_edges[1:] + self.rho_edges[:-1]), 0.5 * (self.z_edges[1:] + self.z_edges[:-1])

    def volume(self, which: str = "ftws") -> float:
        """Volume of the solid of revolution of a cross-section: sum of 2 pi rho d rho d z over its cells."""
        cells = getattr(self, which)
        rho, _ = self.centres
        d_rho, d_z = self.cell
        return float(np.sum(cells * (2 * np.pi * rho * d_rho * d_z)[:, None]))

    @property
    def volume_fraction(self) -> float:
        """FTWS volume over the intact arm's reachable volume."""
        return self.volume("ftws") / self.volume("reachable")


LAYOUT = Layout(
    "spatial_ftws",
    SpatialFTWS,
    inputs=(
        FAILURES,
        Input("grid", lambda result: result.grid.describe(), read=grid_from_description),
        Input("grid_size", lambda result: result.grid.size, field=None),
        Input("bins", lambda result: list(result.bins), field=None),
        Input("phi_bins", read=int),
        Input("dilation", read=int),
        DTYPE,
        NAME,
    ),
    arrays=(
        Array("rho_edges", "cell edges in rho = sqrt(x^2 + y^2), (B_rho + 1,)", ("B_rho+1",)),
        Array("z_edges", "cell edges in z, (B_z + 1,)", ("B_z+1",)),
        Array("reachable", "the intact arm reaches the (rho, z) cell, (B_rho, B_z)", ("B_rho", "B_z")),
        Array(
            "tolerant",
            "the arm still reaches the cell with joint j (row j - 1) locked at any grid angle, (n, B_rho, B_z)",
            ("n", "B_rho", "B_z"),
        ),
        Array("ftws", "the single-failure FTWS: every row of tolerant, (B_rho, B_z)", ("B_rho", "B_z")),
        Array(
            "critical",
            "(rho, z) points of the critical-value curves (tips of singular configurations), (P, 2)",
            ("P", "2"),
            read=lambda values: values.reshape(-1, 2),
        ),
    ),
    sizes=lambda inputs: dict(zip(("B_rho", "B_z"), map(int, inputs["bins"]))),
    matches=("grid", "bins", "phi_bins", "dilation"),
)
