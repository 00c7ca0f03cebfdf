"""max-K curves on dense grids against a brute-force numpy computation and published design values."""

import dataclasses
import itertools
import math

import numpy as np
import pytest
from helpers import assert_close, numpy_planar_jacobian, numpy_reduced_sigmas

import ftws
from ftws.cli import main as cli
from ftws.kernel import measures as _measures
from ftws.kinematics.chain import chain_from_dh

L_S, L_L = math.sqrt(2 / 3), math.sqrt(2)
K_OPT_3R = 1 / math.sqrt(3)


def brute_force_curve(lengths, failures, resolution, bins, ranges=None):
    """Every grid point in numpy: theta_1 = 0, theta_2.. on [-pi, pi) (or the closed ranges)."""
    n = len(lengths)
    axes = []
    for j in range(1, n):
        if ranges and ranges[j] is not None:
            axes.append(np.linspace(*ranges[j], resolution))
        else:
            axes.append(-np.pi + 2 * np.pi * np.arange(resolution) / resolution)
    q = np.array(list(itertools.product([0.0], *axes)))
    jac = numpy_planar_jacobian(lengths, q)
    k = numpy_reduced_sigmas(jac, failures).min(axis=-1)
    dist = np.linalg.norm(jac[:, :, 0], axis=-1)  # |R90 (p - p_1)| = |p|
    reach = sum(lengths)
    which = np.clip(np.floor(dist / reach * bins).astype(int), 0, bins - 1)
    best = np.full(bins, -np.inf)
    np.maximum.at(best, which, k)
    return best


@pytest.mark.parametrize(
    "lengths,failures,resolution",
    [([L_S, L_S, L_S], 1, 48), ([1.0, 0.8, 0.5, 0.3], 2, 14), ([1.0, 0.6, 0.7, 0.2], 1, 14)],
)
def test_grid_curve_equals_numpy_brute_force(lengths, failures, resolution):
    bins = 25
    curve = ftws.max_k_curve(ftws.Planar(lengths), failures, resolution=resolution, bins=bins, chunk_size=512)
    expected = brute_force_curve(lengths, failures, resolution, bins)
    filled = np.isfinite(expected)
    assert np.array_equal(np.isfinite(curve.max_k), filled)
    assert_close(curve.max_k[filled], expected[filled], rtol=1e-9, atol=1e-13)


def test_joint_ranges_restrict_the_grid():
    lengths, ranges = [1.0, 0.7, 0.4], [None, (0.2, 1.5), (-2.0, -0.5)]
    curve = ftws.max_k_curve(ftws.Planar(lengths), 1, resolution=30, bins=20, ranges=ranges)
    filled = np.isfinite(curve.max_k)
    q = curve.argmax_q[filled]
    assert np.all((q[:, 1] >= 0.2) & (q[:, 1] <= 1.5) & (q[:, 2] >= -2.0) & (q[:, 2] <= -0.5))
    expected = brute_force_curve(lengths, 1, 30, 20, ranges)
    assert np.array_equal(filled, np.isfinite(expected))
    assert_close(curve.max_k[filled], expected[filled], rtol=1e-9, atol=1e-13)


ROBOTS = [
    (ftws.Planar([L_L, L_L, L_S]), 1),
    (ftws.Planar([1.0, 0.5, 0.8, 0.6]), 2),
    (ftws.DH(d=[0, 0.3, -0.3, 0.2, -0.2], a=[1, 1, 1, 1, 1], alpha=[math.pi / 2, 0, math.pi / 2, 0, 0]), 1),
]


