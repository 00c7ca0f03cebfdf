"""The summary of every kind of result: the (label, text) lines ``ftws info`` and the CLI print.

Each function takes a result and gives the numbers a user reads first: the
best K and where it is, what limits it, what a refinement or a grid check did.
"""

from __future__ import annotations

import collections
from typing import cast

import numpy as np

from ftws.kernel.grid import wrap_angle
from ftws.kernel.measures import failure_label
from ftws.kinematics.forward import configuration_text
from ftws.results.binned import MaxKMap, MaxKVoxels, tip_rho_z, tip_xyz
from ftws.results.curve import MaxKCurve, never_tolerant
from ftws.results.locked import LockedJointFTWS
from ftws.results.spatial import SpatialFTWS
from ftws.results.task import TaskFaultTolerance


# ------------------------------------------------------------------ max-K curve
def curve_summary(curve: MaxKCurve) -> list[tuple[str, str]]:
    """The numbers a user reads first: max K, where it peaks, which failure is critical."""
    valid = np.isfinite(curve.max_k)
    lines = [("bins", f"{curve.bins} on [0, {curve.bin_edges[-1]:.6g}], {int(valid.sum())} hold grid points")]
    if not valid.any():
        return lines + [("max K", "none: no bin holds a grid point")]
    best = int(np.nanargmax(curve.max_k))
    lines.append(
        (
            "max K",
            f"{curve.max_k[best]:.6g} at |p| = {curve.argmax_distance[best]:.6g} "
            f"(bin {curve.bin_edges[best]:.4g}..{curve.bin_edges[best + 1]:.4g}), "
            f"critical {failure_label(curve.failure_sets[curve.critical_failure[best]])}",
        )
    )
    lines.append(configuration_text(curve.robot, curve.argmax_q[best]))
    if curve.k_opt is not None:
        lines.append(("K_opt", f"{curve.k_opt:.6g} (max K / K_opt = {curve.max_k[best] / curve.k_opt:.6f})"))
    for entry in curve.metadata.get("dropped_joints", []):
        lines.append((f"joint {entry['joint']} off the grid", entry["reason"]))
    culprits = never_tolerant(curve)
    if culprits is not None:
        sets = ", ".join(failure_label(fs) for fs in culprits)
        lines.append(("not tolerant", f"K is zero everywhere: with {sets} locked the Jacobian is rank-deficient"))
    counts = collections.Counter(curve.critical_failure[valid].tolist())
    lines.append(
        (
            "critical sets",
            ", ".join(
                f"{failure_label(curve.failure_sets[i])}: {c} bin{'s' if c > 1 else ''}"
                for i, c in sorted(counts.items())
            ),
        )
    )
    return lines


# ------------------------------------------------------------------ locked-joint FTWS
def locked_summary(result: LockedJointFTWS) -> list[tuple[str, str]]:
    """The FTWS in words, its boundaries and what they sit on, its area, the sets that limit it."""
    lines = [("FTWS", f"{result.describe()} ({result.pieces} piece{'s' if result.pieces != 1 else ''})")]
    if result.pieces:
        kinds = ", ".join(
            f"{value:.6g} {kind}"
            for value, kind in zip(result.annuli.ravel(), result.boundary_kind.ravel())
            if kind != "centre"
        )
        lines.append(("boundaries", kinds or "none (a disk out to the reach)"))
        lines.append(("area", f"{result.area:.6g} = {100 * result.area_fraction:.4g}% of the reach disk"))
    grids = result.metadata.get("free_grids")
    if grids:
        cells = [c for _, c in grids if c]
        coarsest = f"; joint 1 locked: cells of {2 * result.reach / min(cells):.3g}" if cells else ""
        lines.append(
            (
                "joint limits",
                f"reach of the reduced arms from grids of their free joints (>= {min(r for r, _ in grids)} "
                f"points per joint){coarsest}; boundaries within about two cells or a grid step times the reach",
            )
        )
    lo, hi = result.workspace
    lines.append(("workspace", f"{lo:.6g} <= r <= {hi:.6g} (intact arm)"))
    lines.append(("critical radii", np.array2string(result.critical_radii, precision=6, separator=", ")))
    if result.closure_values.size:
        lines.append(("closure values", np.array2string(result.closure_values, precision=6, separator=", ")))
    binding = sorted(set(result.binding_failure[result.margin.min(axis=0) < 0].tolist()))
    if binding:
        lines.append(("limiting sets", ", ".join(failure_label(result.failure_sets[c]) for c in binding)))
    return lines


