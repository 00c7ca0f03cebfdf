"""The locked-joint FTWS of a planar arm with joint limits: the reduced arms' reach from grids of their free joints.

With joint limits the reduced arms no longer reach whole annuli, so the closed form of
:mod:`ftws.maps.locked` does not apply.  Joint 1 must still turn fully (checked by the caller): the
FTWS is then still a set of distances, since a free joint 1 sweeps every circle and a locked one may
lock at any angle.

* A failure set that leaves joint 1 free reaches, at a lock, every distance between the smallest
  and largest |p| over its other free joints within their ranges (a connected set of joint values
  has a connected image): the margin is min(d_max - r, r - d_min), from a grid of those joints.
* A failure set that locks joint 1 needs the whole circle |p| = r inside the set S its other free
  joints reach (joint 1 held at 0; at other lock angles S turns with it): S is marked on square
  cells from a grid of its free joints, dilated by a cell, and tested at points along each circle.

Every locked joint locks on a grid of its own range (the endpoints included) or of a full turn.
"""

from __future__ import annotations

import math

import numpy as np

from ftws.kernel import measures
from ftws.kinematics.robots import Planar

# Points of the free-joint grids of a failure set over all its locks, and per block computed at once.
_FREE_POINTS = 1 << 24
_LIMITED_BLOCK = 1 << 21


def lock_ranges(robot: Planar) -> list:
    """Per joint (lo, hi) when its limits leave it less than a full turn, else None."""
    limits = robot.limits or (None,) * robot.n_joints
    return [None if rng is None or rng[1] - rng[0] >= 2 * math.pi else (float(rng[0]), float(rng[1])) for rng in limits]


def _axis_values(rng, count: int) -> np.ndarray:
    """``count`` values of a joint: a full turn [-pi, pi) without its end, or the closed range."""
    if rng is None:
        return -math.pi + 2 * math.pi * np.arange(count) / count
    return np.linspace(rng[0], rng[1], count)


def _mesh(axes) -> list[np.ndarray]:
    """Flattened meshgrid (one (P,) array per axis); one point when there is no axis."""
    if not axes:
        return []
    return [m.ravel() for m in np.meshgrid(*axes, indexing="ij")]


def default_free_resolution(free: int, locks: int) -> int:
    """Grid points per free joint of the limited path: about ``_FREE_POINTS`` over all ``locks`` in all."""
    return int(min(4096, max(8, round((_FREE_POINTS / locks) ** (1 / max(free, 1))))))


def _tips(lengths, lock_factors, free_factors):
    """Tip positions (complex) of a planar arm, the sum of a_j exp(i phi_j) over its links.

    phi_j, the cumulative angle of link j, is a sum of lock angles and free angles, so exp(i phi_j)
    is a product of one factor per joint up to j: ``lock_factors[j]`` exp(i lambda_j) as an (L, 1)
    array and ``free_factors[j]`` exp(i q_j) broadcastable to the free grid (1 for the other kind).
    The work on the whole grid is then products and sums, with no trigonometry.
    """
    lock_phase, free_phase, tip = 1.0, 1.0, 0.0
    for a, lam, q in zip(lengths, lock_factors, free_factors):
        lock_phase, free_phase = lock_phase * lam, free_phase * q
        tip = tip + (a * lock_phase) * free_phase
    return tip


