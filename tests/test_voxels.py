"""The 3-D max-K voxel map: brute force per voxel, against the (rho, z) map of an arm with a free joint 1,
refinement, HDF5 (and xarray), plots and bad input."""

import itertools

import matplotlib.image
import numpy as np
import pytest
import xarray

import ftws
from ftws.plot.results import plot
from ftws.results.binned import tip_rho_z
from ftws.results.summaries import voxels_summary

F64 = np.float64

# Joint 1 limited: the (rho, z) map does not apply, every joint is gridded.  Offsets and d break the
# symmetries that would put grid points on voxel faces.
LIMITED = ftws.DH(
    d=[0.3, 0.1, -0.2, 0.15], a=[0.2, 1.0, 0.8, 0.6], alpha=[1.5, -0.7, 1.2, 0.0], offset=[0.05, 0.1, 0.2, 0],
    limits=[(-1.0, 2.0), (-2.0, 2.5), None, None],
)  # fmt: skip


def grid_points(grid):
    """The grid materialized: (points, n), last joint fastest."""
    axes = [grid.axis(i) for i in range(len(grid.joints))]
    q = np.tile(np.asarray(grid.fixed, dtype=F64), (grid.size, 1))
    q[:, list(grid.joints)] = np.array(list(itertools.product(*axes)))
    return q


def numpy_k(robot, q, failures):
    """K_k by numpy's SVD of the Jacobian with each failure set's columns removed."""
    jac = np.asarray(ftws.jacobian(robot, q), dtype=F64)
    keep = [
        [j for j in range(robot.n_joints) if j not in f]
        for f in itertools.combinations(range(robot.n_joints), failures)
    ]
    return np.min([np.linalg.svd(jac[..., cols], compute_uv=False)[..., -1] for cols in keep], axis=0)


def voxel_of(p, reach, voxels):
    """Voxel indices (P, 3) of tips p (P, 3) on [-R, R]^3, and each point's distance to a face, in voxels."""
    scaled = (p + reach) * (np.asarray(voxels) / (2 * reach))
    index = np.clip(np.floor(scaled).astype(int), 0, np.asarray(voxels) - 1)
    return index, np.min(np.abs(scaled - np.round(scaled)), axis=1)


# One grid, voxel grid and chunk size for every test of the limited arm (several chunks: 5^4 = 625 points in
# chunks of 300), so its grid program is compiled once in this file; the grid pass is computed once too.
SMALL = dict(failures=1, resolution=5, bins=(4, 4, 5), dtype=F64, progress=False, chunk_size=300)


@pytest.fixture(scope="module")
def small():
    return ftws.max_k_voxels(LIMITED, **SMALL)


def test_each_voxel_holds_the_brute_force_maximum_over_all_joints(small):
    voxels = SMALL["bins"]
    result = small
    grid = result.grid
    assert grid.joints == (0, 1, 2, 3) and (grid.lower[0], grid.upper[0]) == (-1.0, 2.0) and not grid.periodic[0]
    q = grid_points(grid)
    assert q[:, 0].min() == -1.0 and q[:, 0].max() == 2.0  # joint 1 over its limits, both ends included
    k = numpy_k(LIMITED, q, 1)
    p = np.asarray(ftws.position(LIMITED, q), dtype=F64)
    index, face = voxel_of(p, LIMITED.reach(), voxels)
    assert face.min() > 1e-9  # no grid point on a voxel face
    expected = np.full(voxels, -np.inf)
    np.maximum.at(expected, tuple(index.T), k)
    expected[~np.isfinite(expected)] = np.nan
    assert 5 < result.reachable.sum() < result.reachable.size
    np.testing.assert_array_equal(result.reachable, np.isfinite(expected))
    np.testing.assert_allclose(result.max_k, expected, rtol=1e-10, atol=1e-14)
    reached = result.reachable
    best_q = result.argmax_q[reached]
    np.testing.assert_allclose(numpy_k(LIMITED, best_q, 1), result.max_k[reached], rtol=1e-10)
    np.testing.assert_allclose(result.sigmas[reached], ftws.reduced_sigmas(LIMITED, best_q, 1, dtype=F64), rtol=1e-10)
    np.testing.assert_allclose(
        result.sigma_min[reached], np.linalg.svd(ftws.jacobian(LIMITED, best_q), compute_uv=False)[:, -1], rtol=1e-9
    )
    tip_index, _ = voxel_of(np.asarray(ftws.position(LIMITED, best_q)), LIMITED.reach(), voxels)
    np.testing.assert_array_equal(tip_index, np.argwhere(reached))
    assert np.isnan(result.argmax_q[~reached]).all()
    np.testing.assert_allclose(result.cell_volumes.sum(), (2 * LIMITED.reach()) ** 3)


