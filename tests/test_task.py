"""Task-specific fault tolerance, checked by simulation: lock a joint, follow the rest of the path.

The simulator below is the test's own: planar forward kinematics written out in numpy and a plain
Newton continuation of the reduced arm (the joint that locked held), each path step cut into
sub-steps.  It knows nothing of annuli, margins or the map.

The documented path a unit-link 3R can follow: the straight segment from (0.8, 0.5) to (1.8, 0.5),
inside the workspace (|p| from 0.94 to 1.87, reach 3), through points where locally fault-tolerant
postures exist.  The path no posture survives runs through the base point p = 0: with joint 2 locked
at any angle the arm left is a 2R (|a_1 + a_2 e^{i theta_2}|, a_3) whose reachable annulus holds 0
only on its inner boundary (when |a_1 + a_2 e^{i theta_2}| = a_3), a singularity.
"""

import numpy as np
import pytest

import ftws
from ftws.cli import main as cli
from ftws.maps import task
from ftws.plot.results import plot
from ftws.results.summaries import task_summary

UNIT = [1.0, 1.0, 1.0]
FOLLOWABLE = np.column_stack([np.linspace(0.8, 1.8, 24), np.full(24, 0.5)])
THROUGH_BASE = np.column_stack([np.linspace(1.2, -1.2, 25), np.linspace(0.3, -0.3, 25)])  # point 12 is p = 0


# ------------------------------------------------------------------ the simulator
def tip(lengths, q):
    phi = np.cumsum(q)
    return np.array([np.sum(lengths * np.cos(phi)), np.sum(lengths * np.sin(phi))])


def planar_jacobian(lengths, q):
    phi = np.cumsum(q)
    links = np.stack([lengths * np.cos(phi), lengths * np.sin(phi)])  # (2, n)
    tails = np.cumsum(links[:, ::-1], axis=1)[:, ::-1]  # p - p_i
    return np.stack([-tails[1], tails[0]])


def follow_locked(lengths, q, locked, targets, substeps=6, iterations=30, tol=1e-10, sigma_floor=1e-4):
    """Follow ``targets`` from posture q with joint ``locked`` held: True if every target is reached.

    Stuck: Newton does not reach a sub-step's target, a joint jumps by more than a quarter turn (another
    branch), or the reduced Jacobian's sigma_min drops below ``sigma_floor`` (a singularity).
    """
    lengths = np.asarray(lengths, float)
    q = np.array(q, float)
    free = [i for i in range(len(q)) if i != locked]
    here = tip(lengths, q)
    for target in targets:
        for s in range(1, substeps + 1):
            goal = here + (target - here) * s / substeps
            start = q.copy()
            for _ in range(iterations):
                residual = goal - tip(lengths, q)
                if np.linalg.norm(residual) < tol / 10:
                    break
                q[free] += np.linalg.lstsq(planar_jacobian(lengths, q)[:, free], residual, rcond=None)[0]
            sigma = np.linalg.svd(planar_jacobian(lengths, q)[:, free], compute_uv=False)[-1]
            jump = np.max(np.abs(np.angle(np.exp(1j * (q - start)))))
            if np.linalg.norm(goal - tip(lengths, q)) > tol or jump > np.pi / 2 or sigma < sigma_floor:
                return False
        here = target
    return True


@pytest.fixture(scope="module")
def followable():
    return ftws.task_fault_tolerance(ftws.Planar(UNIT), FOLLOWABLE, resolution=72, max_step=2)


# ------------------------------------------------------------------ the trajectory
def test_every_posture_of_the_trajectory_survives_every_single_failure(followable):
    result = followable
    assert result.trajectory is not None and result.trajectory.shape == (24, 3)
    assert np.abs(ftws.position(result.robot, result.trajectory) - FOLLOWABLE).max() < 1e-12
    # Continuous: small joint steps between path points.
    assert np.max(np.abs(np.angle(np.exp(1j * np.diff(result.trajectory, axis=0))))) < np.radians(20)
    for i, q in enumerate(result.trajectory):
        for j in range(3):
            assert follow_locked(UNIT, q, j, FOLLOWABLE[i + 1 :]), (i, j)


