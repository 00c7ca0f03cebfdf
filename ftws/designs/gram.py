"""Planar designs read off an optimally fault-tolerant Jacobian (Ben-Gharbia, Maciejewski & Roberts 2014).

The Gram matrix G = J^T J fixes a planar positional Jacobian up to a
rotation or mirror of the base, and hence fixes the robot *and* its
configuration: column i of J is the vector from joint i to the end
effector turned by +90 degrees, so |J_i| = sqrt(G_ii) is the distance of
joint i from the end effector and link i (from joint i to joint i + 1) has
length |J_i - J_{i+1}| = sqrt(G_ii + G_{i+1,i+1} - 2 G_{i,i+1}), with
J_{n+1} = 0.

A signed column permutation J S keeps every local fault-tolerance measure
(failure sets are permuted, sign flips do not change singular values) but
changes G, so enumerating all n! 2^n of them gives every planar robot that
has this Jacobian at some configuration.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math

import numpy as np

from ftws.kernel.measures import fault_tolerance_of
from ftws.kinematics.robots import Planar
from ftws.validation import as_count, failure_count, finite_number

# n! 2^n signed permutations: 645 120 for n = 7, 10 321 920 for n = 8.
MAX_JOINTS = 7


# ------------------------------------------------------------------ Gram
def gram(jac) -> np.ndarray:
    """G = J^T J, shape (..., n, n), for Jacobians ``jac`` of shape (..., m, n) (float64).

    Two planar positional Jacobians with equal Grams belong to the same robot
    in the same configuration, up to a rotation or mirror of the base.
    """
    jac = np.asarray(jac, dtype=np.float64)
    if jac.ndim < 2:
        raise ValueError(f"a Jacobian must have shape (..., m, n), got {jac.shape}")
    return np.swapaxes(jac, -1, -2) @ jac


def _link_lengths(g) -> np.ndarray:
    """a_i = sqrt(G_ii + G_{i+1,i+1} - 2 G_{i,i+1}), a_n = sqrt(G_nn), batched: (..., n)."""
    diag = np.diagonal(g, axis1=-2, axis2=-1)
    upper = np.diagonal(g, offset=1, axis1=-2, axis2=-1)
    squared = np.concatenate([diag[..., :-1] + diag[..., 1:] - 2 * upper, diag[..., -1:]], axis=-1)
    # |J_i - J_{i+1}|^2 is >= 0; rounding can make a zero length slightly negative.
    return np.sqrt(np.clip(squared, 0, None))


def _check_gram(g, rtol: float) -> np.ndarray:
    try:
        g = np.asarray(g, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"a Gram matrix must be an (n, n) array of numbers, got {g!r}") from None
    if g.ndim != 2 or g.shape[0] != g.shape[1] or g.shape[0] < 1:
        raise ValueError(f"a Gram matrix must be square (n, n), got shape {g.shape}")
    if not np.all(np.isfinite(g)):
        raise ValueError(f"a Gram matrix must be finite, got {g.tolist()}")
    scale = max(float(np.max(np.abs(g))), np.finfo(float).tiny)
    asym = float(np.max(np.abs(g - g.T)))
    if asym > rtol * scale:
        raise ValueError(f"a Gram matrix must be symmetric; |G - G^T| reaches {asym:.3g}")
    return 0.5 * (g + g.T)


# The Robot numbers of Ben-Gharbia, Maciejewski & Roberts (2014), Section V, by link symbols.  The 3R
# designs are numbered by reach there too.  Of the 4R numbers the text fixes Robots 3, 4, 5 and 9;
# 7 and 8 follow from its statements; it does not say which of (L_d, L_a, L_d, L_b) and
# (L_d, L_d, L_a, L_b) is Robot 10 and which 11, so they keep the enumeration's order.  The rest
# (1, 2, 6, 12, 13, 14) agree with the order by reach.
_SQ2 = math.sqrt(2)
PAPER_SYMBOLS = {
    3: {"s": math.sqrt(2 / 3), "l": _SQ2},
    4: {"a": math.sqrt(1 - 1 / _SQ2), "b": 1 / _SQ2, "c": 1.0, "d": math.sqrt(1 + 1 / _SQ2)},
}
PAPER_ROBOTS = {
    3: ("sss", "sls", "lss", "lls"),
    4: ("aaab", "acab", "daab", "aadb", "adab", "cacb", "acdb", "dcab", "addb", "dadb", "ddab", "cdcb", "dcdb", "dddb"),
}


def paper_lengths(n: int) -> np.ndarray:
    """Link lengths (designs, n) of the paper's Robots 1, 2, ... for n = 3 or 4 joints (isotropic sigma = 1)."""
    if n not in PAPER_ROBOTS:
        raise ValueError(f"the paper numbers planar 3R and 4R designs, got n = {n!r}")
    symbols = PAPER_SYMBOLS[n]
    return np.array([[symbols[c] for c in robot] for robot in PAPER_ROBOTS[n]])


