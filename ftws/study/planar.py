"""The planar study of Ben-Gharbia, Maciejewski & Roberts (2014), reproduced: designs, regions, radial paths.

Every design from the optimal 3R (one failure) and 4R (two failures)
Jacobians, named by the paper's Robot numbers: refined max-K curves, the
fault-tolerant region at K_opt (at three tolerances, and at 90% of K_opt),
every piece of it measured, the radial path across its largest piece
(jumps outward and inward, joint motion, what one branch keeps without
reconfiguration), the least joint motion across that piece at max K, and
one table.  ``ftws paper`` (or :func:`run_study`) writes under ``OUT``:

    study.md, study.csv        the table, one row per design (its largest piece)
    max_k_3r.png               the four 3R curves in one figure
    max_k_4r.png               the fourteen 4R curves, one panel each
    sigmas_<design>.png        per-failure sigma curves of one design
    regions_3r.png             W(K_opt) of the 3R designs as annuli
    path_<design>.png          the arm along its radial path
    motion_<design>.png        the least-motion crossing at its ends and middle
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from pathlib import Path

import jax
import matplotlib
import numpy as np
from matplotlib.figure import Figure

from ftws._version import __version__
from ftws.designs.catalog import catalog
from ftws.kernel.measures import fault_tolerance
from ftws.kinematics.robots import Planar
from ftws.maps.curve import max_k_curve
from ftws.maps.paths import (
    MOTION_JUMP_ANGLE,
    MOTION_RESOLUTION,
    MOTION_TOLERANCE,
    SAMPLES_PER_BIN,
    measure_pieces,
    minimum_joint_motion,
    radial_path,
)
from ftws.maps.refine import max_k_at
from ftws.plot.curve import plot_curve
from ftws.plot.paths import plot_minimum_motion, plot_path
from ftws.plot.regions import plot_regions, shade_regions
from ftws.plot.style import STYLE, save_figure
from ftws.results.regions import ft_regions

DESIGNS_3R = tuple(f"bg2014-3r-{i}" for i in range(1, 5))
DESIGNS_4R = tuple(f"bg2014-4r-{i}" for i in range(1, 15))
# Chosen for a 2-core CPU: the scans take seconds, the refinement the rest.
RESOLUTION_3R = 256
RESOLUTION_4R = 64
BINS = 200
SIGMA_DESIGN = "bg2014-3r-4"
PATH_DESIGN = "bg2014-3r-4"
MOTION_DESIGNS = ("bg2014-3r-4", "bg2014-4r-5")
# Relative tolerances of "M_k >= K_opt": on a plateau at exactly K_opt the area depends on it.
TOLERANCES = (1e-9, 1e-6, 1e-4)
TABLE_RTOL = 1e-9
DPI = 120

COLUMNS = (
    ("design", "design"),
    ("links", "links"),
    ("k", "k"),
    ("reach", "reach"),
    ("k_opt", "K_opt"),
    ("k_design_q", "K at design q"),
    ("m_design", "max K at design distance"),
    ("max_k", "max K"),
    ("d_max_k", "first at distance"),
    ("area_kopt", "FT area @K_opt"),
    ("area_rtol_1e-6", "FT area, rtol 1e-6"),
    ("area_rtol_1e-4", "FT area, rtol 1e-4"),
    ("pieces_kopt", "pieces"),
    ("design_piece", "design point in"),
    ("piece", "largest piece"),
    ("piece_area", "its area"),
    ("other_pieces", "other pieces"),
    ("area_90", "FT area @0.9 K_opt"),
    ("pieces_90", "pieces @0.9"),
    ("singularities", "jumps outward"),
    ("jumps_out", "at"),
    ("jumps_in", "jumps inward at"),
    ("motion_deg", "walk joint motion (deg)"),
    ("reconfig_deg", "of it reconfiguration"),
    ("min_motion_deg", "least joint motion (deg)"),
    ("min_motion_split", "per joint"),
    ("min_jumps", "its jumps"),
    ("inner_kept_area", "no reconfiguration, from the inner edge"),
    ("inner_kept_fraction", "of the piece"),
    ("kept_area", "no reconfiguration, best single branch"),
    ("kept_fraction", "of the piece"),
)


@dataclasses.dataclass
class Study:
    rows: list
    curves: dict
    regions: dict
    paths: dict
    motions: dict
    settings: dict
    files: list


def _links(entry) -> str:
    text = entry.description
    return (
        text[text.index("(") + 1 : text.index(")")]
        if "(" in text
        else ", ".join(f"{a:.4g}" for a in entry.robot.lengths)
    )


def _annulus(r) -> str:
    return f"{r[0]:.4f}..{r[1]:.4f}"


def _distances(values) -> str:
    return " ".join(f"{v:.3f}" for v in values) or "-"


def _row(name, entry, curve, regions, extra, path, motion) -> dict:
    """One table row: the design, its W(K_opt), and the crossing of its largest piece."""
    # Many designs sit on a plateau at max K, equal to rounding: report where it is first reached.
    peak = np.nanmax(curve.max_k)
    best = int(np.argmax(curve.max_k >= peak * (1 - 1e-9)))
    measured = extra["measured"]
    others = [
        f"{_annulus(regions.annuli[i])} ({100 * regions.piece_area_fractions[i]:.1f}%"
        f"{'' if measured.positive[i] else ', zero area'})"
        for i in range(regions.pieces)
        if i != path.piece
    ]
    design = regions.design_piece
    return {
        "design": name,
        "links": _links(entry),
        "k": entry.failures,
        "reach": float(curve.bin_edges[-1]),
        "k_opt": entry.k_opt,
        "k_design_q": extra["k_design_q"],
        "m_design": extra["m_design"],
        "max_k": float(curve.max_k[best]),
        "d_max_k": float(curve.argmax_distance[best]),
        "area_kopt": regions.area_fraction,
        "area_rtol_1e-6": extra["areas"][1e-6],
        "area_rtol_1e-4": extra["areas"][1e-4],
        "pieces_kopt": regions.pieces,
        "design_piece": "outside W"
        if design is None
        else ("the largest" if design == path.piece else _annulus(regions.annuli[design]))
        + ("" if design is None or measured.positive[design] else " (zero area)"),
        "piece": "-" if path.annulus is None else _annulus(path.annulus),
        "piece_area": path.area_fraction,
        "other_pieces": "; ".join(others) or "-",
        "area_90": extra["regions_90"].area_fraction,
        "pieces_90": extra["regions_90"].pieces,
        "singularities": path.algorithmic_singularities,
        "jumps_out": _distances(path.jump_distances),
        "jumps_in": _distances(path.inward_jump_distances),
        "motion_deg": path.joint_motion_deg,
        "reconfig_deg": path.reconfiguration_deg,
        "min_motion_deg": motion.joint_motion_deg,
        "min_motion_split": " + ".join(f"{a:.0f}" for a in motion.joint_motion_per_joint_deg),
        "min_jumps": int(motion.jumps.size),
        "inner_kept_area": path.inner_kept_area_fraction,
        "inner_kept_fraction": path.inner_kept_fraction,
        "kept_area": path.follow_kept_area_fraction,
        "kept_fraction": path.follow_kept_fraction,
    }


def _format(key, value) -> str:
    if isinstance(value, str):
        return value
    if key.startswith("area") or key in (
        "piece_area",
        "kept_area",
        "kept_fraction",
        "inner_kept_area",
        "inner_kept_fraction",
    ):
        return f"{100 * value:.1f}%"
    if key.endswith("_deg"):
        return f"{value:.1f}"
    if isinstance(value, (int, np.integer)):
        return str(value)
    return f"{value:.6f}"


def write_table(rows, out: Path, settings: dict) -> tuple[Path, Path]:
    """study.csv (full precision) and study.md (formatted, with how it was made)."""
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out / "study.csv", out / "study.md"
    with open(csv_path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=[key for key, _ in COLUMNS])
        writer.writeheader()
        for row in rows:
            writer.writerow({key: row[key] for key, _ in COLUMNS})
    lines = [
        "# The planar study (Ben-Gharbia, Maciejewski & Roberts 2014), reproduced by ftws",
        "",
        f"Refined max-K curves: 3R grid {settings['resolution_3r']}^2, 4R grid {settings['resolution_4r']}^3, "
        f"{settings['bins']} distance bins, float64; fault-tolerant regions W(K_opt) and radial paths. "
        f"ftws {settings['ftws_version']}, JAX {settings['jax_version']} on {settings['devices']}; "
        f"{settings['wall_time_s']:.0f} s.",
        "",
        "Designs are named by the paper's Robot numbers (Robots 10 and 11, whose order the paper does not fix, "
        "keep the order by reach). One row per design, for the largest piece of its W(K_opt).",
        "",
        "- *K at design q*: K_k at the design configuration (equals K_opt); *max K at design distance*: M_k at "
        "the design distance exactly; *max K*: the curve's peak; *first at distance*: the smallest distance "
        "reaching it (to 1e-9; many designs sit on a plateau at max K).",
        "- *FT area*: area of W(tau) = {p : M_k(|p|) >= tau (1 - rtol)} over the reach disk, radii to one bin "
        f"(reach / {settings['bins']}); the table's W uses rtol = {settings['rtol']:g}; the next two columns "
        "show how the area moves with the tolerance where M_k sits on a plateau at K_opt. *pieces*: its annuli; "
        "*design point in*: the annulus holding the design distance; *zero area*: none of "
        f"{settings['samples']} distances per bin across it reaches K_opt (M_k solved there): an isolated "
        "maximum that touches K_opt. *other pieces*: the remaining annuli, with their areas.",
        "- *jumps outward* (*at*: the radii) and *jumps inward at*: algorithmic singularities, where the walk that "
        "stays at max K while crossing the largest piece from its inner to its outer edge (or back) jumps to "
        "another branch of maximizers; a jump is forced only where no single branch keeps the piece (*best single "
        "branch* below 100% of it). *walk joint motion*: sum over joints of the integral of "
        "|d theta| (joint 1 "
        "included, the end effector on a ray) along that outward walk, reconfigurations included.",
        f"- *least joint motion*: the shortest path over the maximizing set (configurations at max K to "
        f"{settings['motion_tolerance']:g}, from a grid of {settings['motion_resolution']} per joint polished by "
        "local maximization, mirror images included), by dynamic programming over the bins; *per joint*: its "
        f"split over joints 1..n; *its jumps*: steps moving a joint by more than {settings['motion_jump_deg']:.0f} "
        "deg. Where max K is a plateau the walk's motion is one optimizer's choice; this is what the crossing "
        "needs (within the sampling).",
        "- *no reconfiguration, from the inner edge* (the paper's definition): the arm starts at the piece's inner "
        "edge (the side of the design point) at max K and follows that branch of local maxima continuously "
        "outward, never reconfiguring; it keeps the piece from the inner edge to where K on the branch first "
        "falls below K_opt. *no reconfiguration, best single branch*: the largest sub-annulus over which any one "
        "branch of local maxima, followed continuously both ways, keeps K >= K_opt (best starting branch). Both "
        "as a share of the reach disk (like the FT area) and of the piece.",
        "",
        "| " + " | ".join(title for _, title in COLUMNS) + " |",
        "|" + "|".join("---" for _ in COLUMNS) + "|",
    ]
    for row in rows:
        lines.append("| " + " | ".join(_format(key, row[key]) for key, _ in COLUMNS) + " |")
    md_path.write_text("\n".join(lines) + "\n")
    return csv_path, md_path


# ----------------------------------------------------------------- figures
def _curves_figure(curves, regions, names, path, *, panels: bool, title: str):
    with matplotlib.rc_context(STYLE):
        if panels:
            cols = 5
            rows = math.ceil(len(names) / cols)
            fig = Figure(figsize=(11.0, 2.0 * rows + 0.4), layout="constrained")
            axes = fig.subplots(rows, cols, sharey=True).ravel()
            for ax in axes[len(names) :]:
                ax.set_axis_off()
        else:
            fig = Figure(figsize=(7.0, 3.8), layout="constrained")
            ax = fig.add_subplot()
            axes = [ax] * len(names)
        colours = matplotlib.colormaps["tab10"]
        for i, (name, ax) in enumerate(zip(names, axes)):
            curve = curves[name]
            colour = "k" if panels else colours(i)
            ax.plot(
                curve.argmax_distance,
                curve.max_k,
                color=colour,
                lw=1.3,
                label=f"{name} (reach {curve.bin_edges[-1]:.3g})",
            )
            if panels:
                shade_regions(ax, regions[name])
                ax.axhline(curve.k_opt, color="0.35", ls="--", lw=0.8)
                ax.set_title(f"{name.replace('bg2014-', '')}: {regions[name].area_fraction:.0%} at K_opt", fontsize=7.5)
                ax.set_xlim(0, float(curve.bin_edges[-1]))
        first = curves[names[0]]
        if not panels:
            ax.axhline(first.k_opt, color="0.35", ls="--", lw=1.0, label=f"K_opt = {first.k_opt:.4g}")

            d0 = catalog[names[0]].design_distance
            ax.axvline(d0, color="0.35", ls=":", lw=1.0, label=f"design |p| = {d0:.4g}")
            ax.legend(loc="upper right", frameon=False)
            ax.set_xlim(0, max(float(curves[n].bin_edges[-1]) for n in names))
            ax.set_xlabel(r"distance from the base $d = |p|$")
            ax.set_ylabel(rf"$M_{{{first.failures}}}(d)$")
        else:
            fig.supxlabel(r"distance from the base $d = |p|$", fontsize=8)
            fig.supylabel(rf"$M_{{{first.failures}}}(d)$ (dashed: $K_{{opt}}$; shaded: $W(K_{{opt}})$)", fontsize=8)
        for ax in set(axes):
            ax.set_ylim(bottom=0)
        fig.suptitle(title, fontsize=9)
    _save(fig, path)


def _regions_figure(regions, names, path):
    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(10.0, 2.9), layout="constrained")
        for ax, name in zip(fig.subplots(1, len(names), squeeze=False)[0], names):
            plot_regions(regions[name], ax=ax, title=f"{name}: {regions[name].area_fraction:.1%}")
    _save(fig, path)


def _save(fig, path):
    save_figure(fig, path, dpi=DPI)  # ~120 dpi keeps results/ small


def planar_designs() -> list[str]:
    """The catalog designs the study takes: the planar arms with a known K_opt (its regions are annuli of the
    plane, its paths radial in it)."""
    return [name for name, entry in catalog.items() if entry.k_opt is not None and isinstance(entry.robot, Planar)]


def check_designs(names) -> list[str]:
    """``names`` as a list, or a ValueError naming the first one the study cannot take (not a catalog design
    with a known K_opt, or not a planar arm) and listing the ones it takes."""
    names = list(names)
    unknown = [n for n in names if n not in catalog or catalog[n].k_opt is None]
    if unknown:
        raise ValueError(f"not catalog designs with a known K_opt: {', '.join(unknown)}")
    accepted = planar_designs()
    for name in names:
        if name not in accepted:
            raise ValueError(
                f"{name!r} is a {type(catalog[name].robot).__name__} arm, not a planar one; the planar study "
                f"takes {', '.join(accepted)}"
            )
    return names


# ------------------------------------------------------------------- study
def run_study(
    out="results/paper",
    *,
    resolution_3r: int = RESOLUTION_3R,
    resolution_4r: int = RESOLUTION_4R,
    bins: int = BINS,
    designs=None,
    progress: bool = True,
    log=print,
) -> Study:
    """Compute every design's curve, regions and path; write the table and figures under ``out``."""
    start = time.perf_counter()
    out = Path(out)
    names = check_designs(DESIGNS_3R + DESIGNS_4R if designs is None else designs)
    curves, regions, paths, motions, rows = {}, {}, {}, {}, []
    for name in names:
        entry = catalog[name]
        resolution = resolution_3r if entry.robot.n_joints == 3 else resolution_4r
        t = time.perf_counter()
        curve = max_k_curve(entry, resolution=resolution, bins=bins, refine=True, dtype=np.float64, progress=progress)
        region = ft_regions(curve, rtol=TABLE_RTOL)
        path = radial_path(curve, region)
        motion = minimum_joint_motion(curve, region, radial=path)
        extra = {
            "m_design": float(max_k_at(curve, [entry.design_distance])[0][0]),
            "k_design_q": float(
                fault_tolerance(entry.robot, np.asarray(entry.design_q)[None], entry.failures, dtype=np.float64)[0]
            ),
            "areas": {rtol: ft_regions(curve, rtol=rtol).area_fraction for rtol in TOLERANCES},
            "regions_90": ft_regions(curve, fraction=0.9, rtol=TABLE_RTOL),
            "measured": measure_pieces(curve, region),
        }
        rows.append(_row(name, entry, curve, region, extra, path, motion))
        curves[name], regions[name], paths[name], motions[name] = curve, region, path, motion
        if log:
            log(
                f"{name}: max K {rows[-1]['max_k']:.6f}, W(K_opt) {region.area_fraction:.1%} in "
                f"{region.pieces} piece(s), {path.algorithmic_singularities} jump(s), least motion "
                f"{motion.joint_motion_deg:.0f} deg, {time.perf_counter() - t:.1f} s"
            )
    settings = {
        "resolution_3r": resolution_3r,
        "resolution_4r": resolution_4r,
        "bins": bins,
        "rtol": TABLE_RTOL,
        "samples": SAMPLES_PER_BIN,
        "motion_tolerance": MOTION_TOLERANCE,
        "motion_resolution": "/".join(f"{r} ({n}R)" for n, r in sorted(MOTION_RESOLUTION.items())),
        "motion_jump_deg": math.degrees(MOTION_JUMP_ANGLE),
        "ftws_version": __version__,
        "jax_version": jax.__version__,
        "devices": ", ".join(str(d) for d in jax.devices()),
        "wall_time_s": time.perf_counter() - start,
    }
    files = list(write_table(rows, out, settings))
    in_3r = [n for n in DESIGNS_3R if n in curves]
    in_4r = [n for n in DESIGNS_4R if n in curves]
    if in_3r:
        files.append(out / "max_k_3r.png")
        _curves_figure(
            curves,
            regions,
            in_3r,
            files[-1],
            panels=False,
            title="3R designs, one locked joint: max K against distance",
        )
        files.append(out / "regions_3r.png")
        _regions_figure(regions, in_3r, files[-1])
    if in_4r:
        files.append(out / "max_k_4r.png")
        _curves_figure(
            curves,
            regions,
            in_4r,
            files[-1],
            panels=True,
            title="4R designs, two locked joints: max K against distance",
        )
    for name, kind in ((SIGMA_DESIGN, "sigmas"), (PATH_DESIGN, "path")):
        if name not in curves:
            name = names[0]
        files.append(out / f"{kind}_{name}.png")
        design = catalog[name].design_distance
        if kind == "sigmas":
            fig = plot_curve(curves[name], design_distance=design)
        else:
            fig = plot_path(curves[name], paths[name])
        _save(fig, files[-1])
    for name in MOTION_DESIGNS:
        if name in curves:
            files.append(out / f"motion_{name}.png")
            _save(plot_minimum_motion(curves[name], motions[name]), files[-1])
    return Study(rows, curves, regions, paths, motions, settings, files)
