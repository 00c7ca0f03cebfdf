"""Task-specific fault tolerance: fault-tolerant joint trajectories and joint intervals along a known path.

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

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from typing import cast

import h5py
import jax
import jax.numpy as jnp
import numpy as np

from ftws.io import hdf5
from ftws.io.cache import cached
from ftws.io.hdf5 import dataset_reader, read_attrs, write_dataset, write_inputs
from ftws.io.provenance import provenance
from ftws.kernel import engine, measures
from ftws.kernel.grid import JointGrid, wrap_angle
from ftws.kinematics import forward as kinematics
from ftws.kinematics.robots import DH, Planar, has_prismatic, robot_from_description, robot_label
from ftws.maps.options import check_options, task_bytes
from ftws.maps.request import InvalidType, InvalidValue, finite_number, integer_at_least, is_integer, map_request
from ftws.validation import check_result_size

DEFAULT_ALPHA = 128  # path points a callable path is sampled at
DEFAULT_BETA = 360  # beta cells
DEFAULT_MAX_STEP = 3  # beta cells per path step
METHODS = ("closed_form", "continuation")
_POINTS_PER_CALL = 1 << 20  # (grid posture, path point) pairs per chunk
_SEEDS = 12  # seeds of the first inverse kinematics (continuation)
_NEWTON = 8  # Newton iterations per sub-step
_SUBSTEPS = 4  # sub-steps per path step
_MAX_JUMP = 0.5 * math.pi  # a larger joint move in one sub-step is a jump to another branch


# ------------------------------------------------------------------ result
@dataclasses.dataclass
class TaskFaultTolerance:
    """The acceptable-posture map of an arm along a path, a fault-tolerant joint trajectory and its intervals.

    For A path points, B beta cells, S sheets and n joints: ``path`` (A, m) the task points,
    ``alpha`` (A,) their parameters in [0, 1], ``beta`` (B,) radians on [-pi, pi) (the planar 3R's last
    link orientation, else theta_1; ``parametrisation`` says which); ``theta`` (S, A, B, n) the posture
    of each cell (radians, NaN where the sheet does not reach); ``margin`` (S, A, B, n) per joint the
    margin of the locked arm along the rest of the path (> 0: it finishes the path; NaN unreachable;
    ``margin_unit`` says what it measures); ``local_margin`` (S, A, B, n) the same at the cell's own path
    point only (0 on the locally singular postures).  ``trajectory`` (A, n) one posture per path point,
    its tip on that point, or None when no fault-tolerant trajectory exists; then ``trajectory_beta``
    (A,), ``sheet`` (its sheet), ``intervals`` (A, n, 2) the fault-tolerant joint intervals [lo, hi]
    (radians, unwrapped about the trajectory), ``bottleneck`` its smallest margin.  Without one,
    ``failure_alpha`` the first alpha that no acceptable posture connected to alpha = 0 reaches and
    ``blocked_alpha`` the first alpha without any acceptable grid posture (None if every alpha has one).
    ``metadata`` the provenance and, after a ``cache=`` call, ``metadata["cache"]``.
    """

    robot: Planar | DH
    failures: int
    path: np.ndarray  # (A, m)
    alpha: np.ndarray  # (A,)
    beta: np.ndarray  # (B,)
    theta: np.ndarray  # (S, A, B, n)
    margin: np.ndarray  # (S, A, B, n)
    local_margin: np.ndarray  # (S, A, B, n)
    method: str
    max_step: int
    sigma_threshold: float | None
    beta_joint: int | None = None  # continuation: the joint (0-based) whose angle is beta
    trajectory: np.ndarray | None = None  # (A, n)
    trajectory_beta: np.ndarray | None = None  # (A,)
    sheet: int | None = None
    intervals: np.ndarray | None = None  # (A, n, 2)
    bottleneck: float | None = None
    failure_alpha: float | None = None
    blocked_alpha: float | None = None
    dtype: str = "float64"
    metadata: dict = dataclasses.field(default_factory=dict)
    name: str | None = None

    @property
    def acceptable(self) -> np.ndarray:
        """(S, A, B): every joint's locked arm finishes the path from this posture."""
        with np.errstate(invalid="ignore"):
            return np.all(self.margin > 0, axis=-1)

    @property
    def reachable(self) -> np.ndarray:
        """(S, A, B): the sheet has a posture at this cell."""
        return np.all(np.isfinite(self.theta), axis=-1)

    @property
    def locally_tolerant(self) -> np.ndarray:
        """(S, A, B): every reduced Jacobian has full rank at the posture (local margins > 0)."""
        with np.errstate(invalid="ignore"):
            return np.all(self.local_margin > 0, axis=-1)

    @property
    def parametrisation(self) -> str:
        if self.method == "closed_form":
            return "beta = theta_1 + theta_2 + theta_3 (the last link's orientation)"
        return f"beta = theta_{(self.beta_joint or 0) + 1}"

    @property
    def margin_unit(self) -> str:
        if self.method == "closed_form":
            return "length: distance of the rest of the path to the locked 2R arm's boundary circles"
        return (
            "length / rad: smallest sigma_min of the reduced Jacobian along the rest of the path, minus the threshold"
        )


# ------------------------------------------------------------------ planar 3R, closed form
def posture_3r(lengths, p, beta, elbow):
    """The 3R posture with tip p (2,), last-link orientation beta and sign of theta_2 ``elbow`` (+-1).

    Returns (theta (3,), reachable).  theta is finite even where unreachable (cos theta_2 clipped).
    """
    a1, a2, a3 = lengths[0], lengths[1], lengths[2]
    w = p - a3 * jnp.stack([jnp.cos(beta), jnp.sin(beta)])
    c2 = (w @ w - a1 * a1 - a2 * a2) / (2 * a1 * a2)
    q2 = elbow * jnp.arccos(jnp.clip(c2, -1.0, 1.0))
    q1 = jnp.arctan2(w[1], w[0]) - jnp.arctan2(a2 * jnp.sin(q2), a1 + a2 * jnp.cos(q2))
    q3 = beta - q1 - q2
    theta = jnp.stack([q1, q2, q3])
    return jnp.mod(theta + jnp.pi, 2 * jnp.pi) - jnp.pi, jnp.abs(c2) <= 1.0


