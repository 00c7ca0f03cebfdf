"""Local fault-tolerance measures of one Jacobian: reduced sigma_min, K_k, relative manipulability.

For k locked joints there are C(n, k) failure sets F, in
``itertools.combinations(range(n), k)`` order.  The reduced Jacobian ^F J
drops the columns in F; ^F sigma_m is its smallest singular value and
K_k = min_F ^F sigma_m.

The closed forms share work between failure sets: every quantity they need
is a sum, over the *kept* columns (or pairs, or triples of kept columns), of
a per-column (pair, triple) term.  So the terms are computed once per
configuration and each failure set is one row of a 0/1 mask matrix; a
matmul then gives all sets at once.  Because every term is a square (a
Binet-Cauchy expansion), the sums have no cancellation and the smallest
singular value keeps full *relative* accuracy near singularities, where the
textbook ``lambda_min = tr/2 - sqrt(...)`` loses it.
"""

from __future__ import annotations

import collections
import functools
import itertools
import math
import operator

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel import fusion
from ftws.kinematics import forward as kinematics
from ftws.kinematics.robots import check_failures, has_prismatic, unit_scale
from ftws.validation import failure_count, real_array

# Counts how often each jitted core is traced (tests assert that new values
# of the robot parameters or of q do not retrace).
TRACES: collections.Counter = collections.Counter()


# ------------------------------------------------------------ failure sets
@functools.cache
def failure_sets(n: int, k: int) -> tuple[tuple[int, ...], ...]:
    """All C(n, k) sets of k failed joints (0-based joint indices), in ``itertools.combinations`` order.

    This is the column order of :func:`reduced_sigmas` and of every ``sigmas``
    or ``margin`` array of a result::

        ftws.failure_sets(3, 2)  # ((0, 1), (0, 2), (1, 2))
    """
    return tuple(itertools.combinations(range(n), k))


@functools.cache
def _keep_masks(n: int, k: int, size: int) -> np.ndarray:
    """(C(n,k), C(n,size)) 0/1: subset S of columns survives failure set F."""
    sets = failure_sets(n, k)
    subsets = list(itertools.combinations(range(n), size))
    mask = np.zeros((len(sets), len(subsets)))
    for i, failed in enumerate(sets):
        locked = set(failed)
        for j, sub in enumerate(subsets):
            mask[i, j] = not locked.intersection(sub)
    return mask


def _subset_index(n: int, size: int):
    return np.asarray(list(itertools.combinations(range(n), size)), dtype=np.int32).T


# ------------------------------------------------------ per-column terms
def _pair_crosses_sq(jac):
    """Squared norms of c_i ^ c_j over pairs i < j (2 x 2 minors, summed over row pairs)."""
    m, n = jac.shape
    i, j = _subset_index(n, 2)
    ci, cj = jac[:, i], jac[:, j]
    if m == 2:
        return (ci[0] * cj[1] - ci[1] * cj[0]) ** 2
    cross = jnp.cross(ci.T, cj.T)
    return jnp.sum(cross * cross, axis=-1)


def _triple_dets_sq(jac):
    """Squared 3 x 3 minors det(c_i, c_j, c_k) for a 3 x n Jacobian."""
    n = jac.shape[1]
    i, j, k = _subset_index(n, 3)
    det = jnp.sum(jac[:, i] * jnp.cross(jac[:, j].T, jac[:, k].T).T, axis=0)
    return det * det


def _maximal_minors_sq(jac):
    """Squared m x m minors of an m x n Jacobian (Binet-Cauchy terms of det J J^T)."""
    m, n = jac.shape
    if m == 2:
        return _pair_crosses_sq(jac)
    if m == 3:
        return _triple_dets_sq(jac)
    cols = _subset_index(n, m)  # (m, C)
    sub = jnp.moveaxis(jac[:, cols], 2, 0)  # (C, m, m)
    return jnp.linalg.det(sub) ** 2


# ------------------------------------------------------ smallest sigmas
# The closed forms take the Jacobian in column form, a list of n tuples of
# m arrays (see ``_kinematics.jacobian_columns``): scalars for one
# configuration, or whole batches (any broadcastable shapes), so that the
# arithmetic is elementwise across configurations and XLA vectorizes it.
# The per-failure-set sums are unrolled: each is a handful of adds, and
# written out they fuse with the kinematics into one loop over the batch.


def _masked(mask, terms):
    return jnp.asarray(mask, terms.dtype) @ terms


def _sum(terms):
    return functools.reduce(operator.add, terms)


