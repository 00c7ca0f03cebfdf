"""Along a radial path: staying at max K, its jumps, and the continuous alternative.

The path runs from the bin holding the design point outward to the outer
edge of the fault-tolerant annulus that holds it, the end effector on a
fixed ray from the base (angle 0): joint 1 turns the arm onto the ray.
A planar arm and its mirror image (q -> -q) have the same K and |p|, so
at each bin the maximizing configuration or its mirror, whichever is
closer to the previous one, is taken.

The path follows the local maximum of K continuously from the design
point's maximizing configuration, bin by bin.  An *algorithmic
singularity* (a jump) sits between bins i - 1 and i when that
continuation reaches less than max K at bin i and the maximizing
configuration there is elsewhere (another branch): staying at max K then
needs a reconfiguration, after which the path follows the new branch.
The continuous alternative instead follows the first branch on without
jumps; the region it keeps ends where its K drops below the threshold.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ftws.kernel import measures
from ftws.kernel.grid import wrap_angle
from ftws.kinematics import forward as kinematics
from ftws.kinematics.robots import Planar
from ftws.maps.refine import follow_branch
from ftws.maps.regions import FTRegions, ft_regions
from ftws.maps.request import catalog_design, finite_number

DEFAULT_JUMP_RTOL = 1e-6
DEFAULT_JUMP_ANGLE = 0.1  # radians


@dataclasses.dataclass
class RadialPath:
    """Configurations along the radial path and what it costs to stay at max K.

    Per path bin (outward): ``bins`` (indices into the curve), ``distance``
    (|p| of the configuration), ``q`` (P, n) the configuration on the ray,
    at max K to within ``jump_rtol`` (the branch followed; the curve's
    maximizer right after a jump), ``max_k`` the curve's, and
    ``continued_k``, what following the branch from the previous bin
    reached.  ``jumps`` are the path
    indices i with a reconfiguration between i - 1 and i, at radii
    ``jump_distances`` (the bin edge).  ``joint_motion_deg``: sum over
    joints of sum |d theta| along the path, reconfigurations included
    (``reconfiguration_deg`` of it), joint 1 included.  ``follow_*``: the
    continuous alternative, which keeps K >= threshold out to
    ``follow_kept_radius`` (``follow_kept_fraction`` of the way from the
    design distance to the annulus' outer edge).
    """

    threshold: float
    design_distance: float
    annulus: tuple[float, float] | None
    bins: np.ndarray
    distance: np.ndarray
    q: np.ndarray
    max_k: np.ndarray
    continued_k: np.ndarray
    jumps: np.ndarray
    jump_distances: np.ndarray
    joint_motion_deg: float
    reconfiguration_deg: float
    follow_q: np.ndarray
    follow_k: np.ndarray
    follow_distance: np.ndarray
    follow_kept_radius: float
    follow_kept_fraction: float
    follow_joint_motion_deg: float

    @property
    def algorithmic_singularities(self) -> int:
        return int(self.jumps.size)

    def summary(self) -> dict:
        return {
            "threshold": self.threshold,
            "design_distance": self.design_distance,
            "annulus": None if self.annulus is None else list(self.annulus),
            "bins": int(self.bins.size),
            "algorithmic_singularities": self.algorithmic_singularities,
            "jump_distances": self.jump_distances.tolist(),
            "joint_motion_deg": self.joint_motion_deg,
            "reconfiguration_deg": self.reconfiguration_deg,
            "follow_kept_radius": self.follow_kept_radius,
            "follow_kept_fraction": self.follow_kept_fraction,
            "follow_joint_motion_deg": self.follow_joint_motion_deg,
        }


def _on_ray(robot, q):
    """q (P, n) with joint 1 turned so that the end effector lies on the ray at angle 0."""
    with measures.precision(np.float64):
        p = np.asarray(kinematics.position(robot, jnp.asarray(q, jnp.float64)))
    out = np.array(q, np.float64)
    out[:, 0] = wrap_angle(out[:, 0] - np.arctan2(p[:, 1], p[:, 0]))
    return out


def joint_motion(q) -> np.ndarray:
    """sum_j |wrapped theta_j(i) - theta_j(i - 1)| per step, radians: (P - 1,)."""
    q = np.asarray(q, np.float64)
    return np.sum(np.abs(wrap_angle(np.diff(q, axis=0))), axis=1)


def _closest_mirror(robot, q, previous):
    """Per row, q or its mirror image -q (on the ray), whichever is nearer ``previous`` (P, n)."""
    a, b = _on_ray(robot, q), _on_ray(robot, -q)
    da = np.sum(np.abs(wrap_angle(a - previous)), axis=1)
    db = np.sum(np.abs(wrap_angle(b - previous)), axis=1)
    return np.where((db < da)[:, None], b, a)


class _MaxKWalk(NamedTuple):
    """The path that stays at max K, per path bin, and the first branch followed from its start."""

    q: np.ndarray  # (P, n) on the ray
    distance: np.ndarray  # (P,)
    continued_k: np.ndarray  # (P,) what following the branch from the previous bin reached
    jumps: np.ndarray  # path indices i with a reconfiguration between i - 1 and i
    first_branch: tuple[np.ndarray, np.ndarray, np.ndarray] | None  # (q, K, |p|) from bin 0 on


def _path_bins(curve, d0: float, annulus) -> np.ndarray:
    """The curve's bins from the one holding the design distance d0 out to the annulus' outer edge.

    Only d0's bin when there is no annulus (the design point is outside the
    fault-tolerant workspace: nothing to cross).
    """
    edges = curve.bin_edges
    first = int(np.clip(np.searchsorted(edges, d0, side="right") - 1, 0, curve.bins - 1))
    if annulus is None:
        last = first
    else:
        last = int(np.clip(np.searchsorted(edges, annulus[1], side="left") - 1, first, curve.bins - 1))
    bins = np.arange(first, last + 1)
    if not np.all(np.isfinite(curve.max_k[bins])):
        raise ValueError("the curve has empty bins along the path; refine it (refine=True) first")
    return bins


def _start_configuration(robot, maxima, design_q) -> np.ndarray:
    """The path's first configuration (1, n): the first bin's maximizer, or its mirror image if nearer design_q."""
    start = _on_ray(robot, np.asarray(design_q, np.float64)[None]) if design_q is not None else maxima[:1]
    return _closest_mirror(robot, maxima[:1], start)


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
    fq = _on_ray(robot, fq)
    previous = q_i
    for j in range(fq.shape[0]):
        fq[j : j + 1] = previous = _closest_mirror(robot, fq[j : j + 1], previous)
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
    """Walk outward at max K: follow the branch while it attains max K; where it falls short, jump.

    At a shortfall the walk moves to the curve's maximizing configuration
    there (``maxima``, the mirror image nearer where the branch got) and
    follows on from it; the move is a jump (an algorithmic singularity) when
    that maximizer is another branch (:func:`_is_reconfiguration`).
    """
    robot = curve.robot
    lo, hi = curve.bin_edges[bins], curve.bin_edges[bins + 1]
    q = np.empty_like(maxima)
    dist = np.empty(bins.size)
    continued = max_k.copy()
    jumps = []
    i, q_i, d_i = 0, start, float(curve.argmax_distance[bins[0]])
    first_branch = None
    while True:
        q[i], dist[i] = q_i[0], d_i
        if i == bins.size - 1:
            break
        fq, fk, fd = _follow_on(curve, q_i, lo[i + 1 :], hi[i + 1 :])
        if first_branch is None:
            first_branch = (fq, fk, fd)
        stop = _first_shortfall(fk, max_k[i + 1 :], jump_rtol)
        q[i + 1 : i + 1 + stop], dist[i + 1 : i + 1 + stop] = fq[:stop], fd[:stop]
        continued[i + 1 : i + 1 + stop] = fk[:stop]
        if stop == fk.size:
            break
        i += stop + 1
        continued[i] = fk[stop]
        q_i = _closest_mirror(robot, maxima[i : i + 1], fq[stop : stop + 1])
        d_i = float(curve.argmax_distance[bins[i]])
        if _is_reconfiguration(q_i[0], fq[stop], jump_angle):
            jumps.append(i)
    return _MaxKWalk(q, dist, continued, np.asarray(jumps, int), first_branch)


def _continuous_alternative(walk: _MaxKWalk, max_k):
    """The first branch followed on past the first jump, from the path's first configuration: q, K, |p| (P,)."""
    if walk.first_branch is None:
        return walk.q.copy(), max_k.copy(), walk.distance.copy()
    fq, fk, fd = walk.first_branch
    return (
        np.concatenate([walk.q[:1], fq]),
        np.concatenate([max_k[:1], fk]),
        np.concatenate([walk.distance[:1], fd]),
    )