# ---------------------------------------------------------- one design
@dataclasses.dataclass(frozen=True)
class PlanarDesign:
    """A planar nR robot and the configuration at which it has a given Gram matrix.

    ``lengths`` a_1..a_n; ``design_q`` the relative joint angles theta_1..theta_n
    of the design configuration, with the base turned so that the design
    point p lies on the +x axis, and mirrored so that the first of
    theta_2..theta_n that is not 0 or pi is positive; ``gram`` the Gram matrix
    that ``ftws.jacobian(robot, design_q)`` has there.

    From :func:`enumerate_designs` also: ``number`` (1-based, by increasing
    reach), ``paper_number`` (the Robot number Ben-Gharbia et al. give the
    design, when the Jacobian is one of their two optimal ones, else None),
    ``failures`` and ``k`` (K_k at the design configuration),
    ``signed_permutation`` (the first S, in :func:`signed_permutations`
    order, with this design), and ``configurations``: the design
    configurations of all the distinct Gram matrices J S with these link
    lengths (the same robot can hold the Jacobian in several essentially
    different postures, not related by a base rotation or mirror).
    """

    lengths: np.ndarray  # (n,)
    design_q: np.ndarray  # (n,)
    gram: np.ndarray  # (n, n)
    number: int | None = None
    paper_number: int | None = None
    failures: int | None = None
    k: float | None = None
    signed_permutation: np.ndarray | None = None  # (n, n)
    configurations: np.ndarray | None = None  # (c, n)

    @property
    def n_joints(self) -> int:
        return int(self.lengths.shape[0])

    @property
    def joint_distances(self) -> np.ndarray:
        """Distance of joint i from the end effector, sqrt(G_ii): (n,)."""
        return np.sqrt(np.clip(np.diagonal(self.gram), 0, None))

    @property
    def design_distance(self) -> float:
        """|p| at the design configuration: joint 1 is the base, so sqrt(G_11)."""
        return float(self.joint_distances[0])

    @property
    def reach(self) -> float:
        return float(np.sum(self.lengths))

    def robot(self) -> Planar:
        return Planar(self.lengths)


def _factor_rank2(g, rtol: float) -> np.ndarray:
    """A 2 x n Jacobian with J^T J = G, or a ValueError if G is not PSD of rank <= 2."""
    eigval, eigvec = np.linalg.eigh(g)  # ascending
    scale = max(float(np.max(np.abs(eigval))), np.finfo(float).tiny)
    if eigval[0] < -rtol * scale:
        raise ValueError(f"a Gram matrix must be positive semidefinite; it has eigenvalue {eigval[0]:.6g}")
    if g.shape[0] > 2 and eigval[-3] > rtol * scale:
        raise ValueError(
            f"a planar positional Jacobian has rank <= 2, but this Gram matrix has {int(np.sum(eigval > rtol * scale))}"
            f" eigenvalues above {rtol:g} x the largest (third largest {eigval[-3]:.6g})"
        )
    top = np.clip(eigval[::-1][:2], 0, None)
    vec = eigvec[:, ::-1][:, :2]
    jac = (vec * np.sqrt(top)).T
    if jac.shape[0] < 2:  # n = 1
        jac = np.concatenate([jac, np.zeros_like(jac)], axis=0)
    assert jac.shape == (2, g.shape[0]), jac.shape
    return jac


