"""Figures of platform pose-workspace maps: heat maps of slices, a 3-D view, and the comparison of platforms."""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from ftws.plot.max_k_map import slice_layers
from ftws.plot.style import STYLE, new_figure, save_figure
from ftws.results.platform import PlatformMap
from ftws.validation import positive_int

MEASURES = {
    "rho": ("rho_worst", r"worst-case $\rho$ after {k} strut failure{s}"),
    "k": ("k_worst", r"worst-case $K_{k}$ ({unit})"),
    "rho_best": ("rho_best", r"best $\rho$ over the orientation set, {k} failure{s}"),
}

NO_FAILURE = {
    "rho": r"$\rho$ with no failure (1 where M has rank 6)",
    "k": r"$\sigma_6$ of M, no strut failure ({unit})",
    "rho_best": r"best $\rho$ over the orientation set, no failure",
}


def _values(result: PlatformMap, measure: str) -> tuple[np.ndarray, str]:
    if measure not in MEASURES:
        raise ValueError(f"measure must be one of {', '.join(map(repr, MEASURES))}, got {measure!r}")
    field, label = MEASURES[measure]
    unit = "rad^3" if result.workspace == "orientation" else "unit of M"
    if result.failures == 0:
        # No failure: K_0 is the intact M's sigma_6 and rho is 1 wherever M has rank 6.
        label = NO_FAILURE[measure]
    return getattr(result, field), label.format(k=result.failures, s="s" if result.failures > 1 else "", unit=unit)


def _title(result: PlatformMap, what: str) -> str:
    who = result.name or f"{result.platform.n_struts}-strut platform"
    cells = "x".join(str(b) for b in result.bins)
    return (
        f"{who}: {what}\n{result.workspace} workspace, cells {cells}, {result.grid.size:,} poses, k = {result.failures}"
    )


def _axis_label(result: PlatformMap, i: int) -> str:
    name = result.axes[i]
    return f"{name} (deg)" if result.workspace == "orientation" else name


def _scale(result: PlatformMap, values: np.ndarray) -> np.ndarray:
    return np.degrees(values) if result.workspace == "orientation" else values


