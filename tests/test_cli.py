"""The ftws command line, through main([...]) and, twice, through `python -m ftws`."""

import json
import os
import re
import subprocess
import sys

import h5py
import numpy as np
import pytest
from test_plot import assert_real_png

import ftws
from ftws.cli import curve as cli_curve
from ftws.cli import main as cli

ROBOT = "bg2014-3r-1"
# The grid and bins of the refined planar 3R curves of tests/test_paths.py, test_study.py and test_regions.py:
# the CLI's refined runs (and `python -m ftws`'s, through the session's compile cache) reuse their programs.
SMALL = ["--resolution", "48", "--bins", "40", "--dtype", "float64"]


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def result_file(tmp_path_factory):
    curve = ftws.max_k_curve(ftws.catalog[ROBOT], resolution=48, bins=40, dtype=np.float64, progress=False)
    return ftws.save(curve, tmp_path_factory.mktemp("cli") / "c.h5"), curve


def assert_one_line_error(code, out, err, expected_code, *fragments):
    assert code == expected_code
    assert err.startswith("ftws: error: ") and err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err and not out
    for fragment in fragments:
        assert fragment in err, (fragment, err)


# -------------------------------------------------------------------- curve
def test_curve_writes_h5_and_png_and_caches(capsys, tmp_path, compute_calls):
    h5 = tmp_path / "out" / "c.h5"
    code, out, err = run(capsys, "curve", ROBOT, *SMALL, "-o", str(h5))
    assert code == 0, err
    assert len(compute_calls) == 1 and "computed" in out and str(h5) in out
    curve = ftws.load(h5)
    assert curve.name == ROBOT and curve.failures == 1 and curve.bins == 40 and curve.dtype == "float64"
    assert curve.grid.resolution == (48, 48)
    assert curve.robot.describe() == ftws.catalog[ROBOT].robot.describe()
    assert_real_png(h5.with_suffix(".png"))
    # the summary's numbers are the file's
    best = int(np.nanargmax(curve.max_k))
    match = re.search(r"max K:\s+(\S+) at \|p\| = (\S+)", out)
    assert float(match[1]) == pytest.approx(curve.max_k[best], rel=1e-5)
    assert float(match[2]) == pytest.approx(curve.argmax_distance[best], rel=1e-5)
    assert f"{1 / np.sqrt(3):.6g}" in out  # K_opt of the design (Ben-Gharbia et al. 2014)

    stamp = h5.stat().st_mtime_ns
    code, out, err = run(capsys, "curve", ROBOT, *SMALL, "-o", str(h5))
    assert code == 0 and "loaded from cache" in out
    assert len(compute_calls) == 1 and h5.stat().st_mtime_ns == stamp

    code, out, err = run(capsys, "curve", ROBOT, *SMALL, "-o", str(h5), "--force")
    assert code == 0 and "computed" in out and len(compute_calls) == 2

    # other inputs, same file: refused, the file is kept
    before = h5.read_bytes()
    code, out, err = run(
        capsys, "curve", ROBOT, "--resolution", "48", "--bins", "41", "--dtype", "float64", "-o", str(h5)
    )
    assert_one_line_error(code, out, err, 1, str(h5), "bins", "--force")
    assert h5.read_bytes() == before and len(compute_calls) == 2


def test_curve_default_output_and_quiet(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "curve", "planar:1,0.8,0.5", *SMALL, "--quiet", "--no-plot")
    assert code == 0, err
    h5 = tmp_path / "results" / "planar-1-0.8-0.5-k1.h5"
    assert out.split() == ["results/planar-1-0.8-0.5-k1.h5"]
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == [h5.name]
    assert ftws.load(h5).robot.describe()["lengths"] == [1.0, 0.8, 0.5]