def locked_annuli_3r(lengths, theta):
    """Per locked joint j of a 3R at theta: the base c_j (3, 2) and radii lo_j, hi_j (3,) of the 2R left."""
    a1, a2, a3 = lengths[0], lengths[1], lengths[2]
    zero = jnp.zeros((), theta.dtype)
    centres = jnp.stack(
        [jnp.stack([a1 * jnp.cos(theta[0]), a1 * jnp.sin(theta[0])]), jnp.stack([zero, zero]), jnp.stack([zero, zero])]
    )
    link12 = jnp.hypot(a1 + a2 * jnp.cos(theta[1]), a2 * jnp.sin(theta[1]))
    link23 = jnp.hypot(a2 + a3 * jnp.cos(theta[2]), a3 * jnp.sin(theta[2]))
    l1 = jnp.stack([a2, link12, a1])
    l2 = jnp.stack([a3, a3, link23])
    return centres, jnp.abs(l1 - l2), l1 + l2


def margins_3r(lengths, path, index, theta):
    """(margin (3,), local margin (3,)) of the 3R posture theta at path point ``index`` (module doc).

    The rest of the path is the polyline through path[index:]: on each segment the distance to a base
    point is smallest at the foot of the perpendicular (clipped to the segment), largest at an end.
    """
    centres, lo, hi = locked_annuli_3r(lengths, theta)
    d = jnp.linalg.norm(path[None, :, :] - centres[:, None, :], axis=-1)  # (3, A)
    slack = jnp.minimum(d - lo[:, None], hi[:, None] - d)
    start, chord = path[:-1], path[1:] - path[:-1]  # (A - 1, 2)
    length2 = jnp.sum(chord * chord, axis=-1)
    t = jnp.sum((centres[:, None, :] - start[None]) * chord[None], axis=-1) / jnp.where(length2 > 0, length2, 1.0)
    foot = start[None] + jnp.clip(t, 0.0, 1.0)[..., None] * chord[None]  # (3, A - 1, 2)
    nearest = jnp.linalg.norm(foot - centres[:, None, :], axis=-1)
    farthest = jnp.maximum(d[:, :-1], d[:, 1:])
    segment = jnp.minimum(nearest - lo[:, None], hi[:, None] - farthest)
    later = jnp.arange(path.shape[0] - 1) >= index
    tail = jnp.min(jnp.where(later[None, :], segment, jnp.inf), axis=1)
    return jnp.minimum(tail, slack[:, index]), slack[:, index]


def _cell_3r(lengths, path, sheet, index, beta):
    """Posture, margins and reachability of one cell (sheet, path index, beta)."""
    theta, ok = posture_3r(lengths, path[index], beta, 1.0 - 2.0 * sheet)
    margin, local = margins_3r(lengths, path, index, theta)
    return theta, jnp.where(ok, margin, -jnp.inf), jnp.where(ok, local, -jnp.inf), ok


_cells_3r = jax.jit(jax.vmap(_cell_3r, in_axes=(None, None, 0, 0, 0)))


def _cell_grid(shape) -> JointGrid:
    """The (sheet, path index, beta index) cells as a grid of integer-valued coordinates, for the engine."""
    return JointGrid(
        3, (0, 1, 2), tuple(shape), (0.0,) * 3, tuple(float(r - 1) for r in shape), (False,) * 3, (0.0,) * 3
    )


def _cell_indices(chunk, shape):
    idx = jnp.round(chunk.points(jnp.float32)).astype(jnp.int32)  # the grid's values are the indices
    sheet, index, b = idx[:, 0], idx[:, 1], idx[:, 2]
    return sheet, index, b, (sheet * shape[1] + index) * shape[2] + b


def _closed_form_kernel(replicated, chunk, *, shape):
    """Margins of every cell of a chunk (a kernel of :func:`ftws.kernel.engine.scan`)."""
    lengths, path = replicated
    sheet, index, b, flat = _cell_indices(chunk, shape)
    beta = -jnp.pi + b.astype(path.dtype) * (2 * jnp.pi / shape[2])
    _, margin, local, _ = jax.vmap(_cell_3r, in_axes=(None, None, 0, 0, 0))(
        lengths, path, sheet.astype(path.dtype), index, beta
    )
    bins = flat[:, None] * 3 + jnp.arange(3, dtype=jnp.int32)
    return {"margin": engine.Contribution(margin, bins), "local": engine.Contribution(local, bins)}


# ------------------------------------------------------------------ any arm, continuation
def _newton(robot, q, target, keep, iterations):
    """Newton's method moving only the joints ``keep`` marks (1.0; the held one 0.0): (q, residual, sigma_m).

    The held joint's column is zeroed, so the minimum-norm step J^T (J J^T)^-1 r is the square solve on
    the other m columns, and sigma_m of the masked Jacobian is theirs: one compiled program serves
    every choice of the held joint.
    """

    def step(q, _):
        jac = kinematics.jacobian_single(robot, q) * keep
        r = target - kinematics.position_single(robot, q)
        dq = jac.T @ jnp.linalg.solve(jac @ jac.T, r)
        return q + jnp.where(jnp.all(jnp.isfinite(dq)), dq, 0.0), None

    q, _ = jax.lax.scan(step, q, None, length=iterations)
    residual = jnp.linalg.norm(target - kinematics.position_single(robot, q))
    sigma = jnp.linalg.svd(kinematics.jacobian_single(robot, q) * keep, compute_uv=False)[-1]
    return q, residual, sigma


