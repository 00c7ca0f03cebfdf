"""The figure of a task-specific fault-tolerance map: the (alpha, beta) sheets and the joint intervals."""

from __future__ import annotations

from typing import cast

import matplotlib
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ftws.kernel.grid import wrap_angle
from ftws.kinematics import forward as kinematics
from ftws.plot.style import STYLE, failure_colours, save_figure
from ftws.results.task import TaskFaultTolerance, describe_robot

# Cell classes: unreachable (no posture on this sheet), unacceptable, acceptable.
CELL_COLOURS = ListedColormap(["0.35", "0.72", "1.0"])


def reduced_determinants(result: TaskFaultTolerance, sheet: int) -> np.ndarray:
    """(A, B, n): det of the square Jacobian left when joint j locks; it changes sign across a singular curve."""
    theta = result.theta[sheet]
    finite = np.isfinite(theta).all(-1)
    jac = np.asarray(kinematics.jacobian(result.robot, np.where(finite[..., None], theta, 0.0)), np.float64)
    n = result.robot.n_joints
    out = np.stack([np.linalg.det(np.delete(jac, j, axis=-1)) for j in range(n)], axis=-1)
    out[~finite] = np.nan
    return out


def _draw_sheet(result: TaskFaultTolerance, sheet: int, ax, colours, contour_step) -> None:
    alpha, beta = result.alpha, np.degrees(result.beta)
    classes = np.where(result.reachable[sheet], 1 + result.acceptable[sheet], 0)
    step = beta[1] - beta[0]
    extent = (alpha[0], alpha[-1], beta[0] - step / 2, beta[-1] + step / 2)
    ax.imshow(
        classes.T,
        origin="lower",
        extent=extent,
        aspect="auto",
        cmap=CELL_COLOURS,
        vmin=0,
        vmax=2,
        interpolation="nearest",
    )
    ax.grid(False)
    det = reduced_determinants(result, sheet)
    theta = result.theta[sheet]
    for j, colour in enumerate(colours):
        if np.nanmin(det[..., j], initial=np.inf) < 0 < np.nanmax(det[..., j], initial=-np.inf):
            ax.contour(alpha, beta, det[..., j].T, levels=[0.0], colors=[colour], linewidths=1.3)
        if contour_step:
            # theta_j = c as the zero set of wrap(theta_j - c), cut where the wrap jumps.
            for c in np.arange(-np.pi, np.pi, np.radians(contour_step)):
                offset = wrap_angle(theta[..., j] - c)
                offset[np.abs(offset) > np.pi / 2] = np.nan
                if np.nanmin(offset, initial=np.inf) < 0 < np.nanmax(offset, initial=-np.inf):
                    ax.contour(alpha, beta, offset.T, levels=[0.0], colors=[colour], linewidths=0.4, alpha=0.45)
    if result.trajectory is not None and result.sheet == sheet:
        b = np.degrees(cast(np.ndarray, result.trajectory_beta))
        b[1:][np.abs(np.diff(b)) > 180] = np.nan  # do not draw the wrap from +180 to -180
        ax.plot(alpha, b, "k--", lw=1.6)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel(r"path parameter $\alpha$")
    ax.set_ylabel(r"$\beta$ (deg)")
    ax.set_title(f"sheet {sheet}", fontsize=8)


def _draw_intervals(result: TaskFaultTolerance, ax, colours) -> None:
    alpha = result.alpha
    if result.trajectory is None:
        ax.text(
            0.5,
            0.5,
            f"no fault-tolerant trajectory\n(fails at alpha = {result.failure_alpha:.3g})",
            ha="center",
            va="center",
            transform=ax.transAxes,
        )
        ax.set_xlabel(r"path parameter $\alpha$")
        return
    trajectory = np.unwrap(result.trajectory, axis=0)
    intervals = cast(np.ndarray, result.intervals)
    shift = trajectory - result.trajectory  # whole turns added by the unwrapping, carried to the intervals
    for j, colour in enumerate(colours):
        lo, hi = (np.degrees(intervals[:, j, e] + shift[:, j]) for e in (0, 1))
        ax.fill_between(alpha, lo, hi, color=colour, alpha=0.25, lw=0)
        ax.plot(alpha, np.degrees(trajectory[:, j]), color=colour, lw=1.2, label=rf"$\theta_{j + 1}$")
    ax.set_xlabel(r"path parameter $\alpha$")
    ax.set_ylabel("joint angle (deg)")
    ax.set_title("fault-tolerant joint intervals", fontsize=8)
    ax.legend(loc="best", fontsize=6)


def plot_task(
    result: TaskFaultTolerance, path=None, ax=None, *, sheets=None, contour_step: float | None = 30.0
) -> Figure:
    """The (alpha, beta) map of each sheet and the fault-tolerant joint intervals: returns the Figure.

    Map cells: acceptable postures white, unacceptable grey, cells the sheet does not reach dark grey;
    the singular curves (a reduced Jacobian singular: locally not fault tolerant) in each joint's colour,
    thin contours of constant theta_j every ``contour_step`` degrees (None: none; along one, joint j
    locked at that angle), the trajectory dashed.  The last panel: per joint the trajectory's theta_j
    and its interval.  ``sheets``: which sheets to draw (default: all, at most two; else the
    trajectory's).  ``ax``: a sequence of axes, one per sheet and one for the intervals (default a new
    figure).  Saved to ``path`` when given (PNG, PDF or SVG).
    """
    n_sheets = result.theta.shape[0]
    if sheets is None:
        sheets = list(range(n_sheets)) if n_sheets <= 2 else [result.sheet or 0]
    sheets = [int(s) for s in sheets]
    for s in sheets:
        if not 0 <= s < n_sheets:
            raise ValueError(f"sheets must be in 0..{n_sheets - 1}, got {s}")
    colours = failure_colours(result.robot.n_joints)
    with matplotlib.rc_context(STYLE):
        if ax is None:
            fig = Figure(figsize=(3.0 * (len(sheets) + 1), 3.2), layout="constrained")
            axes = [fig.add_subplot(1, len(sheets) + 1, i + 1) for i in range(len(sheets) + 1)]
        else:
            axes = list(ax)
            if len(axes) != len(sheets) + 1:
                raise ValueError(f"ax must hold {len(sheets) + 1} axes (one per sheet, one for the intervals)")
            fig = cast(Figure, axes[0].figure)
        for s, a in zip(sheets, axes):
            _draw_sheet(result, s, a, colours, contour_step)
        _draw_intervals(result, axes[-1], colours)
        handles = [
            Patch(facecolor="1.0", edgecolor="0.5", label="acceptable"),
            Patch(facecolor="0.72", label="unacceptable"),
            Patch(facecolor="0.35", label="not on this sheet"),
            Line2D([], [], color="k", ls="--", label="trajectory"),
        ] + [Line2D([], [], color=c, label=f"joint {j + 1} singular") for j, c in enumerate(colours)]
        fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=6, frameon=False)
        verdict = "fault-tolerant trajectory found" if result.trajectory is not None else "no fault-tolerant trajectory"
        fig.suptitle(f"{describe_robot(result)} along a {result.alpha.size}-point path: {verdict}", fontsize=9)
    if path is not None:
        save_figure(fig, path)
    return fig
