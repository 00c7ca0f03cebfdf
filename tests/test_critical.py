"""Critical values (Burdick 1988; Paredis & Khosla 1996): the closed form and the numerical singular image, planar arms.

Oracles: enumeration of every sign vector in numpy, and singular values of a
Jacobian obtained by central finite differences of a numpy forward
kinematics.  (The spatial critical curves are tested in test_spatial.py.)
"""

import itertools

import numpy as np
import pytest

import ftws

RESOLUTION, BINS = 20, 256  # shared by the planar singular-image tests


def tip(lengths, theta):
    phi = np.cumsum(theta, axis=-1)
    return np.stack([np.sum(lengths * np.cos(phi), -1), np.sum(lengths * np.sin(phi), -1)], -1)


def fd_jacobian(lengths, theta, h=1e-6):
    return np.stack(
        [(tip(lengths, theta + h * e) - tip(lengths, theta - h * e)) / (2 * h) for e in np.eye(len(theta))], axis=-1
    )


def every_signed_sum(lengths):
    a = np.asarray(lengths, float)
    return np.abs(np.array(list(itertools.product((1.0, -1.0), repeat=a.size))) @ a)


ARMS = [(1.0, 1.0, 1.0), (1.0, 0.7, 0.4, 0.3), (0.9, 1.3, 0.5, 0.8, 0.6), (1.0, 1.0, 1.0, 1.0)]


# ------------------------------------------------------------ closed form
@pytest.mark.parametrize("lengths", ARMS + [tuple(np.random.default_rng(4).uniform(0.1, 2, 6).tolist())])
def test_closed_form_is_every_signed_sum(lengths):
    expected = np.unique(np.round(every_signed_sum(lengths), 12))
    got = ftws.critical_radii(ftws.Planar(lengths))
    np.testing.assert_allclose(got, expected, atol=1e-11)
    assert np.all(np.diff(got) > 0)


def test_closed_form_examples():
    np.testing.assert_allclose(ftws.critical_radii(ftws.Planar([1, 1, 1])), [1.0, 3.0])
    np.testing.assert_allclose(ftws.critical_radii(ftws.Planar([1, 1, 1, 1])), [0.0, 2.0, 4.0])
    np.testing.assert_allclose(ftws.critical_radii(ftws.catalog["equal-4r"]), [0.0, 2.0, 4.0])


def test_collinear_configurations_are_singular():
    """Independent of the closed form: every all-0/pi configuration has rank J < 2 at one of the radii."""
    lengths = np.array([0.9, 1.3, 0.5, 0.8])
    radii = ftws.critical_radii(ftws.Planar(lengths))
    for turns in itertools.product((0.0, np.pi), repeat=3):
        theta = np.array((0.3,) + turns)
        s = np.linalg.svd(fd_jacobian(lengths, theta), compute_uv=False)
        assert s[-1] < 1e-8
        assert np.min(np.abs(radii - np.linalg.norm(tip(lengths, theta)))) < 1e-12


# ------------------------------------------------------ numerical image
@pytest.mark.parametrize("lengths", ARMS)
def test_singular_image_lands_on_the_critical_circles(lengths):
    image = ftws.singular_image(
        ftws.Planar(lengths), resolution=RESOLUTION, bins=BINS, progress=False, dtype=np.float64
    )
    closed = np.unique(np.round(every_signed_sum(lengths), 12))
    assert image.points.shape[0] > 0
    distance_to_closed = np.min(np.abs(image.points[:, :1] - closed[None, :]), axis=1)
    assert distance_to_closed.max() < 1e-9
    # ... and finds every circle (each has a collinear configuration, which the grid brackets).
    np.testing.assert_allclose(image.radii, closed, atol=1e-9)


@pytest.mark.parametrize("lengths", ARMS[1:3])
def test_singular_image_configurations_are_singular(lengths):
    """At the returned q the finite-difference Jacobian loses rank and the tip is at the returned distance."""
    lengths = np.asarray(lengths)
    image = ftws.singular_image(
        ftws.Planar(lengths), resolution=RESOLUTION, bins=BINS, progress=False, dtype=np.float64
    )
    pick = np.random.default_rng(0).choice(image.q.shape[0], 25, replace=False)
    for q, point in zip(image.q[pick], image.points[pick]):
        s = np.linalg.svd(fd_jacobian(lengths, q), compute_uv=False)
        assert s[-1] < 1e-6 * s[0]
        assert np.linalg.norm(tip(lengths, q)) == pytest.approx(point[0], abs=1e-9)


def test_grid_sigma_is_a_per_bin_minimum():
    """grid_sigma of a bin is the smallest sigma_min of the grid points whose |p| falls in it (numpy brute force)."""
    lengths = np.array([1.0, 0.7, 0.4])
    res, bins = RESOLUTION, BINS  # the shapes compiled for ARMS[0]
    image = ftws.singular_image(ftws.Planar(lengths), resolution=res, bins=bins, progress=False, dtype=np.float64)
    axis = -np.pi + np.arange(res) * 2 * np.pi / res
    t2, t3 = np.meshgrid(axis, axis, indexing="ij")
    theta = np.stack([np.zeros(t2.size), t2.ravel(), t3.ravel()], -1)
    sigma = np.array([np.linalg.svd(fd_jacobian(lengths, t), compute_uv=False)[-1] for t in theta])
    cell = np.clip(np.floor(np.linalg.norm(tip(lengths, theta), axis=-1) / lengths.sum() * bins), 0, bins - 1)
    expected = np.full(bins, np.inf)
    np.minimum.at(expected, cell.astype(int), sigma)
    np.testing.assert_allclose(image.grid_sigma, expected, rtol=1e-6, atol=1e-8)


# ------------------------------------------------------------- errors
def test_closed_form_refuses_a_spatial_arm():
    with pytest.raises(TypeError, match="singular_image"):
        ftws.critical_radii(ftws.catalog["pk1996-5dof"].robot)


@pytest.mark.parametrize("kwargs, match", [({"bins": (10, 10)}, "bins"), ({"bins": 0}, "bins")])
def test_singular_image_bad_bins(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ftws.singular_image(ftws.Planar([1, 1, 1]), resolution=8, progress=False, **kwargs)


def test_singular_image_refuses_a_non_redundant_arm():
    with pytest.raises(ValueError, match="not redundant"):
        ftws.singular_image(ftws.Planar([1, 1]), resolution=8, progress=False)
