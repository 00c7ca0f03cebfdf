"""The streaming engine: every grid map is a fold of grid chunks into a small per-bin carry.

A map supplies only two things:

* a **kernel** ``kernel(replicated, chunk, **statics) -> {name: Contribution}``: it evaluates one
  chunk of configurations (:class:`Chunk` builds their joint values) and says, per carry entry,
  what each point contributes: its ``values``, the flat ``bins`` they fall in, and a ``payload``
  function giving what to keep with a winner (usually the configuration itself,
  ``chunk.points_at``).  ``replicated`` (the robot, lengths, ...) is traced, so a new arm of the
  same structure reuses the compiled step; ``statics`` are hashable and part of the compile key.
* a **carry spec** ``{name: Max | Min | Or}``: per bin, the largest (smallest) value with its
  payload, or whether any point hit the bin (cell occupancy).

The engine does the rest: chunk numbering, the pipelined fold, the progress bar, every local device
and every ``jax.distributed`` process, and the final merge.  Memory stays flat: a chunk lives only
while it is folded, the grid is never materialized.

**Chunks.**  A chunk is ``chunk_size`` consecutive points of a :class:`~ftws.kernel.grid.JointGrid`
(last joint fastest), or with ``blocks=True`` a block of the grid (:meth:`JointGrid.layout`: whole
rows of the inner joints, so a kernel written on broadcastable per-joint arrays pays for a joint's
terms once per value).  Chunk c holds the points c P .. c P + P - 1 (P points a chunk); the engine
masks the points past the grid's end, so kernels never see a partial chunk.

**Pipelining.**  Step j of the loop evaluates chunk j and folds the scatters (contributions with
``bins``) of chunk j - 1, which reach it through the loop state.  Evaluated and folded in one
step, XLA fuses the kernel into the scatter of the fold and then runs the whole kernel serially,
point by point, inside the scatter's loop.  The payload of a scatter's winner is computed at fold
time by calling the kernel again on chunk j - 1 and using only its ``payload``: XLA drops the
rest of that second call as dead code.  (A payload the kernel computes anyway, given as an array,
travels with the values instead.)  Reductions (contributions without ``bins``) are folded in
the step that evaluates them: a reduction fused with the kernel is what one wants, and it spares
writing the chunk's values out to the loop state.

**Folds and ties.**  Per chunk, a bin's extreme value is found by a scatter-max (-min) over the
chunk, and its payload is that of the *first* point attaining it; across chunks, a strictly
better value replaces the carry, so an equal value keeps the earlier chunk.  Ties thus go to the
lowest global point index, which is the order of a one-chunk scan: the result does not depend on
the chunk size.  ``Or`` is an OR, which has no order at all.

**Devices and processes.**  The chunk numbers are split into one contiguous slab per process;
inside a process each local device takes consecutive runs of chunks, all devices stepping together
under ``jax.shard_map`` with the same per-device program as a one-device run.  Each worker's carry
also keeps the chunk number of each bin's winner.  At the end the carries are gathered
(``process_allgather`` across hosts) and merged on the host: per bin the best value wins, ties
going to the lowest chunk number, i.e. again the lowest point index; ``Or`` carries are OR-ed.  So
the result is bit-identical whatever the number of devices or processes.  On one machine every
local device is used (``ftws.kernel.devices`` makes one CPU device per core); on a cluster,
call ``jax.distributed.initialize`` in each process first, then every process runs the same script
and gets the same result.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ftws.kernel import measures
from ftws.kernel.grid import JointGrid
from ftws.kernel.progress import note, progress_bar

AXIS = "chunks"
# Work (points times ``cost``) per device per dispatched call: about one progress tick per few ms.
CALL_WORK = 1 << 22
# On an accelerator (GPU, TPU) a chunk is at least this many points, and a call this much work: a
# GPU needs ~1e6 independent points in flight to fill its cores and hides the per-step launch cost
# behind them, where a CPU core wants its chunk's intermediates to stay in cache (the default
# chunks of 2^14 .. 2^15 points are the best measured there).  Results do not depend on the chunk.
ACCELERATOR_CHUNK = 1 << 20
ACCELERATOR_CALL_WORK = 1 << 26
_NO_CHUNK = np.iinfo(np.int32).max  # the chunk number of a bin no point reached
_STEPS: dict = {}


# ------------------------------------------------------------ carry specs
@dataclasses.dataclass(frozen=True)
class Max:
    """Per bin of ``bins`` (a shape), the largest value (dtype ``dtype``) and the payload of its first point.

    ``payload`` is the payload's shape per bin (``(n,)`` for a configuration), or None for none.
    Bins no point reaches hold -inf (and a zero payload).
    """

    bins: tuple[int, ...]
    dtype: object
    payload: tuple[int, ...] | None = None

    op = "max"


@dataclasses.dataclass(frozen=True)
class Min:
    """As :class:`Max`, the smallest value per bin; bins no point reaches hold +inf."""

    bins: tuple[int, ...]
    dtype: object
    payload: tuple[int, ...] | None = None

    op = "min"


@dataclasses.dataclass(frozen=True)
class Or:
    """Per bin of ``bins``, whether any point fell in it (and had a true value, if it gave values)."""

    bins: tuple[int, ...]

    op = "or"


class Contribution(NamedTuple):
    """What one chunk's points give to one carry entry.

    ``values`` and ``bins`` have the chunk's point shape (``chunk.shape``) followed by any extra
    axes (several values per point); ``bins`` are flat indices into the entry's bins (those out of
    range are dropped).  With ``bins`` None, every point contributes to every bin: ``values`` is
    ``chunk.shape + entry.bins``.  ``payload(point)`` maps flat point indices within the chunk (an
    int32 array) to the payloads of those points, shape ``point.shape + entry.payload``; or
    ``payload`` is an array ``chunk.shape + entry.payload``, every point's payload, for what the
    kernel computed anyway (kept with the values, not recomputed at fold time).  ``Or`` takes
    ``values`` None for "every point counts".
    """

    values: jax.Array | None = None
    bins: jax.Array | None = None
    payload: Callable | jax.Array | None = None


class Extreme(NamedTuple):
    """A :class:`Max` or :class:`Min` entry after the scan: ``value`` (bins), ``payload`` (bins + payload)."""

    value: np.ndarray
    payload: np.ndarray | None


# ------------------------------------------------------------ chunks
@dataclasses.dataclass(frozen=True)
class Layout:
    """How a grid is cut into chunks: ``rows`` settings of the outer joints times ``inner_size`` of the inner ones.

    A flat layout (``blocks`` False) has no inner joints: a chunk is ``rows`` consecutive points.
    """

    grid: JointGrid
    blocks: bool
    inner_axes: int
    rows: int
    inner_size: int

    @classmethod
    def of(cls, grid: JointGrid, chunk_size: int, blocks: bool) -> Layout:
        if blocks:
            return cls(grid, True, *grid.layout(chunk_size))
        return cls(grid, False, 0, int(min(chunk_size, grid.size)), 1)

    @property
    def points(self) -> int:
        return self.rows * self.inner_size

    @property
    def shape(self) -> tuple[int, ...]:
        return (self.rows, self.inner_size) if self.blocks else (self.rows,)

    @property
    def chunks(self) -> int:
        return math.ceil(self.grid.size / self.points)


@dataclasses.dataclass(frozen=True)
class Chunk:
    """One chunk as a kernel sees it (inside compiled code).

    ``digits`` are the grid digits of the first point of the call's first chunk, ``row`` this
    chunk's first row counted from there (int32), ``number`` its global chunk number.
    """

    layout: Layout
    digits: jax.Array
    row: jax.Array
    number: jax.Array

    @property
    def grid(self) -> JointGrid:
        return self.layout.grid

    @property
    def shape(self) -> tuple[int, ...]:
        """The point shape: (rows, inner_size) for a block, (points,) for a flat chunk."""
        return self.layout.shape

    def _row_offsets(self):
        return self.row + jnp.arange(self.layout.rows, dtype=jnp.int32)

    def _outer_digits(self):
        return self.digits[: len(self.grid.resolution) - self.layout.inner_axes]

    def block(self, dtype) -> list:
        """The n joint values, each broadcastable to ``shape`` (a block: outer joints (rows, 1), inner (1, inner))."""
        values, _ = self.grid.block_values(self._outer_digits(), self._row_offsets(), self.layout.inner_axes, dtype)
        if not self.layout.blocks:
            values = [v[:, 0] if jnp.ndim(v) == 2 else v for v in values]
        return values

    def points(self, dtype):
        """Configurations (*shape, n)."""
        if not self.layout.blocks:
            return self.grid.points(self.digits, self.layout.rows, dtype, offset=self.row)
        return jnp.stack([jnp.broadcast_to(v, self.shape) for v in self.block(dtype)], axis=-1)

    def points_at(self, point, dtype):
        """Configurations (*point.shape, n) of the points with flat indices ``point`` in this chunk."""
        point = jnp.clip(point, 0, self.layout.points - 1)
        return self.grid.block_angles(self._outer_digits(), self._row_offsets(), point, self.layout.inner_axes, dtype)


# ------------------------------------------------------------ the folds
def _initial(spec):
    size = math.prod(spec.bins)
    if spec.op == "or":
        return np.zeros(size, bool)
    fill = -np.inf if spec.op == "max" else np.inf
    payload = None if spec.payload is None else np.zeros((size,) + tuple(spec.payload), spec.dtype)
    return (np.full(size, fill, spec.dtype), payload, np.full(size, _NO_CHUNK, np.int32))


def _fold(spec, carry, values, bins, valid, payload, number):
    """Fold one chunk's contribution into one carry entry (flat bins)."""
    size = math.prod(spec.bins)
    point_axes = valid.ndim
    if spec.op == "or":
        hit = jnp.broadcast_to(jnp.expand_dims(valid, tuple(range(point_axes, bins.ndim))), bins.shape)
        if values is not None:
            hit = hit & values
        return carry.at[jnp.where(hit, bins, size).ravel()].set(True, mode="drop")

    best, best_payload, best_chunk = carry
    is_max = spec.op == "max"
    fill = -jnp.inf if is_max else jnp.inf
    n_points = valid.size
    if bins is None:
        # Every point reaches every bin: a reduction over the points, first point on ties.
        values = values.reshape((n_points, size))
        values = jnp.where(valid.reshape(n_points, 1), values, fill)
        chunk_best = jnp.max(values, axis=0) if is_max else jnp.min(values, axis=0)
        point = jnp.argmax(values, axis=0) if is_max else jnp.argmin(values, axis=0)
    else:
        mask = jnp.broadcast_to(jnp.expand_dims(valid, tuple(range(point_axes, values.ndim))), values.shape)
        values = jnp.where(mask, values, fill)
        empty = jnp.full((size,), fill, values.dtype)
        chunk_best = empty.at[bins].max(values, mode="drop") if is_max else empty.at[bins].min(values, mode="drop")
        local = jnp.arange(values.size, dtype=jnp.int32).reshape(values.shape)
        is_best = mask & (values == jnp.take(chunk_best, bins, mode="clip"))
        first = (
            jnp.full((size,), values.size, jnp.int32).at[bins].min(jnp.where(is_best, local, values.size), mode="drop")
        )
        point = first // (values.size // n_points)  # several values per point: the point's index
    better = chunk_best > best if is_max else chunk_best < best
    if best_payload is not None:
        chunk_payload = payload(point.astype(jnp.int32))
        best_payload = jnp.where(better.reshape((size,) + (1,) * (best_payload.ndim - 1)), chunk_payload, best_payload)
    return jnp.where(better, chunk_best, best), best_payload, jnp.where(better, number, best_chunk)


