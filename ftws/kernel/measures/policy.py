"""The dtype and chunk policy of the kernels: float32 by default, float64 on request, CPU chunk ceilings."""

from __future__ import annotations

import contextlib

import jax
import jax.numpy as jnp
import numpy as np


def kernel_dtype(dtype):
    """The dtype a kernel computes in: ``dtype`` (float32 or float64) as a numpy dtype, else float32, or
    float64 when JAX runs in x64 mode.  A ValueError for any other dtype.  float64 switches x64 on only
    inside :func:`precision`."""
    if dtype is None:
        return np.dtype(jnp.result_type(float))
    dtype = np.dtype(dtype)
    if dtype not in (np.float32, np.float64):
        raise ValueError(f"dtype must be float32 or float64, got {dtype}")
    return dtype


def precision(dtype):
    """A context in which JAX computes in ``dtype`` (float64 needs x64)."""
    return jax.enable_x64(True) if np.dtype(dtype) == np.float64 else contextlib.nullcontext()


def uses_lapack(m: int) -> bool:
    """Whether the sigma_min of an m-row Jacobian goes through LAPACK (a batched SVD) rather than elementwise code.

    No longer for any m: m <= 3 have closed forms, m >= 4 the shared Gram eigensystem above.
    """
    return False


# The largest chunk (points per compiled step) at which the m >= 4 kernel runs well on CPU.  Its
# per-point state is large (the Jacobi state alone is m (m + 1) / 2 + m^2 entries, more for the
# stacked minors and per-set roots), and every stage reads and writes whole chunk-long arrays: at
# 2^15 points those spill a core's L2 and the kernel ran at half the rate it has at 2^10 (measured:
# the chunk-lever rows of results/benchmarks.md).  The closed forms (m <= 3) keep little state and
# want long chunks.
CPU_CHUNK_GRAM = 1 << 10


def cpu_chunk_limit(m: int) -> int | None:
    """The chunk ceiling on CPU for the kernel of an m-row Jacobian (None: no ceiling).

    Maps pass it to :func:`ftws.kernel.engine.scan`; the chunk size changes no result.
    """
    return CPU_CHUNK_GRAM if m > 3 else None


def _in_chunks(fn, x, size: int | None):
    """fn over the leading axis of x, ``size`` rows at a time (``lax.map``; the last chunk padded with
    copies of row 0), so that a kernel with a large per-point state keeps it in cache (see
    :data:`CPU_CHUNK_GRAM`).  ``size`` None or at least the rows: one call."""
    rows = x.shape[0]
    if size is None or rows <= size:
        return fn(x)
    pad = -rows % size
    if pad:
        x = jnp.concatenate([x, jnp.broadcast_to(x[:1], (pad,) + x.shape[1:])])
    out = jax.lax.map(fn, x.reshape((-1, size) + x.shape[1:]))
    return out.reshape((-1,) + out.shape[2:])[:rows]


def _host_chunk(m: int) -> int | None:
    return cpu_chunk_limit(m) if jax.default_backend() == "cpu" else None
