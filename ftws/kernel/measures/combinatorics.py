"""Failure sets and the 0/1 masks that pick, per failure set, the columns (pairs, triples) it keeps.

For k locked joints there are C(n, k) failure sets F, in ``itertools.combinations(range(n), k)``
order: the column order of every ``sigmas`` or ``margin`` array.  A sum over the kept columns of a
per-column term is one row of a mask matrix times the terms, so one matmul gives all sets at once.
"""

from __future__ import annotations

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np


@functools.cache
def failure_sets(n: int, k: int) -> tuple[tuple[int, ...], ...]:
    """All C(n, k) sets of k failed joints (0-based joint indices), in ``itertools.combinations`` order.

    This is the column order of :func:`reduced_sigmas` and of every ``sigmas``
    or ``margin`` array of a result::

        ftws.failure_sets(3, 2)  # ((0, 1), (0, 2), (1, 2))
    """
    return tuple(itertools.combinations(range(n), k))


@functools.cache
def keep_masks(n: int, k: int, size: int) -> np.ndarray:
    """The 0/1 matrix, shape (C(n, k), C(n, size)), whose entry (F, S) says that the subset S of columns
    (``size`` of them) survives the failure set F (shares no joint with it): both in
    ``itertools.combinations`` order.  Row F times per-subset terms is their sum over what F keeps."""
    sets = failure_sets(n, k)
    subsets = list(itertools.combinations(range(n), size))
    mask = np.zeros((len(sets), len(subsets)))
    for i, failed in enumerate(sets):
        locked = set(failed)
        for j, sub in enumerate(subsets):
            mask[i, j] = not locked.intersection(sub)
    return mask


def _subset_index(n: int, size: int):
    return np.asarray(list(itertools.combinations(range(n), size)), dtype=np.int32).T


def _kept(n, failed):
    return [c for c in range(n) if c not in failed]


def _masked(mask, terms):
    return jnp.asarray(mask, terms.dtype) @ terms


def _masked_sum(mask, terms):
    """(C, *batch): row c of the 0/1 mask (C, T) picks which of the T terms to add.

    A matmul, on purpose: XLA never duplicates a dot into its consumers, so
    the sums are computed once and kept, where elementwise sums would be
    recomputed inside every fusion of the eigen-solver that reads them (1.7x
    slower for the 7-DOF arm).  HIGHEST precision: no reduced-precision
    matmul (TF32 on GPUs).  The masked-out terms add exact zeros.
    """
    assert mask.shape[1] == len(terms), (mask.shape, len(terms))
    stacked = jnp.stack(jnp.broadcast_arrays(*terms))
    return jnp.tensordot(jnp.asarray(mask, stacked.dtype), stacked, axes=1, precision=jax.lax.Precision.HIGHEST)


def failure_label(failed) -> str:
    """A failure set as the summaries print it, with 1-based joint numbers: F = {1, 3}."""
    return "F = {" + ", ".join(str(j + 1) for j in failed) + "}"
