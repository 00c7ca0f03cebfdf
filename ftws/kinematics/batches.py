"""Eager batches in canonical sizes: a few compiled programs serve every batch size.

A jitted core, and each eager JAX operation, compiles once per input shape, and a compile costs seconds
(a 7-DOF arm's fault tolerance: about 4 CPU s).  An eager entry point called with many batch sizes, a
loop over varying sizes or a test suite, would compile for each.  :func:`in_buckets` runs a batch of N
rows at a canonical size instead: the next power of two, at least :data:`MIN_BUCKET` rows, padded with
copies of a real row and the padding's results dropped; a batch above :data:`MAX_BUCKET` runs as pieces
of that size (one program, called again) and one padded remainder.  So an arm structure compiles at
most log2(MAX_BUCKET / MIN_BUCKET) + 1 shapes per entry point, and one call holds at most
MAX_BUCKET rows of the kernel's state.  Each row's result is the same as in an unpadded call: the
kernels compute row by row.

It sits in the lowest layer that runs kernels on batches (the kinematics), so that the measures of
:mod:`ftws.kernel.measures` use it too.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# Below 8 rows a compile buys nothing: 1 to 8 rows cost the same to run.
MIN_BUCKET = 8
# Pieces of 2^16 rows run at the rate of one long call (a 10^6-row call measured no slower than in one
# piece) while a piece's state stays small: one 2^16-row float64 Jacobian of a 7-joint arm is 22 MB.
MAX_BUCKET = 1 << 16


def bucket_size(rows: int) -> int:
    """The canonical number of rows that ``rows`` (at most :data:`MAX_BUCKET`) run in: the next power of
    two, at least :data:`MIN_BUCKET`."""
    return max(MIN_BUCKET, 1 << max(rows - 1, 0).bit_length())


def in_buckets(fn: Callable, x, event_dims: int = 1) -> np.ndarray:
    """``fn`` over the rows of ``x`` (*batch, *event), called only on canonical batch sizes: (*batch, *out).

    ``fn`` maps (B, *event) rows to (B, *out) results row by row (row i of its result depends only on
    row i of its input); ``event_dims`` is the number of trailing axes of one row (1 for q (..., n), 2 for
    a Jacobian (..., m, n)).  The flat batch runs as pieces of :data:`MAX_BUCKET` rows and a remainder
    padded to :func:`bucket_size` with copies of its first row (zeros for an empty batch, so that its
    result keeps the shape (*batch, *out)); the padding's results are dropped.  Returns a numpy array.
    """
    x = np.asarray(x)
    event = x.shape[x.ndim - event_dims :]
    lead = x.shape[: x.ndim - event_dims]
    flat = x.reshape((-1,) + event)
    rows = flat.shape[0]
    out = None
    for start in range(0, max(rows, 1), MAX_BUCKET):
        piece = flat[start : start + MAX_BUCKET]
        size = bucket_size(len(piece))
        if size > len(piece):
            filler = piece[:1] if len(piece) else np.zeros((1,) + event, x.dtype)
            piece = np.concatenate([piece, np.broadcast_to(filler, (size - len(piece),) + event)])
        result = np.asarray(fn(piece))
        if out is None:
            # Filled piece by piece: a list of pieces joined at the end would hold the result twice.
            out = np.empty((rows,) + result.shape[1:], result.dtype)
        out[start : start + MAX_BUCKET] = result[: min(MAX_BUCKET, rows - start)]
    assert out is not None  # the loop runs at least once
    return out.reshape(lead + out.shape[1:])
