"""The reduced-Jacobian kernel against numpy SVD and the closed-form values of Ben-Gharbia et al. 2014."""

import math

import numpy as np
import pytest
from helpers import EPS64, PUBLISHED_6X8, assert_close, numpy_reduced_sigmas

import ftws
from ftws.kernel import measures as _measures
from ftws.kernel.measures import closed_forms

RNG = np.random.default_rng(20141)


def random_planar(n, task="position"):
    return ftws.Planar(RNG.uniform(0.1, 2.0, n), task=task)


def random_dh(n, task="position"):
    return ftws.DH(
        d=RNG.uniform(-1, 1, n),
        a=RNG.uniform(0, 1.5, n),
        alpha=RNG.uniform(-np.pi, np.pi, n),
        offset=RNG.uniform(-np.pi, np.pi, n),
        task=task,
        # 0.5, as the full-pose 7-joint arm of tests/test_measures_m6.py, whose program from q this one shares
        # (a length scale is data: another value would share it too).
        length_scale=0.5 if task == "full" else None,
    )


def configurations(n, count=300):
    """Random configurations, half of them within 1e-7..1e-3 of a stretched or folded arm."""
    q = RNG.uniform(-np.pi, np.pi, (count, n))
    near = q[count // 2 :]
    near[:] = RNG.choice([0.0, np.pi], size=near.shape) + RNG.normal(size=near.shape) * 10.0 ** RNG.uniform(
        -7, -3, size=near.shape
    )
    return q


def check_against_numpy(jac, k, sigmas):
    """1e-9 relative, above the floor numpy's own SVD can resolve (64 eps sigma_max)."""
    reference = numpy_reduced_sigmas(jac, k)
    floor = 64 * EPS64 * np.linalg.svd(jac, compute_uv=False)[..., :1]
    assert np.all(np.isfinite(sigmas)) and np.all(sigmas >= 0)
    err = np.abs(sigmas - reference)
    bound = 1e-9 * reference + floor
    worst = np.argmax(err / bound)
    assert np.all(err <= bound), (sigmas.flat[worst], reference.flat[worst])


ROBOTS = [
    ("planar3", lambda: random_planar(3)),
    ("planar4", lambda: random_planar(4)),
    ("planar6", lambda: random_planar(6)),
    ("planar4-pose", lambda: random_planar(4, "pose")),
    ("planar6-pose", lambda: random_planar(6, "pose")),
    ("dh4", lambda: random_dh(4)),
    ("dh7", lambda: random_dh(7)),
    ("dh7-full", lambda: random_dh(7, "full")),
    ("dh8-full", lambda: random_dh(8, "full")),
]
# Each full-pose program compiles for 10-20 s, k = 2 of an 8-joint arm (28 failure sets) the longest.  The
# kernel's k enters only after the Jacobian's columns, which come from q here and from random 6 x 8
# Jacobians in tests/test_measures_m6.py (k = 1 and 2, near-singular and rank-deficient ones too): the
# 8-joint arm is checked from q at k = 1.  Likewise for m = 3, where every failure set's kernel is the
# same 3 x 3 Gram eigenproblem whatever k: the 7-joint arm from q at k = 1 (7 sets of 6 columns) and
# k = 4 (35 square 3 x 3 sets), each a program of its own; k = 2 and 3 (5 and 4 columns kept) from q in
# planar6-pose and from random 3 x 6 Jacobians in the raw-Jacobian test below.
FAILURES = {"dh7": (1, 4), "dh8-full": (1,)}


@pytest.mark.parametrize("name,make", ROBOTS, ids=[r[0] for r in ROBOTS])
def test_reduced_sigmas_match_numpy_svd(name, make):
    robot = make()
    n, m = robot.n_joints, robot.task_dim
    q = configurations(n)
    jac = np.asarray(ftws.jacobian(robot, q))
    for k in FAILURES.get(name, range(1, n - m + 1)):
        sigmas = ftws.reduced_sigmas(robot, q, failures=k)
        assert sigmas.shape == (q.shape[0], math.comb(n, k))
        check_against_numpy(jac, k, sigmas)
        assert_close(ftws.fault_tolerance(robot, q, failures=k), sigmas.min(axis=-1), rtol=0)


@pytest.mark.parametrize("m,n", [(2, 3), (2, 5), (3, 4), (3, 6), (4, 6), (5, 7), (6, 8)])  # m = 5: a padded Jacobi row
def test_raw_jacobians_match_numpy_including_rank_deficient(m, n):
    jac = RNG.normal(size=(400, m, n))
    # Columns 0 and n-1 nearly parallel, columns 1 and 2 exactly so: reduced Jacobians that keep only such
    # columns are (nearly) singular, where a naive lambda_min = tr/2 - sqrt(...) loses every digit.
    jac[200:, :, -1] = jac[200:, :, 0] + 1e-7 * RNG.normal(size=(200, m))
    jac[300:, :, 1] = 3 * jac[300:, :, 2]
    # 6 x 8 at k = 2: tests/test_measures_m6.py (near-singular and rank-deficient sets too); here k = 1 on
    # 1600 Jacobians (1200 more from a generator of their own, so that the module's RNG is drawn as before):
    # the batch size of tests/test_measures_m6.py, whose compiled 6 x 8 program (a canonical batch of 2048)
    # this and the isotropic-bound and published-Jacobian tests below reuse instead of compiling one of 512.
    if m == 6:
        jac = np.concatenate([jac, np.random.default_rng(68).normal(size=(1200, m, n))])
    for k in range(1, (n - m if m < 6 else 1) + 1):
        check_against_numpy(jac, k, ftws.reduced_sigmas_of(jac, k))


@pytest.mark.parametrize(
    "sigmas", [(1, 1, 1e-3), (1, 1, 0.5), (1, 1 + 1e-9, 1e-6), (1, 0.3, 0.3), (1, 1, 1), (2, 1, 1), (5, 1e-3, 1e-6)]
)
def test_3x3_with_repeated_singular_values(sigmas):
    """Repeated singular values break the trigonometric eigen formula; the m=3 path must not care."""
    u, _ = np.linalg.qr(RNG.normal(size=(50, 3, 3)))
    v, _ = np.linalg.qr(RNG.normal(size=(50, 3, 3)))
    square = u @ np.diag(sigmas) @ np.swapaxes(v, -1, -2)
    jac = np.concatenate([square, RNG.normal(size=(50, 3, 1))], axis=-1)
    got = ftws.reduced_sigmas_of(jac, 1)[:, -1]  # failure set (3,) leaves the constructed square block
    assert_close(got, np.full(50, min(sigmas)), rtol=1e-9, atol=64 * EPS64 * max(sigmas))


SPECTRA = [
    (3.0, 1.0, 0.2),
    (1.0, 0.3, 0.3),
    (1.0, 1.0, 0.01),
    (0.7, 0.7, 0.7),
    (0.0, 0.0, 0.0),
    (2.0, 0.0, 0.0),
    (1.0, 1.0, 0.0),
    (1.0, -1.0, -1.0),
    (3.0, 1.0, -2.0),
    (1.0, 1.0 - 1e-9, 1e-12),
    (1.0, 1e-8, 1e-8 + 1e-17),
]


@pytest.mark.parametrize("rotated", [True, False], ids=["rotated", "diagonal"])
@pytest.mark.parametrize("spectrum", SPECTRA, ids=str)
def test_sym3_extreme_eigenvalues_match_numpy(spectrum, rotated):
    """lambda_1 and lambda_3 of any symmetric 3 x 3 to a few eps ||A||, double and triple eigenvalues included."""
    count = 200 if rotated else 1
    basis = np.linalg.qr(RNG.normal(size=(count, 3, 3)))[0] if rotated else np.eye(3)[None]
    a = basis @ np.diag(spectrum) @ np.swapaxes(basis, -1, -2)
    a = 0.5 * (a + np.swapaxes(a, -1, -2))
    check_sym3_extremes(a)


def test_sym3_extreme_eigenvalues_of_random_symmetric_matrices():
    a = RNG.normal(size=(2000, 3, 3)) * 10.0 ** RNG.uniform(-3, 3, size=(2000, 1, 1))
    check_sym3_extremes(0.5 * (a + np.swapaxes(a, -1, -2)))


def check_sym3_extremes(a):
    entries = [a[:, i, j] for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))]
    lam1, lam3 = (np.asarray(x) for x in closed_forms._sym3_extreme_eigenvalues(*entries))
    reference = np.linalg.eigvalsh(a)
    scale = np.abs(reference).max(axis=-1)
    scale = np.where(scale > 0, scale, 1.0)  # the zero matrix: exact zeros expected
    assert_close(lam1 / scale, reference[:, 2] / scale, rtol=0, atol=16 * EPS64)
    assert_close(lam3 / scale, reference[:, 0] / scale, rtol=0, atol=16 * EPS64)


