"""Every map against a numpy pipeline doing the same work: configurations/s, ratio, peak memory, roofline.

    python -m benchmarks.maps [--quick] [--out results] [--only NAME ...]

For each map, a fresh process (``--probe NAME``) runs the public ftws call twice (the first compiles)
and reports the second call's rate (CPU seconds, as the numpy side: on a shared machine the wall clock
counts the other work too) and the process's resident-set high-water mark; it also counts, with
XLA's cost analysis, the flops of the map's per-configuration kernel (kinematics, reduced-Jacobian
singular values, cell index), which against the machine's measured float32 FMA rate gives a roofline
fraction. The parent then times a numpy pipeline on a prefix of the same grid, in grid order: numpy
forward kinematics (``benchmarks.baselines``), ``np.linalg.svd(..., compute_uv=False)`` of the same
reduced Jacobians and the same reduction (``np.maximum.at`` / ``np.minimum.at`` into the same cells, or
the same boolean fold). Rates are per configuration, so a prefix compares fairly. Ratios are reported,
never asserted; writes ``OUT/benchmarks-maps.md`` and ``OUT/benchmarks-maps.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import ftws  # noqa: E402
from benchmarks import baselines, cores  # noqa: E402
from benchmarks.cases import DH7_FULL  # noqa: E402
from benchmarks.probe import max_rss_mib  # noqa: E402
from benchmarks.run import environment  # noqa: E402  (the same machine description as the main suite)
from ftws.kernel import engine, measures  # noqa: E402
from ftws.kernel.grid import grid_from_description  # noqa: E402
from ftws.kinematics import forward as kinematics  # noqa: E402
from ftws.maps import critical, locked, spatial  # noqa: E402
from ftws.maps.curve_grid import k_and_tip_block  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PLANAR_3R = ftws.Planar([1.0, 0.8, 0.5])
PK5 = ftws.catalog["pk1996-5dof"].robot
PANDA = ftws.catalog["franka-panda"].robot
DTYPE = np.float32


@dataclasses.dataclass(frozen=True)
class MapCase:
    name: str
    resolution: int  # full mode
    quick_resolution: int
    numpy_configs: int  # the numpy pipeline's prefix of the grid (quick: // 8)
    baseline: str  # what the numpy pipeline does, for the table


MAPS = [
    MapCase(
        "locked_joint_ftws planar 3R k=1",
        1 << 17,
        1 << 11,
        1 << 12,
        "numpy reach terms per lock and radius, min over locks: the definition, which ftws no longer evaluates",
    ),
    MapCase(
        "locked_joint_ftws planar 3R k=1 (envelope)",
        1 << 17,
        1 << 11,
        1 << 17,
        "numpy reach terms per lock, np.maximum.at / np.minimum.at into radius buckets, running extremes: "
        "the lower envelope ftws evaluates",
    ),
    MapCase("singular_image pk1996-5dof", 32, 12, 1 << 15, "numpy FK + SVD of J, np.minimum.at into (rho, z)"),
    MapCase(
        "spatial_ftws pk1996-5dof",
        32,
        12,
        1 << 15,
        "numpy FK at the chord points, boolean OR into the (rho, z), (rho, phi, z) and locked-slice cells",
    ),
    MapCase("max_k_map pk1996-5dof k=1", 32, 12, 1 << 15, "numpy FK + SVD of reduced J, np.maximum.at into (rho, z)"),
    MapCase("max_k_voxels pk1996-5dof k=1", 24, 10, 1 << 15, "numpy FK + SVD of reduced J, np.maximum.at into voxels"),
    MapCase("max_k_curve 7-DOF full-pose k=1", 7, 5, 1 << 13, "numpy FK + SVD of reduced 6 x 6 J, np.maximum.at"),
    MapCase(
        "max_k_curve franka-panda k=1",
        10,
        6,
        1 << 14,
        "ftws J (numpy has no modified-DH FK here) + numpy SVD of reduced J, np.maximum.at",
    ),
]
# An odd number of z cells: z = 0, where symmetric grids put many tips, is a cell centre, not an edge.
BINS, CELLS, VOXELS = 400, (64, 129), (16, 16, 16)


# ----------------------------------------------------------- ftws side
def run_map(name: str, resolution: int, dtype=DTYPE):
    """The public call of map ``name``; returns (result, grid, configurations)."""
    common = dict(dtype=dtype, progress=False)
    if name.startswith("locked"):
        r = ftws.locked_joint_ftws(PLANAR_3R, 1, lock_resolution=resolution, **common)
        return r, locked._lock_grid(1, resolution), r.metadata["lock_grid_size"]
    if name.startswith("singular"):
        # No Gauss-Newton refinement of the seeds: the numpy pipeline does the grid pass only.
        r = ftws.singular_image(PK5, resolution=resolution, bins=CELLS, iterations=0, **common)
    elif name.startswith("spatial"):
        r = ftws.spatial_ftws(PK5, 1, resolution=resolution, bins=CELLS, dilation=0, critical=False, **common)
    elif name.startswith("max_k_map"):
        r = ftws.max_k_map(PK5, 1, resolution=resolution, bins=CELLS, grid_check=False, **common)
    elif name.startswith("max_k_voxels"):
        r = ftws.max_k_voxels(PK5, 1, resolution=resolution, bins=VOXELS, grid_check=False, **common)
    elif "full-pose" in name:
        r = ftws.max_k_curve(DH7_FULL, 1, resolution=resolution, bins=BINS, **common)
    else:
        r = ftws.max_k_curve(PANDA, 1, resolution=resolution, bins=BINS, **common)
    return r, r.grid, r.grid.size


def kernel_single(name: str, grid):
    """The map's per-configuration work as one function of q (n,), for XLA's flop count."""
    if name.startswith("locked"):
        lengths = jnp.asarray(PLANAR_3R.lengths, DTYPE)
        radii = jnp.linspace(0.0, float(lengths.sum()), 1024, dtype=DTYPE)
        failed, member = locked.segment_structure(3, 1)
        based = locked.based_sets(3, 1)
        return lambda lam: locked.reach_terms_single(lengths, lam, radii, failed, member, based)
    if name.startswith("singular"):
        return lambda q: (critical.sigma_min_single(PK5, q), critical.section_coordinates_single(PK5, q))
    robot = _robot(name)
    return lambda q: (
        jnp.min(measures.reduced_sigma_min_single(kinematics.jacobian_single(robot, q), 1)),
        kinematics.position_single(robot, q),
    )


def flops_per_config(name: str, grid) -> float:
    """XLA's flops (+ transcendentals) of the map's kernel, per configuration, in the form the map runs it.

    The K maps, the curves and the cross-section evaluate a grid block (outer joints along rows, the
    last joint along a row: cos and sin once per grid line), the others a vmap over configurations.
    """
    with measures.precision(DTYPE):
        if name.startswith("spatial"):
            # The map's own block (the chunk layout of its scan), its digits an argument so that
            # XLA cannot fold the block into constants.
            layout = engine.Layout.of(grid, engine.chunk_size_used(spatial.DEFAULT_CHUNK, spatial.CPU_CHUNK), True)
            points = layout.points
            values = [jnp.zeros(len(grid.joints), jnp.int32), jnp.asarray(PK5.reach(), DTYPE)]

            def fn(digits, reach):
                chunk = engine.Chunk(layout, digits, jnp.int32(0), jnp.int32(0))
                return spatial.block_cells(PK5, reach, chunk, CELLS, 64)

        elif name.startswith("max_k"):
            robot, rows, inner = _robot(name), 8, 4096
            values = [jnp.zeros((), DTYPE)] + [jnp.zeros((rows, 1), DTYPE)] * (robot.n_joints - 2)
            values.append(jnp.zeros((1, inner), DTYPE))
            points = rows * inner
            fn = lambda *v: k_and_tip_block(robot, list(v), 1, DTYPE)  # noqa: E731
        else:
            points = 1024
            values = [jnp.zeros((points, len(grid.joints) if name.startswith("locked") else grid.n_joints), DTYPE)]
            fn = jax.vmap(kernel_single(name, grid))
        cost = jax.jit(fn).lower(*values).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    flops = (float(cost.get("flops", 0.0)) + float(cost.get("transcendentals", 0.0))) / points
    robot = _robot(name)
    if not name.startswith(("locked", "spatial")) and measures.uses_lapack(robot.task_dim):
        # XLA does not count LAPACK custom calls: add a singular-values-only SVD (Golub-Van Loan,
        # bidiagonalization 4 m c^2 - 4 c^3 / 3 for an m x c matrix, c <= m) per reduced Jacobian.
        m, kept = robot.task_dim, robot.n_joints - (0 if name.startswith("singular") else 1)
        rows, cols = max(m, kept), min(m, kept)
        sets = 1 if name.startswith("singular") else math.comb(robot.n_joints, 1)
        flops += sets * (4 * rows * cols**2 - 4 * cols**3 / 3)
    return flops


def _robot(name: str):
    if name.startswith("locked"):
        return PLANAR_3R
    return DH7_FULL if "full-pose" in name else (PANDA if "franka" in name else PK5)


_FMA_CHAINS, _FMA_DEPTH, _FMA_SIZE = 8, 256, 1 << 14


@jax.jit
def _fma_chains(x, a, b):
    # Unrolled, so that XLA fuses the whole chain into one loop whose values stay in registers
    # (a fori_loop would write every step to memory and measure the cache instead).
    xs = [x + i for i in range(_FMA_CHAINS)]
    for _ in range(_FMA_DEPTH):
        xs = [v * a + b for v in xs]
    return sum(xs[1:], xs[0])


def fma_rate(budget: float = 0.5) -> float:
    """Float32 flops/s of one device on independent fused FMA chains over a cache-resident array (an FMA = 2)."""
    x = jnp.linspace(0.0, 1.0, _FMA_SIZE, dtype=jnp.float32)
    a, b = jnp.float32(0.999), jnp.float32(1e-3)
    jax.block_until_ready(_fma_chains(x, a, b))
    best, spent = math.inf, 0.0
    while spent < budget:
        start = time.perf_counter()
        jax.block_until_ready(_fma_chains(x, a, b))
        elapsed = time.perf_counter() - start
        best, spent = min(best, elapsed), spent + elapsed
    return 2.0 * _FMA_CHAINS * _FMA_DEPTH * _FMA_SIZE / best


def probe(name: str, resolution: int) -> dict:
    """In this (fresh) process: the map's rate (second call), peak RSS and flops per configuration."""
    start = time.perf_counter()
    _, grid, configs = run_map(name, resolution)
    first = time.perf_counter() - start
    start = time.process_time()  # CPU seconds: on a shared machine the wall clock counts the other work too
    run_map(name, resolution)
    seconds = time.process_time() - start
    return {
        "map": name,
        "resolution": resolution,
        "configs": configs,
        "first_call_s": first,
        "seconds": seconds,
        "configs_per_s": configs / seconds,
        "rss_peak_mib": max_rss_mib(),
        "flops_per_config": flops_per_config(name, grid),
        "grid": grid.describe(),
    }


