"""Joints that do not matter (dropped from the grids) and the warning when K is zero everywhere."""

import math
import warnings

import numpy as np
import pytest
from helpers import numpy_reduced_sigmas

import ftws
from ftws.kernel.grid import FREE_FIRST
from ftws.kernel.joints import ON_AXIS, ZERO_COLUMN, idle_joints
from ftws.results.summaries import curve_summary as summary

PANDA_BINS = 400  # benchmarks/maps.py's BINS (for the full-pose arm too)
IIWA_D = [0.36, 0, 0.42, 0, 0.4, 0, 0.126]
IIWA_ALPHA = [-math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, 0]


def iiwa(**kwargs):
    """A KUKA LBR iiwa 14 as a standard DH table: shoulder joints 1-3 and wrist joints 5-7 intersect."""
    d = kwargs.pop("d", IIWA_D)
    return ftws.DH(a=[0] * 7, d=d, alpha=IIWA_ALPHA, **kwargs)


def numpy_column_norms(robot, samples=32, seed=1):
    """max |J_j| over random configurations, from the public Jacobian and numpy."""
    q = np.random.default_rng(seed).uniform(-math.pi, math.pi, (samples, robot.n_joints))
    jac = np.asarray(ftws.jacobian(robot, q), dtype=np.float64)
    return np.abs(jac).max(axis=(0, 1))


def test_the_panda_flange_is_on_joint_7s_axis():
    panda = ftws.catalog["franka-panda"].robot
    assert idle_joints(panda) == {6: ZERO_COLUMN}
    # Independent: joint 7's Jacobian column is zero (numpy on ftws.jacobian), the others are not.
    norms = numpy_column_norms(panda)
    assert norms[6] < 1e-12 and np.all(norms[:6] > 1e-3)
    grid = ftws.joint_grid(panda, 4)
    assert grid.joints == (1, 2, 3, 4, 5) and grid.fixed[6] == 0.0


def test_panda_curve_is_the_same_without_joint_7_on_the_grid():
    panda = ftws.catalog["franka-panda"].robot
    # The grid and bins of the next test and of the benchmark's panda map (tests/test_benchmarks.py runs
    # benchmarks.maps.run_map at resolution 4, 400 bins): the dropped curve's program is compiled once for all.
    common = dict(failures=1, resolution=4, bins=PANDA_BINS, dtype=np.float64, progress=False)
    dropped = ftws.max_k_curve(panda, **common)
    gridded = ftws.max_k_curve(panda, drop_idle=False, **common)
    assert dropped.grid.joints == (1, 2, 3, 4, 5) and gridded.grid.joints == (1, 2, 3, 4, 5, 6)
    assert dropped.grid.size * 4 == gridded.grid.size
    assert np.array_equal(np.isfinite(dropped.max_k), np.isfinite(gridded.max_k))
    ok = np.isfinite(dropped.max_k)
    np.testing.assert_allclose(dropped.max_k[ok], gridded.max_k[ok], rtol=1e-12, atol=1e-14)
    assert dropped.metadata["dropped_joints"] == [
        {"joint": 1, "reason": FREE_FIRST},
        {"joint": 7, "reason": ZERO_COLUMN},
    ]
    assert [e["joint"] for e in gridded.metadata["dropped_joints"]] == [1]


def test_dropped_joints_are_in_the_summary_and_the_file(tmp_path):
    panda = ftws.catalog["franka-panda"].robot
    path = tmp_path / "panda.h5"
    curve = ftws.max_k_curve(panda, 1, resolution=4, bins=PANDA_BINS, dtype=np.float64, progress=False, cache=path)
    loaded = ftws.load(path)
    assert loaded.metadata["dropped_joints"] == curve.metadata["dropped_joints"]
    lines = dict(summary(loaded))
    assert lines["joint 7 off the grid"] == ZERO_COLUMN


def test_a_tip_off_the_last_axis_drops_nothing():
    arm = ftws.DH(a=[0, 0.3, 0.6, 0.5], d=[0.4, 0, 0, 0.1], alpha=[0, math.pi / 2, 0, -math.pi / 2], tool=(0.1, 0, 0.2))
    assert idle_joints(arm) == {}
    assert np.all(numpy_column_norms(arm) > 1e-3)
    assert idle_joints(ftws.Planar([1.0, 0.8, 0.6])) == {}
    assert ftws.joint_grid(arm, 4).joints == (1, 2, 3)


