"""Platform pose-workspace maps: the streamed map against brute-force numpy, HDF5 and the cache, the CLI."""

import itertools
import math

import numpy as np
import pytest

import ftws
from ftws.cli.main import main
from ftws.platforms import maps, model

# One map structure for the whole file (a compile costs minutes on a loaded machine): the 7-strut OGSP,
# a total-orientation map of 3 x 3 x 2 cells, each with the roll angles -10 and +10 degrees.
NAME, CELLS, SAMPLES = "ogsp-4-3", (3, 3, 2), (2, 1, 1)
ORIENTATIONS = ((-math.radians(10), math.radians(10)), (0.0, 0.0), (0.0, 0.0))


@pytest.fixture(scope="module")
def total(tmp_path_factory):
    path = tmp_path_factory.mktemp("maps") / "total.h5"
    result = ftws.platform_map(NAME, 1, "total-orientation", bins=CELLS, orientations=ORIENTATIONS, samples=SAMPLES,
                               dtype=np.float64, progress=False, cache=path)  # fmt: skip
    return result, path


def numpy_measures(gsp, pose):
    """(within strokes, K_1, min_F rho) at one pose from numpy: SVD of the reduced M, determinants."""
    m = gsp.inverse_jacobian(pose)
    n = len(m)
    sigmas = [np.linalg.svd(np.delete(m, i, axis=0), compute_uv=False)[-1] for i in range(n)]
    full = np.linalg.det(m.T @ m)
    rho = [math.sqrt(max(np.linalg.det(np.delete(m, i, 0).T @ np.delete(m, i, 0)), 0) / full) for i in range(n)]
    return bool(gsp.within_strokes(pose)), min(sigmas), min(rho)


def test_total_orientation_map_against_numpy(total):
    result, _ = total
    gsp = ftws.catalog[NAME].robot
    assert result.bins == CELLS and result.axes == ("x", "y", "z") and result.grid.size == 18 * 2
    box = maps.workspace_box(gsp, (0.0, 0.0, 0.0))
    for axis, (lo, hi) in enumerate(box):
        np.testing.assert_allclose(result.edges[axis][[0, -1]], [lo, hi])
    rolls = [-math.radians(10), math.radians(10)]
    for index in itertools.product(*(range(b) for b in CELLS)):
        centre = [c[i] for c, i in zip(result.centres, index)]
        values = [numpy_measures(gsp, np.array(centre + [roll, 0.0, 0.0])) for roll in rolls]
        inside = [v[0] for v in values]
        assert result.reachable[index] == all(inside) and result.reachable_any[index] == any(inside)
        if all(inside):
            assert result.k_worst[index] == pytest.approx(min(v[1] for v in values), rel=1e-9)
            assert result.rho_worst[index] == pytest.approx(min(v[2] for v in values), abs=1e-9)
            worst = min(values, key=lambda v: v[1])
            assert result.worst_pose[index][3] == pytest.approx(rolls[values.index(worst)])
            m = gsp.inverse_jacobian(result.worst_pose[index])  # every failure set's sigma_6 there, by numpy
            sigmas = [np.linalg.svd(np.delete(m, i, axis=0), compute_uv=False)[-1] for i in range(len(m))]
            np.testing.assert_allclose(result.sigmas[index], sigmas, rtol=1e-9)
            assert result.critical_failure[index] == int(np.argmin(sigmas))
        else:
            assert np.isnan(result.k_worst[index]) and np.isnan(result.rho_worst[index])
        if any(inside):
            assert result.k_best[index] == pytest.approx(max(v[1] for v, ok in zip(values, inside) if ok), rel=1e-9)
            assert result.rho_best[index] == pytest.approx(max(v[2] for v, ok in zip(values, inside) if ok), abs=1e-9)
    assert result.reachable.any(), "the test's box must reach some cells"


