"""A second arm of the same structure reuses the compiled programs: link parameters and names are data.

Each jitted core counts its traces (``measures.counting``); a second arm with the same joint count, joint
types and task must add none, and its values must still be its own (checked against the measures at the
configurations found, and those against numpy SVD).
"""

import contextlib
import threading

import jax
import numpy as np
import pytest
from helpers import numpy_reduced_sigmas

import ftws
from ftws.kernel import measures
from ftws.maps import curve as curve_module
from ftws.maps.curve import within_bounds
from ftws.maps.refine import sqp
from ftws.maps.refine.sqp import maximize_k

FIRST = ftws.DH(d=[0.3, 0.0, 0.1, 0.2], a=[0.0, 0.5, 0.4, 0.1], alpha=[np.pi / 2, 0.0, np.pi / 2, 0.0], name="first")
SECOND = ftws.DH(d=[0.2, 0.1, 0.0, 0.3], a=[0.1, 0.7, 0.2, 0.3], alpha=[np.pi / 2, 0.3, -np.pi / 2, 0.5], name="second")
# Limited joints 2-4 (joint 1 does not move |p|): the refined curves and the direct maximize_k calls below then
# run one refinement program, compiled once for this file (the SQP program is most of its compiling).
WIDE = [None, (-2.0, 2.0), (-2.5, 2.5), (-3.0, 3.0)]


def curve(arm):
    return ftws.max_k_curve(arm, 1, resolution=5, bins=4, ranges=WIDE, dtype=np.float64, refine=True, progress=False)


def test_a_second_arm_of_the_same_structure_traces_nothing():
    q = np.random.default_rng(5).uniform(-np.pi, np.pi, (6, 4))
    curve(FIRST)  # compiles (or reuses) the grid step and the refinement for this structure
    ftws.reduced_sigmas(FIRST, q, 1, dtype=np.float64)
    with measures.counting() as traces:
        second = curve(SECOND)
        sigmas = ftws.reduced_sigmas(SECOND, q, 1, dtype=np.float64)
    assert not traces, dict(traces)
    # The second arm's own values, not the first's: its sigmas against numpy SVD, and each bin's K is the
    # K of that arm at the configuration reported for it.
    jac = np.asarray(ftws.jacobian(SECOND, q), np.float64)
    np.testing.assert_allclose(sigmas, numpy_reduced_sigmas(jac, 1), rtol=1e-9, atol=1e-12)
    found = np.isfinite(second.max_k)
    assert found.any()
    at_q = ftws.fault_tolerance(SECOND, second.argmax_q[found], 1, dtype=np.float64)
    np.testing.assert_allclose(second.max_k[found], at_q, rtol=1e-12)


def test_counting_scopes_nest_and_count_only_their_block():
    arm = ftws.Planar([1.0, 0.9, 0.8, 0.7, 0.6])  # a structure no other test here compiles
    with measures.counting() as outer:
        with measures.counting() as inner:
            ftws.fault_tolerance(arm, np.zeros((13, 5)), 2, dtype=np.float64)
            ftws.fault_tolerance(arm, np.ones((16, 5)), 2, dtype=np.float64)  # 13 and 16 rows: one bucket of 16
        ftws.fault_tolerance(arm, np.ones((17, 5)), 2, dtype=np.float64)  # past it, the bucket of 32: a new trace
    assert inner == {("robot", "sigmas"): 1}  # K runs the sigmas' program
    assert outer == {("robot", "sigmas"): 2}


