"""Keeping XLA from recomputing a shared value inside each of its consumers.

XLA fuses elementwise producers into their consumers, and where a value has many consumers it
duplicates the producer into each of them.  For the kernels here that is ruinous: the 42 entries of a
6 x 7 Jacobian each became a fusion that recomputed the whole forward kinematics from q, and each entry
of a Jacobi rotation recomputed the rotations before it.  ``jax.lax.optimization_barrier`` does not
prevent it on CPU: XLA's CPU compiler removes the barriers before it fuses (checked on jax 0.10).

A while loop does: XLA cannot fuse across one, so what the loop returns is computed once and kept in
memory.  :func:`computed_once` evaluates a function in a loop of one trip whose count XLA cannot
determine at compile time (a loop of a known single trip is inlined again).  Measured on the 7-DOF
full-pose kernel (one CPU core, 1024 configurations): the kinematics computed once took the kernel
from 4.8 to 2.6 us per configuration.

The same code runs on every backend.  On a GPU, XLA may read a loop's condition back to the host on
each trip: one small transfer per stage and chunk, noise at accelerator chunk sizes (2^15 points and
more); not measured here, for want of a GPU.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp


def computed_once(fn, *args):
    """``fn(*args)``, computed on its own and kept in memory, not fused into (and recomputed in) its consumers.

    ``args`` are arrays (or pytrees of arrays); the result is ``fn(*args)`` exactly.  The loop runs
    once; its trip count is ``1 + isnan(first entry)`` (two trips, same result, for a NaN), which XLA
    cannot constant-fold.
    """
    leaves = [jnp.asarray(x) for x in jax.tree_util.tree_leaves(args) if jnp.size(x)]
    if not leaves:
        return fn(*args)
    # Any NaN among the first entries: False, but XLA cannot know it.  Derived from every argument,
    # so that inside shard_map the loop's start has the arguments' (varying) type.
    nan = functools.reduce(jnp.logical_or, [jnp.ravel(x)[0] != jnp.ravel(x)[0] for x in leaves])
    trips = 1 + nan.astype(jnp.int32)
    shapes = jax.eval_shape(fn, *args)
    start = jax.tree_util.tree_map(lambda s: jnp.broadcast_to(nan.astype(s.dtype), s.shape), shapes)

    def body(state):
        trip, _ = state
        return trip + 1, fn(*args)

    return jax.lax.while_loop(lambda state: state[0] < trips, body, (nan.astype(jnp.int32) * 0, start))[1]