def test_cos_third_arccos_is_the_chebyshev_root():
    x = np.concatenate([np.linspace(0, 1, 10001), 1 - np.logspace(-16, -1, 200), np.logspace(-16, -1, 200)])
    assert_close(np.asarray(closed_forms._cos_third_arccos(x)), np.cos(np.arccos(x) / 3), rtol=0, atol=4 * EPS64)


def test_optimal_planar_3r_jacobian():
    """Ben-Gharbia et al. 2014: isotropic (sigma = 1) and K_1 = 1/sqrt(3) for each of the three failures."""
    jac = math.sqrt(2 / 3) * np.array([[1, -0.5, -0.5], [0, math.sqrt(3) / 2, -math.sqrt(3) / 2]])
    assert_close(np.linalg.svd(jac, compute_uv=False), [1, 1], rtol=1e-14)
    assert_close(ftws.reduced_sigmas_of(jac, 1), np.full(3, 1 / math.sqrt(3)), rtol=1e-14)


def test_published_optimal_6x8_jacobian():
    """Ben-Gharbia et al. 2014: K_1 = sqrt(2/3) and rho = 0.5 for all eight failures (4 decimals: ~1e-3)."""
    # As batches of the shapes the tests around compile for (1600 and 100 Jacobians): no new 6 x 8 programs.
    assert_close(ftws.reduced_sigmas_of(np.broadcast_to(PUBLISHED_6X8, (1600, 6, 8)), 1), math.sqrt(2 / 3), rtol=1e-3)
    assert_close(ftws.relative_manipulability_of(np.broadcast_to(PUBLISHED_6X8, (100, 6, 8)), 1), 0.5, rtol=1e-3)


