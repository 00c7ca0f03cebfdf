"""Gough-Stewart platforms: the model and the published local results, against numpy and closed forms."""

import itertools
import math

import numpy as np
import pytest

import ftws
from ftws.platforms import designs, model

RNG = np.random.default_rng(7)


def random_platform(n, rng=RNG):
    """A platform with n struts: base points on a unit circle, platform points on a smaller one, jittered."""
    t = np.sort(rng.uniform(0, 2 * np.pi, n))
    a = np.stack([np.cos(t), np.sin(t), rng.uniform(-0.1, 0.1, n)], axis=-1)
    s = t + rng.uniform(0.3, 0.9, n)
    b = np.stack([0.6 * np.cos(s), 0.6 * np.sin(s), rng.uniform(-0.1, 0.1, n)], axis=-1)
    return ftws.StewartPlatform(a, b, stroke=(0.3, 3.0), home=[0, 0, 1.0, 0, 0, 0])


def random_poses(count, rng=RNG):
    return np.concatenate([rng.uniform(-0.2, 0.2, (count, 2)), rng.uniform(0.8, 1.2, (count, 1)),
                           rng.uniform(-0.3, 0.3, (count, 3))], axis=-1)  # fmt: skip


def numpy_m(gsp, pose):
    """M from the definition, one pose at a time: rows [u_i, (R b_i) x u_i / L]."""
    p, r = model.as_pose(pose)
    rows = []
    for a, b in zip(gsp.base, gsp.platform):
        s = p + r @ b - a
        u = s / np.linalg.norm(s)
        rows.append(np.concatenate([u, np.cross(r @ b, u) / gsp.length_scale]))
    return np.asarray(rows)


def numpy_rho(m, failed):
    kept = [i for i in range(len(m)) if i not in failed]
    return math.sqrt(max(np.linalg.det(m[kept].T @ m[kept]), 0.0) / np.linalg.det(m.T @ m))


def numpy_sigma_min(m, failed):
    kept = [i for i in range(len(m)) if i not in failed]
    return np.linalg.svd(m[kept], compute_uv=False)[-1]


def rotation_about(axis, angle):
    axis = np.asarray(axis) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


# ------------------------------------------------------------ the model
def test_inverse_jacobian_is_the_definition_and_the_derivative_of_the_strut_lengths():
    gsp = random_platform(8)
    gsp = ftws.StewartPlatform(gsp.base, gsp.platform, gsp.stroke, home=gsp.home, length_scale=0.7)
    pose = model.pose_matrix(random_poses(1)[0])
    m = gsp.inverse_jacobian(pose)
    np.testing.assert_allclose(m, numpy_m(gsp, pose), atol=1e-14)
    v, w, h = np.array([0.3, -0.2, 0.5]), np.array([-0.4, 0.1, 0.7]), 1e-6
    moved = np.array(pose)
    moved[:3, :3] = rotation_about(w, h * np.linalg.norm(w)) @ pose[:3, :3]  # angular velocity w in the base frame
    moved[:3, 3] += h * v
    rates = (gsp.strut_lengths(moved) - gsp.strut_lengths(pose)) / h
    np.testing.assert_allclose(rates, m @ np.concatenate([v, gsp.length_scale * w]), atol=1e-5)


def test_pose_forms_agree_and_round_trip():
    gsp = random_platform(7)
    poses = random_poses(5)
    np.testing.assert_allclose(gsp.inverse_jacobian(poses), gsp.inverse_jacobian(model.pose_matrix(poses)), atol=1e-14)
    np.testing.assert_allclose(model.pose_vector(model.pose_matrix(poses)), poses, atol=1e-12)
    # roll-pitch-yaw about the fixed axes: R = Rz(yaw) Ry(pitch) Rx(roll)
    roll, pitch, yaw = 0.1, -0.2, 0.3
    r = rotation_about([0, 0, 1], yaw) @ rotation_about([0, 1, 0], pitch) @ rotation_about([1, 0, 0], roll)
    np.testing.assert_allclose(model.pose_matrix([0, 0, 0, roll, pitch, yaw])[:3, :3], r, atol=1e-15)


