"""Every grid map gives bit-identical results on one device, several devices and several processes.

The maps (max-K curves, locked-joint FTWS, singular images, spatial cross-sections) all stream
through ``ftws.kernel.engine``.  A JAX process fixes its devices at start-up, so the runs happen in
subprocesses, all at once: one CPU device (``FTWS_CPU_DEVICES=1``), 2 forced host devices
(``XLA_FLAGS``, the user's choice, which ftws leaves alone), and 2 processes joined by
``jax.distributed`` on 127.0.0.1; the test session itself runs with ftws's default (one CPU
device per core).  Every map runs on the two devices; the two joined processes run a planar curve
and a toy scan that takes every fold the engine merges across processes (max and min per bin with
payloads, a dense min, an or over a 2-D cell grid, with many ties).  Slabs and merges do not depend
on the kernel (``engine.scan`` gathers and merges every map's carries the same way), and a joined
process compiles every program itself (its programs are not those of a one-process run, so the
session's compile cache does not serve them): the locked-joint FTWS, the singular image and the
spatial cross-section were two thirds of each one's compiling, for merges the toy scan takes too.
The engine's folds are checked against brute force over the materialized grid, and the merge of
per-worker carries against a brute-force lexicographic choice.
"""

import math
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ftws
from ftws.kernel import devices as _devices
from ftws.kernel import engine as _engine
from ftws.kernel import measures as _measures

# Small grids, chunk sizes that give several chunks per worker and slabs of unequal length.
CURVES = [
    ("planar3", "ftws.Planar([1.0, 0.8, 0.5])", 1, 40, 192),
    ("planar4", "ftws.Planar([1.0, 0.9, 0.6, 0.3])", 2, 11, 100),
    (
        "dh5",
        "ftws.DH(d=[0, 0.3, -0.3, 0.2, -0.2], a=[1, 1, 1, 1, 1], alpha=[1.5707963, 0, 1.5707963, 0, 0])",
        1,
        6,
        250,
    ),
]
CURVE_FIELDS = ("max_k", "argmax_q", "argmax_distance", "sigmas")
PROCESS_CURVES = 1  # the curves the two joined processes compute: the first (see the docstring)
# 24^2 = 576 locks in chunks of 37: 16 chunks, the last one partial.
LOCKED = dict(lock_resolution=24, radii=64, chunk_size=37)
LOCKED_FIELDS = ("margin", "binding_locks", "raw_annuli", "annuli")
# 20^2 = 400 points in chunks of 23: 18 chunks; few cells so that many points tie in each.
SINGULAR = dict(resolution=20, bins=24, chunk_size=23)
SINGULAR_FIELDS = ("grid_sigma", "points", "q", "sigma_min")
# spatial_ftws: chunks of 999 points, 12 of them, so slabs and device runs are uneven too.
SPATIAL = dict(resolution=12, bins=(16, 32), critical=False, chunk_size=999)
SPATIAL_FIELDS = ("ftws", "reachable", "tolerant")
# The toy scan's 21 x 17 grid in chunks of 29: 13 chunks, split unevenly between the joined processes.
TOY_CHUNK = 29
TOY_FIELDS = ("max/value", "max/payload", "min/value", "min/payload", "dense/value", "dense/payload", "or")

RUNNER = textwrap.dedent("""
    import sys, jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    joined = len(sys.argv) > 2
    if joined:
        jax.distributed.initialize(coordinator_address=sys.argv[2], num_processes=int(sys.argv[3]),
                                   process_id=int(sys.argv[4]), initialization_timeout=60)
    import ftws
    sys.path.insert(0, TESTS)
    import test_sharding
    out = {"devices": len(jax.devices()), "processes": jax.process_count()}
    for name, robot, failures, resolution, chunk in CURVES[:PROCESS_CURVES] if joined else CURVES:
        c = ftws.max_k_curve(eval(robot), failures, resolution=resolution, bins=23, chunk_size=chunk,
                             dtype=np.float64, progress=False)
        for field in CURVE_FIELDS:
            out[name + "/" + field] = getattr(c, field)
        out[name + "/meta_processes"] = c.metadata["processes"]
        out[name + "/meta_cpu_devices"] = str(c.metadata["cpu_devices"])
    out.update(test_sharding.toy_scan(TOY_CHUNK))
    if not joined:
        results = {
            "locked": ftws.locked_joint_ftws(ftws.Planar([1.0, 1.0, 1.0, 1.0, 1.0]), 2, **LOCKED, dtype=np.float64,
                                             progress=False),
            "singular": ftws.singular_image(ftws.Planar([1.0, 0.8, 0.5]), **SINGULAR, dtype=np.float64,
                                            progress=False),
            "spatial": ftws.spatial_ftws(ftws.catalog["pk1996-5dof"], **SPATIAL, dtype=np.float64, progress=False),
        }
        for kind, fields in (("locked", LOCKED_FIELDS), ("singular", SINGULAR_FIELDS), ("spatial", SPATIAL_FIELDS)):
            for field in fields:
                out[kind + "/" + field] = getattr(results[kind], field)
    np.savez(sys.argv[1], **out)
    if len(sys.argv) > 2:
        jax.distributed.shutdown()
""")