@pytest.mark.parametrize("m,n", [(2, 3), (2, 5), (3, 4), (3, 7), (6, 8)])
def test_isotropic_single_failure_bound(m, n):
    """Ben-Gharbia et al. 2014: K_1 <= sigma sqrt((n - m) / n), with equality when all columns have equal norm."""
    sigma = 1.7
    # 400 frames (1600 for 6 x 8), as the raw-Jacobian test compiled for; the rest after the first 200 from
    # their own generator, so that the module's RNG (the later tests' inputs) is drawn as before.
    extra = np.random.default_rng(10 * m + n).normal(size=(1400 if m == 6 else 200, n, m))
    rows, _ = np.linalg.qr(np.concatenate([RNG.normal(size=(200, n, m)), extra]))
    jac = sigma * np.swapaxes(rows, -1, -2)  # J J^T = sigma^2 I
    # K_1 as the smallest reduced sigma: the program the raw-Jacobian test compiled for as many of them.
    k1 = ftws.reduced_sigmas_of(jac, 1).min(axis=-1)
    assert np.all(k1 <= sigma * math.sqrt((n - m) / n) * (1 + 1e-12))
    # Equal column norms: a tight frame.  The regular-simplex-like frame of m=2 is the planar optimum.
    angles = np.pi * np.arange(n) / n
    frame = sigma * math.sqrt(2 / n) * np.stack([np.cos(angles), np.sin(angles)])
    assert_close(ftws.fault_tolerance_of(frame, 1), sigma * math.sqrt((n - 2) / n), rtol=1e-12)


@pytest.mark.parametrize("m,n", [(2, 4), (3, 5), (6, 8)])
def test_relative_manipulability_matches_numpy_determinants(m, n):
    jac = RNG.normal(size=(100, m, n))
    full = np.linalg.det(jac @ np.swapaxes(jac, -1, -2))
    for k in range(1, n - m + 1):
        expected = []
        for failed in ftws.failure_sets(n, k):
            kept = [c for c in range(n) if c not in failed]
            red = jac[..., kept]
            expected.append(np.sqrt(np.linalg.det(red @ np.swapaxes(red, -1, -2)) / full))
        assert_close(ftws.relative_manipulability_of(jac, k), np.stack(expected, -1), rtol=1e-9, atol=1e-12)


