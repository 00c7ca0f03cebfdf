"""Across a piece of the fault-tolerant region: staying at max K, its jumps, and the continuous alternative.

W(tau) is a union of annuli (pieces).  A radial path crosses one of them
from its inner edge to its outer edge, the end effector on a fixed ray from
the base (angle 0): joint 1 turns the arm onto the ray.  A planar arm and
its mirror image (q -> -q) have the same K and |p|, so at each bin the
maximizing configuration or its mirror, whichever is closer to the previous
one, is taken.

The path follows the local maximum of K continuously from the first bin's
maximizing configuration, bin by bin.  An *algorithmic singularity* (a
jump) sits between bins i - 1 and i when that continuation reaches less
than max K at bin i and the maximizing configuration there is elsewhere
(another branch): staying at max K then needs a reconfiguration, after
which the path follows the new branch.  Walking outward and walking inward
can meet their jumps at different distances; both are reported.

*Without reconfiguration*, two figures.  From the inner edge: the arm
starts at the piece's inner edge (the side of the design point) at max K,
follows that branch of local maxima continuously outward and never
reconfigures, so it keeps the piece from the inner edge to where K on the
branch first falls below tau.  The best single branch: one branch of local
maxima, followed continuously in both directions from where the max-K walks
start a branch, keeps K >= tau over a sub-annulus of the piece; the largest
such sub-annulus, over the best starting branch, is what following one
branch can keep at best.

Where max K is attained on a whole family of configurations (a plateau),
the walk's configurations are one optimizer's choice among many;
:func:`minimum_joint_motion` gives the least joint motion any path at max K
needs instead (a shortest path over the maximizing set).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ftws.kernel import measures
from ftws.kernel.grid import wrap_angle
from ftws.kinematics import forward as kinematics
from ftws.kinematics.robots import Planar
from ftws.maps.refine import follow_branch, max_k_at
from ftws.maps.refine.sqp import maximize_k
from ftws.maps.request import finite_number, integer_at_least, positive_int
from ftws.results.catalog import catalog_design
from ftws.results.paths import MinimumMotion, RadialPath
from ftws.results.regions import FTRegions, ft_regions

DEFAULT_JUMP_RTOL = 1e-6
DEFAULT_JUMP_ANGLE = 0.1  # radians
# The minimum-motion search: grid points per joint, how far below max K a grid point may be, and the
# largest single-joint step (radians) between neighbouring bins that still counts as continuous motion.
MOTION_RESOLUTION = {3: 360, 4: 72}
MOTION_TOLERANCE = 1e-6
MOTION_JUMP_ANGLE = 0.5
MOTION_SEEDS = 48
SEED_TOLERANCE = 0.1
SAMPLES_PER_BIN = 4


def _on_ray(robot, q):
    """q (P, n) with joint 1 turned so that the end effector lies on the ray at angle 0."""
    with measures.precision(np.float64):
        p = np.asarray(kinematics.position(robot, jnp.asarray(q, jnp.float64)))
    out = np.array(q, np.float64)
    out[:, 0] = wrap_angle(out[:, 0] - np.arctan2(p[:, 1], p[:, 0]))
    return out


def joint_motion(q) -> np.ndarray:
    """sum_j |wrapped theta_j(i) - theta_j(i - 1)| per step, radians: (P - 1,)."""
    return np.sum(joint_steps(q), axis=1)


def joint_steps(q) -> np.ndarray:
    """|wrapped theta_j(i) - theta_j(i - 1)| per step and joint, radians: (P - 1, n)."""
    q = np.asarray(q, np.float64)
    return np.abs(wrap_angle(np.diff(q, axis=0)))


def _closest_mirror(robot, q, previous):
    """Per row, q or its mirror image -q (on the ray), whichever is nearer ``previous`` (P, n)."""
    a, b = _on_ray(robot, q), _on_ray(robot, -q)
    da = np.sum(np.abs(wrap_angle(a - previous)), axis=1)
    db = np.sum(np.abs(wrap_angle(b - previous)), axis=1)
    return np.where((db < da)[:, None], b, a)


class _MaxKWalk(NamedTuple):
    """The walk that stays at max K over a sequence of bins, and where it (re)starts a branch."""

    q: np.ndarray  # (P, n) on the ray
    distance: np.ndarray  # (P,)
    continued_k: np.ndarray  # (P,) what following the branch from the previous bin reached
    jumps: np.ndarray  # path indices i with a reconfiguration between i - 1 and i
    starts: np.ndarray  # path indices where a branch is (re)started: 0 and every shortfall


def _piece_bins(curve, regions: FTRegions, piece: int) -> np.ndarray:
    """The curve's bins of one annulus of W, inner edge to outer edge."""
    bins = np.nonzero(regions.in_region)[0]
    edges = curve.bin_edges
    r_in, r_out = regions.annuli[piece]
    bins = bins[(edges[bins] >= r_in - 1e-12 * regions.reach) & (edges[bins + 1] <= r_out + 1e-12 * regions.reach)]
    if not np.all(np.isfinite(curve.max_k[bins])):
        raise ValueError("the curve has empty bins along the path; refine it (refine=True) first")
    return bins


