"""The benchmark suite runs, and its baselines compute what ftws computes.

Speed is never asserted here: the suite reports ratios, a test only checks
that the quick mode runs, writes its files, and that every baseline it
times agrees with an independent reference on the same configurations.
"""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import ftws

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks import baselines, cases, maps, run  # noqa: E402
from ftws.maps import locked, spatial  # noqa: E402

RNG = np.random.default_rng(11)


@pytest.mark.parametrize("case", cases.KERNELS, ids=lambda c: c.name)
def test_baselines_agree_with_numpy_svd_of_each_reduced_jacobian(case):
    """(a), (b), (c) and ftws give the same K on the benchmark's own robots (float64)."""
    q = RNG.uniform(-np.pi, np.pi, (64, case.robot.n_joints))
    jac, p = baselines.numpy_jacobian_and_position(case.robot, q)
    np.testing.assert_allclose(jac, ftws.jacobian(case.robot, q), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(p, ftws.position(case.robot, q), rtol=1e-12, atol=1e-13)
    k = case.failures
    reference = []  # one numpy SVD per reduced Jacobian, written out loop by loop
    for j in jac:
        reference.append(
            min(
                np.linalg.svd(np.delete(j, list(f), axis=1), compute_uv=False)[-1]
                for f in ftws.failure_sets(j.shape[1], k)
            )
        )
    for got in (
        baselines.numpy_svd_k(jac, k),
        baselines.numpy_closed_form_k(jac, k),
        np.asarray(baselines.vmap_k(case.robot.n_joints, k)(jac)),
        ftws.fault_tolerance_of(jac, k),
    ):
        np.testing.assert_allclose(got, reference, rtol=1e-6, atol=1e-9)  # the closed form (b) loses digits


def test_numpy_pipelines_give_the_ftws_grid_curve():
    robot, k, res, bins = ftws.Planar([1.0, 0.8, 0.5, 0.3]), 2, 9, 15
    curve = ftws.max_k_curve(robot, k, resolution=res, bins=bins, dtype=np.float64, progress=False)
    filled = np.isfinite(curve.max_k)
    for best in (
        baselines.numpy_curve(robot, curve.grid, k, bins, curve.grid.size, np.float64),
        baselines.vmap_curve(robot, curve.grid, k, bins, curve.grid.size, np.float64, chunk=81),
    ):
        assert np.array_equal(np.isfinite(best), filled)
        np.testing.assert_allclose(best[filled], curve.max_k[filled], rtol=1e-9, atol=1e-13)


def test_grid_configurations_are_the_grid_in_order():
    grid = ftws.joint_grid(ftws.Planar([1.0, 1.0, 1.0]), (3, 5))
    q = baselines.grid_configurations(grid, 0, grid.size, np.float64)
    expected = np.asarray(grid.points(grid.digits(0), grid.size, np.float64))
    np.testing.assert_array_equal(q, expected)


def test_quick_mode_runs_and_writes_its_report(tmp_path):
    results = run.main(["--quick", "--out", str(tmp_path), "--only", "planar 3R k=1", "--no-probes"])
    saved = json.loads((tmp_path / "benchmarks.json").read_text())
    assert saved["environment"]["jax"] and saved["quick"] is True
    assert [r["case"] for r in saved["kernel"]] == ["planar 3R k=1"]
    for row in saved["kernel"] + saved["end_to_end"]:
        rates = row["configs_per_s"]
        assert all(math.isfinite(r) and r > 0 for r in rates.values())
        for name, ratio in row["ratio"].items():
            assert ratio == pytest.approx(rates["ftws"] / rates[name])
    # ftws in float32 against float64 numpy SVD: a few float32 ulps of sigma_max (the textbook
    # closed form (b) is reported too, and is much worse: it cancels).
    errors = saved["kernel"][0]["max_error_over_sigma_max"]
    assert errors["ftws"] < 1e-5 and errors["ftws_from_q"] < 1e-5
    assert [t["case"] for t in results["targets"]] == ["planar 3R k=1"]
    assert "planar 3R k=1" in (tmp_path / "benchmarks.md").read_text()


def test_probe_runs_a_fresh_process_and_the_figure_draws(tmp_path):
    small = [run.probe("planar 3R k=1", r, repeats=1) for r in (16, 48)]
    assert [s["points"] for s in small] == [16 * 16, 48 * 48]
    for s in small:
        assert s["configs_per_s"] > 0 and s["rss_peak_mib"] >= s["rss_floor_mib"] > 0
    results = {"scaling": small, "end_to_end": []}
    run.figure(results, tmp_path / "fig.png")
    assert (tmp_path / "fig.png").stat().st_size > 1000


SMALL = {"locked": 64, "singular": 6, "spatial": 7, "max_k_map": 6, "max_k_voxels": 5, "max_k_curve": 4}


@pytest.mark.parametrize("case", maps.MAPS, ids=lambda c: c.name)
def test_each_map_pipeline_does_the_work_of_its_map(case):
    """The numpy pipeline that benchmarks.maps times computes what the ftws map computes (float64, a small grid)."""
    resolution = next(v for key, v in SMALL.items() if case.name.startswith(key))
    if "full-pose" in case.name:
        resolution = 3
    result, grid, count = maps.run_map(case.name, resolution, np.float64)
    got = maps.numpy_map(case.name, grid, count, chunk=100, dtype=np.float64)
    if case.name.startswith("locked"):
        lengths = np.asarray(maps.PLANAR_3R.lengths)
        radii = np.linspace(0.0, lengths.sum(), 1024)  # the radii numpy_map folds over
        state = locked.scan_locks(lengths, radii, grid, 16, np.float64, False)
        hole, _ = locked.hole_from_state(state, radii)
        for value, expected in zip(got, (state["outer"], state["inner"], hole)):
            np.testing.assert_allclose(value, expected, rtol=1e-12, atol=1e-12)
        return
    if case.name.startswith("spatial"):
        # The raw cell sets (the result holds them dilated and intersected over the locks), equal
        # cell for cell: at the odd resolution of SMALL no angle of the grid is 0 or +-pi/2, which
        # would put tips exactly on the axis, on the planes x = 0 and y = 0 and at rational radii,
        # i.e. on cell edges, where numpy's and XLA's roundings could pick different cells.
        expected = spatial.occupancy(maps.PK5, grid, maps.CELLS, 64, np.float64, 1 << 15, False)[:3]
        for value, want in zip(got, expected):
            assert want.sum() > 1000
            np.testing.assert_array_equal(value.reshape(want.shape), want)
        np.testing.assert_array_equal(got[0].reshape(result.reachable.shape), result.reachable)  # dilation 0
        return
    expected = result.grid_sigma if case.name.startswith("singular") else result.max_k
    expected = np.asarray(expected).ravel()
    assert np.array_equal(np.isfinite(got), np.isfinite(expected))
    filled = np.isfinite(expected)
    np.testing.assert_allclose(got[filled], expected[filled], rtol=1e-9, atol=1e-12)


def test_maps_quick_mode_runs_and_writes_its_table(tmp_path):
    # The map cheapest to compile: its probe process (one CPU device, a program of its own) and the flop
    # count compile everything afresh, which for the 5-joint max-K map took two minutes of the suite.
    name = "locked_joint_ftws planar 3R k=1"
    results = maps.main(["--quick", "--out", str(tmp_path), "--only", name])
    saved = json.loads((tmp_path / "benchmarks-maps.json").read_text())
    assert saved["environment"]["jax"] and saved["quick"] is True and saved["fma_flops"] > 0
    (row,) = saved["maps"]
    case = next(c for c in maps.MAPS if c.name == name)
    assert row["map"] == name and row["configs"] == case.quick_resolution  # one lock angle per grid point (k = 1)
    assert row["ratio"] == pytest.approx(row["configs_per_s"] / row["numpy_configs_per_s"])
    assert row["flops_per_config"] > 0 and row["rss_peak_mib"] > 0
    assert results["maps"][0]["map"] == name
    assert name in (tmp_path / "benchmarks-maps.md").read_text()
