"""Grids split over devices and hosts give bit-identical curves (and spatial cell sets) to one device.

The multi-device and multi-process runs happen in subprocesses (a JAX
process fixes its devices at start-up): 2 forced host CPU devices, and 2
processes joined by ``jax.distributed`` on 127.0.0.1.  The merge of
per-worker carries is checked against a brute-force lexicographic choice.
"""

import math
import os
import socket
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import ftws
from ftws.kernel import sharding as _sharding

# Small grids, chunk sizes that give several chunks per worker and slabs of unequal length.
CASES = [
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
RESULT_FIELDS = ("max_k", "argmax_q", "argmax_distance", "sigmas")
# spatial_ftws: chunks of 999 points, 12 of them, so slabs and device runs are uneven too.
SPATIAL = dict(resolution=12, bins=(16, 32), critical=False, chunk_size=999)
SPATIAL_FIELDS = ("ftws", "reachable", "tolerant")

RUNNER = textwrap.dedent("""
    import sys, jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    if len(sys.argv) > 2:
        jax.distributed.initialize(coordinator_address=sys.argv[2], num_processes=int(sys.argv[3]),
                                   process_id=int(sys.argv[4]), initialization_timeout=60)
    import ftws
    out = {"devices": len(jax.devices()), "processes": jax.process_count()}
    for name, robot, failures, resolution, chunk in CASES:
        c = ftws.max_k_curve(eval(robot), failures, resolution=resolution, bins=23, chunk_size=chunk,
                             dtype=np.float64, progress=False)
        for field in FIELDS:
            out[name + "/" + field] = getattr(c, field)
        out[name + "/meta_processes"] = c.metadata["processes"]
    f = ftws.spatial_ftws(ftws.catalog["pk1996-5dof"], **SPATIAL, dtype=np.float64, progress=False)
    for field in SPATIAL_FIELDS:
        out["spatial/" + field] = getattr(f, field)
    np.savez(sys.argv[1], **out)
    if len(sys.argv) > 2:
        jax.distributed.shutdown()
""")


def _script():
    return (
        f"CASES = {CASES!r}\nFIELDS = {RESULT_FIELDS!r}\nSPATIAL = {SPATIAL!r}\nSPATIAL_FIELDS = {SPATIAL_FIELDS!r}\n"
        + RUNNER
    )


def _env(devices=1):
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    flags = env.get("XLA_FLAGS", "").replace("--xla_force_host_platform_device_count", "--ignored")
    env["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={devices}".strip()
    return env


@pytest.fixture(scope="module")
def single_device():
    curves = {
        name: ftws.max_k_curve(
            eval(robot), failures, resolution=resolution, bins=23, chunk_size=chunk, dtype=np.float64, progress=False
        )
        for name, robot, failures, resolution, chunk in CASES
    }
    spatial = ftws.spatial_ftws(ftws.catalog["pk1996-5dof"], **SPATIAL, dtype=np.float64, progress=False)
    return curves, spatial


def assert_bit_identical(saved, single_device):
    curves, spatial = single_device
    for name, curve in curves.items():
        for field in RESULT_FIELDS:
            # assert_array_equal: NaN (empty bins) equals NaN, every other value must match exactly.
            np.testing.assert_array_equal(saved[name + "/" + field], getattr(curve, field), err_msg=f"{name} {field}")
        assert np.isfinite(curve.max_k).sum() > 10
    for field in SPATIAL_FIELDS:
        np.testing.assert_array_equal(saved["spatial/" + field], getattr(spatial, field), err_msg=f"spatial {field}")
    assert spatial.ftws.any() and not spatial.ftws.all()


def test_each_case_spans_several_chunks_per_worker():
    for _, robot, _failures, resolution, chunk in CASES:
        robot = eval(robot)
        grid = ftws.joint_grid(robot, resolution)
        _, rows, inner = grid.layout(chunk)
        n_rows = grid.size // inner
        assert math.ceil(n_rows / rows) >= 5


def test_two_devices_give_the_one_device_curves(tmp_path, single_device):
    out = tmp_path / "two_devices.npz"
    subprocess.run([sys.executable, "-c", _script(), str(out)], check=True, env=_env(devices=2), timeout=240)
    saved = np.load(out)
    assert saved["devices"] == 2
    assert_bit_identical(saved, single_device)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes_give_the_one_device_curves(tmp_path, single_device):
    address = f"127.0.0.1:{_free_port()}"
    outs = [tmp_path / f"process{i}.npz" for i in range(2)]
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _script(), str(out), address, "2", str(i)],
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        for i, out in enumerate(outs)
    ]
    try:
        logs = [p.communicate(timeout=240)[0].decode(errors="replace") for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    for p, log in zip(procs, logs):
        assert p.returncode == 0, log[-3000:]
    for out in outs:
        saved = np.load(out)
        assert saved["processes"] == 2 and saved["planar3/meta_processes"] == 2
        assert_bit_identical(saved, single_device)


# ------------------------------------------------------------- the merge
def test_merge_takes_the_largest_value_and_the_earliest_chunk_on_ties():
    rng = np.random.default_rng(3)
    workers, bins = 5, 200
    best = rng.integers(0, 4, (workers, bins)).astype(float)  # many ties
    best[rng.random((workers, bins)) < 0.2] = -np.inf  # workers that saw nothing in a bin
    order = np.argsort(rng.random((workers, bins)), axis=0)  # per bin, distinct chunk numbers
    payload = rng.normal(size=(workers, bins, 3))
    got_best, got_payload = _sharding.best_per_bin(best, order, payload)
    for b in range(bins):
        winner = min(range(workers), key=lambda w: (-best[w, b], order[w, b]))
        assert got_best[b] == best[winner, b]
        np.testing.assert_array_equal(got_payload[b], payload[winner, b])


@pytest.mark.parametrize("n_chunks,processes", [(10, 2), (7, 3), (2, 4), (0, 2), (1, 1)])
def test_process_slabs_cover_every_chunk_once(n_chunks, processes):
    slabs = [_sharding.process_slab(n_chunks, processes, i) for i in range(processes)]
    covered = [c for lo, hi in slabs for c in range(lo, hi)]
    assert covered == list(range(n_chunks))
    assert all(hi - lo <= math.ceil(n_chunks / processes) for lo, hi in slabs)  # balanced
