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

from ftws.kinematics import forward as kinematics
from ftws.kinematics.robots import check_failures, has_prismatic, unit_scale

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


def materialized(cols, dtype):
    """The columns, computed once and kept in memory (for the m = 3 closed form).

    Otherwise XLA fuses the kinematics into each of the ~100 terms that read
    the columns and recomputes the whole chain per term, which made the
    kernel from q several times slower than from a given Jacobian (see the
    benchmarks).  For m = 2 the recomputation is cheaper than the round trip
    through memory, except for long arms.
    """
    return columns_of(jax.lax.optimization_barrier(kinematics.stack_columns(cols, dtype)))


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
    c = functools.reduce(lambda acc, a: acc * t + a, _ROOT_START[-2::-1], jnp.full_like(t, _ROOT_START[-1]))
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


def uses_lapack(m: int) -> bool:
    """Whether the sigma_min of an m-row Jacobian goes through LAPACK (a batched SVD) rather than a closed form."""
    return m > 3


def _sigma_min_generic(jac, k):
    n = jac.shape[1]
    kept = np.asarray([_kept(n, f) for f in failure_sets(n, k)], dtype=np.int32)
    reduced = jnp.moveaxis(jac[:, kept], 1, 0)  # (C, m, n - k)
    return jnp.linalg.svd(reduced, compute_uv=False)[:, -1]


def reduced_sigma_min_columns(cols, k: int, dtype=None):
    """^F sigma_m for every failure set F of size k, a list of C(n, k) arrays, from column form.

    The closed forms (m = 2, 3) broadcast over any batch shape; m >= 4 stacks
    the batch and vmaps an SVD.
    """
    m, n = len(cols[0]), len(cols)
    if m == 2:
        out = _sigma_min_m2(cols, k)
    elif m == 3:
        # One batch shape for all entries (a pose row of constants, say), so
        # that the failure-set axis leads every array.
        flat = jnp.broadcast_arrays(*[e for col in cols for e in col])
        out = _sigma_min_m3([tuple(flat[3 * c : 3 * c + 3]) for c in range(n)], k)
    else:
        jac = kinematics.stack_columns(cols, dtype)  # (m, n, *batch)
        batch = jac.shape[2:]
        flat = jac.reshape((m, n, -1))
        sig = jax.vmap(lambda j: _sigma_min_generic(j, k), in_axes=2, out_axes=1)(flat)  # (C, N)
        out = [s.reshape(batch) for s in sig]
    assert len(out) == math.comb(n, k), (len(out), n, k)
    return out


def fault_tolerance_columns(cols, k: int, dtype=None):
    """K_k = min over failure sets, elementwise over the batch."""
    return functools.reduce(jnp.minimum, reduced_sigma_min_columns(cols, k, dtype))


def reduced_sigma_min_single(jac, k: int):
    """^F sigma_m for every failure set F of size k: (C(n, k),)."""
    m, n = jac.shape
    if m > 3:
        out = _sigma_min_generic(jac, k)
    else:
        out = jnp.stack([jnp.asarray(s, jac.dtype) for s in reduced_sigma_min_columns(columns_of(jac), k)])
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
    q = np.asarray(q, dtype=dtype)
    if q.ndim < 1 or q.shape[-1] != robot.n_joints:
        raise ValueError(
            f"q must have shape (..., {robot.n_joints}) for this {robot.n_joints}-joint arm, got {q.shape}"
        )
    return q


def _as_jac(jac, dtype):
    jac = np.asarray(jac, dtype=dtype)
    if jac.ndim < 2:
        raise ValueError(f"a Jacobian must have shape (..., m, n), got {jac.shape}")
    return jac


def _batch_jac(fn, jac, *args):
    lead = jac.shape[:-2]
    flat = jac.reshape((-1,) + jac.shape[-2:])
    out = jax.vmap(lambda j: fn(j, *args))(flat)
    return out.reshape(lead + out.shape[1:])


@functools.partial(jax.jit, static_argnames=("failures", "measure"))
def _robot_core(robot, q, failures, measure):
    TRACES["robot", measure] += 1
    if measure in ("sigmas", "k") and robot.task_dim <= 3:
        # Structure of arrays: one (N,) array per joint, so the kinematics and
        # the closed forms are elementwise over configurations.
        flat = q.reshape((-1, q.shape[-1]))
        cols, _ = kinematics.jacobian_columns(robot, list(flat.T))
        if robot.task_dim == 3:
            cols = materialized(cols, q.dtype)
        return _columns_measure(cols, failures, measure, q.shape[:-1], q.dtype)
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
    m = jac.shape[-2]
    if measure in ("sigmas", "k") and m <= 3:
        flat = jac.reshape((-1,) + jac.shape[-2:])
        return _columns_measure(columns_of(jnp.moveaxis(flat, 0, -1)), failures, measure, jac.shape[:-2], jac.dtype)
    if measure == "sigmas":
        return _batch_jac(reduced_sigma_min_single, jac, failures)
    if measure == "k":
        return _batch_jac(reduced_sigma_min_single, jac, failures)
    if measure == "rho":
        return _batch_jac(relative_manipulability_single, jac, failures)
    if measure == "singular_values":
        return jnp.linalg.svd(jac, compute_uv=False)
    raise AssertionError(measure)


def _check_jac_failures(jac, failures):
    m, n = jac.shape[-2:]
    if isinstance(failures, bool) or not isinstance(failures, (int, np.integer)):
        raise TypeError(f"failures must be an integer, got {failures!r}")
    if not 1 <= failures <= n - m:
        raise ValueError(f"failures must be between 1 and n - m = {n - m} for an {m} x {n} Jacobian, got {failures}")
    return int(failures)


def _largest_power(m: int, measure: str) -> int:
    """The highest power of a length the measure's kernel forms (its squares of minors).

    The m = 2, 3 closed forms sum squared m x m minors (length^(2m)); the
    relative manipulability does for any m; the SVD of m >= 4 only squares.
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
    runs scaled to unit reach by a power of two (exact, see ``unit_scale``);
    other arms run as given (so no new trace).  Prismatic joints have unit,
    not length, Jacobian columns, so those arms cannot be rescaled: outside
    the range they are refused.
    """
    scale = unit_scale(robot)
    bound = _safe_exponent(dtype, robot.task_dim, measure)
    exponent = round(math.log2(scale))
    if abs(exponent) <= bound:
        return robot, 1.0
    if has_prismatic(robot):
        lo, hi = math.ldexp(1.0, -bound), math.ldexp(1.0, bound)
        raise ValueError(
            f"this arm's reach {robot.reach():g} is outside the {np.dtype(dtype)} range {lo:.3g}..{hi:.3g} "
            f"of its {measure!r} kernel: pass dtype=np.float64 (CLI: --dtype float64), or change the length unit"
        )
    return robot.scaled(1.0 / scale), (1.0 if measure == "rho" else scale)


def _robot_measure(robot, q, failures, measure, dtype):
    dtype = _dtype_for(dtype)
    if failures is not None:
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
    if failures is not None:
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