@pytest.mark.parametrize("robot,failures", ROBOTS, ids=lambda r: repr(r))
def test_each_max_is_k_at_its_configuration_and_in_its_bin(robot, failures):
    curve = ftws.max_k_curve(robot, failures, resolution=12, bins=30)
    filled = np.isfinite(curve.max_k)
    assert filled.sum() > 5
    q = curve.argmax_q[filled]
    assert q.shape[1] == robot.n_joints
    assert_close(ftws.fault_tolerance(robot, q, failures), curve.max_k[filled], rtol=1e-12)
    assert_close(ftws.reduced_sigmas(robot, q, failures), curve.sigmas[filled], rtol=1e-12)
    dist = np.asarray(ftws.distance(robot, q))
    assert_close(curve.argmax_distance[filled], dist, rtol=1e-12)
    lo, hi = curve.bin_edges[:-1][filled], curve.bin_edges[1:][filled]
    tol = 1e-12 * robot.reach()
    assert np.all((dist >= lo - tol) & (dist <= hi + tol))
    crit = curve.critical_failure
    assert np.all(crit[~filled] == -1)
    assert_close(curve.sigmas[filled, crit[filled]], curve.max_k[filled], rtol=0)


def test_chunk_size_does_not_change_the_result():
    robot = ftws.Planar([1.0, 0.9, 0.6, 0.3])
    a = ftws.max_k_curve(robot, 2, resolution=10, bins=17, chunk_size=7)
    b = ftws.max_k_curve(robot, 2, resolution=10, bins=17, chunk_size=4096)
    filled = np.isfinite(a.max_k)
    assert np.array_equal(filled, np.isfinite(b.max_k))
    # XLA may round differently for another batch shape (last-bit), so an exact tie between two grid
    # points (this arm has symmetric configurations) can resolve either way: both maxima must agree.
    assert_close(a.max_k[filled], b.max_k[filled], rtol=1e-13)
    assert_close(ftws.fault_tolerance(robot, b.argmax_q[filled], 2), a.max_k[filled], rtol=1e-13)


def test_three_short_links_peak_at_the_design_point():
    """Ben-Gharbia et al. 2014, Section V: three links of L_s: max K peaks at 1/sqrt(3), at distance sqrt(2/3)."""
    curve = ftws.max_k_curve(ftws.Planar([L_S] * 3), 1, resolution=256, bins=200)
    peak = np.nanargmax(curve.max_k)
    assert abs(curve.max_k[peak] - K_OPT_3R) < 1e-4  # a grid is a lower bound: within its resolution
    assert curve.max_k[peak] <= K_OPT_3R + 1e-12  # and never above the optimum
    width = curve.bin_edges[1]
    assert abs(curve.argmax_distance[peak] - L_S) < 2 * width


def test_long_links_beat_the_optimum_at_the_design_distance():
    """Ben-Gharbia et al. 2014, Section V: (L_l, L_l, L_s) has K above 1/sqrt(3) at the design distance sqrt(2/3)."""
    curve = ftws.max_k_curve(ftws.Planar([L_L, L_L, L_S]), 1, resolution=128, bins=200)
    design_bin = np.searchsorted(curve.bin_edges, L_S) - 1
    assert curve.max_k[design_bin] > K_OPT_3R


def test_float32_curve_tracks_float64():
    robot = ftws.Planar([1.0, 0.8, 0.5, 0.3])
    c32 = ftws.max_k_curve(robot, 1, resolution=24, bins=40, dtype=np.float32)
    c64 = ftws.max_k_curve(robot, 1, resolution=24, bins=40, dtype=np.float64)
    assert c32.dtype == "float32" and c64.dtype == "float64"
    both = np.isfinite(c32.max_k) & np.isfinite(c64.max_k)
    assert both.sum() > 30
    # Ties between grid points may flip in float32, but the maxima agree to float32 accuracy.
    assert np.all(np.abs(c32.max_k[both] - c64.max_k[both]) < 1e-5)


def test_new_link_lengths_do_not_recompile_the_grid_step():
    # An internal on purpose: a retrace changes no result, only the kernel's trace counter shows it.
    ftws.max_k_curve(ftws.Planar([1.0, 1.0, 1.0]), 1, resolution=16, bins=8)
    with _measures.counting() as traces:
        ftws.max_k_curve(ftws.Planar([2.0, 0.5, 0.7]), 1, resolution=16, bins=8)
    assert traces["grid_step"] == 0