def test_other_joint_limits_share_the_refinement_program():
    """The limits are data of the optimizer (``JointSpace``): only which joints move and which turn fully
    are its structure.  Each result stays within its own limits, and its K is the arm's K there."""
    from ftws.maps.refine.sqp import maximize_k

    wide = ftws.joint_grid(FIRST, 4, WIDE)
    narrow = ftws.joint_grid(FIRST, 4, [None, (-0.5, 0.4), (-1.0, 1.5), (-0.2, 0.3)])
    q0 = np.zeros((3, 4))
    q0[:, 1:] = [[0.1, 0.2, 0.0], [0.3, -0.5, 0.1], [-0.2, 1.0, 0.2]]
    lower, upper = np.array([0.2, 0.3, 0.4]), np.array([0.9, 0.9, 0.9])
    maximize_k(FIRST, 1, q0, lower, upper, grid=wide)
    with measures.counting() as traces:
        q, k, dist = maximize_k(SECOND, 1, q0, lower, upper, grid=narrow)
    assert not traces, dict(traces)
    inside = np.isfinite(k)
    assert inside.any()
    lo, hi = np.asarray(narrow.lower), np.asarray(narrow.upper)
    moved = q[inside][:, list(narrow.joints)]
    assert np.all((moved >= lo - 1e-12) & (moved <= hi + 1e-12))
    np.testing.assert_allclose(k[inside], ftws.fault_tolerance(SECOND, q[inside], 1, dtype=np.float64), rtol=1e-9)


@contextlib.contextmanager
def optimizer_compiles():
    """The names of the threads that ran each XLA compile (or cache load) of the SQP's program in the block."""
    threads: list[str] = []

    def listen(event, duration, **kw):
        if event == "/jax/core/compile/backend_compile_duration" and "_maximize" in str(kw.get("fun_name", "")):
            threads.append(threading.current_thread().name)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield threads
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)


# A joint space no other test refines (joint 2 limited, joint 3 turning fully): its SQP program is compiled here.
AHEAD_ARM = ftws.Planar([1.0, 0.8, 0.6], name="ahead")
AHEAD_RANGES = [None, (-2.5, 2.5), None]


def ahead_curve(refine=True):
    return ftws.max_k_curve(
        AHEAD_ARM, 1, resolution=6, bins=5, ranges=AHEAD_RANGES, dtype=np.float64, refine=refine, progress=False
    )


def test_the_optimizer_compiles_beside_the_grid_pass_and_gives_the_same_curve(monkeypatch):
    # The reference: the grid curve refined afterwards, its optimizer compiled by the refinement itself, in this
    # thread, as a function of its own (a jit of the same function would share its traces and executables).
    plain = sqp._maximize.__wrapped__

    def own_maximize(*args, **kwargs):
        return plain(*args, **kwargs)

    with monkeypatch.context() as patch:
        patch.setattr(sqp, "_maximize", jax.jit(own_maximize, static_argnames=("failures", "iterations")))
        with optimizer_compiles() as threads, measures.counting() as traces:
            grid_only = ahead_curve(refine=False)
        assert "refine" not in traces and not threads  # refine=False compiles no optimizer
        reference = within_bounds(ftws.refine_curve(grid_only))
    with optimizer_compiles() as threads, measures.counting() as traces:
        curve = ahead_curve()
    assert traces["refine"] == 1  # traced once, in the second thread; the refinement reuses it
    assert threads == ["ftws-compile-optimizer"], threads  # compiled there, and not again by the refinement
    assert not [t for t in threading.enumerate() if t.name == "ftws-compile-optimizer"] and not sqp._AHEAD
    assert curve.metadata["refine_ahead_compile_time_s"] > 0
    assert curve.metadata["refine_ahead_wall_time_s"] >= curve.metadata["refine_ahead_compile_time_s"]
    assert curve.metadata["refine_compile_time_s"] <= curve.metadata["refine_wall_time_s"]
    # Bit for bit the curve refined without the background compile.
    for field in ("max_k", "argmax_q", "argmax_distance", "sigmas"):
        np.testing.assert_array_equal(getattr(curve, field), getattr(reference, field), err_msg=field)
    assert curve.metadata["refine_starts"] == reference.metadata["refine_starts"]
    # And K is the arm's K at the configurations found (numpy SVD of its Jacobian).
    found = np.isfinite(curve.max_k)
    jac = np.asarray(ftws.jacobian(AHEAD_ARM, curve.argmax_q[found]), np.float64)
    np.testing.assert_allclose(curve.max_k[found], numpy_reduced_sigmas(jac, 1).min(axis=-1), rtol=1e-9)


