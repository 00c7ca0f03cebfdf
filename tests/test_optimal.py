"""Optimal fault-tolerant Jacobians (ftws.optimal_jacobian) and the local theory behind them, against numpy."""

import itertools
import json
import math

import numpy as np
import pytest
from helpers import PUBLISHED_6X8, assert_close, numpy_reduced_sigmas

import ftws
from ftws.designs.optimal import harmonic_frame, read_jacobian, simplex_frame, write_jacobian


def numpy_rho(jac, k):
    """sqrt(det(^F J ^F J^T) / det(J J^T)) per failure set by numpy determinants, combinations order."""
    n = jac.shape[-1]
    full = np.linalg.det(jac @ np.swapaxes(jac, -1, -2))
    out = []
    for failed in itertools.combinations(range(n), k):
        kept = [c for c in range(n) if c not in failed]
        sub = jac[..., kept]
        out.append(np.sqrt(np.linalg.det(sub @ np.swapaxes(sub, -1, -2)) / full))
    return np.stack(out, axis=-1)


# ------------------------------------------------------------- the local theory (item 2)
SHAPES = [(2, 3), (2, 5), (3, 4), (3, 6), (6, 7), (6, 8), (6, 9)]


@pytest.mark.parametrize("m, n", SHAPES)
def test_rho_is_between_0_and_1_and_is_the_null_space_leverage(m, n):
    """rho_i^2 = 1 - c_i^T (J J^T)^-1 c_i (numpy), in [0, 1], for random Jacobians."""
    jac = np.random.default_rng(m * 100 + n).standard_normal((20, m, n))
    rho = np.asarray(ftws.relative_manipulability_of(jac, 1))
    leverage = np.einsum("bmi,bml,bli->bi", jac, np.linalg.inv(jac @ np.swapaxes(jac, 1, 2)), jac)
    assert_close(rho**2, 1 - leverage, atol=1e-10)
    assert np.all(rho >= 0) and np.all(rho <= 1 + 1e-12)


@pytest.mark.parametrize("m, n", SHAPES)
@pytest.mark.parametrize("k", [1, 2])
def test_squared_rho_sums_to_a_binomial_whatever_the_jacobian(m, n, k):
    """Binet-Cauchy: sum over the C(n, k) sets of rho^2 = C(n - m, k); so min rho <= the equal share."""
    if k > n - m:
        pytest.skip("k > n - m")
    jac = np.random.default_rng(7 * n + m + k).standard_normal((20, m, n))
    rho = np.asarray(ftws.relative_manipulability_of(jac, k))
    assert_close(rho, numpy_rho(jac, k), rtol=1e-8, atol=1e-12)
    assert_close(np.sum(rho**2, axis=-1), np.full(20, math.comb(n - m, k)), rtol=1e-9)
    assert np.all(rho.min(axis=-1) <= ftws.optimal_relative_manipulability(n, m, k) * (1 + 1e-12))


@pytest.mark.parametrize("m, n", SHAPES)
def test_isotropic_jacobian_reduced_sigma_and_the_k1_bound(m, n):
    """J J^T = sigma^2 I: ^i sigma_m^2 = sigma^2 - |c_i|^2 (numpy SVD), so K_1 <= sigma sqrt((n - m) / n)."""
    rng = np.random.default_rng(m + 31 * n)
    sigma = 1.7
    # Random isotropic Jacobians: sigma times m orthonormal rows of a random orthogonal matrix.
    q, _ = np.linalg.qr(rng.standard_normal((20, n, n)))
    jac = sigma * np.swapaxes(q[:, :, :m], 1, 2)
    sigmas = numpy_reduced_sigmas(jac, 1)
    assert_close(sigmas**2, sigma**2 - np.sum(jac**2, axis=1), atol=1e-10)
    assert_close(np.asarray(ftws.reduced_sigmas_of(jac, 1)), sigmas, rtol=1e-8)
    bound = ftws.optimal_fault_tolerance(n, m, sigma)
    assert np.all(np.asarray(ftws.fault_tolerance_of(jac, 1)) <= bound * (1 + 1e-12))


@pytest.mark.parametrize("m, n, k", [(2, 4, 2), (3, 5, 1), (6, 8, 1), (6, 9, 2)])
def test_signed_column_permutations_keep_every_local_measure(m, n, k):
    """J S (S a signed permutation): the same K_k, and rho of set F is rho of its image under S."""
    rng = np.random.default_rng(n * m * k)
    jac = rng.standard_normal((m, n))
    perm, signs = rng.permutation(n), rng.choice([-1.0, 1.0], n)
    moved = jac[:, perm] * signs
    assert_close(ftws.fault_tolerance_of(moved, k), ftws.fault_tolerance_of(jac, k), rtol=1e-9)
    sets = ftws.failure_sets(n, k)
    rho, rho_moved = ftws.relative_manipulability_of(jac, k), ftws.relative_manipulability_of(moved, k)
    sigma, sigma_moved = ftws.reduced_sigmas_of(jac, k), ftws.reduced_sigmas_of(moved, k)
    for c, failed in enumerate(sets):
        original = sets.index(tuple(sorted(int(perm[j]) for j in failed)))
        assert_close(rho_moved[c], rho[original], rtol=1e-9)
        assert_close(sigma_moved[c], sigma[original], rtol=1e-9)


