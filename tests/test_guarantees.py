"""What docs/guarantees.md promises and nothing more: the float64 accuracy floor, signed DH lengths, leftover locks."""

from __future__ import annotations

import dataclasses
import fcntl
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import ftws
from ftws.io import atomic

F64 = np.float64


def numpy_reduced_sigmas(jac, failures):
    """The smallest singular value of J with each failure set's columns removed, by numpy's SVD."""
    sets = ftws.failure_sets(jac.shape[-1], failures)
    columns = [np.linalg.svd(np.delete(jac, list(f), axis=-1), compute_uv=False)[..., -1] for f in sets]
    return np.stack(columns, axis=-1)


def near_singular_configurations(center, seed):
    # configurations ever closer to `center`, where some reduced Jacobian loses rank: sigma_min runs from
    # about sigma_max down to about 1e-11 sigma_max
    rng = np.random.default_rng(seed)
    center = np.asarray(center, dtype=F64)
    return np.concatenate([center + rng.uniform(-1, 1, (40, center.size)) * 10.0**-e for e in range(12)])


# the stretched planar arm (q = 0) and, for the Panda, q2 = 0: joints 1 and 3 on one axis, so the
# arm locked at any other joint keeps two collinear columns
PANDA_SINGULAR = [0.3, 0.0, 0.2, -1.5, 0.4, 1.6, 0.1]
PANDA_FULL = dataclasses.replace(ftws.catalog["franka-panda"].robot, task="full", length_scale=0.5)


@pytest.mark.parametrize(
    "robot, center, absolute",
    [
        (ftws.Planar([1.0, 0.8, 0.5]), [0.0] * 3, 1e-14),  # 2 rows: the squared-minor closed form
        (ftws.Planar([1.0, 0.7, 0.6, 0.4]), [0.0] * 4, 1e-14),
        (ftws.Planar([1.0, 0.8, 0.5, 0.3], task="pose"), [0.0] * 4, 1e-14),  # 3 rows
        (ftws.catalog["pk1996-5dof"].robot, [0.0] * 5, 1e-14),  # 3 rows, spatial
        (PANDA_FULL, PANDA_SINGULAR, 1e-12),  # 6 rows: Gram eigenvalues and rank-one downdates
    ],
    ids=["planar-3r", "planar-4r", "planar-4r-pose", "pk1996-5dof", "panda-full"],
)
def test_float64_reduced_sigmas_meet_the_stated_floor(robot, center, absolute):
    # The promise: |error| <= 1e-9 sigma_min + `absolute` sigma_max against numpy's SVD of the Jacobian at
    # the same configuration.  Not 1e-9 relative all the way down: the rounding of J's entries alone (a
    # few eps sigma_max) moves sigma_min by 2e-8 relative at sigma_min = 5e-9 sigma_max.
    q = near_singular_configurations(center, seed=robot.n_joints)
    sigmas = ftws.reduced_sigmas(robot, q, 1, dtype=F64)
    jac = np.asarray(ftws.jacobian(robot, q))
    expected = numpy_reduced_sigmas(jac, 1)
    sigma_max = np.linalg.svd(jac, compute_uv=False)[..., :1]
    assert np.all(np.abs(sigmas - expected) <= 1e-9 * expected + absolute * sigma_max)
    # and the relative promise where it is made: sigma_min >= 1e-6 sigma_max
    regular = expected >= 1e-6 * sigma_max
    assert regular.sum() > 100 and (expected < 1e-6 * sigma_max).sum() > 100  # both sides are exercised
    assert np.all(np.abs(sigmas - expected)[regular] <= 1e-9 * expected[regular])


def test_negative_dh_lengths_are_signed_offsets_and_accepted():
    # Standard DH: T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i); a negative a or d is a step against the
    # axis, a legitimate table entry (manufacturers' tables have them), unlike a negative planar link.
    d, a, alpha = np.array([-0.3, 0.2, -0.1]), np.array([-1.0, 0.5, -0.7]), np.array([1.5, 0.0, 0.4])
    arm = ftws.DH(d=d, a=a, alpha=alpha)
    q = np.random.default_rng(1).uniform(-np.pi, np.pi, (5, 3))

    def link(theta, d_i, a_i, alpha_i):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha_i), np.sin(alpha_i)
        return np.array(
            [[ct, -st * ca, st * sa, a_i * ct], [st, ct * ca, -ct * sa, a_i * st], [0, sa, ca, d_i], [0, 0, 0, 1]]
        )

    for row, tip in zip(q, np.asarray(ftws.position(arm, q))):
        frame = np.eye(4)
        for i in range(3):
            frame = frame @ link(row[i], d[i], a[i], alpha[i])
        np.testing.assert_allclose(tip, frame[:3, 3], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match=r"link lengths must be >= 0, got -1.0"):
        ftws.Planar([1.0, -1.0, 1.0])


def test_guarantees_page_says_what_holds():
    text = " ".join((Path(__file__).parents[1] / "docs" / "guarantees.md").read_text().split())
    assert "reject non-finite or negative link lengths" not in text  # negative DH a and d are accepted
    assert "1e-9 sigma_min + 1e-14 sigma_max" in text
    assert "killed by a signal" in text  # SIGTERM outside a write leaves the lock file too


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals and flock")
def test_a_run_ended_by_sigterm_while_computing_leaves_an_unlocked_empty_lock_that_the_next_run_removes(tmp_path):
    target = tmp_path / "result.h5"
    holder = textwrap.dedent(
        f"""
        import sys, time
        from ftws.io import atomic
        with atomic.target_lock({str(target)!r}):
            print("locked", flush=True)
            time.sleep(60)  # computing: the cache holds the lock, no write is under way
        """
    )
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1]))
    with subprocess.Popen([sys.executable, "-c", holder], stdout=subprocess.PIPE, text=True, env=env) as proc:
        try:
            assert proc.stdout.readline().strip() == "locked"
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(timeout=60) == -signal.SIGTERM
        finally:
            proc.kill()
    lock = atomic.lock_path(target)
    assert lock.exists() and lock.stat().st_size == 0  # what the page now says SIGTERM can leave
    fd = os.open(lock, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # unlocked: the kernel dropped the flock with the process
    finally:
        os.close(fd)
    with atomic.target_lock(target):
        pass
    assert not lock.exists()
