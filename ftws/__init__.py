"""ftws: global fault-tolerant workspace maps of robot manipulators, in JAX.

This module only re-exports the public names.  Each concept lives in the
module named after it, in a subpackage by layer:

* ``ftws.validation``: the checks of every input (one module, at the bottom);
* ``ftws.kinematics``: robot models, forward kinematics, Jacobians, URDF;
* ``ftws.kernel``: the fault-tolerance measures, precision, joint grids, the streaming engine;
* ``ftws.platforms`` (``model``, ``designs``): Gough-Stewart platforms, their measures and designs;
* ``ftws.designs``: designs from an optimal Jacobian, their bounds, the catalog (with the platforms),
  robot files, reliability;
* ``ftws.io``: the HDF5 result format (checksums, digest), the cache, atomic writes, provenance;
* ``ftws.results``: the result types, their field tables, summaries and regions, ``save``, ``load``;
* ``ftws.maps``: the options every map shares, max-K curves and maps, refinement, paths,
  locked-joint FTWS, critical values, spatial cross-sections, task fault tolerance;
* ``ftws.platforms.maps``: a platform's pose-workspace maps, on the maps' engine and results;
* ``ftws.plot``: figures, from result types (its style reads the maps' request checks);
* ``ftws.view``: the browser viewer (viser, optional);
* ``ftws.study``: reproduced studies;  ``ftws.cli``: the command line.

Each layer imports only the ones before it in this list (checked against the imports; ``ftws.platforms``
is two layers, its maps above ``ftws.maps``).
``ftws.kernel.devices`` comes first: it gives JAX one CPU device per core before JAX starts its
backends.
"""

# isort: off
from ftws.kernel import devices as _devices  # noqa: F401  (first: it must run before JAX starts)
from ftws.kernel import compile_cache as _compile_cache  # noqa: F401  (JAX's on-disk cache)

# isort: on
from ftws._version import __version__
from ftws.designs.bounds import optimal_fault_tolerance, optimal_relative_manipulability
from ftws.designs.catalog import CatalogEntry, catalog, load_robot_file, resolve, write_robot_file
from ftws.designs.gram import (
    PlanarDesign,
    enumerate_designs,
    gram,
    optimal_jacobian_3r,
    optimal_jacobian_4r,
    planar_design,
    signed_permutations,
)
from ftws.designs.optimal import OptimalJacobian, optimal_jacobian
from ftws.designs.reliability import reliability
from ftws.designs.screws import ScrewDesign, arm_from_jacobian
from ftws.kernel.grid import JointGrid, joint_grid
from ftws.kernel.measures import (
    failure_sets,
    fault_tolerance,
    fault_tolerance_of,
    reduced_sigmas,
    reduced_sigmas_of,
    relative_manipulability,
    relative_manipulability_of,
    singular_values,
)
from ftws.kinematics.chain import Chain
from ftws.kinematics.forward import distance, jacobian, joint_positions, pose, position
from ftws.kinematics.robots import DH, Planar
from ftws.kinematics.urdf import load_urdf
from ftws.maps.critical import critical_radii, singular_image
from ftws.maps.curve import max_k_curve
from ftws.maps.ik import LockedReach, reach_with_locked
from ftws.maps.locked import closure_values, locked_joint_ftws
from ftws.maps.max_k_map import max_k_map
from ftws.maps.paths import minimum_joint_motion, radial_path
from ftws.maps.refine import max_k_at, refine_curve
from ftws.maps.spatial import spatial_ftws
from ftws.maps.task import task_fault_tolerance
from ftws.maps.voxels import max_k_voxels
from ftws.platforms.maps import platform_map
from ftws.platforms.model import StewartPlatform
from ftws.plot.curve import plot_curve
from ftws.plot.max_k_map import plot_max_k_map, plot_voxel_scatter, plot_voxel_slices
from ftws.plot.platform import plot_platform_3d, plot_platform_comparison, plot_platform_slices
from ftws.plot.task import plot_task
from ftws.plot.workspace import plot_locked_ftws, plot_spatial_ftws
from ftws.results.binned import MaxKMap, MaxKVoxels, Region
from ftws.results.critical import SingularImage
from ftws.results.curve import MaxKCurve
from ftws.results.kinds import load, save
from ftws.results.locked import LockedJointFTWS
from ftws.results.paths import MinimumMotion, RadialPath
from ftws.results.platform import PlatformMap
from ftws.results.regions import FTRegions, ft_regions
from ftws.results.spatial import SpatialFTWS
from ftws.results.task import TaskFaultTolerance
from ftws.view.viewer import view

__all__ = [
    "CatalogEntry",
    "Chain",
    "DH",
    "FTRegions",
    "JointGrid",
    "LockedJointFTWS",
    "LockedReach",
    "MaxKCurve",
    "MaxKMap",
    "MaxKVoxels",
    "MinimumMotion",
    "OptimalJacobian",
    "Planar",
    "PlatformMap",
    "PlanarDesign",
    "RadialPath",
    "Region",
    "ScrewDesign",
    "SingularImage",
    "SpatialFTWS",
    "StewartPlatform",
    "TaskFaultTolerance",
    "__version__",
    "arm_from_jacobian",
    "catalog",
    "closure_values",
    "critical_radii",
    "distance",
    "enumerate_designs",
    "failure_sets",
    "fault_tolerance",
    "fault_tolerance_of",
    "ft_regions",
    "gram",
    "jacobian",
    "joint_grid",
    "joint_positions",
    "load",
    "load_robot_file",
    "load_urdf",
    "locked_joint_ftws",
    "max_k_at",
    "max_k_curve",
    "max_k_map",
    "max_k_voxels",
    "minimum_joint_motion",
    "optimal_fault_tolerance",
    "optimal_jacobian",
    "optimal_jacobian_3r",
    "optimal_jacobian_4r",
    "optimal_relative_manipulability",
    "planar_design",
    "platform_map",
    "plot_curve",
    "plot_locked_ftws",
    "plot_max_k_map",
    "plot_platform_3d",
    "plot_platform_comparison",
    "plot_platform_slices",
    "plot_spatial_ftws",
    "plot_task",
    "plot_voxel_scatter",
    "plot_voxel_slices",
    "pose",
    "position",
    "radial_path",
    "reach_with_locked",
    "reduced_sigmas",
    "reduced_sigmas_of",
    "refine_curve",
    "relative_manipulability",
    "relative_manipulability_of",
    "reliability",
    "resolve",
    "save",
    "signed_permutations",
    "singular_image",
    "singular_values",
    "spatial_ftws",
    "task_fault_tolerance",
    "view",
    "write_robot_file",
]