def test_curve_refine_flag_reaches_max_k_curve(capsys, tmp_path, monkeypatch):
    seen = {}

    def fake(robot, **kwargs):
        seen.update(kwargs)
        raise ValueError("stop here")

    monkeypatch.setattr(cli_curve, "max_k_curve", fake)
    for flags, refine in (([], True), (["--refine"], True), (["--no-refine"], False)):  # refined by default
        code, out, err = run(capsys, "curve", ROBOT, *SMALL, "-o", str(tmp_path / "c.h5"), *flags)
        assert_one_line_error(code, out, err, 1, "stop here")
        assert seen["refine"] is refine


# ---------------------------------------------------- plot, info, robots
def test_plot_command(capsys, result_file, tmp_path):
    path, _ = result_file
    code, out, err = run(capsys, "plot", str(path), "-o", str(tmp_path / "fig.png"))
    assert code == 0, err
    assert_real_png(tmp_path / "fig.png")
    code, out, err = run(capsys, "plot", str(path), "-o", str(tmp_path / "fig.pdf"))
    assert code == 0 and (tmp_path / "fig.pdf").read_bytes().startswith(b"%PDF")


def test_info_shows_kind_inputs_provenance_and_summary(capsys, result_file):
    path, curve = result_file
    code, out, err = run(capsys, "info", str(path))
    assert code == 0, err
    assert "max_k_curve" in out and ROBOT in out
    assert re.search(r"failures:\s+1\b", out) and re.search(r"bins:\s+40\b", out)
    assert f"ftws_version:    {ftws.__version__}" in out and "jax_version:" in out and "devices:" in out
    best = int(np.nanargmax(curve.max_k))
    assert f"{curve.max_k[best]:.6g} at |p| = {curve.argmax_distance[best]:.6g}" in out
    with h5py.File(path, "r") as f:
        for name in f:
            if isinstance(f[name], h5py.Dataset):
                assert f"{name}:" in out and str(f[name].shape) in out


def test_robots_lists_the_catalog(capsys):
    code, out, err = run(capsys, "robots")
    assert code == 0, err
    rows = {line.split()[0]: line for line in out.splitlines() if line.strip()}
    for name, entry in ftws.catalog.items():
        assert name in rows
        assert f" {entry.robot.n_joints} " in rows[name]
        if entry.k_opt is not None:
            assert f"{entry.k_opt:.6g}" in rows[name]


def test_help_explains_robot_forms_and_every_command(capsys):
    code, out, err = run(capsys, "--help")
    assert code == 0
    for text in ("planar:", "JSON", "TOML", "catalog", *(c.name for c in cli.COMMANDS)):
        assert text in out
    for command in cli.COMMANDS:
        code, out, err = run(capsys, command.name, "--help")
        assert code == 0 and out.startswith(f"usage: ftws {command.name}")