def _kept_extent(follow_k, outer_edges, threshold: float, rtol: float, d0, annulus):
    """How far a path keeps K >= threshold (to rtol): (path bins kept, radius reached, fraction of the way).

    The fraction is of the way from the design distance d0 to the annulus'
    outer edge; 0 when there is no annulus.
    """
    good = follow_k >= threshold * (1 - rtol)
    kept = follow_k.size if good.all() else int(np.argmax(~good))
    kept_radius = float(outer_edges[kept - 1]) if kept > 0 else float(d0)
    span = (float(outer_edges[-1]) - d0) if annulus is not None else 0.0
    kept_fraction = float(np.clip((kept_radius - d0) / span, 0, 1)) if span > 0 else 0.0
    return kept, kept_radius, kept_fraction


def radial_path(
    curve,
    regions: FTRegions | None = None,
    *,
    threshold=None,
    fraction=None,
    rtol: float | None = None,
    design_distance=None,
    jump_rtol: float = DEFAULT_JUMP_RTOL,
    jump_angle: float = DEFAULT_JUMP_ANGLE,
    design_q=None,
) -> RadialPath:
    """The radial path of a planar arm's (refined) max-K curve from its design point outward.

    ``regions`` (or ``threshold``/``fraction``/``rtol``, as for
    :func:`ftws.ft_regions`; default W(K_opt)) gives the annulus to cross,
    from ``design_distance`` (>= 0, length units; default the regions' or
    the catalog's design distance) to its outer edge.  A jump is flagged
    where continuation falls short of max K by more than ``jump_rtol``
    (relative, >= 0, default 1e-6) and the maximizing configuration is more
    than ``jump_angle`` radians away (> 0, default 0.1) in some joint from
    where continuation got.  ``design_q`` ((n,) radians; default the
    catalog's, for a catalog design at its own k) picks, between a
    configuration and its mirror image, the one to start from.  Returns per
    path bin P the configurations ``q`` (P, n) radians, ``distance`` (P,),
    ``max_k`` and ``continued_k`` (P,).
    """
    robot = curve.robot
    if not isinstance(robot, Planar):
        raise ValueError(f"radial paths are defined for planar arms, got {robot!r}")
    jump_rtol = finite_number("jump_rtol", jump_rtol, at_least=0)
    jump_angle = finite_number("jump_angle", jump_angle, above=0)
    if regions is None:
        regions = ft_regions(curve, threshold, fraction=fraction, rtol=rtol, design_distance=design_distance)
    if design_distance is None:
        d0 = regions.design_distance
    else:
        d0 = finite_number("design_distance", design_distance, at_least=0)
    if d0 is None:
        raise ValueError("the design distance is unknown for this curve: pass design_distance=")
    design = catalog_design(curve)
    if design_q is None and design is not None:
        design_q = design.design_q
    # The bins to cross, then the walk that stays at max K (jumping where it
    # must), then the continuous alternative and how far it keeps K.
    bins = _path_bins(curve, d0, regions.design_annulus)
    max_k = np.asarray(curve.max_k[bins], np.float64)
    maxima = _on_ray(robot, curve.argmax_q[bins])  # the curve's maximizing configurations
    walk = _stay_at_max_k(
        curve, bins, max_k, maxima, _start_configuration(robot, maxima, design_q), jump_rtol, jump_angle
    )
    steps = joint_motion(walk.q)
    fq, fk, fd = _continuous_alternative(walk, max_k)
    outer_edges = curve.bin_edges[bins + 1]
    kept, kept_radius, kept_fraction = _kept_extent(
        fk, outer_edges, regions.threshold, regions.rtol, d0, regions.design_annulus
    )
    jumps = walk.jumps
    return RadialPath(
        threshold=regions.threshold,
        design_distance=float(d0),
        annulus=regions.design_annulus,
        bins=bins,
        distance=walk.distance,
        q=walk.q,
        max_k=max_k,
        continued_k=walk.continued_k,
        jumps=jumps,
        jump_distances=curve.bin_edges[bins[jumps]],
        joint_motion_deg=float(np.degrees(steps.sum())),
        reconfiguration_deg=float(np.degrees(steps[jumps - 1].sum())) if jumps.size else 0.0,
        follow_q=fq,
        follow_k=fk,
        follow_distance=fd,
        follow_kept_radius=kept_radius,
        follow_kept_fraction=kept_fraction,
        follow_joint_motion_deg=float(np.degrees(np.sum(joint_motion(fq[: max(kept, 1)])))),
    )
