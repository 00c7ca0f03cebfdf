"""The locked-joint fault-tolerant workspace (FTWS) of a planar arm (Paredis & Khosla, IJRR 1996).

A failed joint locks at an unknown angle.  A point is in the k-fault-tolerant
workspace when every arm left after any k joints lock, at every combination
of lock angles, still reaches it.

With the joints of a failure set F locked at angles lambda, the links between
two consecutive free joints move as one rigid segment, of length
L_s = |sum_i a_i exp(i psi_i)| (psi the cumulative locked angles inside the
segment).  If joint 1 is free the reduced arm reaches the annulus
rho_min <= |p| <= rho_max with rho_max = sum L_s and
rho_min = max(0, 2 max L_s - rho_max).  If joint 1 is locked too, the
segment L_0 before the first free joint is fixed to the base: the rest of the
arm reaches an annulus around a point at distance L_0 from the base, and,
since joint 1's own lock angle is any angle, a point at distance r is reached
for every lock iff the whole range [|r - L_0|, r + L_0] of its distances from
that centre lies in [rho_min, rho_max].  Both cases are one signed margin,
m(r) = min(rho_max - L_0 - r, |r - L_0| - rho_min) (L_0 = 0 when joint 1 is
free): r is reachable for every turn of the base iff m(r) >= 0.  m is
1-Lipschitz in r, so the minimum over failure sets and a lock-angle grid,
sampled at radii, locates the FTWS boundaries by linear interpolation.

The FTWS is a union of annuli.  Its boundary radii are extremes, over the
lock angles, of sums of segment lengths.  A segment's length is extremal
with its links on one line (lock angles 0 or pi, on every even grid), so
for k = 1 every boundary is a critical value |a_1 +- ... +- a_n| of the
intact arm (Burdick; Paredis & Khosla).  For k >= 2 a run of three or more
links between locked joints can also *close* (length 0, the links forming a
polygon, which needs max a_i <= the sum of the others): then a boundary is a
signed sum of the other links only, a *closure value*, generally not a
critical value of the intact arm (e.g. links (0.292, 0.783, 0.942, 0.974,
0.212, 0.891), k = 2, outer radius 0.292 + 0.212 + 0.891 = 1.395).  The
radii sampled include both kinds of value, and each boundary found on the
grid is snapped to the nearest one within the grid's error, and its kind
reported (a boundary with no such value nearby is left as the grid gave it).

All of this assumes every joint turns fully.  With joint limits a reduced
arm reaches no whole annulus, and its reach is found from a grid of its free
joints within their ranges instead (:mod:`ftws.maps.locked_limits`); joint 1
must still turn fully, which keeps the FTWS a set of distances.
"""

from __future__ import annotations

import functools
import itertools
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from ftws.io.provenance import provenance
from ftws.kernel import engine, fusion, measures
from ftws.kernel.grid import JointGrid
from ftws.kinematics.robots import Planar
from ftws.maps.critical import critical_radii, signed_sums
from ftws.maps.locked_limits import limited_margins, lock_ranges
from ftws.maps.options import check_options, locked_bytes
from ftws.maps.request import InvalidValue, finite_number, integer_at_least, map_request
from ftws.results.kinds import obtained
from ftws.results.locked import LockedJointFTWS
from ftws.validation import as_count, check_result_size

# Segment lengths (chunk x failure sets x segments) of a default chunk.
_BLOCK = 1 << 18