# ------------------------------------------------------------------ spatial cross-sections
def spatial_summary(result: SpatialFTWS) -> list[tuple[str, str]]:
    """The cells, the reachable and FTWS volumes, where the FTWS lies and what each locked joint keeps."""
    d_rho, d_z = result.cell
    lines = [
        ("cells", f"{result.bins[0]} x {result.bins[1]} of {d_rho:.4g} x {d_z:.4g} in (rho, z)"),
        ("reachable", f"{int(result.reachable.sum())} cells, volume {result.volume('reachable'):.5g}"),
        (
            "FTWS",
            f"{int(result.ftws.sum())} cells, volume {result.volume('ftws'):.5g} = "
            f"{100 * result.volume_fraction:.4g}% of the reachable volume",
        ),
    ]
    if result.ftws.any():
        rho, z = result.centres
        inside = np.nonzero(result.ftws)
        lines.append(
            (
                "FTWS extent",
                f"rho <= {rho[inside[0]].max() + d_rho / 2:.4g}, "
                f"{z[inside[1]].min() - d_z / 2:.4g} <= z <= {z[inside[1]].max() + d_z / 2:.4g}",
            )
        )
    lines.append(
        (
            "per joint",
            ", ".join(f"{j + 1}: {int(t.sum())}" for j, t in enumerate(result.tolerant))
            + " cells kept with that joint locked",
        )
    )
    lines.append(("critical", f"{result.critical.shape[0]} points on the critical-value curves"))
    return lines


# ------------------------------------------------------------------ binned maps
def summary_lines(result, first: tuple[str, str], word: str, where) -> list[tuple[str, str]]:
    """The summary of a binned map: ``first`` (its bins), the best K, ``where(index)`` it is (index of
    the best bin), at which q and which failure set is critical, the regions W(tau) and the refinement."""
    lines = [first]
    if not result.reachable.any():
        return lines + [("max K", f"none: no {word} holds a grid point")]
    index = np.unravel_index(int(np.nanargmax(result.max_k)), result.bins)
    best = float(result.max_k[index])
    lines.append(
        (
            "max K",
            f"{best:.6g} at {where(index)}, critical "
            f"{failure_label(result.failure_sets[result.critical_failure[index]])}",
        )
    )
    lines.append(configuration_text(result.robot, result.argmax_q[index]))
    if result.k_opt is not None:
        lines.append(("K_opt", f"{result.k_opt:.6g} (max K / K_opt = {best / result.k_opt:.6f})"))
    return lines + region_lines(result) + refine_lines(result)


def refine_lines(result) -> list[tuple[str, str]]:
    """Summary lines of a refined map (cells or voxels): what refinement did, and the grid check."""
    meta = result.metadata
    if not meta.get("refined"):
        return []
    lines = [
        (
            "refined",
            f"{meta['refine_raised_cells']} cells raised (by up to {meta['refine_max_gain']:.3g}), "
            f"{meta['refine_filled_cells']} filled, {meta['refine_starts']:,} starts",
        )
    ]
    if "grid_check_cells" in meta:
        coarse = "x".join(str(r) for r in meta["grid_check_grid"]["resolution"])
        lines.append(
            (
                "grid check",
                f"refined from grid {coarse}: {meta['grid_check_agree']} of {meta['grid_check_cells']} cells agree "
                f"to {meta['grid_check_tol']:g} (max diff {meta['grid_check_max_diff']:.3g}, "
                f"finer grid higher in {meta['grid_check_finer_better']})",
            )
        )
    return lines


