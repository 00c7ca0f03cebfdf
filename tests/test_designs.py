"""Designs from an optimally fault-tolerant Jacobian and the local measures they keep (Ben-Gharbia et al. 2014)."""

import itertools
import math

import numpy as np
import pytest
from helpers import PUBLISHED_6X8, assert_close, numpy_reduced_sigmas

import ftws

SQ2 = math.sqrt(2)
L_S, L_L = math.sqrt(2 / 3), SQ2
L_A, L_B, L_C, L_D = math.sqrt(1 - 1 / SQ2), 1 / SQ2, 1.0, math.sqrt(1 + 1 / SQ2)
K_OPT_3R = 1 / math.sqrt(3)
K_OPT_4R = math.sqrt((1 - 1 / SQ2) / 2)

# (name, Jacobian, failures, number of designs, link symbols, joint radius, polygon angle)
CASES = {
    "3r": (ftws.optimal_jacobian_3r, 1, 4, (L_S, L_L), math.sqrt(2 / 3), 60.0, K_OPT_3R),
    "4r": (ftws.optimal_jacobian_4r, 2, 14, (L_A, L_B, L_C, L_D), 1 / SQ2, 45.0, K_OPT_4R),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    make, failures, count, symbols, radius, polygon, k_opt = CASES[request.param]
    jac = make()
    return dict(
        name=request.param,
        jac=jac,
        failures=failures,
        count=count,
        symbols=symbols,
        radius=radius,
        polygon=polygon,
        k_opt=k_opt,
        designs=ftws.enumerate_designs(jac, failures),
    )


def brute_force_link_lengths(jac):
    """Link lengths of the arm holding J S at its configuration, for every signed permutation S.

    Written from the geometry, not from the Gram formula: column i
    is R90 (p - p_i), so p - p_i = R(-90) J_i and link i = (p - p_i) - (p - p_{i+1}).
    """
    n = jac.shape[1]
    out = []
    for perm in itertools.permutations(range(n)):
        for signs in itertools.product((1, -1), repeat=n):
            js = jac[:, perm] * np.asarray(signs)
            to_end = np.stack([js[1], -js[0]], axis=-1)
            links = to_end - np.vstack([to_end[1:], np.zeros((1, 2))])
            out.append(np.linalg.norm(links, axis=-1))
    return np.asarray(out)


def distinct_rows(rows, decimals=9):
    return sorted({tuple(np.round(r, decimals)) for r in rows})


# ------------------------------------------------------ the optimal Jacobians
def test_3r_jacobian_is_the_one_of_spec():
    s = math.sqrt(3) / 2
    assert_close(ftws.optimal_jacobian_3r(), math.sqrt(2 / 3) * np.array([[1, -0.5, -0.5], [0, s, -s]]))


def test_4r_jacobian_matches_its_description():
    """Isotropic (sigma = 1); null space rows of norm 1/sqrt(2), 45 degrees apart."""
    jac = ftws.optimal_jacobian_4r()
    assert jac.shape == (2, 4)
    assert_close(jac @ jac.T, np.eye(2), atol=1e-15)
    projector = np.eye(4) - jac.T @ jac  # onto the null space
    null = np.linalg.svd(projector)[0][:, :2]  # an orthonormal null-space basis, (4, 2)
    assert_close(jac @ null, 0, atol=1e-15)
    assert_close(np.linalg.norm(null, axis=1), 1 / SQ2)
    # Row angles, up to the basis' own rotation/mirror: consecutive rows 45 degrees apart.
    cos = (null @ null.T)[np.triu_indices(4, 1)] * 2
    gaps = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    assert_close(np.sort(gaps), [45, 45, 45, 90, 90, 135], atol=1e-9)


def test_optimal_jacobians_k_against_numpy(case):
    sig = numpy_reduced_sigmas(case["jac"], case["failures"])
    assert_close(sig.min(), case["k_opt"])
    assert_close(ftws.fault_tolerance_of(case["jac"], case["failures"]), case["k_opt"])


# ----------------------------------------------------------- enumeration
def test_number_of_distinct_designs(case):
    """Ben-Gharbia et al. 2014, Section V: exactly 4 (3R) and 14 (4R)."""
    assert len(case["designs"]) == case["count"]
    assert [d.number for d in case["designs"]] == list(range(1, case["count"] + 1))


def test_designs_match_brute_force_geometry(case):
    expected = distinct_rows(brute_force_link_lengths(case["jac"]))
    assert len(expected) == case["count"]
    assert distinct_rows([d.lengths for d in case["designs"]]) == expected


def test_link_lengths_are_drawn_from_the_symbols(case):
    symbols = np.asarray(case["symbols"])
    for d in case["designs"]:
        assert np.min(np.abs(d.lengths[:, None] - symbols[None, :]), axis=1).max() < 1e-12, d.lengths


def test_numbered_by_increasing_reach_ties_lexicographic(case):
    lengths = [d.lengths for d in case["designs"]]
    reach = np.asarray([d.reach for d in case["designs"]])
    assert_close(reach, [np.sum(a) for a in lengths])
    for a, b in zip(lengths, lengths[1:]):
        if abs(a.sum() - b.sum()) > 1e-9:
            assert a.sum() < b.sum()
        else:
            first = np.flatnonzero(np.abs(a - b) > 1e-9)[0]
            assert a[first] < b[first]


def test_first_and_last_4r_designs():
    """Ben-Gharbia et al. 2014, Section V: design 1 is (L_a, L_a, L_a, L_b), design 14 is (L_d, L_d, L_d, L_b)."""
    designs = ftws.enumerate_designs(ftws.optimal_jacobian_4r(), 2)
    assert_close(designs[0].lengths, [L_A, L_A, L_A, L_B])
    assert_close(designs[-1].lengths, [L_D, L_D, L_D, L_B])


# ------------------------------------------- the design configuration
def test_joints_on_a_circle_at_polygon_vertices(case):
    """Every joint at distance sqrt(G_ii) = radius from the end effector, on hexagon (3R) / octagon (4R) vertices."""
    for d in case["designs"]:
        points = np.asarray(ftws.joint_positions(d.robot(), d.design_q))  # joints 1..n, then p
        rel = points[:-1] - points[-1]
        assert_close(np.linalg.norm(rel, axis=1), case["radius"])
        assert_close(d.joint_distances, case["radius"])
        angles = np.degrees(np.arctan2(rel[:, 1], rel[:, 0]) - math.atan2(rel[0, 1], rel[0, 0]))
        steps = angles / case["polygon"]
        assert_close(steps, np.round(steps), atol=1e-9)


def test_design_distance(case):
    """|p| at the design configuration is sqrt(G_11) (= sqrt(2/3) for every 3R design)."""
    for d in case["designs"]:
        assert_close(ftws.distance(d.robot(), d.design_q), case["radius"])
        assert_close(d.design_distance, case["radius"])


def is_signed_permutation(s):
    s = np.asarray(s)
    return (np.abs(s).sum(axis=0) == 1).all() and (np.abs(s).sum(axis=1) == 1).all() and set(np.unique(s)) <= {-1, 0, 1}


def test_kinematics_closes_the_loop(case):
    """ftws.jacobian at the design configuration has the Gram matrix of J S, and K = k_opt there."""
    jac, k = case["jac"], case["failures"]
    for d in case["designs"]:
        assert is_signed_permutation(d.signed_permutation)
        js = jac @ d.signed_permutation
        robot_jac = np.asarray(ftws.jacobian(d.robot(), d.design_q))
        assert_close(robot_jac.T @ robot_jac, js.T @ js, atol=1e-14)
        assert_close(ftws.fault_tolerance(d.robot(), d.design_q, k), case["k_opt"])
        assert_close(d.k, case["k_opt"])
        # Every listed alternative posture also holds a J S with its lengths.
        for q in d.configurations:
            other = np.asarray(ftws.jacobian(d.robot(), q))
            assert_close(ftws.fault_tolerance_of(other, k), case["k_opt"])
            to_end = np.stack([other[1], -other[0]], axis=-1)
            assert_close(np.linalg.norm(to_end, axis=1), case["radius"])


def test_reduced_sigmas_at_the_design():
    """3R: K_1 = 1/sqrt(3) for each failure. 4R: a reduced 2 x 2 of columns r(cos, sin) at angle delta
    has sigma_min = r sqrt(1 - |cos delta|): 45 and 135 degrees give k_opt, 90 degrees gives r."""
    for d in ftws.enumerate_designs(ftws.optimal_jacobian_3r(), 1):
        assert_close(ftws.reduced_sigmas(d.robot(), d.design_q, 1), [K_OPT_3R] * 3)
    r = 1 / SQ2
    for d in ftws.enumerate_designs(ftws.optimal_jacobian_4r(), 2):
        jac = np.asarray(ftws.jacobian(d.robot(), d.design_q))
        expected = []
        for failed in ftws.failure_sets(4, 2):
            i, j = [c for c in range(4) if c not in failed]
            cos = jac[:, i] @ jac[:, j] / (r * r)
            expected.append(r * math.sqrt(1 - abs(cos)))
        assert_close(ftws.reduced_sigmas(d.robot(), d.design_q, 2), expected, atol=1e-15)
        assert_close(np.sort(expected), [K_OPT_4R] * 4 + [r] * 2)


def test_design_q_is_canonical(case):
    """p on the +x axis; mirrored so that the first bend among theta_2..theta_n is positive."""
    for d in case["designs"]:
        p = np.asarray(ftws.position(d.robot(), d.design_q))
        assert p[0] > 0 and abs(p[1]) < 1e-12
        bends = d.design_q[1:][np.abs(np.sin(d.design_q[1:])) > 1e-9]
        assert bends[0] > 0
        assert np.all(np.abs(d.design_q) <= math.pi + 1e-15)


# ------------------------------------------------------ Gram equivalence
def rotation(angle, mirror=False):
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    return rot @ np.diag([1, -1]) if mirror else rot


@pytest.mark.parametrize("mirror", [False, True])
def test_rotated_or_mirrored_jacobian_gives_the_same_designs(case, mirror):
    other = ftws.enumerate_designs(rotation(0.7, mirror) @ case["jac"], case["failures"])
    assert len(other) == len(case["designs"])
    for a, b in zip(case["designs"], other):
        assert_close(a.lengths, b.lengths)
        assert_close(a.design_q, b.design_q, atol=1e-9)
        assert_close(a.gram, b.gram, atol=1e-14)


@pytest.mark.parametrize("seed", range(4))
def test_planar_design_recovers_a_random_arm(seed):
    """G of a random arm at a random q gives back its lengths, and q up to theta_1 and a mirror."""
    rng = np.random.default_rng(seed)
    n = 3 + seed % 3
    robot = ftws.Planar(rng.uniform(0.2, 2.0, n))
    q = rng.uniform(-math.pi, math.pi, n)
    jac = np.asarray(ftws.jacobian(robot, q))
    d = ftws.planar_design(ftws.gram(jac))
    assert_close(d.lengths, robot.lengths)
    wrap = lambda x: np.angle(np.exp(1j * x))  # noqa: E731
    rel = wrap(d.design_q[1:] - q[1:])
    mirrored = wrap(d.design_q[1:] + q[1:])
    assert np.allclose(rel, 0, atol=1e-9) or np.allclose(mirrored, 0, atol=1e-9)
    assert_close(ftws.distance(robot, d.design_q), ftws.distance(robot, q))


def test_gram_is_jt_j():
    rng = np.random.default_rng(0)
    jac = rng.normal(size=(5, 2, 4))
    assert_close(ftws.gram(jac), np.einsum("bmi,bmj->bij", jac, jac))


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.ones((2, 3)), "square"),
        (np.array([[1.0, 0.5], [0.0, 1.0]]), "symmetric"),
        (np.diag([1.0, 1.0, 1.0]), "rank <= 2"),
        (np.diag([1.0, -1.0]), "positive semidefinite"),
        (np.array([[np.nan, 0], [0, 1]]), "finite"),
    ],
)
def test_planar_design_rejects_non_planar_grams(bad, match):
    with pytest.raises(ValueError, match=match):
        ftws.planar_design(bad)