def test_the_intervals_hold_the_trajectory_and_their_ends_are_acceptable_edges(followable):
    result = followable
    lo, hi = result.intervals[..., 0], result.intervals[..., 1]
    assert np.all(lo <= result.trajectory + 1e-12) and np.all(result.trajectory <= hi + 1e-12)
    assert np.all(hi - lo > 0)
    # Just inside an interval's end the posture survives every failure; just outside, some joint gets stuck
    # (or the sheet ends there).  The ends are where theta_j leaves its interval along beta.
    step = 0.05
    for i in (0, 8, 16):
        beta = result.trajectory_beta[i]
        for direction in (-1, 1):
            run = beta + direction * np.arange(0, 2 * np.pi, 0.01)
            theta, margin = task.cell_state(result, result.sheet, np.full(run.shape, i), run)
            ok = np.all(margin > 0, axis=-1)
            end = int(np.argmin(ok)) if not ok.all() else None
            if end is None or end * 0.01 < 2 * step:
                continue
            edge = run[end]
            inside, _ = task.cell_state(result, result.sheet, np.array([i]), np.array([edge - direction * step]))
            assert all(follow_locked(UNIT, inside[0], j, FOLLOWABLE[i + 1 :]) for j in range(3)), (i, direction)
            assert np.all(inside[0] >= lo[i] - 1e-9) and np.all(inside[0] <= hi[i] + 1e-9)
            outside, _ = task.cell_state(result, result.sheet, np.array([i]), np.array([edge + direction * step]))
            if np.isfinite(outside).all():
                assert not all(follow_locked(UNIT, outside[0], j, FOLLOWABLE[i + 1 :]) for j in range(3))


def test_postures_marked_unacceptable_get_stuck_and_acceptable_ones_finish(followable):
    result = followable
    rng = np.random.default_rng(1)
    margin, local = result.margin, result.local_margin
    with np.errstate(invalid="ignore"):
        # Clearly failing joint, regular start (the failure comes later along the path).
        bad = np.argwhere((margin < -0.05) & (local > 0.05))
        good = np.argwhere(np.all(margin > 0.05, axis=-1))
    assert len(bad) > 10 and len(good) > 10
    for s, i, b, j in bad[rng.choice(len(bad), 8, replace=False)]:
        q = result.theta[s, i, b]
        assert not follow_locked(UNIT, q, j, FOLLOWABLE[i + 1 :]), (s, i, b, j)
    for s, i, b in good[rng.choice(len(good), 6, replace=False)]:
        q = result.theta[s, i, b]
        assert all(follow_locked(UNIT, q, j, FOLLOWABLE[i + 1 :]) for j in range(3)), (s, i, b)


def test_postures_solve_the_inverse_kinematics_on_both_sheets(followable):
    result = followable
    s, i, b = np.nonzero(result.reachable)
    q = result.theta[s, i, b]
    assert np.abs(ftws.position(result.robot, q) - FOLLOWABLE[i]).max() < 1e-12
    assert np.allclose(np.angle(np.exp(1j * (q.sum(-1) - result.beta[b]))), 0, atol=1e-12)  # beta = phi
    assert np.all(q[s == 0, 1] >= 0) and np.all(q[s == 1, 1] <= 0)
    # A cell is unreachable exactly when the wrist is out of the (a_1, a_2) annulus.
    wrist = FOLLOWABLE[:, None, :] - np.stack([np.cos(result.beta), np.sin(result.beta)], -1)[None]
    assert np.array_equal(result.reachable[0], np.linalg.norm(wrist, axis=-1) <= 2.0)


# ------------------------------------------------------------------ no trajectory
def test_a_path_through_the_base_has_no_fault_tolerant_trajectory():
    result = ftws.task_fault_tolerance(ftws.Planar(UNIT), THROUGH_BASE, resolution=48)
    assert result.trajectory is None and result.intervals is None
    assert result.failure_alpha == 0.0 and result.blocked_alpha == 0.0
    assert not result.acceptable[:, :12].any()
    assert "no fault-tolerant trajectory exists" in dict(task_summary(result))["trajectory"]
    # Joint 2 locked: the simulation gets stuck before the base point, whatever the posture.
    for b in range(0, 48, 12):
        q = result.theta[0, 0, b]
        if np.isfinite(q).all():
            assert not follow_locked(UNIT, q, 1, THROUGH_BASE[1:])