def _check_piece(regions: FTRegions, piece) -> int | None:
    if piece is None:
        return regions.largest_piece
    piece = integer_at_least("piece", piece, 0)
    if piece >= regions.pieces:
        raise ValueError(f"piece must be the index of an annulus of W (0 .. {regions.pieces - 1}), got {piece}")
    return piece


def _follow_on(curve, q_i, lower, upper):
    """Follow the local maximum of K from q_i (1, n) through the distance intervals [lower_j, upper_j].

    Returns q (L, n) on the ray, K (L,) and |p| (L,); of each configuration
    and its mirror image the one nearer the previous configuration is taken,
    so that the branch moves continuously.
    """
    robot = curve.robot
    fq, fk, fd = follow_branch(
        robot, curve.failures, q_i[0], lower, upper, grid=curve.grid, pad_to=curve.bins
    )  # one compilation per bin count
    # Both mirror images on the ray in one batch; the choice between them is sequential.
    a, b = _on_ray(robot, fq), _on_ray(robot, -fq)
    previous = q_i[0]
    for j in range(fq.shape[0]):
        da = np.sum(np.abs(wrap_angle(a[j] - previous)))
        db = np.sum(np.abs(wrap_angle(b[j] - previous)))
        fq[j] = previous = b[j] if db < da else a[j]
    return fq, fk, fd


def _first_shortfall(continued_k, max_k, jump_rtol: float) -> int:
    """Index of the first bin where the followed branch falls short of max K by more than jump_rtol (relative).

    ``continued_k.size`` when it attains max K all the way.
    """
    short = continued_k < max_k - jump_rtol * np.abs(max_k)
    return int(np.argmax(short)) if short.any() else continued_k.size


def _is_reconfiguration(maximum, reached, jump_angle: float) -> bool:
    """Whether the maximizer (n,) is another branch than the configuration continuation reached (n,).

    A maximum within ``jump_angle`` radians in every joint of where the
    branch got to is that branch, which the follower did not quite reach:
    catching up is no reconfiguration.
    """
    return bool(np.max(np.abs(wrap_angle(maximum - reached))) > jump_angle)


def _stay_at_max_k(curve, bins, max_k, maxima, start, jump_rtol: float, jump_angle: float) -> _MaxKWalk:
    """Walk through ``bins`` in the order given at max K: follow the branch while it attains max K; else jump.

    At a shortfall the walk moves to the curve's maximizing configuration
    there (``maxima``, the mirror image nearer where the branch got) and
    follows on from it; the move is a jump (an algorithmic singularity) when
    that maximizer is another branch (:func:`_is_reconfiguration`).  The
    bins may run outward or inward.
    """
    robot = curve.robot
    lo, hi = curve.bin_edges[bins], curve.bin_edges[bins + 1]
    q = np.empty_like(maxima)
    dist = np.empty(bins.size)
    continued = max_k.copy()
    jumps, starts = [], [0]
    i, q_i, d_i = 0, start, float(curve.argmax_distance[bins[0]])
    while True:
        q[i], dist[i] = q_i[0], d_i
        if i == bins.size - 1:
            break
        fq, fk, fd = _follow_on(curve, q_i, lo[i + 1 :], hi[i + 1 :])
        stop = _first_shortfall(fk, max_k[i + 1 :], jump_rtol)
        q[i + 1 : i + 1 + stop], dist[i + 1 : i + 1 + stop] = fq[:stop], fd[:stop]
        continued[i + 1 : i + 1 + stop] = fk[:stop]
        if stop == fk.size:
            break
        i += stop + 1
        starts.append(i)
        continued[i] = fk[stop]
        q_i = _closest_mirror(robot, maxima[i : i + 1], fq[stop : stop + 1])
        d_i = float(curve.argmax_distance[bins[i]])
        if _is_reconfiguration(q_i[0], fq[stop], jump_angle):
            jumps.append(i)
    return _MaxKWalk(q, dist, continued, np.asarray(jumps, int), np.asarray(starts, int))