# ---------------------------------------------------- signed permutations
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_signed_permutations_are_all_distinct_signed_permutations(n):
    s = ftws.signed_permutations(n)
    assert s.shape == (math.factorial(n) * 2**n, n, n)
    assert all(is_signed_permutation(x) for x in s)
    assert len({x.tobytes() for x in s}) == s.shape[0]
    assert (s[0] == np.eye(n)).all()


@pytest.mark.parametrize("n, error", [(0, ValueError), (8, ValueError), (2.0, TypeError), (True, TypeError)])
def test_signed_permutations_bad_n(n, error):
    with pytest.raises(error):
        ftws.signed_permutations(n)


MEASURE_CASES = [(2, 4, 1), (2, 4, 2), (3, 5, 2), (6, 8, 1)]


@pytest.mark.parametrize("m, n, k", MEASURE_CASES)
def test_signed_permutations_keep_local_measures(m, n, k):
    """Failure set F of J S is failure set pi(F) of J: its sigma_min and rho are the same."""
    rng = np.random.default_rng(m * 10 + n + k)
    jac = PUBLISHED_6X8 if (m, n) == (6, 8) else rng.normal(size=(m, n))
    perm = rng.permutation(n)
    signs = rng.choice([-1.0, 1.0], n)
    s = np.zeros((n, n))
    s[perm, np.arange(n)] = signs
    js = jac @ s
    sets = ftws.failure_sets(n, k)
    index = {f: i for i, f in enumerate(sets)}
    mapped = [index[tuple(sorted(perm[list(f)]))] for f in sets]
    for measure in (ftws.reduced_sigmas_of, ftws.relative_manipulability_of):
        assert_close(measure(js, k), measure(jac, k)[mapped])


