"""Named robots: published fault-tolerant designs and templates.

``catalog[name]`` is a :class:`CatalogEntry`; :func:`resolve` also turns
the CLI's ROBOT argument (a name, ``planar:1.0,0.8,0.5``, or a JSON/TOML
robot file, see :func:`load_robot_file`) into one.

The Ben-Gharbia et al. designs are not a stored table: they are
enumerated at import from the optimal Jacobians
(:func:`ftws.optimal_jacobian_3r`, :func:`ftws.optimal_jacobian_4r`) (numpy only,
a few milliseconds), so names, link lengths and design configurations
cannot drift from :func:`ftws.enumerate_designs`.

The package, by concept: :mod:`~ftws.designs.catalog.entry` (:class:`CatalogEntry`),
:mod:`~ftws.designs.catalog.planar` (the planar study robots), :mod:`~ftws.designs.catalog.spatial` (the
spatial study arms and optimal designs), :mod:`~ftws.designs.catalog.arms` (the real arms),
:mod:`~ftws.designs.catalog.files` (robot files), :mod:`~ftws.designs.catalog.table` (the catalog, with
the Gough-Stewart platforms of :mod:`ftws.platforms.designs`, and :func:`resolve`).  The public names are
re-exported here.
"""

from ftws.designs.catalog.entry import CatalogEntry as CatalogEntry
from ftws.designs.catalog.files import ROBOT_FILE_SUFFIXES as ROBOT_FILE_SUFFIXES
from ftws.designs.catalog.files import load_robot_file as load_robot_file
from ftws.designs.catalog.files import robot_file_dict as robot_file_dict
from ftws.designs.catalog.files import urdf_entry as urdf_entry
from ftws.designs.catalog.table import catalog as catalog
from ftws.designs.catalog.table import nearest_names as nearest_names
from ftws.designs.catalog.table import planar_lengths as planar_lengths
from ftws.designs.catalog.table import resolve as resolve
from ftws.designs.catalog.table import write_robot_file as write_robot_file