def _shared_edges(curve, bins, jumps) -> np.ndarray:
    """The bin edge between path bins i - 1 and i, for each path index i in ``jumps`` (either direction)."""
    return curve.bin_edges[np.maximum(bins[jumps - 1], bins[jumps])] if jumps.size else np.zeros(0)


def _one_branch(curve, bins, j, q_j, k_j):
    """The branch through q_j (1, n) at path bin j, followed inward to bins[0] and outward to bins[-1].

    Returns q (P, n) on the ray, K (P,) and |p| (P,) over all the path's bins.
    """
    lo, hi = curve.bin_edges[bins], curve.bin_edges[bins + 1]
    parts_q, parts_k, parts_d = [q_j], [np.array([k_j])], [np.array([np.nan])]
    if j > 0:
        iq, ik, idist = _follow_on(curve, q_j, lo[:j][::-1], hi[:j][::-1])
        parts_q.insert(0, iq[::-1])
        parts_k.insert(0, ik[::-1])
        parts_d.insert(0, idist[::-1])
    if j < bins.size - 1:
        oq, ok, od = _follow_on(curve, q_j, lo[j + 1 :], hi[j + 1 :])
        parts_q.append(oq)
        parts_k.append(ok)
        parts_d.append(od)
    q, k, d = (np.concatenate(parts) for parts in (parts_q, parts_k, parts_d))
    d[j] = float(np.hypot(*_tip(curve.robot, q[j : j + 1])[0]))
    return q, k, d


def _tip(robot, q):
    with measures.precision(np.float64):
        return np.asarray(kinematics.position(robot, jnp.asarray(q, jnp.float64)))


def _kept_run(k, j: int, threshold: float, rtol: float) -> tuple[int, int]:
    """The longest run of path bins a..b (inclusive) around j with K >= threshold (1 - rtol)."""
    good = k >= threshold * (1 - rtol)
    good[j] = True  # the start sits at max K >= threshold
    a = j
    while a > 0 and good[a - 1]:
        a -= 1
    b = j
    while b < k.size - 1 and good[b + 1]:
        b += 1
    return a, b


def _empty_path(threshold, d0, n, reach) -> RadialPath:
    none = np.zeros(0)
    return RadialPath(
        threshold=threshold,
        design_distance=d0,
        piece=None,
        annulus=None,
        area_fraction=0.0,
        reach=reach,
        bins=np.zeros(0, int),
        distance=none,
        q=np.zeros((0, n)),
        max_k=none,
        continued_k=none,
        jumps=np.zeros(0, int),
        jump_distances=none,
        inward_jump_distances=none,
        joint_motion_deg=0.0,
        joint_motion_per_joint_deg=np.zeros(n),
        reconfiguration_deg=0.0,
        follow_q=np.zeros((0, n)),
        follow_k=none,
        follow_distance=none,
        follow_kept_annulus=None,
        follow_kept_area_fraction=0.0,
        follow_kept_fraction=0.0,
        follow_joint_motion_deg=0.0,
        inner_follow_k=none,
        inner_kept_annulus=None,
        inner_kept_area_fraction=0.0,
        inner_kept_fraction=0.0,
    )


def _resolve_regions(curve, regions, threshold, fraction, rtol, design_distance):
    robot = curve.robot
    if not isinstance(robot, Planar):
        raise ValueError(f"radial paths are defined for planar arms, got {robot!r}")
    if regions is None:
        regions = ft_regions(curve, threshold, fraction=fraction, rtol=rtol, design_distance=design_distance)
    if design_distance is None:
        d0 = regions.design_distance
    else:
        d0 = finite_number("design_distance", design_distance, at_least=0)
    return regions, d0