def test_strokes_and_home():
    gsp = ftws.catalog["hexapod-6-6"].robot
    assert gsp.home[2, 3] == 1.0 and gsp.within_strokes(gsp.home)
    lengths = gsp.strut_lengths(gsp.home)
    np.testing.assert_allclose(gsp.l_max, 1.2 * lengths)
    high = model.pose_vector(gsp.home) + [0, 0, 0.5, 0, 0, 0]  # 50% higher: struts past 120% of home
    assert not gsp.within_strokes(high)
    assert np.array_equal(gsp.within_strokes(np.stack([model.pose_vector(gsp.home), high])), [True, False])


# Each (n, k) compiles the measures' kernels anew (minutes on a loaded machine): these few cover them.
@pytest.mark.parametrize("n, k", [(7, 1), (8, 2)])
def test_measures_against_numpy_svd_and_determinants(n, k):
    gsp = random_platform(n)
    poses = random_poses(3)
    sets = gsp.failure_sets(k)
    sigmas = gsp.reduced_sigmas(poses, k, dtype=np.float64)
    rho = gsp.relative_manipulability(poses, k, dtype=np.float64)
    for pose, s_row, r_row in zip(poses, sigmas, rho):
        m = numpy_m(gsp, pose)
        np.testing.assert_allclose(s_row, [numpy_sigma_min(m, f) for f in sets], rtol=1e-9)
        np.testing.assert_allclose(r_row, [numpy_rho(m, f) for f in sets], rtol=1e-9)


@pytest.mark.parametrize("n", [7, 8, 9])
def test_kernel_rows_match_numpy(n):
    gsp = random_platform(n)
    pose = random_poses(1)[0]
    rows, lengths = model.strut_rows(gsp.kernel_parameters(np.float64), list(pose[:3]), list(pose[3:]), np)
    m = numpy_m(gsp, pose)
    np.testing.assert_allclose(np.asarray(rows, dtype=float), m, atol=1e-14)
    np.testing.assert_allclose(lengths, gsp.strut_lengths(pose), rtol=1e-14)
    for k in range(1, n - 5):
        rho = model.relative_manipulability_rows([tuple(np.float64(x) for x in r) for r in rows], k, np)
        np.testing.assert_allclose(rho, [numpy_rho(m, f) for f in gsp.failure_sets(k)], atol=1e-10)


# ------------------------------------------------------------ published local results
@pytest.mark.parametrize("n", [7, 8, 9])
def test_binet_cauchy_invariant(n):
    """sum over the k-sets of rho^2 = C(n - 6, n - 6 - k), for any geometry and pose (numpy determinants)."""
    gsp = random_platform(n)
    for pose in random_poses(2):
        m = numpy_m(gsp, pose)
        rows = [tuple(np.float64(x) for x in r) for r in m]
        for k in range(1, n - 5):
            total = sum(numpy_rho(m, f) ** 2 for f in itertools.combinations(range(n), k))
            assert total == pytest.approx(math.comb(n - 6, n - 6 - k), rel=1e-9)
            kernel = np.asarray(model.relative_manipulability_rows(rows, k, np))  # the maps' kernel
            assert np.sum(kernel**2) == pytest.approx(total, rel=1e-9)


@pytest.mark.parametrize(
    "n, k, published",
    [(7, 1, 0.378), (8, 1, 0.500), (8, 2, 0.189), (9, 1, 0.577), (9, 2, math.sqrt(1 / 12)), (9, 3, 0.109)],
)
def test_optimal_values_table(n, k, published):
    bound = ftws.optimal_relative_manipulability(n, 6, k)
    assert bound == pytest.approx(math.sqrt(math.comb(n - k, 6) / math.comb(n, 6)), rel=1e-15)
    assert bound == pytest.approx(published, abs=5e-4)


