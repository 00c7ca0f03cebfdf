"""Squared minors of a Jacobian (Binet-Cauchy terms) and the relative manipulability built from them."""

from __future__ import annotations

import jax.numpy as jnp

from ftws.kernel.measures.combinatorics import _subset_index


def _pair_crosses_sq(jac):
    """Squared norms of c_i ^ c_j over pairs i < j (2 x 2 minors, summed over row pairs)."""
    m, n = jac.shape
    i, j = _subset_index(n, 2)
    ci, cj = jac[:, i], jac[:, j]
    if m == 2:
        return (ci[0] * cj[1] - ci[1] * cj[0]) ** 2
    cross = jnp.cross(ci.T, cj.T)
    return jnp.sum(cross * cross, axis=-1)


def _triple_dets_sq(jac):
    """Squared 3 x 3 minors det(c_i, c_j, c_k) for a 3 x n Jacobian."""
    n = jac.shape[1]
    i, j, k = _subset_index(n, 3)
    det = jnp.sum(jac[:, i] * jnp.cross(jac[:, j].T, jac[:, k].T).T, axis=0)
    return det * det


def _maximal_minors_sq(jac):
    """Squared m x m minors of an m x n Jacobian (Binet-Cauchy terms of det J J^T)."""
    m, n = jac.shape
    if m == 2:
        return _pair_crosses_sq(jac)
    if m == 3:
        return _triple_dets_sq(jac)
    cols = _subset_index(n, m)  # (m, C)
    sub = jnp.moveaxis(jac[:, cols], 2, 0)  # (C, m, m)
    return jnp.linalg.det(sub) ** 2
