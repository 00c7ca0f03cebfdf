"""One JAX CPU device per core, unless the user chose: imported first by ``import ftws``.

XLA runs a compiled grid step on one core per device, so on a CPU-only machine a scan uses one
core unless JAX has several CPU devices; the streaming engine (:mod:`ftws.kernel.engine`) then
splits the grid over them, with bit-identical results.  The count must be set before JAX starts
its backends, hence at import.  What decides, first match wins:

* ``FTWS_CPU_DEVICES=N``: N devices (N = 1 turns this off);
* the user's own choice: ``XLA_FLAGS`` holding ``--xla_force_host_platform_device_count``, or
  ``jax_num_cpu_devices`` set (``JAX_NUM_CPU_DEVICES`` or ``jax.config.update``): left alone;
* JAX's backends already started (JAX was used before ``import ftws``): too late, left alone;
* otherwise ``os.cpu_count()``.

Only the CPU backend's device count changes: on a GPU machine JAX's default devices stay the GPUs.
:data:`CHOICE` records what happened; every result's provenance carries it.
"""

from __future__ import annotations

import os

import jax

ENV = "FTWS_CPU_DEVICES"


def _user_cpu_devices() -> int:
    """JAX's own ``jax_num_cpu_devices`` setting (-1: not set); not in JAX's type stubs."""
    return int(jax.config.jax_num_cpu_devices)  # type: ignore[attr-defined]


def _choose() -> dict:
    requested = os.environ.get(ENV)
    if requested is not None:
        try:
            count = int(requested)
        except ValueError:
            raise ValueError(f"{ENV} must be a positive integer, got {requested!r}") from None
        if count < 1:
            raise ValueError(f"{ENV} must be a positive integer, got {requested!r}")
        reason = f"{ENV}={count}"
    elif "--xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return {"cpu_devices": None, "cpu_devices_reason": "left to XLA_FLAGS (user's choice)"}
    elif _user_cpu_devices() != -1:
        return {
            "cpu_devices": _user_cpu_devices(),
            "cpu_devices_reason": "jax_num_cpu_devices (user's choice)",
        }
    else:
        count, reason = os.cpu_count() or 1, "one per CPU core (os.cpu_count())"
    try:
        jax.config.update("jax_num_cpu_devices", count)
    except RuntimeError:  # JAX refuses once its backends run (its public check, no private module read)
        return {
            "cpu_devices": None,
            "cpu_devices_reason": f"not set: JAX started its backends before import ftws (wanted {count}: {reason})",
        }
    return {"cpu_devices": count, "cpu_devices_reason": reason}


CHOICE: dict = _choose()