def _kept(n, failed):
    return [c for c in range(n) if c not in failed]


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def jacobian_columns_once(robot, values, dtype):
    """``(columns, tip position, unit)`` of the kinematics on per-joint ``values``, for m >= 3 computed once.

    Every closed-form term and every Gram or minor entry reads the columns; without
    :func:`ftws.kernel.fusion.computed_once` XLA recomputes the whole chain inside each reader (measured:
    the 7-DOF full-pose kernel took 1.9x as long).  For m = 2 the recomputation is cheaper than the
    round trip through memory.

    For m = 3 the columns come divided by ``unit``, the power of two of each Jacobian's largest entry
    (exact; None for other m): multiply the sigmas by it.  The closed form sums squared 3 x 3 minors
    (length^6), and the arm's own scaling (:func:`unit_robot`) keeps them in range only where the
    Jacobian is not much smaller than the reach (a huge offset along the joint axes makes it so).  The
    m >= 4 kernel scales inside; for m = 2 the last link's column bounds the Jacobian from below.
    Done here, inside the stage that is computed anyway, it costs nothing measurable; as a stage of its
    own it made the 7-DOF positional curve twice as slow.
    """
    if robot.task_dim == 2:
        cols, p = kinematics.jacobian_columns(robot, values)
        return cols, p, None

    def columns_and_tip(*values):
        cols, p = kinematics.jacobian_columns(robot, list(values))
        jac = kinematics.stack_columns(cols, dtype)
        tip = tuple(jnp.asarray(x, dtype) for x in p)
        if robot.task_dim != 3:
            return jac, tip, ()
        largest = functools.reduce(jnp.maximum, [jnp.abs(jac[r, c]) for r in range(3) for c in range(jac.shape[1])])
        _, exponent = jnp.frexp(largest)
        return jac * jnp.ldexp(jnp.ones_like(largest), -exponent), tip, exponent

    jac, p, exponent = fusion.computed_once(columns_and_tip, *values)
    unit = None if robot.task_dim != 3 else jnp.ldexp(jnp.ones(exponent.shape, jac.dtype), exponent)
    return columns_of(jac), p, unit


def columns_of(jac):
    """Column form of a Jacobian array (m, n, *batch)."""
    m, n = jac.shape[:2]
    return [tuple(jac[r, c] for r in range(m)) for c in range(n)]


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
    g = [_masked_sum(_keep_masks(n, k, 1), [p[e] for p in prods]) for e in range(6)]
    e2 = _masked_sum(_keep_masks(n, k, 2), [cross_sq[p] for p in pairs])
    e3 = _masked_sum(_keep_masks(n, k, 3), list(dets_sq.values()))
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


def _masked_sum(mask, terms):
    """(C, *batch): row c of the 0/1 mask (C, T) picks which of the T terms to add.

    A matmul, on purpose: XLA never duplicates a dot into its consumers, so
    the sums are computed once and kept, where elementwise sums would be
    recomputed inside every fusion of the eigen-solver that reads them (1.7x
    slower for the 7-DOF arm).  HIGHEST precision: no reduced-precision
    matmul (TF32 on GPUs).  The masked-out terms add exact zeros.
    """
    assert mask.shape[1] == len(terms), (mask.shape, len(terms))
    stacked = jnp.stack(jnp.broadcast_arrays(*terms))
    return jnp.tensordot(jnp.asarray(mask, stacked.dtype), stacked, axes=1, precision=jax.lax.Precision.HIGHEST)


# ------------------------------------------------ m >= 4: shared Gram eigensystem
# No closed form: each reduced Gram ^F G = G_P - c_l c_l^T, where P = F minus its last joint l, is
# a rank-one downdate of a Gram G_P shared by every set with that prefix (the intact Gram for
# k = 1).  Each G_P is diagonalized once, without forming it, by a one-sided Jacobi on the rows of
# J_P; each set's smallest eigenvalue is then the smallest root of the secular equation; and where
# that root is small, the determinant (from a Householder QR of the reduced Jacobian, relatively
# accurate) divided by the product of the other eigenvalues restores its relative accuracy.
# Everything is elementwise over the batch: no LAPACK, so it runs on every device.

# Sweeps of the Jacobi, measured (tests/test_measures_m6.py): the off-diagonal mass of a 6 x 6 Gram
# falls below eps ||G|| after 5 sweeps in float32 and 6 in float64 (quadratic convergence); 4 sweeps
# in float32 left errors of 8e-4 sigma_max.
JACOBI_SWEEPS = {np.dtype(np.float32): 5, np.dtype(np.float64): 6}
# Steps of the two-pole model on the secular equation (measured: 4 reach float32, 5 float64).
SECULAR_STEPS = {np.dtype(np.float32): 5, np.dtype(np.float64): 7}
# Below this fraction of lambda_max(G_P), a set's sigma_min^2 comes from det / (product of the
# other eigenvalues): the secular root has absolute error ~eps lambda_max, the quotient ~eps cond.
DETERMINANT_BELOW = 1e-2


