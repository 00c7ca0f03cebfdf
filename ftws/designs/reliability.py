"""Reliability of a fault-tolerant arm built from unreliable modules.

Each of the n joint modules works independently with probability R; an
arm that tolerates k failures works while at most k modules have failed.
"""

from __future__ import annotations

import math

import numpy as np

from ftws.validation import InvalidValue, as_count


def reliability(n: int, failures: int, R):
    """P(at most k of n modules fail) = sum_{i=0..k} C(n, i) R^(n-i) (1 - R)^i.

    ``n`` modules (>= 1), ``failures`` = k tolerated failures (0 <= k <= n), ``R`` the
    probability that one module works: a number or an array of numbers in
    [0, 1]; the result has its shape (a float for a scalar R).

    Example::

        ftws.reliability(8, 1, [0.1, 0.5, 0.9])  # [7.3e-07 0.0352 0.8131]
    """
    n, k = as_count("n", n, minimum=1), as_count("failures", failures, minimum=0)
    if k > n:
        raise InvalidValue("failures", failures, f"{{name}} must be between 0 and n = {n}, got {{value}}")
    try:
        r = np.asarray(R, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"R (module reliability) must be a number or an array of numbers, got {R!r}") from None
    bad = ~(np.isfinite(r) & (r >= 0) & (r <= 1))
    if bad.any():
        raise ValueError(f"R (module reliability) must lie in [0, 1], got {r[bad].flat[0]!r}")
    failed = np.arange(k + 1)
    weight = np.asarray([math.comb(n, i) for i in failed], dtype=np.float64)
    terms = weight * r[..., None] ** (n - failed) * (1 - r[..., None]) ** failed  # (..., k + 1)
    out = np.sum(terms, axis=-1)
    return float(out) if out.ndim == 0 else out
