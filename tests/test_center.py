"""max-K curves with the distance measured from a point (``center=``), against brute-force numpy."""

import itertools
import math

import numpy as np
import pytest
from helpers import numpy_planar_jacobian, numpy_reduced_sigmas

import ftws
from ftws.designs.screws import rebased_at


def numpy_dh_position(robot, q):
    """End effector of a standard DH arm by 4 x 4 matrix products, q (N, n)."""
    out = []
    for qi in q:
        t = np.eye(4)
        for i in range(robot.n_joints):
            th, d, a, al = qi[i] + robot.offset[i], robot.d[i], robot.a[i], robot.alpha[i]
            ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(al), math.sin(al)
            t = t @ np.array(
                [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
            )
        out.append(t[:3, 3])
    return np.array(out)


def numpy_dh_jacobian(robot, q, h=1e-6):
    """dp/dq by central differences of the numpy forward kinematics: (N, 3, n)."""
    cols = []
    for j in range(robot.n_joints):
        step = np.zeros(robot.n_joints)
        step[j] = h
        cols.append((numpy_dh_position(robot, q + step) - numpy_dh_position(robot, q - step)) / (2 * h))
    return np.stack(cols, axis=-1)


def full_turn_grid(n, resolution):
    axis = -np.pi + np.arange(resolution) * (2 * np.pi / resolution)
    return np.array(list(itertools.product(axis, repeat=n)))


def brute_force_curve(k, dist, bins, reach):
    """Per bin: the largest K among the points whose distance falls in it (NaN where none)."""
    index = np.clip(np.floor(dist * (bins / reach)).astype(int), 0, bins - 1)
    best = np.full(bins, np.nan)
    for b in range(bins):
        if np.any(index == b):
            best[b] = k[index == b].max()
    return best


def compare(curve, expected):
    assert np.array_equal(np.isfinite(curve.max_k), np.isfinite(expected))
    np.testing.assert_allclose(curve.max_k[np.isfinite(expected)], expected[np.isfinite(expected)], atol=1e-6)


def test_planar_curve_about_an_off_axis_point():
    arm = ftws.Planar([1.0, 0.7, 0.5])
    center = np.array([0.6, -0.3])
    bins, res = 12, 14
    curve = ftws.max_k_curve(arm, 1, resolution=res, bins=bins, center=center, dtype=np.float64, progress=False)
    assert curve.grid.joints == (0, 1, 2)  # the centre is off joint 1's axis: theta_1 matters
    q = full_turn_grid(3, res)
    jac = numpy_planar_jacobian(arm.lengths, q)
    k = numpy_reduced_sigmas(jac, 1).min(axis=-1)
    phi = np.cumsum(q, axis=-1)
    tip = np.stack([(arm.lengths * np.cos(phi)).sum(-1), (arm.lengths * np.sin(phi)).sum(-1)], axis=-1)
    reach = arm.reach() + np.linalg.norm(center)
    assert curve.bin_edges[-1] == pytest.approx(reach)
    compare(curve, brute_force_curve(k, np.linalg.norm(tip - center, axis=-1), bins, reach))
    # argmax_distance is the distance from the centre, inside its bin
    valid = np.isfinite(curve.max_k)
    hit = np.linalg.norm(np.asarray(ftws.position(arm, curve.argmax_q[valid])) - center, axis=-1)
    np.testing.assert_allclose(curve.argmax_distance[valid], hit, atol=1e-12)
    assert np.all(curve.bin_edges[:-1][valid] - 1e-12 <= hit) and np.all(hit <= curve.bin_edges[1:][valid] + 1e-12)
    assert "|p - c|" in ftws.plot_curve(curve).axes[0].get_xlabel()  # the plot says where d is measured from


SPATIAL = ftws.DH(d=[0.3, 0.0, 0.2, 0.0], a=[0.0, 0.8, 0.6, 0.4], alpha=[math.pi / 2, 0.4, -math.pi / 2, 0.0])


def test_spatial_curve_about_an_off_axis_point():
    center = np.array([0.5, 0.2, -0.1])
    bins, res = 8, 6
    curve = ftws.max_k_curve(SPATIAL, 1, resolution=res, bins=bins, center=center, dtype=np.float64, progress=False)
    assert curve.grid.size == res**4
    q = full_turn_grid(4, res)
    k = numpy_reduced_sigmas(numpy_dh_jacobian(SPATIAL, q), 1).min(axis=-1)
    dist = np.linalg.norm(numpy_dh_position(SPATIAL, q) - center, axis=-1)
    compare(curve, brute_force_curve(k, dist, bins, SPATIAL.reach() + np.linalg.norm(center)))


def test_a_centre_on_the_base_axis_keeps_joint_1_off_the_grid():
    """|p - c| and K do not depend on theta_1 for c on the base z axis: the theta_1 = 0 slice suffices."""
    center = np.array([0.0, 0.0, 0.4])
    bins, res = 8, 6
    curve = ftws.max_k_curve(SPATIAL, 1, resolution=res, bins=bins, center=center, dtype=np.float64, progress=False)
    assert curve.grid.joints == (1, 2, 3)
    q = full_turn_grid(4, res)  # brute force over every joint, theta_1 included
    k = numpy_reduced_sigmas(numpy_dh_jacobian(SPATIAL, q), 1).min(axis=-1)
    dist = np.linalg.norm(numpy_dh_position(SPATIAL, q) - center, axis=-1)
    compare(curve, brute_force_curve(k, dist, bins, SPATIAL.reach() + 0.4))


def test_centre_is_in_the_cache_key_and_the_file(tmp_path):
    path = tmp_path / "c.h5"
    kwargs = dict(resolution=6, bins=6, dtype=np.float64, progress=False)
    first = ftws.max_k_curve(SPATIAL, 1, center=[0.5, 0.0, 0.0], cache=path, **kwargs)
    again = ftws.max_k_curve(SPATIAL, 1, center=[0.5, 0.0, 0.0], cache=path, **kwargs)
    assert again.metadata["cache"] == "hit"
    np.testing.assert_array_equal(again.center, [0.5, 0.0, 0.0])
    np.testing.assert_array_equal(again.max_k, first.max_k)
    with pytest.raises(ValueError):  # another centre is another request
        ftws.max_k_curve(SPATIAL, 1, center=[0.4, 0.0, 0.0], cache=path, **kwargs)
    plain = ftws.max_k_curve(SPATIAL, 1, **kwargs)
    assert plain.center is None and "center" not in plain.metadata["request"]


@pytest.mark.parametrize(
    "center, match",
    [([1.0, 2.0], "3 finite numbers"), ([0.0, np.nan, 0.0], "finite"), ("here", "center")],
)
def test_bad_centres_are_named(center, match):
    with pytest.raises(ValueError, match=match):
        ftws.max_k_curve(SPATIAL, 1, resolution=4, bins=4, center=center, progress=False)


def test_centre_curve_is_the_curve_of_the_arm_rebased_at_the_centre():
    """The same arm written with its base origin at c (a modified DH table) has |p| = |p - c| and the same K."""
    center = np.array([0.5, 0.2, -0.1])
    rebased = rebased_at(SPATIAL, center)
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (20, 4))
    np.testing.assert_allclose(
        np.linalg.norm(numpy_dh_position(SPATIAL, q) - center, axis=-1),
        np.asarray(ftws.distance(rebased, q)),
        atol=1e-12,
    )
    np.testing.assert_allclose(ftws.fault_tolerance(rebased, q, 1), ftws.fault_tolerance(SPATIAL, q, 1), atol=1e-12)
    assert not rebased.free_first_joint  # joint 1 now turns the tip about an axis off the base origin
