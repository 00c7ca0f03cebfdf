"""The (rho, z) max-K map against the planar max-K curve, brute force over the grid, and across devices."""

import functools
import itertools
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import matplotlib.image
import numpy as np
import pytest
import xarray
from matplotlib.figure import Figure

import ftws
from ftws.plot.results import plot
from ftws.results.binned import tip_rho_z
from ftws.results.summaries import map_summary

F64 = np.float64
RESULTS = Path(__file__).resolve().parent.parent / "results"


def grid_points(grid):
    """The grid materialized: (points, n), last gridded joint fastest (joint 1 at its fixed value)."""
    axes = [grid.axis(i) for i in range(len(grid.joints))]
    q = np.tile(np.asarray(grid.fixed, dtype=F64), (grid.size, 1))
    for i, values in enumerate(itertools.product(*axes)):
        q[i, list(grid.joints)] = values
    return q


def brute_force_map(robot, failures, grid, cells):
    """Per (rho, z) cell the largest K over the grid, by numpy binning of ftws.fault_tolerance and ftws.position."""
    q = grid_points(grid)
    k = ftws.fault_tolerance(robot, q, failures, dtype=F64)
    p = np.asarray(ftws.position(robot, q), dtype=F64)
    rho, z = np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2), p[:, 2]
    reach = robot.reach()
    i = np.clip(np.floor(rho * (cells[0] / reach)).astype(int), 0, cells[0] - 1)
    j = np.clip(np.floor((z + reach) * (cells[1] / (2 * reach))).astype(int), 0, cells[1] - 1)
    best = np.full(cells, -np.inf)
    np.maximum.at(best, (i, j), k)
    # Distance of each point to its nearest cell edge, in cells: points on an edge may go either way.
    edge = np.minimum.reduce(
        [np.abs(x - np.round(x)) for x in (rho * (cells[0] / reach), (z + reach) * (cells[1] / (2 * reach)))]
    )
    return np.where(np.isfinite(best), best, np.nan), edge


ARMS = {
    # A generic 4-joint position arm (offsets and d break every symmetry that puts points on cell edges).
    "dh4": (
        ftws.DH(d=[0.3, 0.1, -0.2, 0.15], a=[0.2, 1.0, 0.8, 0.6], alpha=[1.5, -0.7, 1.2, 0.0], offset=[0, 0.1, 0.2, 0]),
        1,
        14,
        (9, 15),
    ),
}


# One grid, cell grid and chunk size for every test of an arm (so its grid program is compiled once in this
# file), and each map computed once for the tests that only read it.
def map_options(arm):
    _, _, resolution, cells = ARMS[arm]
    return dict(resolution=resolution, bins=cells, dtype=F64, chunk_size=500, progress=False)


@functools.cache
def arm_map(arm):
    robot, failures, _, _ = ARMS[arm]
    return ftws.max_k_map(robot, failures, **map_options(arm))


# pk1996-5dof's map as tests/test_voxels.py and tests/test_cli_map.py compute it (one program for the three).
PK = dict(resolution=6, bins=(8, 14), dtype=F64, progress=False)


@pytest.fixture(scope="module")
def pk_map():
    """pk1996-5dof's map, read by the plot tests."""
    return ftws.max_k_map(ftws.catalog["pk1996-5dof"], 1, **PK)


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_each_cell_holds_the_brute_force_maximum_and_its_configuration(arm):
    robot, failures, _, cells = ARMS[arm]
    result = arm_map(arm)
    expected, edge = brute_force_map(robot, failures, result.grid, cells)
    assert edge.min() > 1e-9  # no grid point on a cell edge: the binning is unambiguous
    assert result.max_k.shape == cells and result.argmax_q.shape == cells + (robot.n_joints,)
    assert result.rho_edges.shape == (cells[0] + 1,) and result.z_edges.shape == (cells[1] + 1,)
    np.testing.assert_allclose(result.rho_edges[[0, -1]], [0, robot.reach()])
    np.testing.assert_allclose(result.z_edges[[0, -1]], [-robot.reach(), robot.reach()])
    np.testing.assert_array_equal(result.reachable, np.isfinite(expected))
    assert 3 < result.reachable.sum() < result.reachable.size
    np.testing.assert_allclose(result.max_k, expected, rtol=1e-12, atol=1e-14)  # NaN where both empty
    assert np.isnan(result.argmax_q[~result.reachable]).all()

    q = result.argmax_q[result.reachable]
    np.testing.assert_allclose(ftws.fault_tolerance(robot, q, failures, dtype=F64), result.max_k[result.reachable])
    np.testing.assert_allclose(
        result.sigmas[result.reachable], ftws.reduced_sigmas(robot, q, failures, dtype=F64), rtol=1e-12
    )
    np.testing.assert_allclose(
        result.sigma_min[result.reachable], np.linalg.svd(ftws.jacobian(robot, q), compute_uv=False)[:, -1], rtol=1e-9
    )
    p = np.asarray(ftws.position(robot, q))
    rho, z = np.hypot(p[:, 0], p[:, 1]), p[:, 2]
    i, j = np.nonzero(result.reachable)
    assert np.all((result.rho_edges[i] <= rho) & (rho <= result.rho_edges[i + 1]))
    assert np.all((result.z_edges[j] <= z) & (z <= result.z_edges[j + 1]))
    np.testing.assert_allclose(tip_rho_z(robot, q), np.stack([rho, z], axis=-1), atol=1e-12)


