"""HDF5 storage of the locked-joint FTWS results (kinds ``locked_joint_ftws`` and ``spatial_ftws``).

Registered with :mod:`ftws._results` on import, so :func:`ftws.save`,
:func:`ftws.load`, the cache and ``ftws info`` handle them like any result.
"""

from __future__ import annotations

import h5py
import numpy as np

from ._locked import LockedJointFTWS
from ._results import (_grid_from_description, dataset_reader, failure_label, read_attrs, register, write_attrs,
                       write_dataset)
from ._robots import robot_from_description
from ._spatial import SpatialFTWS


# --------------------------------------------------------- planar FTWS
def _locked_to_h5(result: LockedJointFTWS, root: h5py.Group) -> None:
    robot = result.robot
    write_attrs(root.create_group("inputs"), {
        "robot": robot.describe(), "robot_type": type(robot).__name__, "n_joints": robot.n_joints,
        "failures": result.failures, "lock_resolution": result.lock_resolution, "snap_tol": result.snap_tol,
        "dtype": result.dtype, "name": result.name})
    write_dataset(root, "annuli", result.annuli,
                  "the FTWS: pieces (r_in, r_out) of |p|, boundaries snapped onto critical or closure values; "
                  "r_in = r_out a single circle, r_in = 0 a disk, (P, 2)")
    write_dataset(root, "raw_annuli", result.raw_annuli, "the same pieces as the lock grid gave them, (P, 2)")
    write_dataset(root, "boundary_kind", np.asarray(result.boundary_kind, dtype="S8"),
                  "what each boundary sits on: critical (|a_1 +- ... +- a_n|), closure (a run of links "
                  "closing), centre (a disk's r = 0) or grid (nothing near: left as found), (P, 2)")
    write_dataset(root, "critical_radii", result.critical_radii,
                  "critical values of the intact arm, the circles |a_1 +- ... +- a_n|, sorted")
    write_dataset(root, "closure_values", result.closure_values,
                  "closure values that are not critical values (possible boundaries for k >= 2), sorted")
    write_dataset(root, "radii", result.radii, "the distances |p| sampled, (R,)")
    write_dataset(root, "margin", result.margin,
                  "per failure set, the smallest signed reach margin over the lock grid: >= 0 where every "
                  "lock leaves the distance reachable, (C, R)")
    write_dataset(root, "binding_locks", result.binding_locks,
                  "the lock angles (rad, in the set's joint order) attaining the margin, (C, R, k)")
    write_dataset(root, "failure_sets", np.asarray(result.failure_sets, dtype=np.int64).reshape(-1, result.failures),
                  "the C(n, k) failure sets, 0-based joint indices, (C, k)")


def _locked_from_h5(root: h5py.Group, metadata: dict) -> LockedJointFTWS:
    inputs = read_attrs(root["inputs"])

    array = dataset_reader(root)

    return LockedJointFTWS(robot=robot_from_description(inputs["robot"]), failures=int(inputs["failures"]),
                           annuli=array("annuli").reshape(-1, 2), raw_annuli=array("raw_annuli").reshape(-1, 2),
                           boundary_kind=array("boundary_kind").astype(str).reshape(-1, 2),
                           critical_radii=array("critical_radii"), closure_values=array("closure_values"),
                           radii=array("radii"), margin=array("margin"), binding_locks=array("binding_locks"),
                           lock_resolution=int(inputs["lock_resolution"]), snap_tol=dict(inputs["snap_tol"]),
                           dtype=str(inputs["dtype"]), metadata=metadata, name=inputs["name"])


def locked_summary(result: LockedJointFTWS) -> list[tuple[str, str]]:
    lines = [("FTWS", f"{result.describe()} ({result.pieces} piece{'s' if result.pieces != 1 else ''})")]
    if result.pieces:
        kinds = ", ".join(f"{value:.6g} {kind}" for value, kind in zip(result.annuli.ravel(),
                                                                       result.boundary_kind.ravel())
                          if kind != "centre")
        lines.append(("boundaries", kinds or "none (a disk out to the reach)"))
        lines.append(("area", f"{result.area:.6g} = {100 * result.area_fraction:.4g}% of the reach disk"))
    lo, hi = result.workspace
    lines.append(("workspace", f"{lo:.6g} <= r <= {hi:.6g} (intact arm)"))
    lines.append(("critical radii", np.array2string(result.critical_radii, precision=6, separator=", ")))
    if result.closure_values.size:
        lines.append(("closure values", np.array2string(result.closure_values, precision=6, separator=", ")))
    binding = sorted(set(result.binding_failure[result.margin.min(axis=0) < 0].tolist()))
    if binding:
        lines.append(("limiting sets", ", ".join(failure_label(result.failure_sets[c]) for c in binding)))
    return lines