def radial_path(
    curve,
    regions: FTRegions | None = None,
    *,
    piece=None,
    threshold=None,
    fraction=None,
    rtol: float | None = None,
    design_distance=None,
    jump_rtol: float = DEFAULT_JUMP_RTOL,
    jump_angle: float = DEFAULT_JUMP_ANGLE,
    design_q=None,
) -> RadialPath:
    """The radial path of a planar arm's (refined) max-K curve across one piece of its fault-tolerant region.

    ``regions`` (or ``threshold``/``fraction``/``rtol``, as for
    :func:`ftws.ft_regions`; default W(K_opt)) gives the annuli; ``piece``
    (an index into ``regions.annuli``; default the largest by area) the one
    to cross, from its inner edge to its outer edge.  A jump is flagged
    where continuation falls short of max K by more than ``jump_rtol``
    (relative, >= 0, default 1e-6) and the maximizing configuration is more
    than ``jump_angle`` radians away (> 0, default 0.1) in some joint from
    where continuation got.  ``design_q`` ((n,) radians; default the
    catalog's, for a catalog design at its own k) picks, between the first
    bin's maximizer and its mirror image, the one to start from;
    ``design_distance`` (>= 0, length units) is recorded with the path.
    Returns per path bin P the configurations ``q`` (P, n) radians,
    ``distance`` (P,), ``max_k`` and ``continued_k`` (P,); without
    reconfiguration, ``inner_kept_*`` what the arm keeps starting at the
    inner edge and never reconfiguring, ``follow_kept_*`` what the best
    single branch keeps (:class:`ftws.results.paths.RadialPath`); an empty
    path when W is empty.
    """
    jump_rtol = finite_number("jump_rtol", jump_rtol, at_least=0)
    jump_angle = finite_number("jump_angle", jump_angle, above=0)
    regions, d0 = _resolve_regions(curve, regions, threshold, fraction, rtol, design_distance)
    piece = _check_piece(regions, piece)
    robot = curve.robot
    if piece is None:
        return _empty_path(regions.threshold, d0, robot.n_joints, regions.reach)
    design = catalog_design(curve)
    if design_q is None and design is not None:
        design_q = design.design_q
    bins = _piece_bins(curve, regions, piece)
    max_k = np.asarray(curve.max_k[bins], np.float64)
    maxima = _on_ray(robot, curve.argmax_q[bins])  # the curve's maximizing configurations
    reference = _on_ray(robot, np.asarray(design_q, np.float64)[None]) if design_q is not None else maxima[:1]
    outward = _stay_at_max_k(
        curve, bins, max_k, maxima, _closest_mirror(robot, maxima[:1], reference), jump_rtol, jump_angle
    )
    back = bins[::-1]
    inward = _stay_at_max_k(curve, back, max_k[::-1], maxima[::-1], maxima[-1:], jump_rtol, jump_angle)
    steps = joint_steps(outward.q)
    jumps = outward.jumps

    # Without reconfiguration: the branches the walks start, each followed both ways.  The first is the
    # outward walk's start at the inner edge: followed outward, it is the arm that never reconfigures.
    last = bins.size - 1
    candidates = [(int(j), outward.q[j : j + 1]) for j in outward.starts]
    candidates += [(last - int(j), inward.q[j : j + 1]) for j in inward.starts]
    edges, reach = curve.bin_edges, regions.reach
    best = inner = None
    for j, q_j in candidates:
        fq, fk, fd = _one_branch(curve, bins, j, q_j, max_k[j])
        a, b = _kept_run(fk, j, regions.threshold, regions.rtol)
        area = float((edges[bins[b] + 1] ** 2 - edges[bins[a]] ** 2) / reach**2)
        if inner is None:
            inner = (area, b, fk)
        if best is None or area > best[0]:
            best = (area, a, b, fq, fk, fd)
    assert best is not None and inner is not None, "a piece has at least one starting branch"
    area_kept, a, b, fq, fk, fd = best
    inner_area, inner_end, inner_k = inner
    piece_area = float(regions.piece_area_fractions[piece])
    r_in, r_out = (float(r) for r in regions.annuli[piece])
    return RadialPath(
        threshold=regions.threshold,
        design_distance=None if d0 is None else float(d0),
        piece=piece,
        annulus=(r_in, r_out),
        area_fraction=piece_area,
        reach=reach,
        bins=bins,
        distance=outward.distance,
        q=outward.q,
        max_k=max_k,
        continued_k=outward.continued_k,
        jumps=jumps,
        jump_distances=_shared_edges(curve, bins, jumps),
        inward_jump_distances=_shared_edges(curve, back, inward.jumps),
        joint_motion_deg=float(np.degrees(steps.sum())),
        joint_motion_per_joint_deg=np.degrees(steps.sum(axis=0)),
        reconfiguration_deg=float(np.degrees(steps[jumps - 1].sum())) if jumps.size else 0.0,
        follow_q=fq,
        follow_k=fk,
        follow_distance=fd,
        follow_kept_annulus=(float(edges[bins[a]]), float(edges[bins[b] + 1])),
        follow_kept_area_fraction=area_kept,
        follow_kept_fraction=area_kept / piece_area if piece_area > 0 else 0.0,
        follow_joint_motion_deg=float(np.degrees(np.sum(joint_motion(fq[a : b + 1])))),
        inner_follow_k=inner_k,
        inner_kept_annulus=(float(edges[bins[0]]), float(edges[bins[inner_end] + 1])),
        inner_kept_area_fraction=inner_area,
        inner_kept_fraction=inner_area / piece_area if piece_area > 0 else 0.0,
    )


