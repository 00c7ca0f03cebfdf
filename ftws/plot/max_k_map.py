"""Figures of max-K maps: the (rho, z) heat map with the tau contour and overlays; voxel maps as slices and in 3-D."""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from ftws.plot.style import STYLE, k_unit, length_unit, new_figure, result_label, save_figure
from ftws.results.binned import MaxKMap, MaxKVoxels
from ftws.results.critical import SingularImage
from ftws.results.spatial import SpatialFTWS
from ftws.validation import InvalidType, finite_number


def _critical_points(critical) -> np.ndarray:
    """(P, 2) (rho, z) points of the critical-value curves from a SingularImage, a SpatialFTWS or an array."""
    if isinstance(critical, SpatialFTWS):
        points = critical.critical
    elif isinstance(critical, SingularImage):
        points = critical.points
    else:
        points = np.asarray(critical, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise InvalidType(
            "critical",
            critical,
            "{name} must be a SingularImage or SpatialFTWS of a spatial arm, or (P, 2) (rho, z) points, got {value}",
        )
    return points


def plot_max_k_map(
    result: MaxKMap,
    path=None,
    ax=None,
    *,
    threshold: float | None = None,
    section: SpatialFTWS | None = None,
    critical=None,
) -> Figure:
    """M_k(rho, z) as a heat map over the (rho, z) cross-section: returns the matplotlib Figure.

    Axes rho = sqrt(x^2 + y^2) and z in the robot's length unit (m for a
    catalog arm in metres; equal scales), a colour bar of K (that unit per
    radian); cells no grid point reaches are left blank.  With ``threshold`` (tau > 0, length per
    radian) the contour M_k = tau is drawn: inside it, some configuration
    placing the tip there keeps K >= tau.  The best cell is circled.

    Overlays, where they exist: ``section`` a :func:`ftws.spatial_ftws`
    result of the same arm, whose single-failure FTWS boundary (the cells
    still reached with any one joint locked at any angle) is drawn dashed;
    ``critical`` the critical-value curves (tips of singular
    configurations) as points: a :func:`ftws.singular_image` result, a
    spatial_ftws result (its ``critical``) or a (P, 2) array of (rho, z).
    (The planar locked-joint FTWS, :func:`ftws.locked_joint_ftws`, is a set
    of distances: it belongs on a max-K curve, not on this map.)  Draws
    into ``ax`` (or a new figure) and, when ``path`` is given, saves it
    atomically (PNG, or PDF / SVG by the suffix).
    """
    if threshold is not None:
        threshold = finite_number("threshold", threshold, above=0)
    with matplotlib.rc_context(STYLE):
        fig, ax = new_figure(ax, figsize=(4.4, 5.2))
        extent = (result.rho_edges[0], result.rho_edges[-1], result.z_edges[0], result.z_edges[-1])
        image = ax.imshow(
            result.max_k.T,
            origin="lower",
            extent=extent,
            cmap="viridis",
            vmin=0.0,
            interpolation="nearest",
            aspect="equal",
            zorder=0,
        )
        ax.grid(False)  # the grid lines would cross the cells
        colourbar = fig.colorbar(image, ax=ax, shrink=0.85)
        unit = length_unit(result)
        colourbar.set_label(rf"$M_{{{result.failures}}}(\rho, z)$ ({k_unit(unit)})")
        rho, z = result.centres
        if threshold is not None and result.reachable.any():
            # Empty cells count as below tau, so the contour closes along the reachable set's boundary.
            filled = np.where(result.reachable, result.max_k, 0.0)
            if filled.max() >= threshold:
                ax.contour(rho, z, filled.T, levels=[threshold], colors="w", linewidths=1.0, zorder=2)
                ax.plot([], [], color="w", lw=1.0, label=rf"$M_k = \tau = {threshold:.4g}$")
                colourbar.ax.axhline(threshold, color="w", lw=1.0)
        if section is not None:
            if not isinstance(section, SpatialFTWS):
                raise InvalidType("section", section, "{name} must be a SpatialFTWS (ftws.spatial_ftws), got {value}")
            if section.ftws.any():
                s_rho, s_z = section.centres
                ax.contour(
                    s_rho, s_z, section.ftws.T.astype(float), levels=[0.5], colors="tab:red", linewidths=1.0,
                    linestyles="--", zorder=2,
                )  # fmt: skip
                ax.plot([], [], color="tab:red", lw=1.0, ls="--", label="FTWS (any one joint locked)")
        if critical is not None:
            points = _critical_points(critical)
            ax.plot(points[:, 0], points[:, 1], ".", color="k", ms=0.8, zorder=3, label="critical values")
        if result.reachable.any():
            i, j = np.unravel_index(int(np.nanargmax(result.max_k)), result.bins)
            ax.plot(rho[i], z[j], "o", mfc="none", mec="tab:red", ms=7, mew=1.2, zorder=3, label="max K")
            ax.legend(loc="upper right", fontsize=6, frameon=True, framealpha=0.85)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_xlabel(rf"$\rho = \sqrt{{x^2 + y^2}}$ ({unit})")
        ax.set_ylabel(f"z ({unit})")
        who = result_label(result)
        grid = "\u00d7".join(str(r) for r in result.grid.resolution)
        ax.set_title(
            f"{who}: max K over (rho, z), k = {result.failures}\n"
            f"grid {grid} = {result.grid.size:,} configurations, cells {result.bins[0]}x{result.bins[1]}"
        )
    if path is not None:
        save_figure(fig, path)
    return fig


def _voxel_title(result: MaxKVoxels, what: str) -> str:
    who = result_label(result)
    grid = "\u00d7".join(str(r) for r in result.grid.resolution)
    voxels = "x".join(str(b) for b in result.bins)
    return f"{who}: {what}, k = {result.failures}\ngrid {grid} = {result.grid.size:,} configurations, voxels {voxels}"


def slice_layers(reachable: np.ndarray, slices: int) -> tuple[np.ndarray, int, int]:
    """The layers a figure of slices shows and its panel grid: (layers, rows, columns).

    ``slices`` layers (indices along the last of the 3 axes of ``reachable``) evenly spread over those
    holding a reached cell (over all of them when none does; all when fewer), in a near-square grid.
    """
    reached = np.nonzero(reachable.any(axis=(0, 1)))[0]
    if reached.size == 0:
        reached = np.arange(reachable.shape[2])
    layers = reached[np.unique(np.round(np.linspace(0, reached.size - 1, min(slices, reached.size))).astype(int))]
    cols = int(np.ceil(np.sqrt(layers.size)))
    return layers, int(np.ceil(layers.size / cols)), cols


def plot_voxel_slices(
    result: MaxKVoxels, path=None, ax=None, *, slices: int = 9, threshold: float | None = None
) -> Figure:
    """A voxel map as z slices: a grid of panels of M_k over (x, y), one per chosen z layer.

    ``slices`` (default 9) z layers evenly spread over the reached ones
    (all of them when there are fewer); one colour scale for all panels
    (length per radian); with ``threshold`` the contour M_k = tau in each.
    ``ax`` is not used (the figure is a grid of panels; pass None).  Saves
    to ``path`` when given.
    """
    slices = int(finite_number("slices", slices, at_least=1))
    if threshold is not None:
        threshold = finite_number("threshold", threshold, above=0)
    if ax is not None:
        raise InvalidType("ax", ax, "{name} must be None: the slices make their own grid of panels, got {value}")
    layers, rows, cols = slice_layers(result.reachable, slices)
    top = float(np.nanmax(result.max_k)) if result.reachable.any() else 1.0
    x, y, z = result.centres
    extent = (result.x_edges[0], result.x_edges[-1], result.y_edges[0], result.y_edges[-1])
    unit = length_unit(result)
    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(2.3 * cols + 0.8, 2.3 * rows + 0.7), layout="constrained")
        axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
        image = None
        for panel, layer in zip(axes, layers):
            image = panel.imshow(
                result.max_k[:, :, layer].T, origin="lower", extent=extent, cmap="viridis", vmin=0.0, vmax=top,
                interpolation="nearest", aspect="equal",
            )  # fmt: skip
            panel.grid(False)
            if threshold is not None:
                filled = np.where(result.reachable[:, :, layer], result.max_k[:, :, layer], 0.0)
                if filled.max() >= threshold > filled.min():
                    panel.contour(x, y, filled.T, levels=[threshold], colors="w", linewidths=0.8)
            lo, hi = result.z_edges[layer], result.z_edges[layer + 1]
            panel.set_title(f"z in [{lo:.3g}, {hi:.3g}]", fontsize=7)
            panel.tick_params(labelsize=6)
        for panel in axes[layers.size :]:
            panel.set_visible(False)
        if image is not None:
            bar = fig.colorbar(image, ax=axes[: layers.size].tolist(), shrink=0.8)
            bar.set_label(rf"$M_{{{result.failures}}}(x, y, z)$ ({k_unit(unit)})")
        fig.supxlabel(f"x ({unit})", fontsize=8)
        fig.supylabel(f"y ({unit})", fontsize=8)
        fig.suptitle(_voxel_title(result, "max K over z slices"), fontsize=8)
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_voxel_scatter(result: MaxKVoxels, path=None, ax=None, *, threshold: float | None = None) -> Figure:
    """A voxel map in 3-D (matplotlib mplot3d): one dot per reached voxel at its centre, coloured by M_k.

    With ``threshold`` (tau > 0) only the voxels of W(tau) (M_k >= tau) are
    drawn.  ``ax`` a 3-D axes (``projection="3d"``) or None.  Saves to
    ``path`` when given.
    """
    if threshold is not None:
        threshold = finite_number("threshold", threshold, above=0)
    shown = result.reachable if threshold is None else result.region(threshold).mask
    x, y, z = (c[index] for c, index in zip(np.meshgrid(*result.centres, indexing="ij"), [shown] * 3))
    values = result.max_k[shown]
    with matplotlib.rc_context(STYLE):
        fig, ax = new_figure(ax, (5.2, 4.6), projection="3d")
        top = float(np.nanmax(result.max_k)) if result.reachable.any() else 1.0
        points = ax.scatter(x, y, z, c=values, cmap="viridis", vmin=0.0, vmax=top, s=6, depthshade=False)
        bar = fig.colorbar(points, ax=ax, shrink=0.7)
        unit = length_unit(result)
        bar.set_label(rf"$M_{{{result.failures}}}$ ({k_unit(unit)})")
        reach = float(result.x_edges[-1])
        for setter in (ax.set_xlim, ax.set_ylim, ax.set_zlim):
            setter(-reach, reach)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel(f"x ({unit})")
        ax.set_ylabel(f"y ({unit})")
        ax.set_zlabel(f"z ({unit})")
        what = "max K per voxel" if threshold is None else f"W(tau = {threshold:.4g}): voxels with M_k >= tau"
        ax.set_title(_voxel_title(result, what), fontsize=8)
    if path is not None:
        save_figure(fig, path)
    return fig
