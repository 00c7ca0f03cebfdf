"""A platform's pose-workspace map against a numpy pipeline doing the same work: poses/s and their ratio.

    python -m benchmarks.platforms [--cells B] [--quick] [--out results]

ftws: :func:`ftws.platform_map` of ``ogsp-4-4`` (8 struts, k = 1), the total-orientation workspace (each cell's
orientation set a 3 x 3 grid of roll and pitch) over B^3 cells, float32, end to end (the call as a user makes
it, the host work on the winning poses included), timed on its second call (the first compiles), on every
local device.  numpy, on a prefix of the same poses in grid order: M from the poses, the strokes,
``np.linalg.svd(..., compute_uv=False)`` of the 8 reduced M (7 x 6) for K_1, ``np.linalg.det`` of the reduced
and intact M^T M for rho, and ``np.minimum.at`` / ``np.maximum.at`` into the same cells.  Rates are per pose,
so a prefix compares fairly; the ratio is reported, never asserted, twice: by wall seconds (every device of
ftws against one numpy thread) and by CPU seconds (``time.process_time``, every thread of the process summed:
the work per pose, which other load on the machine barely changes).

The default grid is 32^3 cells x 9 orientations (294,912 poses): the call's fixed costs (dispatch, the
host's merge of the per-device carries, the result's per-cell arrays) are then a small part of its time, so
the rate measures the kernel.  At 16^3 (``--cells 16``, 36,864 poses, about 0.1 s on two quiet cores) they
are not.  ``--quick`` is 8^3.  Writes ``OUT/benchmarks-platforms.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

import ftws  # noqa: E402
from benchmarks.run import environment  # noqa: E402  (the machine description of the main suite)
from ftws.platforms.maps import workspace_box  # noqa: E402
from ftws.platforms.model import as_pose  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
NAME = "ogsp-4-4"
CELLS = 32
TILT = np.radians(10)


def ftws_rate(cells: int) -> tuple[float, float, int, dict]:
    """(poses per wall second and per CPU second of the second call, poses, the result's metadata)."""
    args = dict(failures=1, workspace="total-orientation", bins=(cells,) * 3, samples=(3, 3, 1), dtype=np.float32,
                progress=False)  # fmt: skip
    ftws.platform_map(NAME, **args)  # compiles
    start, cpu = time.perf_counter(), time.process_time()
    result = ftws.platform_map(NAME, **args)
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    return result.grid.size / seconds, result.grid.size / cpu, result.grid.size, result.metadata


def numpy_rate(cells: int, poses: int) -> tuple[float, float]:
    """Poses per wall second and per CPU second of the numpy pipeline on the first ``poses`` poses of the grid."""
    gsp = ftws.catalog[NAME].robot
    box = workspace_box(gsp, (0.0, 0.0, 0.0))
    axes = [0.5 * (e[1:] + e[:-1]) for e in (np.linspace(lo, hi, cells + 1) for lo, hi in box)]
    tilts = np.linspace(-TILT, TILT, 3)
    grid = np.stack(np.meshgrid(*axes, tilts, tilts, [0.0], indexing="ij"), axis=-1).reshape(-1, 6)[:poses]
    grid = grid.astype(np.float32)
    cell = np.arange(len(grid)) // 9
    start, cpu = time.perf_counter(), time.process_time()
    p, r = as_pose(grid.astype(np.float64))
    p, r = p.astype(np.float32), r.astype(np.float32)
    base, platform = gsp.base.astype(np.float32), gsp.platform.astype(np.float32)
    rb = np.einsum("pjk,ik->pij", r, platform)
    s = p[:, None, :] + rb - base
    lengths = np.linalg.norm(s, axis=-1)
    u = s / lengths[..., None]
    m = np.concatenate([u, np.cross(rb, u)], axis=-1)  # (P, 8, 6)
    inside = np.all((lengths >= gsp.l_min) & (lengths <= gsp.l_max), axis=-1)
    keep = np.asarray([[i for i in range(8) if i != f] for f in range(8)])
    reduced = m[:, keep, :]  # (P, 8, 7, 6)
    k = np.linalg.svd(reduced, compute_uv=False)[..., -1].min(axis=-1)
    gram = np.einsum("pij,pik->pjk", m, m)
    reduced_gram = np.einsum("pcij,pcik->pcjk", reduced, reduced)
    rho = np.sqrt(np.maximum(np.linalg.det(reduced_gram), 0) / np.linalg.det(gram)[:, None]).min(axis=-1)
    k, rho = np.where(inside, k, -np.inf), np.where(inside, rho, -np.inf)
    n_cells = cells**3
    worst, best = np.full(n_cells, np.inf, np.float32), np.full(n_cells, -np.inf, np.float32)
    rho_worst, rho_best = worst.copy(), best.copy()
    np.minimum.at(worst, cell, k)
    np.maximum.at(best, cell, k)
    np.minimum.at(rho_worst, cell, rho)
    np.maximum.at(rho_best, cell, rho)
    return len(grid) / (time.perf_counter() - start), len(grid) / (time.process_time() - cpu)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=CELLS, help=f"B: B^3 cells (default {CELLS})")
    parser.add_argument("--quick", action="store_true", help="8^3 cells")
    parser.add_argument("--out", type=Path, default=ROOT / "results", help="folder for the .md and .json")
    args = parser.parse_args(argv)
    cells = 8 if args.quick else args.cells
    load = f"{os.getloadavg()[0]:.1f}"
    rate, cpu_rate, poses, meta = ftws_rate(cells)
    baseline, cpu_baseline = numpy_rate(cells, min(poses, 1 << 13))
    row = dict(
        load=load,
        case=f"platform_map {NAME} k=1 total-orientation, {cells}^3 cells x 9 orientations",
        poses=poses,
        ftws_poses_per_s=rate,
        numpy_poses_per_s=baseline,
        ratio=rate / baseline,
        ftws_poses_per_cpu_s=cpu_rate,
        numpy_poses_per_cpu_s=cpu_baseline,
        cpu_ratio=cpu_rate / cpu_baseline,
        dtype="float32",
        chunk_size=meta.get("chunk_size"),
        devices=meta.get("devices"),
        environment=environment(),
    )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "benchmarks-platforms.json").write_text(json.dumps(row, indent=2, default=str) + "\n")
    table = [
        "| case | poses | ftws poses/s | numpy poses/s | ratio | ratio per CPU second |",
        "|---|---|---|---|---|---|",
        f"| {row['case']} | {poses:,} | {rate:,.0f} | {baseline:,.0f} | {row['ratio']:.1f}x "
        f"| {row['cpu_ratio']:.1f}x |",
        "",
        f"float32, end to end (second call; the first compiles), on {', '.join(map(str, meta.get('devices', [])))}; "
        "numpy: batched SVD of the same reduced M, determinants for rho, the same per-cell folds. The ratio is "
        "by wall seconds (every device against one numpy thread), the last column by CPU seconds (every thread "
        f"summed: the work per pose). Machine load (1-minute average) at the start: {row['load']}.",
    ]
    (args.out / "benchmarks-platforms.md").write_text("\n".join(table) + "\n")
    print("\n".join(table))
    return row


if __name__ == "__main__":
    main()