def random_ogsp_values(p, q, rng):
    """Per-group phi, x, y for [p q] meeting the orthogonality conditions (the second group's x, y solved)."""
    phi = rng.uniform(0.4, 1.1, 2)
    x1, y1 = rng.uniform(0.3, 1.0, 2)
    x = [x1, -p * math.sin(phi[0]) * x1 / (q * math.sin(phi[1]))]
    y = [y1, -p * math.sin(2 * phi[0]) * y1 / (q * math.sin(2 * phi[1]))]
    return phi, x, y


@pytest.mark.parametrize("p, q", [(4, 4), (5, 4), (6, 4), (5, 3), (4, 3)])
def test_ogsp_is_orthogonal_with_the_stated_singular_values(p, q):
    rng = np.random.default_rng(p * 10 + q)
    phi, x, y = random_ogsp_values(p, q, rng)
    gsp = designs.ogsp([p, q], phi, x, y)
    m = gsp.inverse_jacobian(gsp.home)
    np.testing.assert_allclose(m, designs.ogsp_rows([p, q], phi, x, y), atol=1e-12)  # b x u = v, physically
    np.testing.assert_allclose(gsp.platform[:, 2], 0, atol=1e-14)
    np.testing.assert_allclose(gsp.strut_lengths(gsp.home), 1.5, rtol=1e-14)
    gram = m.T @ m
    nj, s, c = np.array([p, q]), np.sin(phi), np.cos(phi)
    x, y = np.asarray(x), np.asarray(y)
    half_s = 0.5 * np.sum(nj * s**2)
    half_v = 0.5 * np.sum(nj * (x**2 + y**2 * c**2))
    expected = [half_s, half_s, np.sum(nj * c**2), half_v, half_v, np.sum(nj * y**2 * s**2)]
    np.testing.assert_allclose(gram, np.diag(expected), atol=1e-12)


@pytest.mark.parametrize("p, q", [(4, 4), (5, 4), (6, 4), (5, 3)])
def test_losing_a_strut_of_the_p_group_keeps_sqrt_1_minus_3_over_p(p, q):
    rng = np.random.default_rng(p + q)
    gsp = designs.ogsp([p, q], *random_ogsp_values(p, q, rng))
    rho = np.asarray([numpy_rho(numpy_m(gsp, gsp.home), (i,)) for i in range(p + q)])
    np.testing.assert_allclose(rho[:p], math.sqrt(1 - 3 / p), rtol=1e-12)
    if p + q == 8:  # one compile of the measures' kernel
        np.testing.assert_allclose(gsp.relative_manipulability(gsp.home, 1, dtype=np.float64), rho, atol=1e-12)
    if q >= 4:
        np.testing.assert_allclose(rho[p:], math.sqrt(1 - 3 / q), rtol=1e-12)


def test_the_octopod_keeps_half_its_manipulability_and_the_optimal_k1():
    gsp = ftws.catalog["ogsp-4-4"].robot
    np.testing.assert_allclose(gsp.relative_manipulability(gsp.home, 1, dtype=np.float64), 0.5, rtol=1e-12)
    assert ftws.optimal_relative_manipulability(8, 6, 1) == pytest.approx(0.5)
    np.testing.assert_allclose(np.linalg.svd(gsp.inverse_jacobian(gsp.home), compute_uv=False), math.sqrt(8 / 3))
    k1 = gsp.fault_tolerance(gsp.home, 1, dtype=np.float64)
    assert k1 == pytest.approx(ftws.optimal_fault_tolerance(8, 6, math.sqrt(8 / 3)), rel=1e-9)  # sqrt(2/3)


def test_a_group_left_with_fewer_than_three_struts_is_singular():
    o53 = designs.ogsp([5, 3], *random_ogsp_values(5, 3, np.random.default_rng(3)))
    rho = o53.relative_manipulability(o53.home, 1, dtype=np.float64)
    assert np.all(rho[5:] < 1e-7) and np.all(rho[:5] > 0.5)
    sv = [np.linalg.svd(np.delete(numpy_m(o53, o53.home), i, axis=0), compute_uv=False)[-1] for i in range(8)]
    assert max(sv[5:]) < 1e-12 < min(sv[:5])
    assert o53.robust_rank(o53.home, 1) == 5
    o44 = ftws.catalog["ogsp-4-4"].robot
    rho2 = o44.relative_manipulability(o44.home, 2, dtype=np.float64)
    same_group = np.array([(i < 4) == (j < 4) for i, j in o44.failure_sets(2)])
    assert np.all(rho2[same_group] < 1e-7) and np.all(rho2[~same_group] > 0.1)
    assert o44.robust_rank(o44.home, 2) == 5 and o44.robust_rank(o44.home, 1) == 6


