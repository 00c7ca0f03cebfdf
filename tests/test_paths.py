"""Across a piece of W (Ben-Gharbia et al.): configurations on the ray, jumps, branches, the least joint motion."""

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import minimize
from test_refine import BINS, numpy_k, planar_fk

import ftws
from ftws.maps import paths as _paths
from ftws.results.curve import MaxKCurve


@pytest.fixture(scope="module")
def path_3r4():
    # (L_l, L_l, L_s): W(K_opt) is one wide annulus around the design point.
    curve = ftws.max_k_curve("bg2014-3r-4", resolution=48, bins=BINS, refine=True, progress=False)
    return curve, ftws.radial_path(curve)


@pytest.fixture(scope="module")
def curve_3r2():
    # (L_s, L_l, L_s): a small piece around the design point and a wide one further out.
    return ftws.max_k_curve("bg2014-3r-2", resolution=48, bins=BINS, refine=True, progress=False)


def wrapped(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def test_joint_motion_wraps_angles():
    q = np.array([[3.0, 0.0], [-3.0, 0.1], [-2.9, -0.1]])
    # 3 -> -3 is 2 pi - 6 the short way round.
    np.testing.assert_allclose(_paths.joint_motion(q), [2 * np.pi - 6 + 0.1, 0.1 + 0.2])


def test_path_crosses_the_largest_piece_from_edge_to_edge(path_3r4, curve_3r2):
    curve, path = path_3r4
    regions = ftws.ft_regions(curve)
    r_in, r_out = path.annulus
    areas = (regions.annuli[:, 1] ** 2 - regions.annuli[:, 0] ** 2) / regions.reach**2
    assert path.piece == int(np.argmax(areas)) and path.area_fraction == pytest.approx(areas.max())
    assert curve.bin_edges[path.bins[0]] == pytest.approx(r_in)
    assert curve.bin_edges[path.bins[-1] + 1] == pytest.approx(r_out)
    assert path.design_distance == pytest.approx(math.sqrt(2 / 3))
    np.testing.assert_array_equal(np.diff(path.bins), 1)
    # Another piece on request; the largest by default.
    regions = ftws.ft_regions(curve_3r2)
    assert regions.pieces == 2
    widths = regions.annuli[:, 1] ** 2 - regions.annuli[:, 0] ** 2
    for piece in range(2):
        p = ftws.radial_path(curve_3r2, regions, piece=piece)
        assert p.annulus == pytest.approx(tuple(regions.annuli[piece]))
    assert ftws.radial_path(curve_3r2, regions).piece == int(np.argmax(widths))


def test_path_configurations_are_on_the_ray_in_their_bins_at_max_k(path_3r4):
    curve, path = path_3r4
    p, jac = planar_fk(curve.robot.lengths, path.q)
    np.testing.assert_allclose(p[:, 1], 0, atol=1e-12)
    assert np.all(p[:, 0] > 0)
    lo, hi = curve.bin_edges[path.bins], curve.bin_edges[path.bins + 1]
    assert np.all((p[:, 0] >= lo - 1e-9) & (p[:, 0] <= hi + 1e-9))
    k = numpy_k(jac, 1)
    assert np.all(k >= curve.max_k[path.bins] * (1 - 1e-6)) and np.all(k <= curve.max_k[path.bins] + 1e-12)
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1]), path.distance, atol=1e-12)


def test_motion_is_small_between_jumps_and_adds_up(path_3r4):
    _, path = path_3r4
    per_joint = np.degrees(np.abs(wrapped(np.diff(path.q, axis=0))))
    steps = per_joint.sum(axis=1)
    smooth = np.setdiff1d(np.arange(1, path.bins.size), path.jumps) - 1
    assert np.all(steps[smooth] < 20)  # a bin is reach / 40 wide
    assert path.joint_motion_deg == pytest.approx(steps.sum())
    np.testing.assert_allclose(path.joint_motion_per_joint_deg, per_joint.sum(axis=0))
    assert path.reconfiguration_deg == pytest.approx(steps[path.jumps - 1].sum() if path.jumps.size else 0)
    # A jump is where continuation falls short of max K (and the maximum is elsewhere).
    short = path.continued_k < path.max_k * (1 - 1e-6)
    assert set(path.jumps) <= set(np.nonzero(short)[0])