# ------------------------------------------------------- pieces, measured
class PieceMeasure(NamedTuple):
    """Each annulus of W sampled inside its bins: which have positive area, and how much."""

    area_fractions: np.ndarray  # (P,) sampled area over the reach disk's
    positive: np.ndarray  # (P,) bool: some sample reaches the threshold
    samples: int  # per bin


def measure_pieces(curve, regions: FTRegions, *, samples: int = SAMPLES_PER_BIN) -> PieceMeasure:
    """Which annuli of W have positive area: M_k at ``samples`` distances inside each of their bins.

    A bin belongs to W when the maximum of M_k over it reaches the
    threshold, so an isolated maximum that just touches tau (the design
    point of several designs) makes a piece one or two bins wide.  Here
    M_k is solved at the distances (j + 1/2) / samples across each bin
    (:func:`ftws.max_k_at`); each sample that reaches tau (1 - rtol) stands
    for its 1/samples of the bin.  A piece none of whose samples reaches
    tau has zero area at this resolution (reach / (bins samples)).
    """
    samples = positive_int("samples", samples)
    bins = np.nonzero(regions.in_region)[0]
    if bins.size == 0:
        return PieceMeasure(np.zeros(0), np.zeros(0, bool), samples)
    width = curve.bin_edges[bins + 1] - curve.bin_edges[bins]
    offsets = (np.arange(samples) + 0.5) / samples
    d = (curve.bin_edges[bins][:, None] + width[:, None] * offsets[None]).ravel()
    k, _ = max_k_at(curve, d)
    reached = (k >= regions.threshold * (1 - regions.rtol)).reshape(bins.size, samples)
    half = (width / (2 * samples))[:, None]
    d = d.reshape(bins.size, samples)
    ring = ((d + half) ** 2 - (d - half) ** 2) / regions.reach**2
    per_bin = np.sum(np.where(reached, ring, 0.0), axis=1)
    piece_of = np.searchsorted(regions.annuli[:, 1], curve.bin_edges[bins] + 0.5 * width)
    area = np.bincount(piece_of, per_bin, minlength=regions.pieces)
    hit = np.bincount(piece_of, reached.any(axis=1), minlength=regions.pieces) > 0
    return PieceMeasure(area, hit, samples)


# ------------------------------------------------ minimum joint motion
def wrapped_l1(a, b) -> np.ndarray:
    """sum_j |wrap(a_j - b_j)| for every pair of rows: a (A, n), b (B, n) -> (A, B), radians."""
    return np.sum(np.abs(wrap_angle(a[:, None, :] - b[None, :, :])), axis=-1)


