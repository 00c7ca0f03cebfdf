"""The smaller rough edges a careless user meets: each message says what is wrong, in one line."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

import ftws
from ftws.cli import main as cli

ARM = ftws.Planar([1.0, 1.0, 1.0])
TINY = dict(resolution=8, bins=4, dtype=np.float64, progress=False)


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("command", ["info", "plot"])
def test_a_missing_input_file_is_a_bad_argument_in_every_command(capsys, tmp_path, command):
    # exit status 2, as `ftws task ROBOT missing.csv` has it: the user named a file that is not there
    code, out, err = run(capsys, command, str(tmp_path / "missing.h5"))
    assert code == 2 and out == "" and err.count("\n") == 1
    assert f"ftws: error: {command}: FILE {tmp_path / 'missing.h5'}: no such file" in err


def test_a_full_disk_is_said_in_words_not_as_an_hdf5_dump(capsys, tmp_path, monkeypatch):
    hdf5_words = (
        "Unable to synchronously create dataset (file write failed: time = Mon Dec 21 06:00:00 2026, "
        "filename = 'x.h5', file descriptor = 5, errno = 28, error message = 'No space left on device', "
        "buf = 0x55d0, total write size = 4096, bytes this sub-write = 4096, bytes actually written = "
        "18446744073709551615, offset = 0)"
    )

    def full(*args, **kwargs):
        raise OSError(hdf5_words)

    monkeypatch.setattr("ftws.cli.curve.max_k_curve", full)
    code, out, err = run(capsys, "curve", "planar:1,1,1", "-r", "8", "-b", "4", "-o", str(tmp_path / "c.h5"))
    assert code == 1 and err.count("\n") == 1
    assert "ftws: error: no space left on the device" in err and "errno" not in err and "buf =" not in err


def test_o_says_when_it_makes_folders(capsys, tmp_path):
    target = tmp_path / "new" / "deeper" / "c.h5"
    code, out, err = run(capsys, "curve", "planar:1,1,1", "-r", "8", "-b", "4", "--no-plot", "-o", str(target))
    assert code == 0 and target.is_file()
    assert f"creating the missing folder {tmp_path / 'new'} and the folders in it down to {target.parent}" in err
    code, out, err = run(capsys, "curve", "planar:1,1,1", "-r", "8", "-b", "4", "--no-plot", "-o", str(target))
    assert code == 0 and "creating" not in err  # there now: nothing to say


def test_a_cache_file_of_another_kind_says_which_kind_it_holds(tmp_path):
    cache = tmp_path / "c.h5"
    ftws.max_k_curve(ARM, cache=cache, **TINY)
    with h5py.File(cache, "a") as f:
        f.attrs["kind"] = "max_k_map"
    with pytest.raises(ValueError, match=r"holds a result of kind 'max_k_map', not the max_k_curve asked for"):
        ftws.max_k_curve(ARM, cache=cache, **TINY)


def test_waypoints_out_of_reach_are_named(capsys, tmp_path):
    # unit 3R: the reach is 3; of the distances 1.0, 1.4, ..., 3.8 the last two (3.4, 3.8) are outside it
    waypoints = np.column_stack([np.linspace(1.0, 3.8, 8), np.zeros(8)])
    with pytest.warns(UserWarning, match=r"2 of 8 waypoints are out of the arm's reach .* waypoint 7, \[3\.4 0\. *\]"):
        result = ftws.task_fault_tolerance(ARM, waypoints, resolution=12, progress=False)
    assert result.trajectory is None
    path_file = tmp_path / "out.csv"
    np.savetxt(path_file, waypoints, delimiter=",")
    code, out, err = run(capsys, "task", "planar:1,1,1", str(path_file), "-b", "12", "-o", str(tmp_path / "t.h5"))
    assert code == 0 and "ftws: warning: 2 of 8 waypoints are out of the arm's reach" in err