def test_branch_kept_is_continuous_and_keeps_the_threshold(path_3r4):
    curve, path = path_3r4
    p, jac = planar_fk(curve.robot.lengths, path.follow_q)
    np.testing.assert_allclose(p[:, 1], 0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1]), path.follow_distance, atol=1e-12)
    k = numpy_k(jac, 1)
    np.testing.assert_allclose(k, path.follow_k, rtol=1e-9)
    assert np.all(path.follow_k <= curve.max_k[path.bins] + 1e-12)
    assert np.all(np.degrees(_paths.joint_motion(path.follow_q)) < 20)
    a, b = path.follow_kept_annulus
    kept = (curve.bin_edges[path.bins] >= a - 1e-12) & (curve.bin_edges[path.bins + 1] <= b + 1e-12)
    assert np.all(k[kept] >= path.threshold * (1 - 1e-6))
    assert path.follow_kept_area_fraction == pytest.approx((b**2 - a**2) / path.reach**2)
    assert path.follow_kept_area_fraction <= path.area_fraction + 1e-12
    if path.jumps.size == 0:  # nothing to reconfigure: the branch keeps the whole piece, from the inner edge too
        assert path.follow_kept_fraction == pytest.approx(1)
        assert path.inner_kept_annulus == pytest.approx(path.annulus)


def superlevel_components(k_grid, mask):
    """Connected components (4-neighbours, wrapping) of mask on a 2-D torus grid: label array, -1 outside."""
    labels = np.full(mask.shape, -1)
    count = 0
    rows, cols = mask.shape
    for start in zip(*np.nonzero(mask)):
        if labels[start] >= 0:
            continue
        stack = [start]
        labels[start] = count
        while stack:
            i, j = stack.pop()
            for u, v in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                u, v = u % rows, v % cols
                if mask[u, v] and labels[u, v] < 0:
                    labels[u, v] = count
                    stack.append((u, v))
        count += 1
    return labels


def test_branch_kept_against_connected_superlevel_sets_of_a_grid(path_3r4):
    """Brute force: on a numpy grid over (theta_2, theta_3), the largest |p| range of one connected piece of {K >= tau}.

    A branch followed continuously stays in one such piece, so what it keeps
    is at most that range; the best branch reaches it to about a bin.
    """
    curve, path = path_3r4
    tau = 0.9 * curve.k_opt  # a threshold with open superlevel sets, so that a grid resolves them
    path = ftws.radial_path(curve, threshold=tau)
    g = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    t2, t3 = np.meshgrid(g, g, indexing="ij")
    q = np.stack([np.zeros(t2.size), t2.ravel(), t3.ravel()], axis=1)
    p, jac = planar_fk(curve.robot.lengths, q)
    k = numpy_k(jac, 1).reshape(t2.shape)
    d = np.hypot(p[:, 0], p[:, 1]).reshape(t2.shape)
    labels = superlevel_components(k, k >= tau)
    best = max((d[labels == c].max() ** 2 - d[labels == c].min() ** 2) / path.reach**2 for c in range(labels.max() + 1))
    width = curve.bin_edges[1] - curve.bin_edges[0]
    slack = 4 * width * path.reach / path.reach**2  # a bin at each end, and the grid
    assert path.follow_kept_area_fraction == pytest.approx(best, abs=slack)


def test_isolated_maximum_is_a_piece_of_zero_area(path_3r4):
    """Ben-Gharbia et al. 2014: the smallest 3R design peaks at K_opt at its design point; larger rtol widen it."""
    curve = ftws.max_k_curve("bg2014-3r-1", resolution=48, bins=BINS, refine=True, progress=False)
    regions = ftws.ft_regions(curve)
    measured = _paths.measure_pieces(curve, regions)
    assert regions.pieces == 1 and not measured.positive[0] and measured.area_fractions[0] == 0
    # An interior annulus of a design well above K_opt is measured to within a bin.
    curve4, _ = path_3r4  # the refined curve of bg2014-3r-4, computed once for the module
    regions4 = ftws.ft_regions(curve4)
    m4 = _paths.measure_pieces(curve4, regions4)
    width = regions4.bin_width
    assert m4.positive.all()
    assert m4.area_fractions[0] == pytest.approx(regions4.area_fraction, abs=4 * width / regions4.reach)