def _follow(robot, path, q0, start, keep, tolerance, threshold):
    """Continue the arm with only the ``keep`` joints from q0 at path[start] to the end of the path.

    Returns (completed, smallest sigma_m of their Jacobian along the way, sigma_m at q0).
    """
    n_path = path.shape[0]

    def step(state, i):
        q, ok, low = state
        active = (i > start) & ok

        def sub(carry, s):
            q, ok, low = carry
            target = path[i - 1] + (path[i] - path[i - 1]) * ((s + 1) / _SUBSTEPS)
            q_new, residual, sigma = _newton(robot, q, target, keep, _NEWTON)
            moved = jnp.max(jnp.abs(q_new - q))
            good = (residual < tolerance) & (moved < _MAX_JUMP) & (sigma > threshold) & jnp.all(jnp.isfinite(q_new))
            return (jnp.where(good, q_new, q), ok & good, jnp.minimum(low, sigma)), None

        (q_next, ok_next, low_next), _ = jax.lax.scan(sub, (q, ok, low), jnp.arange(_SUBSTEPS))
        return (
            jnp.where(active, q_next, q),
            jnp.where(active, ok_next, ok),
            jnp.where(active, low_next, low),
        ), None

    sigma0 = jnp.linalg.svd(kinematics.jacobian_single(robot, q0) * keep, compute_uv=False)[-1]
    (_, ok, low), _ = jax.lax.scan(step, (q0, sigma0 > threshold, sigma0), jnp.arange(1, n_path))
    return ok, low, sigma0


def _continuation_cell(robot, path, q0, index, tolerance, threshold):
    """Per locked joint: (margin, local margin) of posture q0 at path point ``index``."""
    n = q0.shape[0]

    def locked(keep):
        ok, low, sigma0 = _follow(robot, path, q0, index, keep, tolerance, threshold)
        return jnp.where(ok, low - threshold, jnp.minimum(low - threshold, 0.0)), sigma0

    return jax.vmap(locked)(1.0 - jnp.eye(n, dtype=q0.dtype))


def _continuation_kernel(replicated, chunk, *, shape):
    """Margins of every cell of a chunk by continuation of the locked arms (a kernel of the engine)."""
    robot, path, postures, tolerance, threshold = replicated
    _, index, _, flat = _cell_indices(chunk, shape)
    q0 = postures[jnp.clip(flat, 0, postures.shape[0] - 1)]
    finite = jnp.all(jnp.isfinite(q0), axis=-1)
    margin, local = jax.vmap(_continuation_cell, in_axes=(None, None, 0, 0, None, None))(
        robot, path, jnp.where(finite[:, None], q0, 0.0), index, tolerance, threshold
    )
    n = q0.shape[-1]
    margin = jnp.where(finite[:, None], margin, -jnp.inf)
    local = jnp.where(finite[:, None], local, -jnp.inf)
    bins = flat[:, None] * n + jnp.arange(n, dtype=jnp.int32)
    return {"margin": engine.Contribution(margin, bins), "local": engine.Contribution(local, bins)}


def _solve_at(robot, q, target, selector, tolerance, threshold, iterations=_NEWTON):
    """Newton on every joint but the one ``selector`` (one-hot, (n,)) marks, which holds beta: (q, converged)."""
    q, residual, sigma = _newton(robot, q, target, 1.0 - selector, iterations)
    good = (residual < tolerance) & (sigma > threshold) & jnp.all(jnp.isfinite(q))
    return q, good


@jax.jit
def _seed_solutions(robot, seeds, target, selector, tolerance, threshold):
    return jax.vmap(lambda q: _solve_at(robot, q, target, selector, tolerance, threshold, 4 * _NEWTON))(seeds)


def _continue_along(robot, q_start, targets, betas, selector, tolerance, threshold):
    """Continue a posture through (target, beta) pairs, each step in sub-steps; NaN from the first failure on."""

    def step(state, x):
        q, ok, target0, beta0 = state
        target, beta = x

        def sub(carry, s):
            q, good = carry
            t = (s + 1) / _SUBSTEPS
            b = beta0 + (beta - beta0) * t
            held = q @ selector
            guess = q + selector * (b - held)
            q_new, converged = _solve_at(robot, guess, target0 + (target - target0) * t, selector, tolerance, threshold)
            good = good & converged & (jnp.max(jnp.abs(q_new - q)) < _MAX_JUMP + jnp.abs(b - held))
            return (jnp.where(good, q_new, q), good), None

        (q_new, good), _ = jax.lax.scan(sub, (q, ok), jnp.arange(_SUBSTEPS))
        return (q_new, good, target, beta), jnp.where(good, q_new, jnp.nan)

    start = (q_start, jnp.all(jnp.isfinite(q_start)), targets[0], betas[0])
    _, out = jax.lax.scan(step, start, (targets, betas))
    return out


_around = jax.jit(_continue_along)
_along = jax.jit(jax.vmap(_continue_along, in_axes=(None, 0, None, 0, None, None, None)))