def test_the_voxel_map_of_a_free_joint_1_is_the_rotated_rho_z_map():
    """pk1996-5dof: joint 1 turns the arm about z without limits, so K and (rho, z) do not depend on it.

    With the same grid of joints 2..5 (and theta_1 = 0 on the voxel grid), every voxel-grid configuration
    is a rotated (rho, z)-grid configuration with the same K and (rho, z).  Hence (a) a voxel's value is at
    most the (rho, z) map's in the cell of its best tip's (rho, z); (b) each (rho, z) cell's best
    configuration, turned by every theta_1 of the voxel grid, lands in voxels around the ring that all
    hold at least the cell's value, so the ring's voxel maxima reach it from above while (a) bounds them
    by the neighbouring cells; (c) the two maps' overall maxima are equal.  Neither map's code is used to
    compute the other: two kernels, two binnings.
    """
    arm = ftws.catalog["pk1996-5dof"].robot
    r, turns, cells, voxels = 6, 8, (8, 14), (9, 9, 8)
    rz = ftws.max_k_map(arm, 1, resolution=r, bins=cells, dtype=F64, progress=False)
    vox = ftws.max_k_voxels(arm, 1, resolution=(turns,) + (r,) * 4, bins=voxels, dtype=F64, progress=False)
    assert rz.grid.joints == (1, 2, 3, 4) and vox.grid.joints == (0, 1, 2, 3, 4)
    assert 0.0 in vox.grid.axis(0) and vox.grid.axis(1).tolist() == rz.grid.axis(0).tolist()
    reach = arm.reach()
    # (a) upper bound by the (rho, z) cell of the voxel's best tip (either side of an edge if on one).
    reached = np.argwhere(vox.reachable)
    rho_z = tip_rho_z(arm, vox.argmax_q[tuple(reached.T)])
    scaled = np.stack([rho_z[:, 0] * (cells[0] / reach), (rho_z[:, 1] + reach) * (cells[1] / (2 * reach))], axis=1)
    padded = np.pad(np.where(rz.reachable, rz.max_k, -np.inf), 1, constant_values=-np.inf)
    for value, (x, y) in zip(vox.max_k[tuple(reached.T)], scaled):
        near = [(int(np.floor(x + dx)), int(np.floor(y + dy))) for dx in (-1e-9, 1e-9) for dy in (-1e-9, 1e-9)]
        bound = max(padded[min(max(i, -1), cells[0]) + 1, min(max(j, -1), cells[1]) + 1] for i, j in near)
        assert value <= bound + 1e-12
    # (b) every voxel the ring of a cell's best configuration passes through holds at least its value.
    ring_checked = 0
    for i, j in np.argwhere(rz.reachable):
        q = np.tile(rz.argmax_q[i, j], (turns, 1))
        q[:, 0] = vox.grid.axis(0)
        index, face = voxel_of(np.asarray(ftws.position(arm, q), dtype=F64), reach, voxels)
        index = index[face > 1e-9]
        assert np.all(vox.max_k[tuple(index.T)] >= rz.max_k[i, j] - 1e-12), (i, j)
        ring_checked += len(index)
    assert ring_checked > 100
    # (c) the best K overall.
    np.testing.assert_allclose(np.nanmax(vox.max_k), np.nanmax(rz.max_k), rtol=1e-12)


def test_voxel_refinement_only_raises_and_keeps_tips_in_their_voxels_within_limits():
    voxels = (3, 3, 3)
    grid_only = ftws.max_k_voxels(LIMITED, 1, resolution=5, bins=voxels, dtype=F64, progress=False)
    refined = ftws.max_k_voxels(
        LIMITED, 1, resolution=5, bins=voxels, dtype=F64, progress=False, refine=True, grid_check=False
    )
    was = grid_only.reachable
    np.testing.assert_array_equal(refined.grid_max_k, grid_only.max_k)
    assert np.all(refined.reachable[was]) and np.all(refined.max_k[was] >= grid_only.max_k[was])
    assert np.any(refined.max_k[was] > grid_only.max_k[was] + 1e-6)
    reached = refined.reachable
    q = refined.argmax_q[reached]
    np.testing.assert_allclose(numpy_k(LIMITED, q, 1), refined.max_k[reached], rtol=1e-10)
    p = np.asarray(ftws.position(LIMITED, q), dtype=F64)
    lower = np.stack(np.meshgrid(*(e[:-1] for e in refined.edges), indexing="ij"), -1)[reached]
    upper = np.stack(np.meshgrid(*(e[1:] for e in refined.edges), indexing="ij"), -1)[reached]
    assert np.all((lower - 1e-12 <= p) & (p <= upper + 1e-12))
    for joint in (0, 1):
        lo, hi = LIMITED.limits[joint]
        assert np.all((lo <= q[:, joint]) & (q[:, joint] <= hi)), joint
    assert refined.coarse_max_k is None and "grid_check_cells" not in refined.metadata
    assert "refined" in dict(voxels_summary(refined))