def test_catalog_entry_supplies_defaults():
    entry = ftws.catalog["equal-4r"]
    curve = ftws.max_k_curve(entry, resolution=8, bins=4)
    assert curve.name == "equal-4r" and curve.failures == entry.failures


def test_metadata_says_what_produced_it():
    curve = ftws.max_k_curve(ftws.Planar([1.0, 1.0, 1.0]), 1, resolution=16, bins=8)
    meta = curve.metadata
    for key in ("ftws_version", "jax_version", "devices", "dtype", "wall_time_s", "request"):
        assert key in meta
    assert meta["request"]["grid"]["resolution"] == [16, 16]


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(bins=0), "bins must be an integer >= 1, got 0"),
        (dict(resolution=(8,)), "one entry per gridded joint"),
        (dict(resolution=0), "got 0"),
        (dict(chunk_size=-4), "got -4"),
        (dict(ranges=[None, (1.0, 0.0), None]), "joint 2"),
        (dict(failures=2), "between 1 and n - m = 1"),
    ],
)
def test_bad_requests_name_the_value(kwargs, match):
    args = dict(failures=1, resolution=8, bins=4) | kwargs
    with pytest.raises(ValueError, match=match):
        ftws.max_k_curve(ftws.Planar([1.0, 1.0, 1.0]), **args)


# ------------------------------------------------- refinement about a point
ARM_ABOUT_A_POINT = ftws.Planar([1.0, 0.7, 0.5])
POINT = np.array([0.6, -0.3])  # off joint 1's axis: every joint is gridded


def numpy_planar_tip(lengths, q):
    phi = np.cumsum(q, axis=-1)
    return np.stack([(lengths * np.cos(phi)).sum(-1), (lengths * np.sin(phi)).sum(-1)], axis=-1)


@pytest.fixture(scope="module")
def about_a_point():
    kwargs = dict(bins=12, center=POINT, dtype=np.float64, progress=False)
    grid = ftws.max_k_curve(ARM_ABOUT_A_POINT, 1, resolution=14, **kwargs)
    refined = ftws.max_k_curve(ARM_ABOUT_A_POINT, 1, resolution=14, refine=True, **kwargs)
    finer = ftws.max_k_curve(ARM_ABOUT_A_POINT, 1, resolution=28, refine=True, **kwargs)
    return grid, refined, finer


def test_refined_curve_about_a_point_is_k_at_its_configurations_within_their_bins(about_a_point):
    grid, refined, _ = about_a_point
    assert refined.metadata["refined"] and "|p - center|" in refined.metadata["refine_method"]
    assert np.all(np.isfinite(refined.max_k))
    assert np.all(refined.max_k >= np.where(np.isfinite(grid.max_k), grid.max_k, -np.inf))  # never below the grid
    assert np.any(refined.max_k > grid.max_k + 1e-3)
    q = refined.argmax_q
    k = numpy_reduced_sigmas(numpy_planar_jacobian(ARM_ABOUT_A_POINT.lengths, q), 1).min(axis=-1)
    assert_close(refined.max_k, k, rtol=1e-10)
    away = np.linalg.norm(numpy_planar_tip(np.asarray(ARM_ABOUT_A_POINT.lengths), q) - POINT, axis=-1)
    assert_close(refined.argmax_distance, away, rtol=0, atol=1e-12)
    tol = 1e-12 * refined.bin_edges[-1]
    assert np.all((away >= refined.bin_edges[:-1] - tol) & (away <= refined.bin_edges[1:] + tol))
    # M_k itself at a pinned distance from the point: |p - c| = d exactly, never above its bin's maximum.
    d = 0.5 * (refined.bin_edges[5] + refined.bin_edges[6])
    k, q = ftws.max_k_at(refined, [d])
    assert_close(np.linalg.norm(numpy_planar_tip(np.asarray(ARM_ABOUT_A_POINT.lengths), q) - POINT, axis=-1), [d])
    assert_close(k, numpy_reduced_sigmas(numpy_planar_jacobian(ARM_ABOUT_A_POINT.lengths, q), 1).min(axis=-1))
    assert k[0] <= refined.max_k[5] + 1e-12


