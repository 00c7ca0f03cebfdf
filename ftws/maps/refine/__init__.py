"""Exact max-K envelopes: raising a grid curve to the envelope by local optimization.

A grid over joint space gives a lower bound of the envelope
M_k(d) = max { K(q) : |p(q)| = d }, K(q) = min over failure sets F of
sigma_F(q) (the smallest singular value of the Jacobian without the columns
of F).  Refinement solves, per distance bin [r_lo, r_hi], the epigraph problem

    maximize t   subject to   sigma_F(q) >= t  (every F),   r_lo <= |p(q)| <= r_hi,

from many starts, so that a refined bin holds the maximum of K over the bin.
The pieces, one module per concept:

- :mod:`~ftws.maps.refine.model`: the pieces sigma_F and their exact
  (sub)gradients, the moving joints (:class:`JointSpace`);
- :mod:`~ftws.maps.refine.qp`: the small dense QP of each step, by a
  primal-dual interior point method (a fixed number of steps, so it vmaps);
- :mod:`~ftws.maps.refine.sqp`: one SQP maximization from a start, for any
  constraint on the tip, vmapped over many
  (:func:`~ftws.maps.refine.sqp.maximize_k` for distance intervals);
- :mod:`~ftws.maps.refine.cells`: the same SQP with the tip in a cell of a
  (rho, z) or voxel map (:func:`~ftws.maps.refine.cells.refine_boxes`);
- :mod:`~ftws.maps.refine.discovery`: where searches start (a fixed
  discovery grid, hops into neighbouring basins) and which distinct local
  maxima a bin keeps;
- :mod:`~ftws.maps.refine.continuation`: the whole curve, branches
  propagated between neighbouring bins (:func:`refine_curve`), one branch
  followed through a sequence of distances (:func:`follow_branch`) and the
  envelope at pinned distances (:func:`max_k_at`).
"""

from ftws.maps.refine.continuation import follow_branch, max_k_at, refine_curve
from ftws.maps.refine.model import JointSpace, sigmas_and_gradients

__all__ = ["JointSpace", "follow_branch", "max_k_at", "refine_curve", "sigmas_and_gradients"]