def _wrap(angle):
    """Angles in (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2 * np.pi)


def _configuration(jac, rtol: float) -> np.ndarray:
    """Relative joint angles at which a planar arm has the positional Jacobian ``jac`` (up to base rotation/mirror)."""
    n = jac.shape[1]
    # p - p_i = R(-90) J_i; link i runs from joint i to joint i + 1.
    to_end = np.stack([jac[1], -jac[0]], axis=-1)  # (n, 2)
    links = to_end - np.concatenate([to_end[1:], np.zeros((1, 2))], axis=0)
    scale = max(float(np.max(np.linalg.norm(to_end, axis=-1))), np.finfo(float).tiny)
    # Turn the base so that p (= to_end[0], joint 1 is at the origin) lies on +x;
    # if p = 0, so that link 1 does.
    anchor = to_end[0] if np.linalg.norm(to_end[0]) > rtol * scale else links[0]
    turn = -math.atan2(anchor[1], anchor[0])
    rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    links = links @ rot.T
    length = np.linalg.norm(links, axis=-1)
    real = length > rtol * scale
    phi = np.arctan2(links[:, 1], links[:, 0])
    # A zero-length link has no direction: let it continue the previous one.
    for i in range(n):
        if not real[i]:
            phi[i] = phi[i - 1] if i else 0.0
    theta = _wrap(np.diff(phi, prepend=0.0))
    theta[np.abs(theta) < 1e-12] = 0.0
    bends = np.flatnonzero(np.abs(np.sin(theta[1:])) > 1e-9)
    if bends.size and theta[1 + bends[0]] < 0:
        theta = -theta  # mirror: p stays on the x axis
        theta[np.isclose(theta, -np.pi, rtol=0, atol=1e-12)] = np.pi
    assert theta.shape == (n,), theta.shape
    return theta


def planar_design(g, *, rtol: float = 1e-8) -> PlanarDesign:
    """The planar nR design with Gram matrix ``g`` (n, n) at its design configuration.

    Link lengths a_i = sqrt(G_ii + G_{i+1,i+1} - 2 G_{i,i+1}), a_n = sqrt(G_nn)
    (in the Jacobian's length unit), and the design configuration (radians)
    at which ``ftws.jacobian(robot, design_q)`` has this Gram matrix.
    ``g`` must be symmetric positive semidefinite of rank <= 2 (to ``rtol``,
    default 1e-8, relative to its largest entry / eigenvalue), as every
    planar positional Gram matrix is; otherwise a ValueError.

    Example::

        ftws.planar_design(ftws.gram(ftws.optimal_jacobian_3r())).lengths  # [1.4142 1.4142 0.8165]
    """
    g = _check_gram(g, rtol)
    jac = _factor_rank2(g, rtol)
    return PlanarDesign(lengths=_link_lengths(g), design_q=_configuration(jac, rtol), gram=g)


# ---------------------------------------------------- signed permutations
def _check_joints(n) -> int:
    n = as_count("n", n)
    if not 1 <= n <= MAX_JOINTS:
        raise ValueError(
            f"signed permutations are enumerated for 1 <= n <= {MAX_JOINTS} joints (n! 2^n of them), got n = {n}"
        )
    return int(n)


@functools.cache
def _signed_permutation_indices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(perm, sign), each (n! 2^n, n): column j of J S is sign_j J[:, perm_j].

    Order: permutations in ``itertools.permutations`` order, and for each
    the sign patterns in ``itertools.product((1, -1), repeat=n)`` order, so
    the identity comes first.
    """
    perms = np.asarray(list(itertools.permutations(range(n))), dtype=np.intp)
    signs = np.asarray(list(itertools.product((1, -1), repeat=n)), dtype=np.int8)
    perm = np.repeat(perms, len(signs), axis=0)
    sign = np.tile(signs, (len(perms), 1))
    perm.flags.writeable = sign.flags.writeable = False
    return perm, sign


def _matrix(perm, sign) -> np.ndarray:
    n = perm.shape[-1]
    out = np.zeros((n, n), dtype=np.int8)
    out[perm, np.arange(n)] = sign
    return out


def signed_permutations(n: int) -> np.ndarray:
    """All n! 2^n signed permutation matrices S, shape (n! 2^n, n, n), int8: J @ S permutes and flips columns.

    Column j of J S is s_j J[:, pi(j)], i.e. S[pi(j), j] = s_j; the order is
    that of :func:`enumerate_designs` (identity first).  1 <= n <= 7.
    """
    n = _check_joints(n)
    perm, sign = _signed_permutation_indices(n)
    out = np.zeros((perm.shape[0], n, n), dtype=np.int8)
    rows = np.arange(perm.shape[0])[:, None]
    out[rows, perm, np.arange(n)[None, :]] = sign
    return out


# ------------------------------------------------------------ enumeration
def _check_planar_jacobian(jac) -> np.ndarray:
    try:
        jac = np.asarray(jac, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"a Jacobian must be a (2, n) array of numbers, got {jac!r}") from None
    if jac.ndim != 2 or jac.shape[0] != 2:
        raise ValueError(f"planar designs come from a 2 x n positional Jacobian, got shape {jac.shape}")
    if not np.all(np.isfinite(jac)):
        raise ValueError("the Jacobian must be finite")
    _check_joints(jac.shape[1])
    if not np.any(jac):
        raise ValueError("the Jacobian is zero: it describes no robot")
    return jac


def _cluster(values, tol) -> np.ndarray:
    """Labels 0, 1, ... (in order of first occurrence) of rows of ``values`` that agree to ``tol`` entrywise.

    Rows are bucketed on a grid of cell ``tol`` (vectorized), then buckets
    whose first rows agree to ``tol`` are merged, since two equal values can
    fall on either side of a cell boundary.
    """
    keys = np.round(values / tol)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(first)  # buckets in order of first occurrence
    reps = values[first[order]]
    merged = np.empty(len(order), dtype=np.intp)
    n_labels = 0
    for b in range(len(order)):
        earlier = np.flatnonzero(np.max(np.abs(reps[:b] - reps[b]), axis=1) <= tol) if b else np.zeros(0, np.intp)
        if len(earlier):
            merged[b] = merged[earlier[0]]
        else:
            merged[b], n_labels = n_labels, n_labels + 1
    bucket_label = np.empty(len(order), dtype=np.intp)
    bucket_label[order] = merged
    return bucket_label[inverse]


def _distinct_designs(jac, tol):
    """Grams of all J S and the designs: [(lengths, indices of J S with distinct G)], in enumeration order."""
    n = jac.shape[1]
    perm, sign = _signed_permutation_indices(n)
    g = gram(jac)
    s = sign.astype(np.float64)
    grams = g[perm[:, :, None], perm[:, None, :]] * s[:, :, None] * s[:, None, :]  # S^T G S, (N, n, n)
    lengths = _link_lengths(grams)
    assert grams.shape == (perm.shape[0], n, n) and lengths.shape == (perm.shape[0], n)
    design = _cluster(lengths, tol)
    # Gram entries are products of two lengths: compare them to tol x the column scale.
    gram_tol = tol * math.sqrt(float(np.max(np.diagonal(g))))
    groups = []
    for label in range(int(design.max()) + 1):
        members = np.flatnonzero(design == label)
        posture = _cluster(grams[members].reshape(len(members), -1), gram_tol)
        _, first = np.unique(posture, return_index=True)
        groups.append((lengths[members[0]], members[np.sort(first)].tolist()))
    return grams, groups


def _by_reach(groups, tol):
    """Increasing reach; equal reach (to n tol) by link lengths, lexicographically (first differing entry)."""

    def compare(x, y):
        (ax, _), (ay, _) = x, y
        n = len(ax)
        if abs(ax.sum() - ay.sum()) > n * tol:
            return -1 if ax.sum() < ay.sum() else 1
        for u, v in zip(ax, ay):
            if abs(u - v) > tol:
                return -1 if u < v else 1
        return 0

    return sorted(groups, key=functools.cmp_to_key(compare))


def _paper_numbers(jac, lengths, tol) -> list[int | None]:
    """The paper's Robot number of each design (lengths (D, n)), when the designs are exactly the paper's.

    Lengths scale with the Jacobian: they are compared in units of its
    largest singular value (1 for the paper's isotropic Jacobians).
    """
    n = jac.shape[1]
    if n not in PAPER_ROBOTS or len(lengths) != len(PAPER_ROBOTS[n]):
        return [None] * len(lengths)
    sigma = float(np.linalg.svd(jac, compute_uv=False)[0])
    gap = np.max(np.abs(lengths[:, None, :] / sigma - paper_lengths(n)[None]), axis=-1)  # (D, paper)
    match = gap <= tol / sigma
    if not (np.all(match.sum(axis=1) == 1) and np.all(match.sum(axis=0) == 1)):
        return [None] * len(lengths)
    return [int(np.argmax(row)) + 1 for row in match]


def _ordered_designs(jac, tol, rtol) -> list[PlanarDesign]:
    """The designs of :func:`enumerate_designs` without K: numpy only (the catalog builds on it at import)."""
    grams, groups = _distinct_designs(jac, tol)
    perm, sign = _signed_permutation_indices(jac.shape[1])
    ordered = _by_reach(groups, tol)
    papers = _paper_numbers(jac, np.array([lengths for lengths, _ in ordered]), tol)
    out = []
    for number, (lengths, members) in enumerate(ordered, start=1):
        postures = [planar_design(grams[j], rtol=rtol) for j in members]
        out.append(
            dataclasses.replace(
                postures[0],
                lengths=lengths,
                number=number,
                paper_number=papers[number - 1],
                signed_permutation=_matrix(perm[members[0]], sign[members[0]]),
                configurations=np.stack([d.design_q for d in postures]),
            )
        )
    return out


def ordered_designs(jac, *, tol: float | None = None, rtol: float = 1e-8) -> list[PlanarDesign]:
    """The designs of :func:`enumerate_designs`, numbered and ordered as there, without K (numpy only, so
    that the catalog builds on it at import): ``jac`` (2, n), ``tol`` and ``rtol`` as there."""
    return _ordered_designs(jac, _check_tol(jac, tol), rtol)


def _check_tol(jac, tol) -> float:
    if tol is None:
        return 1e-6 * float(np.max(np.linalg.norm(jac, axis=0)))
    return finite_number("tol", tol, above=0)


def enumerate_designs(jac, failures: int, *, tol: float | None = None, rtol: float = 1e-8) -> tuple[PlanarDesign, ...]:
    """All distinct planar designs of the signed column permutations J S of a 2 x n Jacobian.

    ``jac`` (2, n), n <= 7; ``failures`` the k that the design's K_k is
    reported for (1 <= k <= n - 2).  Returns a tuple of
    :class:`PlanarDesign` (lengths in the Jacobian's length unit, angles in
    radians).

    Two designs are the same when their link-length vectors agree to ``tol``
    in every entry (default 1e-6 times the largest column norm of J).
    Designs are numbered 1, 2, ... by increasing reach; designs of equal
    reach (to n tol) are ordered by their link lengths, lexicographically
    from a_1 (shorter first).  Each comes with its design configuration
    (from the first signed permutation, in :func:`signed_permutations`
    order, that gives it), every other distinct design configuration
    (``configurations``), and K_k there.  For the two optimal Jacobians of
    Ben-Gharbia et al. (:func:`optimal_jacobian_3r`, :func:`optimal_jacobian_4r`,
    or any rotation, mirror or scaling of them) ``paper_number`` is the
    Robot number the paper gives the design: the 3R designs are numbered
    by reach there too, the 4R ones are not (the paper's Robots 3, 4, 5 are
    designs 5, 3, 4 by reach).  ``rtol`` is passed to
    :func:`planar_design`.

    Example::

        designs = ftws.enumerate_designs(ftws.optimal_jacobian_4r(), failures=2)
        len(designs), designs[0].lengths, designs[0].k  # 14, [0.5412 0.5412 0.5412 0.7071], 0.38268
    """
    jac = _check_planar_jacobian(jac)
    failures = failure_count(failures, jac.shape[1], jac.shape[0], f"a {jac.shape[0]} x {jac.shape[1]} Jacobian")
    designs = _ordered_designs(jac, _check_tol(jac, tol), rtol)
    # At its design configuration a design's Jacobian is J S up to a base
    # rotation or mirror, which leaves K unchanged: one batched call on J S.
    permuted = np.stack([jac @ d.signed_permutation for d in designs])  # (designs, 2, n)
    k = fault_tolerance_of(permuted, failures, dtype=np.float64)
    return tuple(dataclasses.replace(d, failures=failures, k=float(kd)) for d, kd in zip(designs, k))


# ------------------------------------------- optimal Jacobians
def optimal_jacobian_3r() -> np.ndarray:
    """The isotropic (sigma = 1) planar 3R Jacobian, shape (2, 3), with K_1 = 1/sqrt(3) for every failure.

    J = sqrt(2/3) [[1, -1/2, -1/2], [0, sqrt(3)/2, -sqrt(3)/2]]: every
    reduced Jacobian has the same sigma_min, the largest possible for a
    2 x 3 Jacobian with unit singular values.
    """
    s = math.sqrt(3) / 2
    return math.sqrt(2 / 3) * np.array([[1.0, -0.5, -0.5], [0.0, s, -s]])


def optimal_null_space_4r() -> np.ndarray:
    """(4, 2) orthonormal null-space basis whose rows have norm 1/sqrt(2), spaced 45 degrees apart."""
    angle = np.arange(4) * np.pi / 4
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1) / math.sqrt(2)


def optimal_jacobian_4r() -> np.ndarray:
    """An isotropic (sigma = 1) planar 4R Jacobian, shape (2, 4), optimally tolerant to two failures.

    Its null space N (4, 2) has rows of norm 1/sqrt(2) spaced 45 degrees
    apart (``optimal_null_space_4r``).

    Its rows are an orthonormal basis of the orthogonal complement of the
    null space, so J^T J = I - N N^T; optimal K_2 = sqrt((1 - 1/sqrt(2)) / 2).
    """
    null = optimal_null_space_4r()
    # The left singular vectors of N beyond its rank span the complement.
    u, _, _ = np.linalg.svd(null, full_matrices=True)
    jac = u[:, 2:].T
    assert jac.shape == (2, 4), jac.shape
    return jac