def test_refined_curve_about_a_point_bounds_a_dense_numpy_grid_and_is_grid_independent(about_a_point):
    _, refined, finer = about_a_point
    # Every joint on 100 points (10^6 configurations): numpy SVD, binned by |p - c|, a lower bound per bin.
    axis = -np.pi + 2 * np.pi * np.arange(100) / 100
    q = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    k = numpy_reduced_sigmas(numpy_planar_jacobian(ARM_ABOUT_A_POINT.lengths, q), 1).min(axis=-1)
    away = np.linalg.norm(numpy_planar_tip(np.asarray(ARM_ABOUT_A_POINT.lengths), q) - POINT, axis=-1)
    which = np.clip(np.searchsorted(refined.bin_edges, away, side="right") - 1, 0, refined.bins - 1)
    dense = np.full(refined.bins, -np.inf)
    np.maximum.at(dense, which, k)
    assert np.all(refined.max_k >= dense - 1e-12)  # the refined bin holds the maximum over the bin
    assert np.all(refined.max_k - dense < 0.02)  # and the dense grid comes close to it (its step is 0.063 rad)
    # The grid-independence check of refinement about the base (tests/test_refine.py), about the point.
    np.testing.assert_allclose(refined.max_k, finer.max_k, atol=1e-6, rtol=0)


@pytest.mark.slow
def test_refined_curve_about_a_point_is_that_of_the_arm_with_its_base_moved_to_minus_the_point():
    """The same DH arm as a chain whose base frame is translated by -c: |p| of it is |p - c| of the DH arm."""
    arm = ftws.DH(d=[0.3, 0.0, 0.2, 0.0], a=[0.0, 0.8, 0.6, 0.4], alpha=[math.pi / 2, 0.4, -math.pi / 2, 0.0])
    center = np.array([0.5, 0.2, -0.1])
    base = np.eye(4)
    base[:3, 3] = -center
    moved = dataclasses.replace(chain_from_dh(arm), base=base)
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (16, 4))
    assert_close(np.linalg.norm(np.asarray(ftws.position(arm, q)) - center, axis=-1), ftws.distance(moved, q))
    kwargs = dict(resolution=6, bins=8, dtype=np.float64, progress=False, refine=True)
    about = ftws.max_k_curve(arm, 1, center=center, **kwargs)
    based = ftws.max_k_curve(moved, 1, **kwargs)
    assert about.grid.joints == based.grid.joints == (0, 1, 2, 3)
    assert_close(about.bin_edges, based.bin_edges, rtol=1e-12)
    assert_close(about.max_k, based.max_k, rtol=0, atol=1e-9)
    grid = ftws.max_k_curve(arm, 1, center=center, **(kwargs | dict(refine=False)))
    assert np.all(about.max_k >= np.where(np.isfinite(grid.max_k), grid.max_k, -np.inf))


def test_cli_curve_about_a_point_is_the_refined_curve_about_it(about_a_point, tmp_path, capsys):
    _, refined, _ = about_a_point
    path = tmp_path / "about.h5"
    arm = "planar:1.0,0.7,0.5"
    argv = ["curve", arm, "--center", "0.6", "-0.3", "-r", "14", "-b", "12", "--dtype", "float64", "-q", "--no-plot"]
    assert cli.main(argv + ["-o", str(path)]) == 0
    stored = ftws.load(path)
    np.testing.assert_array_equal(stored.center, POINT)
    assert stored.metadata["refined"]
    assert_close(stored.max_k, refined.max_k, rtol=1e-12)
    capsys.readouterr()
    assert cli.main(["curve", arm, "--center", "1", "2", "3", "-q", "-o", str(tmp_path / "bad.h5")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ftws: error: curve: --center") and err.count("\n") == 1 and "a point of 2" in err
