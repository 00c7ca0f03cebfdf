"""Stage timers: the wall, CPU and compile seconds of each stage of a map (grid pass, refinement).

A first run of a map spends much of its time compiling (tracing, lowering and XLA's backend compile), and a
refined map most of it in the refinement; a result records both per stage so that a user sees where the
time went.  The compile seconds come from JAX's own duration events (:mod:`jax.monitoring`), summed over
every stage open when they fire; a program loaded from the persistent compile cache counts only its
tracing and lowering.

    with stages.timed("grid", curve.metadata):
        ...  # metadata gains grid_wall_time_s, grid_cpu_time_s, grid_compile_time_s
"""

from __future__ import annotations

import contextlib
import threading
import time

import jax.monitoring

# JAX's events for the three steps of a compile (jax/_src/dispatch.py); their names are a public contract
# of jax.monitoring listeners.
COMPILE_EVENTS = frozenset(
    {
        "/jax/core/compile/jaxpr_trace_duration",
        "/jax/core/compile/jaxpr_to_mlir_module_duration",
        "/jax/core/compile/backend_compile_duration",
    }
)

# Per thread, per open stage, [compile seconds so far]: JAX reports a compile in the thread that ran it, so a
# program compiled in a second thread (the optimizer beside a curve's grid pass) is not counted as the grid's.
_THREAD = threading.local()


def _open() -> list[list[float]]:
    if not hasattr(_THREAD, "stages"):
        _THREAD.stages = []
    return _THREAD.stages


def _on_duration(event: str, duration_secs: float, **_: str | int) -> None:
    if event in COMPILE_EVENTS:
        for seconds in _open():
            seconds[0] += duration_secs


jax.monitoring.register_event_duration_secs_listener(_on_duration)


@contextlib.contextmanager
def timed(stage: str, into: dict):
    """Time the block as ``stage``: ``into`` gains ``{stage}_wall_time_s``, ``_cpu_time_s``, ``_compile_time_s``.

    CPU seconds are this process's (all threads); compile seconds are those of the programs traced or
    compiled inside the block by this thread, included in its wall time.  Stages nest: an inner stage's compiles count
    in the outer one too.
    """
    compile_seconds = [0.0]
    opened = _open()
    opened.append(compile_seconds)
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        yield into
    finally:
        del opened[next(i for i, s in enumerate(opened) if s is compile_seconds)]  # by identity, not by value
        into[f"{stage}_wall_time_s"] = time.perf_counter() - wall
        into[f"{stage}_cpu_time_s"] = time.process_time() - cpu
        into[f"{stage}_compile_time_s"] = compile_seconds[0]


STAGES = ("grid", "refine")


def stage_line(metadata: dict) -> str | None:
    """The stage times of a result's metadata in one line, ``grid 3.1 s (compile 2.0 s), refine ...`` (and the
    seconds of the optimizer's compile in a second thread, when it ran there); None when it records none (a
    file written before stages were timed)."""
    parts = []
    for stage in STAGES:
        wall = metadata.get(f"{stage}_wall_time_s")
        if wall is None:
            continue
        compile_s = metadata.get(f"{stage}_compile_time_s")
        name = "refinement" if stage == "refine" else f"{stage} pass"
        extra = "" if compile_s is None else f" (compiling {float(compile_s):.1f} s)"
        parts.append(f"{name} {float(wall):.1f} s{extra}")
    ahead = metadata.get("refine_ahead_compile_time_s")
    if ahead is not None and parts:
        parts.append(f"optimizer compiled beside the grid pass {float(ahead):.1f} s")
    return ", ".join(parts) or None
