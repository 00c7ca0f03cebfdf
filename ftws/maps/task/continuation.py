"""Task fault tolerance of any arm with n = m + 1 by numerical continuation: the sheets and the margins.

The method is in :mod:`ftws.maps.task` ("Any arm with n = m + 1"): Newton's
method on the square Jacobian of the joints that move, continued around the
beta circle, along the path, and for each locked joint along the rest of it.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel import engine
from ftws.kernel.grid import wrap_angle
from ftws.kinematics import forward as kinematics
from ftws.maps.task.closed_form import cell_indices

SEEDS = 12  # seeds of the first inverse kinematics
NEWTON = 8  # Newton iterations per sub-step
SUBSTEPS = 4  # sub-steps per path step
MAX_JUMP = 0.5 * math.pi  # a larger joint move in one sub-step is a jump to another branch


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
            target = path[i - 1] + (path[i] - path[i - 1]) * ((s + 1) / SUBSTEPS)
            q_new, residual, sigma = _newton(robot, q, target, keep, NEWTON)
            moved = jnp.max(jnp.abs(q_new - q))
            good = (residual < tolerance) & (moved < MAX_JUMP) & (sigma > threshold) & jnp.all(jnp.isfinite(q_new))
            return (jnp.where(good, q_new, q), ok & good, jnp.minimum(low, sigma)), None

        (q_next, ok_next, low_next), _ = jax.lax.scan(sub, (q, ok, low), jnp.arange(SUBSTEPS))
        return (
            jnp.where(active, q_next, q),
            jnp.where(active, ok_next, ok),
            jnp.where(active, low_next, low),
        ), None

    sigma0 = jnp.linalg.svd(kinematics.jacobian_single(robot, q0) * keep, compute_uv=False)[-1]
    (_, ok, low), _ = jax.lax.scan(step, (q0, sigma0 > threshold, sigma0), jnp.arange(1, n_path))
    return ok, low, sigma0


def continuation_cell(robot, path, q0, index, tolerance, threshold):
    """Per locked joint: (margin, local margin) of posture q0 at path point ``index``."""
    n = q0.shape[0]

    def locked(keep):
        ok, low, sigma0 = _follow(robot, path, q0, index, keep, tolerance, threshold)
        return jnp.where(ok, low - threshold, jnp.minimum(low - threshold, 0.0)), sigma0

    return jax.vmap(locked)(1.0 - jnp.eye(n, dtype=q0.dtype))


def continuation_kernel(replicated, chunk, *, shape):
    """Margins of every cell of a chunk by continuation of the locked arms (a kernel of the engine)."""
    robot, path, postures, tolerance, threshold = replicated
    _, index, _, flat = cell_indices(chunk, shape)
    q0 = postures[jnp.clip(flat, 0, postures.shape[0] - 1)]
    finite = jnp.all(jnp.isfinite(q0), axis=-1)
    margin, local = jax.vmap(continuation_cell, in_axes=(None, None, 0, 0, None, None))(
        robot, path, jnp.where(finite[:, None], q0, 0.0), index, tolerance, threshold
    )
    n = q0.shape[-1]
    margin = jnp.where(finite[:, None], margin, -jnp.inf)
    local = jnp.where(finite[:, None], local, -jnp.inf)
    bins = flat[:, None] * n + jnp.arange(n, dtype=jnp.int32)
    return {"margin": engine.Contribution(margin, bins), "local": engine.Contribution(local, bins)}


def _solve_at(robot, q, target, selector, tolerance, threshold, iterations=NEWTON):
    """Newton on every joint but the one ``selector`` (one-hot, (n,)) marks, which holds beta: (q, converged)."""
    q, residual, sigma = _newton(robot, q, target, 1.0 - selector, iterations)
    good = (residual < tolerance) & (sigma > threshold) & jnp.all(jnp.isfinite(q))
    return q, good


@jax.jit
def _seed_solutions(robot, seeds, target, selector, tolerance, threshold):
    return jax.vmap(lambda q: _solve_at(robot, q, target, selector, tolerance, threshold, 4 * NEWTON))(seeds)


def _continue_along(robot, q_start, targets, betas, selector, tolerance, threshold):
    """Continue a posture through (target, beta) pairs, each step in sub-steps; NaN from the first failure on."""

    def step(state, x):
        q, ok, target0, beta0 = state
        target, beta = x

        def sub(carry, s):
            q, good = carry
            t = (s + 1) / SUBSTEPS
            b = beta0 + (beta - beta0) * t
            held = q @ selector
            guess = q + selector * (b - held)
            q_new, converged = _solve_at(robot, guess, target0 + (target - target0) * t, selector, tolerance, threshold)
            good = good & converged & (jnp.max(jnp.abs(q_new - q)) < MAX_JUMP + jnp.abs(b - held))
            return (jnp.where(good, q_new, q), good), None

        (q_new, good), _ = jax.lax.scan(sub, (q, ok), jnp.arange(SUBSTEPS))
        return (q_new, good, target, beta), jnp.where(good, q_new, jnp.nan)

    start = (q_start, jnp.all(jnp.isfinite(q_start)), targets[0], betas[0])
    _, out = jax.lax.scan(step, start, (targets, betas))
    return out


_around = jax.jit(_continue_along)
_along = jax.jit(jax.vmap(_continue_along, in_axes=(None, 0, None, 0, None, None, None)))


def continuation_postures(robot, path, beta, beta_joint, tolerance, threshold, dtype) -> np.ndarray:
    """The sheets (S, A, B, n) of postures by continuation (module doc), beta = theta of joint ``beta_joint``."""
    n, n_beta = robot.n_joints, beta.shape[0]
    selector = jnp.asarray(np.eye(n)[beta_joint], dtype)
    rng = np.random.default_rng(0)  # fixed seeds: the same request gives the same sheets
    seeds = rng.uniform(-np.pi, np.pi, (SEEDS, n))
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


_solve_batch = jax.jit(
    jax.vmap(
        lambda robot, q, target, selector, tol, thr: _solve_at(robot, q, target, selector, tol, thr, 4 * NEWTON),
        in_axes=(None, 0, 0, None, None, None),
    )
)
_margins_batch = jax.jit(jax.vmap(continuation_cell, in_axes=(None, None, 0, 0, None, None)))


def continuation_state(result, sheet, index, beta):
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