def test_regions_and_critical_struts(total):
    result, _ = total
    w = result.region(0.3)
    volumes = np.prod([np.diff(e)[0] for e in result.edges])
    assert w.volume == pytest.approx(volumes * np.sum(result.reachable & (result.rho_worst >= 0.3)))
    rank = result.keeps_rank()
    np.testing.assert_array_equal(rank.mask, result.reachable & (np.nan_to_num(result.rho_worst) >= 1e-3))
    assert result.bound == pytest.approx(math.sqrt(1 / 7))
    gsp = ftws.catalog[NAME].robot
    for index in zip(*np.nonzero(result.reachable)):
        m = gsp.inverse_jacobian(result.worst_pose[index])
        sigmas = [np.linalg.svd(np.delete(m, i, axis=0), compute_uv=False)[-1] for i in range(7)]
        assert result.critical_failure[index] == int(np.argmin(sigmas))


def test_file_and_cache(total):
    result, path = total
    again = ftws.platform_map(NAME, 1, "total-orientation", bins=CELLS, orientations=ORIENTATIONS, samples=SAMPLES,
                              dtype=np.float64, progress=False, cache=path)  # fmt: skip
    assert again.metadata["cache"] == "hit"
    loaded = ftws.load(path)
    for field in ("reachable", "k_worst", "k_best", "rho_worst", "rho_best", "worst_pose", "sigmas"):
        np.testing.assert_array_equal(getattr(loaded, field), getattr(result, field))
    assert loaded.platform.describe() == result.platform.describe() and loaded.workspace == "total-orientation"
    for key in ("jax_version", "devices", "dtype", "ftws_version"):
        assert key in loaded.metadata
    with pytest.raises(ValueError, match="holds a different result"):
        ftws.platform_map(NAME, 1, "position", bins=CELLS, dtype=np.float64, progress=False, cache=path)