def test_empty_region_gives_an_empty_crossing(path_3r4):
    curve, _ = path_3r4
    path = ftws.radial_path(curve, threshold=10.0)
    assert path.annulus is None and path.bins.size == 0 and path.joint_motion_deg == 0
    with pytest.raises(ValueError, match="piece"):
        ftws.radial_path(curve, piece=3)
    with pytest.raises(ValueError, match="empty"):
        ftws.minimum_joint_motion(curve, ftws.ft_regions(curve, threshold=10.0))


def test_non_planar_arms_are_refused():
    robot = ftws.catalog["pk1996-5dof"].robot
    curve = MaxKCurve(
        robot=robot,
        failures=1,
        bin_edges=np.linspace(0, 5, 5),
        max_k=np.ones(4),
        argmax_q=np.zeros((4, 5)),
        argmax_distance=np.ones(4),
        sigmas=np.ones((4, 5)),
        grid=ftws.joint_grid(robot, 4),
        dtype="float64",
    )
    with pytest.raises(ValueError, match="planar"):
        ftws.radial_path(curve, threshold=0.1, design_distance=1.0)


# ------------------------------------------------------ least joint motion
@pytest.mark.parametrize("seed", range(4))
def test_dynamic_programming_is_the_exhaustive_shortest_path(seed):
    rng = np.random.default_rng(seed)
    layers = [rng.uniform(-np.pi, np.pi, size=(rng.integers(1, 4), 3)) for _ in range(5)]
    best = min(
        (
            sum(np.abs(wrapped(layers[i + 1][c[i + 1]] - layers[i][c[i]])).sum() for i in range(len(layers) - 1)),
            c,
        )
        for c in itertools.product(*(range(len(layer)) for layer in layers))
    )
    pick, cost = _paths.shortest_layered_path(layers)
    assert cost == pytest.approx(best[0])
    chosen = sum(np.abs(wrapped(layers[i + 1][pick[i + 1]] - layers[i][pick[i]])).sum() for i in range(4))
    assert chosen == pytest.approx(cost)


def test_least_motion_stays_at_max_k_and_beats_the_walk(path_3r4):
    curve, path = path_3r4
    motion = ftws.minimum_joint_motion(curve, radial=path, resolution=60, seeds=6)
    p, jac = planar_fk(curve.robot.lengths, motion.q)
    np.testing.assert_allclose(p[:, 1], 0, atol=1e-9)
    k = numpy_k(jac, 1)
    assert np.all(k >= curve.max_k[motion.bins] * (1 - 1e-6))
    np.testing.assert_array_equal(motion.bins, path.bins)
    per_joint = np.degrees(np.abs(wrapped(np.diff(motion.q, axis=0)))).sum(axis=0)
    np.testing.assert_allclose(motion.joint_motion_per_joint_deg, per_joint, rtol=1e-9)
    assert motion.joint_motion_deg == pytest.approx(per_joint.sum())
    # The walk's configurations (and mirrors) are among the candidates, so the shortest path is no longer.
    assert motion.joint_motion_deg <= path.joint_motion_deg + 1e-9
    assert motion.ends.shape == (3, 3)
    np.testing.assert_array_equal(motion.ends[0], motion.q[0])


def test_near_maximizers_are_at_max_k_by_numpy(curve_3r2):
    regions = ftws.ft_regions(curve_3r2)
    bins = np.nonzero(regions.in_region)[0]
    layers, ks = _paths.near_maximizers(curve_3r2, bins, resolution=40, tolerance=1e-6, seeds=4)
    assert len(layers) == bins.size
    for layer, kk, b in zip(layers, ks, bins):
        if layer.shape[0] == 0:
            continue
        p, jac = planar_fk(curve_3r2.robot.lengths, layer)
        np.testing.assert_allclose(numpy_k(jac, 1), kk, rtol=1e-9)
        assert np.all(kk >= curve_3r2.max_k[b] * (1 - 1e-6))
        d = np.hypot(p[:, 0], p[:, 1])
        assert np.all((d >= curve_3r2.bin_edges[b] - 1e-9) & (d <= curve_3r2.bin_edges[b + 1] + 1e-9))