def probe_process(name: str, resolution: int) -> dict:
    # One CPU device: the numpy pipeline uses one core too, and the FMA rate is one device's.
    env = dict(os.environ, FTWS_CPU_DEVICES="1")
    cmd = [sys.executable, "-m", "benchmarks.maps", "--probe", name, "--resolution", str(resolution)]
    out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    if out.returncode:
        raise RuntimeError(f"probe {cmd} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------- numpy side
def _rho_z_cells(p, reach, cells):
    rho, z = np.hypot(p[:, 0], p[:, 1]), p[:, 2]
    i = np.clip(np.floor(rho * (cells[0] / reach)).astype(np.int64), 0, cells[0] - 1)
    j = np.clip(np.floor((z + reach) * (cells[1] / (2 * reach))).astype(np.int64), 0, cells[1] - 1)
    return i * cells[1] + j


def _numpy_locked(grid, count, dtype, envelope=False):
    """Per failure set the smallest outer / inner reach terms and per based set the hole margins (C1, R)
    over the first ``count`` locks: per lock and radius, or (``envelope``) along the lower envelope."""
    lengths = np.asarray(PLANAR_3R.lengths, dtype)
    radii = np.linspace(0.0, float(lengths.sum()), 1024, dtype=dtype)
    failed, member = locked.segment_structure(3, 1)
    based = locked.based_sets(3, 1)
    lam = baselines.grid_configurations(grid, 0, count, dtype)  # (N, 1) lock angles
    relative = np.zeros((count, failed.shape[0], 3), dtype)
    for c, fs in enumerate(failed):
        relative[:, c, fs] = lam
    psi = np.cumsum(relative, axis=-1)
    links = lengths[:, None] * np.stack([np.cos(psi), np.sin(psi)], axis=-1)  # (N, C, n, 2)
    seg = np.linalg.norm(np.einsum("csl,ncld->ncsd", member.astype(dtype), links), axis=-1)  # (N, C, n + 1)
    base, moving = seg[..., 0], seg[..., 1:]
    rho_max = moving.sum(-1)
    rho_min = np.maximum(0.0, 2 * moving.max(-1) - rho_max)
    if not envelope:
        hole = (np.abs(radii - base[:, based, None]) - rho_min[:, based, None]).min(0)
        return (rho_max - base).min(0), (-rho_min).min(0), hole
    # |r - L_0| - rho_min is r - (L_0 + rho_min) for the radii r >= L_0 and (L_0 - rho_min) - r below:
    # the largest L_0 + rho_min per bucket of radii, then a running maximum up the radii (and the
    # smallest L_0 - rho_min, then a running minimum down them).
    l0, hole_min = base[:, based], rho_min[:, based]
    bucket = np.searchsorted(radii, l0, side="left") + (radii.size + 1) * np.arange(based.size)
    near = np.full(based.size * (radii.size + 1), -np.inf)
    far = np.full(based.size * (radii.size + 1), np.inf)
    np.maximum.at(near, bucket.ravel(), (l0 + hole_min).ravel())
    np.minimum.at(far, bucket.ravel(), (l0 - hole_min).ravel())
    near = np.maximum.accumulate(near.reshape(based.size, -1), axis=1)
    far = np.minimum.accumulate(far.reshape(based.size, -1)[:, ::-1], axis=1)[:, ::-1]
    hole = np.minimum(radii - near[:, :-1], far[:, 1:] - radii)
    return (rho_max - base).min(0), (-rho_min).min(0), hole


def numpy_map(name: str, grid, count: int, chunk: int = 1 << 13, dtype=DTYPE):
    """The numpy pipeline of map ``name`` on the grid's first ``count`` points."""
    if name.startswith("locked"):
        return _numpy_locked(grid, count, dtype, envelope="envelope" in name)
    robot = _robot(name)
    reach = robot.reach()
    if "full-pose" in name:
        return baselines.numpy_curve(robot, grid, 1, BINS, count, dtype)
    if name.startswith("spatial"):
        n_cells, lock_grid = CELLS[0] * CELLS[1], max(grid.resolution)
        reachable = np.zeros(n_cells, bool)
        base = np.zeros(CELLS[0] * 64 * CELLS[1], bool)
        lockset = np.zeros(len(grid.joints) * lock_grid * n_cells, bool)
    else:
        size = {"max_k_map": math.prod(CELLS), "max_k_voxels": math.prod(VOXELS), "singular": math.prod(CELLS)}
        best = np.full(next((v for key, v in size.items() if name.startswith(key)), BINS), -np.inf)
        if name.startswith("singular"):
            best = -best
    for start in range(0, count, chunk):
        q = baselines.grid_configurations(grid, start, min(chunk, count - start), dtype)
        if "franka" in name:
            with measures.precision(dtype):
                jac, p = np.asarray(ftws.jacobian(robot, q)), np.asarray(ftws.position(robot, q))
            kk = baselines.numpy_svd_k(jac, 1)
            which = np.clip(np.floor(np.linalg.norm(p, axis=-1) * (BINS / reach)).astype(np.int64), 0, BINS - 1)
            np.maximum.at(best, which, kk)
        elif name.startswith("singular"):
            jac, p = baselines.numpy_jacobian_and_position(robot, q)
            np.minimum.at(best, _rho_z_cells(p, reach, CELLS), np.linalg.svd(jac, compute_uv=False)[:, -1])
        elif name.startswith("max_k_map"):
            jac, p = baselines.numpy_jacobian_and_position(robot, q)
            np.maximum.at(best, _rho_z_cells(p, reach, CELLS), baselines.numpy_svd_k(jac, 1))
        elif name.startswith("max_k_voxels"):
            jac, p = baselines.numpy_jacobian_and_position(robot, q)
            v = np.asarray(VOXELS)
            ijk = np.clip(np.floor((p + reach) * (v / (2 * reach))).astype(np.int64), 0, v - 1)
            np.maximum.at(best, np.ravel_multi_index(ijk.T, VOXELS), baselines.numpy_svd_k(jac, 1))
        else:  # spatial: chords towards the next grid point along the last and the previous gridded joint
            _, p = baselines.numpy_jacobian_and_position(robot, q)
            t = (np.arange(spatial.CHORD_SAMPLES, dtype=dtype) / spatial.CHORD_SAMPLES)[None, :, None]
            chords = []
            digits = np.rint((q[:, grid.joints] - np.asarray(grid.lower, dtype)) / np.asarray(grid.step, dtype))
            for axis in (-1, -2):
                # The neighbouring grid point: the first again after the last of a full turn.
                after = digits[:, axis].astype(np.int64) + 1
                r = grid.resolution[axis]
                after = after % r if grid.periodic[axis] else np.minimum(after, r - 1)
                nxt = q.copy()
                nxt[:, grid.joints[axis]] = grid.lower[axis] + after.astype(dtype) * dtype(grid.step[axis])
                _, p2 = baselines.numpy_jacobian_and_position(robot, nxt)
                chords.append((p[:, None] + t * (p2 - p)[:, None]).reshape(-1, 3))
            cells = _rho_z_cells(chords[0], reach, CELLS)
            reachable[cells] = True
            phi = np.arctan2(chords[0][:, 1], chords[0][:, 0])
            # From the middle: floor((phi + pi) / w) would round phi just below 0 up a cell.
            k = np.clip(np.floor(phi * (64 / (2 * np.pi))).astype(np.int64) + 32, 0, 63)
            base[(cells // CELLS[1] * 64 + k) * CELLS[1] + cells % CELLS[1]] = True
            previous = _rho_z_cells(chords[1], reach, CELLS).reshape(-1, spatial.CHORD_SAMPLES)
            own = cells.reshape(-1, spatial.CHORD_SAMPLES)
            for j in range(len(grid.joints)):
                slice_cells = previous if j == len(grid.joints) - 1 else own
                lockset[((j * lock_grid + digits[:, j, None].astype(np.int64)) * n_cells + slice_cells).ravel()] = True
    return (reachable, base, lockset) if name.startswith("spatial") else best


def time_numpy(name: str, grid, count: int, budget: float) -> float:
    """Best CPU seconds of the numpy pipeline on ``count`` grid points (one warm-up, then within ``budget``)."""
    numpy_map(name, grid, count)
    best, spent = math.inf, 0.0
    while spent < budget or best == math.inf:
        start = time.process_time()
        numpy_map(name, grid, count)
        elapsed = time.process_time() - start
        best, spent = min(best, elapsed), spent + elapsed
    return best


# -------------------------------------------------------------- report
def _rate(r):
    return f"{r / 1e6:.3g} M/s" if r >= 1e5 else f"{r / 1e3:.3g} k/s"


def markdown(results) -> str:
    env = results["environment"]
    # A load average above the core count means other work shared the cores during the run.
    load = results.get("load", "?")
    try:
        shared = float(load.split("/")[0]) > (env["cpu_count"] or 1)
    except (AttributeError, ValueError):
        shared = True
    busy = "**shared with other work**: rates are noisy, ratios less so" if shared else "quiet"
    lines = [
        f"Measured {env['date']} on {env['cpu']} ({env['cpu_count']} cores, {busy}; "
        f"CPU seconds of each side, time.process_time; load average "
        f"{load}), {env['platform']}; jax {env['jax']}, numpy {env['numpy']}, ftws {env['ftws']}; "
        f"mode {'quick' if results['quick'] else 'full'}; float32; one CPU device on one core; machine f32 FMA rate "
        f"{results['fma_flops'] / 1e9:.1f} GFLOP/s (one device).",
        "",
        "**Every map** (ftws: the public call, compiled, on the whole grid, in a fresh process; numpy: the same "
        "work on a prefix of the same grid, in grid order; configurations per second; ratio = ftws / numpy; "
        "roofline = XLA flops per configuration x ftws rate / FMA rate; peak RSS of the ftws process)",
        "",
        "| map | configs | ftws | numpy (what it does) | ratio | flops/config | roofline | peak RSS (MiB) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in results["maps"]:
        lines.append(
            f"| {row['map']} | {row['configs']:,} | {_rate(row['configs_per_s'])} | "
            f"{_rate(row['numpy_configs_per_s'])} on {row['numpy_configs']:,} ({row['baseline']}) | "
            f"{row['ratio']:.0f}x | {row['flops_per_config']:.0f} | {row['roofline']:.1%} | {row['rss_peak_mib']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small grids (under a minute)")
    parser.add_argument("--out", type=Path, default=ROOT / "results")
    parser.add_argument("--only", nargs="*", default=None, help="map names to run (default: all)")
    parser.add_argument("--probe", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--resolution", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.probe:
        out = probe(args.probe, args.resolution)
        print(json.dumps(out))
        return out
    env = environment()
    load = " / ".join(f"{x:.1f}" for x in os.getloadavg())  # the machine's other work, 1 / 5 / 15 minutes
    results = {"environment": env, "quick": args.quick, "fma_flops": fma_rate(), "maps": [], "load": load}
    print(f"ftws map benchmarks ({'quick' if args.quick else 'full'}), {env['date']}", flush=True)
    print(f"{env['cpu']} x{env['cpu_count']}, {env['platform']}", flush=True)
    print(f"python {env['python']}, numpy {env['numpy']}, jax {env['jax']}, ftws {env['ftws']}", flush=True)
    print(f"f32 FMA rate (one device): {results['fma_flops'] / 1e9:.1f} GFLOP/s", flush=True)
    for case in MAPS:
        if args.only is not None and case.name not in args.only:
            continue
        resolution = case.quick_resolution if args.quick else case.resolution
        row = probe_process(case.name, resolution)
        grid = grid_from_description(row.pop("grid"))  # the numpy prefix walks the grid the map used
        count = min(row["configs"], case.numpy_configs // (8 if args.quick else 1))
        rate = count / time_numpy(case.name, grid, count, 0.0 if args.quick else 0.5)
        row.update(
            baseline=case.baseline,
            numpy_configs=count,
            numpy_configs_per_s=rate,
            ratio=row["configs_per_s"] / rate,
            roofline=row["flops_per_config"] * row["configs_per_s"] / results["fma_flops"],
        )
        results["maps"].append(row)
        print(
            f"  {case.name:34s} {row['configs']:>10,} configs: ftws {_rate(row['configs_per_s'])} | numpy "
            f"{_rate(rate)} ({case.baseline}) | {row['ratio']:.0f}x | {row['flops_per_config']:.0f} flops/config, "
            f"roofline {row['roofline']:.1%} | peak RSS {row['rss_peak_mib']:.0f} MiB",
            flush=True,
        )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "benchmarks-maps.json").write_text(json.dumps(results, indent=1))
    (args.out / "benchmarks-maps.md").write_text(markdown(results))
    print(f"wrote {args.out / 'benchmarks-maps.md'}, benchmarks-maps.json", flush=True)
    return results


if __name__ == "__main__":
    # Per core on one core, as `python -m benchmarks` (benchmarks/cores.py): the probes it starts inherit
    # the pin (after their imports, which give a pinned suite's probes their cores back, this pins again).
    cores.pin_to_one_core()
    main()
