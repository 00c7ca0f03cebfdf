"""The reduced sigma_min of Jacobians with m >= 4 rows: a shared Gram eigensystem.

No closed form: each reduced Gram ^F G = G_P - c_l c_l^T, where P = F minus its last joint l, is
a rank-one downdate of a Gram G_P shared by every set with that prefix (the intact Gram for
k = 1).  Each G_P is diagonalized once, without forming it, by a one-sided Jacobi on the rows of
J_P; each set's smallest eigenvalue is then the smallest root of the secular equation; and where
that root is small, the determinant (from one Householder QR of J^T and its null space, relatively
accurate) divided by the product of the other eigenvalues restores its relative accuracy.
Everything is elementwise over the batch: no LAPACK, so it runs on every device.
"""

from __future__ import annotations

import functools
import operator

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel import fusion
from ftws.kernel.measures.closed_forms import _sum
from ftws.kernel.measures.combinatorics import failure_sets
from ftws.kernel.measures.scaling import power_of_two_unit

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


def _round_robin_pairs(size: int) -> list[list[tuple[int, int]]]:
    """The row pairs of each round of one round-robin sweep, as indices of the rows it starts with.

    Round r rotates the pairs at positions (0, 1), (2, 3), ... of the order reached after r shifts
    (:func:`_round_robin_shift`); naming them by their starting rows leaves the rows in place.
    """
    shift = _round_robin_shift(size)
    order, rounds = list(range(size)), []
    for _ in range(size - 1):
        rounds.append([(order[2 * i], order[2 * i + 1]) for i in range(size // 2)])
        order = [order[i] for i in shift]
    return rounds


def _rotate_pairs(rows, pairs):
    """One round on ``rows`` (a list of (c, *batch) arrays): each of the disjoint ``pairs`` (p, q)
    rotated to be orthogonal, by the rotation that zeroes their dot product."""
    rows = list(rows)
    for p, q in pairs:
        first, second = rows[p], rows[q]
        # Dot products as unrolled sums: as a reduction XLA hands them to a library kernel (YNNPACK)
        # that took 30x as long on these short rows.
        app, aqq, apq = (
            _sum(u[i] * v[i] for i in range(first.shape[0]))
            for u, v in ((first, first), (second, second), (first, second))
        )
        # tan of the rotation angle, the smaller root of t^2 + 2 theta t - 1 = 0 (theta =
        # (aqq - app) / (2 apq)), written without dividing by apq.
        d = aqq - app
        den = jnp.abs(d) + jnp.sqrt(d * d + 4 * apq * apq)
        t = jnp.where(den > 0, 2 * apq * jnp.where(d >= 0, 1, -1) / jnp.where(den > 0, den, 1), 0)
        c = jax.lax.rsqrt(1 + t * t)
        s = t * c
        rows[p], rows[q] = c * first - s * second, s * first + c * second
    return rows


def _jacobi_rows(x, sweeps: int):
    """x (m, c, *batch) with its m rows rotated to be orthogonal: one-sided (Hestenes) Jacobi.

    The rotations are those of the cyclic Jacobi on the Gram x x^T, each computed from the current
    rows' dot products, so the result is V^T x with V the Gram's eigenvectors: its squared row norms
    are the eigenvalues, its columns the eigenbasis coordinates of x's columns, and neither V nor the
    Gram is formed.  Round-robin ordering (:func:`_round_robin_pairs`): each round rotates m / 2
    disjoint row pairs.  The rows are a list of arrays and one loop step is a whole sweep, its rounds
    written out with their pairs by name, so no row moves: permuting a stacked (m, c, *batch) array
    after every round (a round a loop step, the permutation a gather) took 1.4x the CPU time end to
    end (7-DOF full pose, docs/performance.md), with the same values.  Rotating per-entry arrays, XLA
    fused each entry into one computation that redid the rotations before it (twice as slow).  A fixed
    number of sweeps, no data-dependent control flow: elementwise over the batch.  Odd m is padded with
    a zero row, which no rotation moves.
    """
    m = x.shape[0]
    if m % 2:
        x = jnp.concatenate([x, jnp.zeros_like(x[:1])])
    rounds = _round_robin_pairs(x.shape[0])

    def sweep(_, rows):
        for pairs in rounds:
            rows = _rotate_pairs(rows, pairs)
        return rows

    # A loop over sweeps: one sweep compiled, not ``sweeps`` copies of it.
    rows = jax.lax.fori_loop(0, sweeps, sweep, [x[i] for i in range(x.shape[0])])
    return jnp.stack(rows[:m])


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
    lam1, (w1, first) = _smallest_of(lam, w, list(range(m)))
    # The other poles and weights, slot ``first`` taking slot 0's: the secular step then has m - 1
    # poles to divide by, not m with one of them masked to zero weight.
    rest = [(jnp.where(first == j, lam[0], lam[j]), jnp.where(first == j, w[0], w[j])) for j in range(1, m)]
    gaps = [jnp.maximum(x - lam1, 0) for x, _ in rest]
    others = [y * y for _, y in rest]  # the weights of phi
    d2 = functools.reduce(jnp.minimum, gaps)
    w1sq = w1 * w1
    lo = w1sq
    hi = jnp.maximum(jnp.minimum(jnp.maximum(lam1, 0), w1sq + _sum(others)), lo)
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
        # The coefficients of the reflection in each later column, then the reflected columns, each
        # computed once: fused, XLA recomputed every coefficient (a dot product) inside each entry it
        # updates and every reflected entry inside the next step's readers (the 7-DOF determinants
        # took twice as long, the 8-DOF's 2.2 times, measured).
        _, _, betas = fusion.computed_once(_reflection, x, [cols[c][s:] for c in range(s + 1, m)])
        for c, beta in zip(range(s + 1, m), betas):
            # Row s of the reflected column is R's row s: not needed for the determinant, dropped.
            cols[c][s + 1 :] = [yi - beta * xi for xi, yi in zip(x[1:], cols[c][s + 1 :])]
        det, tail = fusion.computed_once(lambda *state: state, det, [cols[c][s + 1 :] for c in range(s + 1, m)])
        for c, entries in zip(range(s + 1, m), tail):
            cols[c][s + 1 :] = entries
    return det


def _reflection(x, ys):
    """(v_0, 1 / (v^T v / 2), [beta for each y of ``ys``]) of the Householder reflection that takes x to a
    multiple of e_0: it maps y to y - beta v, where v = x except v_0.

    v_0 = x_0 + sign(x_0) |x| (no cancellation), so v^T v / 2 = |x| (|x| + |x_0|); a zero x reflects
    nothing (beta 0).
    """
    alpha = jnp.sqrt(_sum(xi * xi for xi in x))
    x0 = x[0]
    v0 = x0 + jnp.where(x0 >= 0, alpha, -alpha)
    half_vv = alpha * (alpha + jnp.abs(x0))
    inv = jnp.where(half_vv > 0, 1 / jnp.where(half_vv > 0, half_vv, 1), 0)
    return v0, inv, [(v0 * y[0] + _sum(xi * yi for xi, yi in zip(x[1:], y[1:]))) * inv for y in ys]


def _householder_step(block):
    """Householder step s on the trailing columns ``block`` ((m - s, L - s, *batch): column s first, each
    from row s down): (|x|^2, (v_0, x[1:], 1 / (v^T v / 2)), the later columns reflected, rows s + 1 on).

    x is column s; the reflection takes it to a multiple of e_0 and each later column y to y - beta v
    (v = x but v_0 = x_0 + sign(x_0) |x|, no cancellation; a zero x reflects nothing), row 0 of which
    (R's row s) is not needed and dropped.
    """
    x = block[0]
    norm_sq = _sum(x[i] * x[i] for i in range(x.shape[0]))
    alpha = jnp.sqrt(norm_sq)
    v0 = x[0] + jnp.where(x[0] >= 0, alpha, -alpha)
    half_vv = alpha * (alpha + jnp.abs(x[0]))
    inv = jnp.where(half_vv > 0, 1 / jnp.where(half_vv > 0, half_vv, 1), 0)
    later = block[1:]
    if not later.shape[0]:
        return norm_sq, (v0, x[1:], inv), later
    betas = (v0 * later[:, 0] + _sum(x[i] * later[:, i] for i in range(1, x.shape[0]))) * inv
    return norm_sq, (v0, x[1:], inv), later[:, 1:] - betas[:, None] * x[1:]


def _gram_det_and_null_space(a):
    """(det(A A^T), N) for the m x L matrix A (m <= L), an (m, L, *batch) array: N, an (L - m, L, *batch)
    array, is an orthonormal basis of A's null space, one vector per row.

    One Householder QR A^T = Q R: det(A A^T) = prod_s R_ss^2, R_ss^2 the squared norm of column s of
    A^T below row s once the reflections before it are applied, and N is Q's last L - m columns,
    H_0 ... H_{m-1} applied (last first) to the trailing unit vectors.  Backward stable without
    pivoting, so det's relative error is ~eps cond (as with pivoted elimination), and branch-free.
    Each step is computed once (``fusion.computed_once``): fused, XLA recomputed every coefficient
    (a dot product) inside each entry it updates and every reflected entry inside the next step's
    readers.  The matrix is held as one array per step, not an array per entry: an entry per array
    made each step a fusion (and a loop-state copy) per entry, ~270 thunks for the 7-DOF arm.
    """
    m, size = a.shape[:2]
    det, reflections, block = None, [], a
    for _ in range(m):
        norm_sq, reflection, block = fusion.computed_once(_householder_step, block)
        det = norm_sq if det is None else det * norm_sq
        reflections.append(reflection)
    unit = jnp.eye(size - m, size, m, dtype=a.dtype).reshape((size - m, size) + (1,) * (a.ndim - 2))
    basis = jnp.broadcast_to(unit, (size - m, size) + a.shape[2:])
    if size == m:  # square: no null space
        return det, basis
    for s in reversed(range(m)):

        def reflect(basis, reflection, s=s):
            v0, x, inv = reflection
            e = basis[:, s:]
            beta = (v0 * e[:, 0] + _sum(x[i] * e[:, i + 1] for i in range(x.shape[0]))) * inv
            head = e[:, :1] - (beta * v0)[:, None]
            return jnp.concatenate([basis[:, :s], head, e[:, 1:] - beta[:, None] * x], axis=1)

        basis = fusion.computed_once(reflect, basis, reflections[s])
    return det, basis


def _pick(x, index):
    """x[index] along the leading axis for static ``index``: stacked static slices (XLA fuses a gather
    into its consumers and recomputes its indices there, several times slower)."""
    if all(i == index[0] for i in index):
        return jnp.broadcast_to(x[index[0]], (len(index),) + x.shape[1:])
    return jnp.stack([x[i] for i in index])


def _sigma_min_gram(cols, k: int, dtype):
    """^F sigma_m for every F of size k (k >= 0), m >= 4: shared Jacobi, secular roots, determinant refinement.

    Shapes: ``cols`` n x m x (*batch) -> C(n, k) x (*batch).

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
    inverse, unit = power_of_two_unit(jnp.max(jnp.abs(jac), axis=(0, 1)))
    jac = jac * inverse
    sets = failure_sets(n, k)

    # det(^F G) = det(G) det(N_F N_F^T), N (n x (n - m)) an orthonormal basis of J's null space and
    # N_F its rows F (the complementary minors of an orthogonal matrix [Q_1 N]: the rows F of N and
    # the other rows of Q_1): one QR of J^T for every set, then a k x k Gram per set, for k = 1 the
    # squared norm of row l of N.  A QR per set did C(n, k) times the work, and with XLA
    # recomputing inside the steps (see _det_sq) the single QR had lost to it.
    def determinants(jac):
        det_g, null = _gram_det_and_null_space(jac)  # null: (n - m, n, *batch)
        if not k:
            return det_g[None]
        if n - m < k:  # fewer than m columns kept: every set singular
            return jnp.zeros((len(sets),) + det_g.shape, det_g.dtype)
        if k == 1:  # the sets (0,), (1,), ... in order: row l of N's squared norm for each l
            return det_g * _sum(null[j] * null[j] for j in range(n - m))
        # det(N_F N_F^T) by the QR of N_F^T ((n - m) x k), stacked over the sets.
        return det_g * _det_sq([tuple(_pick(col, [f[a] for f in sets]) for col in null) for a in range(k)])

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
        if len(prefixes) == 1:  # k = 1: one Gram for every set, its eigenvalues (1, *batch) broadcast where read
            return lam, w
        return [_pick(x, which) for x in lam], w

    lam, w = fusion.computed_once(spectrum, rows)  # (C, *batch) each (w); lam (1, *batch) for k <= 1
    scale = functools.reduce(jnp.maximum, lam)

    if not k:
        mu, (index,) = _smallest_of(lam, list(range(m)))
    else:
        _, mu = _secular_smallest_root(lam, w, steps)
    mu = jnp.maximum(mu, 0)
    near_singular = mu < DETERMINANT_BELOW * scale

    def refined(jac, lam, w, mu, near_singular):
        """mu, with det / (product of the other eigenvalues) where the set is near singular."""
        # Each stage computed once (see ftws.kernel.fusion), not fused into the next and recomputed.
        det = fusion.computed_once(determinants, jac)
        if not k:
            others = functools.reduce(
                operator.mul, [jnp.where(index == i, 1, jnp.maximum(x, 0)) for i, x in enumerate(lam)]
            )
        else:
            others = fusion.computed_once(_others_product, lam, w, mu)
        quotient = jnp.where(others > 0, det / jnp.where(others > 0, others, 1), 0)
        return jnp.where(near_singular, quotient, mu)

    # The refinement is half the kernel, and on a platform's workspace whole chunks need none of it:
    # skipped there.  Bit for bit the same per configuration either way (a configuration that needs
    # it runs it in every chunk it can be in; one that does not gets mu in both branches), so results
    # do not depend on the chunking or the devices.  Under vmap the cond becomes a select of both.
    squared = jax.lax.cond(
        jnp.any(near_singular), refined, lambda jac, lam, w, mu, near_singular: mu, jac, lam, w, mu, near_singular
    )
    sigma = jnp.sqrt(squared) * unit
    return list(sigma)
