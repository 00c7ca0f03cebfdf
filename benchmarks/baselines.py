"""What ftws is measured against, written independently of its kernels.

(a) batched ``numpy.linalg.svd`` of every reduced Jacobian; (b) a
vectorized numpy closed form of the reduced Gram's smallest eigenvalue
(2 x 2: the quadratic formula; 3 x 3: the trigonometric formula; larger:
``numpy.linalg.eigvalsh``, there being no closed form); (c) the plain
``jax.vmap`` of a per-configuration kernel (jnp SVD of each reduced
Jacobian), jitted.  End to end (grid, kernel, binning) the same three
pipelines run on the grid's configurations in grid order, with numpy
kinematics for (a), (b) and ftws's per-configuration kinematics for (c).
"""

from __future__ import annotations

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np

import ftws


def kept_columns(n: int, k: int) -> np.ndarray:
    """(C, n - k) indices of the columns each failure set keeps, in combinations order."""
    return np.asarray([[c for c in range(n) if c not in f] for f in itertools.combinations(range(n), k)], np.int32)


def reduced(jac, k):
    """(N, C, m, n - k) reduced Jacobians."""
    return np.moveaxis(jac[..., kept_columns(jac.shape[-1], k)], -2, -3)


# ------------------------------------------------------ (a) numpy SVD
def numpy_svd_k(jac, k):
    """K_k of Jacobians (N, m, n) by batched numpy SVD of the reduced Jacobians."""
    return np.linalg.svd(reduced(jac, k), compute_uv=False)[..., -1].min(axis=-1)


# ----------------------------------------------- (b) numpy closed form
def numpy_closed_form_k(jac, k):
    """K_k from the textbook closed-form smallest eigenvalue of each reduced Gram matrix."""
    red = reduced(jac, k)
    gram = red @ np.swapaxes(red, -1, -2)  # (N, C, m, m)
    m = gram.shape[-1]
    if m == 2:
        a, b, c = gram[..., 0, 0], gram[..., 0, 1], gram[..., 1, 1]
        lam = 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)
    elif m == 3:
        lam = _sym3_smallest_trig(gram)
    else:
        lam = np.linalg.eigvalsh(gram)[..., 0]
    return np.sqrt(np.clip(lam, 0, None)).min(axis=-1)


def _sym3_smallest_trig(a):
    """Smallest eigenvalue of symmetric 3 x 3 matrices, trigonometric formula (Smith 1961)."""
    q = np.trace(a, axis1=-2, axis2=-1) / 3
    off = a[..., 0, 1] ** 2 + a[..., 0, 2] ** 2 + a[..., 1, 2] ** 2
    dev = a - q[..., None, None] * np.eye(3, dtype=a.dtype)
    p = np.sqrt((np.sum(np.diagonal(dev, axis1=-2, axis2=-1) ** 2, axis=-1) + 2 * off) / 6)
    safe = np.where(p > 0, p, 1)
    r = np.linalg.det(dev / safe[..., None, None]) / 2
    phi = np.arccos(np.clip(r, -1, 1)) / 3
    return np.where(p > 0, q + 2 * p * np.cos(phi + 2 * np.pi / 3), q)


# ---------------------------------------------- (c) jax.vmap of a kernel
def _k_single_svd(jac, kept):
    red = jnp.moveaxis(jac[:, kept], 1, 0)  # (C, m, n - k)
    return jnp.min(jnp.linalg.svd(red, compute_uv=False)[:, -1])


@functools.cache
def vmap_k(n, k):
    """jit(vmap(per-configuration K by jnp SVD)), Jacobians (N, m, n) -> (N,)."""
    kept = kept_columns(n, k)
    return jax.jit(jax.vmap(lambda jac: _k_single_svd(jac, kept)))


# ------------------------------------------------- numpy kinematics
def _numpy_dh_frames(robot, q):
    """Origins o_0..o_n and axes z_0..z_{n-1}, (N, 3) each, by products of 4 x 4 link transforms."""
    count, dtype = q.shape[0], q.dtype
    pose = np.broadcast_to(np.eye(4, dtype=dtype), (count, 4, 4)).copy()
    origins, axes = [pose[:, :3, 3].copy()], []
    for i in range(robot.n_joints):
        prismatic = robot.prismatic[i]
        theta = np.full(count, robot.offset[i], dtype) if prismatic else q[:, i] + robot.offset[i]
        d = robot.d[i] + q[:, i] if prismatic else np.full(count, robot.d[i], dtype)
        ct, st = np.cos(theta), np.sin(theta)
        ca, sa = np.cos(robot.alpha[i]), np.sin(robot.alpha[i])
        link = np.zeros((count, 4, 4), dtype)
        link[:, 0] = np.stack([ct, -st * ca, st * sa, robot.a[i] * ct], -1)
        link[:, 1] = np.stack([st, ct * ca, -ct * sa, robot.a[i] * st], -1)
        link[:, 2, 1:] = np.stack([np.full_like(ct, sa), np.full_like(ct, ca), d], -1)
        link[:, 3, 3] = 1
        axes.append(pose[:, :3, 2].copy())
        pose = pose @ link
        origins.append(pose[:, :3, 3].copy())
    return origins, axes


