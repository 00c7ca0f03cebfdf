"""Global analysis of the 8R design of Ben-Gharbia et al. (2014, Section VI): M(r) about the design point.

    python examples/spatial_design.py [--quick] [--out DIR]

M(r) = max { K_1(q) : |p(q) - p0| = r } over every orientation, p0 the design point (the end effector
at the design configuration q0, where K_1 = K_opt = sqrt(2/3)).  Two lower bounds from joint grids:

* ``ftws.max_k_curve(..., center=p0)``: all eight joints gridded (p0 is off joint 1's axis);
* the (rho, z) max-K map (joints 2..8 gridded): K does not depend on theta_1, and turning joint 1 moves
  a tip at (rho, z) over distances sqrt((rho - 1)^2 + z^2) .. sqrt((rho + 1)^2 + z^2) from
  p0 = (1, 0, 0), so each cell's best K holds over that whole interval of r (theta_1 exact).

Writes ``bg2014-8dof-global-k1.json`` (r*, the largest r up to which the bound stays >= 0.9 K_opt, and
the configuration there) and ``bg2014-8dof-global-k1.png`` (the curve, and the arm at q0 and there).
The grids and the branch take about 20 minutes on two busy CPU cores; ``--quick``: coarse grids and no
branch, in a temporary folder.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import jax
import matplotlib.pyplot as plt
import numpy as np

import ftws
from ftws.designs.screws import rebased_at
from ftws.maps.refine import follow_branch
from ftws.plot.style import save_figure

RESULTS = Path(__file__).resolve().parent.parent / "results"
FRACTION = 0.9


def circle_bound(robot, q, k, p0, edges):
    """Per r bin, the best K of configurations q (N, n) (K values k (N,)) whose tip circle about the base
    axis meets the bin, and the configuration turned to a distance inside the bin.

    Each configuration, turned about joint 1, reaches every r between its nearest and farthest
    distance from p0 (which lies at distance |p0_xy| from the axis, at height p0_z), with the same K.
    """
    ok = np.isfinite(k)
    q, k = q[ok], k[ok]
    tip = np.asarray(ftws.position(robot, q))
    rho, z = np.hypot(tip[:, 0], tip[:, 1]), tip[:, 2]
    rho0, z0 = np.hypot(p0[0], p0[1]), p0[2]
    near, far = np.hypot(rho - rho0, z - z0), np.hypot(rho + rho0, z - z0)
    best = np.full(len(edges) - 1, np.nan)
    best_q = np.full((len(edges) - 1, q.shape[1]), np.nan)
    for b in range(len(edges) - 1):
        meets = (near <= edges[b + 1]) & (far >= edges[b])
        if meets.any():
            i = int(np.argmax(np.where(meets, k, -np.inf)))
            r = np.clip(0.5 * (edges[b] + edges[b + 1]), max(edges[b], near[i]), min(edges[b + 1], far[i]))
            best[b], best_q[b] = k[i], turned_to(robot, q[i], p0, r)
    return best, best_q


def turned_to(robot, q, p0, r):
    """q with theta_1 changed so that the tip lies at distance r from p0 (r within the tip circle's range)."""
    tip = np.asarray(ftws.position(robot, q))
    rho, z, azimuth = np.hypot(tip[0], tip[1]), tip[2], np.arctan2(tip[1], tip[0])
    rho0, az0 = np.hypot(p0[0], p0[1]), np.arctan2(p0[1], p0[0])
    cos_gap = (rho**2 + rho0**2 + (z - p0[2]) ** 2 - r**2) / (2 * rho * rho0)
    out = np.array(q, dtype=np.float64)
    out[0] += az0 + np.arccos(np.clip(cos_gap, -1, 1)) - azimuth
    return out


def branch_from_design(robot, q0, p0, edges):
    """K along the branch of local maxima through the design configuration, bin by bin outward from r = 0.

    The arm rebased at p0 (:func:`ftws.designs.screws.rebased_at`) has |p| = |p - p0|, so the curve
    refinement's continuation (:func:`ftws.maps.refine.follow_branch`) follows it in r.
    """
    rebased = rebased_at(robot, p0)
    grid = ftws.joint_grid(rebased, 2)  # all joints, full turns: only its joint ranges are used
    q, k, _ = follow_branch(rebased, 1, q0, edges[:-1], edges[1:], grid=grid)
    k = np.where(np.isfinite(k), k, np.nan)
    return k, np.where(np.isfinite(k)[:, None], q, np.nan)


def holds_up_to(edges, bound, threshold):
    """The upper edge of the last bin of the run of bins from r = 0 where bound >= threshold (0: none)."""
    good = np.isfinite(bound) & (bound >= threshold)
    bad = np.nonzero(~good)[0]
    last = (bad[0] if bad.size else len(good)) - 1
    return float(edges[last + 1]) if last >= 0 else 0.0, last


def draw_arm(ax, robot, q, **style):
    pts = np.asarray(ftws.joint_positions(robot, q))
    ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", ms=3, **style)
    return pts


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse grids, no branch, a temporary folder")
    parser.add_argument("--out", type=Path, help="folder for the .json, .h5 and .png (default results/)")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)  # float64 kinematics; the grids ask for float32 (faster)
    out = args.out or (Path(tempfile.mkdtemp(prefix="ftws-example-")) if args.quick else RESULTS)
    out.mkdir(parents=True, exist_ok=True)
    # Full: 6^8 = 1.7 M configurations for the curve, 8^7 = 2.1 M for the (rho, z) map.
    res_all, res_section, bins, cells = (3, 3, 16, (8, 16)) if args.quick else (6, 8, 200, (96, 192))

    entry = ftws.catalog["bg2014-8dof"]
    robot, q0, k_opt = entry.robot, np.asarray(entry.design_q), float(entry.k_opt)
    p0 = np.round(np.asarray(ftws.position(robot, q0)), 12)  # (1, 0, 0) up to rounding: a clean cache key
    threshold = FRACTION * k_opt
    curve = ftws.max_k_curve(
        entry, 1, resolution=res_all, bins=bins, center=p0, progress=not args.quick, dtype=np.float32,
        cache=out / "bg2014-8dof-center-k1.h5",
    )  # fmt: skip
    section = ftws.max_k_map(entry, 1, resolution=res_section, bins=cells, progress=not args.quick, dtype=np.float32)
    edges = curve.bin_edges
    design_k = float(ftws.fault_tolerance(robot, q0, 1))
    sources = {
        f"all 8 joints gridded ({res_all}^8)": (curve.max_k, curve.argmax_q),
        f"(rho, z) map, theta_1 exact ({res_section}^7)": circle_bound(
            robot, section.argmax_q.reshape(-1, robot.n_joints), section.max_k.reshape(-1), p0, edges
        ),
        "q0 turned about joint 1": circle_bound(robot, q0[None], np.array([design_k]), p0, edges),
    }
    if not args.quick:  # its compilation alone takes minutes
        sources["branch of local maxima through q0"] = branch_from_design(robot, q0, p0, edges)
    stacked_k = np.stack([np.nan_to_num(k, nan=-np.inf) for k, _ in sources.values()])
    winner = np.argmax(stacked_k, axis=0)
    bound = stacked_k[winner, np.arange(bins)]
    bound[~np.isfinite(bound)] = np.nan
    r_star, last = holds_up_to(edges, bound, threshold)
    q_star = list(sources.values())[winner[last]][1][last] if last >= 0 else q0
    # Checked afresh in float64, independently of the grid's float32 values.
    k_star = float(ftws.fault_tolerance(robot, q_star, 1))
    r_of_star = float(np.linalg.norm(np.asarray(ftws.position(robot, q_star)) - p0))

    centres = curve.distance
    summary = {
        "robot": "bg2014-8dof",
        "failures": 1,
        "length_scale": robot.length_scale,
        "k_opt": k_opt,
        "design_k": design_k,
        "design_point": p0.tolist(),
        "threshold": threshold,
        "r_star": r_star,
        "q_star_deg": np.degrees(q_star).tolist(),
        "k_at_q_star": k_star,
        "distance_of_q_star": r_of_star,
        "curve_grid": {"resolution_per_joint": res_all, "joints": 8, "points": curve.grid.size},
        "section_grid": {"resolution_per_joint": res_section, "joints": 7, "cells": list(cells)},
        "bins": bins,
        "bin_width": float(edges[1] - edges[0]),
        "source_at_r_star": list(sources)[winner[last]] if last >= 0 else "design configuration",
        "bound": {"r": centres.tolist(), "M": [None if not np.isfinite(v) else float(v) for v in bound]},
        "note": "grid lower bounds of M(r); r_star is the upper edge of the last r bin of the run from r = 0 "
        "whose bound is >= 0.9 K_opt at these resolutions",
    }
    json_path = out / "bg2014-8dof-global-k1.json"
    json_path.write_text(json.dumps(summary, indent=2) + "\n")
    print(f"wrote {json_path}")
    print(f"r* = {r_star:.4g} (K there {k_star:.4f}, |p - p0| = {r_of_star:.4f}); K_opt = {k_opt:.4f}")

    fig = plt.figure(figsize=(11, 4.6))
    ax = fig.add_subplot(1, 2, 1)
    for label, (k, _) in sources.items():
        ax.plot(centres, k, lw=1, label=label)
    ax.plot(centres, bound, "k", lw=1.6, label="lower bound of M(r)")
    ax.axhline(k_opt, color="0.4", ls=":", lw=1, label="K_opt = sqrt(2/3)")
    ax.axhline(threshold, color="C3", ls="--", lw=1, label="0.9 K_opt")
    ax.axvline(r_star, color="C3", lw=0.8)
    ax.set(xlabel="r = |p - p0| (length unit of the Jacobian)", ylabel="M(r) = max K_1", ylim=(0, 1.05 * k_opt))
    ax.set_xlim(0, edges[-1])
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"bg2014-8dof: r* = {r_star:.3g}")
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    a = draw_arm(ax3, robot, q0, color="C0", label="design configuration q0")
    b = draw_arm(ax3, robot, q_star, color="C3", label=f"at r* (K = {k_star:.3f})")
    ax3.scatter(*p0, color="k", s=20, label="design point p0")
    span = np.ptp(np.vstack([a, b]), axis=0).max() / 2
    mid = np.vstack([a, b]).mean(axis=0)
    ax3.set(xlim=(mid[0] - span, mid[0] + span), ylim=(mid[1] - span, mid[1] + span))
    ax3.set_zlim(mid[2] - span, mid[2] + span)
    ax3.legend(fontsize=7, loc="upper left")
    png = save_figure(fig, out / "bg2014-8dof-global-k1.png", dpi=110)
    print(f"wrote {png}")
    return [png]


if __name__ == "__main__":
    main()
