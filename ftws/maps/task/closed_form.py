"""Task fault tolerance of a planar 3R arm in closed form: postures, the locked 2R arms' annuli, the margins.

The terms and the derivation are in :mod:`ftws.maps.task` ("Planar 3R").  The
(sheet, path index, beta index) cells are streamed through the engine as a
grid of integer-valued coordinates (:func:`cell_grid`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ftws.kernel import engine
from ftws.kernel.grid import JointGrid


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


def cell_3r(lengths, path, sheet, index, beta):
    """Posture, margins and reachability of one cell (sheet, path index, beta)."""
    theta, ok = posture_3r(lengths, path[index], beta, 1.0 - 2.0 * sheet)
    margin, local = margins_3r(lengths, path, index, theta)
    return theta, jnp.where(ok, margin, -jnp.inf), jnp.where(ok, local, -jnp.inf), ok


cells_3r = jax.jit(jax.vmap(cell_3r, in_axes=(None, None, 0, 0, 0)))


def cell_grid(shape) -> JointGrid:
    """The (sheet, path index, beta index) cells as a grid of integer-valued coordinates, for the engine."""
    return JointGrid(
        3, (0, 1, 2), tuple(shape), (0.0,) * 3, tuple(float(r - 1) for r in shape), (False,) * 3, (0.0,) * 3
    )


def cell_indices(chunk, shape):
    idx = jnp.round(chunk.points(jnp.float32)).astype(jnp.int32)  # the grid's values are the indices
    sheet, index, b = idx[:, 0], idx[:, 1], idx[:, 2]
    return sheet, index, b, (sheet * shape[1] + index) * shape[2] + b


def closed_form_kernel(replicated, chunk, *, shape):
    """Margins of every cell of a chunk (a kernel of :func:`ftws.kernel.engine.scan`)."""
    lengths, path = replicated
    sheet, index, b, flat = cell_indices(chunk, shape)
    beta = -jnp.pi + b.astype(path.dtype) * (2 * jnp.pi / shape[2])
    _, margin, local, _ = jax.vmap(cell_3r, in_axes=(None, None, 0, 0, 0))(
        lengths, path, sheet.astype(path.dtype), index, beta
    )
    bins = flat[:, None] * 3 + jnp.arange(3, dtype=jnp.int32)
    return {"margin": engine.Contribution(margin, bins), "local": engine.Contribution(local, bins)}