def cell_distance_ranges(result):
    """Per (rho, z) cell the least and the greatest |p| = sqrt(rho^2 + z^2) of its points (B_rho, B_z) each."""
    r0, r1 = result.rho_edges[:-1, None], result.rho_edges[1:, None]
    z0, z1 = result.z_edges[None, :-1], result.z_edges[None, 1:]
    z_near = np.where((z0 <= 0) & (0 <= z1), 0.0, np.minimum(np.abs(z0), np.abs(z1)))
    near = np.hypot(r0, z_near)
    far = np.hypot(r1, np.maximum(np.abs(z0), np.abs(z1)))
    return near, far


def test_the_map_folded_onto_the_distance_bounds_the_max_k_curve_bin_by_bin():
    # The map and the max-K curve of the same arm on the same grid bin the same K values, one by (rho, z),
    # the other by |p| = sqrt(rho^2 + z^2). So every curve bin is at most the best map cell that its shell
    # crosses, every map cell is at most the best curve bin its distance range crosses, and the overall
    # maxima are one and the same configuration's K.
    robot, failures, resolution, cells = ARMS["dh4"]
    result = arm_map("dh4")
    curve = ftws.max_k_curve(robot, failures, resolution=resolution, bins=10, dtype=F64, progress=False)
    assert curve.grid.describe() == result.grid.describe()
    near, far = cell_distance_ranges(result)
    cell_k = np.where(result.reachable, result.max_k, -np.inf)
    curve_k = np.where(np.isfinite(curve.max_k), curve.max_k, -np.inf)
    lo, hi = curve.bin_edges[:-1], curve.bin_edges[1:]
    checked = 0
    for b in np.nonzero(np.isfinite(curve.max_k))[0]:
        crossing = (near <= hi[b]) & (far >= lo[b])
        assert curve.max_k[b] <= cell_k[crossing].max() * (1 + 1e-12)
        checked += 1
    for i, j in zip(*np.nonzero(result.reachable)):
        crossing = (lo <= far[i, j]) & (hi >= near[i, j])
        assert result.max_k[i, j] <= curve_k[crossing].max() * (1 + 1e-12)
    assert checked >= 5
    np.testing.assert_allclose(np.nanmax(result.max_k), np.nanmax(curve.max_k), rtol=1e-12)


def test_save_and_load_round_trip_with_named_axes(tmp_path):
    robot, failures, _, cells = ARMS["dh4"]
    result = ftws.max_k_map(robot, failures, **map_options("dh4"), cache=tmp_path / "m.h5")
    assert result.metadata["cache"] == "miss"
    again = ftws.max_k_map(robot, failures, **map_options("dh4"), cache=tmp_path / "m.h5")
    assert again.metadata["cache"] == "hit"
    path = ftws.save(result, tmp_path / "copy.h5")
    loaded = ftws.load(path)
    assert isinstance(loaded, ftws.MaxKMap)
    for field in ("rho_edges", "z_edges", "max_k", "argmax_q", "sigmas", "sigma_min", "reachable"):
        np.testing.assert_array_equal(getattr(loaded, field), getattr(result, field), err_msg=field)
    assert loaded.robot.describe() == robot.describe() and loaded.grid == result.grid
    assert loaded.failures == failures and loaded.dtype == "float64"
    with h5py.File(path) as f:
        assert [dim.label for dim in f["max_k"].dims] == ["rho", "z"]
        np.testing.assert_allclose(f["max_k"].dims[0][0][()], result.centres[0])
        for name in ("max_k", "argmax_q", "sigmas", "sigma_min", "rho_edges", "z_edges"):
            assert f[name].attrs["description"] and f[name].attrs["units"]