# ------------------------------------------------------------ bad input
def test_bad_platforms_are_refused_with_the_value():
    good = ftws.catalog["ogsp-4-4"].robot
    with pytest.raises(ValueError, match="5 points: a platform needs n >= 6"):
        ftws.StewartPlatform(good.base[:5], good.platform[:5], good.stroke)
    base = np.array(good.base)
    base[3] = base[1]
    with pytest.raises(ValueError, match="coincident attachment points 2 and 4"):
        ftws.StewartPlatform(base, good.platform, good.stroke)
    with pytest.raises(ValueError, match=r"l_min = 2 > l_max = 1"):
        ftws.StewartPlatform(good.base, good.platform, (2.0, 1.0))
    with pytest.raises(ValueError, match=r"home pose .* outside the strokes: strut 1 has length 1.5.*\[1.6, 2\]"):
        ftws.StewartPlatform(good.base, good.platform, (1.6, 2.0))
    with pytest.raises(ValueError, match="between 0 and n - 6 = 2 .* got 3"):
        good.relative_manipulability(good.home, 3)
    with pytest.raises(ValueError, match="tolerates no strut failure"):
        ftws.catalog["hexapod-6-6"].robot.fault_tolerance(np.zeros(6), 1)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 6\)"):
        good.strut_lengths([0, 0, 1])
    with pytest.raises(ValueError, match="not 0"):
        designs.ogsp([4, 4], 0.9, [0.5, 0.5], [0.5, -0.5])


def test_robot_files_hold_platforms(tmp_path):
    entry = ftws.catalog["ogsp-5-3"]
    for suffix in (".json", ".toml"):
        back = ftws.load_robot_file(ftws.write_robot_file(entry, tmp_path / f"p{suffix}"))
        assert isinstance(back.robot, ftws.StewartPlatform) and back.failures == 1
        np.testing.assert_array_equal(back.robot.base, entry.robot.base)
        np.testing.assert_array_equal(back.robot.l_max, entry.robot.l_max)
    (tmp_path / "bad.json").write_text('{"platform": {"base": [[0, 0, 0]], "platform": [[0, 0, 1]], "stroke": [1, 2]}}')
    with pytest.raises(ValueError, match="bad.json: platform: base has 1 points"):
        ftws.load_robot_file(tmp_path / "bad.json")


def test_six_struts_with_no_failure_against_numpy():
    """k = 0 (a 6-strut platform tolerates no failure): sigma_6 of the intact M, rho 1 where M has rank 6."""
    gsp = random_platform(6)
    poses = random_poses(5)
    m = [numpy_m(gsp, pose) for pose in poses]
    assert gsp.failure_sets(0) == ((),)
    np.testing.assert_allclose(gsp.reduced_sigmas(poses, 0), [[numpy_sigma_min(x, ())] for x in m], rtol=1e-12)
    np.testing.assert_allclose(gsp.fault_tolerance(poses, 0), [np.linalg.svd(x)[1][-1] for x in m], rtol=1e-12)
    np.testing.assert_array_equal(gsp.relative_manipulability(poses, 0), np.ones((5, 1)))
    np.testing.assert_array_equal(gsp.robust_rank(poses, 0), [np.linalg.matrix_rank(x) for x in m])
    # the compiled kernel's rho of no failure: 1 for a rank-6 M
    rows, _ = model.strut_rows(gsp.kernel_parameters(np.float64), list(poses[0, :3]), list(poses[0, 3:]), np)
    assert model.relative_manipulability_rows([tuple(np.float64(x) for x in r) for r in rows], 0, np) == [1.0]
    with pytest.raises(ValueError, match="tolerates no strut failure"):
        gsp.check_failures(1)
