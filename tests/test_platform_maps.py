"""Platform pose-workspace maps: the streamed map against brute-force numpy, HDF5 and the cache, the CLI."""

import itertools
import math

import numpy as np
import pytest

import ftws
from ftws.cli.main import main
from ftws.platforms import maps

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
        (["platform", "hexapod-6-6"], "tolerates no strut failure"),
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
