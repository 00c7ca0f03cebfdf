"""The (rho, z) cross-section of the 5-DOF arm of Paredis & Khosla: reachable set, single-failure FTWS,
critical-value curves and the published FTWS boundary (the figure of docs/spatial.md).

    python examples/spatial_section.py [--quick] [--out DIR]

Loads ``results/pk1996-5dof-ftws-k1.h5`` when it holds this cross-section, else computes it (about half a
minute on two CPU cores) and saves it there.  ``--quick``: a coarse grid in a temporary folder.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import ftws
from ftws.plot.style import save_figure

RESULTS = Path(__file__).resolve().parent.parent / "results"


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse grid and cells, a temporary folder")
    parser.add_argument("--out", type=Path, help="folder for the .h5 and .png (default results/)")
    args = parser.parse_args(argv)
    out = args.out or (Path(tempfile.mkdtemp(prefix="ftws-example-")) if args.quick else RESULTS)

    if args.quick:
        settings = dict(resolution=10, bins=(10, 20), phi_bins=16, critical_resolution=6)
    else:
        settings = dict(resolution=64, bins=(64, 128), critical_resolution=20)
    cache = out / "pk1996-5dof-ftws-k1.h5"
    section = ftws.spatial_ftws(
        ftws.catalog["pk1996-5dof"], dtype=np.float64, progress=not args.quick, cache=cache, **settings
    )
    print(f"{cache}: {section.metadata['cache']}; FTWS {100 * section.volume_fraction:.1f}% of the reachable volume")

    figure = ftws.plot_spatial_ftws(section)
    ax = figure.axes[0]
    # Paredis & Khosla's boundary: arcs of the circle of radius 2 about (rho, z) = (1, 0), and rho = 2, |z| <= sqrt(3).
    for t in (np.radians(np.linspace(60, 120, 100)), np.radians(np.linspace(240, 300, 100))):
        ax.plot(1 + 2 * np.cos(t), 2 * np.sin(t), color="tab:red", ls="--", lw=1.0, zorder=4)
    ax.plot([2, 2], [-np.sqrt(3), np.sqrt(3)], color="tab:red", ls="--", lw=1.0, zorder=4, label="published boundary")
    ax.legend(loc="upper right", fontsize=6, frameon=True, framealpha=0.85)
    path = cache.with_suffix(".png")
    save_figure(figure, path, dpi=110)  # atomically: a complete PNG or none
    figure.clear()
    print(f"wrote {path}")
    return [path]


if __name__ == "__main__":
    main()