def _signed_distance(inside: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Per sampled radius (uniform), a signed distance to the edge of ``inside`` (R,): >= 0 inside.

    The edge is taken halfway between a radius inside and its neighbour outside.
    """
    half = 0.5 * (radii[1] - radii[0])
    out = np.empty(radii.shape)
    for flag, sign in ((True, 1.0), (False, -1.0)):
        mine, other = radii[inside == flag], radii[inside != flag]
        if other.size == 0:
            out[inside == flag] = sign * (radii[-1] + half)
            continue
        pos = np.searchsorted(other, mine)
        left = np.abs(mine - other[np.clip(pos - 1, 0, other.size - 1)])
        right = np.abs(other[np.clip(pos, 0, other.size - 1)] - mine)
        out[inside == flag] = sign * (np.minimum(left, right) - half)
    return out


def _limited_set(lengths, failed, ranges, lock_resolution, radii, resolution):
    """Margin (R,), binding locks (R, k) and the free joints' grid of one failure set of a limited arm.

    See the block comment above.  A set that locks joint 1 has NaN binding
    locks where the margin is >= 0, and always for joint 1 (any of its lock
    angles).  The grid is (points per free joint, occupancy cells per side or 0).
    """
    n, k = lengths.size, len(failed)
    based = 0 in failed
    # Joint 1's lock angle only turns S about the base, so a set that locks it grids the others' locks only.
    locked = [j for j in failed if j != 0]
    locks = _mesh([_axis_values(ranges[j], lock_resolution) for j in locked])
    n_locks = locks[0].size if locks else 1
    lock_table = np.full((n_locks, k), np.nan)
    for i, j in enumerate(locked):
        lock_table[:, failed.index(j)] = locks[i]
    free = [j for j in range(n) if j not in failed and j != 0]
    res = resolution or default_free_resolution(len(free), n_locks)
    axes = [_axis_values(ranges[j], res) for j in free]
    n_points = res ** len(free)
    reach = lengths.sum()
    # A block: some locks by some values of the first free joint by all values of the others.
    inner = res ** max(len(free) - 1, 0)
    first_rows = res if free else 1
    rows = max(1, min(n_locks, _LIMITED_BLOCK // n_points))
    cols = max(1, min(first_rows, _LIMITED_BLOCK // (rows * inner)))

    def tips(lock_block, point_block):
        """Tips (count, points) of the locks in ``lock_block`` and the block of the first free joint's values."""
        count = np.arange(n_locks)[lock_block].size
        values = [axes[0][point_block]] + axes[1:] if free else []
        trailing = (1,) * len(free)
        lock_factors, free_factors = [np.ones((1,) + trailing)] * n, [np.ones((1,) + trailing)] * n
        for i, j in enumerate(locked):
            lock_factors[j] = np.exp(1j * locks[i][lock_block]).reshape((count,) + trailing)
        for i, j in enumerate(free):
            shape = [1] * (1 + len(free))
            shape[1 + i] = values[i].size
            free_factors[j] = np.exp(1j * values[i]).reshape(shape)
        tip = _tips(lengths, lock_factors, free_factors)
        return np.broadcast_to(tip, (count,) + tuple(v.size for v in values)).reshape(count, -1)

    def blocks(count, size):
        return [slice(start, start + size) for start in range(0, count, size)]

    if not based:
        d_min, d_max = np.full(n_locks, np.inf), np.full(n_locks, -np.inf)
        for lock_block in blocks(n_locks, rows):
            for point_block in blocks(first_rows, cols):
                d = np.abs(tips(lock_block, point_block))
                d_min[lock_block] = np.minimum(d_min[lock_block], d.min(axis=1))
                d_max[lock_block] = np.maximum(d_max[lock_block], d.max(axis=1))
        per_lock = np.minimum(d_max[:, None] - radii[None, :], radii[None, :] - d_min[:, None])  # (L, R)
        worst = np.argmin(per_lock, axis=0)
        return per_lock[worst, np.arange(radii.size)], lock_table[worst], (res, 0)
    # Joint 1 locked: is the circle r inside S?  Square cells on [-reach, reach]^2, about as wide as
    # neighbouring grid points lie apart at most (a step times the reach).
    cells = int(min(1024, max(16, 2 * res / max(_width(ranges[j]) for j in free)) if free else 16))
    size = 2 * reach / cells
    circle = np.exp(2j * np.pi * np.arange(4 * cells) / (4 * cells))

    def cell_of(z):
        return (
            np.clip(((z.real + reach) / size).astype(np.int64), 0, cells - 1),
            np.clip(((z.imag + reach) / size).astype(np.int64), 0, cells - 1),
        )

    ring = cell_of(radii[:, None] * circle[None, :])  # (R, M) each
    inside = np.ones(radii.size, bool)
    binding = np.full((radii.size, k), np.nan)
    rows = max(1, min(rows, (1 << 26) // (cells * cells)))
    cols = max(1, min(first_rows, _LIMITED_BLOCK // (rows * inner)))
    for lock_block in blocks(n_locks, rows):
        count = np.arange(n_locks)[lock_block].size
        occupied = np.zeros((count, cells, cells), bool)
        for point_block in blocks(first_rows, cols):
            ix, iy = cell_of(tips(lock_block, point_block))
            occupied[np.arange(count)[:, None], ix, iy] = True
        grown = occupied.copy()  # dilation by one cell: neighbouring grid points are up to a cell apart
        grown[:, 1:, :] |= occupied[:, :-1, :]
        grown[:, :-1, :] |= occupied[:, 1:, :]
        grown[:, :, 1:] |= grown[:, :, :-1].copy()
        grown[:, :, :-1] |= grown[:, :, 1:].copy()
        reached = grown[:, ring[0], ring[1]].all(axis=2)  # (count, R)
        lost = inside & ~reached.all(axis=0)
        if lost.any():
            binding[lost] = lock_table[lock_block][np.argmin(reached[:, lost], axis=0)]
        inside &= reached.all(axis=0)
    return _signed_distance(inside, radii), binding, (res, cells)


def _width(rng) -> float:
    return 2 * math.pi if rng is None else rng[1] - rng[0]


def limited_margins(lengths, k: int, ranges, lock_resolution: int, radii, resolution):
    """Per failure set of ``k`` joints, the margins (C, R) at ``radii``, the binding locks (C, R, k) and the
    free joints' grid of each set (points per free joint, occupancy cells per side or 0), as a list."""
    sets = measures.failure_sets(lengths.size, k)
    margin = np.empty((len(sets), radii.size))
    binding = np.empty((len(sets), radii.size, k))
    grids = []
    for c, failed in enumerate(sets):
        margin[c], binding[c], grid = _limited_set(lengths, failed, ranges, lock_resolution, radii, resolution)
        grids.append(list(grid))
    return margin, binding, grids
