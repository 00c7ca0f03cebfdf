"""What produced a result: versions, devices (and how many CPU devices ftws chose), dtype, wall time."""

from __future__ import annotations

import time

import jax
import numpy as np

from ftws._version import __version__
from ftws.kernel import compile_cache, devices


def provenance(dtype, wall_time: float) -> dict:
    """Versions, devices, processes, dtype, wall time and date: the ``provenance`` group of a result file."""
    return {
        "ftws_version": __version__,
        "jax_version": jax.__version__,
        "numpy_version": np.__version__,
        "devices": [str(d) for d in jax.devices()],
        "backend": jax.default_backend(),
        "processes": jax.process_count(),
        # How many CPU devices ftws asked JAX for, and why (ftws.kernel.devices); None: left to JAX.
        "cpu_devices": devices.CHOICE["cpu_devices"],
        "cpu_devices_reason": devices.CHOICE["cpu_devices_reason"],
        # Where compiled programs are kept between processes (ftws.kernel.compile_cache); None: off.
        "compile_cache": compile_cache.CHOICE["compile_cache"],
        "dtype": str(np.dtype(dtype)),
        "wall_time_s": wall_time,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