# -------------------------------------------------------- Binet-Cauchy
@pytest.mark.parametrize("m, n, k", [(2, 4, 1), (2, 4, 2), (3, 5, 1), (3, 6, 2), (6, 7, 1), (6, 8, 2), (6, 9, 3)])
def test_relative_manipulabilities_squared_sum_to_a_binomial(m, n, k):
    """Ben-Gharbia et al. 2014: sum over the C(n, k) failure sets of rho^2 = C(n - m, n - m - k), whatever J."""
    rng = np.random.default_rng(n * k)
    for jac in rng.normal(size=(3, m, n)):
        rho = ftws.relative_manipulability_of(jac, k)
        assert rho.shape == (math.comb(n, k),)
        assert_close(np.sum(rho**2), math.comb(n - m, n - m - k))


@pytest.mark.parametrize(
    "n, k, published", [(7, 1, 0.378), (8, 1, 0.500), (8, 2, 0.189), (9, 1, 0.577), (9, 2, 0.288), (9, 3, 0.109)]
)
def test_equal_rho_values_for_m6(n, k, published):
    """rho = sqrt(C(n - k, m) / C(n, m)) is the value when all C(n, k) sets share the Binet-Cauchy sum."""
    m = 6
    equal = math.sqrt(math.comb(n - m, n - m - k) / math.comb(n, k))
    assert_close(equal, math.sqrt(math.comb(n - k, m) / math.comb(n, m)))
    # the published table lists three decimals, not always rounded (sqrt(1/12) = 0.28868 is listed as 0.288).
    assert abs(equal - published) < 1e-3