def _continuation_postures(robot, path, beta, beta_joint, tolerance, threshold, dtype) -> np.ndarray:
    """The sheets (S, A, B, n) of postures by continuation (module doc), beta = theta of joint ``beta_joint``."""
    n, n_beta = robot.n_joints, beta.shape[0]
    selector = jnp.asarray(np.eye(n)[beta_joint], dtype)
    rng = np.random.default_rng(0)  # fixed seeds: the same request gives the same sheets
    seeds = rng.uniform(-np.pi, np.pi, (_SEEDS, n))
    start_sheets: list[np.ndarray] = []
    for b_star in range(n_beta):  # the first beta at which p(alpha_0) is reachable
        seeds[:, beta_joint] = beta[b_star]
        q, good = _seed_solutions(
            robot, jnp.asarray(seeds, dtype), jnp.asarray(path[0], dtype), selector, tolerance, threshold
        )
        q, good = np.asarray(q, np.float64), np.asarray(good)
        for candidate in q[good]:
            if all(np.max(np.abs(wrap_angle(candidate - s))) > 1e-3 for s in start_sheets):
                start_sheets.append(candidate)
        if start_sheets:
            break
    if not start_sheets:
        return np.full((1, path.shape[0], n_beta, n), np.nan)
    sheets: list[np.ndarray] = []
    for q_star in start_sheets:
        first = np.full((n_beta, n), np.nan)
        for sign in (1, -1):  # around the circle from beta* both ways: a cut one way may be reached the other
            order = (b_star + sign * np.arange(n_beta)) % n_beta
            unwrapped = beta[b_star] + sign * ((sign * (beta[order] - beta[b_star])) % (2 * np.pi))
            ring = np.array(
                _around(
                    robot,
                    jnp.asarray(q_star, dtype),
                    jnp.asarray(np.repeat(path[:1], n_beta, 0), dtype),
                    jnp.asarray(unwrapped, dtype),
                    selector,
                    tolerance,
                    threshold,
                ),
                np.float64,
            )
            fill = ~np.isfinite(first[order]).all(-1)
            first[order[fill]] = ring[fill]
        steps = np.array(
            _along(
                robot,
                jnp.asarray(np.nan_to_num(first), dtype),
                jnp.asarray(path[1:], dtype),
                jnp.asarray(np.repeat(beta[:, None], path.shape[0] - 1, 1), dtype),
                selector,
                tolerance,
                threshold,
            ),
            np.float64,
        )  # (B, A - 1, n)
        steps[~np.isfinite(first).all(-1)] = np.nan
        sheet = np.concatenate([first[:, None], steps], axis=1).transpose(1, 0, 2)  # (A, B, n)
        sheet = wrap_angle(sheet)
        if not any(_same_sheet(sheet, other) for other in sheets):
            sheets.append(sheet)
    return np.stack(sheets)


def _same_sheet(one, other) -> bool:
    """Two continued sheets that share a posture are the same component of the self-motion manifolds."""
    both = np.isfinite(one).all(-1) & np.isfinite(other).all(-1)
    return bool(both.any()) and bool(np.any(np.max(np.abs(wrap_angle(one[both] - other[both])), axis=-1) < 1e-6))


# ------------------------------------------------------------------ trajectory search
def _shifted(values, offsets):
    """(len(offsets), B): values[b - d] for each offset d (beta is periodic)."""
    return np.stack([np.roll(values, d) for d in offsets])


def _bottleneck(score, offsets):
    """Largest achievable smallest margin per end cell, and the first path index the front does not reach."""
    value = np.where(score[0] > 0, score[0], -np.inf)
    if not np.isfinite(value).any():
        return value, 0
    for i in range(1, score.shape[0]):
        value = np.where(score[i] > 0, np.minimum(_shifted(value, offsets).max(axis=0), score[i]), -np.inf)
        if not np.isfinite(value).any():
            return value, i
    return value, None


def _widest(score, floor, offsets):
    """Among trajectories through cells with score >= floor, the one with the largest sum: beta indices (A,)."""
    allowed = score >= floor
    total = np.where(allowed[0], score[0], -np.inf)
    back = np.zeros(score.shape, dtype=np.int64)
    columns = np.arange(score.shape[1])
    for i in range(1, score.shape[0]):
        candidates = _shifted(total, offsets)
        pick = np.argmax(candidates, axis=0)
        back[i] = (columns - np.asarray(offsets)[pick]) % score.shape[1]
        total = np.where(allowed[i], candidates[pick, columns] + score[i], -np.inf)
    cells = np.empty(score.shape[0], dtype=np.int64)
    cells[-1] = int(np.argmax(total))
    for i in range(score.shape[0] - 1, 0, -1):
        cells[i - 1] = back[i, cells[i]]
    return cells


def search_trajectory(margin, max_step: int):
    """The trajectory search on the (S, A, B, n) margins (module doc).

    Returns (sheet, beta cells (A,), bottleneck, failure index, blocked index); sheet None when no
    trajectory exists, the indices None when not applicable.
    """
    score = np.nan_to_num(np.min(margin, axis=-1), nan=-np.inf)  # (S, A, B)
    offsets = list(range(-max_step, max_step + 1))
    blocked = [i for i in range(score.shape[1]) if not (score[:, i] > 0).any()]
    best, reached = None, -1
    for s in range(score.shape[0]):
        value, dead = _bottleneck(score[s], offsets)
        if dead is None and np.isfinite(value).any():
            if best is None or value.max() > best[1]:
                best = (s, float(value.max()))
        elif dead is not None:
            reached = max(reached, dead)
    if best is None:
        return None, None, None, (0 if reached < 0 else reached), (blocked[0] if blocked else None)
    s, floor = best
    return s, _widest(score[s], floor, offsets), floor, None, (blocked[0] if blocked else None)