def best_per_bin(best, order, *payload, op: str = "max"):
    """Merge stacked per-worker carries (W, B, ...): per bin the largest (``op`` "min": smallest)
    ``best``, ties to the smallest ``order`` (the chunk number).  Returns ``best`` (B,) and each
    payload (B, ...) of the winner."""
    best, order = np.asarray(best), np.asarray(order)
    # lexsort: last key first, so this sorts by best (descending for max), then order ascending.
    winner = np.lexsort((order, -best if op == "max" else best), axis=0)[0]  # (B,)
    bins = np.arange(best.shape[1])
    return (best[winner, bins],) + tuple(np.asarray(p)[winner, bins] for p in payload)


def _merge(spec, stacked):
    if spec.op == "or":
        return stacked.any(axis=0).reshape(spec.bins)
    best, payload, chunk = stacked
    if payload is None:
        (value,) = best_per_bin(best, chunk, op=spec.op)
        return Extreme(value.reshape(spec.bins), None)
    value, payload = best_per_bin(best, chunk, payload, op=spec.op)
    return Extreme(value.reshape(spec.bins), payload.reshape(tuple(spec.bins) + tuple(spec.payload)))


def _taken(payloads, layout: Layout):
    """The payload function of per-point payloads (*chunk.shape, *payload): those at flat point indices."""
    flat = payloads.reshape((layout.points,) + payloads.shape[len(layout.shape) :])
    return lambda point: jnp.take(flat, point, axis=0, mode="clip")