def harmonic_null_space(n, d):
    """(n, d) orthonormal columns whose rows all have norm sqrt(d / n) (a harmonic tight frame), d <= 3."""
    t = 2 * np.pi * np.arange(n) / n
    cols = [np.ones(n) / math.sqrt(n)] if d % 2 else []
    cols += [math.sqrt(2 / n) * f(t) for f in (np.cos, np.sin)][: d - len(cols)]
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("n", [7, 8, 9])
def test_equal_rho_is_attained_for_one_failure(n):
    """A 6 x n J whose null space rows have equal norm has rho = sqrt((n - 6) / n) for every single failure."""
    m = 6
    null = harmonic_null_space(n, n - m)
    assert_close(null.T @ null, np.eye(n - m), atol=1e-14)
    rows = np.linalg.svd(null, full_matrices=True)[0][:, n - m :].T  # orthonormal basis of the complement
    jac = np.random.default_rng(n).normal(size=(m, m)) @ rows  # any invertible mix keeps rho
    assert_close(ftws.relative_manipulability_of(jac, 1), [math.sqrt(math.comb(n - 1, m) / math.comb(n, m))] * n)


# ----------------------------------------------- the published 6 x 8 Jacobian
def test_published_6x8_jacobian():
    """Published: six singular values sqrt(8/3), column norms sqrt(2), K_1 = sqrt(2/3), rho = 0.5 (4 decimals)."""
    jac = PUBLISHED_6X8
    assert_close(np.linalg.svd(jac, compute_uv=False), [math.sqrt(8 / 3)] * 6, rtol=1e-3)
    assert_close(np.linalg.norm(jac, axis=0), [SQ2] * 8, rtol=1e-3)
    assert_close(ftws.reduced_sigmas_of(jac, 1), [math.sqrt(2 / 3)] * 8, rtol=2e-3)
    assert_close(ftws.relative_manipulability_of(jac, 1), [0.5] * 8, rtol=2e-3)
    # It meets the isotropic single-failure bound sigma sqrt((n - m) / n) with equality.
    assert_close(math.sqrt(8 / 3) * math.sqrt(2 / 8), math.sqrt(2 / 3))