# ------------------------------------------------------------- closed forms (joints="any")
@pytest.mark.parametrize("m", range(1, 7))
@pytest.mark.parametrize("extra", [1, 2, 3, 6])
def test_equal_norm_tight_frames_meet_both_bounds(m, extra):
    """Every m <= 6, n up to 12: J J^T = I, |c_i| = sqrt(m/n), every ^i sigma_m and rho_i = sqrt((n-m)/n)."""
    n = m + extra
    best = ftws.optimal_jacobian(m, n)
    jac = best.jacobian
    assert jac.shape == (m, n)
    assert_close(jac @ jac.T, np.eye(m), atol=1e-12)
    assert_close(np.linalg.norm(jac, axis=0), np.full(n, math.sqrt(m / n)), rtol=1e-12)
    equal = math.sqrt((n - m) / n)
    assert_close(numpy_reduced_sigmas(jac, 1), np.full(n, equal), rtol=1e-10)
    assert_close(numpy_rho(jac, 1), np.full(n, equal), rtol=1e-10)
    assert_close([best.k, best.rho_min], [equal, equal], rtol=1e-10)
    assert best.meets_bound and best.k_bound == pytest.approx(equal) and best.rho_gap < 1e-12


@pytest.mark.parametrize("m", range(1, 7))
def test_n_equals_m_plus_1_is_a_regular_simplex(m):
    jac = ftws.optimal_jacobian(m, m + 1).jacobian
    unit = jac / np.linalg.norm(jac, axis=0)
    cosines = unit.T @ unit
    assert_close(cosines[~np.eye(m + 1, dtype=bool)], np.full(m * (m + 1), -1 / m), atol=1e-12)
    assert "simplex" in ftws.optimal_jacobian(m, m + 1).method
    assert_close(simplex_frame(m) @ np.ones(m + 1), np.zeros(m), atol=1e-12)  # centred: the vertices sum to 0


def test_harmonic_frame_is_the_real_part_of_dft_rows():
    """For even m, rows of sqrt(2/n) (cos, sin)(2 pi f j / n): compare with numpy's FFT matrix."""
    m, n = 4, 9
    dft = np.fft.fft(np.eye(n)) / math.sqrt(n)  # unitary: row f is exp(-2 pi i f j / n) / sqrt(n)
    expected = math.sqrt(2) * np.vstack([dft[1].real, -dft[1].imag, dft[2].real, -dft[2].imag])
    assert_close(harmonic_frame(m, n), expected, atol=1e-12)


# ------------------------------------------------------------- revolute columns (m = 6)
@pytest.fixture(scope="module")
def revolute_8():
    return ftws.optimal_jacobian(6, 8, joints="revolute", starts=4, length_scale=0.5)


def test_revolute_6x8_meets_the_bound_like_the_published_design(revolute_8):
    """K_1 = L sqrt(2/3) and every rho = 1/2 (SPEC: the published 6 x 8 meets it); checked by numpy SVD."""
    best, scale = revolute_8, 0.5
    jac = best.jacobian
    assert best.meets_bound
    assert_close(numpy_reduced_sigmas(jac, 1), np.full(8, scale * math.sqrt(2 / 3)), rtol=1e-8)
    assert_close(numpy_rho(jac, 1), np.full(8, 0.5), rtol=1e-8)
    assert best.k_bound == pytest.approx(scale * math.sqrt(2 / 3))
    # The published design has the same singular values (to its 4 printed decimals), with L = 1.
    assert_close(
        np.linalg.svd(jac / scale, compute_uv=False), np.linalg.svd(PUBLISHED_6X8, compute_uv=False), atol=1e-3
    )
    # Revolute screws: |w| = 1 and v . w = 0 with w the angular rows over L.
    v, w = jac[:3], jac[3:] / scale
    assert_close(np.linalg.norm(w, axis=0), np.ones(8), rtol=1e-12)
    assert_close(np.sum(v * w, axis=0), np.zeros(8), atol=1e-12)
    assert max(best.certificate.values()) < 1e-10