def region_lines(result) -> list[tuple[str, str]]:
    """W(tau) for tau = 0.9 max K and K_opt (when known): cells, volume and share of the reachable volume."""
    if not result.reachable.any():
        return []
    best = float(np.nanmax(result.max_k))
    taus = [("W(0.9 max K)", 0.9 * best)]
    if result.k_opt is not None:
        taus.append(("W(K_opt)", float(result.k_opt)))
    lines = []
    for label, tau in taus:
        w = result.region(tau)
        lines.append(
            (
                label,
                f"tau = {tau:.4g}: {int(w.mask.sum())} of {int(result.reachable.sum())} reached cells, volume "
                f"{w.volume:.4g} ({100 * w.fraction:.3g}% of the reachable volume)",
            )
        )
    return lines


def map_summary(result: MaxKMap) -> list[tuple[str, str]]:
    """The numbers a user reads first: the best K and where, and how much of the section is near it."""
    b_rho, b_z = result.bins
    cells = (
        "cells",
        f"{b_rho} x {b_z} on rho in [0, {result.rho_edges[-1]:.4g}], z in [{result.z_edges[0]:.4g}, "
        f"{result.z_edges[-1]:.4g}], {int(result.reachable.sum())} reached",
    )

    def where(index) -> str:
        i, j = index
        rho_tip, z_tip = tip_rho_z(result.robot, result.argmax_q[i, j])
        return (
            f"rho = {rho_tip:.4g}, z = {z_tip:.4g} (cell {result.rho_edges[i]:.4g}..{result.rho_edges[i + 1]:.4g} "
            f"x {result.z_edges[j]:.4g}..{result.z_edges[j + 1]:.4g})"
        )

    return summary_lines(result, cells, "cell", where)


def voxels_summary(result: MaxKVoxels) -> list[tuple[str, str]]:
    """The best K and where, how much of the reachable volume is near it, and what refinement did."""
    reach = result.x_edges[-1]
    voxels = (
        "voxels",
        "x".join(str(b) for b in result.bins)
        + f" on [{-reach:.4g}, {reach:.4g}]^3, {int(result.reachable.sum())} reached",
    )

    def where(index) -> str:
        tip = tip_xyz(result.robot, result.argmax_q[index])
        return f"(x, y, z) = ({tip[0]:.4g}, {tip[1]:.4g}, {tip[2]:.4g})"

    return summary_lines(result, voxels, "voxel", where)


# ------------------------------------------------------------------ task fault tolerance
def task_summary(result: TaskFaultTolerance) -> list[tuple[str, str]]:
    """The numbers a user reads first: the grid, how much is acceptable, the trajectory or where it fails."""
    sheets, n_path, n_beta = result.acceptable.shape
    reachable, acceptable = result.reachable, result.acceptable
    lines = [
        (
            "grid",
            f"{n_path} path points x {n_beta} beta cells x {sheets} sheet{'s' if sheets > 1 else ''}, {result.method}",
        ),
        (
            "acceptable",
            f"{int(acceptable.sum())} of {int(reachable.sum())} reachable cells "
            f"(locally fault tolerant: {int(result.locally_tolerant.sum())})",
        ),
    ]
    if result.trajectory is None:
        where = f"alpha = {result.failure_alpha:.4g}"
        why = (
            "no posture there is acceptable"
            if result.blocked_alpha is not None and result.blocked_alpha <= (result.failure_alpha or 0.0)
            else f"acceptable postures there are not connected to alpha = 0 with |d beta| <= {result.max_step} cells"
        )
        return lines + [
            ("trajectory", f"none: no fault-tolerant trajectory exists for this arm and path ({where}: {why})")
        ]
    jump = np.max(np.abs(wrap_angle(np.diff(result.trajectory, axis=0))))
    intervals = cast(np.ndarray, result.intervals)
    width = intervals[..., 1] - intervals[..., 0]
    lines += [
        (
            "trajectory",
            f"sheet {result.sheet}, smallest margin {result.bottleneck:.4g}, "
            f"largest joint step {np.degrees(jump):.3g} deg",
        ),
        (
            "intervals",
            "narrowest (deg): "
            + ", ".join(f"joint {j + 1} {np.degrees(width[:, j].min()):.3g}" for j in range(width.shape[1])),
        ),
    ]
    return lines
