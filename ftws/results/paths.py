"""Paths across a fault-tolerant region as results: :class:`RadialPath` (staying at max K) and
:class:`MinimumMotion` (the least joint motion)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ftws.kernel.grid import wrap_angle


@dataclasses.dataclass
class RadialPath:
    """Configurations across one piece of W and what it costs to stay at max K.

    ``piece`` is the index of the annulus crossed, ``annulus`` its (r_in,
    r_out), ``area_fraction`` its area over the reach disk's.  Per path bin
    (outward): ``bins`` (indices into the curve), ``distance`` (|p| of the
    configuration), ``q`` (P, n) the configuration on the ray, at max K to
    within ``jump_rtol`` (the branch followed; the curve's maximizer right
    after a jump), ``max_k`` the curve's, and ``continued_k``, what
    following the branch from the previous bin reached.  ``jumps`` are the
    path indices i with a reconfiguration between i - 1 and i, at radii
    ``jump_distances`` (the bin edge), walking outward;
    ``inward_jump_distances`` the radii where walking inward from the outer
    edge must jump (outermost first).  ``joint_motion_deg``: sum over joints
    of sum |d theta| along the outward walk, reconfigurations included
    (``reconfiguration_deg`` of it), joint 1 included;
    ``joint_motion_per_joint_deg`` (n,) its split over the joints.

    ``follow_*``: one branch followed continuously (no jumps) from the best
    starting branch; ``follow_q``, ``follow_k``, ``follow_distance`` over
    the whole piece, ``follow_kept_annulus`` the largest sub-annulus where
    it keeps K >= threshold, ``follow_kept_area_fraction`` its area over the
    reach disk's (like the FT area), ``follow_kept_fraction`` over the
    piece's, ``follow_joint_motion_deg`` the joint motion across it.

    ``inner_*``: the arm that starts at the piece's inner edge (the side of
    the design point) at max K, on the branch the outward walk starts, and
    follows it continuously outward without ever reconfiguring:
    ``inner_follow_k`` (P,) its K per path bin (-inf where the branch left
    its bin), ``inner_kept_annulus`` from the inner edge to the outer edge of
    the last bin before K first falls below threshold,
    ``inner_kept_area_fraction`` its area over the reach disk's,
    ``inner_kept_fraction`` over the piece's.
    """

    threshold: float
    design_distance: float | None
    piece: int | None
    annulus: tuple[float, float] | None
    area_fraction: float
    reach: float
    bins: np.ndarray
    distance: np.ndarray
    q: np.ndarray
    max_k: np.ndarray
    continued_k: np.ndarray
    jumps: np.ndarray
    jump_distances: np.ndarray
    inward_jump_distances: np.ndarray
    joint_motion_deg: float
    joint_motion_per_joint_deg: np.ndarray
    reconfiguration_deg: float
    follow_q: np.ndarray
    follow_k: np.ndarray
    follow_distance: np.ndarray
    follow_kept_annulus: tuple[float, float] | None
    follow_kept_area_fraction: float
    follow_kept_fraction: float
    follow_joint_motion_deg: float
    inner_follow_k: np.ndarray
    inner_kept_annulus: tuple[float, float] | None
    inner_kept_area_fraction: float
    inner_kept_fraction: float

    @property
    def algorithmic_singularities(self) -> int:
        return int(self.jumps.size)

    def summary(self) -> dict:
        return {
            "threshold": self.threshold,
            "design_distance": self.design_distance,
            "piece": self.piece,
            "annulus": None if self.annulus is None else list(self.annulus),
            "area_fraction": self.area_fraction,
            "bins": int(self.bins.size),
            "algorithmic_singularities": self.algorithmic_singularities,
            "jump_distances": self.jump_distances.tolist(),
            "inward_jump_distances": self.inward_jump_distances.tolist(),
            "joint_motion_deg": self.joint_motion_deg,
            "joint_motion_per_joint_deg": self.joint_motion_per_joint_deg.tolist(),
            "reconfiguration_deg": self.reconfiguration_deg,
            "follow_kept_annulus": None if self.follow_kept_annulus is None else list(self.follow_kept_annulus),
            "follow_kept_area_fraction": self.follow_kept_area_fraction,
            "follow_kept_fraction": self.follow_kept_fraction,
            "follow_joint_motion_deg": self.follow_joint_motion_deg,
            "inner_kept_annulus": None if self.inner_kept_annulus is None else list(self.inner_kept_annulus),
            "inner_kept_area_fraction": self.inner_kept_area_fraction,
            "inner_kept_fraction": self.inner_kept_fraction,
        }


@dataclasses.dataclass
class MinimumMotion:
    """The least joint motion that crosses one piece of W at max K (to ``tolerance``), and its path.

    Per path bin P (outward, the piece's bins): ``q`` (P, n) the chosen
    configuration on the ray (radians), ``distance`` (P,) and ``k`` (P,) its
    |p| and K.  ``joint_motion_deg`` = sum over steps and joints of the
    wrapped |d theta| (joint 1 included), ``joint_motion_per_joint_deg``
    (n,) its split; ``jumps`` the path indices i whose step from i - 1
    moves some joint by more than ``jump_angle`` radians (a
    reconfiguration), at radii ``jump_distances``.  ``nodes`` (P,): how many
    configurations each bin offered.  ``ends``: the configurations at the
    inner edge, the middle bin and the outer edge (3, n).
    """

    piece: int
    annulus: tuple[float, float]
    threshold: float
    tolerance: float
    resolution: int
    jump_angle: float
    bins: np.ndarray
    distance: np.ndarray
    q: np.ndarray
    k: np.ndarray
    joint_motion_deg: float
    joint_motion_per_joint_deg: np.ndarray
    jumps: np.ndarray
    jump_distances: np.ndarray
    nodes: np.ndarray

    @property
    def ends(self) -> np.ndarray:
        return self.q[[0, self.q.shape[0] // 2, -1]]

    def summary(self) -> dict:
        return {
            "piece": self.piece,
            "annulus": list(self.annulus),
            "tolerance": self.tolerance,
            "resolution": self.resolution,
            "joint_motion_deg": self.joint_motion_deg,
            "joint_motion_per_joint_deg": self.joint_motion_per_joint_deg.tolist(),
            "jumps": int(self.jumps.size),
            "jump_distances": self.jump_distances.tolist(),
            "ends_deg": np.degrees(wrap_angle(self.ends)).tolist(),
        }