def numpy_jacobian_and_position(robot, q):
    """Task Jacobians (N, m, n) and end-effector positions of configurations (N, n), vectorized numpy."""
    q = np.asarray(q)
    if isinstance(robot, ftws.Planar):
        a = np.asarray(robot.lengths, q.dtype)
        phi = np.cumsum(q, axis=-1)
        links = a * np.stack([np.cos(phi), np.sin(phi)], axis=-2)  # (N, 2, n)
        tail = np.cumsum(links[..., ::-1], axis=-1)[..., ::-1]  # p - p_i
        jac = np.stack([-tail[:, 1], tail[:, 0]], axis=1)
        if robot.task == "pose":
            jac = np.concatenate([jac, np.full_like(jac[:, :1], robot.length_scale)], axis=1)
        return jac, tail[..., 0]
    origins, axes = _numpy_dh_frames(robot, q)
    p = origins[-1]
    cols = []
    for i, z in enumerate(axes):
        if robot.prismatic[i]:
            lin, ang = z, np.zeros_like(z)
        else:
            lin, ang = np.cross(z, p - origins[i]), z
        cols.append(lin if robot.task == "position" else np.concatenate([lin, robot.length_scale * ang], -1))
    return np.stack(cols, axis=-1), p


# ------------------------------------------------------- end to end
def grid_configurations(grid, start, count, dtype):
    """Configurations (count, n) of flat grid indices start .. start + count - 1."""
    index = np.arange(start, start + count, dtype=np.int64)
    q = np.broadcast_to(np.asarray(grid.fixed, dtype), (count, grid.n_joints)).copy()
    for i in reversed(range(len(grid.resolution))):
        index, digit = np.divmod(index, grid.resolution[i])
        q[:, grid.joints[i]] = grid.lower[i] + digit.astype(dtype) * dtype(grid.step[i])
    return q


def numpy_curve(robot, grid, k, bins, count, dtype, kernel=numpy_svd_k, chunk=1 << 14):
    """Per-bin max K over the first ``count`` grid points with a numpy kernel: (bins,)."""
    best = np.full(bins, -np.inf)
    reach = robot.reach()
    for start in range(0, count, chunk):
        q = grid_configurations(grid, start, min(chunk, count - start), dtype)
        jac, p = numpy_jacobian_and_position(robot, q)
        kk = kernel(jac, k)
        dist = np.linalg.norm(p, axis=-1)
        which = np.clip(np.floor(dist * (bins / reach)).astype(np.int64), 0, bins - 1)
        np.maximum.at(best, which, kk)
    return best


@functools.cache
def _vmap_step(n, k, bins, chunk):
    kept = kept_columns(n, k)

    def step(robot, q, reach, best):
        from ftws.kinematics import forward as _kinematics

        kk = jax.vmap(lambda qi: _k_single_svd(_kinematics.jacobian_single(robot, qi), kept))(q)
        dist = jax.vmap(lambda qi: _kinematics.distance_single(robot, qi))(q)
        which = jnp.clip(jnp.floor(dist * (bins / reach)).astype(jnp.int32), 0, bins - 1)
        return jnp.maximum(best, jax.ops.segment_max(kk, which, num_segments=bins))

    return jax.jit(step)


def vmap_curve(robot, grid, k, bins, count, dtype, chunk=1 << 14):
    """(c) end to end: per-configuration jacobian + jnp SVD kernel, vmapped, chunks from the host."""
    step = _vmap_step(robot.n_joints, k, bins, chunk)
    best = jnp.full(bins, -jnp.inf, dtype)
    reach = jnp.asarray(robot.reach(), dtype)
    for start in range(0, count, chunk):
        q = grid_configurations(grid, start, chunk, dtype)  # a full chunk: one compiled shape
        best = step(robot, jnp.asarray(q), reach, best)
    return np.asarray(best)
