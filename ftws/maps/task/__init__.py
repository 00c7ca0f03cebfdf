"""Task-specific fault tolerance: fault-tolerant joint trajectories and joint intervals along a known path.

The package splits the map by concept: :mod:`~ftws.maps.task.closed_form` (planar 3R),
:mod:`~ftws.maps.task.continuation` (any arm with n = m + 1), :mod:`~ftws.maps.task.search`
(the trajectory and its intervals) and :mod:`~ftws.maps.task.fault_tolerance` (the public
function); the result type is :class:`ftws.results.task.TaskFaultTolerance`.

The general-purpose maps ask where an arm can still work after k joints lock at *any* angle.  When the
task is a known path p(alpha), alpha in [0, 1], through the m-dimensional task space, a cheaper question
suffices (Paredis and Khosla, IJRR 1996, Section 4): can the arm follow the path so that, whenever one
joint locks, the remaining joints can still finish it?  One degree of redundancy (n = m + 1) is enough
for that, provided the arm follows a *fault-tolerant joint trajectory*.

**Terms.**  The postures placing the tip on p(alpha) form, for n = m + 1, one-dimensional *self-motion
manifolds*, parametrised here by an angle beta.  A posture theta at p(alpha_1) is **acceptable** iff for
every joint j, locking joint j at theta_j leaves a reduced arm (the other n - 1 = m joints) that can
follow p(alpha) for every alpha >= alpha_1 without passing an internal singularity of the reduced arm
(a posture where its square Jacobian loses rank).  It is not enough that all reduced Jacobians have
full rank at theta (*locally* fault tolerant): a failure at alpha_1 can make a later path point
unreachable.  A **fault-tolerant joint trajectory** is a continuous beta(alpha), alpha in [0, 1],
through acceptable postures only; its **fault-tolerant joint intervals** are, per joint and per
alpha, the ranges of theta_j over the acceptable postures at p(alpha) connected to the trajectory's.

**The map.**  The path is given by A points (an (A, m) array; a callable alpha -> p is sampled at A
equally spaced alpha in [0, 1]) and followed along the straight segments between them (the locked arms
too); the trajectory has one posture per point.  The (alpha, beta)
grid has A x B cells, beta on B equally spaced angles of [-pi, pi); each branch of the inverse
kinematics at fixed (alpha, beta) is a separate *sheet* of the map, so the arrays are (S, A, B, ...).

**Planar 3R (closed form).**  For a planar 3R arm with links a_1, a_2, a_3 > 0 and the position task,
beta is the absolute orientation of the last link, phi = theta_1 + theta_2 + theta_3.  The wrist
w = p - a_3 (cos beta, sin beta) is then reached by the 2R arm (a_1, a_2): cos theta_2 =
(|w|^2 - a_1^2 - a_2^2) / (2 a_1 a_2), unreachable (NaN) where |cos theta_2| > 1, and the two signs of
theta_2 are the two sheets (sheet 0: theta_2 >= 0, sheet 1: theta_2 <= 0); theta_1 = atan2(w) -
atan2(a_2 sin theta_2, a_1 + a_2 cos theta_2), theta_3 = beta - theta_1 - theta_2.  The sheets join
along the fold where theta_2 = 0 or pi (the wrist on a boundary circle of the (a_1, a_2) annulus):
there the self-motion manifold turns back in beta and goes on in the other sheet.  The intact arm is
not singular there, but this map treats each sheet as a separate component, so a trajectory that
would have to pass through the fold from one sheet to the other is not searched for, and an
acceptable run of postures cut by the fold is counted on its own sheet only.

Locking joint j of the 3R at theta_j leaves a 2R arm (l_1, l_2) with a fixed base point c_j:

* joint 1 locked: links a_2, a_3 from c_1 = a_1 (cos theta_1, sin theta_1), the position of joint 2;
* joint 2 locked: links 1 and 2 become one link from the base to joint 3, of length
  l_1 = |a_1 + a_2 e^{i theta_2}|, then l_2 = a_3; c_2 = 0;
* joint 3 locked: l_1 = a_1, and links 2 and 3 become one link of length l_2 = |a_2 + a_3 e^{i theta_3}|
  from joint 2 to the tip; c_3 = 0.

A 2R arm (l_1, l_2) reaches exactly the closed annulus |l_1 - l_2| <= |x - c| <= l_1 + l_2 about its
base.  Its Jacobian (columns R90 (x - c) and R90 (x - e), e its elbow) is singular iff c, e and x are
collinear, i.e. iff its second angle is 0 or pi, i.e. iff |x - c| is on one of the two boundary circles:
the internal singularities are the boundary.  Inside the open annulus the elbow angle
psi = +-arccos((|x - c|^2 - l_1^2 - l_2^2) / (2 l_1 l_2)) is a continuous function of x on each of the
two branches (the base angle too, up to whole turns: the annulus is not simply connected, but a base
joint without limits may wind), so a continuous path inside the open annulus can be followed from
either branch without a singularity.  Conversely, the elbow angle keeps its sign (its branch) unless it
passes 0 or pi, which happens only on the boundary, and reaching a point outside the annulus means
crossing the boundary first.  So the locked arm can follow p(alpha') for all alpha' >= alpha iff

    |l_1 - l_2| < |p(alpha') - c_j| < l_1 + l_2   for every alpha' >= alpha.

The path between its points is taken as the straight segments joining them (a polyline), so the
condition is checked on every segment, not only at the points: on a segment the distance to c_j is
smallest at the foot of the perpendicular from c_j (clipped to the segment) and largest at an end.
The per-joint **margin** min over alpha' >= alpha of min(|p(alpha') - c_j| - |l_1 - l_2|,
l_1 + l_2 - |p(alpha') - c_j|) (a length: how far the rest of the path stays from the locked arm's
boundary circles) is > 0 exactly for the joints whose failure the posture survives.  The **local
margin** is the same at alpha' = alpha only; it is 0 exactly where that reduced Jacobian is singular
(the locally singular postures).  A posture is acceptable iff its margin is > 0 for every joint.  The
tail condition (every alpha' >= alpha) is a masked minimum over the path's segments, evaluated for every
grid posture at once.  A link of zero length after locking (a_1 = a_2 and theta_2 = pi, say) makes the
annulus empty, so that posture is unacceptable, as it should be: the reduced arm is singular everywhere.

**Any arm with n = m + 1 (numerical continuation).**  For an all-revolute arm with the position task
(a planar 3R, a spatial 4R), beta is the angle of one chosen joint (default theta_1) and the other m
joints are solved by Newton's method on their square Jacobian.  The sheets are built by
continuation: at p(alpha_0) the distinct solutions from a few seeds at the first angle beta* that
reaches it, each continued both ways around the beta circle, then every beta continued along alpha;
a cell where Newton fails, the Jacobian becomes singular (sigma_min below the threshold) or the
solution jumps, and every later cell along that continuation, is NaN (a sheet is what continuation
reaches, so a sheet that a singularity splits may be cut short).  For every grid posture and every
joint j the reduced arm (joint j locked) follows the rest of the path by Newton continuation, each
path step split into sub-steps; it fails where Newton does not converge, a sub-step moves a joint by
more than a quarter turn (a jump to another branch), or the reduced Jacobian's sigma_min falls below
the threshold.  The margin is then min over the rest of the path of sigma_min(reduced J) minus the
threshold (length per radian), 0 or less where it fails.

**Trajectory search.**  Per sheet, a dynamic program over alpha through cells of positive margin, beta
moving at most ``max_step`` grid cells per path step (beta is periodic): first the largest achievable
bottleneck (the smallest margin along the trajectory), then, among trajectories keeping that
bottleneck, the one with the largest sum of margins (the middle of the acceptable region).  The sheet
with the best bottleneck wins.  The cells' postures are solved exactly at the trajectory's beta (the
closed form, or Newton to full precision), so every posture's tip is on its path point; a light
smoothing of beta(alpha) is kept where it stays acceptable.  When no sheet has such a trajectory the
result says so, with ``failure_alpha``: the first alpha that no acceptable cell connected to alpha = 0
reaches (``blocked_alpha``: the first alpha at which no grid posture at all is acceptable).

**Intervals.**  At every path point the acceptable run of beta cells containing the trajectory's (on
its sheet) is found, its ends refined by bisection on the exact acceptability, and theta_j over the
run gives [lo, hi] (unwrapped about the trajectory's theta_j; a run around the whole circle gives the
whole range of theta_j over it).  The run is the exact statement (beta inside it); the intervals are
its projections on each joint.

k = 2 failures would need n = m + 2 and a two-dimensional self-motion manifold, an (alpha, beta_1,
beta_2) grid whose trajectory search is a path search through a 3-D grid and whose acceptability asks,
per locked pair, a 1-D-redundant reduced arm to follow the path (itself this map): not done here.
"""

from ftws.maps.task.closed_form import margins_3r
from ftws.maps.task.fault_tolerance import (
    DEFAULT_ALPHA,
    DEFAULT_BETA,
    DEFAULT_MAX_STEP,
    METHODS,
    task_fault_tolerance,
)
from ftws.maps.task.search import cell_state

__all__ = [
    "DEFAULT_ALPHA",
    "DEFAULT_BETA",
    "DEFAULT_MAX_STEP",
    "METHODS",
    "cell_state",
    "margins_3r",
    "task_fault_tolerance",
]