@pytest.mark.parametrize("interrupt", [RuntimeError, KeyboardInterrupt])
def test_no_compile_thread_outlives_an_interrupted_grid_pass(monkeypatch, interrupt):
    def broken(*args, **kwargs):
        raise interrupt("stopped in the grid pass")

    monkeypatch.setattr(curve_module, "_grid_curve", broken)
    with pytest.raises(interrupt, match="stopped in the grid pass"):
        ahead_curve()
    assert not [t for t in threading.enumerate() if t.name == "ftws-compile-optimizer"] and not sqp._AHEAD


# A 7-joint full-pose arm (benchmarks/cases.py's DH7_FULL), mapped as tests/test_joints.py maps its full-pose
# arm (resolution 3, 400 bins, float64): one grid program of this structure for the session.
FULL7 = ftws.DH(
    d=[0.34, 0.0, 0.40, 0.0, 0.40, 0.0, 0.126],
    a=[0.05] * 7,
    alpha=[-np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, 0.0],
    task="full",
    length_scale=0.5,
)


FACTOR = 1.7
RNG = np.random.default_rng(11)
Q7 = RNG.uniform(-np.pi, np.pi, (6, 7))
STARTS7 = RNG.uniform(-np.pi, np.pi, (3, 7))


def numpy_scaled_sigmas(q):
    """The scaled arm's reduced sigmas by numpy SVD: its Jacobian is FULL7's times FACTOR, both row kinds."""
    return numpy_reduced_sigmas(FACTOR * np.asarray(ftws.jacobian(FULL7, q), np.float64), 1)


def test_a_scaled_full_pose_arm_traces_nothing_new_in_the_grid_pass():
    """``length_scale`` is data: ``arm.scaled(f)`` (every length and the length per radian times f) runs the
    first arm's grid step and measures, and its values are its own: J and K times f."""
    scaled = FULL7.scaled(FACTOR)
    options = dict(resolution=3, bins=400, dtype=np.float64, progress=False)
    ftws.max_k_curve(FULL7, 1, **options)
    ftws.reduced_sigmas(FULL7, Q7, 1, dtype=np.float64)
    with measures.counting() as traces:
        curve = ftws.max_k_curve(scaled, 1, **options)
        sigmas = ftws.reduced_sigmas(scaled, Q7, 1, dtype=np.float64)
    assert not traces, dict(traces)
    np.testing.assert_allclose(sigmas, numpy_scaled_sigmas(Q7), rtol=1e-9, atol=1e-12)
    found = np.isfinite(curve.max_k)
    assert found.sum() > 100
    expected = numpy_scaled_sigmas(curve.argmax_q[found]).min(axis=-1)
    np.testing.assert_allclose(curve.max_k[found], expected, rtol=1e-9, atol=1e-12)


@pytest.mark.slow  # the 7-joint full-pose optimizer is among the longest programs to compile (about 2 minutes)
def test_a_scaled_full_pose_arm_shares_the_optimizer():
    scaled = FULL7.scaled(FACTOR)
    lower, upper = np.array([0.3, 0.4, 0.5]), np.array([0.5, 0.6, 0.7])
    maximize_k(FULL7, 1, STARTS7, lower, upper, grid=ftws.joint_grid(FULL7, 3))
    with measures.counting() as traces:
        q, k, _ = maximize_k(scaled, 1, STARTS7, FACTOR * lower, FACTOR * upper, grid=ftws.joint_grid(scaled, 3))
    assert not traces, dict(traces)
    feasible = np.isfinite(k)
    assert feasible.any()
    np.testing.assert_allclose(k[feasible], numpy_scaled_sigmas(q[feasible]).min(axis=-1), rtol=1e-9)