@functools.cache
def _round_robin_shift(size: int) -> np.ndarray:
    """The permutation that takes one round of the round-robin (circle) ordering to the next.

    In each round the pairs are (0, 1), (2, 3), ...; permuting rows and columns by this after every round
    meets every pair of indices once in ``size - 1`` rounds (one sweep), and the sweep ends in the order it
    began (tests/test_measures_m6.py checks both).
    """
    players = list(range(size))
    layouts = []
    for _ in range(2):
        layout = [0] * size
        for i in range(size // 2):
            layout[2 * i], layout[2 * i + 1] = players[i], players[size - 1 - i]
        layouts.append(layout)
        players = [players[0], players[-1]] + players[1:-1]
    return np.asarray([layouts[0].index(x) for x in layouts[1]])


def _jacobi_rows(x, sweeps: int):
    """x (m, c, *batch) with its m rows rotated to be orthogonal: one-sided (Hestenes) Jacobi.

    The rotations are those of the cyclic Jacobi on the Gram x x^T, each computed from the current
    rows' dot products, so the result is V^T x with V the Gram's eigenvectors: its squared row norms
    are the eigenvalues, its columns the eigenbasis coordinates of x's columns, and neither V nor the
    Gram is formed.  Round-robin ordering: each round rotates the disjoint row pairs (0, 1), (2, 3), ...
    at once and then permutes the rows, so a round is a few whole-array operations (one loop step), not
    m / 2 rotations of per-entry arrays, which XLA fused into one computation per entry that redid the
    rotations before it (twice as slow, measured).  A fixed number of sweeps, no data-dependent control
    flow: elementwise over the batch.  Odd m is padded with a zero row, which no rotation moves.
    """
    m = x.shape[0]
    if m % 2:
        x = jnp.concatenate([x, jnp.zeros_like(x[:1])])
    size = x.shape[0]
    half = size // 2
    shift = _round_robin_shift(size)

    def round_(_, x):
        pairs = x.reshape((half, 2) + x.shape[1:])
        first, second = pairs[:, 0], pairs[:, 1]
        # Dot products as unrolled sums: as a reduction XLA hands them to a library kernel (YNNPACK)
        # that took 30x as long on these short rows.
        app, aqq, apq = (
            _sum(u[:, i] * v[:, i] for i in range(x.shape[1]))
            for u, v in ((first, first), (second, second), (first, second))
        )
        # tan of the rotation angle, the smaller root of t^2 + 2 theta t - 1 = 0 (theta =
        # (aqq - app) / (2 apq)), written without dividing by apq.
        d = aqq - app
        den = jnp.abs(d) + jnp.sqrt(d * d + 4 * apq * apq)
        t = jnp.where(den > 0, 2 * apq * jnp.where(d >= 0, 1, -1) / jnp.where(den > 0, den, 1), 0)
        c = jax.lax.rsqrt(1 + t * t)[:, None]
        s = t[:, None] * c
        rotated = jnp.stack([c * first - s * second, s * first + c * second], axis=1)
        # A gather (static slices stacked were slower); in bounds by construction.
        return rotated.reshape(x.shape)[jnp.asarray(shift.tolist())]

    # A loop over rounds: one round compiled, not sweeps x (size - 1) copies of it.
    return jax.lax.fori_loop(0, sweeps * (size - 1), round_, x)[:m]


def _smallest_of(values, *others):
    """The smallest of ``values`` (a list of arrays) and, for each list in ``others``, its entry at that index."""
    best, picked = values[0], [o[0] for o in others]
    for i in range(1, len(values)):
        smaller = values[i] < best
        best = jnp.where(smaller, values[i], best)
        picked = [jnp.where(smaller, o[i], p) for o, p in zip(others, picked)]
    return best, picked


def _secular_smallest_root(lam, w, steps: int):
    """Smallest eigenvalue mu of diag(lam) - w w^T (lam unsorted), by a fixed number of model steps.

    mu solves 1 = sum_j w_j^2 / (lam_j - mu) below lambda_1 = min lam (interlacing).  In delta =
    lambda_1 - mu > 0 the sum is S(delta) = w_1^2 / delta + phi(delta), phi the terms of the other
    poles (gaps d_j = lam_j - lambda_1 >= d_2).  Each step models phi by A + B / (d_2 + delta),
    matching its value and slope at the current delta (exact when two poles carry all the weight),
    and solves the model's quadratic: measured, 4 steps reach float32 and 5 float64 from the start
    below, where one-pole Newton took 9 to 12.  The root lies in [w_1^2, min(lambda_1, |w|^2)]
    (S >= w_1^2 / delta, S <= |w|^2 / delta, mu >= 0 as a Gram eigenvalue); each step is clamped there.
    """
    m = len(lam)
    lam1, (w1,) = _smallest_of(lam, w)
    _, (first,) = _smallest_of(lam, list(range(m)))
    gaps = [jnp.maximum(x - lam1, 0) for x in lam]
    wsq = [x * x for x in w]
    others = [jnp.where(first == j, 0, x) for j, x in enumerate(wsq)]  # the weights of phi
    big = jnp.finfo(lam1.dtype).max
    d2 = functools.reduce(jnp.minimum, [jnp.where(first == j, big, g) for j, g in enumerate(gaps)])
    w1sq = w1 * w1
    lo = w1sq
    hi = jnp.maximum(jnp.minimum(jnp.maximum(lam1, 0), _sum(wsq)), lo)
    tiny = jnp.finfo(lam1.dtype).tiny

    def step(_, delta):
        r = [1 / jnp.maximum(g + delta, tiny) for g in gaps]
        phi = _sum(x * y for x, y in zip(others, r))
        slope = _sum(x * y * y for x, y in zip(others, r))
        near = d2 + delta
        b_model = slope * near * near
        a = jnp.maximum(1 - (phi - slope * near), tiny)  # 1 - A; A = sum w_j^2 (d_j - d_2) / (d_j + delta)^2 >= 0
        # a delta^2 + b delta - w_1^2 d_2 = 0, its positive root in the form without cancellation.
        b = a * d2 - w1sq - b_model
        disc = jnp.sqrt(b * b + 4 * a * w1sq * d2)
        delta = jnp.where(b <= 0, (disc - b) / (2 * a), 2 * w1sq * d2 / jnp.maximum(b + disc, tiny))
        return jnp.clip(delta, lo, hi)

    # A loop: one step compiled, not ``steps`` copies.
    delta = jax.lax.fori_loop(0, steps, step, hi)
    return delta, lam1 - delta


def _poly_times_linear(poly, root):
    """Coefficients (ascending) of poly(x) * (root - x)."""
    out = [root * poly[0]]
    for i in range(1, len(poly)):
        out.append(root * poly[i] - poly[i - 1])
    out.append(-poly[-1])
    return out


def _others_product(lam, w, mu):
    """prod_{j >= 2} mu_j: the product of all but the smallest eigenvalue mu of diag(lam) - w w^T.

    p(x) = det(diag(lam) - w w^T - x I) = prod_i (lam_i - x) - sum_j w_j^2 prod_{i != j} (lam_i - x)
    (the secular determinant), and p(x) = (mu - x) R(x) with R(0) the product wanted: synthetic
    division of p's coefficients by (mu - x).  R(0) = e_{m-1} - e_{m-2} mu + ... decreases
    geometrically when mu is small, so mu's absolute error barely moves it.
    """
    m = len(lam)
    one = jnp.ones_like(lam[0])
    coeffs = [one]
    for x in lam:
        coeffs = _poly_times_linear(coeffs, x)
    for j in range(m):
        part = [w[j] * w[j]]
        for i in range(m):
            if i != j:
                part = _poly_times_linear(part, lam[i])
        coeffs = [a - (b if d < len(part) else 0) for d, (a, b) in enumerate(zip(coeffs, part + [0]))]
    r = -coeffs[m]
    for d in range(m - 1, 0, -1):
        r = mu * r - coeffs[d]
    return r


def _det_sq(columns):
    """det(M^T M) of the L x m matrix M (L >= m) with these m columns (each a tuple of L arrays): det(M)^2
    when M is square.  By Householder QR on per-entry arrays: det(M^T M) = prod_s R_ss^2, and R_ss^2 is
    the squared norm of column s below row s once the reflections of the columns before it are applied.

    Backward stable without pivoting (so the relative error of det is ~eps cond(M), as with pivoted
    elimination), and branch-free: partial pivoting's row swaps, written as selects on per-entry arrays,
    were recomputed by XLA inside their consumers, and the minors took about twice the time.
    """
    cols = [list(c) for c in columns]
    m = len(cols)
    det = None
    for s in range(m):
        x = cols[s][s:]
        norm_sq = _sum(xi * xi for xi in x)
        det = norm_sq if det is None else det * norm_sq
        if s == m - 1:
            break
        # The reflection I - 2 v v^T / v^T v with v = x + sign(x_0) |x| e_0 (no cancellation in v_0);
        # v^T v = 2 |x| (|x| + |x_0|).
        alpha = jnp.sqrt(norm_sq)
        x0 = x[0]
        v0 = x0 + jnp.where(x0 >= 0, alpha, -alpha)
        half_vv = alpha * (alpha + jnp.abs(x0))
        inv = jnp.where(half_vv > 0, 1 / jnp.where(half_vv > 0, half_vv, 1), 0)
        for c in range(s + 1, m):
            y = cols[c][s:]
            beta = (v0 * y[0] + _sum(xi * yi for xi, yi in zip(x[1:], y[1:]))) * inv
            # Row s of the reflected column is R's row s: not needed for the determinant, dropped.
            cols[c][s + 1 :] = [yi - beta * xi for xi, yi in zip(x[1:], y[1:])]
    return det


def _pick(x, index):
    """x[index] along the leading axis for static ``index``: stacked static slices (XLA fuses a gather
    into its consumers and recomputes its indices there, several times slower)."""
    if all(i == index[0] for i in index):
        return jnp.broadcast_to(x[index[0]], (len(index),) + x.shape[1:])
    return jnp.stack([x[i] for i in index])


def _sigma_min_gram(cols, k: int, dtype):
    """^F sigma_m for every F of size k (k >= 0), m >= 4: shared Jacobi, secular roots, determinant refinement.

    As in the m = 3 form, the per-set (per-minor, per-prefix) quantities carry a leading axis over
    the sets, so that each solver is written and compiled once, not once per set.
    """
    m, n = len(cols[0]), len(cols)
    dtype = np.dtype(cols[0][0].dtype if dtype is None else dtype)
    sweeps, steps = JACOBI_SWEEPS[dtype], SECULAR_STEPS[dtype]
    jac = jnp.stack([jnp.stack(col) for col in cols], axis=1)  # (m, n, *batch)
    # Each Jacobian scaled by a power of two (exact) to entries below 1: the minors and the
    # products of eigenvalues reach length^(2m), which would leave float32's range for arms of
    # reach outside ~0.03 .. 30; scaled, the range is that of the squares, as for an SVD.
    _, exponent = jnp.frexp(jnp.max(jnp.abs(jac), axis=(0, 1)))
    unit = jnp.ldexp(jnp.ones_like(jac[0, 0]), exponent)
    jac = jac / unit
    sets = failure_sets(n, k)

    # det(^F J ^F J^T) = prod_s R_ss^2 for the QR of (^F J)^T, (n - k) x m: one Householder QR per set.
    # (The Binet-Cauchy sum of the C(n - k, m) squared maximal minors ^F J keeps is the same number;
    # for n - k > m the QR takes fewer operations: 8-DOF k = 1, 8 QRs of 7 x 6 against 28 minors.)
    def determinants(jac):
        kept_by_set = [[c for c in range(n) if c not in f] for f in sets]
        entry = [[_pick(jac[r], [kept[j] for kept in kept_by_set]) for j in range(n - k)] for r in range(m)]
        if n - k == m:  # square: det(^F J)^2 from the QR of ^F J itself (measured 8% faster than of its transpose)
            return _det_sq([tuple(entry[r][j] for r in range(m)) for j in range(m)])
        return _det_sq([tuple(row) for row in entry])  # (C, *batch)

    # Each stage below computed once (see ftws.kernel.fusion), not fused into the next and recomputed.
    det = fusion.computed_once(determinants, jac)

    # One Gram per prefix P (the set without its last joint), diagonalized once: the one-sided
    # Jacobi on the rows of J_P (J without P's columns) leaves V^T J_P, whose squared row norms are
    # the eigenvalues of G_P = J_P J_P^T and whose column l is w = V^T c_l for the set P + {l}.
    prefixes: list[tuple[int, ...]] = sorted({f[:-1] for f in sets}) if k else [()]
    kept = [[c for c in range(n) if c not in pre] for pre in prefixes]
    rows = _jacobi_rows(jnp.stack([jnp.stack([jac[:, c] for c in cs], 1) for cs in kept], 2), sweeps)

    def spectrum(rows):
        lam = [_sum(x * x for x in rows[i]) for i in range(m)]  # (P, *batch) each
        if not k:
            return lam, []
        which = [prefixes.index(f[:-1]) for f in sets]
        # The downdated column of each set in the eigenbasis of its prefix's Gram: (C, *batch) per row.
        w = [jnp.stack([rows[j, kept[p].index(f[-1]), p] for p, f in zip(which, sets)]) for j in range(m)]
        return [_pick(x, which) for x in lam], w

    lam, w = fusion.computed_once(spectrum, rows)  # (C, *batch) each; for k = 0, (1, *batch)
    scale = functools.reduce(jnp.maximum, lam)

    if not k:
        mu, (index,) = _smallest_of(lam, list(range(m)))
        others = functools.reduce(
            operator.mul, [jnp.where(index == i, 1, jnp.maximum(x, 0)) for i, x in enumerate(lam)]
        )
    else:
        _, mu = _secular_smallest_root(lam, w, steps)
        others = fusion.computed_once(_others_product, lam, w, mu)
    mu = jnp.maximum(mu, 0)
    refined = jnp.where(others > 0, det / jnp.where(others > 0, others, 1), 0)
    sigma = jnp.sqrt(jnp.where(mu < DETERMINANT_BELOW * scale, refined, mu)) * unit
    return list(sigma)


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


def reduced_sigma_min_columns(cols, k: int, dtype=None):
    """^F sigma_m for every failure set F of size k, a list of C(n, k) arrays, from column form.

    Every form broadcasts over any batch shape: the closed forms for m = 2, 3,
    the shared Gram eigensystem for m >= 4.
    """
    m, n = len(cols[0]), len(cols)
    if m == 2:
        out = _sigma_min_m2(cols, k)
    else:
        # One batch shape for all entries (a pose row of constants, say), so
        # that the failure-set axis leads every array.
        flat = jnp.broadcast_arrays(*[jnp.asarray(e, dtype) for col in cols for e in col])
        cols = [tuple(flat[m * c : m * c + m]) for c in range(n)]
        out = _sigma_min_m3(cols, k) if m == 3 else _sigma_min_gram(cols, k, dtype)
    assert len(out) == math.comb(n, k), (len(out), n, k)
    return out


def fault_tolerance_columns(cols, k: int, dtype=None):
    """K_k = min over failure sets, elementwise over the batch."""
    return functools.reduce(jnp.minimum, reduced_sigma_min_columns(cols, k, dtype))


def reduced_sigma_min_single(jac, k: int):
    """^F sigma_m for every failure set F of size k: (C(n, k),)."""
    m, n = jac.shape
    out = jnp.stack([jnp.asarray(s, jac.dtype) for s in reduced_sigma_min_columns(columns_of(jac), k, jac.dtype)])
    assert out.shape == (math.comb(n, k),), out.shape
    return out


def relative_manipulability_single(jac, k: int):
    """^F rho = sqrt(det(^F J ^F J^T) / det(J J^T)) for every F: (C(n, k),).

    Both determinants are Binet-Cauchy sums of squared maximal minors, so
    they come from one set of minors; NaN where J itself is singular.
    """
    m, n = jac.shape
    minors = _maximal_minors_sq(jac)
    full = jnp.sum(minors)
    reduced = _masked(_keep_masks(n, k, m), minors)
    return jnp.sqrt(reduced / full)


# --------------------------------------------------------- jitted cores
def _dtype_for(dtype):
    """float32 unless asked (or JAX runs in x64 mode); float64 switches x64 on locally."""
    if dtype is None:
        return np.dtype(jnp.result_type(float))
    dtype = np.dtype(dtype)
    if dtype not in (np.float32, np.float64):
        raise ValueError(f"dtype must be float32 or float64, got {dtype}")
    return dtype


def precision(dtype):
    """A context in which JAX computes in ``dtype`` (float64 needs x64)."""
    return jax.enable_x64(True) if np.dtype(dtype) == np.float64 else _nullcontext()


class _nullcontext:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def _as_q(robot, q, dtype):
    q = real_array("q", q, dtype)
    if q.ndim < 1 or q.shape[-1] != robot.n_joints:
        raise ValueError(
            f"q must have shape (..., {robot.n_joints}) for this {robot.n_joints}-joint arm, got {q.shape}"
        )
    return q


def _as_jac(jac, dtype):
    jac = real_array("jac", jac, dtype)
    if jac.ndim < 2:
        raise ValueError(f"a Jacobian must have shape (..., m, n), got {jac.shape}")
    return jac


def _batch_jac(fn, jac, *args):
    lead = jac.shape[:-2]
    flat = jac.reshape((-1,) + jac.shape[-2:])
    out = jax.vmap(lambda j: fn(j, *args))(flat)
    return out.reshape(lead + out.shape[1:])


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


@functools.partial(jax.jit, static_argnames=("failures", "measure"))
def _robot_core(robot, q, failures, measure):
    TRACES["robot", measure] += 1
    if measure in ("sigmas", "k"):

        def kernel(flat):
            # Structure of arrays: one (N,) array per joint, so the kinematics and
            # the closed forms are elementwise over configurations.
            cols, _, unit = jacobian_columns_once(robot, list(flat.T), q.dtype)
            out = _columns_measure(cols, failures, measure, flat.shape[:1], q.dtype)
            return out if unit is None else out * unit[:, None]

        out = _in_chunks(kernel, q.reshape((-1, q.shape[-1])), _host_chunk(robot.task_dim))
        return out.reshape(q.shape[:-1] + out.shape[1:])
    jac = kinematics.jacobian(robot, q)
    return _jacobian_measure(jac, failures, measure)


@functools.partial(jax.jit, static_argnames=("failures", "measure"))
def _jacobian_core(jac, failures, measure):
    TRACES["jacobian", measure] += 1
    return _jacobian_measure(jac, failures, measure)


def _columns_measure(cols, failures, measure, lead, dtype):
    n_configs = math.prod(lead)
    sig = [
        jnp.broadcast_to(jnp.asarray(s, dtype), (n_configs,)) for s in reduced_sigma_min_columns(cols, failures, dtype)
    ]
    return jnp.stack(sig, axis=-1).reshape(lead + (len(sig),))


def _jacobian_measure(jac, failures, measure):
    """The measure, except that "k" returns all reduced sigmas: callers take the min.

    XLA contracts multiplies and adds differently in different fusions, so a
    min fused into the kernel could differ in the last bit from the min of
    the sigmas the "sigmas" measure returns; the same program for both makes
    K exactly the smallest reported sigma.
    """
    if measure in ("sigmas", "k"):

        def kernel(flat):
            return _columns_measure(columns_of(jnp.moveaxis(flat, 0, -1)), failures, measure, flat.shape[:1], jac.dtype)

        out = _in_chunks(kernel, jac.reshape((-1,) + jac.shape[-2:]), _host_chunk(jac.shape[-2]))
        return out.reshape(jac.shape[:-2] + out.shape[1:])
    if measure == "rho":
        return _batch_jac(relative_manipulability_single, jac, failures)
    if measure == "singular_values":
        return jnp.linalg.svd(jac, compute_uv=False)
    raise AssertionError(measure)


def _check_jac_failures(jac, failures):
    m, n = jac.shape[-2:]
    return failure_count(failures, n, m, f"a {m} x {n} Jacobian")


def _largest_power(m: int, measure: str) -> int:
    """The highest power of a length the measure's kernel forms (its squares of minors).

    The m = 2, 3 closed forms sum squared m x m minors (length^(2m)), as does
    the relative manipulability; the m >= 4 kernel scales each Jacobian to unit
    entries first and the SVD of the intact singular values only squares.
    """
    if measure == "rho" or (measure in ("sigmas", "k") and m <= 3):
        return 2 * m
    return 2


def _safe_exponent(dtype, m: int, measure: str) -> int:
    """|log2 reach| up to which the kernel of ``measure`` runs on the arm as given, in ``dtype``.

    Half the exponent range is left for the values' own spread (small
    sigmas near singularities are squared too), so that
    ``reach ** _largest_power`` takes at most the other half.
    """
    return (np.finfo(dtype).maxexp // 2) // _largest_power(m, measure)


def _finite_rows(x, event_dims: int):
    """(mask of the configurations whose entries are all finite, x with the others set to 0)."""
    finite = np.all(np.isfinite(x), axis=tuple(range(-event_dims, 0)))
    if finite.all():
        return finite, x
    return finite, np.where(finite.reshape(finite.shape + (1,) * event_dims), x, 0)


def _with_nan_rows(out, finite):
    """NaN in the rows of non-finite input: a wrong q or J is never read as a singularity."""
    if finite.all():
        return out
    out = np.array(out, dtype=np.result_type(out, np.float32))
    out[~finite] = np.nan
    return out


def unit_robot(robot, measure, dtype):
    """(the robot the kernel runs on, the factor its K and sigmas are multiplied by).

    An arm so small or so large that its kernel would leave ``dtype``'s range
    runs scaled by a power of two (exact, see ``unit_scale``) to the edge of
    the range, no further: its Jacobian can be far smaller than its reach (a
    huge offset along the joint axes), and scaled to unit reach such an arm's
    entries fell below the smallest normal number, which the CPU flushes to
    zero.  Other arms run as given (so no new trace).  Prismatic joints have
    unit, not length, Jacobian columns, so those arms cannot be rescaled:
    outside the range they are refused.
    """
    bound = _safe_exponent(dtype, robot.task_dim, measure)
    exponent = round(math.log2(unit_scale(robot)))
    if abs(exponent) <= bound:
        return robot, 1.0
    scale = math.ldexp(1.0, exponent - bound if exponent > 0 else exponent + bound)
    if has_prismatic(robot):
        lo, hi = math.ldexp(1.0, -bound), math.ldexp(1.0, bound)
        raise ValueError(
            f"this arm's reach {robot.reach():g} is outside the {np.dtype(dtype)} range {lo:.3g}..{hi:.3g} "
            f"of its {measure!r} kernel: pass dtype=np.float64 (CLI: --dtype float64), or change the length unit"
        )
    return robot.scaled(1.0 / scale), (1.0 if measure == "rho" else scale)


def _robot_measure(robot, q, failures, measure, dtype):
    dtype = _dtype_for(dtype)
    if measure != "singular_values":  # None is not "no failures": it is a mistake, named as such
        failures = check_failures(robot, failures)
    unit, scale = unit_robot(robot, measure, dtype)
    with precision(dtype):
        q = _as_q(robot, q, dtype)
        finite, q = _finite_rows(q, 1)
        out = np.asarray(_robot_core(unit, q, failures, measure))
    if measure == "k":
        out = out.min(axis=-1)
    if scale != 1.0:
        out = out * np.asarray(scale, out.dtype)
    return _with_nan_rows(out, finite)


def _jacobian_measure_np(jac, failures, measure, dtype):
    dtype = _dtype_for(dtype)
    jac = _as_jac(jac, dtype)
    if measure != "singular_values":
        failures = _check_jac_failures(jac, failures)
    finite, jac = _finite_rows(jac, 2)
    # Each Jacobian scaled by the power of two nearest its largest entry (exact), so that the squared
    # minors of the closed forms stay inside the dtype's range whatever the units.
    largest = np.max(np.abs(jac), axis=(-2, -1), initial=0.0)
    _, exponent = np.frexp(np.where(largest > 0, largest, 1))
    scale = np.ldexp(np.ones_like(largest), exponent - 1)  # entries in [1, 2): 2^exponent can overflow
    with precision(dtype):
        out = np.asarray(_jacobian_core((jac / scale[..., None, None]).astype(dtype), failures, measure))
    if measure == "k":
        out = out.min(axis=-1)
    if measure != "rho":
        out = out * (scale[..., None] if out.ndim > scale.ndim else scale).astype(out.dtype)
    return _with_nan_rows(out, finite)


# ------------------------------------------------------------------ public
def reduced_sigmas(robot, q, failures: int = 1, *, dtype=None) -> np.ndarray:
    """^F sigma_m, the smallest singular value of each reduced Jacobian: shape (..., C(n, k)).

    ``robot`` a :class:`ftws.Planar` or :class:`ftws.DH`; ``q`` joint values
    of shape (..., n) (radians; length for prismatic joints), any leading
    batch shape; ``failures`` k, 1 <= k <= n - m (default 1).  Column c is
    the failure set ``failure_sets(n, k)[c]``: the Jacobian with those
    columns removed.  Values in the robot's length unit per radian.
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).

    Example::

        arm = ftws.Planar([1.0, 1.0, 1.0])
        ftws.reduced_sigmas(arm, [[0.0, 1.0, 1.0]], failures=1)  # shape (1, 3)
    """
    return _robot_measure(robot, q, failures, "sigmas", dtype)


def fault_tolerance(robot, q, failures: int = 1, *, dtype=None) -> np.ndarray:
    """K_k = min over the failure sets F of ^F sigma_m: shape (...), one value per configuration.

    The worst-case dexterity of configuration q after any ``failures`` = k
    locked joints (default 1; 1 <= k <= n - m).  ``q`` has shape (..., n),
    radians (length for prismatic joints); the result is in the robot's
    length unit per radian.  The minimum over the columns of
    :func:`reduced_sigmas`.
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).

    Example::

        arm = ftws.Planar([2**0.5, 2**0.5, (2 / 3) ** 0.5])
        q = np.random.default_rng(0).uniform(-np.pi, np.pi, (1000, 3))
        ftws.fault_tolerance(arm, q, failures=1)  # shape (1000,)
    """
    return _robot_measure(robot, q, failures, "k", dtype)


def relative_manipulability(robot, q, failures: int = 1, *, dtype=None) -> np.ndarray:
    """^F rho = sqrt(det(^F J ^F J^T) / det(J J^T)) for each failure set: shape (..., C(n, k)).

    The fraction of the intact arm's manipulability (the volume of its
    velocity ellipsoid) left after the failure F; unitless, in [0, 1].
    ``q`` (..., n), ``failures`` k (default 1), columns in
    :func:`failure_sets` order.
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).
    """
    return _robot_measure(robot, q, failures, "rho", dtype)


def singular_values(robot, q, *, dtype=None) -> np.ndarray:
    """All m singular values of the intact Jacobian J(q), descending: shape (..., m).

    ``q`` (..., n); values in the robot's length unit per radian.
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).
    """
    return _robot_measure(robot, q, None, "singular_values", dtype)


def reduced_sigmas_of(jac, failures: int = 1, *, dtype=None) -> np.ndarray:
    """:func:`reduced_sigmas` of given Jacobians ``jac`` of shape (..., m, n): shape (..., C(n, k)).

    ``failures`` k, 1 <= k <= n - m (default 1); columns in
    :func:`failure_sets` order.  ``jac`` is any array-like (numpy or JAX).
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).
    """
    return _jacobian_measure_np(jac, failures, "sigmas", dtype)


def fault_tolerance_of(jac, failures: int = 1, *, dtype=None) -> np.ndarray:
    """:func:`fault_tolerance` of given Jacobians ``jac`` of shape (..., m, n): shape (...).

    ``failures`` k, 1 <= k <= n - m (default 1).
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).

    Example (the optimal 3R Jacobian: K_1 = 1/sqrt(3))::

        ftws.fault_tolerance_of(ftws.optimal_jacobian_3r(), 1)  # 0.57735 = 1/sqrt(3)
    """
    return _jacobian_measure_np(jac, failures, "k", dtype)


def relative_manipulability_of(jac, failures: int = 1, *, dtype=None) -> np.ndarray:
    """:func:`relative_manipulability` of given Jacobians ``jac`` of shape (..., m, n): shape (..., C(n, k)).

    ``failures`` k, 1 <= k <= n - m (default 1).
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).
    """
    return _jacobian_measure_np(jac, failures, "rho", dtype)


def failure_label(failed) -> str:
    """A failure set as the summaries print it, with 1-based joint numbers: F = {1, 3}."""
    return "F = {" + ", ".join(str(j + 1) for j in failed) + "}"
