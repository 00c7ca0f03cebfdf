"""The locked-joint fault-tolerant workspace of planar arms with equal links (the figures of docs/locked.md).

    python examples/locked_ftws.py [--quick] [--out DIR]

2k + 2 equal links keep a disk of radius 2 when any k joints lock at any angles (equal-4r, k = 1);
2k + 1 keep only the circle r = 1 (equal-5r, k = 2).  Each result is cached in ``<name>.h5`` beside
its figure.  ``--quick``: coarse lock grids, a temporary folder.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import ftws

RESULTS = Path(__file__).resolve().parent.parent / "results"
ARMS = (("equal-4r", 1, "ftws_equal-4r_k1"), ("equal-5r", 2, "ftws_equal-5r_k2"))


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse lock grids, a temporary folder")
    parser.add_argument("--out", type=Path, help="folder for the .h5 and .png files (default results/)")
    args = parser.parse_args(argv)
    out = args.out or (Path(tempfile.mkdtemp(prefix="ftws-example-")) if args.quick else RESULTS)

    figures = []
    for name, k, stem in ARMS:
        settings = dict(lock_resolution=48, radii=128) if args.quick else {}
        result = ftws.locked_joint_ftws(
            ftws.catalog[name], k, dtype=np.float64, progress=False, cache=out / f"{stem}.h5", **settings
        )
        print(f"{name}, k = {k}: FTWS {result.describe()}, critical radii {result.critical_radii}")
        figures.append(out / f"{stem}.png")
        ftws.plot_locked_ftws(result, figures[-1]).clear()
        print(f"wrote {figures[-1]}")
    return figures


if __name__ == "__main__":
    main()