def test_cli_total_orientation_reuses_the_file(total, capsys):
    _, path = total
    code = main(["platform", NAME, "--workspace", "total-orientation", "--cells", "3,3,2", "--samples", "2,1,1",
                 "--orientations=-10:10,0:0,0:0", "--dtype", "float64", "-o", str(path), "--no-plot"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0 and "loaded from cache" in out and "rank 6 kept" in out


def test_cli_refuses_bad_input_and_writes_nothing(tmp_path, capsys):
    target = tmp_path / "out.h5"
    for args, message in (
        (["map", "ogsp-4-4", "-k", "3"], "n - 6 = 2"),
        (["map", "ogsp-4-4", "--resolution", "4"], "--resolution does not apply to a platform"),
        (["platform", "hexapod-6-6", "-k", "1"], "tolerates no strut failure"),
        (["platform", "ogsp-4-4", "--cells", "0,2,2"], "expected a positive integer"),
        (["platform", "ogsp-4-4", "--box=1:0,0:1,0:1"], "lo < hi"),
        (["platform", "equal-4r"], "not a Gough-Stewart platform"),
    ):
        assert main([*args, "-o", str(target)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("ftws: error: ") and message in err and "Traceback" not in err
        assert not target.exists()


def test_front_door_refuses_bad_arguments():
    with pytest.raises(ValueError, match="workspace must be one of"):
        ftws.platform_map(NAME, workspace="joint")
    with pytest.raises(ValueError, match=r"bins must be three positive integers, got \(2, 2\)"):
        ftws.platform_map(NAME, bins=(2, 2))
    with pytest.raises(TypeError, match="not .*a Planar|Gough-Stewart"):
        ftws.platform_map("equal-4r")


def test_grid_of_each_workspace():
    """Binned axes hold the cell centres, held axes one value, swept axes the set with its ends."""
    box = ((-1.0, 1.0), (0.0, 2.0), (1.0, 3.0))
    grid, binned, edges = maps.pose_grid("orientation", (2, 4, 1), box, (0, 0, 0), (0.1, 0.2, 1.5),
                                         ((-0.4, 0.4), (-0.2, 0.2), (0.0, 1.0)), (1, 1, 1))  # fmt: skip
    assert binned == (3, 4, 5) and grid.resolution == (1, 1, 1, 2, 4, 1)
    np.testing.assert_allclose([grid.axis(a)[0] for a in range(3)], [0.1, 0.2, 1.5])
    np.testing.assert_allclose(grid.axis(3), [-0.2, 0.2])
    np.testing.assert_allclose(grid.axis(5), [0.5])
    grid, binned, _ = maps.pose_grid("total-orientation", (2, 2, 2), box, (0, 0, 0), (0, 0, 0),
                                     ((-0.2, 0.2), (0.0, 0.0), (0.0, 0.0)), (3, 1, 1))  # fmt: skip
    assert binned == (0, 1, 2) and grid.resolution == (2, 2, 2, 3, 1, 1)
    np.testing.assert_allclose(grid.axis(3), [-0.2, 0.0, 0.2])
    np.testing.assert_allclose(grid.axis(0), [-0.5, 0.5])


# ------------------------------------------------------------ the tilt cone
TILT = math.radians(10)
CONE_SAMPLES = (2, 3, 1)  # tilts 0 and 10 degrees, towards azimuths 0, 120 and 240 degrees


def rodrigues(axis, angle):
    """The rotation by ``angle`` about the unit vector ``axis``: I + sin(angle) K + (1 - cos(angle)) K^2."""
    x, y, z = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def cone_numpy(alpha, tilts, azimuths, torsion=0.0):
    """The cone's samples built independently: a torsion about z, then a tilt about the horizontal axis
    perpendicular to the azimuth, one rotation per (tilt, azimuth)."""
    out = []
    for t in np.linspace(0, alpha, tilts):
        for phi in 2 * np.pi * np.arange(azimuths) / azimuths:
            out.append(rodrigues((-math.sin(phi), math.cos(phi), 0.0), t) @ rodrigues((0, 0, 1), torsion))
    return np.array(out)


@pytest.fixture(scope="module")
def cone(tmp_path_factory):
    path = tmp_path_factory.mktemp("maps") / "cone.h5"
    result = ftws.platform_map(NAME, 1, "total-orientation", bins=CELLS, tilt=TILT, samples=CONE_SAMPLES,
                               dtype=np.float64, progress=False, cache=path)  # fmt: skip
    return result, path


def test_tilt_rotation_against_rodrigues():
    rng = np.random.default_rng(3)
    for tilt, azimuth, torsion in rng.uniform([0, -np.pi, -1], [1.4, np.pi, 1], (20, 3)):
        expected = rodrigues((-math.sin(azimuth), math.cos(azimuth), 0.0), tilt) @ rodrigues((0, 0, 1), torsion)
        r = model.tilt_matrix(tilt, azimuth, torsion)
        np.testing.assert_allclose(r, expected, atol=1e-12)
        # the tilt is the angle between the platform's normal and the base's
        assert math.acos(np.clip(r[2, 2], -1, 1)) == pytest.approx(tilt, abs=1e-9)


def test_cone_samples_tilt_at_most_alpha_and_reach_it(cone):
    result, _ = cone
    rotations = result.orientations()
    assert rotations.shape == (6, 3, 3) and result.cone == (TILT, (0.0, 0.0), (0.0, 0.0, 0.0))
    tilts = np.arccos(np.clip(rotations[:, 2, 2], -1, 1))
    assert np.all(tilts <= TILT + 1e-12) and tilts.max() == pytest.approx(TILT, abs=1e-12)
    np.testing.assert_allclose(rotations, cone_numpy(TILT, 2, 3), atol=1e-12)
    # at the boundary the platform's normal leans towards azimuths spread evenly over a full turn
    normals = rotations[tilts > TILT / 2][:, :, 2]
    np.testing.assert_allclose(np.sort(np.degrees(np.arctan2(normals[:, 1], normals[:, 0])) % 360), [0, 120, 240],
                               atol=1e-9)  # fmt: skip


def test_cone_total_orientation_map_against_numpy(cone):
    result, path = cone
    gsp = ftws.catalog[NAME].robot
    rotations = cone_numpy(TILT, *CONE_SAMPLES[:2])
    for index in itertools.product(*(range(b) for b in CELLS)):
        centre = np.array([c[i] for c, i in zip(result.centres, index)])
        poses = np.zeros((len(rotations), 4, 4))
        poses[:, :3, :3], poses[:, :3, 3], poses[:, 3, 3] = rotations, centre, 1.0
        values = [numpy_measures(gsp, pose) for pose in poses]
        inside = [v[0] for v in values]
        assert result.reachable[index] == all(inside) and result.reachable_any[index] == any(inside)
        if all(inside):
            assert result.k_worst[index] == pytest.approx(min(v[1] for v in values), rel=1e-9)
            assert result.rho_worst[index] == pytest.approx(min(v[2] for v in values), abs=1e-9)
            # the stored worst pose is roll-pitch-yaw; its rotation is one of the cone's worst
            worst = model.as_pose(result.worst_pose[index])[1]
            k = [v[1] for v in values]
            assert min(np.abs(worst - r).max() for r, kk in zip(rotations, k) if kk <= min(k) * (1 + 1e-9)) < 1e-9
        if any(inside):
            assert result.k_best[index] == pytest.approx(max(v[1] for v, ok in zip(values, inside) if ok), rel=1e-9)
    assert result.reachable.any() and not result.reachable.all()
    loaded = ftws.load(path)
    assert loaded.cone == result.cone
    np.testing.assert_array_equal(loaded.k_worst, result.k_worst)
    assert any("tilt cone" in value for _, value in ftws.results.platform.platform_summary(loaded))


def test_cone_refuses_bad_input():
    with pytest.raises(ValueError, match="tilt must be a finite number > 0 and < 1.5708"):
        ftws.platform_map(NAME, 1, "total-orientation", tilt=2.0)
    with pytest.raises(ValueError, match="either orientations .* or tilt"):
        ftws.platform_map(NAME, 1, "total-orientation", tilt=0.1, orientations=ORIENTATIONS)
    with pytest.raises(ValueError, match="total-orientation map, got workspace='position'"):
        ftws.platform_map(NAME, 1, "position", tilt=0.1)
    with pytest.raises(ValueError, match="S_tilt >= 2"):
        ftws.platform_map(NAME, 1, "total-orientation", tilt=0.1, samples=(1, 4, 1))
    with pytest.raises(ValueError, match="torsion must be a finite"):
        ftws.platform_map(NAME, 1, "total-orientation", tilt=0.1, torsion=(1.0, 0.0))


def test_cli_tilt_cone_reuses_the_file(cone, capsys):
    _, path = cone
    code = main(["platform", NAME, "--workspace", "total-orientation", "--cells", "3,3,2", "--tilt", "10",
                 "--samples", "2,3,1", "--dtype", "float64", "-o", str(path), "--no-plot"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0 and "loaded from cache" in out and "tilt cone" in out


def test_hexapod_maps_with_no_failure_against_numpy(tmp_path, capsys):
    """k = 0: the 6-6 hexapod's position map holds reachability and the intact M's sigma_6 (rho is 1)."""
    path = tmp_path / "hexapod.h5"
    code = main(["platform", "hexapod-6-6", "--cells", "3,3,2", "--dtype", "float64", "-o", str(path), "--no-plot"])
    out = capsys.readouterr().out
    assert code == 0 and "no strut failure" in out and "max sigma_6" in out and "K_k" not in out
    result = ftws.load(path)
    gsp = ftws.catalog["hexapod-6-6"].robot
    assert result.failures == 0 and result.failure_sets == ((),) and result.bound == 1.0
    for index in itertools.product(*(range(b) for b in result.bins)):
        pose = np.array([c[i] for c, i in zip(result.centres, index)] + list(model.pose_vector(gsp.home)[3:]))
        inside = bool(gsp.within_strokes(pose))
        assert result.reachable[index] == inside
        if inside:
            sigma = np.linalg.svd(gsp.inverse_jacobian(pose), compute_uv=False)[-1]
            assert result.k_worst[index] == pytest.approx(sigma, rel=1e-9)
            assert result.rho_worst[index] == 1.0 and result.critical_failure[index] == 0
    assert result.reachable.any()
    # the viewer's scene of it: no failure to choose, no critical strut drawn
    from ftws.view.scene import view_scene

    scene = view_scene(result)
    assert scene.failure_choices[1] == "no strut failure" and scene.critical_struts(0) == ()
    mechanism = scene.mechanism(0)
    assert "sigma_6 = " in mechanism.text and not np.any(np.all(mechanism.colors == (220, 40, 40), axis=1))
