"""Per core means on one core: the benchmark processes that compare ftws with one-core numpy pin
themselves to one CPU before JAX starts its CPU client.

XLA runs one CPU device's program on its whole intra-op thread pool, one thread per core the process
may use, so a one-device ftws process on the 2-core machine spread its thunks over both cores: the
chunk's arrays went back and forth between the two cores' L2 caches and the threads waited on each
other, and that run spent more CPU seconds than either a process on one core or two devices on two
cores (7-DOF full-pose curve, 262,144 points, float32, 2026-12-21, CPU seconds of three calls in each
of two fresh processes: one device unpinned 0.53 to 0.85, the same pinned to one core 0.40 to 0.54,
two devices 0.43 to 0.58).  numpy's batched SVD runs on one thread either way.  A user on one core
sees the pinned figure; one on several cores gets a device per core (the devices section).  The
fresh-process probes that time several devices or wall seconds get the caller's cores back
(:func:`restore`).  Where the platform has no CPU affinity (macOS), nothing is pinned.
"""

from __future__ import annotations

import os

ENV = "FTWS_BENCH_CORES"  # the cores the benchmark was started with, for the probes it starts


def pin_to_one_core() -> None:
    """Run this process on the first core it may use (call before JAX's first computation: its CPU client
    sizes its thread pool by the cores allowed then)."""
    if not hasattr(os, "sched_setaffinity"):
        return
    cores = sorted(os.sched_getaffinity(0))
    os.environ.setdefault(ENV, ",".join(map(str, cores)))
    os.sched_setaffinity(0, {cores[0]})


def restore() -> None:
    """Give this process the cores the benchmark was started with, if a pinned benchmark started it."""
    spec = os.environ.get(ENV)
    if spec and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {int(c) for c in spec.split(",")})
