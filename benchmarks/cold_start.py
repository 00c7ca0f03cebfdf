"""Cold start: a first refined curve per stage (grid pass, refinement), compile and run, in a fresh process.

    python -m benchmarks.cold_start [--quick] [--case NAME ...]

``--quick``: the UR5 position case only, on a 4-point-per-joint grid and 40 bins: the refinement compiles
the same programs as at the default grid and bins (its queue and evaluation chunks have fixed shapes), so
its compile is the default's, and it refines about a tenth of the starts.

Each case runs in a new process with the persistent compile cache off (``FTWS_COMPILE_CACHE=0``), as a
new user's first run on a new machine, in a notebook on a cluster node or in CI: ``max_k_curve`` with
``refine=True`` (the CLI's default) at the default grid (``--quick``: a small one), then the same for a
second arm of the same structure (the first scaled by 1.1, ``arm.scaled(1.1)``: every length and the
full-pose ``length_scale``, all data), which must compile nothing.  Per stage it prints the wall, CPU and
compile seconds the result records (``metadata``, see :mod:`ftws.kernel.stages`), and the seconds the
optimizer spent compiling in its own thread beside the grid pass (``refine_ahead_*``).  There is no numpy
baseline: numpy compiles nothing, and the numpy rates of the grid kernels are in ``python -m benchmarks``.
On a loaded machine read the CPU seconds: the wall seconds include waiting for a core.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import subprocess
import sys

import jax
import numpy as np

import ftws

# name: (URDF under example-robot-data's robots/, tip link or None, task)
CASES = {
    "UR5 position": ("ur_description/urdf/ur5_robot.urdf", "tool0", "position"),
    "Panda position": ("panda_description/urdf/panda.urdf", "panda_link8", "position"),
    # Full pose with k = 1 needs a seventh joint (a 6-joint arm has none to spare for a 6-row task).
    "Panda full pose": ("panda_description/urdf/panda.urdf", "panda_link8", "full"),
}

QUICK = ["UR5 position"]

CHILD = """
import dataclasses, json, sys, time
start = time.perf_counter()
import numpy as np
import ftws
path, tip, task, resolution, bins = {path!r}, {tip!r}, {task!r}, {resolution!r}, {bins!r}
kw = {{}} if task == "position" else {{"task": "full", "length_scale": 0.5}}
arm = ftws.load_urdf(path, tip_link=tip, **kw)
imported = time.perf_counter() - start
keys = [f"{{s}}_{{t}}_time_s" for s in ("grid", "refine") for t in ("wall", "cpu", "compile")]
keys += ["refine_ahead_wall_time_s", "refine_ahead_compile_time_s"]
rows = {{"import_s": imported}}
# The same structure: every length (and the full-pose length_scale, a leaf) times 1.1, another name.
other = dataclasses.replace(arm.scaled(1.1), name="second")
for label, robot in (("first", arm), ("second", other)):
    options = {{}} if bins is None else {{"bins": bins}}
    curve = ftws.max_k_curve(robot, 1, resolution=resolution, refine=True, progress=False, **options)
    rows[label] = {{k: curve.metadata.get(k) for k in keys}}
    rows[label]["grid"] = "x".join(map(str, curve.grid.resolution))
print(json.dumps(rows))
"""


def robot_file(relative: str) -> str:
    """A URDF of the example-robot-data wheel, wherever its cmeel prefix lies (the wheel is a test extra)."""
    suffix = "example-robot-data/robots/" + relative
    files = importlib.metadata.files("example-robot-data") or []
    found = [f.locate() for f in files if str(f).replace("\\", "/").endswith(suffix)]
    if not found:
        raise SystemExit(f"example-robot-data (pip install example-robot-data) has no {relative}")
    return str(found[0])


def run_case(urdf: str, tip: str | None, task: str, resolution: int | None, bins: int | None = None) -> dict:
    env = dict(os.environ, FTWS_COMPILE_CACHE="0")
    code = CHILD.format(path=robot_file(urdf), tip=tip, task=task, resolution=resolution, bins=bins)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="UR5 position only, a 4-point grid and 40 bins (the same SQP compiles)"
    )
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="only these cases (default all)")
    args = parser.parse_args(argv)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"{platform.processor() or platform.machine()} x{os.cpu_count()}, {platform.platform()}, load average {load}")
    print(f"ftws {ftws.__version__}, jax {jax.__version__}, numpy {np.__version__}, python {platform.python_version()}")
    print("seconds; wall / CPU / of which compiling (this thread); the second arm has the first's structure")
    rows = []
    for name in args.case or (QUICK if args.quick else list(CASES)):
        urdf, tip, task = CASES[name]
        out = run_case(urdf, tip, task, *((4, 40) if args.quick else (None, None)))
        for label in ("first", "second"):
            r = out[label]
            stages = "  ".join(
                f"{s} {r[f'{s}_wall_time_s']:7.1f} / {r[f'{s}_cpu_time_s']:7.1f} / {r[f'{s}_compile_time_s']:6.1f}"
                for s in ("grid", "refine")
            )
            ahead = r.get("refine_ahead_compile_time_s")
            beside = "" if ahead is None else f"  optimizer beside the grid pass {ahead:6.1f}"
            print(f"{name:<16} {label:<7} grid {r['grid']:<12} {stages}{beside}")
            rows.append({"case": name, "arm": label, **r})
    print(f"load average at the end {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return rows


if __name__ == "__main__":
    main()
