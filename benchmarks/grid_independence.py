"""Grid independence of refined max-K curves: resolution 48 against 256 on every bg2014 design.

For each 3R (one failure) and 4R (two failures) design of the catalog,
refined curves from a 48-point and a 256-point grid per joint, on the
same bins, and their largest difference.  Writes
``OUT/grid_independence.md`` and ``.csv``.  Reported, never asserted
(tests/test_refine.py asserts it on fewer bins).

    python benchmarks/grid_independence.py [--bins 200] [--out results/paper] [--designs NAME ...]
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import jax  # noqa: E402
import numpy as np  # noqa: E402

import ftws  # noqa: E402
from ftws.study.planar import DESIGNS_3R, DESIGNS_4R  # noqa: E402

TOL = 1e-6


def compare(name, bins, resolutions=(48, 256)):
    curves, seconds = [], []
    for res in resolutions:
        start = time.perf_counter()
        curves.append(ftws.max_k_curve(name, resolution=res, bins=bins, refine=True, dtype=np.float64, progress=False))
        seconds.append(time.perf_counter() - start)
    a, b = curves
    diff = np.abs(a.max_k - b.max_k)
    worst = int(np.nanargmax(diff))
    off = diff > TOL
    return {
        "design": name,
        "k": a.failures,
        "bins": bins,
        "max abs diff": float(np.nanmax(diff)),
        f"bins > {TOL:g}": int(off.sum()),
        "where (distance)": ", ".join(f"{d:.3f}" for d in a.distance[off][:6]) + (" ..." if off.sum() > 6 else ""),
        "worst bin (distance)": float(a.distance[worst]),
        "better there": "256" if b.max_k[worst] > a.max_k[worst] else "48",
        "time 48 (s)": seconds[0],
        "time 256 (s)": seconds[1],
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=Path("results/paper"), type=Path)
    parser.add_argument("--bins", default=200, type=int)
    parser.add_argument("--designs", nargs="+", default=list(DESIGNS_3R + DESIGNS_4R))
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    rows = []
    for name in args.designs:
        rows.append(compare(name, args.bins))
        print(
            ", ".join(f"{k}: {v:.3g}" if isinstance(v, float) else f"{k}: {v}" for k, v in rows[-1].items()), flush=True
        )
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "grid_independence.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    agree = sum(r[f"bins > {TOL:g}"] == 0 for r in rows)
    lines = [
        f"# Refined max-K curves: grid 48 against 256 per joint, {args.bins} bins, float64",
        "",
        f"{agree} of {len(rows)} designs agree to {TOL:g} in every bin. ftws {ftws.__version__}, JAX "
        f"{jax.__version__} on {', '.join(str(d) for d in jax.devices())}.",
        "",
        "| " + " | ".join(rows[0]) + " |",
        "|" + "---|" * len(rows[0]),
    ]
    for r in rows:
        lines.append(
            "| "
            + " | ".join(
                f"{v:.2e}" if k == "max abs diff" else f"{v:.3f}" if isinstance(v, float) else str(v)
                for k, v in r.items()
            )
            + " |"
        )
    (args.out / "grid_independence.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out / 'grid_independence.md'}")


if __name__ == "__main__":
    main()
