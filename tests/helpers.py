"""Comparison helpers shared by the tests."""

import itertools

import numpy as np

EPS64 = np.finfo(np.float64).eps


def assert_close(actual, expected, rtol=1e-9, atol=0.0):
    """Like numpy's assert_allclose, but NaN anywhere is a failure, never a match."""
    actual = np.asarray(actual, dtype=np.float64)
    expected = np.asarray(expected, dtype=np.float64)
    assert np.all(np.isfinite(actual)), f"non-finite values in result: {actual[~np.isfinite(actual)][:5]}"
    assert np.all(np.isfinite(expected)), "non-finite values in the reference"
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=atol)


def numpy_reduced_sigmas(jac, k):
    """Brute force: numpy SVD of every reduced Jacobian, in combinations order. (..., C(n, k))."""
    n = jac.shape[-1]
    out = []
    for failed in itertools.combinations(range(n), k):
        kept = [c for c in range(n) if c not in failed]
        out.append(np.linalg.svd(jac[..., kept], compute_uv=False)[..., -1])
    return np.stack(out, axis=-1)


def numpy_planar_jacobian(lengths, q):
    """The planar positional Jacobian (column i: p - p_i turned by +90 degrees), joint by joint in numpy."""
    lengths = np.asarray(lengths, dtype=float)
    q = np.asarray(q, dtype=float)
    phi = np.cumsum(q, axis=-1)
    link = lengths * np.stack([np.cos(phi), np.sin(phi)], axis=-2)  # (..., 2, n)
    p = link.sum(axis=-1)
    cols = []
    for i in range(lengths.shape[0]):
        pi = link[..., :i].sum(axis=-1)
        r = p - pi
        cols.append(np.stack([-r[..., 1], r[..., 0]], axis=-1))
    return np.stack(cols, axis=-1)


# Ben-Gharbia et al. 2014: a published optimally fault-tolerant 6 x 8 spatial Jacobian (4 decimals).
PUBLISHED_6X8 = np.array(
    [
        [0, 0.6865, -0.1131, 0.2439, 0.9231, -0.3824, -0.8152, -0.6783],
        [1, -0.7116, 0.3662, 0.4505, -0.3829, -0.4760, -0.1903, -0.6432],
        [0, 0.1497, -0.9236, 0.8588, -0.0354, -0.7919, 0.5469, 0.3553],
        [0, 0.6475, 0.4213, 0.9106, -0.1928, 0.8022, 0.5691, -0.4861],
        [0, 0.6919, 0.8595, 0.1982, -0.5402, -0.5963, -0.4379, 0.7554],
        [1, 0.3197, 0.2893, -0.3626, 0.8190, -0.0289, 0.6960, 0.4396],
    ]
)