def shortest_layered_path(layers) -> tuple[np.ndarray, float]:
    """The sequence of one row per layer that minimizes the summed wrapped L1 steps between consecutive rows.

    ``layers``: a list of (m_i, n) arrays of joint angles (radians), each
    m_i >= 1.  Dynamic programming over the layers (each step's cost matrix
    :func:`wrapped_l1`), O(sum m_i m_{i+1} n).  Returns the chosen row
    index in each layer (L,) and the total cost (radians).
    """
    if not layers or any(np.asarray(layer).shape[0] == 0 for layer in layers):
        raise ValueError("every layer needs at least one configuration")
    cost = np.zeros(np.asarray(layers[0]).shape[0])
    back = []
    for before, after in zip(layers[:-1], layers[1:]):
        total = cost[:, None] + wrapped_l1(np.asarray(before), np.asarray(after))
        back.append(np.argmin(total, axis=0))
        cost = total[back[-1], np.arange(total.shape[1])]
    pick = [int(np.argmin(cost))]
    for pointers in reversed(back):
        pick.append(int(pointers[pick[-1]]))
    return np.asarray(pick[::-1]), float(cost.min())


def _grid_points(n: int, resolution: int, chunk: int):
    """theta_2..theta_n on the symmetric grid -pi + 2 pi i / R (closed under q -> -q), theta_1 = 0, in chunks."""
    axis = -np.pi + 2 * np.pi * np.arange(resolution) / resolution
    total = resolution ** (n - 1)
    for start in range(0, total, chunk):
        index = np.arange(start, min(start + chunk, total))
        digits = np.stack(np.unravel_index(index, (resolution,) * (n - 1)), axis=-1)
        yield np.concatenate([np.zeros((index.size, 1)), axis[digits]], axis=1)


def near_maximizers(
    curve, bins, *, resolution: int, tolerance: float, seeds: int = MOTION_SEEDS, seed_tolerance: float = SEED_TOLERANCE
):
    """Per bin of ``bins``, configurations at max K to ``tolerance`` (relative): grid points polished by SQP.

    The grid runs over theta_2..theta_n (R points per joint, symmetric
    about 0 so that every configuration's mirror image is on it too).  Of
    the points whose |p| falls in a bin and whose K >= max_k (1 -
    ``seed_tolerance``), up to ``seeds`` per bin (a fixed pseudo-random
    choice, so that they spread over the whole near-maximizing set) start
    a local maximization of K within the bin; those that reach max_k (1 -
    ``tolerance``) are kept.  On a plateau they land at different members
    of the maximizing family; elsewhere on the few maximizers of the bin.
    Returns a list of (m_i, n) configurations on the ray (radians) and a
    list of their K (m_i,).
    """
    robot, failures = curve.robot, curve.failures
    edges = curve.bin_edges
    want = np.zeros(curve.bins, bool)
    want[bins] = True
    best = np.where(np.isfinite(curve.max_k), curve.max_k, np.inf)
    found_q, found_b = [], []
    for q in _grid_points(robot.n_joints, resolution, 1 << 18):
        k = np.asarray(measures.fault_tolerance(robot, q, failures, dtype=np.float64))
        b = np.clip(np.searchsorted(edges, np.hypot(*_tip(robot, q).T), side="right") - 1, 0, curve.bins - 1)
        keep = want[b] & (k >= best[b] * (1 - seed_tolerance))
        found_q.append(q[keep])
        found_b.append(b[keep])
    q, b = np.concatenate(found_q), np.concatenate(found_b)
    # A fixed shuffle, then the first `seeds` of each bin.
    order = np.random.default_rng(0).permutation(b.size)
    q, b = q[order], b[order]
    order = np.argsort(b, kind="stable")
    q, b = q[order], b[order]
    rank = np.arange(b.size) - np.searchsorted(b, b, side="left")
    q, b = q[rank < seeds], b[rank < seeds]
    if b.size:
        q, k, _ = maximize_k(robot, failures, q, edges[b], edges[b + 1], grid=curve.grid)
        good = k >= best[b] * (1 - tolerance)
        q, k, b = _on_ray(robot, q[good]), k[good], b[good]
    else:
        k = np.zeros(0)
    first, stop = np.searchsorted(b, bins, side="left"), np.searchsorted(b, bins, side="right")
    return [q[i:j] for i, j in zip(first, stop)], [k[i:j] for i, j in zip(first, stop)]


