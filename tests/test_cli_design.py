"""`ftws design` and `ftws design-study`: the Jacobian file, the robot file, one-line errors."""

import json
import math

import numpy as np
import pytest
from helpers import assert_close, numpy_reduced_sigmas

import ftws
from ftws.cli import main as cli
from ftws.designs.optimal import read_jacobian


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, out, err, expected_code, *fragments):
    assert code == expected_code
    assert err.startswith("ftws: error: ") and err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err and not out
    for fragment in fragments:
        assert fragment in err, (fragment, err)


def test_design_writes_a_tight_frame_that_numpy_confirms(capsys, tmp_path):
    path = tmp_path / "J.json"
    code, out, err = run(capsys, "design", "3", "5", "-o", str(path))
    assert code == 0, err
    assert "bound met:      yes" in out and f"wrote {path}" in out
    jac, scale = read_jacobian(path)
    assert scale == 1.0 and jac.shape == (3, 5)
    assert_close(jac @ jac.T, np.eye(3), atol=1e-12)
    assert_close(numpy_reduced_sigmas(jac, 1), np.full(5, math.sqrt(2 / 5)), rtol=1e-10)
    doc = json.loads(path.read_text())
    assert doc["K_bound"] == pytest.approx(math.sqrt(2 / 5)) and doc["meets_bound"] is True


def test_design_revolute_writes_an_arm_every_command_reads(capsys, tmp_path):
    """The robot file's arm, by forward kinematics at its design_q, has K_1 = sqrt(2/3) (numpy SVD)."""
    arm_file, jac_file = tmp_path / "arm.toml", tmp_path / "J.json"
    argv = ["design", "6", "8", "--joints", "revolute", "--starts", "4", "-o", str(jac_file)]
    code, out, err = run(capsys, *argv, "--robot-file", str(arm_file), "--quiet")
    assert code == 0, err
    assert out.split() == [str(jac_file), str(arm_file)]
    entry = ftws.load_robot_file(arm_file)
    jac = np.asarray(ftws.jacobian(entry.robot, np.asarray(entry.design_q)))
    assert_close(numpy_reduced_sigmas(jac, 1), np.full(8, math.sqrt(2 / 3)), rtol=1e-8)
    assert entry.k_opt == pytest.approx(math.sqrt(2 / 3)) and entry.robot.task == "full"
    back, scale = read_jacobian(jac_file)
    assert_close(ftws.arm_from_jacobian(back, length_scale=scale).robot.a, entry.robot.a, atol=1e-9)


@pytest.mark.parametrize(
    "argv, fragments",
    [
        (["design", "7", "9"], ["design: m must be at most 6"]),
        (["design", "3", "3"], ["n must exceed m"]),
        (["design", "3", "5", "--joints", "revolute"], ["joints='revolute'", "got m=3"]),
        (["design", "3", "5", "--robot-file", "arm.json"], ["--robot-file needs --joints revolute"]),
        (["design", "3", "5", "-o", "J.txt"], ["name a .json file"]),
        (["design", "3", "5", "--failures", "3"], ["failures must be between 1 and n - m"]),
        (["design-study", "--jacobian", "missing.json"], ["design-study: --jacobian", "missing.json"]),
    ],
)
def test_bad_design_arguments_are_one_line_errors(capsys, tmp_path, monkeypatch, argv, fragments):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert_one_line_error(code, out, err, 2, *fragments)
    assert list(tmp_path.iterdir()) == []  # nothing written
