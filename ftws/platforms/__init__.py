"""Gough-Stewart platforms: parallel manipulators with n >= 6 struts, their fault tolerance and pose workspaces.

* :mod:`ftws.platforms.model`: :class:`~ftws.platforms.model.StewartPlatform`, poses, inverse
  kinematics, the inverse Jacobian M and the strut-failure measures on J = M^T;
* :mod:`ftws.platforms.designs`: symmetric orthogonal platforms (OGSPs), the 6-6 hexapod, the catalog's
  platforms;
* :mod:`ftws.platforms.maps`: dense maps over the pose workspace (constant orientation, orientation,
  total orientation), streamed on :mod:`ftws.kernel.engine`;
* :mod:`ftws.results.platform`: the map's result class, its HDF5 codec and summary.

The model and designs sit at the layer of ``ftws.kinematics`` (the catalog imports them); the maps and
results at that of ``ftws.maps``.  This file imports nothing, so either half can be imported alone.
"""
