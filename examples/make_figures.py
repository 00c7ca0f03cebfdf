"""Regenerate every figure of the README and the docs by running each example script.

    python examples/make_figures.py            # into results/ (cached results are loaded, the rest computed)
    python examples/make_figures.py --quick    # every script on small grids, into one temporary folder
    python examples/make_figures.py --only locked_ftws spatial_section

Without ``--quick`` the planar study takes a few minutes on two CPU cores, and so do the real arms'
curves (``real_arms``, a minute or two per arm); the results already in ``results/`` are loaded from
their files.  The benchmark figure ``results/benchmarks.png`` comes from
``python -m benchmarks`` (minutes; ``--with-benchmarks`` runs it too).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
EXAMPLES = (
    "curve_regions",
    "locked_ftws",
    "spatial_section",
    "design_study",
    "measures_vs_numpy",
    "real_arms",
    "spatial_design",
    "dextrous_ftws",
    "platforms",
    "optimal_design",
)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small grids, a temporary folder")
    parser.add_argument("--only", nargs="+", choices=EXAMPLES, default=EXAMPLES, metavar="NAME", help="these only")
    parser.add_argument("--with-benchmarks", action="store_true", help="also run python -m benchmarks (minutes)")
    args = parser.parse_args(argv)
    root = Path(tempfile.mkdtemp(prefix="ftws-figures-")) if args.quick else None
    for name in args.only:
        command = [sys.executable, str(HERE / f"{name}.py")]
        if args.quick:
            (root / name).mkdir()
            command += ["--quick", "--out", str(root / name)]
        start = time.perf_counter()
        print(f"== {name}", flush=True)
        subprocess.run(command, check=True)  # a failing example stops the run with its own traceback
        print(f"== {name}: {time.perf_counter() - start:.1f} s", flush=True)
    if args.with_benchmarks:
        subprocess.run([sys.executable, "-m", "benchmarks"], check=True, cwd=HERE.parent)
    if root is not None:
        print(f"figures under {root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
