"""Fault-tolerant regions W(tau) (Ben-Gharbia et al. 2014) on curves whose annuli are known."""

import math

import numpy as np
import pytest

import ftws
from ftws.results.curve import MaxKCurve


def synthetic_curve(values, reach, k_opt=None, name=None):
    """A MaxKCurve with given per-bin max_k on equal bins of [0, reach] (only what regions read)."""
    values = np.asarray(values, float)
    bins = values.size
    robot = ftws.Planar([reach / 2, reach / 2])
    return MaxKCurve(
        robot=robot,
        failures=1,
        bin_edges=np.linspace(0, reach, bins + 1),
        max_k=values,
        argmax_q=np.zeros((bins, 2)),
        argmax_distance=np.zeros(bins),
        sigmas=values[:, None],
        grid=ftws.joint_grid(robot, 4),
        dtype="float64",
        k_opt=k_opt,
        name=name,
    )


# ------------------------------------------------------------- known annuli
def test_piecewise_constant_curve_gives_its_annuli_exactly():
    reach, bins = 2.0, 100
    r = (np.arange(bins) + 0.5) * reach / bins
    values = np.where(((r > 0.3) & (r < 0.5)) | ((r > 1.0) & (r < 1.6)), 1.0, 0.2)
    regions = ftws.ft_regions(synthetic_curve(values, reach), 0.9, design_distance=1.2)
    np.testing.assert_allclose(regions.annuli, [[0.3, 0.5], [1.0, 1.6]], atol=1e-12)
    assert regions.pieces == 2
    assert regions.design_piece == 1 and regions.design_annulus == pytest.approx((1.0, 1.6))
    # Each annulus' area over the reach disk's: (0.5^2 - 0.3^2) / 4 and (1.6^2 - 1^2) / 4; the largest is the second.
    np.testing.assert_allclose(regions.piece_area_fractions, [0.04, 0.39], atol=1e-12)
    assert regions.largest_piece == 1
    assert ftws.ft_regions(synthetic_curve(values, reach), 5.0).largest_piece is None
    assert regions.area_fraction == pytest.approx(((0.5**2 - 0.3**2) + (1.6**2 - 1.0**2)) / reach**2)
    assert regions.radial_fraction == pytest.approx((0.2 + 0.6) / reach)
    assert regions.in_region.sum() == 40


def test_smooth_curve_region_contains_the_true_annulus_within_one_bin():
    # Bin maxima of g(r) = 1 - (r - 1)^2 on [0, 2]: W(0.75) = {|r - 1| <= 1/2}.
    reach, bins = 2.0, 64
    edges = np.linspace(0, reach, bins + 1)
    nearest = np.clip(1.0, edges[:-1], edges[1:])  # where g peaks within each bin
    values = 1 - (nearest - 1) ** 2
    regions = ftws.ft_regions(synthetic_curve(values, reach), 0.75)
    assert regions.pieces == 1
    r_in, r_out = regions.annuli[0]
    width = reach / bins
    assert r_in <= 0.5 <= r_in + width and r_out - width <= 1.5 <= r_out
    exact_area = (1.5**2 - 0.5**2) / reach**2
    assert exact_area <= regions.area_fraction <= exact_area + 2 * 2 * width * 1.5 / reach**2


def test_region_is_empty_above_the_maximum_and_the_whole_disk_below_the_minimum():
    values = np.linspace(0.2, 0.8, 50)
    above = ftws.ft_regions(synthetic_curve(values, 3.0), 0.9, design_distance=1.0)
    assert above.pieces == 0 and above.area_fraction == 0 and above.design_piece is None
    below = ftws.ft_regions(synthetic_curve(values, 3.0), 0.1, design_distance=1.0)
    np.testing.assert_allclose(below.annuli, [[0.0, 3.0]])
    assert below.area_fraction == pytest.approx(1.0) and below.radial_fraction == pytest.approx(1.0)


def test_empty_bins_split_a_region():
    values = np.array([1.0, 1.0, np.nan, 1.0, 0.0, 1.0])
    regions = ftws.ft_regions(synthetic_curve(values, 6.0), 0.5)
    np.testing.assert_allclose(regions.annuli, [[0, 2], [3, 4], [5, 6]])


