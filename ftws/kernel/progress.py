"""Progress bars for long grid scans (tqdm), quiet on short runs and in logs."""

from __future__ import annotations

import sys

from tqdm.auto import tqdm


def progress_bar(total: int, enabled: bool, desc: str, unit: str = "chunk"):
    """A tqdm bar over ``total`` ``unit``s (default chunks), shown only when ``enabled`` and the run lasts over ~2 s."""
    # delay: the bar appears only on runs that take more than a few seconds;
    # off a terminal (logs, CI) it redraws rarely so as not to flood them.
    interactive = sys.stderr.isatty()
    return tqdm(
        total=total,
        disable=not enabled,
        delay=2.0,
        desc=desc,
        unit=unit,
        leave=False,
        mininterval=0.1 if interactive else 30.0,
    )


def note(message: str, enabled: bool) -> None:
    """One line on stderr (above any bar), when ``enabled``: what a long silent step is doing, e.g. compiling."""
    if enabled:
        tqdm.write(message, file=sys.stderr)