def test_a_spherical_wrist_at_the_tip_drops_all_three_for_position():
    wrist = iiwa(d=IIWA_D[:6] + [0.0])  # the tip at the wrist centre
    assert idle_joints(wrist) == {4: ZERO_COLUMN, 5: ZERO_COLUMN, 6: ZERO_COLUMN}
    norms = numpy_column_norms(wrist)
    assert np.all(norms[4:] < 1e-12) and np.all(norms[:4] > 1e-3)
    assert ftws.joint_grid(wrist, 4).joints == (1, 2, 3)


def test_full_task_drops_only_the_last_joint_when_the_tip_is_on_its_axis():
    full = iiwa(task="full", length_scale=0.5)
    assert idle_joints(full) == {6: ON_AXIS}
    # Independent: J at q and with q_7 changed, from ftws.jacobian, agree; with q_6 changed they do not.
    q = np.random.default_rng(3).uniform(-math.pi, math.pi, (8, 7))
    for joint, same in [(6, True), (5, False)]:
        turned = q.copy()
        turned[:, joint] += 1.0
        diff = np.abs(np.asarray(ftws.jacobian(full, turned)) - np.asarray(ftws.jacobian(full, q))).max()
        assert (diff < 1e-12) == same, (joint, diff)
    off = iiwa(task="full", length_scale=0.5, tool=(0.05, 0, 0))
    assert idle_joints(off) == {}


def test_idle_joints_respect_the_ranges():
    # Within the limits the test configurations stay inside them: a grid for a limited Panda still drops 7.
    panda = ftws.catalog["franka-panda"].robot
    limits = list(panda.limits)
    limits[6] = (0.5, 1.0)
    limited = ftws.DH(a=panda.a, d=panda.d, alpha=panda.alpha, convention="modified", tool=panda.tool, limits=limits)
    grid = ftws.joint_grid(limited, 3)
    assert 6 not in grid.joints and grid.fixed[6] == 0.5  # the end of its range nearest 0


def test_warns_when_the_arm_is_not_fault_tolerant():
    # The iiwa with its flange 5 cm off joint 7's axis (a_7): joint 7 stays on the grid, which is then that
    # of the benchmark's 7-DOF full-pose map (tests/test_benchmarks.py: resolution 3, 400 bins), so that one
    # 7-joint full-pose curve program, among the longest to compile, serves both.  The wrist centre is where
    # it was: joints 5-7 still intersect.
    full = ftws.DH(a=[0] * 6 + [0.05], d=IIWA_D, alpha=IIWA_ALPHA, task="full", length_scale=0.5)
    # Independent: without the elbow (joint 4) the 6 x 6 Jacobian is singular at random configurations,
    # since the shoulder and the wrist centres stay a fixed distance apart.
    q = np.random.default_rng(5).uniform(-math.pi, math.pi, (64, 7))
    sigmas = numpy_reduced_sigmas(np.asarray(ftws.jacobian(full, q), dtype=np.float64), 1)
    assert sigmas[:, 3].max() < 1e-12 and np.median(sigmas[:, [1, 5]]) > 1e-3
    with pytest.warns(UserWarning, match=r"not 1-fault tolerant for the full task \(with F = \{4\} locked"):
        curve = ftws.max_k_curve(full, 1, resolution=3, bins=PANDA_BINS, dtype=np.float64, progress=False)
    assert np.nanmax(curve.max_k) < 1e-9
    assert "not tolerant" in dict(summary(curve))


def test_no_warning_for_a_fault_tolerant_arm():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        curve = ftws.max_k_curve(iiwa(), 1, resolution=5, bins=12, dtype=np.float64, progress=False)
    assert np.nanmax(curve.max_k) > 0.01
    assert "not tolerant" not in dict(summary(curve))


def test_no_warning_when_only_the_grid_is_singular():
    # Resolution 2 puts every joint at -pi or 0: every grid configuration is a stretched or folded line
    # (rank 1), so K is zero on the grid, but the arm is fault tolerant (random configurations say so).
    arm = ftws.Planar([1.0, 1.0, 1.0, 1.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        curve = ftws.max_k_curve(arm, 1, resolution=2, bins=8, dtype=np.float64, progress=False)
    assert np.nanmax(curve.max_k) < 1e-12
    q = np.random.default_rng(0).uniform(-math.pi, math.pi, (16, 4))
    assert numpy_reduced_sigmas(np.asarray(ftws.jacobian(arm, q), dtype=np.float64), 1).min(axis=1).max() > 0.1