# ------------------------------------------------------------------ continuation
def test_continuation_agrees_with_the_closed_form_away_from_the_boundary():
    path = FOLLOWABLE[::4]
    result = ftws.task_fault_tolerance(ftws.Planar(UNIT), path, resolution=18, method="continuation", max_step=1)
    assert result.parametrisation == "beta = theta_1"
    s, i, b = np.nonzero(result.reachable)
    q = result.theta[s, i, b]
    assert np.abs(ftws.position(result.robot, q) - path[i]).max() < 1e-8
    assert np.allclose(np.angle(np.exp(1j * (q[:, 0] - result.beta[b]))), 0, atol=1e-9)
    closed = np.stack([np.asarray(task.margins_3r(np.asarray(UNIT), path, k, qk)[0]) for k, qk in zip(i, q)])
    clear = np.abs(closed) > 0.02
    assert clear.sum() > 100
    assert np.array_equal((closed > 0)[clear], (result.margin[s, i, b] > 0)[clear])
    if result.trajectory is not None:
        for k, qk in enumerate(result.trajectory):
            for j in range(3):
                assert follow_locked(UNIT, qk, j, path[k + 1 :]), (k, j)


# ------------------------------------------------------------------ files, plot, CLI, errors
def test_save_load_cache_and_plot(tmp_path, followable):
    file = ftws.save(followable, tmp_path / "t.h5")
    loaded = ftws.load(file)
    for name in ("theta", "margin", "local_margin", "trajectory", "intervals", "path", "beta"):
        assert np.array_equal(getattr(loaded, name), getattr(followable, name), equal_nan=True), name
    assert loaded.sheet == followable.sheet and loaded.bottleneck == followable.bottleneck
    fig = plot(loaded, tmp_path / "t.png")
    assert len(fig.axes) == 3 and (tmp_path / "t.png").stat().st_size > 0
    cache = tmp_path / "c.h5"
    first = ftws.task_fault_tolerance(ftws.Planar(UNIT), THROUGH_BASE[:6], resolution=12, cache=cache)
    again = ftws.task_fault_tolerance(ftws.Planar(UNIT), THROUGH_BASE[:6], resolution=12, cache=cache)
    assert (first.metadata["cache"], again.metadata["cache"]) == ("miss", "hit")


