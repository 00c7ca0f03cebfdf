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

from ftws.io.atomic import atomic_write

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


def new_figure(ax=None, figsize=FIGSIZE):
    """(figure, axes): ``ax``'s own figure, or a new one with one axes."""
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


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