# ------------------------------------------------------------ one device's step
def _device_step(replicated, digits, first, end, carry, *, kernel, statics, folds, layout, chunks):
    """Fold chunks first .. first + chunks - 1 (those below ``end``) into one device's carry."""
    statics = dict(statics)
    n_chunks, last_valid = layout.chunks, layout.grid.size - (layout.chunks - 1) * layout.points

    def chunk_at(j):
        return Chunk(layout, digits, j * layout.rows, first + j)

    def valid_points(chunk):
        # Points past the grid's end (in its last chunk) or past this worker's slab are masked here.
        count = jnp.where(chunk.number < n_chunks - 1, layout.points, last_valid)
        count = jnp.where(chunk.number < end, count, 0)
        return (jnp.arange(layout.points, dtype=jnp.int32) < count).reshape(layout.shape)

    def evaluate(j, carry):
        """Evaluate chunk j: fold its reductions now, return its scatters for the next step."""
        chunk = chunk_at(j)
        out = kernel(replicated, chunk, **statics)
        if set(out) != set(folds):
            raise ValueError(f"the kernel gives {sorted(out)}, the carry spec has {sorted(folds)}")
        carry = dict(carry)
        deferred = {}
        for name, c in out.items():
            if c.bins is None:  # a reduction over the points: fused with the kernel, as it should be
                payload = c.payload if c.payload is None or callable(c.payload) else _taken(c.payload, layout)
                carry[name] = _fold(
                    folds[name], carry[name], c.values, None, valid_points(chunk), payload, chunk.number
                )
            else:
                deferred[name] = (c.values, c.bins, None if callable(c.payload) else c.payload)
        return carry, deferred

    def fold(j, carry, deferred):
        """Fold chunk j's scatters (evaluated in the step before)."""
        if not deferred:
            return carry
        chunk = chunk_at(j)
        # Called again only for its payload functions: XLA drops its values as dead code.
        wanted = any(
            getattr(folds[name], "payload", None) is not None and kept is None
            for name, (_, _, kept) in deferred.items()
        )
        again = kernel(replicated, chunk, **statics) if wanted else {}
        carry = dict(carry)
        for name, (values, bins, kept) in deferred.items():
            payload = getattr(again.get(name), "payload", None) if kept is None else _taken(kept, layout)
            carry[name] = _fold(folds[name], carry[name], values, bins, valid_points(chunk), payload, chunk.number)
        return carry

    def step(j, state):
        carry, deferred = state
        return evaluate(j, fold(j - 1, carry, deferred))

    carry, last = jax.lax.fori_loop(1, chunks, step, evaluate(0, carry))
    return fold(chunks - 1, carry, last)