def test_singular_values_match_numpy():
    robot = random_dh(7, "full")
    q = configurations(7, 50)
    expected = np.linalg.svd(np.asarray(ftws.jacobian(robot, q)), compute_uv=False)
    assert_close(ftws.singular_values(robot, q), expected, rtol=1e-10, atol=1e-13)


def test_failure_sets_are_combinations_in_order():
    assert ftws.failure_sets(4, 2) == ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


# ------------------------------------------------------------ broadcasting
@pytest.mark.parametrize("lead", [(), (1,), (7,), (2, 3), (2, 1, 4)])
def test_any_leading_batch_shape(lead):
    robot = random_planar(4)
    flat = RNG.uniform(-3, 3, (max(1, math.prod(lead)), 4))
    q = flat.reshape(lead + (4,))
    for fn, tail in ((ftws.reduced_sigmas, (6,)), (ftws.relative_manipulability, (6,)), (ftws.fault_tolerance, ())):
        out = fn(robot, q, failures=2)
        assert out.shape == lead + tail
        assert_close(out.reshape((-1,) + tail), fn(robot, flat, failures=2), rtol=1e-14)


# ------------------------------------------------------------------ dtypes
def test_float32_is_default_without_x64_and_close_to_float64():
    robot = random_planar(4)
    q = configurations(4, 200)[:100]  # generic configurations
    k32 = ftws.fault_tolerance(robot, q, failures=1, dtype=np.float32)
    k64 = ftws.fault_tolerance(robot, q, failures=1, dtype=np.float64)
    assert k32.dtype == np.float32 and k64.dtype == np.float64
    # float32: absolute error a few float32 ulps of sigma_max (documented in the README).
    smax = ftws.singular_values(robot, q)[:, 0]
    assert np.all(np.abs(k32 - k64) <= 1e-5 * smax)


def test_bad_dtype_is_rejected():
    with pytest.raises(ValueError, match="float16"):
        ftws.fault_tolerance(random_planar(3), np.zeros(3), dtype=np.float16)


# ------------------------------------------------------------- retracing
def test_new_values_do_not_retrace():
    """Robot parameters are pytree leaves and q is an argument: only structure changes retrace."""
    q = RNG.uniform(-3, 3, (16, 5))
    ftws.fault_tolerance(ftws.Planar([1.0, 1, 1, 1, 1]), q, failures=2)
    with _measures.counting() as traces:
        for lengths in ([2.0, 1, 0.5, 0.3, 0.1], [0.2, 0.4, 0.6, 0.8, 1.0]):
            ftws.fault_tolerance(ftws.Planar(lengths), RNG.uniform(-3, 3, (16, 5)), failures=2)
    assert not traces
    with _measures.counting() as traces:
        ftws.fault_tolerance(ftws.Planar([1.0, 1, 1, 1, 1]), q, failures=3)  # a new structure: one new trace
    assert traces == {("robot", "sigmas"): 1}  # K runs the sigmas' program


# -------------------------------------------------------------- bad input
@pytest.mark.parametrize("failures,match", [(0, "between 1 and n - m = 2"), (3, "got 3"), (-1, "got -1")])
def test_failures_out_of_range(failures, match):
    with pytest.raises(ValueError, match=match):
        ftws.reduced_sigmas(ftws.Planar([1, 1, 1, 1]), np.zeros(4), failures=failures)


def test_failures_must_be_integer():
    with pytest.raises(TypeError, match="1.5"):
        ftws.fault_tolerance(ftws.Planar([1, 1, 1, 1]), np.zeros(4), failures=1.5)


def test_wrong_configuration_shape():
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\).*\(3,\)"):
        ftws.fault_tolerance(ftws.Planar([1, 1, 1, 1]), np.zeros(3))


def test_raw_jacobian_failures_out_of_range():
    with pytest.raises(ValueError, match="got 2"):
        ftws.fault_tolerance_of(np.ones((2, 3)), 2)