# -------------------------------------------------------- spatial FTWS
def _spatial_to_h5(result: SpatialFTWS, root: h5py.Group) -> None:
    robot = result.robot
    write_attrs(root.create_group("inputs"), {
        "robot": robot.describe(), "robot_type": type(robot).__name__, "n_joints": robot.n_joints,
        "failures": result.failures, "grid": result.grid.describe(), "grid_size": result.grid.size,
        "bins": list(result.bins), "phi_bins": result.phi_bins, "dilation": result.dilation, "dtype": result.dtype,
        "name": result.name})
    write_dataset(root, "rho_edges", result.rho_edges, "cell edges in rho = sqrt(x^2 + y^2), (B_rho + 1,)")
    write_dataset(root, "z_edges", result.z_edges, "cell edges in z, (B_z + 1,)")
    write_dataset(root, "reachable", result.reachable, "the intact arm reaches the (rho, z) cell, (B_rho, B_z)")
    write_dataset(root, "tolerant", result.tolerant,
                  "the arm still reaches the cell with joint j (row j - 1) locked at any grid angle, "
                  "(n, B_rho, B_z)")
    write_dataset(root, "ftws", result.ftws, "the single-failure FTWS: every row of tolerant, (B_rho, B_z)")
    write_dataset(root, "critical", result.critical,
                  "(rho, z) points of the critical-value curves (tips of singular configurations), (P, 2)")


def _spatial_from_h5(root: h5py.Group, metadata: dict) -> SpatialFTWS:
    inputs = read_attrs(root["inputs"])

    array = dataset_reader(root)

    return SpatialFTWS(robot=robot_from_description(inputs["robot"]), failures=int(inputs["failures"]),
                       rho_edges=array("rho_edges"), z_edges=array("z_edges"), reachable=array("reachable"),
                       tolerant=array("tolerant"), ftws=array("ftws"), critical=array("critical").reshape(-1, 2),
                       grid=_grid_from_description(inputs["grid"]), phi_bins=int(inputs["phi_bins"]),
                       dilation=int(inputs["dilation"]), dtype=str(inputs["dtype"]), metadata=metadata,
                       name=inputs["name"])


def spatial_summary(result: SpatialFTWS) -> list[tuple[str, str]]:
    d_rho, d_z = result.cell
    lines = [("cells", f"{result.bins[0]} x {result.bins[1]} of {d_rho:.4g} x {d_z:.4g} in (rho, z)"),
             ("reachable", f"{int(result.reachable.sum())} cells, volume {result.volume('reachable'):.5g}"),
             ("FTWS", f"{int(result.ftws.sum())} cells, volume {result.volume('ftws'):.5g} = "
                      f"{100 * result.volume_fraction:.4g}% of the reachable volume")]
    if result.ftws.any():
        rho, z = result.centres
        inside = np.nonzero(result.ftws)
        lines.append(("FTWS extent", f"rho <= {rho[inside[0]].max() + d_rho / 2:.4g}, "
                                     f"{z[inside[1]].min() - d_z / 2:.4g} <= z <= {z[inside[1]].max() + d_z / 2:.4g}"))
    lines.append(("per joint", ", ".join(f"{j + 1}: {int(t.sum())}" for j, t in enumerate(result.tolerant))
                  + " cells kept with that joint locked"))
    lines.append(("critical", f"{result.critical.shape[0]} points on the critical-value curves"))
    return lines


register("locked_joint_ftws", LockedJointFTWS, _locked_to_h5, _locked_from_h5, summary=locked_summary)
register("spatial_ftws", SpatialFTWS, _spatial_to_h5, _spatial_from_h5, summary=spatial_summary)