def _sharded_step(kernel, statics, folds, layout, chunks, devices, name):
    """jit(shard_map(one device's step)) over a 1-D mesh of ``devices``, cached per structure."""
    key = (kernel, statics, folds, layout, chunks, devices, name)
    if key not in _STEPS:
        mesh = Mesh(np.asarray(devices), (AXIS,))
        spec = PartitionSpec(AXIS)

        def per_device(replicated, *args):
            measures.traced(name)
            digits, first, end, carry = jax.tree_util.tree_map(lambda x: x[0], args)
            out = _device_step(
                replicated,
                digits,
                first,
                end,
                carry,
                kernel=kernel,
                statics=statics,
                folds=dict(folds),
                layout=layout,
                chunks=chunks,
            )
            return jax.tree_util.tree_map(lambda x: x[None], out)

        mapped = jax.shard_map(per_device, mesh=mesh, in_specs=(PartitionSpec(),) + (spec,) * 4, out_specs=spec)
        _STEPS[key] = (jax.jit(mapped, donate_argnums=(4,)), mesh)
    return _STEPS[key]


def chunk_size_for(requested: int, platform: str, cpu_limit: int | None = None) -> int:
    """The chunk size a scan uses on ``platform`` ("cpu", "gpu", "cuda", "rocm", "tpu", ...) when the
    map asks for ``requested``: at least :data:`ACCELERATOR_CHUNK` off CPU; on CPU as asked, but at
    most ``cpu_limit`` (the kernel's own ceiling, see :func:`ftws.kernel.measures.cpu_chunk_limit`)."""
    requested = int(requested)
    if platform != "cpu":
        return max(requested, ACCELERATOR_CHUNK)
    return requested if cpu_limit is None else min(requested, int(cpu_limit))


def chunk_size_used(requested: int, cpu_chunk: int | None = None) -> int:
    """The chunk size :func:`scan` uses here for ``requested`` (and the kernel's ``cpu_chunk``): for result files."""
    return chunk_size_for(requested, jax.local_devices()[0].platform, cpu_chunk)


def call_work_for(platform: str) -> int:
    """Work (points times cost) per device per dispatched call on ``platform``."""
    return CALL_WORK if platform == "cpu" else ACCELERATOR_CALL_WORK


def scan_devices(platform_devices, lapack: bool):
    """The local devices a scan runs on: all of them, except that a LAPACK kernel on CPU gets one.

    The one-device rule is a workaround for XLA's CPU runtime only (see :func:`scan`); GPUs and
    TPUs run their own solvers and keep every device.
    """
    devices = tuple(platform_devices)
    if lapack and devices[0].platform == "cpu":
        return devices[:1]
    return devices


