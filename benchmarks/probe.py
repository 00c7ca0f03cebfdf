"""One end-to-end max_k_curve in a fresh process: its rate and the process's peak memory.

    python -m benchmarks.probe CASE RESOLUTION [--dtype float32] [--chunk N]

``--chunk`` is the chunk size used, also above the full-pose kernel's CPU ceiling.

prints one JSON line.  Run with FTWS_CPU_DEVICES=N to split the grid over N CPU
devices (by default ftws makes one per core).  Peak memory is the resident-set
high-water mark (``getrusage``), once after a tiny grid of the same robot
(imports, JIT, buffers: the floor) and once after the measured grid.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import cores  # noqa: E402

cores.restore()  # started by the pinned suite: its one-core pin is not this probe's (several devices, wall seconds)

import numpy as np  # noqa: E402


def max_rss_mib() -> float:
    """This process's resident-set high-water mark.  On Linux from /proc (VmHWM): getrusage's
    ru_maxrss survives exec, so a probe started by a large benchmark process reported that
    process's peak (2.4 GB) as its own."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    # Linux reports kilobytes, macOS bytes.
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / (1024 if sys.platform != "darwin" else 1024 * 1024)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("case")
    parser.add_argument("resolution", type=int)
    parser.add_argument("--dtype", default="float32")
    parser.add_argument("--chunk", type=int, default=None)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)

    import jax

    import ftws
    from benchmarks.cases import CURVES
    from ftws.kernel.measures import policy

    case = next(c for c in CURVES if c.name == args.case)
    dtype = np.dtype(args.dtype)
    kwargs = dict(bins=400, dtype=dtype, progress=False)
    if args.chunk:
        kwargs["chunk_size"] = args.chunk
        # The lever measures the chunk asked for: lift the m >= 4 kernel's CPU ceiling above it.
        policy.CPU_CHUNK_GRAM = max(policy.CPU_CHUNK_GRAM, args.chunk)
    ftws.max_k_curve(case.robot, case.failures, resolution=4, **kwargs)
    floor = max_rss_mib()
    times = []
    for _ in range(args.repeats):  # the first run compiles this grid's step
        start = time.perf_counter()
        curve = ftws.max_k_curve(case.robot, case.failures, resolution=args.resolution, **kwargs)
        times.append(time.perf_counter() - start)
    out = {
        "case": case.name,
        "resolution": args.resolution,
        "points": curve.grid.size,
        "dtype": dtype.name,
        "chunk_size": curve.metadata["chunk_size"],
        "devices": len(jax.devices()),
        "first_run_s": times[0],
        "seconds": min(times[1:] or times),
        "configs_per_s": curve.grid.size / min(times[1:] or times),
        "rss_floor_mib": floor,
        "rss_peak_mib": max_rss_mib(),
    }
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
