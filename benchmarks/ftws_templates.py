"""The design templates of the locked-joint FTWS (Paredis & Khosla 1996), as a result table.

For k = 1, 2 (and 3 unless --quick): 2k + 2 equal links of length l give the
disk of radius 2l, 2k + 1 equal links no area (at best one circle), and every
FTWS boundary radius is a critical value |a_1 +- ... +- a_n|.  Writes
``results/ftws_templates.md`` and ``.csv`` (with the wall time of each row),
the figures ``results/ftws_equal-4r_k1.png`` and ``results/ftws_equal-5r_k2.png``,
and, unless --no-spatial, the 5-DOF spatial arm's cross-section
(``results/pk1996-5dof-ftws-k1.h5`` and ``.png``).

    python benchmarks/ftws_templates.py [--quick] [--no-spatial] [--out results]
"""

from __future__ import annotations

import argparse
import csv
import itertools
import time
from pathlib import Path

import jax
import numpy as np

import ftws


def signed_sums(lengths) -> np.ndarray:
    """Every |a_1 +- ... +- a_n|, enumerated here (independent of ftws.critical_radii)."""
    a = np.asarray(lengths, float)
    return np.abs(np.array(list(itertools.product((1.0, -1.0), repeat=a.size))) @ a)


def row(lengths, k, expected, template):
    start = time.perf_counter()
    result = ftws.locked_joint_ftws(ftws.Planar(lengths), k, progress=False, dtype=np.float64)
    wall = time.perf_counter() - start
    critical = signed_sums(lengths)
    boundaries = [
        (value, raw, kind)
        for value, raw, kind in zip(result.annuli.ravel(), result.raw_annuli.ravel(), result.boundary_kind.ravel())
        if kind != "centre"
    ]
    # The grid's boundaries before snapping, and how far each is from the nearest critical value.
    raw_gap = max((float(np.min(np.abs(critical - raw))) for _, raw, _ in boundaries), default=0.0)
    on_critical = all(np.min(np.abs(critical - value)) < 1e-12 for value, _, _ in boundaries)
    return {
        "links": "(" + ", ".join(f"{a:g}" for a in lengths) + ")",
        "n": len(lengths),
        "k": k,
        "template": template,
        "FTWS": result.describe(),
        "expected (published)": expected,
        "matches": "yes" if result.describe() == expected else "NO",
        "has area": "yes" if result.has_area else "no",
        "boundary radii": ", ".join(f"{value:.6g}" for value, _, _ in boundaries) or "-",
        "all boundaries critical": "yes" if on_critical else "NO",
        "raw gap to critical": f"{raw_gap:.1e}",
        "area / reach disk": f"{result.area_fraction:.4f}",
        "critical radii": ", ".join(f"{r:g}" for r in result.critical_radii),
        "lock grid": f"{result.lock_resolution}^{k} x {len(result.failure_sets)} sets",
        "wall s": f"{wall:.2f}",  # the first arm of each (n, k) includes compiling
    }, result


def planar_rows(quick: bool):
    out = []
    ks = (1, 2) if quick else (1, 2, 3)
    for k in ks:
        for length in (1.0, 0.5):
            n = 2 * k + 2
            out.append(row((length,) * n, k, f"disk r <= {2 * length:g}", f"2k + 2 = {n}, l = {length:g}"))
        n = 2 * k + 1
        out.append(row((1.0,) * n, k, "circle r = 1", f"2k + 1 = {n}, l = 1"))
    return out


def markdown(rows, columns) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(str(r[c]) for c in columns) + " |")
    return "\n".join(lines)