def process_slab(n_chunks: int, processes: int | None = None, index: int | None = None) -> tuple[int, int]:
    """The contiguous range [lo, hi) of chunk numbers this process scans."""
    processes = jax.process_count() if processes is None else processes
    index = jax.process_index() if index is None else index
    per = math.ceil(n_chunks / processes)
    return min(index * per, n_chunks), min((index + 1) * per, n_chunks)


def describe() -> dict:
    """Where a scan runs: for result files."""
    return {"processes": jax.process_count(), "local_devices": len(jax.local_devices()), "devices": len(jax.devices())}


# ------------------------------------------------------------ the scan
def scan(
    kernel,
    folds: dict,
    grid: JointGrid,
    chunk_size: int,
    replicated,
    *,
    statics: dict | None = None,
    blocks: bool = False,
    cost: int = 1,
    progress: bool = False,
    desc: str = "grid",
    name: str | None = None,
    lapack: bool = False,
    cpu_chunk: int | None = None,
) -> dict:
    """Stream ``grid`` through ``kernel`` and fold it into the carry spec ``folds`` (module doc).

    Chunks of ``chunk_size`` points (``blocks``: blocks of at most that many); ``cost`` is the
    relative work per point, which sizes the dispatched calls.  ``name`` is the key of the
    compiled step in ``measures.counting()`` (default: the kernel's name).  Returns per carry entry an
    :class:`Extreme` (``Max``/``Min``) or a bool array (``Or``), shaped by its bins, the same on
    every process.  Call it inside the map's ``measures.precision``.

    ``chunk_size`` is as asked on CPU, capped at ``cpu_chunk`` when the kernel gives one; on an
    accelerator at least :data:`ACCELERATOR_CHUNK` (:func:`chunk_size_for`).  Neither changes a result.

    ``lapack``: the kernel calls LAPACK (a batched SVD; no built-in kernel does any more, see
    ``measures.uses_lapack``).  XLA's CPU runtime can deadlock running such calls on several CPU
    devices of one process at once (seen with JAX 0.10.2: two CPU devices, a loop over batches of
    ~40k 6 x 6 SVDs never returns), so such a scan runs on one CPU device per process (on CPU only;
    processes still split the grid).
    """
    static_items = tuple(sorted((statics or {}).items()))
    replicated = measures.structure_only(replicated)  # another arm of the same structure reuses the step
    folds_key = tuple(folds.items())
    name = kernel.__name__ if name is None else name
    devices = scan_devices(jax.local_devices(), lapack)
    platform = devices[0].platform
    layout = Layout.of(grid, chunk_size_for(chunk_size, platform, cpu_chunk), blocks)
    n_chunks = layout.chunks
    if n_chunks >= 2**31:
        raise ValueError(f"a grid of {n_chunks} chunks is too many; use a larger chunk_size")
    n_dev = len(devices)
    lo, hi = process_slab(n_chunks)
    per_call = max(1, min(math.ceil(max(hi - lo, 1) / n_dev), call_work_for(platform) // max(layout.points * cost, 1)))
    key = (kernel, static_items, folds_key, layout, per_call, devices, name)
    if key not in _STEPS:
        note(f"{desc}: compiling the grid step (once per arm structure and grid layout in a process)", progress)
    step, mesh = _sharded_step(kernel, static_items, folds_key, layout, per_call, devices, name)
    sharding = NamedSharding(mesh, PartitionSpec(AXIS))
    carry = {key: _initial(spec) for key, spec in folds.items()}
    carry = jax.device_put(
        jax.tree_util.tree_map(lambda x: np.broadcast_to(x, (n_dev,) + np.shape(x)), carry), sharding
    )
    with progress_bar(n_chunks, progress, desc) as bar:
        for start in range(lo, hi, n_dev * per_call):
            firsts = [start + d * per_call for d in range(n_dev)]
            digits = np.stack([grid.digits(f * layout.points) for f in firsts])
            args = jax.device_put([digits, np.asarray(firsts, np.int32), np.full(n_dev, hi, np.int32)], sharding)
            carry = step(replicated, *args, carry)
            bar.update(min(n_dev * per_call, hi - start))
    stacked = jax.tree_util.tree_map(np.asarray, carry)
    if jax.process_count() > 1:
        gathered = multihost_utils.process_allgather(stacked)
        stacked = jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[2:]), gathered)
    return {key: _merge(spec, stacked[key]) for key, spec in folds.items()}
