"""The planar study (`ftws paper`) and the region/path figures of `ftws plot`, on small settings."""

import csv
import math

import h5py
import numpy as np
import pytest
from test_plot import assert_real_png
from test_refine import BINS, numpy_k, planar_fk

import ftws
from ftws.cli import main as cli
from ftws.results.regions import read_regions
from ftws.study.planar import run_study

DESIGNS = ["bg2014-3r-1", "bg2014-3r-4"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    code = cli.main(
        ["paper", "--out", str(out), "--resolution-3r", "48", "--bins", str(BINS), "--designs", *DESIGNS, "--quiet"]
    )
    assert code == 0
    with open(out / "study.csv") as fh:
        rows = {row["design"]: row for row in csv.DictReader(fh)}
    return out, rows


def test_table_rows_match_independent_values(study):
    out, rows = study
    assert sorted(rows) == sorted(DESIGNS)
    for name, row in rows.items():
        entry = ftws.catalog[name]
        assert float(row["reach"]) == pytest.approx(sum(entry.robot.lengths))
        assert float(row["k_opt"]) == pytest.approx(1 / math.sqrt(3))
        # K at the design configuration, by numpy SVD.
        _, jac = planar_fk(entry.robot.lengths, np.asarray(entry.design_q)[None])
        assert float(row["k_design_q"]) == pytest.approx(numpy_k(jac, 1)[0], rel=1e-9)
        assert float(row["k_design_q"]) == pytest.approx(1 / math.sqrt(3), rel=1e-9)
        assert float(row["max_k"]) >= float(row["m_design"]) - 1e-12 >= float(row["k_design_q"]) - 2e-12
        assert 0 <= float(row["area_kopt"]) <= float(row["area_90"]) <= 1
        assert int(row["singularities"]) >= 0 and float(row["motion_deg"]) >= float(row["reconfig_deg"]) >= 0
        # The least motion's candidates include the walk's configurations; a branch keeps at most its piece.
        assert float(row["min_motion_deg"]) <= float(row["motion_deg"]) + 1e-9
        assert 0 <= float(row["kept_area"]) <= float(row["piece_area"]) + 1e-12 <= float(row["area_kopt"]) + 2e-12
        assert 0 <= float(row["inner_kept_area"]) <= float(row["kept_area"]) + 1e-12  # the best branch bounds it
        # A larger tolerance lowers the threshold: W can only grow.
        assert float(row["area_kopt"]) <= float(row["area_rtol_1e-6"]) <= float(row["area_rtol_1e-4"])
    # Ben-Gharbia et al. 2014: three short links peak at K_opt at the design point; (L_l, L_l, L_s) exceeds it.
    assert float(rows["bg2014-3r-1"]["max_k"]) == pytest.approx(1 / math.sqrt(3), abs=1e-10)
    assert float(rows["bg2014-3r-4"]["m_design"]) > 1 / math.sqrt(3) + 1e-3
    # ... so the smallest design's W(K_opt) is one piece of zero area around the design point (an isolated
    # maximum), and the largest design's single piece holds its design point.
    assert rows["bg2014-3r-1"]["design_piece"].endswith("(zero area)")
    assert rows["bg2014-3r-4"]["design_piece"] == "the largest" and rows["bg2014-3r-4"]["other_pieces"] == "-"


def test_table_agrees_with_regions_recomputed_from_a_curve(study):
    _, rows = study
    curve = ftws.max_k_curve("bg2014-3r-4", resolution=48, bins=BINS, refine=True, dtype=np.float64, progress=False)
    regions = ftws.ft_regions(curve)
    assert float(rows["bg2014-3r-4"]["area_kopt"]) == pytest.approx(regions.area_fraction, abs=1e-12)
    assert int(rows["bg2014-3r-4"]["pieces_kopt"]) == regions.pieces
    assert float(rows["bg2014-3r-4"]["area_rtol_1e-4"]) == pytest.approx(
        ftws.ft_regions(curve, rtol=1e-4).area_fraction, abs=1e-12
    )
    path = ftws.radial_path(curve, regions)
    assert float(rows["bg2014-3r-4"]["piece_area"]) == pytest.approx(path.area_fraction, abs=1e-12)
    assert int(rows["bg2014-3r-4"]["singularities"]) == path.algorithmic_singularities


def test_markdown_and_figures_are_written(study):
    out, rows = study
    text = (out / "study.md").read_text()
    assert "| design |" in text and all(f"| {name} |" in text for name in DESIGNS)
    assert "48^2" in text and f"{BINS} distance bins" in text
    assert "rtol = 1e-09" in text and "Robot numbers" in text
    names = (
        "max_k_3r.png",
        "regions_3r.png",
        "sigmas_bg2014-3r-4.png",
        "path_bg2014-3r-4.png",
        "motion_bg2014-3r-4.png",
    )
    for name in names:
        assert_real_png(out / name)
        assert (out / name).stat().st_size < 400_000


def test_paper_rejects_unknown_designs(capsys, tmp_path):
    code = cli.main(["paper", "--out", str(tmp_path), "--designs", "equal-4r"])
    out, err = capsys.readouterr()
    # a bad value on the command line: exit status 2, like every other one
    assert code == 2 and err.startswith("ftws: error: ") and "equal-4r" in err and err.count("\n") == 1
    assert not any(tmp_path.iterdir())


# ------------------------------------------- regions in the file, ftws plot
def test_curve_file_stores_its_regions_and_plot_draws_them(capsys, tmp_path):
    h5 = tmp_path / "c.h5"
    assert (
        cli.main(
            [
                "curve",
                "bg2014-3r-4",
                "-r",
                "48",
                "-b",
                str(BINS),
                "--dtype",
                "float64",
                "-o",
                str(h5),
                "--no-plot",
                "-q",
            ]
        )
        == 0
    )
    curve = ftws.load(h5)
    stored = read_regions(h5)
    for label, fraction in (("fraction_1", 1.0), ("fraction_0.9", 0.9)):
        fresh = ftws.ft_regions(curve, fraction=fraction)
        np.testing.assert_allclose(stored[label]["annuli"], fresh.annuli)
        assert stored[label]["area_fraction"] == pytest.approx(fresh.area_fraction)
    with h5py.File(h5, "r") as f:
        np.testing.assert_array_equal(f["ft_regions/fraction_1/in_region"][()], ftws.ft_regions(curve).in_region)
    capsys.readouterr()
    assert cli.main(["plot", str(h5), "-o", str(tmp_path / "f.png"), "--fraction", "0.9", "--radial"]) == 0
    out, _ = capsys.readouterr()
    assert_real_png(tmp_path / "f.png")
    assert_real_png(tmp_path / "f-path.png")
    assert "f-path.png" in out


def test_plot_path_needs_a_threshold(capsys, tmp_path):
    robot = ftws.Planar([1.0, 0.7, 0.4])  # no K_opt: --radial needs a threshold
    h5 = ftws.save(
        ftws.max_k_curve(robot, resolution=12, bins=BINS, dtype=np.float64, progress=False), tmp_path / "c.h5"
    )
    code = cli.main(["plot", str(h5), "--path"])  # the older spelling of --radial
    _, err = capsys.readouterr()
    assert code == 2 and "--radial needs a threshold" in err and err.count("\n") == 1


def test_study_refuses_a_spatial_design(tmp_path):
    """bg2014-8dof has a K_opt, but is a DH arm: refused by name before anything is computed or written."""
    with pytest.raises(ValueError, match="'bg2014-8dof' is a DH arm, not a planar one") as info:
        run_study(tmp_path, designs=["bg2014-3r-1", "bg2014-8dof"], progress=False, log=None)
    # the accepted ones listed: the paper's 3R and 4R designs, and nothing spatial
    accepted = str(info.value).split("takes ", 1)[1].split(", ")
    assert accepted == [f"bg2014-3r-{i}" for i in range(1, 5)] + [f"bg2014-4r-{i}" for i in range(1, 15)]
    assert not any(tmp_path.iterdir())


def test_study_of_one_design_draws_its_regions(tmp_path):
    """One 3R design gives a one-panel regions figure (matplotlib returns a bare Axes, not an array, then)."""
    study = run_study(tmp_path, resolution_3r=16, bins=16, designs=["bg2014-3r-1"], progress=False)
    figures = [p for p in study.files if p.suffix == ".png"]
    assert any("regions" in p.name for p in figures)
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in figures)