# ------------------------------------------------------------ robustness
def test_tolerance_absorbs_rounding_noise():
    jac = ftws.optimal_jacobian_4r() + 1e-12 * np.random.default_rng(0).normal(size=(2, 4))
    assert len(ftws.enumerate_designs(jac, 2)) == 14


@pytest.mark.parametrize(
    "jac, failures, kw, error, match",
    [
        (np.ones((3, 4)), 1, {}, ValueError, "2 x n"),
        (np.ones((2, 8)), 1, {}, ValueError, "n <= 7"),
        (np.zeros((2, 3)), 1, {}, ValueError, "zero"),
        (ftws.optimal_jacobian_3r(), 2, {}, ValueError, "failures"),
        (ftws.optimal_jacobian_3r(), 1, {"tol": -1.0}, ValueError, "tol"),
        (np.full((2, 3), np.inf), 1, {}, ValueError, "finite"),
    ],
)
def test_enumerate_designs_rejects_bad_input(jac, failures, kw, error, match):
    with pytest.raises(error, match=match):
        ftws.enumerate_designs(jac, failures, **kw)


# ------------------------------------------------ the paper's Robot numbers
# Ben-Gharbia et al. (2014), Section V, in the closed-form link lengths (from the Gram matrix): the text fixes
# Robots 3, 4, 5 and 9; 7 and 8 follow from its statements; 10 and 11 keep the order by reach.
PAPER_4R = {
    1: (L_A, L_A, L_A, L_B),
    2: (L_A, L_C, L_A, L_B),
    3: (L_D, L_A, L_A, L_B),
    4: (L_A, L_A, L_D, L_B),
    5: (L_A, L_D, L_A, L_B),
    6: (L_C, L_A, L_C, L_B),
    7: (L_A, L_C, L_D, L_B),
    8: (L_D, L_C, L_A, L_B),
    9: (L_A, L_D, L_D, L_B),
    10: (L_D, L_A, L_D, L_B),
    11: (L_D, L_D, L_A, L_B),
    12: (L_C, L_D, L_C, L_B),
    13: (L_D, L_C, L_D, L_B),
    14: (L_D, L_D, L_D, L_B),
}
PAPER_3R = {1: (L_S, L_S, L_S), 2: (L_S, L_L, L_S), 3: (L_L, L_S, L_S), 4: (L_L, L_L, L_S)}


@pytest.mark.parametrize("family, links", [("bg2014-4r", PAPER_4R), ("bg2014-3r", PAPER_3R)])
def test_catalog_names_are_the_papers_robot_numbers(family, links):
    for number, lengths in links.items():
        assert_close(ftws.catalog[f"{family}-{number}"].robot.lengths, lengths)


@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_enumeration_keeps_reach_order_and_carries_the_paper_number(scale):
    designs = ftws.enumerate_designs(scale * ftws.optimal_jacobian_4r(), 2)
    reach = [d.reach for d in designs]
    assert np.all(np.diff(reach) > -1e-9)
    for d in designs:
        assert_close(d.lengths, scale * np.asarray(PAPER_4R[d.paper_number]))
    assert sorted(d.paper_number for d in designs) == list(range(1, 15))
    # By reach, the paper's Robots 3, 4, 5 are designs 5, 3, 4.
    assert [d.paper_number for d in designs[2:5]] == [4, 5, 3]
    three = ftws.enumerate_designs(scale * ftws.optimal_jacobian_3r(), 1)
    assert [d.paper_number for d in three] == [d.number for d in three]


def test_other_jacobians_have_no_paper_number():
    rng = np.random.default_rng(3)
    assert all(d.paper_number is None for d in ftws.enumerate_designs(rng.normal(size=(2, 4)), 1))