def minimum_joint_motion(
    curve,
    regions: FTRegions | None = None,
    *,
    piece=None,
    radial: RadialPath | None = None,
    resolution=None,
    rtol: float = MOTION_TOLERANCE,
    jump_angle: float = MOTION_JUMP_ANGLE,
    seeds: int = MOTION_SEEDS,
) -> MinimumMotion:
    """The least joint motion that crosses a piece of W staying at max K: a shortest path over the maximizing set.

    At each bin of the piece (``piece``, default the largest; ``regions``
    default W(K_opt)) the candidates are the configurations of a dense grid
    (``resolution`` points per joint over theta_2..theta_n, default 512 for
    3R and 96 for 4R arms) whose K is within ``rtol`` (relative, default
    0.02) of the bin's max K, their mirror images (on the grid by symmetry),
    and, when ``radial`` (a :func:`radial_path` of the same piece) is given,
    its exact max-K configurations and their mirrors; all are turned onto
    the ray.  Dynamic programming over the bins (:func:`shortest_layered_path`)
    picks one per bin minimizing the sum of wrapped |d theta| over all
    joints, joint 1 included.  Jumps are allowed, and counted where a step
    moves a joint by more than ``jump_angle`` radians (default 0.5).  On a
    plateau of max K (a whole family of maximizers) this is the motion that
    the crossing needs at least, whichever maximizer an optimizer picks;
    the grid makes it exact to about n grid steps.
    """
    regions, _ = _resolve_regions(curve, regions, None, None, None, None)
    piece = _check_piece(regions, piece)
    if piece is None:
        raise ValueError("W is empty: there is no piece to cross")
    n = curve.robot.n_joints
    if resolution is None:
        resolution = MOTION_RESOLUTION.get(n, 64)
    resolution = integer_at_least("resolution", resolution, 2)
    tolerance = finite_number("rtol", rtol, at_least=0, below=1)
    jump_angle = finite_number("jump_angle", jump_angle, above=0)
    seeds = positive_int("seeds", seeds)
    bins = _piece_bins(curve, regions, piece)
    layers, ks = near_maximizers(curve, bins, resolution=resolution, tolerance=tolerance, seeds=seeds)
    if radial is not None:
        if radial.piece != piece or not np.array_equal(radial.bins, bins):
            raise ValueError(f"radial crosses piece {radial.piece}, not piece {piece}")
        exact = np.concatenate([radial.q, _on_ray(curve.robot, -radial.q)], axis=1).reshape(bins.size, 2, n)
        layers = [np.concatenate([layer, extra]) for layer, extra in zip(layers, exact)]
        ks = [np.concatenate([k, np.repeat(m, 2)]) for k, m in zip(ks, radial.max_k)]
    empty = [int(b) for b, layer in zip(bins, layers) if layer.shape[0] == 0]
    if empty:
        raise ValueError(
            f"no grid configuration within rtol {tolerance:g} of max K in bins {empty}: "
            "raise resolution or rtol, or pass radial="
        )
    pick, _ = shortest_layered_path(layers)
    q = np.stack([layer[i] for layer, i in zip(layers, pick)])
    k = np.array([kk[i] for kk, i in zip(ks, pick)])
    steps = joint_steps(q)
    jumps = np.nonzero(np.max(steps, axis=1) > jump_angle)[0] + 1 if steps.size else np.zeros(0, int)
    return MinimumMotion(
        piece=piece,
        annulus=(float(regions.annuli[piece][0]), float(regions.annuli[piece][1])),
        threshold=regions.threshold,
        tolerance=tolerance,
        resolution=resolution,
        jump_angle=jump_angle,
        bins=bins,
        distance=np.hypot(*_tip(curve.robot, q).T),
        q=q,
        k=k,
        joint_motion_deg=float(np.degrees(steps.sum())),
        joint_motion_per_joint_deg=np.degrees(steps.sum(axis=0)),
        jumps=jumps,
        jump_distances=_shared_edges(curve, bins, jumps),
        nodes=np.array([layer.shape[0] for layer in layers]),
    )
