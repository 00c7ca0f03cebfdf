"""Streaming a grid over every JAX device, and over hosts (``jax.distributed``).

A grid scan is a fold of fixed-size chunks into a small per-bin carry.  The
chunks are numbered; each process takes one contiguous slab of them, and
inside a process each local device takes consecutive runs of
``chunks_per_call`` chunks, all devices stepping together under
``jax.shard_map`` with the same per-device program as a one-device run.
At the end the per-device carries are gathered (``process_allgather``
across hosts, a collective) and reduced on the host: per bin the largest
value wins, ties going to the lowest chunk number, which is exactly the
order a single device visits them in (within a chunk ties already go to
the first point).  So the result is bit-identical to a one-device scan
whatever the number of devices or hosts.

On one machine all local devices are used (``XLA_FLAGS=
--xla_force_host_platform_device_count=N`` makes N CPU devices).  On a
cluster, call ``jax.distributed.initialize`` in each process first (one
process per host); every process then runs the same script and gets the
same result.
"""

from __future__ import annotations

import math

import jax
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, PartitionSpec

AXIS = "chunks"
CALL_POINTS = 1 << 22  # points per device per dispatched call: ~1 progress tick / few ms of work
_STEPS: dict = {}


def process_slab(n_chunks: int, processes: int | None = None, index: int | None = None) -> tuple[int, int]:
    """The contiguous range [lo, hi) of chunk numbers this process scans."""
    processes = jax.process_count() if processes is None else processes
    index = jax.process_index() if index is None else index
    per = math.ceil(n_chunks / processes)
    return min(index * per, n_chunks), min((index + 1) * per, n_chunks)


def describe() -> dict:
    """Where a scan runs: for result files."""
    return {"processes": jax.process_count(), "local_devices": len(jax.local_devices()), "devices": len(jax.devices())}


def _sharded_step(body, statics: dict, devices: tuple, n_args: int):
    """jit(shard_map(body)) over a 1-D mesh of ``devices``, cached.

    ``body(replicated, per_device..., carry, **statics)``: the first argument
    is replicated, the next ``n_args`` and the carry (a tuple) get a leading
    device axis, which the body sees removed.
    """
    key = (body, tuple(sorted(statics.items())), devices, n_args)
    if key not in _STEPS:
        mesh = Mesh(np.asarray(devices), (AXIS,))
        spec = PartitionSpec(AXIS)

        def per_device(replicated, *args):
            *local, carry = jax.tree_util.tree_map(lambda x: x[0], args)
            out = body(replicated, *local, carry, **statics)
            return jax.tree_util.tree_map(lambda x: x[None], out)

        mapped = jax.shard_map(
            per_device, mesh=mesh, in_specs=(PartitionSpec(),) + (spec,) * (n_args + 1), out_specs=spec
        )
        _STEPS[key] = (jax.jit(mapped, donate_argnums=(n_args + 1,)), mesh)
    return _STEPS[key]


def scan_chunks(body, statics: dict, replicated, carry, n_chunks: int, chunk_points: int, chunk_args, *, progress=None):
    """Fold chunks 0 .. n_chunks - 1 of this process's slab into per-device carries.

    ``body(replicated, first_chunk, end_chunk, *chunk_args(first), carry,
    chunks=J, **statics)`` folds chunks first .. first + J - 1 (those >= end
    are to be ignored) into ``carry``; ``chunk_args(first)`` gives the
    per-call inputs of a run that starts at chunk ``first`` (numpy arrays).
    Returns the carries of every device of every process, stacked on a
    leading axis (numpy), in chunk order of their slabs.
    """
    if n_chunks >= 2**31:
        raise ValueError(f"a grid of {n_chunks} chunks is too many; use a larger chunk_size")
    devices = tuple(jax.local_devices())
    n_dev = len(devices)
    lo, hi = process_slab(n_chunks)
    per_call = max(1, min(math.ceil(max(hi - lo, 1) / n_dev), CALL_POINTS // max(chunk_points, 1)))
    n_args = 2 + len(chunk_args(0))
    step, mesh = _sharded_step(body, dict(statics, chunks=per_call), devices, n_args)
    sharding = jax.sharding.NamedSharding(mesh, PartitionSpec(AXIS))
    carry = jax.device_put(
        jax.tree_util.tree_map(lambda x: np.broadcast_to(x, (n_dev,) + np.shape(x)), carry), sharding
    )
    for start in range(lo, hi, n_dev * per_call):
        firsts = [start + d * per_call for d in range(n_dev)]
        bounds = [np.asarray(firsts, np.int32), np.full(n_dev, hi, np.int32)]
        extra = [np.stack(xs) for xs in zip(*(chunk_args(f) for f in firsts))]
        args = jax.device_put(bounds + extra, sharding)
        carry = step(replicated, *args, carry)
        if progress is not None:
            progress.update(min(n_dev * per_call, hi - start))
    local = jax.tree_util.tree_map(np.asarray, carry)
    if jax.process_count() == 1:
        return local

    gathered = multihost_utils.process_allgather(local)
    return jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[2:]), gathered)


def best_per_bin(best, order, *payload):
    """Reduce stacked per-worker carries (W, B, ...): per bin the largest ``best``, ties to the smallest ``order``.

    Returns ``best`` (B,) and each payload (B, ...) of the winner.
    """
    best, order = np.asarray(best), np.asarray(order)
    # lexsort: last key first, so this sorts by best descending, then order ascending.
    winner = np.lexsort((order, -best), axis=0)[0]  # (B,)
    bins = np.arange(best.shape[1])
    return (best[winner, bins],) + tuple(np.asarray(p)[winner, bins] for p in payload)
