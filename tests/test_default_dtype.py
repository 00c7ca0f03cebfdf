"""float32 is the default precision: checked in a fresh interpreter, where x64 is off.

Every other test runs with ``jax_enable_x64`` switched on for the whole
process (tests/conftest.py), so without a separate process nothing would
notice if the default quietly became float64 (or if float64 leaked out of a
``dtype=np.float64`` call into later default ones).
"""

import json
import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import json, sys

    import h5py
    import jax
    import numpy as np

    import ftws

    report = {"x64_at_start": bool(jax.config.jax_enable_x64)}
    robot = ftws.Planar([1.0, 0.8, 0.5, 0.3])
    rng = np.random.default_rng(7)
    q = rng.uniform(-np.pi, np.pi, (200, 4))

    # The reference, all in numpy float64: column i of the planar Jacobian is p - p_i turned by
    # +90 degrees, and K_1 the smallest singular value over the Jacobians with one column removed.
    phi = np.cumsum(q, axis=-1)
    links = np.asarray(robot.lengths) * np.stack([np.cos(phi), np.sin(phi)], axis=-2)  # (N, 2, n)
    tails = np.cumsum(links[..., ::-1], axis=-1)[..., ::-1]  # p - p_i
    jac = np.stack([-tails[:, 1], tails[:, 0]], axis=-2)
    full = np.linalg.svd(jac, compute_uv=False)
    reduced = np.stack(
        [np.linalg.svd(np.delete(jac, f, axis=-1), compute_uv=False)[:, -1] for f in range(4)], axis=-1
    )
    reference = reduced.min(axis=-1)
    # Well conditioned: K well above float32's absolute floor (eps32 * sigma_max).
    good = reference > 0.05 * full[:, 0]

    k32 = ftws.fault_tolerance(robot, q, 1)
    report["k_dtype"] = str(k32.dtype)
    report["jacobian_dtype"] = str(np.asarray(ftws.jacobian(robot, q)).dtype)
    report["well_conditioned"] = int(good.sum())
    report["k_max_rel_err"] = float(np.max(np.abs(k32[good] - reference[good]) / reference[good]))

    k64 = ftws.fault_tolerance(robot, q, 1, dtype=np.float64)
    report["k64_dtype"] = str(k64.dtype)
    report["k64_max_rel_err"] = float(np.max(np.abs(k64[good] - reference[good]) / reference[good]))
    # The float64 call switched x64 on only for itself: the default is float32 again.
    report["k_after_dtype"] = str(ftws.fault_tolerance(robot, q, 1).dtype)
    report["x64_at_end"] = bool(jax.config.jax_enable_x64)

    curve = ftws.max_k_curve(robot, 1, resolution=16, bins=10, progress=False)
    report["curve_dtype"] = curve.dtype
    # The arrays are stored as float64 whatever the precision; computed in float32, every value is
    # a float32 number.
    finite = curve.max_k[np.isfinite(curve.max_k)]
    report["curve_filled_bins"] = int(finite.size)
    report["curve_values_are_float32"] = bool(np.all(finite.astype(np.float32) == finite))
    path = ftws.save(curve, sys.argv[1])
    with h5py.File(path, "r") as f:
        report["file_inputs_dtype"] = str(f["inputs"].attrs["dtype"])
        report["file_request_dtype"] = json.loads(f.attrs["request"])["dtype"]
    report["loaded_dtype"] = ftws.load(path).dtype
    print("REPORT " + json.dumps(report))
    """
)


def test_float32_is_the_default_without_x64(tmp_path):
    # The same environment (PYTHONPATH included, so this checkout's ftws is imported), minus
    # anything that would switch x64 on from outside.
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path / "curve.h5")],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    (line,) = [line for line in done.stdout.splitlines() if line.startswith("REPORT ")]
    report = json.loads(line.removeprefix("REPORT "))

    assert report["x64_at_start"] is False and report["x64_at_end"] is False
    assert report["k_dtype"] == "float32" and report["jacobian_dtype"] == "float32"
    assert report["well_conditioned"] > 100
    assert report["k_max_rel_err"] < 1e-5, report
    assert report["k64_dtype"] == "float64" and report["k64_max_rel_err"] < 1e-12, report
    assert report["k_after_dtype"] == "float32"

    assert report["curve_dtype"] == "float32"
    assert report["curve_filled_bins"] >= 8 and report["curve_values_are_float32"]
    assert report["file_inputs_dtype"] == "float32"
    assert report["file_request_dtype"] == "float32"
    assert report["loaded_dtype"] == "float32"


def test_float32_maps_of_a_dh_arm_run_with_x64_switched_on():
    """dtype=np.float32 in a process that switched x64 on (as this one has): the float32 kernels stay
    float32 (a float64 constant once made K float64 and the scan refused its float32 carry), and each
    bin's K is numpy's SVD K at the bin's configuration to float32 accuracy."""
    import jax
    import numpy as np

    import ftws

    assert jax.config.jax_enable_x64
    arm = ftws.catalog["pk1996-5dof"].robot
    curve = ftws.max_k_curve(arm, 1, resolution=6, bins=20, dtype=np.float32, progress=False)
    section = ftws.max_k_map(arm, 1, resolution=6, bins=(6, 8), dtype=np.float32, progress=False)
    for k, q in ((curve.max_k, curve.argmax_q), (section.max_k.ravel(), section.argmax_q.reshape(-1, 5))):
        hit = np.isfinite(k)
        assert hit.sum() > 5
        jac = ftws.jacobian(arm, q[hit].astype(np.float64))
        reduced = [np.linalg.svd(np.delete(jac, f, axis=-1), compute_uv=False)[:, -1] for f in range(5)]
        sigma_max = np.linalg.svd(jac, compute_uv=False)[:, 0]
        np.testing.assert_array_less(np.abs(k[hit] - np.min(reduced, axis=0)), 1e-5 * sigma_max)