def test_voxel_file_round_trip_opens_in_xarray_with_named_dimensions_and_units(tmp_path):
    result = ftws.max_k_voxels(LIMITED, **SMALL, cache=tmp_path / "v.h5")
    assert result.metadata["cache"] == "miss"
    again = ftws.max_k_voxels(LIMITED, **SMALL, cache=tmp_path / "v.h5")
    assert again.metadata["cache"] == "hit"
    loaded = ftws.load(tmp_path / "v.h5")
    assert isinstance(loaded, ftws.MaxKVoxels) and loaded.grid == result.grid
    for field in ("x_edges", "y_edges", "z_edges", "max_k", "argmax_q", "sigmas", "sigma_min"):
        np.testing.assert_array_equal(getattr(loaded, field), getattr(result, field), err_msg=field)
    with xarray.open_dataset(tmp_path / "v.h5", engine="h5netcdf") as ds:
        assert ds["max_k"].dims == ("x", "y", "z")
        assert ds["argmax_q"].dims == ("x", "y", "z", "joint")
        assert ds["sigmas"].dims == ("x", "y", "z", "failure_set")
        np.testing.assert_array_equal(ds["max_k"].values, result.max_k)
        np.testing.assert_allclose(ds["z"].values, result.centres[2])
        assert ds["max_k"].attrs["units"] == "length unit of the robot per radian"
        assert ds["x"].attrs["units"] == "length unit of the robot" and ds["argmax_q"].attrs["units"] == "rad"
        # Selecting by coordinate: the voxel holding the best tip.
        best = np.unravel_index(int(np.nanargmax(result.max_k)), result.bins)
        x, y, z = (c[b] for c, b in zip(result.centres, best))
        assert float(ds["max_k"].sel(x=x, y=y, z=z)) == np.nanmax(result.max_k)


def test_regions_weigh_voxels_by_volume(small):
    result = small
    tau = float(np.nanmedian(result.max_k))
    w = result.region(tau)
    voxel = np.prod([e[1] - e[0] for e in result.edges])
    assert w.mask.sum() == np.sum(result.max_k[result.reachable] >= tau)
    np.testing.assert_allclose(w.volume, w.mask.sum() * voxel)
    np.testing.assert_allclose(w.fraction, w.mask.sum() / result.reachable.sum())
    assert result.region(0.0).fraction == 1.0 and result.region(1e9).volume == 0.0
    with pytest.raises(ValueError, match="tau"):
        result.region(-1.0)


def test_voxel_plots_slices_and_scatter(small, tmp_path):
    result = small
    fig = ftws.plot_voxel_slices(result, tmp_path / "s.png", slices=4, threshold=0.5 * np.nanmax(result.max_k))
    assert matplotlib.image.imread(tmp_path / "s.png").ndim == 3
    drawn = [np.ma.filled(a.get_images()[0].get_array(), np.nan).T for a in fig.axes if a.get_images()]
    layers = [int(np.argmin(np.abs(result.centres[2] - 0.5 * sum(map(float, a.get_title()[6:-1].split(", "))))))
              for a in fig.axes if a.get_images()]  # fmt: skip
    assert len(drawn) == 4
    for image, layer in zip(drawn, layers):
        np.testing.assert_array_equal(image, result.max_k[:, :, layer])
    fig = ftws.plot_voxel_scatter(result, tmp_path / "c.png")
    assert matplotlib.image.imread(tmp_path / "c.png").ndim == 3
    dots = fig.axes[0].collections[0]
    assert len(dots.get_array()) == result.reachable.sum()
    assert plot(result) is not None  # `ftws plot FILE` finds it


def test_bad_input_is_an_error_naming_it():
    with pytest.raises(ValueError, match="planar arm"):
        ftws.max_k_voxels(ftws.Planar([1.0, 1.0, 1.0]), 1, resolution=4)
    for voxels in [(4, 4), (4, 0, 4), (4, 4, 2.5), "abc"]:
        with pytest.raises((ValueError, TypeError), match="bins"):
            ftws.max_k_voxels(LIMITED, 1, resolution=4, bins=voxels)
    for resolution in [(4, 4, 4), 0, (4, 4, 4, 0)]:
        with pytest.raises((ValueError, TypeError), match="resolution"):
            ftws.max_k_voxels(LIMITED, 1, resolution=resolution)
    with pytest.raises(ValueError, match="failures"):
        ftws.max_k_voxels(LIMITED, 4, resolution=4)