def test_the_revolute_design_is_an_arm_with_that_jacobian(revolute_8, tmp_path):
    """The arm's own Jacobian (ftws.jacobian, forward kinematics) at its design configuration is J."""
    design = revolute_8.arm(name="opt-8")
    jac = np.asarray(ftws.jacobian(design.robot, design.design_q))
    rot = design.base[:3, :3]
    assert_close(np.vstack([rot @ jac[:3], rot @ jac[3:]]), revolute_8.jacobian, atol=1e-9)
    # Through the JSON file: read back, the same arm.
    path = write_jacobian(revolute_8, tmp_path / "J.json")
    back, scale = read_jacobian(path)
    assert scale == 0.5 and np.array_equal(back, revolute_8.jacobian)
    again = ftws.arm_from_jacobian(back, length_scale=scale)
    assert_close(again.robot.a, design.robot.a, atol=1e-12)
    assert json.loads(path.read_text())["meets_bound"] is True


def test_revolute_6x7_is_reported_below_the_bound_with_evidence():
    """No start reaches an equal-norm tight frame, and the K_1 found stays below sqrt(1/3) (numpy SVD)."""
    best = ftws.optimal_jacobian(6, 7, joints="revolute", starts=3, seed=1)
    assert not best.meets_bound
    k = numpy_reduced_sigmas(best.jacobian, 1).min()
    assert_close(best.k, k, rtol=1e-10)
    assert 0 < k < math.sqrt(1 / 3) == pytest.approx(best.k_bound)
    assert min(best.evidence["tight_frame_defect_per_start"]) > 1e-3
    assert best.certificate["|w| - 1"] < 1e-12 and best.certificate["v . w"] < 1e-12


def test_the_catalog_6x7_is_revolute_and_isotropic_with_its_stated_k():
    entry = ftws.catalog["optimal-6x7"]
    jac = np.asarray(ftws.jacobian(entry.robot, np.asarray(entry.design_q)))
    sigmas = np.linalg.svd(jac, compute_uv=False)
    assert_close(sigmas, np.full(6, math.sqrt(7 / 3)), rtol=1e-5)
    assert_close(numpy_reduced_sigmas(jac, 1).min(), entry.k_opt, rtol=1e-9)
    assert 0.45 < entry.k_opt < math.sqrt(1 / 3)


# ------------------------------------------------------------- several failures
def test_two_failures_of_a_planar_4r_reach_the_published_optimum():
    """m = 2, n = 4, k = 2: the worst rho found is 1/(2 sqrt 2) and K_2 = sqrt((1 - 1/sqrt 2) / 2), the
    values of the optimal 4R Jacobian of Ben-Gharbia et al.; equal fault tolerance (rho = 1/sqrt 6) is out
    of reach (four lines in the plane cannot all meet at equal angles)."""
    best = ftws.optimal_jacobian(2, 4, 2, starts=4)
    published = ftws.optimal_jacobian_4r()
    assert_close(best.rho_min, numpy_rho(published, 2).min(), rtol=1e-6)
    assert_close(best.rho_min, 1 / (2 * math.sqrt(2)), rtol=1e-6)
    assert_close(numpy_reduced_sigmas(best.jacobian, 2).min(), math.sqrt((1 - 1 / math.sqrt(2)) / 2), rtol=1e-5)
    assert_close(best.jacobian @ best.jacobian.T, np.eye(2), atol=1e-12)
    assert not best.meets_bound and best.rho_gap == pytest.approx(1 / math.sqrt(6) - 1 / (2 * math.sqrt(2)))


# ------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "args, kwargs, error, words",
    [
        ((7, 9), {}, ValueError, "m must be at most 6"),
        ((0, 3), {}, ValueError, "m must be an integer >= 1"),
        ((3, 3), {}, ValueError, "n must exceed m"),
        ((3, 5, 3), {}, ValueError, "failures must be between 1 and n - m"),
        ((3, 5, 1.0), {}, TypeError, "failures must be an integer"),
        ((3, 5), {"joints": "prismatic"}, ValueError, "joints must be one of"),
        ((3, 5), {"joints": "revolute"}, ValueError, "got m=3"),
        ((3, 5), {"length_scale": 2.0}, ValueError, "length_scale=2.0"),
        ((6, 7), {"joints": "revolute", "length_scale": -1.0}, ValueError, "length_scale must be"),
        ((3, 5), {"seed": -1}, ValueError, "seed must be"),
        ((6, 7), {"joints": "revolute", "starts": 0}, ValueError, "starts must be an integer >= 1"),
    ],
)
def test_bad_arguments_name_the_parameter(args, kwargs, error, words):
    with pytest.raises(error, match=words):
        ftws.optimal_jacobian(*args, **kwargs)


def test_reading_a_file_that_is_not_a_jacobian_file(tmp_path):
    path = tmp_path / "x.json"
    path.write_text('{"name": "arm"}')
    with pytest.raises(ValueError, match="not a file of ftws design"):
        read_jacobian(path)
