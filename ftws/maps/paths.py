"""Along a radial path: staying at max K from the design point outward, its jumps, and the continuous alternative.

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

import jax.numpy as jnp
import numpy as np

from ftws.designs.catalog import catalog
from ftws.kernel import measures
from ftws.kinematics import forward as kinematics
from ftws.kinematics.robots import Planar
from ftws.maps.refine import follow_branch
from ftws.maps.regions import FTRegions, ft_regions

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


def _wrap(angle):
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _on_ray(robot, q):
    """q (P, n) with joint 1 turned so that the end effector lies on the ray at angle 0."""
    with measures.precision(np.float64):
        p = np.asarray(kinematics.position(robot, jnp.asarray(q, jnp.float64)))
    out = np.array(q, np.float64)
    out[:, 0] = _wrap(out[:, 0] - np.arctan2(p[:, 1], p[:, 0]))
    return out


def joint_motion(q) -> np.ndarray:
    """sum_j |wrapped theta_j(i) - theta_j(i - 1)| per step, radians: (P - 1,)."""
    q = np.asarray(q, np.float64)
    return np.sum(np.abs(_wrap(np.diff(q, axis=0))), axis=1)


def _closest_mirror(robot, q, previous):
    """Per row, q or its mirror image -q (on the ray), whichever is nearer ``previous`` (P, n)."""
    a, b = _on_ray(robot, q), _on_ray(robot, -q)
    da = np.sum(np.abs(_wrap(a - previous)), axis=1)
    db = np.sum(np.abs(_wrap(b - previous)), axis=1)
    return np.where((db < da)[:, None], b, a)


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

    ``regions`` (or ``threshold``/``fraction``/``rtol``, see
    :func:`ftws.ft_regions`) gives the annulus to cross.  A jump is
    flagged where continuation falls short of max K by more than
    ``jump_rtol`` (relative) and the maximizing configuration is more than
    ``jump_angle`` radians away (in some joint) from where continuation
    got.  ``design_q`` (default: the catalog's) picks, between a
    configuration and its mirror image, the one to start from.
    ``design_distance`` (length) defaults to the regions' (the catalog's).
    Defaults: ``jump_rtol`` 1e-6, ``jump_angle`` 0.1 rad.

    Example::

        path = ftws.radial_path(ftws.max_k_curve("bg2014-3r-4", bins=200, refine=True))
        path.algorithmic_singularities, path.joint_motion_deg
    """
    robot = curve.robot
    if not isinstance(robot, Planar):
        raise ValueError(f"radial paths are defined for planar arms, got {robot!r}")
    if regions is None:
        regions = ft_regions(curve, threshold, fraction=fraction, rtol=rtol, design_distance=design_distance)
    d0 = regions.design_distance if design_distance is None else float(design_distance)
    if d0 is None:
        raise ValueError("the design distance is unknown for this curve: pass design_distance=")
    if design_q is None and curve.name:
        entry = catalog.get(curve.name)
        if entry is not None and entry.design_q is not None and entry.robot.describe() == robot.describe():
            design_q = entry.design_q
    edges = curve.bin_edges
    first = int(np.clip(np.searchsorted(edges, d0, side="right") - 1, 0, curve.bins - 1))
    annulus = regions.design_annulus
    if annulus is None:
        last = first  # the design point is outside W: nothing to cross
    else:
        last = int(np.clip(np.searchsorted(edges, annulus[1], side="left") - 1, first, curve.bins - 1))
    bins = np.arange(first, last + 1)
    if not np.all(np.isfinite(curve.max_k[bins])):
        raise ValueError("the curve has empty bins along the path; refine it (refine=True) first")
    tau = regions.threshold

    max_k = np.asarray(curve.max_k[bins], np.float64)
    lo, hi = edges[bins], edges[bins + 1]
    maxima = _on_ray(robot, curve.argmax_q[bins])  # the curve's maximizing configurations
    start = _on_ray(robot, np.asarray(design_q, np.float64)[None]) if design_q is not None else maxima[:1]

    def follow(i, q_i):
        """Follow the local maximum from configuration q_i at path bin i through the bins after it."""
        fq, fk, fd = follow_branch(
            robot, curve.failures, q_i[0], lo[i + 1 :], hi[i + 1 :], grid=curve.grid, pad_to=curve.bins
        )  # one compilation per bin count
        fq = _on_ray(robot, fq)
        previous = q_i
        for j in range(fq.shape[0]):
            fq[j : j + 1] = previous = _closest_mirror(robot, fq[j : j + 1], previous)
        return fq, fk, fd

    # Stay at max K: follow the branch while it attains max K; where it falls
    # short, jump to the curve's maximizing configuration and follow from there.
    q = np.empty_like(maxima)
    dist = np.empty(bins.size)
    continued = max_k.copy()
    jumps = []
    i, q_i, d_i = 0, _closest_mirror(robot, maxima[:1], start), float(curve.argmax_distance[bins[0]])
    alternative = None
    while True:
        q[i], dist[i] = q_i[0], d_i
        if i == bins.size - 1:
            break
        fq, fk, fd = follow(i, q_i)
        if alternative is None:
            alternative = (fq, fk, fd)
        short = fk < max_k[i + 1 :] - jump_rtol * np.abs(max_k[i + 1 :])
        stop = int(np.argmax(short)) if short.any() else fk.size
        q[i + 1 : i + 1 + stop], dist[i + 1 : i + 1 + stop] = fq[:stop], fd[:stop]
        continued[i + 1 : i + 1 + stop] = fk[:stop]
        if stop == fk.size:
            break
        i += stop + 1
        continued[i] = fk[stop]
        q_i = _closest_mirror(robot, maxima[i : i + 1], fq[stop : stop + 1])
        d_i = float(curve.argmax_distance[bins[i]])
        # A maximum within jump_angle of where the branch got to is that branch,
        # which the follower did not quite reach: catch up, no reconfiguration.
        if np.max(np.abs(_wrap(q_i[0] - fq[stop]))) > jump_angle:
            jumps.append(i)
    jumps = np.asarray(jumps, int)
    steps = joint_motion(q)

    # The continuous alternative: the first branch, followed on past the first jump.
    if alternative is not None:
        fq = np.concatenate([q[:1], alternative[0]])
        fk = np.concatenate([max_k[:1], alternative[1]])
        fd = np.concatenate([dist[:1], alternative[2]])
    else:
        fq, fk, fd = q.copy(), max_k.copy(), dist.copy()
    good = fk >= tau * (1 - regions.rtol)
    kept = bins.size if good.all() else int(np.argmax(~good))
    kept_radius = float(hi[kept - 1]) if kept > 0 else float(d0)
    span = (float(hi[-1]) - d0) if annulus is not None else 0.0
    kept_fraction = float(np.clip((kept_radius - d0) / span, 0, 1)) if span > 0 else 0.0
    follow_motion = float(np.degrees(np.sum(joint_motion(fq[: max(kept, 1)]))))
    return RadialPath(
        threshold=tau,
        design_distance=float(d0),
        annulus=annulus,
        bins=bins,
        distance=dist,
        q=q,
        max_k=max_k,
        continued_k=continued,
        jumps=jumps,
        jump_distances=edges[bins[jumps]],
        joint_motion_deg=float(np.degrees(steps.sum())),
        reconfiguration_deg=float(np.degrees(steps[jumps - 1].sum())) if jumps.size else 0.0,
        follow_q=fq,
        follow_k=fk,
        follow_distance=fd,
        follow_kept_radius=kept_radius,
        follow_kept_fraction=kept_fraction,
        follow_joint_motion_deg=follow_motion,
    )