# ------------------------------------------------------------ structure
@functools.cache
def segment_structure(n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Failed joints (C, k) and segment membership (C, n + 1, n) per failure set.

    Row 0 of a membership matrix is the segment fixed to the base (the links
    before the first free joint; empty when joint 1 is free), row 1 + j the
    links moved by free joint j up to the next free joint (empty when j is
    locked).  Empty rows are zero-length segments, which change neither
    sum L_s nor max L_s, so all failure sets share one shape.
    """
    sets = measures.failure_sets(n, k)
    failed = np.asarray(sets, dtype=np.int32).reshape(len(sets), k)
    member = np.zeros((len(sets), n + 1, n))
    for c, fs in enumerate(sets):
        row = 0
        for link in range(n):
            if link not in fs:
                row = 1 + link
            member[c, row, link] = 1.0
    return failed, member


def _segments(lengths, locks, failed, member) -> list[list]:
    """Per failure set, its n + 1 segment lengths (scalars, zero for an empty segment) at ``locks`` (k,).

    ``failed`` and ``member`` are the static structure (numpy) of :func:`segment_structure`.  Failure
    sets list their joints in increasing order, so link l's cumulative locked angle is the sum of
    the first m locks, m the number of failed joints up to l: every link points along one of k + 1
    directions, and a lock costs k sines and cosines whatever the number of sets.  The segments are
    sums over their links written out from the structure, and kept as scalars: XLA's CPU gathers,
    dots and reductions over tiny axes are slow, where sums of products fuse into one loop.
    """
    failed, member = np.asarray(failed), np.asarray(member)
    n = member.shape[2]
    angles = jnp.cumsum(locks)
    cos = [jnp.ones((), locks.dtype)] + [jnp.cos(angles[i]) for i in range(failed.shape[1])]
    sin = [jnp.zeros((), locks.dtype)] + [jnp.sin(angles[i]) for i in range(failed.shape[1])]
    out = []
    for fs, rows in zip(failed, member):
        before = np.sum(fs[None, :] <= np.arange(n)[:, None], axis=1)  # (n,): the locks turning link l
        row = []
        for links in (np.flatnonzero(r) for r in rows):
            if links.size <= 1:
                # A one-link segment is the link: its length needs no sine, cosine or square root.
                row.append(lengths[links[0]] if links.size else jnp.zeros((), locks.dtype))
                continue
            x = sum((lengths[i] * cos[before[i]] for i in links), jnp.zeros((), locks.dtype))
            y = sum((lengths[i] * sin[before[i]] for i in links), jnp.zeros((), locks.dtype))
            row.append(jnp.sqrt(x * x + y * y))
        out.append(row)
    return out


def segment_lengths_single(lengths, locks, failed, member):
    """Segment lengths (C, n + 1) of every failure set with its joints locked at ``locks`` (k,).

    ``failed`` (C, k) and ``member`` (C, n + 1, n): the structure of :func:`segment_structure`.
    """
    return jnp.stack([jnp.stack(row) for row in _segments(lengths, locks, failed, member)])


def _reach(row):
    """(L_0, rho_max, rho_min) of one failure set from its segment lengths (module doc)."""
    base, moving = row[0], row[1:]
    rho_max = sum(moving[1:], moving[0])
    longest = functools.reduce(jnp.maximum, moving[1:], moving[0])
    return base, rho_max, jnp.maximum(0.0, 2 * longest - rho_max)


def reach_terms_single(lengths, locks, radii, failed, member, based):
    """What bounds the reduced arms' reach at one lock, with no radius factor (module doc).

    (rho_max - L_0 (C,), rho_min (C,), and for the C1 failure sets ``based``
    that lock joint 1: the bucket b (C1,), the number of ``radii`` (sorted)
    below L_0, and L_0 + rho_min, L_0 - rho_min (C1,)).  For the other sets
    L_0 = 0 and the reachable set is the annulus [rho_min, rho_max].  A based
    set's term |r - L_0| - rho_min is r - (L_0 + rho_min) at the radii r >= L_0
    (indices >= b) and (L_0 - rho_min) - r below: so its minimum over locks at
    radius j is a maximum of L_0 + rho_min over buckets <= j and a minimum of
    L_0 - rho_min over buckets > j (:func:`hole_from_state`), and a lock costs
    a search among the radii, not one term per radius.
    """
    terms = [_reach(row) for row in _segments(lengths, locks, failed, member)]
    outer = jnp.stack([rho_max - base for base, rho_max, _ in terms])
    inner = jnp.stack([rho_min for _, _, rho_min in terms])
    l0 = jnp.stack([terms[c][0] for c in based])
    hole_min = jnp.stack([terms[c][2] for c in based])
    bucket = jnp.searchsorted(radii, l0, side="left", method="scan_unrolled").astype(jnp.int32)
    return outer, inner, bucket, l0 + hole_min, l0 - hole_min


def based_sets(n: int, k: int) -> np.ndarray:
    """Indices into ``failure_sets(n, k)`` of the sets that lock joint 1."""
    return np.asarray([c for c, fs in enumerate(measures.failure_sets(n, k)) if 0 in fs], dtype=np.int32)


def _lock_kernel(replicated, chunk):
    """The reach terms of every failure set at every lock of a chunk (a kernel of :func:`ftws.kernel.engine.scan`).

    Every lock reaches every failure set's outer and inner bin, and one
    bucket (among the radii) of each set that locks joint 1: the carry keeps,
    per bin, the extreme term and the lock attaining it.
    """
    lengths, radii = replicated
    n, k = lengths.shape[0], len(chunk.grid.joints)
    failed, member = segment_structure(n, k)
    based = based_sets(n, k)
    locks = chunk.points(radii.dtype)  # (chunk, k)

    def terms(locks):
        out = jax.vmap(lambda lam: reach_terms_single(lengths, lam, radii, failed, member, based))(locks)
        # A term of one-link segments only is the same at every lock; inside shard_map it must
        # still vary over the devices' chunks as the locks do, for the loop of computed_once.
        zero = 0 * locks[:, :1]
        return tuple(x + zero.astype(x.dtype) for x in out)

    # Computed once and kept: the engine folds outer and inner by reductions fused with the kernel,
    # and XLA then ran the whole kernel (sines, square roots) again inside each reduction's loop,
    # one lock at a time.
    outer, inner, bucket, near, far = fusion.computed_once(terms, locks)
    assert bucket.shape == chunk.shape + (based.size,), bucket.shape
    bins = bucket + (radii.shape[0] + 1) * jnp.arange(based.size, dtype=jnp.int32)  # flat (set, bucket)
    at = lambda point: chunk.points_at(point, radii.dtype)
    return {
        "outer": engine.Contribution(outer, payload=at),
        # The annulus' inner radius is the largest rho_min: a minimum of -rho_min.
        "inner": engine.Contribution(-inner, payload=at),
        "near": engine.Contribution(near, bins=bins, payload=at),
        "far": engine.Contribution(far, bins=bins, payload=at),
    }


def scan_locks(lengths, radii, grid: JointGrid, chunk_size: int, dtype, progress: bool) -> dict:
    """Stream the lock grid: per failure set the extreme reach terms and their locks.

    ``radii`` sorted.  The carry is per set the smallest rho_max - L_0 and
    -rho_min, and per set that locks joint 1 and bucket the largest
    L_0 + rho_min and smallest L_0 - rho_min (:func:`reach_terms_single`),
    each with its lock: the state :func:`margins_from_state` reads.
    """
    n, k = lengths.size, len(grid.joints)
    n_sets, n_based = math.comb(n, k), math.comb(n - 1, k - 1)
    dtype = np.dtype(dtype)
    buckets = (n_based, radii.size + 1)
    folds = {
        "outer": engine.Min((n_sets,), dtype, payload=(k,)),
        "inner": engine.Min((n_sets,), dtype, payload=(k,)),
        "near": engine.Max(buckets, dtype, payload=(k,)),
        "far": engine.Min(buckets, dtype, payload=(k,)),
    }
    out = engine.scan(
        _lock_kernel,
        folds,
        grid,
        chunk_size,
        (np.asarray(lengths, dtype), np.asarray(radii, dtype)),
        cost=2 * n_sets + 2 * n_based,
        progress=progress,
        desc=f"FTWS k={k}",
        name="lock_step",
    )
    state = {}
    for key, best in out.items():
        state[key], state[key + "_locks"] = best.value, best.payload
    return state


def _running(values, locks, better, initial):
    """Running extremes of ``values`` (C, B) along the buckets and the locks (C, B, k) attaining them.

    ``better`` is np.maximum or np.minimum; a later bucket wins only when strictly better, so ties keep
    the earlier lock.
    """
    best = better.accumulate(values, axis=1)
    before = np.concatenate([np.full(values[:, :1].shape, initial), best[:, :-1]], axis=1)
    improved = (values > before) if better is np.maximum else (values < before)
    where = np.maximum.accumulate(np.where(improved, np.arange(values.shape[1]), 0), axis=1)
    return best, np.take_along_axis(locks, where[..., None], axis=1)


def hole_from_state(state, radii):
    """min over locks of |r - L_0| - rho_min (C1, R) at ``radii`` (R,), sorted, and the locks (C1, R, k) attaining it.

    At radius j the locks with L_0 <= r_j are those of buckets <= j and give r_j - (L_0 + rho_min), the
    others r_j's distance below L_0 minus rho_min: a running maximum from the first bucket and a running
    minimum from the last (:func:`reach_terms_single`).
    """
    near = np.asarray(state["near"], dtype=np.float64)
    far = np.asarray(state["far"], dtype=np.float64)
    near_best, near_locks = _running(near, state["near_locks"], np.maximum, -np.inf)
    far_best, far_locks = _running(far[:, ::-1], state["far_locks"][:, ::-1], np.minimum, np.inf)
    far_best, far_locks = far_best[:, ::-1], far_locks[:, ::-1]  # over buckets >= j
    r = np.asarray(radii, dtype=np.float64)[None, :]
    below = r - near_best[:, :-1]  # locks with L_0 <= r_j: buckets 0 .. j
    above = far_best[:, 1:] - r  # L_0 > r_j: buckets j + 1 .. R
    use_below = below <= above
    hole = np.where(use_below, below, above)
    locks = np.where(use_below[..., None], near_locks[:, :-1], far_locks[:, 1:])
    return hole, locks


def margins_from_state(state, radii, n, k):
    """The signed margin (C, R) of each failure set at each radius, and the locks (C, R, k) attaining it."""
    hole, hole_locks = hole_from_state(state, radii)
    state = {key: np.asarray(value, dtype=np.float64) for key, value in state.items()}
    n_sets, based = math.comb(n, k), based_sets(n, k)
    r = radii[None, :]
    outer = state["outer"][:, None] - r
    inner = r + state["inner"][:, None]  # r - max rho_min
    inner_locks = np.broadcast_to(state["inner_locks"][:, None, :], (n_sets, radii.size, k)).copy()
    inner[based] = hole
    inner_locks[based] = hole_locks
    use_outer = outer <= inner
    margin = np.where(use_outer, outer, inner)
    locks = np.where(use_outer[..., None], state["outer_locks"][:, None, :], inner_locks)
    return margin, locks


def set_segment_lengths_single(lengths, locks, failed, member):
    """The segment lengths (n + 1,) of one failure set (failed (k,), member (n + 1, n), traced) at ``locks`` (k,).

    The same lengths as :func:`segment_lengths_single`, from a structure that may be traced (the
    refinement maps over the failure sets): the lock angles scattered onto the joints and summed.
    """
    n = member.shape[1]
    psi = jnp.cumsum(jnp.zeros((n,), locks.dtype).at[failed].set(locks))
    links = lengths[:, None] * jnp.stack([jnp.cos(psi), jnp.sin(psi)], axis=-1)  # (n, 2)
    return jnp.linalg.norm(jnp.asarray(member, locks.dtype) @ links, axis=-1)


def set_margin_single(lengths, locks, r, failed, member):
    """The signed margin of one radius for one failure set (failed (k,), member (n + 1, n)) at one lock.

    min(rho_max - L_0 - r, |r - L_0| - rho_min), with L_0 = 0 when joint 1 is free (module doc).
    """
    seg = set_segment_lengths_single(lengths, locks, failed, member)
    base, moving = seg[0], seg[1:]
    rho_max = jnp.sum(moving)
    rho_min = jnp.maximum(0.0, 2 * jnp.max(moving) - rho_max)
    return jnp.minimum(rho_max - base - r, jnp.abs(r - base) - rho_min)


@functools.partial(jax.jit, static_argnames=("k", "rounds"))
def _refine_margins(lengths, radius, centres, spacing, *, k, rounds):
    """Lower each failure set's margin at ``radius`` (B,) by a local search from ``centres`` (B, C, k).

    Pattern search: 5^k locks within +-s of the best so far, s halving each
    round.  The grid alone misses a closing run's exact angles by up to half
    a step, and its length is a cone there (error linear in the miss); this
    takes the miss down by 2^rounds.  Returns (B, C).
    """
    measures.traced("lock_refine")
    failed, member = segment_structure(lengths.shape[0], k)
    offsets = jnp.asarray(np.array(list(itertools.product(np.linspace(-1.0, 1.0, 5), repeat=k))), lengths.dtype)

    def one(r, centre, failed_c, member_c):
        margin = functools.partial(set_margin_single, lengths, r=r, failed=failed_c, member=member_c)

        def step(_, carry):
            centre, s, best = carry
            locks = centre[None, :] + s * offsets
            values = jax.vmap(margin)(locks)
            j = jnp.argmin(values)
            # The centre is among the locks (offset 0), so the margin never goes up.
            return locks[j], s / 2, values[j]

        _, _, best = jax.lax.fori_loop(0, rounds, step, (centre, spacing, margin(centre)))
        return best

    per_set = jax.vmap(one, in_axes=(None, 0, 0, 0))
    return jax.vmap(per_set, in_axes=(0, 0, None, None))(radius, centres, jnp.asarray(failed), jnp.asarray(member))


def _lock_grid(k: int, resolution: int) -> JointGrid:
    return JointGrid(
        n_joints=k,
        joints=tuple(range(k)),
        resolution=(resolution,) * k,
        lower=(-math.pi,) * k,
        upper=(math.pi,) * k,
        periodic=(True,) * k,
        fixed=(0.0,) * k,
    )


def default_lock_resolution(k: int) -> int:
    """Per lock angle; multiples of 12, so 0, +-60, +-90, +-120 and 180 degrees are on the grid."""
    return {1: 1440, 2: 240, 3: 48}.get(k, 24)


def closure_values(lengths, failures: int, *, tol: float = 1e-12) -> np.ndarray:
    """Closure values: |sum +- a_i| over the links left when runs of >= 3 links close (module doc).

    A run of links between consecutive free joints (or before the first)
    closes when all its inner joints are locked and max a_i <= the sum of
    the others.  Only values that are not already critical values are
    returned, sorted; empty for k = 1.
    """
    lengths = np.asarray(lengths, dtype=np.float64)
    n = lengths.shape[0]
    _, member = segment_structure(n, as_count("failures", failures, minimum=1))
    found = set()
    for rows in member:
        runs = [np.flatnonzero(row) for row in rows if row.sum() >= 3]
        runs = [r for r in runs if lengths[r].max() <= lengths[r].sum() - lengths[r].max()]
        for size in range(1, len(runs) + 1):
            for closed in itertools.combinations(runs, size):
                left = np.setdiff1d(np.arange(n), np.concatenate(closed))
                if left.size:
                    found.update(np.abs(signed_sums(lengths[left])).tolist())
                else:
                    found.add(0.0)
    critical = critical_radii(Planar(lengths), tol=tol)
    scale = tol * lengths.sum()
    out = np.sort(np.asarray([v for v in found if np.min(np.abs(critical - v)) > scale], dtype=np.float64))
    keep = np.concatenate([[True], np.diff(out) > scale]) if out.size else np.zeros(0, bool)
    return out[keep]


# ------------------------------------------------------------ the pieces
def _pieces(radii, g, eps):
    """From the margin g sampled at sorted radii: raw annuli (P, 2) and the sample
    indices (P, 2) of each piece's first and last radius."""
    inside = g >= -eps
    step = np.diff(inside.astype(np.int8))
    starts = np.flatnonzero(step == 1) + 1
    ends = np.flatnonzero(step == -1)
    if inside[0]:
        starts = np.concatenate([[0], starts])
    if inside[-1]:
        ends = np.concatenate([ends, [radii.size - 1]])
    assert starts.shape == ends.shape, (starts, ends)

    def crossing(i, j):  # the zero of g on [radii[i], radii[j]], g piecewise linear in r
        t = np.clip(g[i] / np.where(g[i] != g[j], g[i] - g[j], 1.0), 0.0, 1.0)
        return radii[i] + t * (radii[j] - radii[i])

    inner = np.where(starts == 0, radii[0], crossing(np.maximum(starts - 1, 0), starts))
    outer = np.where(ends == radii.size - 1, radii[-1], crossing(ends, np.minimum(ends + 1, radii.size - 1)))
    edges = np.stack([starts, ends], axis=-1).reshape(-1, 2)
    return np.stack([inner, outer], axis=-1).reshape(-1, 2), edges


def snap_boundaries(raw, at_centre, candidates, kinds, tolerance, step):
    """Move each boundary onto the nearest candidate value in its window; merge pieces that then touch.

    The grid's FTWS contains the exact one (a minimum over fewer locks is
    larger), so an exact inner boundary lies at or above the raw one and an
    outer at or below it, by at most ``tolerance[kind]``; ``step`` allows
    for the linear interpolation the other way.  Returns (annuli, raw,
    boundary kinds), kinds "critical", "closure", "centre" (a disk's
    r_in = 0) or "grid" (no candidate in the window: left as found).
    """
    tol = np.asarray([tolerance[kind] for kind in kinds])
    annuli = raw.copy()
    kind = np.full(raw.shape, "grid", dtype=object)
    for (i, side), value in np.ndenumerate(raw):
        if side == 0 and at_centre[i]:
            annuli[i, 0], kind[i, 0] = 0.0, "centre"
            continue
        lo, hi = (value - step, value + tol) if side == 0 else (value - tol, value + step)
        inside = (candidates >= lo) & (candidates <= hi)
        if inside.any():
            best = np.flatnonzero(inside)[np.argmin(np.abs(candidates[inside] - value))]
            annuli[i, side], kind[i, side] = candidates[best], kinds[best]
    order = np.argsort(annuli[:, 0], kind="stable")
    annuli, raw, kind = annuli[order], raw[order], kind[order]
    keep = []
    for i in range(annuli.shape[0]):  # a handful of pieces: post-processing, not a hot path
        if keep and annuli[i, 0] <= annuli[keep[-1], 1]:
            last = keep[-1]
            if annuli[i, 1] > annuli[last, 1]:
                annuli[last, 1], kind[last, 1], raw[last, 1] = annuli[i, 1], kind[i, 1], raw[i, 1]
            continue
        keep.append(i)
    return annuli[keep].reshape(-1, 2), raw[keep].reshape(-1, 2), kind[keep].reshape(-1, 2).astype(str)


# ------------------------------------------------------------------ public
def locked_joint_ftws(
    robot,
    failures: int | None = None,
    *,
    lock_resolution: int | None = None,
    radii: int = 1024,
    tol: float | None = None,
    resolution: int | None = None,
    dtype=None,
    chunk_size: int | None = None,
    progress: bool = True,
    name: str | None = None,
    cache=None,
    overwrite: bool = False,
) -> LockedJointFTWS:
    """The locked-joint k-fault-tolerant workspace of a planar arm: the distances |p| that every arm left
    after any k joints lock, at any angles, still reaches (a union of annuli around the base).

    ``robot``: a planar arm, as an :class:`ftws.Planar`, a catalog entry, a
    catalog name, ``"planar:a1,a2,..."`` or a robot file (only positions
    count, whatever its task).  ``failures`` (k, 1 <= k <= n - 2) defaults to
    the entry's design k, else 1; ``name`` to the entry's.

    For each of the C(n, k) failure sets, the k lock angles run over a
    regular grid of ``lock_resolution`` values each on [-pi, pi) (an integer
    >= 2; default :func:`default_lock_resolution`: 1440, 240, 48, 24 for
    k = 1, 2, 3, 4+), streamed in chunks of ``chunk_size`` locks (default: a
    power of two, about 2**18 segment lengths a chunk).  For each lock the
    reduced arm's reachable set, in closed form, gives a signed margin at
    ``radii`` (integer >= 2, default 1024) uniform distances on [0, reach]
    plus every critical value |a_1 +- ... +- a_n| and closure value.  The
    minimum over all locks and failure sets (taken along the lower envelope
    of the locks' terms, so a lock costs no work per radius; the margins
    agree with a brute-force minimum per lock and radius to a few rounding
    errors of the reach) gives the FTWS (a superset of the exact one by
    the grid's error), whose boundaries are snapped to those values
    (``boundary_kind`` says which).  The snap window (in length units) is
    ``tol`` (a number >= 0) or by default the radial step plus the lock
    grid's error: reach * k * h^2 / 8 for critical values (collinear links,
    a smooth extremum), reach * sqrt(k) * h / 2 for closure values (a cone),
    h = 2 pi / lock_resolution.  ``dtype``: float32 (default) or float64.

    Joint limits (``robot.limits``): a joint locks only inside its range
    (``lock_resolution`` values of it, ends included) and the joints left move
    only inside theirs; a range of a full turn or more is no limit.  Joint 1
    must turn fully (else a ValueError says so).  With limits the reduced
    arms reach no whole annuli, so their reach comes from a grid of their
    free joints (``resolution`` points per joint, an integer >= 2; default
    about 2**24 points per failure set in all), the radii are ``radii``
    uniform distances, and boundaries are left as the grids give them
    (module doc of the limited path; ``boundary_kind`` "grid").

    The result holds ``annuli`` (P, 2), (r_in, r_out) per piece, and per
    failure set the margins ``margin`` (C, R) at the sampled ``radii`` (R,).
    ``dtype``, ``chunk_size`` (default None: the map's own blocks),
    ``progress``, ``name``, ``cache``, ``overwrite``: the options every map takes (:mod:`ftws.maps.options`).
    Bad arguments raise a ValueError or TypeError naming the parameter and
    the value.
    """
    request = map_request(
        robot,
        failures,
        dtype=dtype,
        name=name,
        positions=True,
        kind=Planar,
        other="for a DH arm use ftws.spatial_ftws (the (rho, z) cross-section)",
        map_name="locked_joint_ftws",
    )
    robot, failures, dtype, name = request.robot, request.failures, request.dtype, request.name
    if lock_resolution is None:
        lock_resolution = default_lock_resolution(failures)
    lock_resolution = integer_at_least("lock_resolution", lock_resolution, 2)
    radii = integer_at_least("radii", radii, 2)
    check_result_size("radii", radii, locked_bytes(robot.n_joints, failures, radii))
    snap_tol = None if tol is None else finite_number("tol", tol, at_least=0)
    chunk_size = check_options(chunk_size=chunk_size, progress=progress, cache=cache, overwrite=overwrite)
    ranges = lock_ranges(robot)
    limited = any(rng is not None for rng in ranges)
    if limited and ranges[0] is not None:
        raise InvalidValue(
            "robot",
            name or robot,
            f"{{name}} {{value}} has joint 1 limited to [{ranges[0][0]:g}, {ranges[0][1]:g}] rad: its fault-tolerant "
            "workspace is then no union of annuli about the base, which is all locked_joint_ftws maps; give "
            "joint 1 no limit (or a full turn) to map the arm as if its base turned freely",
        )
    if resolution is not None:
        resolution = integer_at_least("resolution", resolution, 2)
    fields = dict(lock_resolution=lock_resolution, radii=radii, snap_tol=snap_tol)
    if limited:
        fields["resolution"] = resolution  # only the limited path grids the free joints
    key = request.key("locked_joint_ftws", **fields)

    def compute():
        if limited:
            return _compute_limited(robot, failures, ranges, lock_resolution, radii, resolution, dtype, name)
        return _compute(robot, failures, lock_resolution, radii, snap_tol, dtype, chunk_size, progress, name)

    return obtained(LockedJointFTWS, key, compute, cache=cache, overwrite=overwrite)


REFINE_ROUNDS = 16


def _refine_pieces(raw, edges, radii, binding, lengths, k, h, dtype):
    """Each boundary from the refined margin at the piece's last radius inside it.

    Near an outer boundary the binding margin falls with slope 1 in r (it is
    rho_max - L_0 - r, or |r - L_0| - rho_min with r < L_0), near an inner one
    it rises with slope 1, so the boundary is r_s + m (outer) or r_s - m
    (inner) for the margin m at the edge sample r_s.  The ends r = 0 and
    r = reach stay.
    """
    movable = np.stack([edges[:, 0] > 0, edges[:, 1] < radii.size - 1], axis=-1)
    if not movable.any():
        return raw
    index = edges[movable]
    with measures.precision(dtype):
        refined = _refine_margins(
            jnp.asarray(lengths, dtype),
            jnp.asarray(radii[index], dtype),
            jnp.asarray(binding[:, index, :].transpose(1, 0, 2), dtype),
            jnp.asarray(h, dtype),
            k=k,
            rounds=REFINE_ROUNDS,
        )
    m = np.asarray(refined, dtype=np.float64).min(axis=1)
    side = np.nonzero(movable)[1]
    out = raw.copy()
    out[movable] = np.where(side == 1, radii[index] + m, radii[index] - m)
    return out


def _compute(robot, k, resolution, n_radii, snap_tol, dtype, chunk_size, progress, name):
    n = robot.n_joints
    lengths = np.asarray(robot.lengths, dtype=np.float64)
    reach = float(lengths.sum())
    critical = critical_radii(robot)
    closure = closure_values(lengths, k)
    # Padded to a fixed length per n so that arms of one n share a compiled shape.
    slots = 2 ** (n - 1) * (1 + (k > 1))
    pad = np.full(max(slots - critical.size - closure.size, 0), reach)
    radii = np.sort(np.concatenate([np.linspace(0.0, reach, n_radii), critical, closure, pad]))
    grid = _lock_grid(k, resolution)
    if chunk_size is None:
        chunk_size = 1 << max(0, (_BLOCK // (math.comb(n, k) * (n + 1))).bit_length() - 1)
    chunk_size = int(min(chunk_size, grid.size))
    start = time.perf_counter()
    with measures.precision(dtype):
        state = scan_locks(lengths, radii, grid, chunk_size, dtype, progress)
        margin, binding = margins_from_state(state, radii, n, k)
    radii, first = np.unique(radii, return_index=True)
    margin, binding = margin[:, first], binding[:, first]
    g = margin.min(axis=0)
    eps = 64 * np.finfo(dtype).eps * reach
    raw, edges = _pieces(radii, g, eps)
    step, h = reach / (n_radii - 1), 2 * math.pi / resolution
    at_centre = edges[:, 0] == 0
    raw = _refine_pieces(raw, edges, radii, binding, lengths, k, h, dtype)
    if snap_tol is None:
        # Critical values come from collinear links, lock angles 0 or pi, which are on the grid:
        # only the radial interpolation errs.  A closing run's length is a cone in its lock angles,
        # off the grid, and the grid overestimates it by up to the links' speed times half a step.
        tolerance = {"critical": step + reach * k * h * h / 8, "closure": step + reach * math.sqrt(k) * h / 2}
    else:
        tolerance = {"critical": float(snap_tol), "closure": float(snap_tol)}
    candidates = np.concatenate([critical, closure])
    kinds = ["critical"] * critical.size + ["closure"] * closure.size
    annuli, raw, boundary_kind = snap_boundaries(raw, at_centre, candidates, kinds, tolerance, step)
    meta = provenance(dtype, time.perf_counter() - start)
    meta.update(chunk_size=chunk_size, lock_grid=grid.describe(), lock_grid_size=grid.size, refine_rounds=REFINE_ROUNDS)
    return LockedJointFTWS(
        robot=robot,
        failures=k,
        annuli=annuli,
        raw_annuli=raw,
        boundary_kind=boundary_kind,
        critical_radii=critical,
        closure_values=closure,
        radii=radii,
        margin=margin,
        binding_locks=binding,
        lock_resolution=resolution,
        snap_tol=tolerance,
        dtype=str(np.dtype(dtype)),
        metadata=meta,
        name=name,
    )


def _compute_limited(robot, k, ranges, lock_resolution, n_radii, resolution, dtype, name):
    start = time.perf_counter()
    lengths = np.asarray(robot.lengths, dtype=np.float64)
    reach = float(lengths.sum())
    radii = np.linspace(0.0, reach, n_radii)
    margin, binding, grids = limited_margins(lengths, k, ranges, lock_resolution, radii, resolution)
    g = margin.min(axis=0)
    raw, edges = _pieces(radii, g, 64 * np.finfo(np.float64).eps * reach)
    annuli = raw.copy()
    kind = np.full(raw.shape, "grid", dtype=object)
    at_centre = edges[:, 0] == 0
    annuli[at_centre, 0], kind[at_centre, 0] = 0.0, "centre"
    meta = provenance(dtype, time.perf_counter() - start)
    meta.update(
        limits=[None if rng is None else list(rng) for rng in ranges],
        lock_grid={"per joint": lock_resolution, "ranges": "each locked joint's own range, or a full turn"},
        free_grids=grids,
    )
    return LockedJointFTWS(
        robot=robot,
        failures=k,
        annuli=annuli,
        raw_annuli=raw,
        boundary_kind=kind.astype(str),
        critical_radii=critical_radii(Planar(lengths)),
        closure_values=closure_values(lengths, k),
        radii=radii,
        margin=margin,
        binding_locks=binding,
        lock_resolution=lock_resolution,
        snap_tol={},
        dtype=str(np.dtype(dtype)),
        metadata=meta,
        name=name,
    )
