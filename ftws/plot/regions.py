"""Figures of fault-tolerant regions W(tau): shaded on a curve, and as annuli in the plane."""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Annulus, Circle

from ftws.plot.curve import plot_curve
from ftws.plot.style import STYLE, UNKNOWN_LENGTH_UNIT, length_unit, new_figure, save_figure
from ftws.results.regions import FTRegions, ft_regions


# ----------------------------------------------------------------- figures
def shade_regions(ax, regions: FTRegions, colour="tab:green") -> None:
    """Shade the annuli of W(tau) as distance spans on a curve's axes, with the threshold line."""
    for i, (r_in, r_out) in enumerate(regions.annuli):
        ax.axvspan(
            r_in,
            r_out,
            color=colour,
            alpha=0.15,
            lw=0,
            zorder=0,
            label=f"W(tau = {regions.threshold:.4g}): {regions.pieces} piece{'s' if regions.pieces != 1 else ''}"
            if i == 0
            else None,
        )


def plot_regions(regions: FTRegions, path=None, ax=None, *, title=None, colour="tab:green", unit=None):
    """W(tau) as annuli in the workspace plane: filled, the reach circle, the design circle.

    ``unit`` labels the axes (default "length unit": regions do not know their robot's unit).
    """
    unit = UNKNOWN_LENGTH_UNIT if unit is None else unit
    with matplotlib.rc_context(STYLE):
        fig, ax = new_figure(ax, figsize=(3.6, 3.6))
        reach = regions.reach
        ax.add_patch(Circle((0, 0), reach, fill=False, ec="0.3", lw=0.8, label=f"reach {reach:.4g}"))
        for i, (r_in, r_out) in enumerate(regions.annuli):
            width = r_out - r_in
            # An edge line keeps one-bin annuli (a maximum that touches tau) visible.
            style = dict(fc=colour, ec=colour, alpha=0.45, lw=1.2)
            patch = Annulus((0, 0), r_out, width, **style) if r_in > 0 else Circle((0, 0), r_out, **style)
            patch.set_label(f"W: {regions.area_fraction:.1%} of the disk" if i == 0 else None)
            ax.add_patch(patch)
        if regions.design_distance is not None:
            ax.add_patch(
                Circle(
                    (0, 0),
                    regions.design_distance,
                    fill=False,
                    ec="k",
                    ls=":",
                    lw=1.0,
                    label=f"design |p| = {regions.design_distance:.4g}",
                )
            )
        ax.plot(0, 0, marker="+", color="k", ms=6)
        ax.set_xlim(-1.05 * reach, 1.05 * reach)
        ax.set_ylim(-1.05 * reach, 1.05 * reach)
        ax.set_aspect("equal")
        ax.set_xlabel(f"x ({unit})")
        ax.set_ylabel(f"y ({unit})")
        ax.set_title(
            title or f"W(tau = {regions.threshold:.4g}): {regions.pieces} annul{'i' if regions.pieces != 1 else 'us'}"
        )
        ax.legend(loc="upper right", fontsize=6.5, frameon=True, framealpha=0.8)
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_curve_regions(curve, path=None, *, regions: FTRegions | None = None, design_distance=None):
    """The max-K curve with W(tau) shaded, beside W(tau) as annuli in the plane.

    ``regions`` defaults to W(K_opt) when the curve knows K_opt; without
    either this is :func:`ftws.plot_curve`.
    """
    if regions is None and curve.k_opt is not None and np.any(np.isfinite(curve.max_k)):
        regions = ft_regions(curve, design_distance=design_distance)
    if regions is None:
        return plot_curve(curve, path, design_distance=design_distance)
    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(10.5, 3.8), layout="constrained")
        left, right = fig.subplots(1, 2, width_ratios=[2.2, 1])
        plot_curve(curve, ax=left, design_distance=design_distance)
        shade_regions(left, regions)
        handles, labels = left.get_legend_handles_labels()
        left.legend(
            handles,
            labels,
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            borderaxespad=0.0,
            frameon=False,
            fontsize=6.5,
        )
        plot_regions(regions, ax=right, unit=length_unit(curve))
    if path is not None:
        save_figure(fig, path)
    return fig
