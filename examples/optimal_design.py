"""Optimal fault-tolerant Jacobians for any m, n, realizable revolute ones, and the spatial study of their arms.

    python examples/optimal_design.py [--quick] [--out DIR]

1. ``ftws.optimal_jacobian(m, n)``: equal-norm tight frames meet both bounds (K_1 and the worst relative
   manipulability rho) for every m <= 6; printed for a few sizes, each checked by numpy SVD.
2. ``joints="revolute"`` (m = 6): 6 x 8 meets K_1 = sqrt(2/3); 6 x 7 does not reach sqrt(1/3) from any
   start (``--quick``: the stored best 6 x 7 of the catalog, no search).
3. The spatial study (:mod:`ftws.study.spatial`): one arm per column ordering of the published 6 x 8,
   each measured by r* and its fault-tolerant volume; writes ``spatial_spread.png`` and ``spatial_arms.png``
   with the table.  The full run (``ftws design-study``) writes ``results/optimal/``; ``--quick`` coarse
   grids and two orderings besides the identity, in a temporary folder.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import jax
import numpy as np

import ftws
from ftws.study.spatial import run_study

RESULTS = Path(__file__).resolve().parent.parent / "results" / "optimal"


def worst_reduced_sigma(jac) -> float:
    """K_1 by brute force: numpy SVD of every Jacobian with one column removed."""
    return min(np.linalg.svd(np.delete(jac, i, axis=1), compute_uv=False)[-1] for i in range(jac.shape[1]))


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="no revolute search, a coarse study, a temporary folder")
    parser.add_argument("--out", type=Path, help="folder for the table and figures (default results/optimal)")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    out = args.out or (Path(tempfile.mkdtemp(prefix="ftws-example-")) if args.quick else RESULTS)

    print("m  n  method                          K_1      bound    numpy K_1  worst rho")
    for m, n in ((2, 3), (3, 5), (4, 7), (5, 12), (6, 7), (6, 9)):
        best = ftws.optimal_jacobian(m, n)
        numpy_k = worst_reduced_sigma(best.jacobian)
        print(f"{m}  {n:<2} {best.method:<31} {best.k:.5f}  {best.k_bound:.5f}  {numpy_k:.5f}    {best.rho_min:.5f}")

    if args.quick:
        entry = ftws.catalog["optimal-6x7"]
        print(f"revolute 6 x 7 (catalog optimal-6x7): K_1 = {entry.k_opt:.4f} < sqrt(1/3) = {np.sqrt(1 / 3):.4f}")
    else:
        for n in (7, 8):
            best = ftws.optimal_jacobian(6, n, joints="revolute")
            print(f"revolute 6 x {n}: K_1 = {best.k:.5f}, bound {best.k_bound:.5f}, met: {best.meets_bound}; "
                  f"residuals {best.certificate}")  # fmt: skip

    files = run_study(out, quick=args.quick, log=print)
    for path in files:
        print(f"wrote {path}")
    return files


if __name__ == "__main__":
    main()