CONSTANTS = dict(
    CURVES=CURVES,
    CURVE_FIELDS=CURVE_FIELDS,
    PROCESS_CURVES=PROCESS_CURVES,
    LOCKED=LOCKED,
    LOCKED_FIELDS=LOCKED_FIELDS,
    SINGULAR=SINGULAR,
    SINGULAR_FIELDS=SINGULAR_FIELDS,
    SPATIAL=SPATIAL,
    SPATIAL_FIELDS=SPATIAL_FIELDS,
    TOY_CHUNK=TOY_CHUNK,
    TESTS=str(Path(__file__).resolve().parent),
)


def _script():
    return "".join(f"{key} = {value!r}\n" for key, value in CONSTANTS.items()) + RUNNER


def _env(devices=None, ftws_devices=None):
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    env.pop("FTWS_CPU_DEVICES", None)
    env.pop("JAX_NUM_CPU_DEVICES", None)
    flags = env.get("XLA_FLAGS", "").replace("--xla_force_host_platform_device_count", "--ignored")
    if devices is not None:
        flags = f"{flags} --xla_force_host_platform_device_count={devices}"
    env["XLA_FLAGS"] = flags.strip()
    if ftws_devices is not None:
        env["FTWS_CPU_DEVICES"] = str(ftws_devices)
    return env


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _in_process():
    """Two of the maps in this process (ftws's default devices), keyed like a runner's file."""
    name, robot, failures, resolution, chunk = CURVES[0]
    c = ftws.max_k_curve(
        eval(robot), failures, resolution=resolution, bins=23, chunk_size=chunk, dtype=np.float64, progress=False
    )
    out = {name + "/" + field: getattr(c, field) for field in CURVE_FIELDS}
    locked = ftws.locked_joint_ftws(ftws.Planar([1.0] * 5), 2, **LOCKED, dtype=np.float64, progress=False)
    out.update({"locked/" + field: getattr(locked, field) for field in LOCKED_FIELDS})
    return out


