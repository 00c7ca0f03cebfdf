"""JAX's persistent compilation cache, in the user's cache folder: a new process does not recompile.

Compiling a grid step takes seconds (more for a 7-DOF arm or a full-pose task), often more than a
small run computes.  XLA can store what it compiled on disk and a later process loads it instead
of compiling again (the key covers the program, the shapes, the devices and the JAX version, so a
stale entry is never used).  ``import ftws`` switches that on, unless the user chose, first match
wins:

* ``FTWS_COMPILE_CACHE=0`` (or ``off``, ``false``, ``no``): off;
* ``FTWS_COMPILE_CACHE=DIR``: the cache in DIR;
* the user's own ``jax_compilation_cache_dir`` (``JAX_COMPILATION_CACHE_DIR`` or
  ``jax.config.update``): left alone;
* otherwise ``$XDG_CACHE_HOME/ftws/jax`` or ``~/.cache/ftws/jax``.

Programs that compile in under :data:`MIN_COMPILE_SECONDS` are not stored (loading them would
cost about as much).  :data:`CHOICE` records what happened; every result's provenance carries it.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

ENV = "FTWS_COMPILE_CACHE"
MIN_COMPILE_SECONDS = 0.2
_OFF = {"0", "off", "false", "no"}


def default_dir() -> Path:
    """``$XDG_CACHE_HOME/ftws/jax``, or ``~/.cache/ftws/jax`` when XDG_CACHE_HOME is not set."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "ftws" / "jax"


def _user_dir() -> str | None:
    """JAX's own ``jax_compilation_cache_dir`` setting (None: not set); not in JAX's type stubs."""
    return jax.config.jax_compilation_cache_dir  # type: ignore[attr-defined]


def _creatable(folder: Path) -> bool:
    """Whether ``folder`` exists as a writable folder or could be made in its nearest existing parent."""
    for candidate in (folder, *folder.parents):
        if candidate.exists():
            return candidate.is_dir() and os.access(candidate, os.W_OK | os.X_OK)
    return False


def _choose() -> dict:
    requested = os.environ.get(ENV, "").strip()
    if requested.lower() in _OFF:
        return {"compile_cache": None, "compile_cache_reason": f"{ENV}={requested} (off)"}
    if requested:
        folder, reason = Path(requested).expanduser(), f"{ENV}={requested}"
    elif _user_dir():
        return {
            "compile_cache": str(_user_dir()),
            "compile_cache_reason": "jax_compilation_cache_dir (user's choice)",
        }
    else:
        folder, reason = default_dir(), "the user's cache folder (default)"
    # Not created here (``import ftws`` creates nothing on disk): JAX creates it at the first compile it
    # stores.  A folder that could not be created (a read-only home) means compiling every time.
    if not _creatable(folder):
        return {"compile_cache": None, "compile_cache_reason": f"off: cannot create {folder} (not writable)"}
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    return {"compile_cache": str(folder), "compile_cache_reason": reason}


CHOICE: dict = _choose()
