"""ftws: global fault-tolerant workspace maps of robot manipulators, in JAX.

This module only re-exports the public names.  Each concept lives in the
module named after it, in a subpackage by layer:

* ``ftws.validation``: the checks of every input (one module, at the bottom);
* ``ftws.kinematics``: robot models, forward kinematics, Jacobians, URDF;
* ``ftws.kernel``: the fault-tolerance measures, precision, joint grids, the streaming engine;
* ``ftws.designs``: designs from an optimal Jacobian, their bounds, the catalog, robot files, reliability;
* ``ftws.io``: the HDF5 result format, the cache, atomic writes, provenance;
* ``ftws.maps``: the options every map shares, max-K curves and maps, refinement, regions, paths,
  locked-joint FTWS, critical values, spatial cross-sections, task fault tolerance;
* ``ftws.plot``: figures;  ``ftws.study``: reproduced studies;  ``ftws.cli``: the command line.

Each layer imports only the ones before it in this list (one exception today: ``ftws.io.results``
imports the maps for its table of result kinds).  ``ftws.kernel.devices`` is imported first: it
gives JAX one CPU device per core before JAX starts its backends.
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
from ftws.designs.reliability import reliability
from ftws.designs.screws import ScrewDesign, arm_from_jacobian
from ftws.io.results import load, save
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
from ftws.maps.critical import SingularImage, critical_radii, singular_image
from ftws.maps.curve import MaxKCurve, max_k_curve
from ftws.maps.ik import LockedReach, reach_with_locked
from ftws.maps.locked import LockedJointFTWS, closure_values, locked_joint_ftws
from ftws.maps.max_k_map import MaxKMap, Region, max_k_map
from ftws.maps.paths import MinimumMotion, RadialPath, minimum_joint_motion, radial_path
from ftws.maps.refine import max_k_at, refine_curve
from ftws.maps.regions import FTRegions, ft_regions
from ftws.maps.spatial import SpatialFTWS, spatial_ftws
from ftws.maps.task import TaskFaultTolerance, task_fault_tolerance
from ftws.maps.voxels import MaxKVoxels, max_k_voxels
from ftws.plot.curve import plot_curve
from ftws.plot.max_k_map import plot_max_k_map, plot_voxel_scatter, plot_voxel_slices
from ftws.plot.task import plot_task
from ftws.plot.workspace import plot_locked_ftws, plot_spatial_ftws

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
    "Planar",
    "PlanarDesign",
    "RadialPath",
    "Region",
    "ScrewDesign",
    "SingularImage",
    "SpatialFTWS",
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
    "optimal_jacobian_3r",
    "optimal_jacobian_4r",
    "optimal_relative_manipulability",
    "planar_design",
    "plot_curve",
    "plot_locked_ftws",
    "plot_max_k_map",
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
    "write_robot_file",
]
