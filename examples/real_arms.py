"""Max-K curves of the real arms of the catalog, within their joint limits (the figures of docs/real-arms.md).

    python examples/real_arms.py [ROBOT ...] [--quick] [--out DIR]

For each arm (default: franka-panda, kuka-iiwa14, kinova-gen3, ur5, ur5e) the position-task curve M_1(d)
with one locked joint, on a joint grid over the arm's limits, saved as ``results/<robot>-k1.h5`` (loaded
when it already holds this curve) and drawn as ``<robot>-k1.png``; the table of peaks is printed and
written to ``real-arms.md`` beside them.  Under two minutes per arm on two CPU cores.  For the arms whose
joint 1 turns fully (kinova-gen3, ur5, ur5e) also the single-failure locked-joint cross-section
(``ftws.spatial_ftws``, within the limits): ``<robot>-ftws-k1.h5`` / ``.png``, with the cells that stay
reachable per locked joint in ``real-arms.md``; each is empty, because locking the elbow at different
angles leaves the wrist on different spheres about the shoulder.  The grid gives a
lower bound of each bin's max K; ``--refine`` raises it to the envelope (its optimizer for a 7-joint arm
takes minutes to compile on a CPU).  ``--quick``: coarse grids, a temporary folder, and by default only
franka-panda and ur5 (a 7-joint arm whose joint 1 is limited, a 6-joint arm of full turns with its
cross-section: every path of this script; each further arm only adds its own compilations).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import ftws
from ftws.maps.request import gridded_joints
from ftws.plot.style import save_figure

RESULTS = Path(__file__).resolve().parent.parent / "results"
ARMS = ("franka-panda", "kuka-iiwa14", "kinova-gen3", "ur5", "ur5e")
QUICK_ARMS = ("franka-panda", "ur5")
# Per gridded joint: dense enough for a smooth curve, small enough for a minute or two per arm.  The
# 6-joint arms grid four joints that matter, the 7-joint arms five.
POINTS = {6: 40, 7: 20}
QUICK_POINTS = {6: 8, 7: 5}
# Cross-sections: grid values per gridded joint (also the lock angles), (rho, z) cells.
SECTION = {
    6: dict(resolution=24, bins=(40, 80), critical_resolution=8),
    7: dict(resolution=18, bins=(40, 80), critical_resolution=8),
}
QUICK_SECTION = dict(resolution=6, bins=(10, 20), phi_bins=16, critical_resolution=4)


def turns_fully(robot, joint: int) -> bool:
    lim = None if robot.limits is None else robot.limits[joint]
    return lim is None or lim[1] - lim[0] >= 2 * np.pi


def grid_settings(robot, points: int) -> dict:
    """Resolution and ranges for a position curve of a catalog arm.

    The last joint of each of these arms turns about an axis through the flange, so it cannot move the
    flange, nor change K of a position task: one grid point for it.  The UR arms' +-2 pi limits are two
    full turns, every angle twice: a full turn grids the same configurations at half the points.
    """
    last = robot.n_joints - 1
    resolution = tuple(1 if j == last else points for j in gridded_joints(robot))
    full_turns = all(lim is not None and lim[1] - lim[0] >= 2 * np.pi for lim in robot.limits)
    return dict(resolution=resolution, ranges=[None] * robot.n_joints if full_turns else None)


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", help="catalog arms (default: all five; with --quick two)")
    parser.add_argument("--quick", action="store_true", help="coarse grids, a temporary folder")
    parser.add_argument("--refine", action="store_true", help="refine the grid's curve (minutes to compile)")
    parser.add_argument("--out", type=Path, help="folder for the .h5 and .png (default results/)")
    args = parser.parse_args(argv)
    out = args.out or (Path(tempfile.mkdtemp(prefix="ftws-example-")) if args.quick else RESULTS)
    robots = args.robots or list(QUICK_ARMS if args.quick else ARMS)

    rows, written = [], []
    for name in robots:
        entry = ftws.catalog[name]
        robot = entry.robot
        points = (QUICK_POINTS if args.quick else POINTS)[robot.n_joints]
        cache = out / f"{name}-k{entry.failures}.h5"
        curve = ftws.max_k_curve(
            entry,
            bins=30 if args.quick else 100,
            refine=args.refine,
            cache=cache,
            progress=not args.quick,
            **grid_settings(robot, points),
        )
        best = int(np.nanargmax(curve.max_k))
        rows.append(
            f"| `{name}` | {robot.n_joints} | position, k = {curve.failures} | {curve.max_k[best]:.4f} | "
            f"{curve.argmax_distance[best]:.3f} | {robot.reach():.3f} | {curve.grid.size:,} |"
        )
        print(
            f"{cache}: {curve.metadata['cache']}; max K_1 {curve.max_k[best]:.4f} m/rad at d = "
            f"{curve.argmax_distance[best]:.3f} m",
            flush=True,
        )
        png = cache.with_suffix(".png")
        figure = ftws.plot_curve(curve)
        save_figure(figure, png, dpi=120)  # atomically; this dpi keeps the PNG near 100 KB
        figure.clear()
        print(f"wrote {png}")
        written.append(png)
    sections = []
    for name in robots:
        entry = ftws.catalog[name]
        if not turns_fully(entry.robot, 0):
            continue  # the cross-section is that of a solid of revolution: joint 1 must turn fully
        cache = out / f"{name}-ftws-k1.h5"
        settings = QUICK_SECTION if args.quick else SECTION[entry.robot.n_joints]
        section = ftws.spatial_ftws(entry, cache=cache, progress=not args.quick, **settings)
        kept = section.tolerant.sum(axis=(1, 2))
        reached = int(section.reachable.sum())
        sections.append(
            f"| `{name}` | {reached} | {int(section.ftws.sum())} | "
            + ", ".join(f"{j + 1}: {int(c)}" for j, c in enumerate(kept))
            + " |"
        )
        png = cache.with_suffix(".png")
        figure = ftws.plot_spatial_ftws(section)
        save_figure(figure, png, dpi=110)
        figure.clear()
        print(f"{cache}: {section.metadata['cache']}; FTWS {int(section.ftws.sum())} of {reached} reached cells")
        print(f"wrote {png}")
        written.append(png)
    table = [
        "| arm | n | task | max K_1 (m/rad) | at d = abs(p) (m) | reach (m) | grid points |",
        "|---|---|---|---|---|---|---|",
        *rows,
    ]
    if sections:
        table += [
            "",
            "| arm | (rho, z) cells reached | FTWS cells | cells still reached with joint j locked at any angle |",
            "|---|---|---|---|",
            *sections,
        ]
    (out / "real-arms.md").write_text("\n".join(table) + "\n", encoding="utf-8")
    print("\n".join(table))
    return written


if __name__ == "__main__":
    main()
