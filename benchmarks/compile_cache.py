"""Compile time with JAX's persistent compilation cache: a cold first process against a second one.

    python -m benchmarks.compile_cache [--quick]

Each case runs in two fresh processes that share one empty cache folder (``FTWS_COMPILE_CACHE``).
In each, the first call of ``max_k_curve`` compiles and computes, an identical second call only
computes; their difference is the compile (or cache load) time.  The baseline is the first process
(nothing cached); the ratio is second / first, and the target is at most 0.25.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile

import jax
import numpy as np

import ftws

CASES = {
    # name: (robot expression, failures, resolution, quick resolution)
    "7-DOF position k=1": ("cases.DH7_POSITION", 1, 12, 6),
    "7-DOF full k=1": ("cases.DH7_FULL", 1, 10, 5),
    "planar 4R k=2": ("ftws.catalog['bg2014-4r-1'].robot", 2, 64, 16),
}

CHILD = """
import json, sys, time
import ftws
from benchmarks import cases
robot, failures, resolution = {robot}, {failures}, {resolution}
times = []
for _ in range(2):
    start = time.perf_counter()
    ftws.max_k_curve(robot, failures=failures, resolution=resolution, bins=50, progress=False)
    times.append(time.perf_counter() - start)
print(json.dumps({{"first_call": times[0], "second_call": times[1]}}))
"""


def run_case(robot: str, failures: int, resolution: int, cache: str) -> dict:
    env = dict(os.environ, FTWS_COMPILE_CACHE=cache, FTWS_CPU_DEVICES="1")
    code = CHILD.format(robot=robot, failures=failures, resolution=resolution)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    times = json.loads(out.stdout.strip().splitlines()[-1])
    times["compile"] = max(times["first_call"] - times["second_call"], 0.0)
    return times


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small grids (compile time is the same)")
    args = parser.parse_args(argv)
    print(f"{platform.processor() or platform.machine()} x{os.cpu_count()}, {platform.platform()}")
    print(f"ftws {ftws.__version__}, jax {jax.__version__}, numpy {np.__version__}, python {platform.python_version()}")
    rows = []
    print(f"{'case':<22} {'cold process: compile s':>24} {'second process: load s':>23} {'ratio':>7}")
    for name, (robot, failures, resolution, quick) in CASES.items():
        with tempfile.TemporaryDirectory(prefix="ftws-jax-cache-") as cache:
            cold = run_case(robot, failures, quick if args.quick else resolution, cache)
            warm = run_case(robot, failures, quick if args.quick else resolution, cache)
        ratio = warm["compile"] / cold["compile"] if cold["compile"] > 0 else float("nan")
        rows.append(
            {"case": name, "cold_compile_s": cold["compile"], "warm_compile_s": warm["compile"], "ratio": ratio}
        )
        print(f"{name:<22} {cold['compile']:>24.2f} {warm['compile']:>23.2f} {ratio:>7.2f}")
    return rows


if __name__ == "__main__":
    main()