# ------------------------------------------------------------------ public
def _path_points(path, resolution, m):
    """(path (A, m) float64, B) from the path argument and the resolution."""
    if is_integer(resolution):
        points, cells = None, integer_at_least("resolution", resolution, 2)
    elif resolution is None:
        points, cells = None, DEFAULT_BETA
    else:
        try:
            points, cells = resolution
        except (TypeError, ValueError):
            raise InvalidValue(
                "resolution", resolution, "{name} must be B or (A, B) (path points, beta cells), got {value}"
            ) from None
        if points is not None:
            points = integer_at_least("resolution", points, 2)
        cells = integer_at_least("resolution", cells, 2)
    if callable(path):
        points = DEFAULT_ALPHA if points is None else points
        try:
            values = np.asarray([np.asarray(path(float(a)), dtype=np.float64) for a in np.linspace(0, 1, points)])
        except (TypeError, ValueError) as exc:
            raise InvalidValue("path", path, f"{{name}} {{value}} could not be evaluated: {exc}") from None
    else:
        try:
            values = np.asarray(path, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidType("path", path, "{name} must be an (A, m) array of task points or a callable") from None
        if points is not None and values.ndim == 2 and values.shape[0] != points:
            raise InvalidValue(
                "resolution",
                resolution,
                f"{{name}} {{value}} asks for {points} path points, but the path has {values.shape[0]} "
                "(the path's points are the alpha grid)",
            )
    if values.ndim != 2 or values.shape[1] != m or values.shape[0] < 2:
        raise InvalidValue(
            "path", values.shape, f"{{name}} must hold at least 2 task points of dimension {m}: (A, {m}), got {{value}}"
        )
    if not np.isfinite(values).all():
        raise InvalidValue("path", "non-finite points", "{name} must be finite, got {value}")
    return values, cells


def _method_for(robot, method):
    closed = isinstance(robot, Planar) and robot.n_joints == 3 and robot.task == "position"
    if method is None:
        method = "closed_form" if closed and np.all(np.asarray(robot.lengths) > 0) else "continuation"
    if method not in METHODS:
        raise InvalidValue("method", method, f"{{name}} must be one of {METHODS}, got {{value}}")
    if method == "closed_form":
        if not closed:
            raise InvalidValue("method", method, "{name} {value} is for a planar 3R arm with the position task")
        if not np.all(np.asarray(robot.lengths) > 0):
            raise InvalidValue("method", method, "{name} {value} needs link lengths > 0")
    elif robot.task != "position" or has_prismatic(robot):
        # The Newton step matches the tip position with the positional Jacobian; beta and the jump test
        # are angles.
        raise InvalidValue(
            "robot", robot, "{name} {value}: continuation takes an all-revolute arm with the position task"
        )
    return method


def task_fault_tolerance(
    robot,
    waypoints,
    failures: int = 1,
    *,
    resolution=None,
    max_step: int = DEFAULT_MAX_STEP,
    method: str | None = None,
    sigma_threshold: float | None = None,
    beta_joint: int = 1,
    chunk_size: int | None = None,
    progress: bool = True,
    name: str | None = None,
    cache=None,
    overwrite: bool = False,
) -> TaskFaultTolerance:
    """The acceptable-posture map of ``robot`` along the path through ``waypoints``, a fault-tolerant trajectory.

    A posture on the path is *acceptable* when, whichever joint locks there, the other joints can still
    follow the rest of the path without a singularity; a *fault-tolerant joint trajectory* runs through
    acceptable postures only (module :mod:`ftws.maps.task` and the docs page "Task-specific fault
    tolerance" define the terms).  ``robot``: an arm with one degree of redundancy (n = m + 1): a
    planar 3R (closed form), or any other arm by numerical continuation; anything
    :func:`ftws.max_k_curve` takes.  ``waypoints``: an (A, m) array of task points in order, or a callable
    alpha -> p sampled at A points of [0, 1].  ``failures``: 1 (k = 2 is not done).  ``resolution``: B
    (beta cells, default 360) or (A, B) (A: points of a callable path, default 128; for an array path
    None or its length).  ``max_step``: beta cells a trajectory may move per path step (default 3).
    ``method``: "closed_form" (planar 3R) or "continuation" (default: the closed form where it applies).
    ``sigma_threshold``: for continuation, the smallest sigma_min of a reduced Jacobian that counts as
    regular (default 1e-3 times the reach); ``beta_joint``: the joint (1-based, default 1) whose angle
    parametrises the self-motion (pick one whose angle runs over a wide range at the path's points: for
    an arm whose joint 1 turns it about the base, theta_1 is nearly fixed by the tip's azimuth and the
    sheets are narrow).  ``chunk_size`` (default None: the map's own), ``progress``, ``name``, ``cache``,
    ``overwrite``: the options every map takes (:mod:`ftws.maps.options`); the map runs in float64.

    Example::

        waypoints = np.column_stack([np.linspace(0.8, 1.8, 64), np.full(64, 0.5)])
        result = ftws.task_fault_tolerance(ftws.Planar([1, 1, 1]), waypoints, resolution=180)
        result.trajectory.shape, result.intervals.shape  # (64, 3), (64, 3, 2)
    """
    request = map_request(robot, failures, dtype=np.float64, name=name)
    robot, failures = request.robot, request.failures
    n, m = robot.n_joints, robot.task_dim
    if failures != 1:
        raise InvalidValue(
            "failures", failures, "{name} must be 1 (k = 2 needs two degrees of redundancy), got {value}"
        )
    if n != m + 1:
        raise InvalidValue(
            "robot",
            request.name or robot,
            f"{{name}} {{value}} has {n} joints for a {m}-dimensional task; task fault tolerance needs one "
            "degree of redundancy (n = m + 1)",
        )
    limited = [j + 1 for j, lim in enumerate(robot.limits or ()) if lim is not None and lim[1] - lim[0] < 2 * np.pi]
    if limited:
        # The acceptable-posture test lets every joint turn fully (a locked arm's annulus, a continuation
        # around the whole beta circle): with limits it would accept postures the arm cannot take.
        raise InvalidValue(
            "robot",
            request.name or robot,
            f"{{name}} {{value}} has joint limits (joints {', '.join(map(str, limited))}); task fault tolerance "
            "maps arms whose joints turn fully: give those joints no limit to map the arm without them",
        )
    method = _method_for(robot, method)
    points, cells = _path_points(waypoints, resolution, m)
    check_result_size("resolution", resolution, task_bytes(n, points.shape[0], cells))
    chunk_size = check_options(chunk_size=chunk_size, progress=progress, cache=cache, overwrite=overwrite)
    max_step = integer_at_least("max_step", max_step, 1)
    threshold, joint = None, None
    if method == "continuation":
        joint = integer_at_least("beta_joint", beta_joint, 1) - 1
        if joint >= n:
            raise InvalidValue("beta_joint", beta_joint, f"{{name}} must be a joint 1..{n}, got {{value}}")
        threshold = (
            1e-3 * robot.reach()
            if sigma_threshold is None
            else finite_number("sigma_threshold", sigma_threshold, above=0)
        )
    key = request.key(
        "task_fault_tolerance",
        path=points.tolist(),
        beta_cells=cells,
        max_step=max_step,
        method=method,
        sigma_threshold=threshold,
        beta_joint=joint,
    )

    def compute() -> TaskFaultTolerance:
        result = _compute(robot, points, cells, max_step, method, threshold, joint, chunk_size, progress, request.name)
        result.metadata["request"] = key
        return result

    result = compute() if cache is None else cached(cache, key, compute, RESULT_KIND, overwrite=overwrite)
    warn_if_out_of_reach(result)
    return result


def warn_if_out_of_reach(result: TaskFaultTolerance) -> None:
    """A UserWarning naming the waypoints no posture reaches: there the path leaves the workspace."""
    out = np.flatnonzero(~result.reachable.any(axis=(0, 2)))
    if out.size:
        first = np.array2string(result.path[out[0]], precision=4)
        warnings.warn(
            f"{out.size} of {result.path.shape[0]} waypoints are out of the arm's reach (no posture puts the tip "
            f"there; the first is waypoint {out[0] + 1}, {first}): no trajectory follows this path",
            UserWarning,
            stacklevel=3,
        )


def _compute(
    robot, path, cells, max_step, method, threshold, beta_joint, chunk_size, progress, name
) -> TaskFaultTolerance:
    start = time.perf_counter()
    n, n_path = robot.n_joints, path.shape[0]
    beta = -np.pi + np.arange(cells) * (2 * np.pi / cells)
    dtype = np.float64
    chunk = chunk_size or max(1, _POINTS_PER_CALL // n_path)
    replicated: tuple
    with measures.precision(dtype):
        if method == "closed_form":
            lengths = jnp.asarray(robot.lengths, dtype)
            shape = (2, n_path, cells)
            sheet, index, b = (g.ravel() for g in np.meshgrid(*(np.arange(s) for s in shape), indexing="ij"))
            theta, _, _, ok = _cells_3r(lengths, jnp.asarray(path, dtype), sheet.astype(dtype), index, beta[b])
            theta = np.where(np.asarray(ok)[:, None], np.asarray(theta, np.float64), np.nan).reshape(shape + (n,))
            kernel, replicated, lapack = _closed_form_kernel, (lengths, jnp.asarray(path, dtype)), False
        else:
            tolerance = 1e-9 * robot.reach()
            theta = _continuation_postures(robot, path, beta, beta_joint, tolerance, threshold, dtype)
            shape = theta.shape[:3]
            replicated = (
                robot,
                jnp.asarray(path, dtype),
                jnp.asarray(theta.reshape(-1, n), dtype),
                tolerance,
                threshold,
            )
            kernel, lapack = _continuation_kernel, True
            chunk = chunk_size or 256
        carry = engine.scan(
            kernel,
            {name_: engine.Max(shape + (n,), np.dtype(dtype)) for name_ in ("margin", "local")},
            _cell_grid(shape),
            chunk,
            replicated,
            statics=dict(shape=shape),
            cost=n_path,
            progress=progress,
            desc="task fault tolerance",
            name=f"task_{method}_step",
            lapack=lapack,
        )
    margin = np.where(np.isfinite(carry["margin"].value), carry["margin"].value, np.nan)
    local = np.where(np.isfinite(carry["local"].value), carry["local"].value, np.nan)
    margin[~np.isfinite(theta).all(-1)] = np.nan
    local[~np.isfinite(theta).all(-1)] = np.nan
    alpha = np.linspace(0.0, 1.0, n_path)
    result = TaskFaultTolerance(
        robot=robot,
        failures=1,
        path=path,
        alpha=alpha,
        beta=beta,
        theta=theta,
        margin=margin,
        local_margin=local,
        method=method,
        max_step=max_step,
        sigma_threshold=threshold,
        beta_joint=beta_joint,
        name=name,
    )
    sheet, cells_b, floor, dead, blocked = search_trajectory(margin, max_step)
    result.blocked_alpha = None if blocked is None else float(alpha[blocked])
    if sheet is None:
        result.failure_alpha = float(alpha[dead])
    else:
        result.sheet, result.bottleneck = int(sheet), float(floor)
        result.trajectory_beta, result.trajectory = _refine(result, cells_b)
        result.intervals = joint_intervals(result, cells_b)
    meta = provenance(dtype, time.perf_counter() - start)
    meta.update(chunk_size=chunk, **engine.describe())
    result.metadata = meta
    return result


# ------------------------------------------------------------------ exact postures, intervals
def cell_state(result: TaskFaultTolerance, sheet: int, index, beta):
    """(theta (N, n), margin (N, n)) at path indices ``index`` (N,) and any angles ``beta`` (N,) on a sheet.

    The closed form evaluates exactly; continuation starts Newton from the nearest grid cell's posture
    and follows the locked arms again.
    """
    index = np.asarray(index, dtype=np.int64)
    beta = np.asarray(beta, dtype=np.float64)
    count, block = index.shape[0], result.alpha.shape[0]
    if count % block:  # batches padded to whole multiples of A: one compiled shape for every caller
        pad = block - count % block
        theta, margin = cell_state(result, sheet, np.pad(index, (0, pad)), np.pad(beta, (0, pad)))
        return theta[:count], margin[:count]
    with measures.precision(np.float64):
        if result.method == "closed_form":
            theta, margin, _, ok = _cells_3r(
                jnp.asarray(cast(Planar, result.robot).lengths),
                jnp.asarray(result.path),
                jnp.full(index.shape, float(sheet)),
                jnp.asarray(index),
                jnp.asarray(beta),
            )
            theta, margin = np.array(theta), np.array(margin)
            theta[~np.asarray(ok)] = np.nan
            margin[~np.isfinite(margin)] = np.nan
            return theta, margin
        return _continuation_state(result, sheet, index, beta)


_solve_batch = jax.jit(
    jax.vmap(
        lambda robot, q, target, selector, tol, thr: _solve_at(robot, q, target, selector, tol, thr, 4 * _NEWTON),
        in_axes=(None, 0, 0, None, None, None),
    )
)
_margins_batch = jax.jit(jax.vmap(_continuation_cell, in_axes=(None, None, 0, 0, None, None)))


def _continuation_state(result, sheet, index, beta):
    robot, n_beta = result.robot, result.beta.shape[0]
    nearest = np.round((wrap_angle(beta) + np.pi) / (2 * np.pi / n_beta)).astype(np.int64) % n_beta
    guess = result.theta[sheet, index, nearest].copy()
    finite = np.isfinite(guess).all(-1)
    guess = np.nan_to_num(guess)
    guess[:, result.beta_joint] = beta
    tolerance = 1e-9 * robot.reach()
    selector = jnp.asarray(np.eye(robot.n_joints)[result.beta_joint])
    q, good = _solve_batch(
        robot, jnp.asarray(guess), jnp.asarray(result.path[index]), selector, tolerance, result.sigma_threshold
    )
    q, good = np.array(q), np.asarray(good) & finite
    margin, _ = _margins_batch(
        robot, jnp.asarray(result.path), jnp.asarray(q), jnp.asarray(index), tolerance, result.sigma_threshold
    )
    margin = np.array(margin)
    q[~good], margin[~good] = np.nan, np.nan
    return wrap_angle(q), margin


def _refine(result: TaskFaultTolerance, cells_b) -> tuple[np.ndarray, np.ndarray]:
    """beta(alpha) (A,) and the exact postures (A, n) of the trajectory through grid cells ``cells_b``."""
    sheet = cast(int, result.sheet)
    step = 2 * np.pi / result.beta.shape[0]
    grid_beta = np.unwrap(result.beta[cells_b])
    index = np.arange(result.alpha.shape[0])
    width = result.max_step
    padded = np.pad(grid_beta, width, mode="edge")
    smooth = np.convolve(padded, np.ones(2 * width + 1) / (2 * width + 1), mode="valid")
    # Smoothing must not leave the cells the search chose by more than their width, nor the acceptable set.
    smooth = np.clip(smooth, grid_beta - step, grid_beta + step)
    theta_s, margin_s = cell_state(result, sheet, index, wrap_angle(smooth))
    theta_g, _ = cell_state(result, sheet, index, wrap_angle(grid_beta))
    keep = np.all(margin_s > 0, axis=-1) & np.isfinite(theta_s).all(-1)
    beta = np.where(keep, smooth, grid_beta)
    theta = np.where(keep[:, None], theta_s, theta_g)
    return wrap_angle(beta), theta


def _bisect(result, sheet, index, inside, outside, steps=40):
    """The boundary of the acceptable set between angles ``inside`` (acceptable) and ``outside`` (A,)."""
    for _ in range(steps):
        middle = 0.5 * (inside + outside)
        _, margin = cell_state(result, sheet, index, wrap_angle(middle))
        ok = np.all(margin > 0, axis=-1)
        inside, outside = np.where(ok, middle, inside), np.where(ok, outside, middle)
    return inside


def joint_intervals(result: TaskFaultTolerance, cells_b) -> np.ndarray:
    """(A, n, 2): per path point and joint, theta_j's range over the acceptable run of beta around the trajectory."""
    sheet, n_beta = cast(int, result.sheet), result.beta.shape[0]
    acceptable = result.acceptable[sheet]  # (A, B)
    step = 2 * np.pi / n_beta
    n_path, n = acceptable.shape[0], result.robot.n_joints
    lo_cell, hi_cell, whole = np.zeros(n_path, np.int64), np.zeros(n_path, np.int64), np.zeros(n_path, bool)
    for i in range(n_path):
        row, b = acceptable[i], int(cells_b[i])
        if row.all():
            whole[i] = True
            continue
        lo = 0
        while row[(b - lo - 1) % n_beta]:
            lo += 1
        hi = 0
        while row[(b + hi + 1) % n_beta]:
            hi += 1
        lo_cell[i], hi_cell[i] = b - lo, b + hi
    index = np.arange(n_path)
    base = result.beta[0]
    lo_beta = _bisect(result, sheet, index, base + lo_cell * step, base + (lo_cell - 1) * step)
    hi_beta = _bisect(result, sheet, index, base + hi_cell * step, base + (hi_cell + 1) * step)
    reference = cast(np.ndarray, result.trajectory)
    out = np.empty((n_path, n, 2))
    for i in range(n_path):
        if whole[i]:
            thetas = result.theta[sheet, i]
        else:
            run = np.arange(lo_cell[i], hi_cell[i] + 1) % n_beta
            ends, _ = cell_state(result, sheet, np.array([i, i]), np.array([lo_beta[i], hi_beta[i]]))
            thetas = np.concatenate([result.theta[sheet, i, run], ends])
        thetas = thetas[np.isfinite(thetas).all(-1)]
        offsets = wrap_angle(thetas - reference[i])
        out[i, :, 0] = reference[i] + offsets.min(axis=0)
        out[i, :, 1] = reference[i] + np.minimum(offsets.max(axis=0), offsets.min(axis=0) + 2 * np.pi)
    return out


# ------------------------------------------------------------------ HDF5
def _to_h5(result: TaskFaultTolerance, root: h5py.Group) -> None:
    write_inputs(
        root,
        result.robot,
        {
            "task_dim": result.robot.task_dim,
            "failures": result.failures,
            "method": result.method,
            "max_step": result.max_step,
            "sigma_threshold": result.sigma_threshold,
            "beta_joint": result.beta_joint,
            "dtype": result.dtype,
            "name": result.name,
            "sheet": result.sheet,
            "bottleneck": result.bottleneck,
            "failure_alpha": result.failure_alpha,
            "blocked_alpha": result.blocked_alpha,
            "parametrisation": result.parametrisation,
            "margin_unit": result.margin_unit,
        },
    )
    write_dataset(root, "path", result.path, "the task points p(alpha) in order, (A, m)")
    write_dataset(root, "alpha", result.alpha, "path parameter of each point, equally spaced on [0, 1], (A,)")
    write_dataset(
        root, "beta", result.beta, "self-motion parameter (rad) on [-pi, pi) (see inputs.parametrisation), (B,)"
    )
    write_dataset(
        root, "theta", result.theta, "posture of each cell (rad), NaN where the sheet does not reach, (S, A, B, n)"
    )
    write_dataset(
        root,
        "margin",
        result.margin,
        "per locked joint, margin of the reduced arm along the rest of the path (> 0: it finishes the path; "
        "see inputs.margin_unit), NaN unreachable, (S, A, B, n)",
    )
    write_dataset(
        root, "local_margin", result.local_margin, "the margin at the cell's own path point only, (S, A, B, n)"
    )
    write_dataset(root, "acceptable", result.acceptable, "every joint's margin > 0, (S, A, B)")
    if result.trajectory is not None:
        write_dataset(root, "trajectory", result.trajectory, "the fault-tolerant joint trajectory (rad), (A, n)")
        write_dataset(root, "trajectory_beta", result.trajectory_beta, "beta along the trajectory (rad), (A,)")
        write_dataset(root, "intervals", result.intervals, "fault-tolerant joint intervals [lo, hi] (rad), (A, n, 2)")


def _from_h5(root: h5py.Group, metadata: dict) -> TaskFaultTolerance:
    inputs = read_attrs(root["inputs"])
    array = dataset_reader(root)
    has = "trajectory" in root
    result = TaskFaultTolerance(
        robot=robot_from_description(inputs["robot"]),
        failures=int(inputs["failures"]),
        path=array("path"),
        alpha=array("alpha"),
        beta=array("beta"),
        theta=array("theta"),
        margin=array("margin"),
        local_margin=array("local_margin"),
        method=str(inputs["method"]),
        max_step=int(inputs["max_step"]),
        sigma_threshold=inputs["sigma_threshold"],
        beta_joint=inputs.get("beta_joint"),
        trajectory=array("trajectory") if has else None,
        trajectory_beta=array("trajectory_beta") if has else None,
        sheet=inputs["sheet"],
        intervals=array("intervals") if has else None,
        bottleneck=inputs["bottleneck"],
        failure_alpha=inputs["failure_alpha"],
        blocked_alpha=inputs["blocked_alpha"],
        dtype=str(inputs["dtype"]),
        metadata=metadata,
        name=inputs["name"],
    )
    if not np.array_equal(result.acceptable, array("acceptable")):
        raise hdf5.CorruptResultError("acceptable is not 'every margin > 0': the values were changed")
    return result


def task_summary(result: TaskFaultTolerance) -> list[tuple[str, str]]:
    """The numbers a user reads first: the grid, how much is acceptable, the trajectory or where it fails."""
    sheets, n_path, n_beta = result.acceptable.shape
    reachable, acceptable = result.reachable, result.acceptable
    lines = [
        (
            "grid",
            f"{n_path} path points x {n_beta} beta cells x {sheets} sheet{'s' if sheets > 1 else ''}, {result.method}",
        ),
        (
            "acceptable",
            f"{int(acceptable.sum())} of {int(reachable.sum())} reachable cells "
            f"(locally fault tolerant: {int(result.locally_tolerant.sum())})",
        ),
    ]
    if result.trajectory is None:
        where = f"alpha = {result.failure_alpha:.4g}"
        why = (
            "no posture there is acceptable"
            if result.blocked_alpha is not None and result.blocked_alpha <= (result.failure_alpha or 0.0)
            else f"acceptable postures there are not connected to alpha = 0 with |d beta| <= {result.max_step} cells"
        )
        return lines + [
            ("trajectory", f"none: no fault-tolerant trajectory exists for this arm and path ({where}: {why})")
        ]
    jump = np.max(np.abs(wrap_angle(np.diff(result.trajectory, axis=0))))
    intervals = cast(np.ndarray, result.intervals)
    width = intervals[..., 1] - intervals[..., 0]
    lines += [
        (
            "trajectory",
            f"sheet {result.sheet}, smallest margin {result.bottleneck:.4g}, "
            f"largest joint step {np.degrees(jump):.3g} deg",
        ),
        (
            "intervals",
            "narrowest (deg): "
            + ", ".join(f"joint {j + 1} {np.degrees(width[:, j].min()):.3g}" for j in range(width.shape[1])),
        ),
    ]
    return lines


def describe_robot(result: TaskFaultTolerance) -> str:
    return result.name or robot_label(result.robot)


RESULT_KIND = hdf5.ResultKind("task_fault_tolerance", TaskFaultTolerance, _to_h5, _from_h5, summary=task_summary)