# ------------------------------------------------------ fraction and rtol
def test_fraction_of_k_opt_and_relative_tolerance_on_a_plateau():
    k_opt = 0.4
    # A plateau at k_opt, reached to within rounding (as a refined curve reaches it).
    values = np.array([0.1, k_opt * (1 - 3e-7), k_opt, k_opt * (1 - 2e-6), 0.35, 0.1])
    curve = synthetic_curve(values, 6.0, k_opt=k_opt)
    assert ftws.ft_regions(curve).threshold == k_opt
    assert ftws.ft_regions(curve).rtol == 1e-9  # a float64 curve
    np.testing.assert_allclose(ftws.ft_regions(curve).annuli, [[2, 3]])
    np.testing.assert_allclose(ftws.ft_regions(curve, rtol=1e-6).annuli, [[1, 3]])
    np.testing.assert_allclose(ftws.ft_regions(curve, rtol=1e-5).annuli, [[1, 4]])
    np.testing.assert_allclose(ftws.ft_regions(curve, rtol=0).annuli, [[2, 3]])
    curve.dtype = "float32"
    assert ftws.ft_regions(curve).rtol == 1e-6
    np.testing.assert_allclose(ftws.ft_regions(curve).annuli, [[1, 3]])
    ninety = ftws.ft_regions(curve, fraction=0.85)
    assert ninety.threshold == pytest.approx(0.34) and ninety.fraction == 0.85
    np.testing.assert_allclose(ninety.annuli, [[1, 5]])


def test_design_distance_comes_from_the_catalog():
    entry = ftws.catalog["bg2014-3r-4"]
    curve = synthetic_curve(np.full(10, 1.0), 3.0, k_opt=entry.k_opt, name=entry.name)
    assert ftws.ft_regions(curve).design_distance is None  # not that robot
    curve.robot = entry.robot
    assert ftws.ft_regions(curve).design_distance == pytest.approx(math.sqrt(2 / 3))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(threshold=0.5, fraction=0.9), "not both"),
        (dict(threshold=-0.1), "threshold"),
        (dict(threshold=float("nan")), "threshold"),
        (dict(fraction=0.0), "fraction"),
        (dict(threshold=0.5, rtol=1.5), "rtol"),
        (dict(threshold=0.5, rtol=-1e-3), "rtol"),
        (dict(threshold=0.5, design_distance=-1.0), "design_distance"),
        (dict(threshold=0.5, rtol=1.0), "rtol must be a finite number >= 0 and < 1, got 1.0"),
        (dict(threshold=float("inf")), "threshold must be a finite number > 0, got inf"),
        (dict(threshold=0.5, design_distance=float("nan")), "design_distance must be a finite number >= 0"),
    ],
)
def test_bad_arguments_are_value_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ftws.ft_regions(synthetic_curve(np.ones(4), 1.0, k_opt=1.0), **kwargs)


def test_fraction_needs_k_opt():
    with pytest.raises(ValueError, match="k_opt"):
        ftws.ft_regions(synthetic_curve(np.ones(4), 1.0))
    with pytest.raises(TypeError, match="threshold"):
        ftws.ft_regions(synthetic_curve(np.ones(4), 1.0), "0.5")
    with pytest.raises(TypeError, match="fraction must be a finite number > 0, got True"):
        ftws.ft_regions(synthetic_curve(np.ones(4), 1.0, k_opt=1.0), fraction=True)


def test_design_distance_is_the_designs_only_at_its_own_k():
    """bg2014-4r designs are made for two locked joints; their design point is at |p| = 1/sqrt(2)."""
    entry = ftws.catalog["bg2014-4r-3"]
    curve = synthetic_curve(np.full(10, 1.0), 3.0, k_opt=entry.k_opt, name=entry.name)
    curve.robot = entry.robot
    curve.failures = 2
    assert ftws.ft_regions(curve).design_distance == pytest.approx(1 / math.sqrt(2))
    curve.failures = 1  # the same arm, another k: K_opt and the design point do not hold
    assert ftws.ft_regions(curve).design_distance is None


# ----------------------------------------------------------- a real design
def test_largest_3r_design_region_holds_its_design_point():
    # Ben-Gharbia et al. 2014, Section V: (L_l, L_l, L_s) exceeds K_opt at the design distance, so the
    # design point lies strictly inside an annulus of W(K_opt).
    curve = ftws.max_k_curve("bg2014-3r-4", resolution=48, bins=40, refine=True, progress=False)
    regions = ftws.ft_regions(curve)
    r_in, r_out = regions.design_annulus
    assert r_in < math.sqrt(2 / 3) < r_out
    assert np.all(curve.max_k[regions.in_region] >= curve.k_opt * (1 - 1e-6))
    assert np.all(curve.max_k[~regions.in_region] < curve.k_opt * (1 - 1e-6))