def numpy_branch_end(lengths, q0, radii, threshold, failures):
    """Follow the local maximum of K from q0 through |p| = radii in turn with scipy's SLSQP on numpy SVDs.

    Each radius starts from the previous optimum (continuation, never a reconfiguration).  Returns the last
    radius before K first falls below ``threshold``, and K along the way.
    """
    lengths = np.asarray(lengths)

    def sig(z):
        q = np.concatenate([[0.0], z[:-1]])[None]
        phi = np.cumsum(q, axis=-1)
        tip = np.stack([np.cos(phi), np.sin(phi)], axis=-2) * lengths
        p = tip.sum(axis=-1)
        before = np.cumsum(tip, axis=-1) - tip  # joint i's position
        jac = np.stack([-(p[..., 1:2] - before[..., 1, :]), p[..., 0:1] - before[..., 0, :]], axis=-2)
        return np.array(
            [
                np.linalg.svd(np.delete(jac, list(f), axis=-1), compute_uv=False)[0, -1]
                for f in itertools.combinations(range(lengths.size), failures)
            ]
        ), p[0]

    x = np.asarray(q0, float)[1:]
    ks = []
    last = radii[0]
    for d in radii:
        constraints = [
            {"type": "ineq", "fun": lambda z: sig(z)[0] - z[-1]},
            {"type": "eq", "fun": lambda z, d=d: np.sum(sig(z)[1] ** 2) - d**2},
        ]
        z0 = np.concatenate([x, [sig(np.concatenate([x, [0.0]]))[0].min()]])
        res = minimize(
            lambda z: -z[-1],
            z0,
            jac=lambda z: np.concatenate([np.zeros(z.size - 1), [-1.0]]),
            constraints=constraints,
            method="SLSQP",
            options=dict(ftol=1e-13, maxiter=300),
        )
        x = res.x[:-1]
        s, p = sig(np.concatenate([x, [0.0]]))
        assert abs(np.hypot(*p) - d) < 1e-6
        ks.append(s.min())
        if ks[-1] < threshold:
            break
        last = d
    return last, np.array(ks)


def test_robot_5_without_reconfiguration_from_the_inner_edge_against_a_numpy_continuation():
    """Ben-Gharbia et al. 2014, Robot 5 (L_a, L_d, L_a, L_b): starting at the inner edge of its large piece and
    never reconfiguring, the arm keeps K_opt only up to where its branch ends, short of the best single branch."""
    curve = ftws.max_k_curve("bg2014-4r-5", resolution=24, bins=BINS, refine=True, progress=False)
    path = ftws.radial_path(curve)
    assert path.jumps.size > 0
    r_in, end = path.inner_kept_annulus
    assert r_in == pytest.approx(path.annulus[0])
    assert path.inner_kept_area_fraction == pytest.approx((end**2 - r_in**2) / path.reach**2)
    assert path.inner_kept_area_fraction <= path.follow_kept_area_fraction + 1e-12
    assert path.inner_kept_fraction == pytest.approx(path.inner_kept_area_fraction / path.area_fraction)
    # What the branch reaches, bin by bin, is K at configurations in those bins (by numpy SVD).
    kept = curve.bin_edges[path.bins + 1] <= end + 1e-12
    assert np.all(path.inner_follow_k[kept] >= path.threshold * (1 - 1e-9))
    assert not kept.all() and path.inner_follow_k[kept.sum()] < path.threshold * (1 - 1e-9)
    # The same start followed by an independent optimizer on a radial grid five times finer than the bins.
    width = curve.bin_edges[1] - curve.bin_edges[0]
    radii = np.arange(path.distance[0], path.annulus[1], width / 5)
    numpy_end, _ = numpy_branch_end(curve.robot.lengths, path.q[0], radii, path.threshold * (1 - 1e-6), 2)
    assert abs(numpy_end - end) <= 1.5 * width
