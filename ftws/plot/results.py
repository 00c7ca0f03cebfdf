"""The default figure of any result: the table of plotting functions by result type.

Every plotting function has the same shape,
``plot_<thing>(result, path=None, ax=None, **options) -> Figure``: it draws
into ``ax`` (or a new figure), saves to ``path`` when given (PNG, or PDF /
SVG by the suffix), and returns the figure.  :func:`plot` picks the one
for a result's type from :data:`PLOTTERS`; ``ftws plot FILE`` calls it.
"""

from __future__ import annotations

from collections.abc import Callable

from matplotlib.figure import Figure

from ftws.plot.curve import plot_curve
from ftws.plot.max_k_map import plot_max_k_map, plot_voxel_slices
from ftws.plot.platform import plot_platform_slices
from ftws.plot.task import plot_task
from ftws.plot.workspace import plot_locked_ftws, plot_spatial_ftws
from ftws.results.binned import MaxKMap, MaxKVoxels
from ftws.results.curve import MaxKCurve
from ftws.results.locked import LockedJointFTWS
from ftws.results.platform import PlatformMap
from ftws.results.spatial import SpatialFTWS
from ftws.results.task import TaskFaultTolerance

PLOTTERS: dict[type, Callable[..., Figure]] = {
    MaxKCurve: plot_curve,
    LockedJointFTWS: plot_locked_ftws,
    SpatialFTWS: plot_spatial_ftws,
    MaxKMap: plot_max_k_map,
    MaxKVoxels: plot_voxel_slices,
    TaskFaultTolerance: plot_task,
    PlatformMap: plot_platform_slices,
}


def plot(result, path=None, **options) -> Figure:
    """The default figure of any result (see ``PLOTTERS``)."""
    for cls, function in PLOTTERS.items():
        if isinstance(result, cls):
            return function(result, path, **options)
    known = ", ".join(sorted(c.__name__ for c in PLOTTERS))
    raise TypeError(f"no plot for a {type(result).__name__} (plots exist for {known})")
