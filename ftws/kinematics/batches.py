"""Eager batches in canonical sizes: a few compiled programs serve every batch size.

A jitted core, and each eager JAX operation, compiles once per input shape, and a compile costs seconds
(a 7-DOF arm's fault tolerance: about 4 CPU s).  An eager entry point called with many batch sizes, a
loop over varying sizes or a test suite, would compile for each.  :func:`in_buckets` runs a batch of N
rows at a canonical size instead: the next power of two, at least :data:`MIN_BUCKET` rows, padded with
copies of a real row and the padding's results dropped; a batch above a ceiling (:data:`MAX_BUCKET` for
the jitted measures, :data:`MAX_EAGER_BUCKET` for the eager kinematics) runs as pieces of that size (one
program, called again) and one padded remainder.  So an arm structure compiles at most
log2(ceiling / MIN_BUCKET) + 1 shapes per entry point, and one call holds at most a ceiling's rows of a
kernel's state.

A row's value is the one its kernel gives it in a batch of its bucket's size, bit for bit.  XLA compiles
each shape on its own and may round a row's last bit differently at another size (it did before the
buckets: a 1-row call and the same row among 8), so a bucket also makes a row's value depend on fewer
batch sizes.

It sits in the lowest layer that runs kernels on batches (the kinematics), so that the measures of
:mod:`ftws.kernel.measures` use it too.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# Fewer would add compiled shapes for batches whose run time is the call's overhead anyway.
MIN_BUCKET = 8
# The pieces of a jitted core: 2^16 rows run at the rate of one long call (a 10^6-row fault_tolerance of a
# 7-joint arm took about the same CPU time as in one piece, 33 s) while a piece's state stays small (a 6 x 7 float64
# Jacobian per row: 22 MB).
MAX_BUCKET = 1 << 16
# The pieces of the eager kinematics, larger: each eager call pays a fixed cost per operation (about
# 0.1 s for a 7-joint arm's Jacobian, whatever the rows), which pieces of 2^16 rows multiplied 16-fold on
# 10^6 rows; their memory is the result's own, one array per operation.
MAX_EAGER_BUCKET = 1 << 20


def bucket_size(rows: int) -> int:
    """The canonical number of rows that ``rows`` (at most the ceiling) run in: the next power of two, at
    least :data:`MIN_BUCKET`."""
    return max(MIN_BUCKET, 1 << max(rows - 1, 0).bit_length())


def _padded(rows, event):
    """``rows`` (N, *event) padded to :func:`bucket_size` (N) with copies of the first (zeros if N = 0)."""
    size = bucket_size(len(rows))
    if size == len(rows):
        return rows
    filler = rows[:1] if len(rows) else np.zeros((1,) + event, rows.dtype)
    return np.concatenate([rows, np.broadcast_to(filler, (size - len(rows),) + event)])


def in_buckets(fn: Callable, x, event_dims: int = 1, ceiling: int | None = None) -> np.ndarray:
    """``fn`` over the rows of ``x`` (*batch, *event), called only on canonical batch sizes: (*batch, *out).

    ``fn`` maps (B, *event) rows to (B, *out) results row by row (row i of its result depends only on
    row i of its input); ``event_dims`` is the number of trailing axes of one row (1 for q (..., n), 2 for
    a Jacobian (..., m, n)).  The flat batch runs as pieces of ``ceiling`` rows (a power of two, default
    :data:`MAX_BUCKET`) and a remainder padded to :func:`bucket_size` with copies of its first row (zeros
    for an empty batch, so that its result keeps the shape (*batch, *out)); the padding's results are
    dropped.  Returns a numpy array.
    """
    ceiling = ceiling or MAX_BUCKET
    x = np.asarray(x)
    event = x.shape[x.ndim - event_dims :]
    lead = x.shape[: x.ndim - event_dims]
    flat = x.reshape((-1,) + event)
    rows = flat.shape[0]
    if rows <= ceiling:
        out = np.asarray(fn(_padded(flat, event)))[:rows]
    else:
        first = np.asarray(fn(flat[:ceiling]))
        # Filled piece by piece: a list of pieces joined at the end would hold the result twice.
        out = np.empty((rows,) + first.shape[1:], first.dtype)
        out[:ceiling] = first
        for start in range(ceiling, rows, ceiling):
            piece = flat[start : start + ceiling]
            out[start : start + len(piece)] = np.asarray(fn(_padded(piece, event)))[: len(piece)]
    return out.reshape(lead + out.shape[1:])