# ---------------------------------------------------------------- errors
def _text_file(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("not a result\n")
    return path


def _foreign_h5(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = np.ones(2)
    return path


ERRORS = {
    "unknown robot": (lambda t: ["curve", "no-such-robot"], 2, ["no-such-robot"]),
    "bad link length": (lambda t: ["curve", "planar:1,x"], 2, ["planar"]),
    "bad number": (lambda t: ["curve", ROBOT, "--resolution", "abc"], 2, ["--resolution", "abc"]),
    "negative bins": (lambda t: ["curve", ROBOT, "--bins", "-3"], 2, ["--bins", "-3"]),
    "failures out of range": (lambda t: ["curve", ROBOT, "--failures", "2"], 2, ["failures", "2"]),
    "figure as output": (lambda t: ["curve", ROBOT, "-o", str(t / "c.png")], 2, ["HDF5"]),
    "unknown option": (lambda t: ["curve", ROBOT, "--frobnicate"], 2, ["--frobnicate"]),
    "no command": (lambda t: [], 2, ["curve", "robots"]),
    "unknown command": (lambda t: ["frobnicate"], 2, ["frobnicate"]),
    "info of a text file": (lambda t: ["info", str(_text_file(t))], 1, ["notes.txt", "not an ftws result"]),
    "info of a foreign HDF5": (lambda t: ["info", str(_foreign_h5(t))], 1, ["other.h5", "not an ftws result"]),
    "plot of a missing file": (lambda t: ["plot", str(t / "missing.h5")], 2, ["missing.h5", "no such file"]),
}


@pytest.mark.parametrize("case", list(ERRORS))
def test_errors_are_one_line(case, capsys, tmp_path, compute_calls):
    argv, expected, fragments = ERRORS[case]
    code, out, err = run(capsys, *argv(tmp_path))
    assert_one_line_error(code, out, err, expected, *fragments)
    assert not compute_calls


# ----------------------------------------- bad values: exit 2, the CLI's words
def _robot_file(tmp_path):
    path = tmp_path / "arm.json"
    path.write_text(json.dumps({"planar": {"lengths": [1.0, 0.8, 0.5]}}))
    return path


# Each: argv, fragments the one-line message must hold, fragments it must not hold.
BAD_VALUES = {
    "resolutions for the wrong number of joints": (
        lambda t: ["curve", "planar:1,1,1,1", "-r", "8,8"],
        ["--resolution", "one entry per gridded joint (3, for joints 2, 3, 4)", "got 8,8"],
        [],
    ),
    "lock resolution below 2": (
        lambda t: ["workspace", "planar:1,1,1,1", "--lock-resolution", "1", "-o", str(t / "w.h5")],
        ["--lock-resolution must be an integer >= 2, got 1"],
        ["lock_resolution"],
    ),
    "radii below 2": (
        lambda t: ["workspace", "planar:1,1,1,1", "--radii", "1", "-o", str(t / "w.h5")],
        ["--radii must be an integer >= 2, got 1"],
        [],
    ),
    "spatial bins below 2": (
        lambda t: ["workspace", "pk1996-5dof", "--bins", "1,1", "-o", str(t / "w.h5")],
        ["--bins must be 2 integers >= 2", "got 1,1"],
        [],
    ),
    "spatial bins below 2, in the older spelling B_RHO B_Z": (
        lambda t: ["workspace", "pk1996-5dof", "--bins", "1", "1", "-o", str(t / "w.h5")],
        ["--bins must be 2 integers >= 2", "got 1,1"],
        [],
    ),
    "spatial arm with two failures": (
        lambda t: ["workspace", "pk1996-5dof", "--failures", "2", "-o", str(t / "w.h5")],
        ["--failures must be 1", "got 2"],
        ["spatial_ftws"],
    ),
    "grid too large to stream": (
        lambda t: ["curve", "equal-8r", "-r", "256", "-o", str(t / "c.h5")],
        ["--resolution 256", "72,057,594,037,927,936 configurations", "lower --resolution"],
        ["chunk_size", "chunk"],
    ),
    "a 1-link planar arm": (
        lambda t: ["curve", "planar:1"],
        ["ROBOT planar-1 is not redundant", "1-link planar arm", "tolerates no failure"],
        ["n - m = -1"],
    ),
    "an empty link length": (lambda t: ["curve", "planar:1,,1,1"], ["planar", "length 2 is empty"], []),
    "a trailing comma": (lambda t: ["curve", "planar:1,1,1,"], ["length 4 is empty"], []),
    "a misspelt name": (lambda t: ["curve", "bg2014-3r-l"], ["did you mean 'bg2014-3r-1'"], []),
    "a misspelt paper design": (
        lambda t: ["paper", "--designs", "bg2014-4r-15", "--out", str(t / "paper")],
        ["--designs", "'bg2014-4r-15'", "did you mean 'bg2014-4r-1'"],
        [],
    ),
    # bg2014-8dof has a K_opt too, but it is a spatial arm: the planar study has no annuli for it.
    "a spatial paper design": (
        lambda t: ["paper", "--designs", "bg2014-3r-1", "bg2014-8dof", "--out", str(t / "paper")],
        ["--designs", "'bg2014-8dof'", "not a planar one", "bg2014-3r-1, bg2014-3r-2", "bg2014-4r-14"],
        ["Traceback", "did you mean"],
    ),
    "bins that would write a huge file": (
        lambda t: ["curve", "planar:1,1,1", "-r", "4", "-b", "10000000", "-o", str(t / "c.h5")],
        ["--bins 10,000,000", "about 934.6 MiB", "lower --bins"],
        [],
    ),
}


@pytest.mark.parametrize("case", list(BAD_VALUES))
def test_bad_values_exit_2_with_the_option_names(case, capsys, tmp_path, compute_calls):
    argv, present, absent = BAD_VALUES[case]
    code, out, err = run(capsys, *argv(tmp_path))
    assert_one_line_error(code, out, err, 2, *present)
    for fragment in absent:
        assert fragment not in err, (fragment, err)
    assert not compute_calls and not list(tmp_path.iterdir())


def test_bins_beyond_what_the_grid_fills_warn_on_stderr(capsys, tmp_path):
    h5 = tmp_path / "c.h5"
    # planar:1,1,1 drops joint 1 from the grid: 4 x 4 = 16 configurations for 40 bins.
    code, out, err = run(capsys, "curve", "planar:1,1,1", "-r", "4", "-b", "40", "--no-refine", "-q", "-o", str(h5))
    assert code == 0 and out.split() == [str(h5), str(h5.with_suffix(".png"))]
    assert err.startswith("ftws: warning: ") and err.count("\n") == 1, err
    assert "--bins 40" in err and "16 configurations" in err and "at least 24 bins" in err
    # the warning is true: at least 24 of the 40 bins are empty
    assert np.sum(~np.isfinite(ftws.load(h5).max_k)) >= 24
    finer = tmp_path / "finer.h5"  # 64 configurations for 40 bins: no warning
    code, out, err = run(
        capsys, "curve", "planar:1,1,1", "-r", "8", "-b", "40", "--no-refine", "-q", "--no-plot", "-o", str(finer)
    )
    assert code == 0 and not err


# ----------------------------------------- outputs checked before computing
def _unwritable_parent(tmp_path):
    blocker = tmp_path / "plain-file"
    blocker.write_text("x")
    return blocker / "sub" / "c.h5", str(blocker)


def _fifo(tmp_path):
    path = tmp_path / "pipe.h5"
    os.mkfifo(path)
    return path


BAD_OUTPUTS = {
    # --force: without the check the file would be replaced (and a FIFO opened for reading would block).
    "-o is the robot file": (
        lambda t: (["curve", str(_robot_file(t)), *SMALL, "-o", str(t / "arm.json"), "--force"], [str(t / "arm.json")])
    ),
    "-o is a directory": (lambda t: (["curve", ROBOT, *SMALL, "-o", str(t), "--force"], [str(t), "is a directory"])),
    "-o is a FIFO": (
        lambda t: (["curve", ROBOT, *SMALL, "-o", str(_fifo(t)), "--force"], [str(t / "pipe.h5"), "not a regular file"])
    ),
    "-o is a device": (lambda t: (["curve", ROBOT, *SMALL, "-o", os.devnull], [os.devnull, "not a regular file"])),
    "-o under a plain file": (
        lambda t: (
            ["workspace", "planar:1,1,1,1", "-o", str(_unwritable_parent(t)[0])],
            [str(t / "plain-file" / "sub" / "c.h5"), "is not a directory"],
        )
    ),
    "paper --out an existing file": (
        lambda t: (["paper", "--out", str(_robot_file(t)), "--designs", "bg2014-3r-1"], [str(t / "arm.json")])
    ),
}


@pytest.mark.parametrize("case", list(BAD_OUTPUTS))
def test_bad_outputs_are_refused_before_computing(case, capsys, tmp_path, compute_calls):
    argv, fragments = BAD_OUTPUTS[case](tmp_path)
    before = {p: (p.stat().st_mode, p.read_bytes() if p.is_file() else None) for p in tmp_path.rglob("*")}
    code, out, err = run(capsys, *argv)
    assert_one_line_error(code, out, err, 2, *fragments)
    assert ".ftws" not in err and not compute_calls
    after = {p: (p.stat().st_mode, p.read_bytes() if p.is_file() else None) for p in tmp_path.rglob("*")}
    assert after == before  # nothing written, nothing replaced


def test_plot_threshold_and_fraction_in_the_options_words(capsys, result_file, tmp_path):
    path, _ = result_file
    code, out, err = run(capsys, "plot", str(path), "--threshold", "-0.5", "-o", str(tmp_path / "f.png"))
    assert_one_line_error(code, out, err, 2, "--threshold must be a finite number > 0, got -0.5")
    code, out, err = run(capsys, "plot", str(path), "--fraction", "nan", "-o", str(tmp_path / "f.png"))
    assert_one_line_error(code, out, err, 2, "--fraction must be a finite number > 0, got nan")
    assert not list(tmp_path.iterdir())


def test_plot_onto_its_own_result_file_is_refused(capsys, result_file, tmp_path):
    source, _ = result_file
    copy = tmp_path / "c.h5"
    copy.write_bytes(source.read_bytes())
    code, out, err = run(capsys, "plot", str(copy), "-o", str(copy))
    assert_one_line_error(code, out, err, 2, str(copy), "input file")
    assert copy.read_bytes() == source.read_bytes()


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_output_directory_is_refused_before_computing(capsys, tmp_path, compute_calls):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        code, out, err = run(capsys, "curve", ROBOT, *SMALL, "-o", str(locked / "c.h5"))
    finally:
        locked.chmod(0o700)
    assert_one_line_error(code, out, err, 2, str(locked / "c.h5"), "cannot write in")
    assert not compute_calls and not list(locked.iterdir())


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs a Linux /proc, which nobody may write in")
def test_output_on_a_read_only_file_system_is_refused_before_computing(capsys, compute_calls):
    code, out, err = run(capsys, "curve", ROBOT, *SMALL, "-o", "/proc/ftws-test/c.h5")
    assert_one_line_error(code, out, err, 2, "/proc/ftws-test/c.h5", "cannot write in /proc")
    assert ".ftws" not in err and not compute_calls


# ------------------------------------------------------------- subprocess
def test_python_m_ftws_curve(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "ftws", "curve", ROBOT, *SMALL],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    h5 = tmp_path / "results" / f"{ROBOT}-k1.h5"
    assert f"results/{ROBOT}-k1.h5" in proc.stdout
    assert ftws.load(h5).grid.resolution == (48, 48)
    assert_real_png(h5.with_suffix(".png"))


def test_python_m_ftws_error(tmp_path):
    path = _text_file(tmp_path)
    proc = subprocess.run(
        [sys.executable, "-m", "ftws", "plot", str(path)], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 1 and not proc.stdout
    assert proc.stderr.startswith("ftws: error: ") and proc.stderr.count("\n") == 1, proc.stderr
    assert str(path) in proc.stderr and "Traceback" not in proc.stderr


def test_a_damaged_cache_file_is_recomputed_with_a_one_line_warning(capsys, tmp_path):
    h5 = tmp_path / "c.h5"
    assert run(capsys, "curve", ROBOT, *SMALL, "--no-refine", "-o", str(h5), "--no-plot")[0] == 0
    with h5py.File(h5, "r+") as f:  # one value changed behind the checksum's back: K no longer min of sigmas
        f["max_k"][3] = f["max_k"][3] * 1.5
    code, out, err = run(capsys, "curve", ROBOT, *SMALL, "--no-refine", "-o", str(h5), "--no-plot")
    assert code == 0 and "loaded from cache" not in out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ftws: warning: ") and str(h5) in lines[0], err
