"""Closed forms of the reduced sigma_min for 2- and 3-row Jacobians, elementwise over a batch.

The closed forms take the Jacobian in column form, a list of n tuples of
m arrays (see ``_kinematics.jacobian_columns``): scalars for one
configuration, or whole batches (any broadcastable shapes), so that the
arithmetic is elementwise across configurations and XLA vectorizes it.
The per-failure-set sums are unrolled: each is a handful of adds, and
written out they fuse with the kinematics into one loop over the batch.
"""

from __future__ import annotations

import functools
import itertools
import operator

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel.measures.combinatorics import _kept, _masked_sum, failure_sets, keep_masks


def _sum(terms):
    return functools.reduce(operator.add, terms)


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _sigma_min_m2(cols, k):
    """Exact for 2 x (n - k): lambda_max from the 2 x 2 Gram, lambda_min = det / lambda_max."""
    n = len(cols)
    xx, yy, xy = [x * x for x, _ in cols], [y * y for _, y in cols], [x * y for x, y in cols]
    cross_sq = {
        (i, j): (cols[i][0] * cols[j][1] - cols[i][1] * cols[j][0]) ** 2 for i, j in itertools.combinations(range(n), 2)
    }
    out = []
    for failed in failure_sets(n, k):
        kept = _kept(n, failed)
        a, c, b = _sum(xx[i] for i in kept), _sum(yy[i] for i in kept), _sum(xy[i] for i in kept)
        det = _sum(cross_sq[p] for p in itertools.combinations(kept, 2))
        # sqrt(h^2 + b^2), not hypot: hypot's rescaling costs more than the rest of the
        # kernel, and the squares only overflow for entries beyond ~1e9 (float32).
        half_gap = 0.5 * (a - c)
        lam_max = 0.5 * (a + c) + jnp.sqrt(half_gap * half_gap + b * b)
        positive = lam_max > 0
        lam_min = jnp.where(positive, det / jnp.where(positive, lam_max, 1), 0)
        out.append(jnp.sqrt(lam_min))
    return out


def _chebyshev_root_start(degree: int = 8) -> np.ndarray:
    """Power-series coefficients (in t = 2x - 1) of a fit to cos(arccos(x) / 3) on [0, 1].

    Fitted here, not tabulated: the function is analytic on [0, 1] (its
    nearest singularity is at x = -1), so degree 8 is within 2e-9 and one
    Newton step on 4c^3 - 3c = x (derivative >= 6 there) reaches float64.
    """
    nodes = 0.5 + 0.5 * np.cos(np.pi * (np.arange(64) + 0.5) / 64)
    fit = np.polynomial.chebyshev.chebfit(2 * nodes - 1, np.cos(np.arccos(nodes) / 3), degree)
    return np.polynomial.chebyshev.cheb2poly(fit)


_ROOT_START = _chebyshev_root_start()


def _cos_third_arccos(x):
    """cos(arccos(x) / 3) for x in [0, 1]: the largest root of T_3(c) = 4c^3 - 3c = x.

    A polynomial and one Newton step: XLA's arccos and cos on CPU cost more
    than the rest of the eigen-solver together.
    """
    t = 2 * x - 1
    # Python floats (weakly typed): numpy float64 coefficients would make a float32 kernel float64 under x64.
    c = functools.reduce(lambda acc, a: acc * t + float(a), _ROOT_START[-2::-1], jnp.full_like(t, _ROOT_START[-1]))
    return c - (4 * c * c * c - 3 * c - x) / (12 * c * c - 3)