def save_small(fig, path: Path, dpi: int = 110):
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    print(f"wrote {path}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="results", type=Path)
    parser.add_argument("--quick", action="store_true", help="k = 1, 2 only")
    parser.add_argument("--no-spatial", action="store_true", help="skip the 5-DOF spatial cross-section")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    args.out.mkdir(parents=True, exist_ok=True)

    results = planar_rows(args.quick)
    rows = [r for r, _ in results]
    columns = list(rows[0])
    with open(args.out / "ftws_templates.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {args.out / 'ftws_templates.csv'}")

    # A boundary that is not a critical value: k = 2, a run of three links closing into a triangle.
    closure, closure_result = row(
        (0.292, 0.783, 0.942, 0.974, 0.212, 0.891), 2, "annulus 1.304 <= r <= 1.395", "counterexample"
    )
    kinds = ", ".join(
        f"{v:.6g} {k}" for v, k in zip(closure_result.annuli.ravel(), closure_result.boundary_kind.ravel())
    )
    shown = [
        "links",
        "k",
        "template",
        "FTWS",
        "expected (published)",
        "matches",
        "boundary radii",
        "all boundaries critical",
        "raw gap to critical",
        "area / reach disk",
        "lock grid",
        "wall s",
    ]
    device = jax.devices()[0]
    text = [
        "# Locked-joint FTWS: design templates",
        "",
        "Written by `benchmarks/ftws_templates.py` with ftws " + ftws.__version__ + f", JAX {jax.__version__}, "
        f"float64, on {device.platform} ({device.device_kind}).",
        "FTWS of planar arms with k locked joints at any angles (`ftws.locked_joint_ftws`, default lock grids). "
        "`raw gap to critical`: how far the boundaries found on the lock grid were from the nearest critical "
        "value |a1 +- ... +- an| before snapping; `all boundaries critical`: every snapped boundary is one "
        "(a disk's centre r = 0 is not a boundary). `wall s`: the first arm of each shape includes compiling.",
        "",
        markdown(rows, shown),
        "",
        "2k + 2 equal links of length l give the disk of radius 2l, 2k + 1 give no area (the circle r = l); every "
        "boundary is a critical value, and the grid finds it there before any snapping.",
        "",
        "For k >= 2 this last property is not general: a run of three or more links between locked joints can "
        "close into a polygon, and then a boundary is a signed sum of the other links only (a *closure value*). "
        f"Links {closure['links']}, k = 2: FTWS = {closure['FTWS']} (boundaries {kinds}); "
        "0.292 + 0.212 + 0.891 = 1.395 is no |a1 +- ... +- a6|.",
        "",
    ]
    (args.out / "ftws_templates.md").write_text("\n".join(text))
    print(f"wrote {args.out / 'ftws_templates.md'}")

    for lengths, k, name in (((1.0,) * 4, 1, "ftws_equal-4r_k1.png"), ((1.0,) * 5, 2, "ftws_equal-5r_k2.png")):
        result = next(res for r, res in results if r["n"] == len(lengths) and r["k"] == k and res.reach == len(lengths))
        result.name = f"equal-{len(lengths)}r"
        save_small(ftws.plot_locked_ftws(result), args.out / name)

    if not args.no_spatial:
        start = time.perf_counter()
        spatial = ftws.spatial_ftws(
            ftws.catalog["pk1996-5dof"],
            resolution=64,
            bins=(64, 128),
            critical_resolution=20,
            progress=False,
            dtype=np.float64,
        )
        print(f"pk1996-5dof cross-section in {time.perf_counter() - start:.1f} s")
        ftws.save(spatial, args.out / "pk1996-5dof-ftws-k1.h5")
        fig = ftws.plot_spatial_ftws(spatial)
        ax = fig.axes[0]
        # The published boundary: arcs of the circle of radius 2 about (1, 0) and rho = 2, |z| <= sqrt(3).
        for t in (np.radians(np.linspace(60, 120, 100)), np.radians(np.linspace(240, 300, 100))):
            ax.plot(1 + 2 * np.cos(t), 2 * np.sin(t), color="tab:red", ls="--", lw=1.0, zorder=4)
        ax.plot(
            [2, 2], [-np.sqrt(3), np.sqrt(3)], color="tab:red", ls="--", lw=1.0, zorder=4, label="published boundary"
        )
        ax.legend(loc="upper right", fontsize=6, frameon=True, framealpha=0.85)
        save_small(fig, args.out / "pk1996-5dof-ftws-k1.png")


if __name__ == "__main__":
    main()
