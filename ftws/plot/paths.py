"""The figures of a radial path (the arm's postures along it) and of a minimum-motion crossing."""

from __future__ import annotations

import jax.numpy as jnp
import matplotlib
import numpy as np
from matplotlib.patches import Arc

from ftws.kernel import measures
from ftws.kernel.grid import wrap_angle
from ftws.kinematics import forward as kinematics
from ftws.plot.style import STYLE, length_unit, new_figure, result_label, save_figure
from ftws.results.paths import MinimumMotion, RadialPath


# ----------------------------------------------------------------- figure
def plot_path(curve, path: RadialPath, file=None, ax=None, *, count: int = 6, title=None):
    """The arm drawn at ``count`` configurations along the radial path (max-K, on the ray).

    Links are polylines from the base through the joints to the end
    effector, coloured from the piece's inner edge (dark) outward (light);
    the annulus edges are arcs, jumps are marked on the ray.
    """
    robot = curve.robot
    with matplotlib.rc_context(STYLE):
        fig, ax = new_figure(ax, figsize=(5.0, 3.6))
        pick = np.unique(np.linspace(0, path.bins.size - 1, min(count, path.bins.size)).round().astype(int))
        pick = pick[pick >= 0]  # an empty path (W empty) draws no arm
        with measures.precision(np.float64):
            joints = np.asarray(kinematics.joint_positions(robot, jnp.asarray(path.q[pick], jnp.float64)))
        colours = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.85, pick.size))
        for xy, i, colour in zip(joints, pick, colours):
            ax.plot(
                xy[:, 0],
                xy[:, 1],
                "-o",
                color=colour,
                ms=3,
                lw=1.6,
                label=f"d = {path.distance[i]:.3g}, K = {path.max_k[i]:.3g}",
            )
        reach = float(curve.bin_edges[-1])
        if path.annulus is not None:
            for radius in path.annulus:
                ax.add_patch(
                    Arc((0, 0), 2 * radius, 2 * radius, theta1=-60, theta2=60, color="tab:green", lw=1.0, ls="--")
                )
        for r in path.jump_distances:
            ax.plot(r, 0, marker="x", color="tab:red", ms=7, mew=1.5, ls="none")
        if path.jumps.size:
            ax.plot([], [], marker="x", color="tab:red", ls="none", label="algorithmic singularity")
        ax.axhline(0, color="0.6", lw=0.6, zorder=0)
        ax.plot(0, 0, marker="s", color="k", ms=5)
        ax.set_aspect("equal")
        ax.set_xlim(-0.6 * reach, 1.05 * reach)
        unit = length_unit(curve)
        ax.set_xlabel(f"x ({unit})")
        ax.set_ylabel(f"y ({unit})")
        who = result_label(curve)
        ax.set_title(
            title
            or f"{who}: max-K configurations along the radial path\n"
            f"{path.joint_motion_deg:.0f} deg of joint motion, "
            f"{path.algorithmic_singularities} "
            f"jump{'s' if path.algorithmic_singularities != 1 else ''}"
        )
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=6.5)
    if file is not None:
        save_figure(fig, file)
    return fig


def plot_minimum_motion(curve, motion: MinimumMotion, file=None, ax=None, *, title=None):
    """The arm at the three configurations of a minimum-motion crossing: inner edge, middle, outer edge.

    Like the figure of a radial path, with the piece's edges as arcs and
    the joint motion (total and per joint) in the title.
    """
    robot = curve.robot
    with matplotlib.rc_context(STYLE):
        fig, ax = new_figure(ax, figsize=(5.0, 3.6))
        pick = [0, motion.q.shape[0] // 2, motion.q.shape[0] - 1]
        with measures.precision(np.float64):
            joints = np.asarray(kinematics.joint_positions(robot, jnp.asarray(motion.q[pick], jnp.float64)))
        labels = ("inner edge", "middle", "outer edge")
        for xy, i, colour, label in zip(joints, pick, ("tab:blue", "tab:orange", "tab:green"), labels):
            q_deg = ", ".join(f"{a:.0f}" for a in np.degrees(wrap_angle(motion.q[i])))
            ax.plot(
                xy[:, 0],
                xy[:, 1],
                "-o",
                color=colour,
                ms=3,
                lw=1.6,
                label=f"{label}, d = {motion.distance[i]:.3g}: ({q_deg}) deg",
            )
        for radius in motion.annulus:
            ax.add_patch(Arc((0, 0), 2 * radius, 2 * radius, theta1=-60, theta2=60, color="0.4", lw=1.0, ls="--"))
        for r in motion.jump_distances:
            ax.plot(r, 0, marker="x", color="tab:red", ms=7, mew=1.5, ls="none")
        if motion.jumps.size:
            ax.plot([], [], marker="x", color="tab:red", ls="none", label="reconfiguration")
        reach = float(curve.bin_edges[-1])
        ax.axhline(0, color="0.6", lw=0.6, zorder=0)
        ax.plot(0, 0, marker="s", color="k", ms=5)
        ax.set_aspect("equal")
        ax.set_xlim(-0.6 * reach, 1.05 * reach)
        unit = length_unit(curve)
        ax.set_xlabel(f"x ({unit})")
        ax.set_ylabel(f"y ({unit})")
        split = " + ".join(f"{a:.0f}" for a in motion.joint_motion_per_joint_deg)
        jumps = motion.jumps.size
        ax.set_title(
            title
            or f"{result_label(curve)}: least joint motion across "
            f"{motion.annulus[0]:.3g}..{motion.annulus[1]:.3g} at max K\n"
            f"{motion.joint_motion_deg:.0f} deg = {split} (joints 1..{robot.n_joints}), "
            f"{jumps} reconfiguration{'s' if jumps != 1 else ''}"
        )
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=6.5)
    if file is not None:
        save_figure(fig, file)
    return fig
