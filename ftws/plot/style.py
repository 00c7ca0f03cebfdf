"""The house style of every figure, and saving figures atomically in the format a suffix names.

Figures are built from ``matplotlib.figure.Figure`` directly, never through
pyplot: nothing needs a display and the caller's pyplot state and backend
are left alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from ftws.designs.catalog import catalog
from ftws.io.atomic import atomic_write
from ftws.kinematics.robots import kinematic_description, robot_label
from ftws.maps.request import positional

# Paper-quality defaults: fonts readable at column width, TrueType fonts in
# PDF (editable, no Type 3), text kept as text in SVG.
STYLE: dict[Any, Any] = {  # matplotlib rcParams
    "font.size": 9.0,
    "axes.titlesize": 9.0,
    "axes.labelsize": 9.0,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.linewidth": 0.8,
    "lines.linewidth": 1.4,
    "axes.grid": True,
    "grid.linewidth": 0.4,
    "grid.alpha": 0.5,
    "savefig.dpi": 200,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.03,
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
    "svg.fonttype": "none",
}


FIGSIZE = (7.0, 3.6)  # inches


def new_figure(ax=None, figsize=FIGSIZE, projection: str | None = None):
    """(figure, axes): ``ax``'s own figure, or a new one with one axes (``projection="3d"``: mplot3d axes)."""
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot(projection=projection)


def save_figure(fig: Figure, path, dpi: float | None = None) -> Path:
    """Save ``fig`` to ``path`` in the format its suffix names, atomically (``dpi``: STYLE's unless given)."""
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    supported = fig.canvas.get_supported_filetypes()
    if fmt not in supported:
        raise ValueError(
            f"cannot save a figure as {path}: the suffix must be one of {', '.join('.' + s for s in sorted(supported))}"
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    # The temporary name keeps the suffix: matplotlib and readers go by it.
    with atomic_write(path, suffix=path.suffix) as tmp, matplotlib.rc_context(STYLE):
        options: dict[str, Any] = {} if dpi is None else {"dpi": dpi}
        fig.savefig(tmp, format=fmt, **options)
    return path


def failure_colours(count: int) -> list:
    """One colour per failure set: tab10 while it lasts, then a continuous map."""
    if count <= 10:
        return [matplotlib.colormaps["tab10"](i) for i in range(count)]
    return [matplotlib.colormaps["viridis"](x) for x in np.linspace(0.0, 0.95, count)]


# ------------------------------------------------------------- names and units
UNKNOWN_LENGTH_UNIT = "length unit"


def result_label(result) -> str:
    """The name a figure's title gives a result's robot: the result's (catalog, file) name, else the robot's own
    name or a plain description such as "7-joint DH arm" (never a repr)."""
    return getattr(result, "name", None) or robot_label(result.robot)


def length_unit(result) -> str:
    """The unit of a result's lengths: that of the catalog entry it names (``"m"`` for the real arms), when the
    result's arm is that entry's (up to task and limits), else ``"length unit"`` (the lengths are the robot's own)."""
    entry = catalog.get(getattr(result, "name", None) or "")
    robot = getattr(result, "robot", None)
    if entry is None or entry.unit is None or robot is None:
        return UNKNOWN_LENGTH_UNIT
    # A scaled or edited copy under the entry's name is not in the entry's unit.
    if kinematic_description(positional(entry.robot)) != kinematic_description(positional(robot)):
        return UNKNOWN_LENGTH_UNIT
    return entry.unit


def k_unit(unit: str) -> str:
    """The unit of K and of singular values: a Jacobian's entries are length per radian of joint motion."""
    return f"{unit} / rad"