def _sym3_extreme_eigenvalues(g00, g11, g22, g01, g02, g12):
    """(lambda_1, lambda_3) of a symmetric 3 x 3, each to eps * ||A|| also at double eigenvalues.

    The trigonometric closed form gives the eigenvalue farthest from the
    other two (lambda_1 where det(A - tr/3) >= 0, else lambda_3) to full
    accuracy, but the close pair only to eps ||A||^2 / gap (half the digits
    at a double eigenvalue).  So, as in Eberly's robust 3 x 3 solver, that
    one eigenvalue's eigenvector v (a cross product of two rows of
    A - lambda I) deflates A to a 2 x 2 on the plane normal to v, whose
    eigenvalues are stable for any gap.  v needs no more than eps / gap
    accuracy: its error moves the deflated eigenvalues only to second order.
    """
    q = (g00 + g11 + g22) / 3
    b00, b11, b22 = g00 - q, g11 - q, g22 - q
    p2 = (b00 * b00 + b11 * b11 + b22 * b22 + 2 * (g01 * g01 + g02 * g02 + g12 * g12)) / 6
    p = jnp.sqrt(p2)
    det = b00 * (b11 * b22 - g12 * g12) - g01 * (g01 * b22 - g12 * g02) + g02 * (g01 * g12 - b11 * g02)
    spread = p > 0  # p = 0: a multiple of the identity, every eigenvalue is q
    r = jnp.where(spread, det / jnp.where(spread, 2 * p2 * p, 1), 0)
    top = r >= 0
    c = _cos_third_arccos(jnp.clip(jnp.abs(r), 0, 1))
    lam_far = q + jnp.where(top, 2 * p * c, -2 * p * c)

    rows = ((g00 - lam_far, g01, g02), (g01, g11 - lam_far, g12), (g02, g12, g22 - lam_far))
    candidates = [_cross(rows[0], rows[1]), _cross(rows[0], rows[2]), _cross(rows[1], rows[2])]
    norms = [_dot(x, x) for x in candidates]
    v, norm = candidates[0], norms[0]
    for x, nx in zip(candidates[1:], norms[1:]):
        larger = nx > norm
        v, norm = tuple(jnp.where(larger, b, a) for a, b in zip(v, x)), jnp.maximum(norm, nx)
    # norm = 0 only when A - lambda I vanishes (p = 0): any v will do.
    found = norm > 0
    scale = jax.lax.rsqrt(jnp.where(found, norm, 1))
    v = (jnp.where(found, v[0] * scale, 1), jnp.where(found, v[1] * scale, 0), jnp.where(found, v[2] * scale, 0))
    # An orthonormal basis (u, w) of the plane normal to v.
    zero = jnp.zeros_like(v[0])
    first = jnp.abs(v[0]) > jnp.abs(v[1])
    u = tuple(jnp.where(first, a, b) for a, b in zip((-v[2], zero, v[0]), (zero, v[2], -v[1])))
    u = tuple(e * jax.lax.rsqrt(_dot(u, u)) for e in u)
    w = _cross(v, u)

    def times_a(x):
        return (
            g00 * x[0] + g01 * x[1] + g02 * x[2],
            g01 * x[0] + g11 * x[1] + g12 * x[2],
            g02 * x[0] + g12 * x[1] + g22 * x[2],
        )

    au, aw = times_a(u), times_a(w)
    m00, m01, m11 = _dot(u, au), _dot(u, aw), _dot(w, aw)
    mean, half_gap = 0.5 * (m00 + m11), 0.5 * (m00 - m11)
    radius = jnp.sqrt(half_gap * half_gap + m01 * m01)
    return jnp.where(top, lam_far, mean + radius), jnp.where(top, mean - radius, lam_far)


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _sigma_min_m3(cols, k):
    """3 x (n - k): a robust closed form on the reduced Gram, sharpened by its invariants.

    The closed form gives lambda_1 to full relative accuracy but lambda_3
    only to eps * lambda_1.  The invariants e1 = sum |c_i|^2, e2 = sum |c_i x c_j|^2,
    e3 = sum det(c_i, c_j, c_l)^2 are sums of squares, hence relatively
    accurate, and lambda_2 lambda_3 = e3 / lambda_1, lambda_2 + lambda_3 =
    (e2 - lambda_2 lambda_3) / lambda_1 (no cancellation: e2 >= 3 lambda_2
    lambda_3).  Solving that quadratic is relatively accurate unless
    lambda_2 ~ lambda_3; we take whichever route has the smaller error bound.

    The per-set quantities carry a leading failure-set axis, so the
    eigen-solver below is written (and compiled) once, not once per set.
    """
    n = len(cols)
    rows = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    prods = [[col[u] * col[v] for u, v in rows] for col in cols]
    pairs = list(itertools.combinations(range(n), 2))
    crosses = {(i, j): _cross(cols[i], cols[j]) for i, j in pairs}
    cross_sq = {p: _sum(w * w for w in crosses[p]) for p in pairs}
    dets_sq = {
        (i, j, m): _sum(u * w for u, w in zip(cols[i], crosses[j, m])) ** 2
        for i, j, m in itertools.combinations(range(n), 3)
    }
    g = [_masked_sum(keep_masks(n, k, 1), [p[e] for p in prods]) for e in range(6)]
    e2 = _masked_sum(keep_masks(n, k, 2), [cross_sq[p] for p in pairs])
    e3 = _masked_sum(keep_masks(n, k, 3), list(dets_sq.values()))
    lam1, lam3_direct = _sym3_extreme_eigenvalues(*g)
    ok = lam1 > 0
    lam1s = jnp.where(ok, lam1, 1)
    prod = e3 / lam1s
    total = jnp.maximum(e2 - prod, 0) / lam1s
    lam2 = 0.5 * total + jnp.sqrt(jnp.maximum(0.25 * total * total - prod, 0))
    lam3_quad = jnp.where(lam2 > 0, prod / jnp.where(lam2 > 0, lam2, 1), 0)
    # Error bounds: quadratic ~ eps lambda_2^2 / gap, direct ~ eps lambda_1.
    use_quad = (lam2 - lam3_quad) * lam1 >= lam2 * lam2
    lam3 = jnp.where(use_quad, lam3_quad, lam3_direct)
    return list(jnp.sqrt(jnp.where(ok, jnp.clip(lam3, 0, None), 0)))
