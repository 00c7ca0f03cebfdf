"""Figures of the locked-joint FTWS: planar annuli with the critical circles, spatial cross-sections.

Same conventions as :mod:`ftws.plot.curve` (Agg figures, ``plot_x(result, path=None, ax=None)``);
both register themselves there so that ``ftws plot FILE`` draws them.
"""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.patches import Circle, Wedge

from ftws.kernel.measures import failure_label
from ftws.plot.style import STYLE, failure_colours, length_unit, new_figure, result_label, save_figure
from ftws.results.locked import LockedJointFTWS
from ftws.results.spatial import SpatialFTWS

FTWS_COLOUR = "tab:blue"
WORKSPACE_COLOUR = "0.88"


def _draw_plane(result: LockedJointFTWS, ax) -> None:
    """Top view: the intact workspace, the FTWS annuli, the critical circles and closure values."""
    reach = result.reach
    lo, hi = result.workspace
    ax.add_patch(
        Wedge(
            (0, 0),
            hi,
            0,
            360,
            width=hi - lo,
            color=WORKSPACE_COLOUR,
            lw=0,
            zorder=0,
            label=f"workspace {lo:.4g} <= r <= {hi:.4g}",
        )
    )
    for i, (r_in, r_out) in enumerate(result.annuli):
        label = "FTWS" if i == 0 else None
        if r_out > r_in:
            ax.add_patch(
                Wedge(
                    (0, 0),
                    r_out,
                    0,
                    360,
                    width=r_out - r_in,
                    color=FTWS_COLOUR,
                    alpha=0.55,
                    lw=0,
                    zorder=1,
                    label=label,
                )
            )
        else:  # a single circle: no area, drawn as a thick line
            ax.add_patch(Circle((0, 0), r_out, fill=False, color=FTWS_COLOUR, lw=2.5, zorder=3, label=label))
    for values, style, label in (
        (result.critical_radii, dict(color="k", ls="--"), "critical circles"),
        (result.closure_values, dict(color="tab:red", ls=":"), "closure values"),
    ):
        for r in values[values > 0]:
            ax.add_patch(Circle((0, 0), r, fill=False, lw=0.6, zorder=2, label=label, **style))
            label = None  # one legend entry per kind
    ax.set_xlim(-1.05 * reach, 1.05 * reach)
    ax.set_ylim(-1.05 * reach, 1.05 * reach)
    ax.set_aspect("equal")
    unit = length_unit(result)
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")