# The dh4 arm's map as arm_map computes it (6 chunks of 500 points): on a 2-core machine the session has
# two CPU devices, and the 2-device process loads that program from the session's cache.
RUNNER = textwrap.dedent("""
    import sys, jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    import ftws
    robot = ftws.DH(d={d}, a={a}, alpha={alpha}, offset={offset})
    m = ftws.max_k_map(robot, {failures}, resolution={resolution}, bins={bins}, dtype=np.float64,
                       chunk_size={chunk_size}, progress=False)
    np.savez(sys.argv[1], devices=len(jax.devices()), max_k=m.max_k, argmax_q=m.argmax_q, sigmas=m.sigmas)
""").format(
    **{name: np.asarray(getattr(ARMS["dh4"][0], name)).tolist() for name in ("d", "a", "alpha", "offset")},
    failures=ARMS["dh4"][1],
    **{key: map_options("dh4")[key] for key in ("resolution", "bins", "chunk_size")},
)


def test_two_cpu_devices_give_the_one_device_map_bit_for_bit(tmp_path):
    def env(count):
        out = dict(os.environ, JAX_PLATFORMS="cpu", FTWS_CPU_DEVICES=str(count))
        out.pop("JAX_NUM_CPU_DEVICES", None)
        flags = out.get("XLA_FLAGS", "").replace("--xla_force_host_platform_device_count", "--ignored")
        out["XLA_FLAGS"] = flags
        return out

    procs = {
        count: subprocess.Popen(
            [sys.executable, "-c", RUNNER, str(tmp_path / f"{count}.npz")],
            env=env(count),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        for count in (1, 2)
    }
    try:
        logs = {count: p.communicate(timeout=300)[0].decode(errors="replace") for count, p in procs.items()}
    finally:  # a process left running past the timeout would fail the next test with a ResourceWarning
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    for count, p in procs.items():
        assert p.returncode == 0, logs[count][-3000:]
    one, two = (dict(np.load(tmp_path / f"{count}.npz")) for count in (1, 2))
    assert one["devices"] == 1 and two["devices"] == 2
    assert np.isfinite(one["max_k"]).sum() > 20
    for field in ("max_k", "argmax_q", "sigmas"):
        np.testing.assert_array_equal(two[field], one[field], err_msg=field)


def test_bad_input_is_an_error_naming_it():
    with pytest.raises(ValueError, match="planar arm.*max_k_curve"):
        ftws.max_k_map(ftws.Planar([1.0, 1.0, 1.0]), 1, resolution=8)
    with pytest.raises(ValueError, match="planar arm"):
        ftws.max_k_map("equal-3r", 1, resolution=8)
    prismatic = ftws.DH(
        d=[0, 0, 0, 0], a=[0, 1, 1, 1], alpha=[1.5, 0, 0, 0], prismatic=[True, False, False, False],
        prismatic_range=(0.0, 1.0),
    )  # fmt: skip
    with pytest.raises(ValueError, match="prismatic joint 1"):
        ftws.max_k_map(prismatic, 1, resolution=8)
    arm = ftws.catalog["pk1996-5dof"]
    for cells in [(8,), (8, 0), (8, 2.5), "ab"]:
        with pytest.raises((ValueError, TypeError), match="bins"):
            ftws.max_k_map(arm, 1, resolution=8, bins=cells)
    with pytest.raises(ValueError, match="failures"):
        ftws.max_k_map(arm, 3, resolution=8)
    with pytest.raises(ValueError, match="resolution"):
        ftws.max_k_map(arm, 1, resolution=0)
    with pytest.raises(ValueError, match="dtype"):
        ftws.max_k_map(arm, 1, resolution=8, dtype=np.int32)
    with pytest.raises((ValueError, TypeError), match="chunk_size"):
        ftws.max_k_map(arm, 1, resolution=8, chunk_size=0)


def test_the_plot_writes_a_png_of_the_map_with_the_tau_contour(tmp_path, pk_map):
    result = pk_map
    tau = 0.8 * np.nanmax(result.max_k)
    fig = ftws.plot_max_k_map(result, tmp_path / "map.png", threshold=tau)
    image = matplotlib.image.imread(tmp_path / "map.png")
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    ax = fig.axes[0]
    drawn = ax.get_images()[0].get_array()
    np.testing.assert_array_equal(np.ma.filled(drawn, np.nan).T, result.max_k)  # the heat map is the map
    assert ax.collections  # the contour M_k = tau
    assert len(fig.axes) == 2  # the colour bar
    assert isinstance(plot(result), Figure)  # `ftws plot FILE` finds it
    with pytest.raises(ValueError, match="threshold"):
        ftws.plot_max_k_map(result, threshold=-1.0)


# ---------------------------------------------------------------- refinement
LIMITED = ftws.DH(
    d=[0.3, 0.1, -0.2, 0.15], a=[0.2, 1.0, 0.8, 0.6], alpha=[1.5, -0.7, 1.2, 0.0], offset=[0, 0.1, 0.2, 0],
    limits=[None, (-1.0, 2.0), (-2.5, 1.5), None],
)  # fmt: skip


def numpy_k(robot, q, failures):
    """K_k by numpy's SVD of the Jacobian with each failure set's columns removed."""
    jac = np.asarray(ftws.jacobian(robot, q), dtype=F64)
    sets = itertools.combinations(range(robot.n_joints), failures)
    keep = [[j for j in range(robot.n_joints) if j not in f] for f in sets]
    return np.min([np.linalg.svd(jac[..., cols], compute_uv=False)[..., -1] for cols in keep], axis=0)


@pytest.fixture(scope="module")
def refined():
    return ftws.max_k_map(LIMITED, 1, resolution=8, bins=(5, 8), dtype=F64, progress=False, refine=True)


def test_refinement_only_raises_cells_and_keeps_tips_in_their_cells_within_limits(refined):
    grid_only = ftws.max_k_map(LIMITED, 1, resolution=8, bins=(5, 8), dtype=F64, progress=False)
    np.testing.assert_array_equal(refined.grid_max_k, grid_only.max_k)
    was = grid_only.reachable
    assert np.all(refined.reachable[was])  # a reached cell stays reached
    assert np.all(refined.max_k[was] >= grid_only.max_k[was])
    assert np.sum(refined.max_k[was] > grid_only.max_k[was] + 1e-6) > was.sum() // 2  # it does raise
    i, j = np.nonzero(refined.reachable)
    q = refined.argmax_q[i, j]
    np.testing.assert_allclose(refined.max_k[i, j], numpy_k(LIMITED, q, 1), rtol=1e-10)  # K at the configuration
    np.testing.assert_allclose(refined.sigmas[i, j].min(axis=-1), refined.max_k[i, j], rtol=0)
    p = np.asarray(ftws.position(LIMITED, q), dtype=F64)
    rho, z = np.hypot(p[:, 0], p[:, 1]), p[:, 2]
    tol = 1e-12
    assert np.all((refined.rho_edges[i] - tol <= rho) & (rho <= refined.rho_edges[i + 1] + tol))
    assert np.all((refined.z_edges[j] - tol <= z) & (z <= refined.z_edges[j + 1] + tol))
    assert np.all(q[:, 0] == 0.0)  # joint 1 is not moved
    for joint, (lo, hi) in ((1, LIMITED.limits[1]), (2, LIMITED.limits[2])):
        assert np.all((lo <= q[:, joint]) & (q[:, joint] <= hi)), joint
    meta = refined.metadata
    assert meta["refined"] and meta["refine_raised_cells"] + meta["refine_filled_cells"] > 0
    assert refined.coarse_max_k.shape == refined.bins and meta["grid_check_cells"] > 0


def test_refined_cells_are_local_maxima_by_a_dense_local_numpy_grid(refined):
    """Spot checks: a dense grid around each refined configuration (offset so it does not contain it),
    kept to the cell and the limits, finds nothing clearly higher, and values within second order of it."""
    rng = np.random.default_rng(3)
    cells = np.argwhere(refined.reachable)
    spots = cells[rng.choice(len(cells), size=4, replace=False)]
    step, half = 0.02, 6
    offsets = (np.arange(-half, half) + 0.5) * step
    mesh = np.stack(np.meshgrid(offsets, offsets, offsets, indexing="ij"), axis=-1).reshape(-1, 3)
    for i, j in spots:
        q0 = refined.argmax_q[i, j]
        q = np.tile(q0, (len(mesh), 1))
        q[:, 1:] += mesh
        p = np.asarray(ftws.position(LIMITED, q), dtype=F64)
        rho, z = np.hypot(p[:, 0], p[:, 1]), p[:, 2]
        ok = (refined.rho_edges[i] <= rho) & (rho <= refined.rho_edges[i + 1])
        ok &= (refined.z_edges[j] <= z) & (z <= refined.z_edges[j + 1])
        for joint in (1, 2):
            lo, hi = LIMITED.limits[joint]
            ok &= (lo <= q[:, joint]) & (q[:, joint] <= hi)
        assert ok.sum() > 10, (i, j)
        dense = numpy_k(LIMITED, q, 1)[ok].max()  # K over the whole mesh: one shape, one program for every spot
        assert dense <= refined.max_k[i, j] + 1e-4, (i, j, dense, refined.max_k[i, j])
        assert dense >= refined.max_k[i, j] - 0.05, (i, j, dense, refined.max_k[i, j])


def test_refined_map_round_trips_with_its_grid_check_and_summary(refined, tmp_path):
    path = ftws.save(refined, tmp_path / "r.h5")
    loaded = ftws.load(path)
    for field in ("max_k", "argmax_q", "grid_max_k", "coarse_max_k"):
        np.testing.assert_array_equal(getattr(loaded, field), getattr(refined, field), err_msg=field)
    rows = dict(map_summary(loaded))
    assert "cells raised" in rows["refined"] and "agree" in rows["grid check"]


def test_map_file_opens_in_xarray_with_named_dimensions_and_units(tmp_path):
    result = arm_map("dh4")
    path = ftws.save(result, tmp_path / "m.h5")
    with xarray.open_dataset(path, engine="h5netcdf") as ds:
        assert ds["max_k"].dims == ("rho", "z")
        assert ds["argmax_q"].dims == ("rho", "z", "joint") and ds["sigmas"].dims == ("rho", "z", "failure_set")
        assert ds["failure_sets"].dims == ("failure_set", "failure")
        np.testing.assert_array_equal(ds["max_k"].values, result.max_k)
        np.testing.assert_allclose(ds["rho"].values, result.centres[0])
        np.testing.assert_array_equal(ds["z_edges"].values, result.z_edges)
        assert ds["max_k"].attrs["units"] == "length unit of the robot per radian"
        assert ds["rho"].attrs["units"] == ds["z"].attrs["units"] == "length unit of the robot"
        assert ds["argmax_q"].attrs["units"] == "rad"


def test_regions_weigh_cells_by_the_rings_they_sweep():
    robot = ARMS["dh4"][0]
    result = arm_map("dh4")
    # A cell [rho_lo, rho_hi] x [z_lo, z_hi] sweeps a ring of volume pi (rho_hi^2 - rho_lo^2) (z_hi - z_lo).
    ring = np.pi * np.outer(np.diff(result.rho_edges**2), np.diff(result.z_edges))
    tau = float(np.nanmedian(result.max_k))
    w = result.region(tau)
    np.testing.assert_array_equal(w.mask, np.where(result.reachable, result.max_k, -1) >= tau)
    np.testing.assert_allclose(w.volume, ring[w.mask].sum(), rtol=1e-12)
    np.testing.assert_allclose(w.fraction, ring[w.mask].sum() / ring[result.reachable].sum(), rtol=1e-12)
    np.testing.assert_allclose(result.cell_volumes.sum(), np.pi * robot.reach() ** 2 * 2 * robot.reach())
    assert result.region(0).fraction == 1.0
    rows = dict(map_summary(result))
    assert "of the reachable volume" in rows["W(0.9 max K)"]


def test_the_plot_overlays_the_spatial_ftws_boundary_and_the_critical_values(tmp_path, pk_map):
    result = pk_map
    # The committed cross-section of the same arm (its FTWS and critical values): what the plot draws is
    # the section's own data, whatever grid made it; computing one here compiled the arm's singular image,
    # which no other test needs (half a minute of the suite).
    section = ftws.load(RESULTS / "pk1996-5dof-ftws-k1.h5")
    assert section.robot.describe() == result.robot.describe()
    fig = ftws.plot_max_k_map(result, tmp_path / "o.png", section=section, critical=section)
    ax = fig.axes[0]
    labels = [line.get_label() for line in ax.get_lines()]
    assert "FTWS (any one joint locked)" in labels and "critical values" in labels
    dots = next(line for line in ax.get_lines() if line.get_label() == "critical values")
    np.testing.assert_array_equal(np.asarray(dots.get_xydata()), section.critical)
    with pytest.raises(TypeError, match="critical"):
        ftws.plot_max_k_map(result, critical=np.zeros((3, 3)))
    with pytest.raises(TypeError, match="section"):
        ftws.plot_max_k_map(result, section=result)
