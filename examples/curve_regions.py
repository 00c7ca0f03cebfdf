"""The max-K curve of a catalog design with its fault-tolerant region W(K_opt) (the README's figure).

    python examples/curve_regions.py [ROBOT] [--quick] [--out DIR]

Loads ``results/<robot>-k<k>.h5`` when it holds this curve (the file ``ftws curve ROBOT`` writes: same
inputs, so the two share the cache), else computes the refined curve and saves it there, then draws
``<robot>-k<k>.png``.  ``--quick``: a coarse grid-only curve in a temporary folder.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import ftws
from ftws.plot.regions import plot_curve_regions

RESULTS = Path(__file__).resolve().parent.parent / "results"


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robot", nargs="?", default="bg2014-3r-1", help="a catalog design (default bg2014-3r-1)")
    parser.add_argument("--quick", action="store_true", help="small grid, no refinement, a temporary folder")
    parser.add_argument("--out", type=Path, help="folder for the .h5 and .png (default results/)")
    args = parser.parse_args(argv)
    out = args.out or (Path(tempfile.mkdtemp(prefix="ftws-example-")) if args.quick else RESULTS)

    entry = ftws.catalog[args.robot]
    settings = dict(resolution=32, bins=60, refine=False) if args.quick else dict(refine=True)  # as `ftws curve`
    cache = out / f"{entry.name}-k{entry.failures}.h5"
    curve = ftws.max_k_curve(entry, cache=cache, progress=not args.quick, **settings)
    print(f"{cache}: {curve.metadata['cache']} (max K {float(np.nanmax(curve.max_k)):.6f}, K_opt {entry.k_opt:.6f})")

    figure = plot_curve_regions(curve, cache.with_suffix(".png"), design_distance=entry.design_distance)
    figure.clear()
    print(f"wrote {cache.with_suffix('.png')}")
    return [cache.with_suffix(".png")]


if __name__ == "__main__":
    main()
