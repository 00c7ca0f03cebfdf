"""ftws benchmark suite: configurations per second against baselines in the same process.

    python -m benchmarks [--quick] [--out results] [--only NAME ...]
    python benchmarks/run.py [--quick] ...

Prints, per case and dtype, the configurations per second of ftws and of
(a) batched numpy SVD, (b) a vectorized numpy closed form, (c) the plain
jax.vmap of a per-configuration kernel, all on the same configurations,
and the ratios; then max_k_curve end to end against the same three
pipelines, a scaling sweep (time and peak memory against grid size, each
size in a fresh process), the chunk-size lever and a two-device run.
Writes ``OUT/benchmarks.json``, ``OUT/benchmarks.md`` and
``OUT/benchmarks.png``.  Ratios are reported, never asserted: ``--quick``
(under a minute) is what CI runs.

The in-process comparisons are per core and in CPU seconds: ftws runs on one CPU device
(``FTWS_CPU_DEVICES=1`` unless set) in a process pinned to one core (``benchmarks.cores``), as
numpy's batched SVD runs on one core, and each side is timed by ``time.process_time``, the methods
in turn round after round and each one's best kept (``best_times``), so that a drift of the host's
speed reaches both sides of a ratio alike.  The
fresh-process sections (scaling, chunk lever, devices) get every core back and are wall seconds of
the ftws call alone.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

# The in-process comparisons are per core: numpy's batched LAPACK (the baselines) runs on one
# core, so ftws gets one CPU device here (unless the caller chose); the devices section measures
# two devices in fresh processes.  Read when ftws is imported, below.
os.environ.setdefault("FTWS_CPU_DEVICES", "1")

import jax  # noqa: E402
import numpy as np  # noqa: E402

import ftws  # noqa: E402
from benchmarks import baselines, cases, cores  # noqa: E402
from ftws.kernel import measures as _measures

ROOT = Path(__file__).resolve().parent.parent
DTYPES = (np.float32, np.float64)


# ------------------------------------------------------------ plumbing
def environment() -> dict:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import jaxlib

    return {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "machine": platform.machine(),
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "ftws": ftws.__version__,
        "backend": jax.default_backend(),
        "devices": [str(d) for d in jax.devices()],
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        # OpenBLAS's core-type override slows numpy's LAPACK (the baselines): say if it was set.
        "openblas_env": {k: v for k, v in os.environ.items() if k.startswith("OPENBLAS")},
    }


def best_times(fns: dict, rounds: int, budget: float = 0.0, warm: bool = True) -> dict:
    """Best CPU time of each of ``fns`` (name -> callable), the methods timed in turn, round after round.

    CPU seconds of this process (``time.process_time``), not wall seconds: on a shared machine the
    wall clock also counts the other work, and both sides run on one core (module doc).  Interleaved
    (A, B, C, A, B, C, ...) rather than each method's repeats in a row: the host's speed drifts (this
    2-core machine's SIMD rate has halved and recovered within minutes), and a ratio of two best times
    taken minutes apart measured the drift as much as the code.  At least ``rounds`` rounds, more
    while a round's total stays within ``budget`` CPU seconds spent (at most 50); one untimed warm-up
    call each first unless ``warm`` is false (the caller has just called them).
    """
    if warm:
        for fn in fns.values():
            fn()
    best = {name: float("inf") for name in fns}
    spent, done = 0.0, 0
    while done < 50 and (done < rounds or spent < budget):
        for name, fn in fns.items():
            start = time.process_time()
            fn()
            elapsed = time.process_time() - start
            best[name], spent = min(best[name], elapsed), spent + elapsed
        done += 1
    return best


def _ready(x):
    return jax.block_until_ready(x) if isinstance(x, jax.Array) else x


def say(text=""):
    print(text, flush=True)


# ------------------------------------------------------------ kernels
def kernel_case(case, dtype, quick: bool) -> dict:
    """K_k of the same N Jacobians by ftws and the baselines."""
    count = case.configs // 8 if quick else case.configs
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (count, case.robot.n_joints))
    jac64 = _jacobian64(case.robot, q)
    jac, qd = jac64.astype(dtype), q.astype(dtype)
    k = case.failures
    budget = 0.2 if quick else 1.0
    methods = {
        "ftws": lambda: ftws.fault_tolerance_of(jac, k, dtype=dtype),
        "ftws_from_q": lambda: ftws.fault_tolerance(case.robot, qd, k, dtype=dtype),
        "numpy_svd": lambda: baselines.numpy_svd_k(jac, k),
        "numpy_closed_form": lambda: baselines.numpy_closed_form_k(jac, k),
        "jax_vmap_svd": lambda: _ready(baselines.vmap_k(case.robot.n_joints, k)(jac)),
    }
    with _measures.precision(dtype):
        values = {name: np.asarray(fn(), dtype=np.float64) for name, fn in methods.items()}  # also the warm-up
        rates = {name: count / t for name, t in best_times(methods, 2, budget * len(methods), warm=False).items()}
    reference = baselines.numpy_svd_k(jac64, k)
    sigma_max = np.linalg.svd(jac64, compute_uv=False)[:, 0]
    errors = {name: float(np.max(np.abs(v - reference) / sigma_max)) for name, v in values.items()}
    return {
        "case": case.name,
        "dtype": np.dtype(dtype).name,
        "configs": count,
        "m": case.robot.task_dim,
        "n": case.robot.n_joints,
        "failures": k,
        "configs_per_s": rates,
        "ratio": {name: rates["ftws"] / r for name, r in rates.items() if name != "ftws"},
        "max_error_over_sigma_max": errors,
    }


def _jacobian64(robot, q):
    with _measures.precision(np.float64):
        return np.asarray(ftws.jacobian(robot, np.asarray(q, np.float64)))


# ------------------------------------------------------- end to end
def curve_case(case, dtype, quick: bool) -> dict:
    """max_k_curve over a grid vs. the three pipelines on the grid's first points."""
    resolution = case.quick_resolution if quick else case.resolution
    k, bins = case.failures, 400
    start = time.perf_counter()
    curve = ftws.max_k_curve(case.robot, k, resolution=resolution, bins=bins, dtype=dtype, progress=False)
    first = time.perf_counter() - start
    points = curve.grid.size
    grid = curve.grid
    n_numpy = min(points, case.numpy_configs // (8 if quick else 1))
    n_vmap = min(points, case.vmap_configs // (8 if quick else 1))
    n_vmap -= n_vmap % (1 << 12)
    counts = {"ftws": points, "numpy_svd": n_numpy, "numpy_closed_form": n_numpy, "jax_vmap_svd": n_vmap}
    pipelines = {
        "ftws": lambda: ftws.max_k_curve(case.robot, k, resolution=resolution, bins=bins, dtype=dtype, progress=False),
        "numpy_svd": lambda: baselines.numpy_curve(case.robot, grid, k, bins, n_numpy, dtype),
        "numpy_closed_form": lambda: baselines.numpy_curve(
            case.robot, grid, k, bins, n_numpy, dtype, kernel=baselines.numpy_closed_form_k
        ),
        "jax_vmap_svd": lambda: baselines.vmap_curve(case.robot, grid, k, bins, n_vmap, dtype, chunk=1 << 12),
    }
    # A grid too small for the vmap pipeline's chunks (a full-pose case forced into --quick): no such row.
    pipelines = {name: fn for name, fn in pipelines.items() if counts[name]}
    with _measures.precision(dtype):
        # The pipelines' warm-up calls (ftws's was the first call above, timed as such), then the rounds.
        for name in pipelines.keys() - {"ftws"}:
            pipelines[name]()
        best = best_times(pipelines, 1 if quick else 3, warm=False)
    rates = {name: counts[name] / best[name] for name in pipelines}
    return {
        "case": case.name,
        "dtype": np.dtype(dtype).name,
        "resolution": resolution,
        "points": points,
        "chunk_size": curve.metadata["chunk_size"],
        "first_call_s": first,
        "configs": counts,
        "configs_per_s": rates,
        "ratio": {n: rates["ftws"] / r for n, r in rates.items() if n != "ftws"},
    }


# ------------------------------------------------ fresh-process probes
def probe(case: str, resolution: int, *, dtype="float32", chunk=None, devices=1, repeats=2) -> dict:
    # ftws would otherwise give the probe one CPU device per core: say how many.
    env = dict(os.environ, FTWS_CPU_DEVICES=str(devices))
    cmd = [sys.executable, "-m", "benchmarks.probe", case, str(resolution), "--dtype", dtype, "--repeats", str(repeats)]
    if chunk:
        cmd += ["--chunk", str(chunk)]
    out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    if out.returncode:
        raise RuntimeError(f"probe {cmd} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def scaling(quick: bool) -> list[dict]:
    name = cases.CURVES[0].name
    return [probe(name, r) for r in (cases.SCALING_QUICK if quick else cases.SCALING)]


def chunk_lever(quick: bool) -> list[dict]:
    """The chunk-size lever: the same grid with chunks of 2^10 .. 2^17 points (3R, 7-DOF position and full pose)."""
    runs = [
        (cases.CURVES[0].name, 4096, (1 << 10, 1 << 12, 1 << 13, 1 << 14, 1 << 15, 1 << 16, 1 << 17)),
        (cases.CURVES[2].name, 9, (1 << 11, 1 << 13, 1 << 15, 1 << 17)),
        # The full-pose kernel's CPU ceiling (measures.CPU_CHUNK_GRAM) comes from these rows.
        (cases.CURVES[3].name, 8, (1 << 9, 1 << 10, 1 << 12, 1 << 15)),
    ]
    return [probe(name, res, chunk=c) for name, res, chunks in runs for c in chunks]


def devices_run(quick: bool) -> list[dict]:
    """One and two CPU devices (FTWS_CPU_DEVICES) on the same grid."""
    out = []
    for case in cases.CURVES[:1] if quick else cases.CURVES[:3]:
        res = case.quick_resolution if quick else case.resolution
        out += [probe(case.name, res, devices=d) for d in (1, 2)]
    return out


# ------------------------------------------------------------ reports
def targets(curves) -> list[dict]:
    out = []
    for row in curves:
        goal = cases.TARGETS.get(row["case"])
        if goal is not None and row["dtype"] == "float32":
            ratio = row["ratio"]["numpy_svd"]
            out.append({"case": row["case"], "target": goal, "ratio": ratio, "met": bool(ratio >= goal)})
    return out


def _fmt_rate(r):
    return f"{r / 1e6:.3g} M/s" if r >= 1e5 else f"{r / 1e3:.3g} k/s"


def _table(title: str, note: str, columns: list[str], rows: list[list[str]]) -> list[str]:
    """ "**title** (note)" and a markdown table, as lines."""
    return [f"**{title}** ({note})", "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)] + [
        "| " + " | ".join(row) + " |" for row in rows
    ]


def markdown(results) -> str:
    env = results["environment"]
    lines = [
        f"Measured {env['date']} on {env['cpu']} ({env['cpu_count']} cores), {env['platform']}; "
        f"jax {env['jax']}, numpy {env['numpy']}, ftws {env['ftws']}; mode "
        f"{'quick' if results['quick'] else 'full'}; in-process comparisons on {len(env['devices'])} ftws "
        f"device(s), in CPU seconds (time.process_time), each side on one core, the best of rounds that "
        f"time the methods in turn.",
        "",
    ]
    baselines = ("numpy_svd", "numpy_closed_form", "jax_vmap_svd")
    for title, rows in (
        ("Kernel: K_k of the same Jacobians", results["kernel"]),
        ("End to end: max_k_curve (grid, kernel, binning)", results["end_to_end"]),
    ):
        lines += _table(
            title,
            "configurations per second; ratio = ftws / baseline",
            ["case", "dtype", "ftws", "numpy SVD (a)", "numpy closed form (b)", "jax.vmap SVD (c)"],
            [
                [row["case"], row["dtype"], _fmt_rate(row["configs_per_s"]["ftws"])]
                + [
                    f"{_fmt_rate(row['configs_per_s'][b])} ({row['ratio'][b]:.0f}x)" if b in row["ratio"] else "-"
                    for b in baselines
                ]
                for row in rows
            ],
        )
        lines.append("")
    lines += ["**Targets** (float32, end to end, ratio to batched numpy SVD)", ""]
    lines += [
        f"- {t['case']}: {t['ratio']:.0f}x (target {t['target']:.0f}x: {'met' if t['met'] else 'NOT met'})"
        for t in results["targets"]
    ]
    if results.get("scaling"):
        lines += [""] + _table(
            "Scaling",
            "planar 3R k=1, float32, fresh process per size",
            ["grid points", "seconds", "configs/s", "peak RSS (MiB)"],
            [
                [f"{s['points']:,}", f"{s['seconds']:.3f}", _fmt_rate(s["configs_per_s"]), f"{s['rss_peak_mib']:.0f}"]
                for s in results["scaling"]
            ],
        )
    for key, title, note, field, column in (
        ("chunk_lever", "Chunk size lever", "float32, end to end", "chunk_size", "chunk"),
        ("devices", "Devices", "forced host CPU devices, float32, end to end", "devices", "devices"),
    ):
        if results.get(key):
            lines += [""] + _table(
                title,
                note,
                ["case", "grid points", column, "configs/s"],
                [[s["case"], f"{s['points']:,}", str(s[field]), _fmt_rate(s["configs_per_s"])] for s in results[key]],
            )
    return "\n".join(lines) + "\n"


def figure(results, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = results["scaling"]
    points = np.array([s["points"] for s in rows], float)
    seconds = np.array([s["seconds"] for s in rows])
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    ax = axes[0]
    ax.loglog(points, seconds, "o-", label="ftws max_k_curve")
    ax.loglog(points, seconds[-1] * points / points[-1], "k--", lw=0.8, label="linear")
    ax.set(xlabel="grid points", ylabel="seconds", title="Cost grows linearly")
    ax.legend()
    ax = axes[1]
    ax.semilogx(points, np.array([s["configs_per_s"] for s in rows]) / 1e6, "o-", label="ftws")
    for row in results["end_to_end"]:
        if row["case"] == rows[0]["case"] and row["dtype"] == "float32":
            for name, style in (("numpy_svd", ":"), ("jax_vmap_svd", "-.")):
                ax.axhline(row["configs_per_s"][name] / 1e6, ls=style, color="gray", label=name)
    ax.set(xlabel="grid points", ylabel="M configurations / s", title=f"{rows[0]['case']}, float32")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    ax = axes[2]
    ax.semilogx(points, [s["rss_peak_mib"] for s in rows], "o-", label="peak RSS")
    ax.semilogx(points, [s["rss_floor_mib"] for s in rows], "s:", label="after a 4-point grid")
    ax.set(xlabel="grid points", ylabel="MiB", title="Memory stays flat", ylim=(0, None))
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------- main
def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, float32, no m = 6 or chunk sweep (< 1 min)")
    parser.add_argument("--out", type=Path, default=ROOT / "results")
    parser.add_argument("--only", nargs="*", default=None, help="case names to run (default: all)")
    parser.add_argument("--no-probes", action="store_true", help="skip the fresh-process sections")
    args = parser.parse_args(argv)
    quick = args.quick
    dtypes = (np.float32,) if quick else DTYPES

    def wanted(case):
        return args.only is None or case.name in args.only

    results = {"environment": environment(), "quick": quick}
    env = results["environment"]
    say(f"ftws benchmarks ({'quick' if quick else 'full'}), {env['date']}")
    say(f"{env['cpu']} x{env['cpu_count']}, {env['platform']}")
    say(f"python {env['python']}, numpy {env['numpy']}, jax {env['jax']}, ftws {env['ftws']}, devices {env['devices']}")

    say("\nKernel: K_k of the same Jacobians (configs/s; ftws / baseline)")
    results["kernel"] = []
    for case in cases.KERNELS:
        if not wanted(case) or (quick and case.robot.task_dim > 3):
            continue
        for dtype in dtypes:
            row = kernel_case(case, dtype, quick)
            results["kernel"].append(row)
            r, x = row["configs_per_s"], row["ratio"]
            say(
                f"  {case.name:28s} {row['dtype']}: ftws {_fmt_rate(r['ftws'])} | "
                + " | ".join(f"{b} {x[b]:.0f}x" for b in x)
                + f" | max err/sigma_max {row['max_error_over_sigma_max']['ftws']:.1e}"
            )

    say("\nEnd to end: max_k_curve (grid, kernel, binning)")
    results["end_to_end"] = []
    for case in cases.CURVES:
        if not wanted(case) or (quick and case.robot.task_dim > 3 and args.only is None):
            continue
        for dtype in dtypes:
            row = curve_case(case, dtype, quick)
            results["end_to_end"].append(row)
            r, x = row["configs_per_s"], row["ratio"]
            say(
                f"  {case.name:28s} {row['dtype']}: {row['points']:,} points, ftws {_fmt_rate(r['ftws'])} | "
                + " | ".join(f"{b} {x[b]:.0f}x" for b in x)
            )
    results["targets"] = targets(results["end_to_end"])
    for t in results["targets"]:
        say(f"  target {t['case']}: {t['ratio']:.0f}x vs {t['target']:.0f}x -> {'met' if t['met'] else 'NOT met'}")

    if not args.no_probes:
        say("\nScaling (fresh process per size): points, seconds, configs/s, peak RSS")
        results["scaling"] = scaling(quick)
        for s in results["scaling"]:
            say(
                f"  {s['points']:>11,} {s['seconds']:8.3f}s {_fmt_rate(s['configs_per_s']):>11s} "
                f"{s['rss_peak_mib']:6.0f} MiB (floor {s['rss_floor_mib']:.0f})"
            )
        if not quick:
            say("\nChunk size lever")
            results["chunk_lever"] = chunk_lever(quick)
            for s in results["chunk_lever"]:
                say(f"  {s['case']:28s} chunk {s['chunk_size']:>7d}: {_fmt_rate(s['configs_per_s'])}")
        say("\nDevices (forced host CPU devices)")
        results["devices"] = devices_run(quick)
        for s in results["devices"]:
            say(f"  {s['case']:28s} {s['devices']} device(s): {_fmt_rate(s['configs_per_s'])}")

    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "benchmarks.json").write_text(json.dumps(results, indent=1))
    (args.out / "benchmarks.md").write_text(markdown(results))
    if results.get("scaling"):
        figure(results, args.out / "benchmarks.png")
    say(
        f"\nwrote {args.out / 'benchmarks.json'}, benchmarks.md"
        + (", benchmarks.png" if results.get("scaling") else "")
    )
    return results


if __name__ == "__main__":
    # And on one core: left free to use both, XLA ran the one device's program on two threads, which
    # cost more CPU seconds than the same work on one core (benchmarks/cores.py has the numbers).  Here,
    # not at import: the tests import this module.  JAX starts its CPU client, which sizes its thread
    # pool by the cores allowed, at the first computation, after this.
    cores.pin_to_one_core()
    main()