def test_cli_writes_h5_and_png_and_errors_in_one_line(capsys, tmp_path):
    points = tmp_path / "path.csv"
    points.write_text("x,y\n" + "\n".join(f"{x},{y}" for x, y in FOLLOWABLE[::4]))
    out = tmp_path / "r.h5"
    assert cli.main(["task", "planar:1,1,1", str(points), "-b", "24", "-o", str(out), "-q"]) == 0
    assert out.exists() and out.with_suffix(".png").exists()
    assert ftws.load(out).path.shape == (6, 2)
    capsys.readouterr()
    assert cli.main(["task", "planar:1,1,1,1", str(points)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "n = m + 1" in err
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3\n4,5,6\n")
    assert cli.main(["task", "planar:1,1,1", str(bad), "-o", str(tmp_path / "b.h5")]) == 2
    assert "PATHFILE" in capsys.readouterr().err


def test_bad_input_is_an_error_naming_it():
    arm = ftws.Planar(UNIT)
    with pytest.raises(ValueError, match="n = m \\+ 1"):
        ftws.task_fault_tolerance(ftws.Planar([1, 1, 1, 1]), FOLLOWABLE)
    with pytest.raises(ValueError, match="failures"):
        ftws.task_fault_tolerance(ftws.Planar([1, 1, 1, 1]), FOLLOWABLE, failures=2)
    with pytest.raises(ValueError, match="path"):
        ftws.task_fault_tolerance(arm, np.zeros((5, 3)))
    with pytest.raises(ValueError, match="resolution"):
        ftws.task_fault_tolerance(arm, FOLLOWABLE, resolution=(10, 36))
    with pytest.raises(ValueError, match="max_step"):
        ftws.task_fault_tolerance(arm, FOLLOWABLE, max_step=0)
    with pytest.raises(ValueError, match="method"):
        ftws.task_fault_tolerance(arm, FOLLOWABLE, method="magic")
    limited = ftws.Planar(UNIT, limits=[None, (-2.0, 2.0), None])
    with pytest.raises(ValueError, match="joint limits \\(joints 2\\)"):
        ftws.task_fault_tolerance(limited, FOLLOWABLE)
    full_turns = ftws.Planar(UNIT, limits=[(-np.pi, np.pi)] * 3)  # a full turn is no limit
    assert ftws.task_fault_tolerance(full_turns, FOLLOWABLE, resolution=24).path.shape == FOLLOWABLE.shape


def test_a_callable_path_is_sampled_at_a_points():
    result = ftws.task_fault_tolerance(
        ftws.Planar(UNIT), lambda a: np.array([0.8 + a, 0.5]), resolution=(7, 24), max_step=2
    )
    assert result.path.shape == (7, 2)
    assert np.allclose(result.path[:, 0], np.linspace(0.8, 1.8, 7))


# ------------------------------------------------------------------ a spatial arm, continuation
SPATIAL_D, SPATIAL_A, SPATIAL_ALPHA = [0.0, 0.3, 0.0, 0.2], [0.5, 0.6, 0.5, 0.4], [np.pi / 2, -np.pi / 2, np.pi / 2, 0]
SPATIAL = ftws.DH(d=SPATIAL_D, a=SPATIAL_A, alpha=SPATIAL_ALPHA)


def dh_tip(q, d=SPATIAL_D, a=SPATIAL_A, alpha=SPATIAL_ALPHA):
    """Standard DH: the product of Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), in numpy; the last origin."""
    frame = np.eye(4)
    for theta, di, ai, al in zip(q, d, a, alpha):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(al), np.sin(al)
        frame = frame @ np.array(
            [[ct, -st * ca, st * sa, ai * ct], [st, ct * ca, -ct * sa, ai * st], [0, sa, ca, di], [0, 0, 0, 1]]
        )
    return frame[:3, 3]


def dh_jacobian(q, h=1e-6):
    """Central differences of dh_tip."""
    return np.stack([(dh_tip(q + h * e) - dh_tip(q - h * e)) / (2 * h) for e in np.eye(len(q))], axis=1)


def follow_locked_spatial(q, locked, targets, substeps=6, iterations=30, tol=1e-10, sigma_floor=1e-4):
    """follow_locked for the spatial arm: numpy DH kinematics, the same Newton continuation."""
    q = np.array(q, float)
    free = [i for i in range(len(q)) if i != locked]
    here = dh_tip(q)
    for target in targets:
        for s in range(1, substeps + 1):
            goal = here + (target - here) * s / substeps
            start = q.copy()
            for _ in range(iterations):
                residual = goal - dh_tip(q)
                if np.linalg.norm(residual) < tol / 10:
                    break
                q[free] += np.linalg.solve(dh_jacobian(q)[:, free], residual)
            jump = np.max(np.abs(np.angle(np.exp(1j * (q - start)))))
            sigma = np.linalg.svd(dh_jacobian(q)[:, free], compute_uv=False)[-1]
            if np.linalg.norm(goal - dh_tip(q)) > tol or jump > np.pi / 2 or sigma < sigma_floor:
                return False
        here = target
    return True


def test_a_spatial_4r_trajectory_by_continuation_survives_every_single_failure():
    q0 = np.array([0.3, 0.6, -0.9, 0.8])
    path = dh_tip(q0) + np.linspace(0, 1, 6)[:, None] * np.array([0.15, 0.1, -0.1])
    result = ftws.task_fault_tolerance(SPATIAL, path, resolution=24, max_step=2, beta_joint=4)
    assert result.method == "continuation" and result.parametrisation == "beta = theta_4"
    s, i, b = np.nonzero(result.reachable)
    q = result.theta[s, i, b]
    assert np.abs(ftws.position(SPATIAL, q) - path[i]).max() < 1e-8
    assert abs(dh_tip(q[0]) - path[i[0]]).max() < 1e-8  # the numpy model is the same arm
    assert np.allclose(np.angle(np.exp(1j * (q[:, 3] - result.beta[b]))), 0, atol=1e-9)
    assert result.trajectory is not None
    assert np.abs(ftws.position(SPATIAL, result.trajectory) - path).max() < 1e-9
    for k, qk in enumerate(result.trajectory):
        for j in range(4):
            assert follow_locked_spatial(qk, j, path[k + 1 :]), (k, j)
    with np.errstate(invalid="ignore"):
        good = np.argwhere(np.all(result.margin > 0.02, axis=-1))
    for s, i, b in good[:: max(1, len(good) // 5)]:
        assert all(follow_locked_spatial(result.theta[s, i, b], j, path[i + 1 :]) for j in range(4))
