"""Result types and their files: what a map returns, how it is stored, summarized, saved and loaded.

One module per kind of result holds its class and its field table (``curve``, ``locked``,
``spatial``, ``binned`` for the (rho, z) and voxel maps, ``task``; ``paths`` and ``critical``
hold results that are not stored, ``regions`` the regions W(tau) of a curve); ``fields`` is the one
HDF5 reader and writer that every field table goes through (the common inputs, the shapes,
the checks against the request), ``summaries`` the numbers ``ftws info`` prints, and
``kinds`` the table of kinds with ``save``, ``load`` and the compute-or-load step that every
map's ``cache=`` uses.  This wing imports the kinematics, the kernel, the designs and
``ftws.io``, never the maps, so that the maps and the plots depend on it and not on each other.
"""