def plot_platform_slices(
    result: PlatformMap,
    path=None,
    ax=None,
    *,
    measure: str = "rho",
    slices: int = 6,
    threshold: float | None = 0.5,
) -> Figure:
    """A platform map as heat maps of slices along its third axis (z, or yaw): one panel per chosen layer.

    ``measure``: ``"rho"`` (default: the worst-case relative manipulability
    per cell), ``"k"`` (worst-case K_k) or ``"rho_best"``; cells outside the
    workspace are blank.  ``slices`` (default 6) layers evenly spread over the
    reachable ones; with ``threshold`` (default 0.5) its contour in white.
    Orientation axes are drawn in degrees.  ``ax`` must be None (the
    figure is a grid of panels).  Saves to ``path`` when given.
    """
    if ax is not None:
        raise TypeError(f"ax must be None: the slices make their own grid of panels, got {ax!r}")
    slices = positive_int("slices", slices)
    values, label = _values(result, measure)
    layers, rows, cols = slice_layers(result.reachable, slices)
    e0, e1, e2 = (_scale(result, e) for e in result.edges)
    c0, c1 = (_scale(result, c) for c in result.centres[:2])
    top = float(np.nanmax(values)) if np.isfinite(values).any() else 1.0
    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(2.4 * cols + 0.9, 2.3 * rows + 0.8), layout="constrained")
        axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
        image = None
        for panel, layer in zip(axes, layers):
            layer_values = np.where(result.reachable[:, :, layer], values[:, :, layer], np.nan)
            image = panel.imshow(
                layer_values.T, origin="lower", extent=(e0[0], e0[-1], e1[0], e1[-1]), cmap="viridis", vmin=0.0,
                vmax=max(top, 1e-12), interpolation="nearest", aspect="auto",
            )  # fmt: skip
            panel.grid(False)
            filled = np.nan_to_num(layer_values, nan=0.0)
            if threshold is not None and filled.max() >= threshold > filled.min():
                panel.contour(c0, c1, filled.T, levels=[threshold], colors="w", linewidths=0.8)
            panel.set_title(f"{result.axes[2]} in [{e2[layer]:.3g}, {e2[layer + 1]:.3g}]", fontsize=7)
            panel.tick_params(labelsize=6)
        for panel in axes[layers.size :]:
            panel.set_visible(False)
        if image is not None:
            fig.colorbar(image, ax=axes[: layers.size].tolist(), shrink=0.8).set_label(label, fontsize=7)
        fig.supxlabel(_axis_label(result, 0), fontsize=8)
        fig.supylabel(_axis_label(result, 1), fontsize=8)
        fig.suptitle(_title(result, label), fontsize=8)
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_platform_3d(
    result: PlatformMap, path=None, ax=None, *, measure: str = "rho", threshold: float | None = None
) -> Figure:
    """A platform map in 3-D (mplot3d): a dot per reachable cell at its centre, coloured by ``measure``.

    With ``threshold`` only the cells whose value is >= it (W(tau) for
    ``measure`` "rho" or "k").  ``ax`` a 3-D axes or None.  Saves to ``path``.
    """
    values, label = _values(result, measure)
    shown = result.reachable & (np.nan_to_num(values, nan=-np.inf) >= (-np.inf if threshold is None else threshold))
    grids = np.meshgrid(*(_scale(result, c) for c in result.centres), indexing="ij")
    with matplotlib.rc_context(STYLE):
        fig, ax = new_figure(ax, (5.2, 4.6), projection="3d")
        top = float(np.nanmax(values)) if np.isfinite(values).any() else 1.0
        points = ax.scatter(*(g[shown] for g in grids), c=values[shown], cmap="viridis", vmin=0.0,
                            vmax=max(top, 1e-12), s=8, depthshade=False)  # fmt: skip
        fig.colorbar(points, ax=ax, shrink=0.7).set_label(label, fontsize=7)
        for setter, edges in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), result.edges):
            setter(*_scale(result, edges[[0, -1]]))
        ax.set_xlabel(_axis_label(result, 0))
        ax.set_ylabel(_axis_label(result, 1))
        ax.set_zlabel(_axis_label(result, 2))
        what = label if threshold is None else f"cells with {label} >= {threshold:.3g}"
        ax.set_title(_title(result, what), fontsize=8)
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_platform_comparison(results, path=None, ax=None, *, measure: str = "rho") -> Figure:
    """The share of each platform's reachable workspace volume whose worst-case ``measure`` is >= tau, against tau.

    ``results``: PlatformMap objects of one workspace kind; one curve each, named by their ``name``.
    """
    results = list(results)
    if not results or not all(isinstance(r, PlatformMap) for r in results):
        raise TypeError(f"results must be a non-empty list of PlatformMap, got {results!r}")
    with matplotlib.rc_context(STYLE):
        fig, ax = new_figure(ax, (5.0, 3.4))
        for result in results:
            values, label = _values(result, measure)
            top = float(np.nanmax(values)) if np.isfinite(values).any() else 1.0
            taus = np.linspace(0, max(top, 1e-12) * 1.02, 200)
            share = [result.region(float(t), "k" if measure == "k" else "rho").fraction for t in taus]
            ax.plot(taus, 100 * np.asarray(share), label=result.name or f"{result.platform.n_struts} struts")
        ax.set_xlabel(label.replace("worst-case ", "threshold on the worst-case "))
        ax.set_ylabel("% of the reachable volume")
        ax.legend()
        ax.set_title(f"{results[0].workspace} workspace: the share that keeps the measure above tau", fontsize=8)
    if path is not None:
        save_figure(fig, path)
    return fig
