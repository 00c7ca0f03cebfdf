"""Gough-Stewart platforms over their pose workspaces: the octopods [4 4] and [5 3] and the 7-strut [4 3] compared
after any one strut failure (the figures and the table of docs/platforms.md).

    python examples/platforms.py [--quick] [--out DIR]

For each platform two maps, each cached in ``DIR/<name>-platform-<workspace>-k1.h5``: the constant-orientation
workspace (positions at the home orientation) and the total-orientation workspace (positions reachable at every
roll and pitch of -10, 0, +10 degrees); then the share of each reachable volume that keeps rank 6, at least half
its manipulability (rho >= 0.5) and 90% of the best any platform of n struts can keep (the Binet-Cauchy bound),
after any strut failure: ``DIR/platforms.md`` and ``.json``, the
slices of ogsp-4-4, its 3-D view and the comparison figure.  ``--quick``: ogsp-4-4 alone on 4 x 4 x 4 cells in a
temporary folder (two compiles: seconds on an idle machine).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import ftws

RESULTS = Path(__file__).resolve().parent.parent / "results"
PLATFORMS = ("ogsp-4-4", "ogsp-5-3", "ogsp-4-3")
WORKSPACES = ("position", "total-orientation")


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="ogsp-4-4 alone, 4 x 4 x 4 cells, a temporary folder")
    parser.add_argument("--out", type=Path, help="folder for the .h5, .png, .md and .json (default results/)")
    args = parser.parse_args(argv)
    out = args.out or (Path(tempfile.mkdtemp(prefix="ftws-example-")) if args.quick else RESULTS)
    names, cells, workspaces = (
        (PLATFORMS[:1], (4, 4, 4), WORKSPACES[:1]) if args.quick else (PLATFORMS, (10,) * 3, WORKSPACES)
    )

    rows, maps = [], {}
    for name in names:
        for workspace in workspaces:
            result = ftws.platform_map(name, 1, workspace, bins=cells, progress=False,
                                       cache=out / f"{name}-platform-{workspace}-k1.h5")  # fmt: skip
            maps[name, workspace] = result
            rank, half, near = result.keeps_rank(), result.region(0.5), result.region(0.9 * result.bound)
            rows.append(
                dict(
                    platform=name,
                    struts=result.platform.n_struts,
                    workspace=workspace,
                    reachable_cells=int(result.reachable.sum()),
                    reachable_volume=float(result.cell_volumes[result.reachable].sum()),
                    keeps_rank_6=rank.fraction,
                    keeps_half_rho=half.fraction,
                    keeps_near_bound=near.fraction,
                    best_rho=float(result.rho_worst[result.reachable].max()) if result.reachable.any() else None,
                    bound=result.bound,
                    poses=result.grid.size,
                    wall_time_s=result.metadata.get("wall_time_s"),
                )
            )
            print(f"{name:9} {workspace:17} reachable {rows[-1]['reachable_cells']:5} cells; after any strut "
                  f"failure rank 6 in {100 * rank.fraction:5.1f}%, rho >= 0.9 bound in {100 * near.fraction:5.1f}% "
                  f"({result.metadata['cache']})")  # fmt: skip

    table = ["| platform | struts | workspace | reachable cells | volume | rank 6 kept | rho >= 0.5 | rho >= 0.9 bound "
             "| best rho | bound |", "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        best = "-" if r["best_rho"] is None else f"{r['best_rho']:.3f}"
        table.append(f"| {r['platform']} | {r['struts']} | {r['workspace']} | {r['reachable_cells']} | "
                     f"{r['reachable_volume']:.3g} | {100 * r['keeps_rank_6']:.1f}% | {100 * r['keeps_half_rho']:.1f}% "
                     f"| {100 * r['keeps_near_bound']:.1f}% | {best} | {r['bound']:.3f} |")  # fmt: skip
    files = [out / "platforms.md", out / "platforms.json"]
    files[0].write_text("\n".join(table) + "\n", encoding="utf-8")
    files[1].write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")

    first = maps[names[0], "position"]
    figures = [out / f"{names[0]}-platform-position-k1.png", out / f"{names[0]}-platform-position-k1-3d.png",
               out / "platforms-comparison.png"]  # fmt: skip
    ftws.plot_platform_slices(first, figures[0])
    ftws.plot_platform_3d(first, figures[1], threshold=0.9 * first.bound)
    ftws.plot_platform_comparison([maps[n, "position"] for n in names], figures[2])
    for path in files + figures:
        print(f"wrote {path}")
    return figures


if __name__ == "__main__":
    main()
