"""The spatial design study: one optimal full-pose Jacobian, one arm per column ordering, compared globally.

Permuting the columns of a Jacobian keeps every local fault-tolerance
measure (K_1, every relative manipulability) but, read as the screw axes of
an arm from the base to the end effector (:func:`ftws.arm_from_jacobian`),
gives another arm.  The planar study showed that arms sharing one optimal
Jacobian differ globally; this study does the same for spatial arms.  Each
ordering's arm is measured, about its design point p0 (the end effector at
the design configuration q0, where K_1 = K_opt), by

* r*: the distance from p0 up to which a lower bound of
  M(r) = max { K_1(q) : |p(q) - p0| = r } stays >= 0.9 K_opt, from r = 0
  outward.  The bound per r bin is the best of: the (rho, z) max-K map's
  cells (K and (rho, z) do not depend on theta_1, and turning joint 1
  sweeps a cell's tip over a whole interval of r), q0 turned about joint 1,
  and (``branch=True``) the branch of local maxima of K followed outward
  from q0 (:func:`ftws.maps.refine.follow_branch`, the continuation of the
  curve refinement, on the arm rebased at p0);
* the fault-tolerant volume: the volume of W(0.9 K_opt) in that map (a
  (rho, z) cell weighs 2 pi rho d_rho d_z).

Both are grid lower bounds at the stated resolutions.  :func:`run_study`
(``ftws design-study``) writes under ``OUT``:

    spatial_study.md, .csv   one row per ordering (the identity first)
    spatial_study.json       the settings, the rows and each arm's bound of M(r)
    spatial_spread.png       r* against the volume, every ordering; M(r) of the best and worst
    spatial_arms.png         the best and the worst arm drawn at q0
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import time
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from ftws._version import __version__
from ftws.designs.screws import BG2014_JACOBIAN_8DOF, arm_from_jacobian, rebased_at
from ftws.kernel.grid import joint_grid
from ftws.kernel.measures import fault_tolerance
from ftws.kinematics.forward import joint_positions, position
from ftws.maps.max_k_map import max_k_map
from ftws.maps.refine import follow_branch
from ftws.plot.style import STYLE, save_figure

FRACTION = 0.9
DPI = 110


@dataclasses.dataclass(frozen=True)
class Settings:
    """The sizes of one run: ``sample`` random orderings besides the identity (all n! when n! <= sample + 1),
    drawn with ``seed``; the map's ``resolution`` per joint 2..n and ``cells`` (B_rho, B_z); ``bins`` r bins
    on [0, reach + |p0|]; ``branch`` whether the branch of local maxima is followed; ``refine`` whether each
    map cell is raised by local maximization (:func:`ftws.max_k_map`, ``refine=True``); ``samples``
    configurations drawn about q0 (normal, spreads :data:`SAMPLE_SPREADS`) raise the cells their tips fall
    in: a coarse grid alone rarely comes near 0.9 K_opt."""

    sample: int
    seed: int
    resolution: int
    cells: tuple[int, int]
    bins: int
    branch: bool
    refine: bool
    samples: int = 0


QUICK = Settings(sample=2, seed=0, resolution=3, cells=(8, 16), bins=24, branch=False, refine=False, samples=1024)
FULL = Settings(sample=5, seed=0, resolution=4, cells=(16, 32), bins=48, branch=True, refine=False, samples=32768)
# Spreads (radians) of the configurations sampled about q0: a coarse grid rarely comes near 0.9 K_opt,
# the neighbourhood of the design configuration does.
SAMPLE_SPREADS = (0.05, 0.1, 0.2, 0.4, 0.8)


def orderings(n: int, sample: int, seed: int = 0) -> list[tuple[int, ...]]:
    """The identity, then every other permutation of n columns when there are at most ``sample`` of them,
    else ``sample`` distinct random ones (drawn with ``seed``)."""
    identity = tuple(range(n))
    if math.factorial(n) - 1 <= sample:
        return [identity] + [p for p in itertools.permutations(range(n)) if p != identity]
    rng = np.random.default_rng(seed)
    chosen: list[tuple[int, ...]] = [identity]
    while len(chosen) < sample + 1:
        p = tuple(int(i) for i in rng.permutation(n))
        if p not in chosen:
            chosen.append(p)
    return chosen


def circle_bound(robot, q, k, p0, edges):
    """Per r bin (edges (B + 1,)), the best K of configurations q (N, n) with K values k (N,) whose tip,
    turned about joint 1, passes through the bin: (B,) K, NaN where none.

    The tip at (rho, z) turned about the base axis reaches every distance from
    p0 between sqrt((rho - rho0)^2 + dz^2) and sqrt((rho + rho0)^2 + dz^2),
    rho0 = |p0_xy|, with the same K.
    """
    ok = np.isfinite(k)
    tip = np.asarray(position(robot, q[ok]))
    rho, dz = np.hypot(tip[:, 0], tip[:, 1]), tip[:, 2] - p0[2]
    rho0 = math.hypot(p0[0], p0[1])
    near, far = np.hypot(rho - rho0, dz), np.hypot(rho + rho0, dz)
    meets = (near[:, None] <= edges[None, 1:]) & (far[:, None] >= edges[None, :-1])  # (N, B)
    best = np.max(np.where(meets, k[ok][:, None], -np.inf), axis=0, initial=-np.inf)
    return np.where(np.isfinite(best), best, np.nan)


def holds_up_to(edges, bound, threshold) -> float:
    """The upper edge of the last bin of the run of bins from r = 0 where bound >= threshold (0: none)."""
    good = np.isfinite(bound) & (bound >= threshold)
    bad = np.nonzero(~good)[0]
    last = (bad[0] if bad.size else len(good)) - 1
    return float(edges[last + 1]) if last >= 0 else 0.0


def branch_bound(robot, q0, p0, edges):
    """K along the branch of local maxima through q0, bin by bin outward from r = 0 (-inf: left the bin)."""
    rebased = rebased_at(robot, p0)
    grid = joint_grid(rebased, 2)  # every joint, full turns: only its ranges are used
    _, k, _ = follow_branch(rebased, 1, q0, edges[:-1], edges[1:], grid=grid)
    return np.where(np.isfinite(k), k, np.nan)


def with_samples(section, robot, q0, samples: int, seed: int):
    """The map with every cell raised to the best K of the sampled configurations q0 + noise whose tip lies
    in it (a lower bound of M_k too: each sample is a configuration of the arm).  Only ``max_k`` and
    ``argmax_q`` are raised (``sigmas`` stay the grid's): the study reads no more."""
    rng = np.random.default_rng(seed)
    spread = np.repeat(np.asarray(SAMPLE_SPREADS), -(-samples // len(SAMPLE_SPREADS)))[:samples]
    q = q0 + spread[:, None] * rng.standard_normal((samples, q0.size))
    k = np.asarray(fault_tolerance(robot, q, 1, dtype=np.float64))
    tip = np.asarray(position(robot, q))
    i = np.searchsorted(section.rho_edges, np.hypot(tip[:, 0], tip[:, 1]), side="right") - 1
    j = np.searchsorted(section.z_edges, tip[:, 2], side="right") - 1
    inside = (i >= 0) & (i < section.bins[0]) & (j >= 0) & (j < section.bins[1]) & np.isfinite(k)
    best = np.full(section.bins, -np.inf)
    np.maximum.at(best, (i[inside], j[inside]), k[inside])
    raised = best > np.where(np.isfinite(section.max_k), section.max_k, -np.inf)
    argmax_q = section.argmax_q.copy()
    # The configuration of each raised cell: the best sample in it.
    order = np.argsort(k[inside])  # later (larger) writes win
    cells = (i[inside][order], j[inside][order])
    sampled_q = np.full(argmax_q.shape, np.nan)
    sampled_q[cells] = q[inside][order]
    argmax_q[raised] = sampled_q[raised]
    return dataclasses.replace(section, max_k=np.where(raised, best, section.max_k), argmax_q=argmax_q)


def measure_arm(jacobian, ordering, settings: Settings) -> dict:
    """One ordering's arm: its K at q0, r* (with and without the branch) and its W(0.9 K_opt) volume."""
    design = arm_from_jacobian(np.asarray(jacobian)[:, list(ordering)])
    robot, q0 = design.robot, np.asarray(design.design_q)
    p0 = np.asarray(design.design_point, dtype=np.float64)
    k_opt = float(fault_tolerance(robot, q0, 1, dtype=np.float64))
    threshold = FRACTION * k_opt
    section = max_k_map(
        robot, 1, resolution=settings.resolution, bins=settings.cells, refine=settings.refine, grid_check=False,
        progress=False, dtype=np.float32,
    )  # fmt: skip
    if settings.samples:
        section = with_samples(section, robot, q0, settings.samples, settings.seed)
    region = section.region(threshold)
    edges = np.linspace(0.0, robot.reach() + float(np.linalg.norm(p0)), settings.bins + 1)
    grid_bound = circle_bound(robot, section.argmax_q.reshape(-1, robot.n_joints), section.max_k.reshape(-1), p0, edges)
    turned = circle_bound(robot, q0[None], np.array([k_opt]), p0, edges)
    bound = np.fmax(grid_bound, turned)
    row = {
        "ordering": " ".join(str(i + 1) for i in ordering),
        "k_design_q": k_opt,
        "reach": float(robot.reach()),
        "r_star_grid": holds_up_to(edges, bound, threshold),
        "volume": float(region.volume),
        "volume_fraction": float(region.fraction),
    }
    if settings.branch:
        bound = np.fmax(bound, branch_bound(robot, q0, p0, edges))
    row["r_star"] = holds_up_to(edges, bound, threshold)
    return {"row": row, "robot": robot, "q0": q0, "p0": p0, "edges": edges, "bound": bound}


COLUMNS = (
    ("ordering", "columns (joint order)"),
    ("k_design_q", "K_1 at q0"),
    ("reach", "reach"),
    ("r_star", "r* (M >= 0.9 K_opt)"),
    ("r_star_grid", "r*, grid only"),
    ("volume", "FT volume @0.9 K_opt"),
    ("volume_fraction", "of the reachable"),
)


def _text(key, value) -> str:
    return value if isinstance(value, str) else f"{value:.4g}"


def write_table(rows, out: Path, settings: Settings, header: str) -> tuple[Path, Path]:
    csv_path, md_path = out / "spatial_study.csv", out / "spatial_study.md"
    with open(csv_path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow([key for key, _ in COLUMNS])
        writer.writerows([[row[key] for key, _ in COLUMNS] for row in rows])
    lines = [
        "# Spatial design study: one optimal Jacobian, one arm per column ordering",
        "",
        header,
        "",
        f"Settings: {json.dumps(dataclasses.asdict(settings))}; ftws {__version__}.",
        "",
        "| " + " | ".join(title for _, title in COLUMNS) + " |",
        "|" + "---|" * len(COLUMNS),
    ]
    lines += ["| " + " | ".join(_text(key, row[key]) for key, _ in COLUMNS) + " |" for row in rows]
    md_path.write_text("\n".join(lines) + "\n")
    return csv_path, md_path


def _spread_figure(arms, best, worst, k_opt, path):
    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(10.0, 3.8), layout="constrained")
        left, right = fig.subplots(1, 2)
        r = [a["row"]["r_star"] for a in arms]
        v = [a["row"]["volume"] for a in arms]
        left.scatter(r[1:], v[1:], s=18, color="C0", label="a column ordering")
        left.scatter(r[:1], v[:1], s=40, color="k", marker="s", label="identity")
        for i, label, colour in ((best, "best", "C2"), (worst, "worst", "C3")):
            left.annotate(f"{label}: {arms[i]['row']['ordering']}", (r[i], v[i]), fontsize=7, color=colour)
        left.set(xlabel="r*: M(r) >= 0.9 K_opt from the design point out to", ylabel="volume of W(0.9 K_opt)")
        left.legend(frameon=False, fontsize=7)
        for i, label, colour in ((best, "best", "C2"), (worst, "worst", "C3"), (0, "identity", "k")):
            edges = arms[i]["edges"]
            right.step(edges[1:], arms[i]["bound"], where="pre", color=colour, lw=1.1, label=label)
        right.axhline(FRACTION * k_opt, color="0.4", ls="--", lw=0.8, label="0.9 K_opt")
        right.set(xlabel="r = |p - p0|", ylabel="lower bound of M(r)", ylim=(0, 1.1 * k_opt))
        right.legend(frameon=False, fontsize=7)
    save_figure(fig, path, dpi=DPI)


def _arms_figure(arms, best, worst, path):
    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(9.0, 4.2), layout="constrained")
        for slot, (i, label) in enumerate(((best, "best"), (worst, "worst"))):
            ax = fig.add_subplot(1, 2, slot + 1, projection="3d")
            pts = np.asarray(joint_positions(arms[i]["robot"], arms[i]["q0"]))
            ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", ms=3, color="C2" if label == "best" else "C3")
            ax.scatter(*arms[i]["p0"], color="k", s=18)
            span = float(np.ptp(pts, axis=0).max()) / 2
            mid = pts.mean(axis=0)
            ax.set(xlim=(mid[0] - span, mid[0] + span), ylim=(mid[1] - span, mid[1] + span))
            ax.set_zlim(mid[2] - span, mid[2] + span)
            row = arms[i]["row"]
            ax.set_title(f"{label}: columns {row['ordering']}\nr* = {row['r_star']:.3g}, volume {row['volume']:.3g}",
                         fontsize=8)  # fmt: skip
    save_figure(fig, path, dpi=DPI)


def run_study(out, *, quick: bool = False, jacobian=None, settings: Settings | None = None, log=None) -> list[Path]:
    """Run the study and write its table and figures under ``out``; returns the files written.

    ``jacobian`` (6, n) revolute, default the published optimal 6 x 8 of
    Ben-Gharbia et al. (2014) (its identity ordering is ``bg2014-8dof``);
    ``settings`` default :data:`FULL`, or :data:`QUICK` with ``quick``.
    """
    start = time.perf_counter()
    settings = settings or (QUICK if quick else FULL)
    jac = np.asarray(BG2014_JACOBIAN_8DOF if jacobian is None else jacobian, dtype=np.float64)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    arms = []
    for ordering in orderings(jac.shape[1], settings.sample, settings.seed):
        arms.append(measure_arm(jac, ordering, settings))
        if log:
            log(f"columns {arms[-1]['row']['ordering']}: r* = {arms[-1]['row']['r_star']:.4g}, "
                f"volume {arms[-1]['row']['volume']:.4g}")  # fmt: skip
    rows = [a["row"] for a in arms]
    score = [(row["r_star"], row["volume"]) for row in rows]
    best, worst = max(range(len(rows)), key=score.__getitem__), min(range(len(rows)), key=score.__getitem__)
    k_opt = rows[0]["k_design_q"]
    n = jac.shape[1]
    header = (
        f"Jacobian 6 x {n}, K_opt = K_1 at q0 = {k_opt:.4f}; {len(rows)} orderings ("
        + ("all" if len(rows) == math.factorial(n) else f"the identity and {len(rows) - 1} drawn at random")
        + f"); best {rows[best]['ordering']} (r* = {rows[best]['r_star']:.3g}), worst {rows[worst]['ordering']} "
        f"(r* = {rows[worst]['r_star']:.3g}). Lower bounds from grids of {settings.resolution}^{n - 1} "
        "configurations"
        + (", each map cell refined" if settings.refine else "")
        + (f", {settings.samples} configurations sampled about q0" if settings.samples else "")
        + (", and the branch of local maxima through q0." if settings.branch else ".")
    )
    files = list(write_table(rows, out, settings, header))
    summary = {
        "jacobian": jac.tolist(),
        "settings": dataclasses.asdict(settings),
        "fraction": FRACTION,
        "rows": rows,
        "bounds": [
            {"r_edges": a["edges"].tolist(), "M": [None if not np.isfinite(x) else float(x) for x in a["bound"]]}
            for a in arms
        ],  # fmt: skip
        "best": best,
        "worst": worst,
        "ftws_version": __version__,
        "wall_time_s": time.perf_counter() - start,
    }
    json_path = out / "spatial_study.json"
    json_path.write_text(json.dumps(summary, indent=1) + "\n")
    files.append(json_path)
    _spread_figure(arms, best, worst, k_opt, out / "spatial_spread.png")
    _arms_figure(arms, best, worst, out / "spatial_arms.png")
    files += [out / "spatial_spread.png", out / "spatial_arms.png"]
    return files