def _run_at_once(commands, *, timeout, meanwhile=lambda: None):
    """Start every ``{label: (argv, env)}`` process at once, call ``meanwhile()`` while they run, and wait:
    each must exit 0 (its output's tail is the failure message).  Returns what ``meanwhile`` returned."""
    procs = {
        label: subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        for label, (argv, env) in commands.items()
    }
    try:
        result = meanwhile()
        logs = {label: p.communicate(timeout=timeout)[0].decode(errors="replace") for label, p in procs.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    for label, p in procs.items():
        assert p.returncode == 0, f"{label}:\n{logs[label][-3000:]}"
    return result


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every configuration's results: all subprocesses run at once, then the maps in this process."""
    tmp = tmp_path_factory.mktemp("engine")
    address = f"127.0.0.1:{_free_port()}"
    jobs = {
        "one_device": ([], _env(ftws_devices=1)),
        "two_devices": ([], _env(devices=2)),
        "process0": ([address, "2", "0"], _env(ftws_devices=1)),
        "process1": ([address, "2", "1"], _env(ftws_devices=1)),
    }
    commands = {
        label: ([sys.executable, "-c", _script(), str(tmp / f"{label}.npz"), *args], env)
        for label, (args, env) in jobs.items()
    }
    in_process = _run_at_once(commands, timeout=300, meanwhile=_in_process)
    saved = {label: dict(np.load(tmp / f"{label}.npz")) for label in jobs}
    saved["in_process"] = in_process
    return saved


def assert_bit_identical(got, reference, label):
    """Every map field of ``got`` equals the reference's; a runner's file has them all."""
    keys = [k for k in got if "/" in k and "/meta_" not in k]
    for key in keys:
        # assert_array_equal: NaN (empty bins) equals NaN, every other value must match exactly.
        np.testing.assert_array_equal(got[key], reference[key], err_msg=f"{label}: {key}")


def test_the_reference_run_is_one_device_and_nontrivial(runs):
    one = runs["one_device"]
    assert one["devices"] == 1 and one["processes"] == 1 and one["planar3/meta_cpu_devices"] == "1"
    for name, *_ in CURVES:
        assert np.isfinite(one[name + "/max_k"]).sum() > 10
    assert one["locked/annuli"].size and np.isfinite(one["locked/margin"]).all()
    assert np.isfinite(one["singular/grid_sigma"]).sum() > 10 and one["singular/points"].shape[0] > 0
    assert one["spatial/ftws"].any() and not one["spatial/ftws"].all()
    # The toy scan as the fold test below checks it against brute force, in this process.
    for key, value in toy_scan(TOY_CHUNK).items():
        np.testing.assert_array_equal(one[key], value, err_msg=key)


MAP_FIELDS = len(LOCKED_FIELDS + SINGULAR_FIELDS + SPATIAL_FIELDS)
ALL_FIELDS = len(CURVES) * len(CURVE_FIELDS) + MAP_FIELDS + len(TOY_FIELDS)
PROCESS_FIELDS = PROCESS_CURVES * len(CURVE_FIELDS) + len(TOY_FIELDS)


def test_two_devices_give_the_one_device_maps(runs):
    assert runs["two_devices"]["devices"] == 2
    assert runs["two_devices"]["planar3/meta_cpu_devices"] == "None"  # XLA_FLAGS: the user chose
    assert len([k for k in runs["two_devices"] if "/" in k and "/meta_" not in k]) == ALL_FIELDS
    assert_bit_identical(runs["two_devices"], runs["one_device"], "two devices")


def test_two_processes_give_the_one_device_maps(runs):
    for label in ("process0", "process1"):
        saved = runs[label]
        assert saved["processes"] == 2 and saved["planar3/meta_processes"] == 2 and saved["devices"] == 2
        assert len([k for k in saved if "/" in k and "/meta_" not in k]) == PROCESS_FIELDS
        assert_bit_identical(saved, runs["one_device"], label)


def test_the_default_devices_give_the_one_device_maps(runs):
    assert len(jax.devices()) == _devices.CHOICE["cpu_devices"] == (os.cpu_count() or 1)
    assert_bit_identical(runs["in_process"], runs["one_device"], "default devices")


def test_each_case_spans_several_chunks_per_worker():
    for _, robot, _failures, resolution, chunk in CURVES:
        grid = ftws.joint_grid(eval(robot), resolution)
        _, rows, inner = grid.layout(chunk)
        assert math.ceil(grid.size // inner / rows) >= 5
    assert math.ceil(LOCKED["lock_resolution"] ** 2 / LOCKED["chunk_size"]) >= 5
    assert math.ceil(SINGULAR["resolution"] ** 2 / SINGULAR["chunk_size"]) >= 5


# ------------------------------------------------------------- devices
def _device_choice(env):
    code = "import jax, ftws; print(len(jax.devices()), ftws.kernel.devices.CHOICE)"
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    return run


def test_ftws_cpu_devices_sets_the_count_and_a_bad_one_is_refused():
    run = _device_choice(_env(ftws_devices=3))
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("3 ") and "FTWS_CPU_DEVICES=3" in run.stdout
    run = _device_choice(_env(ftws_devices="zero"))
    assert run.returncode != 0 and "FTWS_CPU_DEVICES" in run.stderr and "'zero'" in run.stderr


def test_the_users_jax_num_cpu_devices_is_left_alone():
    env = dict(_env(), JAX_NUM_CPU_DEVICES="3")
    run = _device_choice(env)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("3 ") and "user's choice" in run.stdout


def test_provenance_says_how_many_cpu_devices_and_why(tmp_path):
    curve = ftws.max_k_curve(ftws.Planar([1.0, 1.0, 1.0]), 1, resolution=8, bins=4, progress=False)
    path = tmp_path / "curve.h5"
    ftws.save(curve, path)
    loaded = ftws.load(path)
    assert loaded.metadata["cpu_devices"] == len(jax.devices())
    assert loaded.metadata["cpu_devices_reason"] == _devices.CHOICE["cpu_devices_reason"]


# ------------------------------------------------------------- the folds
def _digits(q, grid):
    """The grid digits (..., 2) of configurations of a 2-joint grid."""
    return jnp.round((q[..., 1:] - jnp.asarray(grid.lower)) / jnp.asarray(grid.step)).astype(jnp.int32)


def _toy_kernel(replicated, chunk):
    """Integer values with many ties, binned by another function of the grid digits: every fold at once."""
    (scale,) = replicated
    digits = _digits(chunk.points(scale.dtype), chunk.grid)  # (points, 2)
    i, j = digits[:, 0], digits[:, 1]
    value = scale * ((3 * i + 5 * j) % 4)
    cell = (i + 2 * j) % 15
    at = lambda point: chunk.points_at(point, scale.dtype)
    return {
        "max": _engine.Contribution(value, cell, at),
        "min": _engine.Contribution(value, cell, at),
        "dense": _engine.Contribution(value[:, None] * jnp.asarray([1.0, -1.0, 0.5]), payload=at),
        "or": _engine.Contribution(value > 2 * scale, cell),
    }


def _toy_grid_and_scan(chunk_size):
    grid = ftws.joint_grid(ftws.Planar([1.0, 1.0, 1.0]), (21, 17))
    folds = {
        "max": _engine.Max((15,), np.dtype(np.float64), payload=(3,)),
        "min": _engine.Min((15,), np.dtype(np.float64), payload=(3,)),
        "dense": _engine.Min((3,), np.dtype(np.float64), payload=(3,)),
        "or": _engine.Or((3, 5)),  # a 2-D cell grid, as the spatial maps' (flat cells, reshaped at the end)
    }
    with jax.enable_x64(True):
        return grid, _engine.scan(_toy_kernel, folds, grid, chunk_size, (np.float64(1.0),), name="toy_step")


def toy_scan(chunk_size):
    """The toy scan's merged carries, keyed ``toy/`` + :data:`TOY_FIELDS` (joined processes: each gets all)."""
    _, out = _toy_grid_and_scan(chunk_size)
    arrays = {"or": out["or"]}
    for key in ("max", "min", "dense"):
        arrays[key + "/value"], arrays[key + "/payload"] = out[key].value, out[key].payload
    return {"toy/" + key: np.asarray(value) for key, value in arrays.items()}


@pytest.mark.parametrize("chunk_size", [1, TOY_CHUNK, 1000])
def test_the_folds_match_brute_force_with_ties_to_the_lowest_point(chunk_size):
    grid, out = _toy_grid_and_scan(chunk_size)
    with jax.enable_x64(True):
        found = {key: np.asarray(_digits(jnp.asarray(out[key].payload), grid)) for key in ("max", "min", "dense")}
    # Brute force over the whole grid, in numpy, in point order (last joint fastest).
    i, j = (x.ravel() for x in np.meshgrid(np.arange(21), np.arange(17), indexing="ij"))
    value = ((3 * i + 5 * j) % 4).astype(float)
    cell = (i + 2 * j) % 15
    for c in range(15):
        members = np.flatnonzero(cell == c)
        assert np.sum(value[members] == value[members].max()) > 1  # ties do occur
        top, bottom = members[np.argmax(value[members])], members[np.argmin(value[members])]  # first on ties
        assert out["max"].value[c] == value[top] and out["min"].value[c] == value[bottom]
        np.testing.assert_array_equal(found["max"][c], [i[top], j[top]])
        np.testing.assert_array_equal(found["min"][c], [i[bottom], j[bottom]])
        assert out["or"].shape == (3, 5) and out["or"].ravel()[c] == np.any(value[members] > 2)
    dense = value[:, None] * np.array([1.0, -1.0, 0.5])
    winners = np.argmin(dense, axis=0)
    np.testing.assert_array_equal(out["dense"].value, dense.min(axis=0))
    np.testing.assert_array_equal(found["dense"], np.stack([i[winners], j[winners]], axis=-1))


# ------------------------------------------------------------- the merge
@pytest.mark.parametrize("op", ["max", "min"])
def test_merge_takes_the_best_value_and_the_earliest_chunk_on_ties(op):
    rng = np.random.default_rng(3)
    workers, bins = 5, 200
    best = rng.integers(0, 4, (workers, bins)).astype(float)  # many ties
    best[rng.random((workers, bins)) < 0.2] = -np.inf if op == "max" else np.inf  # workers that saw nothing
    order = np.argsort(rng.random((workers, bins)), axis=0)  # per bin, distinct chunk numbers
    payload = rng.normal(size=(workers, bins, 3))
    got_best, got_payload = _engine.best_per_bin(best, order, payload, op=op)
    sign = 1 if op == "max" else -1
    for b in range(bins):
        winner = min(range(workers), key=lambda w: (-sign * best[w, b], order[w, b]))
        assert got_best[b] == best[winner, b]
        np.testing.assert_array_equal(got_payload[b], payload[winner, b])


@pytest.mark.parametrize("n_chunks,processes", [(10, 2), (7, 3), (2, 4), (0, 2), (1, 1)])
def test_process_slabs_cover_every_chunk_once(n_chunks, processes):
    slabs = [_engine.process_slab(n_chunks, processes, i) for i in range(processes)]
    covered = [c for lo, hi in slabs for c in range(lo, hi)]
    assert covered == list(range(n_chunks))
    assert all(hi - lo <= math.ceil(n_chunks / processes) for lo, hi in slabs)  # balanced


FULL_POSE_RUNNER = textwrap.dedent("""
    import sys, jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    import ftws
    robot = ftws.DH(d=[0.34, 0, 0.4, 0, 0.4, 0, 0.126], a=[0.05] * 7, alpha=[-np.pi / 2, np.pi / 2] * 3 + [0.0],
                    task="full", length_scale=0.5)
    full = ftws.max_k_curve(robot, failures=1, resolution=3, bins=10, dtype=np.float64, progress=False)
    np.savez(sys.argv[1], devices=len(jax.devices()), max_k=full.max_k)
""")


@pytest.mark.slow  # two fresh processes compile a 7-joint full-pose scan (minutes on 2 busy cores)
def test_full_pose_scans_finish_on_several_cpu_devices(tmp_path):
    """A full-pose scan on two CPU devices finishes and gives the one-device curve.

    The full-pose kernel once batched LAPACK SVDs, which deadlocked XLA's CPU runtime on two
    devices; it is elementwise now (``measures.uses_lapack`` is False) and runs on both.  One
    process per device count computes it (a 7-joint arm, full pose, k = 1), both at once."""
    envs = {"one": _env(ftws_devices=1), "two": _env(devices=2)}
    _run_at_once(
        {
            label: ([sys.executable, "-c", FULL_POSE_RUNNER, str(tmp_path / f"{label}.npz")], env)
            for label, env in envs.items()
        },
        timeout=600,
    )
    one, two = (np.load(tmp_path / f"{label}.npz") for label in envs)
    assert int(one["devices"]) == 1 and int(two["devices"]) == 2
    assert np.isfinite(one["max_k"]).sum() > 3
    np.testing.assert_array_equal(two["max_k"], one["max_k"])


class _FakeDevice:
    def __init__(self, platform):
        self.platform = platform


@pytest.mark.parametrize("platform", ["gpu", "cuda", "rocm", "tpu", "METAL"])
def test_accelerators_get_large_chunks_and_every_device(platform):
    """The per-backend rule: on an accelerator a chunk is at least ACCELERATOR_CHUNK points (a larger
    request stays), calls carry more work, and the CPU-only one-device LAPACK rule does not apply."""
    assert _engine.chunk_size_for(1 << 15, platform) == _engine.ACCELERATOR_CHUNK
    assert _engine.chunk_size_for(_engine.ACCELERATOR_CHUNK * 4, platform) == _engine.ACCELERATOR_CHUNK * 4
    assert _engine.call_work_for(platform) == _engine.ACCELERATOR_CALL_WORK > _engine.CALL_WORK
    devices = [_FakeDevice(platform) for _ in range(4)]
    assert len(_engine.scan_devices(devices, lapack=True)) == 4


def test_cpu_keeps_the_requested_chunk_and_lapack_kernels_get_one_device():
    assert _engine.chunk_size_for(1 << 15, "cpu") == 1 << 15
    assert _engine.chunk_size_for(7, "cpu") == 7
    assert _engine.call_work_for("cpu") == _engine.CALL_WORK
    devices = [_FakeDevice("cpu") for _ in range(4)]
    assert len(_engine.scan_devices(devices, lapack=True)) == 1
    assert len(_engine.scan_devices(devices, lapack=False)) == 4


def test_a_kernels_ceiling_caps_the_chunk_on_cpu_only():
    """The m >= 4 kernel's CPU ceiling (its state must stay in cache) lowers a CPU chunk, never raises
    one, and leaves the accelerator rule alone; the closed forms (m <= 3) have none."""
    ceiling = _measures.cpu_chunk_limit(6)
    assert _measures.cpu_chunk_limit(3) is None and _measures.cpu_chunk_limit(2) is None
    assert _engine.chunk_size_for(1 << 15, "cpu", ceiling) == ceiling
    assert _engine.chunk_size_for(7, "cpu", ceiling) == 7
    assert _engine.chunk_size_for(1 << 15, "gpu", ceiling) == _engine.ACCELERATOR_CHUNK
