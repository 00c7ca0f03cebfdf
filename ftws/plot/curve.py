"""The figure of a max-K curve: M_k(d), and the per-failure sigma_min at its configurations."""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from ftws.kernel.measures import failure_label
from ftws.plot.style import STYLE, failure_colours, k_unit, length_unit, new_figure, result_label, save_figure
from ftws.results.curve import MaxKCurve


def _grid_text(grid) -> str:
    return "\u00d7".join(str(r) for r in grid.resolution) + f" = {grid.size:,} configurations"


def plot_curve(
    curve: MaxKCurve, path=None, ax=None, *, design_distance: float | None = None, show_sigmas: bool = True
) -> Figure:
    """The max-K curve M_k(d) against the distance d = |p|: returns the matplotlib Figure.

    Draws into ``ax`` (or a new figure) and, when ``path`` is given, saves
    it atomically (PNG, or PDF / SVG by the suffix).

    Drawn at each bin's exact distance ``argmax_distance``: the curve in
    black with a marker per bin coloured by the critical failure set there
    (the F attaining K at the maximizing configuration), the per-failure
    ^F sigma_m at that configuration in light lines of the same colours,
    the threshold K_opt (dashed) when known, the design distance (dotted)
    when given, and the peak circled.  Empty bins leave gaps.  Distances are
    labelled in the catalog entry's unit (m for the real arms) or "length
    unit", K in that unit per radian; the title names the robot.
    """
    with matplotlib.rc_context(STYLE):
        fig, ax = new_figure(ax)
        d, max_k = curve.argmax_distance, curve.max_k
        sets = curve.failure_sets
        colours = failure_colours(len(sets))
        valid = np.isfinite(max_k)
        if show_sigmas:
            for c in range(len(sets)):
                ax.plot(d, curve.sigmas[:, c], color=colours[c], lw=0.8, alpha=0.45, zorder=2)
        ax.plot(d, max_k, color="k", lw=1.5, zorder=3, label=rf"$M_{{{curve.failures}}}(d)$ (max $K$)")
        critical = curve.critical_failure
        ax.scatter(d[valid], max_k[valid], s=7, c=[colours[i] for i in critical[valid]], zorder=4, linewidths=0)
        # One legend entry per failure set, only while the legend stays readable.
        if len(sets) <= 10:
            for c, failed in enumerate(sets):
                ax.plot(
                    [],
                    [],
                    color=colours[c],
                    marker="o",
                    ms=3,
                    lw=0.8,
                    label=failure_label(failed) + (" critical" if np.any(critical == c) else ""),
                )
        if curve.k_opt is not None:
            ax.axhline(curve.k_opt, color="0.35", ls="--", lw=1.0, zorder=1, label=rf"$K_{{opt}}$ = {curve.k_opt:.4g}")
        if design_distance is not None:
            ax.axvline(
                design_distance,
                color="0.35",
                ls=":",
                lw=1.0,
                zorder=1,
                label=f"design point |p| = {design_distance:.4g}",
            )
        if valid.any():
            best = int(np.nanargmax(max_k))
            ax.plot(
                d[best],
                max_k[best],
                marker="o",
                ms=7,
                mfc="none",
                mec="k",
                mew=1.0,
                ls="none",
                zorder=5,
                label=f"peak {max_k[best]:.4g} at d = {d[best]:.4g}",
            )
        ax.set_xlim(0.0, float(curve.bin_edges[-1]))
        ax.set_ylim(bottom=0.0)
        unit = length_unit(curve)
        center = curve.center
        if center is None:
            ax.set_xlabel(rf"distance from the base $d = |p|$ ({unit})")
        else:
            point = ", ".join(f"{c:.3g}" for c in center)
            ax.set_xlabel(rf"distance from c = ({point}): $d = |p - c|$ ({unit})")
        ax.set_ylabel(rf"$M_{{{curve.failures}}}(d) = \max_{{|p| = d}}\ \min_F\ {{}}^F\!\sigma_m$ ({k_unit(unit)})")
        who = result_label(curve)
        refined = ", refined" if curve.metadata.get("refined") else ""
        plural = "" if curve.failures == 1 else "s"
        ax.set_title(
            f"{who}: {curve.failures} locked joint{plural}\n"
            f"grid {_grid_text(curve.grid)}, {curve.bins} bins, {curve.dtype}{refined}"
        )
        # Outside the axes: the per-failure lines fill the whole plot area.
        ax.legend(
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            borderaxespad=0.0,
            frameon=False,
            title="locked joints F (1-based)" if len(sets) <= 10 else None,
            title_fontsize=7.5,
        )
    if path is not None:
        save_figure(fig, path)
    return fig


# Result type -> its default figure (``ftws plot``).  Other modules add theirs.
