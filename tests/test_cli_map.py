"""`ftws map ROBOT`: (rho, z) and voxel maps from the command line, cached, with one-line errors."""

import re

import numpy as np
import pytest
from test_plot import assert_real_png

import ftws
from ftws.cli import main as cli
from ftws.maps import max_k_map as map_module

ARM = "pk1996-5dof"
# pk1996-5dof's grid and cells as tests/test_max_k_map.py and tests/test_voxels.py have them: one program.
SMALL = ["-r", "6", "--dtype", "float64", "--bins", "8,14"]


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, out, err, expected_code, *fragments):
    assert code == expected_code
    assert err.startswith("ftws: error: ") and err.count("\n") == 1 and "Traceback" not in err and not out, err
    for fragment in fragments:
        assert fragment in err, (fragment, err)


def test_map_writes_h5_and_png_and_caches(capsys, tmp_path):
    h5 = tmp_path / "m.h5"
    code, out, err = run(capsys, "map", ARM, *SMALL, "-o", str(h5))
    assert code == 0, err
    assert "computed" in out and str(h5) in out
    result = ftws.load(h5)
    assert isinstance(result, ftws.MaxKMap) and result.bins == (8, 14) and result.dtype == "float64"
    assert result.grid.resolution == (6, 6, 6, 6) and result.name == ARM
    assert_real_png(h5.with_suffix(".png"))
    # The summary's numbers are the file's: the best K and W(0.9 max K)'s volume.
    best = float(np.nanmax(result.max_k))
    assert float(re.search(r"max K:\s+(\S+)", out)[1]) == pytest.approx(best, rel=1e-5)
    region = result.region(0.9 * best)
    match = re.search(r"W\(0\.9 max K\):.*volume (\S+) \((\S+)% of the reachable volume\)", out)
    assert float(match[1]) == pytest.approx(region.volume, rel=1e-3)
    assert float(match[2]) == pytest.approx(100 * region.fraction, rel=1e-2)
    code, out, err = run(capsys, "map", ARM, *SMALL, "-o", str(h5))
    assert code == 0 and "loaded from cache" in out


def test_map_voxels_writes_slices_and_3d_pictures(capsys, tmp_path):
    h5 = tmp_path / "v.h5"
    code, out, err = run(capsys, "map", ARM, "-r", "4", "--dtype", "float64", "--voxels", "4,4,4", "-o", str(h5), "-q")
    assert code == 0, err
    assert out.split() == [str(h5), str(h5.with_suffix(".png")), str(tmp_path / "v-3d.png")]
    result = ftws.load(h5)
    assert isinstance(result, ftws.MaxKVoxels) and result.bins == (4, 4, 4)
    assert result.grid.joints == (0, 1, 2, 3, 4)
    for png in (h5.with_suffix(".png"), tmp_path / "v-3d.png"):
        assert_real_png(png)


def test_default_output_names_say_what_was_computed(capsys, tmp_path, monkeypatch):
    seen = {}

    def fake(robot, failures, **kw):
        seen.update(kw)
        raise RuntimeError("stop here")

    monkeypatch.setattr("ftws.cli.map.max_k_map", fake)
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "map", ARM, "-r", "5", "--refine")
    assert code == 1 and "stop here" in err
    assert seen["refine"] is True and seen["bins"] == map_module.DEFAULT_BINS and seen["resolution"] == 5
    assert str(seen["cache"]) == "results/pk1996-5dof-max-k-map-k1-refined.h5"


@pytest.mark.parametrize(
    "argv, code, fragments",
    [
        (["map", "planar:1,1,1", "-r", "4"], 2, ["ROBOT", "planar arm"]),
        (["map", ARM, "--bins", "6"], 2, ["--bins", "2 integers"]),
        (["map", ARM, "--cells", "6,x"], 2, ["--cells"]),  # the old spelling still works
        (["map", ARM, "--voxels", "4,4"], 2, ["--voxels", "3 integers"]),
        (["map", ARM, "--bins", "6,6,6", "--voxels", "3,3,3"], 2, ["--bins or after --voxels"]),
        (["map", ARM, "--bins", "6,6", "--voxels"], 2, ["--bins", "3 integers"]),
        (["map", ARM, "-k", "3"], 2, ["--failures"]),
        (["map", ARM, "-r", "4,4"], 2, ["--resolution"]),
        (["map", ARM, "-o", "out.png"], 2, ["-o names the HDF5 result file"]),
        (["map", ARM, "--bins", "100000,100000"], 2, ["--bins", "allowed"]),
    ],
)
def test_bad_input_is_one_line(argv, code, fragments, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert_one_line_error(*run(capsys, *argv), code, *fragments)
    assert not (tmp_path / "results").exists() or not any((tmp_path / "results").iterdir())