def plot_locked_ftws(result: LockedJointFTWS, path=None, ax=None, *, show_margin: bool = True):
    """The planar FTWS over the full workspace, with the critical circles: returns the matplotlib Figure.

    Saved atomically to ``path`` when given (PNG, or PDF / SVG by the suffix).

    Left (or in ``ax``): the top view, the intact workspace in grey, the FTWS
    annuli in blue (a single circle as a thick line), the critical circles
    dashed, closure values dotted red.  Right (``show_margin`` and no
    ``ax``): the smallest signed reach margin over the lock grid against
    |p|, per failure set, with the FTWS where the minimum is >= 0.
    """
    with matplotlib.rc_context(STYLE):
        if ax is None:
            fig, ax = new_figure(figsize=(7.0, 3.4) if show_margin else (3.6, 3.4))
            if show_margin:
                ax.remove()
                ax, margin_ax = fig.subplots(1, 2, width_ratios=[1, 1.35])
            else:
                margin_ax = None
        else:
            fig, margin_ax = ax.figure, None
        _draw_plane(result, ax)
        who = result_label(result)
        plural = "" if result.failures == 1 else "s"
        ax.set_title(f"{who}, {result.failures} locked joint{plural}:\nFTWS = {result.describe()}")
        ax.legend(loc="upper right", fontsize=6.5, frameon=True, framealpha=0.85)
        if margin_ax is not None:
            sets = result.failure_sets
            colours = failure_colours(len(sets))
            for c, failed in enumerate(sets):
                margin_ax.plot(
                    result.radii,
                    result.margin[c],
                    color=colours[c],
                    lw=0.8,
                    alpha=0.7,
                    label=failure_label(failed) if len(sets) <= 10 else None,
                )
            g = result.margin.min(axis=0)
            margin_ax.plot(result.radii, g, color="k", lw=1.4, label="min over F")
            margin_ax.axhline(0.0, color="0.3", lw=0.8)
            for r_in, r_out in result.annuli:
                margin_ax.axvspan(r_in, r_out, color=FTWS_COLOUR, alpha=0.2, lw=0)
                if r_out == r_in:
                    margin_ax.axvline(r_in, color=FTWS_COLOUR, lw=1.5)
            span = max(float(np.abs(g).max()), 1e-3 * result.reach)
            margin_ax.set_ylim(-1.1 * span, 0.6 * span)
            margin_ax.set_xlim(0.0, result.reach)
            unit = length_unit(result)
            margin_ax.set_xlabel(rf"distance from the base $|p|$ ({unit})")
            margin_ax.set_ylabel(f"reach margin over all locks ({unit})")
            margin_ax.set_title(f"lock grid {result.lock_resolution}^{result.failures} per failure set")
            margin_ax.legend(loc="lower left", fontsize=6, ncol=2 if len(sets) > 5 else 1, frameon=False)
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_spatial_ftws(result: SpatialFTWS, path=None, ax=None, *, show_joints: bool = True):
    """The (rho, z) cross-section: reachable set (grey), single-failure FTWS (blue), critical curves.

    With ``show_joints`` (default), the outline of the set kept with each
    joint locked is drawn too (thin coloured contours).  Returns the
    matplotlib Figure; saved atomically to ``path`` when given.
    """
    with matplotlib.rc_context(STYLE):
        fig, ax = new_figure(ax, figsize=(4.2, 5.2))
        extent = (result.rho_edges[0], result.rho_edges[-1], result.z_edges[0], result.z_edges[-1])
        shade = np.where(result.ftws, 2.0, np.where(result.reachable, 1.0, np.nan))
        cmap = matplotlib.colors.ListedColormap(
            np.array([matplotlib.colors.to_rgba(WORKSPACE_COLOUR), matplotlib.colors.to_rgba(FTWS_COLOUR, 0.6)])
        )
        ax.imshow(
            shade.T,
            origin="lower",
            extent=extent,
            cmap=cmap,
            vmin=0.5,
            vmax=2.5,
            interpolation="nearest",
            aspect="equal",
            zorder=0,
        )
        ax.plot([], [], "s", color=WORKSPACE_COLOUR, label="reachable")
        ax.plot([], [], "s", color=FTWS_COLOUR, alpha=0.6, label="FTWS (any one joint locked)")
        if show_joints:
            rho, z = result.centres
            colours = failure_colours(result.robot.n_joints)
            for j, kept in enumerate(result.tolerant):
                if kept.any() and not kept.all():
                    ax.contour(
                        rho, z, kept.T.astype(float), levels=[0.5], colors=[colours[j]], linewidths=0.8, zorder=2
                    )
                    ax.plot([], [], color=colours[j], lw=0.8, label=f"joint {j + 1} locked")
        if result.critical.size:
            ax.plot(
                result.critical[:, 0], result.critical[:, 1], ".", color="k", ms=0.8, zorder=3, label="critical values"
            )
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        unit = length_unit(result)
        ax.set_xlabel(rf"$\rho = \sqrt{{x^2 + y^2}}$ ({unit})")
        ax.set_ylabel(f"z ({unit})")
        who = result_label(result)
        ax.set_title(
            f"{who}: single-failure FTWS, cross-section\n"
            f"grid {result.grid.resolution[0]}^{len(result.grid.joints)}, cells "
            f"{result.bins[0]}x{result.bins[1]}"
        )
        ax.legend(loc="upper right", fontsize=6, frameon=True, framealpha=0.85)
    if path is not None:
        save_figure(fig, path)
    return fig
