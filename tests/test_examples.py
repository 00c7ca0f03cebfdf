"""The example scripts run (with --quick, in a subprocess, as a user would run them) and draw real PNG files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# Each example and the figures it must draw (the names the README and the docs show).
FIGURES = {
    "curve_regions": ["bg2014-3r-1-k1.png"],
    "locked_ftws": ["ftws_equal-4r_k1.png", "ftws_equal-5r_k2.png"],
    "spatial_section": ["pk1996-5dof-ftws-k1.png"],
    "design_study": ["max_k_3r.png", "regions_3r.png", "sigmas_bg2014-3r-4.png", "path_bg2014-3r-4.png"],
    "measures_vs_numpy": ["fault_tolerance_vs_numpy.png"],
    # --quick: a 7-joint arm with a limited joint 1 (no cross-section) and a 6-joint arm of full turns.
    "real_arms": ["franka-panda-k1.png", "ur5-k1.png", "ur5-ftws-k1.png"],
    "spatial_design": ["bg2014-8dof-global-k1.png"],
    "dextrous_ftws": ["pk1996-8dof-dextrous-k1.png"],
    "platforms": [
        "ogsp-4-4-platform-position-k1.png",
        "ogsp-4-4-platform-position-k1-3d.png",
        "platforms-comparison.png",
    ],
    "optimal_design": ["spatial_spread.png", "spatial_arms.png"],
}


def test_every_example_is_listed():
    scripts = {p.stem for p in EXAMPLES.glob("*.py")} - {"make_figures"}
    assert scripts == set(FIGURES)


# Full-pose 7- and 8-joint arms, the planar study and the optimal-design search (a minute and more of
# compiling in a fresh process even with --quick; tests/test_optimal.py checks its search in the
# fast set): the slow set (`-m slow`); the planar and 5-joint ones run everywhere.
SLOW = {"real_arms", "spatial_design", "dextrous_ftws", "design_study", "optimal_design"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in sorted(FIGURES)])
def test_example_quick(name, tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]), MPLBACKEND="Agg")
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / f"{name}.py"), "--quick", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    for figure in FIGURES[name]:
        path = tmp_path / figure
        assert path.is_file(), f"{name} did not write {figure}; it printed:\n{done.stdout}"
        with open(path, "rb") as fh:
            assert fh.read(8) == PNG_SIGNATURE, f"{path} is not a PNG file"
        assert path.stat().st_size > 1000
        assert f"wrote {path}" in done.stdout
