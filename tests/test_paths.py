"""Radial paths (SPEC §5): configurations on the ray, continuity, jumps, the continuous alternative."""

import math

import numpy as np
import pytest
from test_refine import BINS, numpy_k, planar_fk

import ftws
from ftws.maps import paths as _paths
from ftws.maps.curve import MaxKCurve


@pytest.fixture(scope="module")
def path_3r4():
    # (L_l, L_l, L_s): W(K_opt) is one wide annulus around the design point.
    curve = ftws.max_k_curve("bg2014-3r-4", resolution=48, bins=BINS, refine=True, progress=False)
    return curve, ftws.radial_path(curve)


def test_joint_motion_wraps_angles():
    q = np.array([[3.0, 0.0], [-3.0, 0.1], [-2.9, -0.1]])
    # 3 -> -3 is 2 pi - 6 the short way round.
    np.testing.assert_allclose(_paths.joint_motion(q), [2 * np.pi - 6 + 0.1, 0.1 + 0.2])


def test_path_runs_from_the_design_point_to_the_annulus_edge(path_3r4):
    curve, path = path_3r4
    r_in, r_out = path.annulus
    assert path.design_distance == pytest.approx(math.sqrt(2 / 3))
    assert curve.bin_edges[path.bins[0]] <= path.design_distance < curve.bin_edges[path.bins[0] + 1]
    assert curve.bin_edges[path.bins[-1] + 1] == pytest.approx(r_out)
    np.testing.assert_array_equal(np.diff(path.bins), 1)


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
    steps = np.degrees(_paths.joint_motion(path.q))
    smooth = np.setdiff1d(np.arange(1, path.bins.size), path.jumps) - 1
    assert np.all(steps[smooth] < 20)  # a bin is reach / 40 wide
    assert path.joint_motion_deg == pytest.approx(steps.sum())
    assert path.reconfiguration_deg == pytest.approx(steps[path.jumps - 1].sum() if path.jumps.size else 0)
    # A jump is where continuation falls short of max K (and the maximum is elsewhere).
    short = path.continued_k < path.max_k * (1 - 1e-6)
    assert set(path.jumps) <= set(np.nonzero(short)[0])


def test_continuous_alternative_is_continuous_and_under_the_envelope(path_3r4):
    curve, path = path_3r4
    p, jac = planar_fk(curve.robot.lengths, path.follow_q)
    np.testing.assert_allclose(p[:, 1], 0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1]), path.follow_distance, atol=1e-12)
    np.testing.assert_allclose(numpy_k(jac, 1), path.follow_k, rtol=1e-9)
    assert np.all(path.follow_k <= curve.max_k[path.bins] + 1e-12)
    assert np.all(np.degrees(_paths.joint_motion(path.follow_q)) < 20)
    kept = path.follow_k >= path.threshold * (1 - 1e-6)
    assert path.follow_kept_radius >= path.design_distance
    assert 0 <= path.follow_kept_fraction <= 1
    if path.jumps.size == 0:  # nothing to reconfigure: the alternative is the max-K path
        assert kept.all() and path.follow_kept_fraction == 1


def test_design_point_outside_the_region_gives_an_empty_crossing():
    curve = ftws.max_k_curve("bg2014-3r-4", resolution=48, bins=BINS, refine=True, progress=False)
    path = ftws.radial_path(curve, threshold=10.0)
    assert path.annulus is None and path.bins.size == 1 and path.joint_motion_deg == 0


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
