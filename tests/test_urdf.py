"""ftws.load_urdf on small hand-written URDF files, against the same files read with ElementTree and multiplied
out with scipy's rotations; robot files and the CLI's ROBOT with a URDF; bad input."""

import json
import math
import re
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import ftws
from ftws.cli.main import main
from ftws.kinematics import urdf as urdf_module
from ftws.maps import curve as curve_module
from ftws.results.summaries import curve_summary

pytest.importorskip("yourdfpy")

# base -> l1 (revolute z) -> l2 (fixed) -> l3 (prismatic, tilted axis) -> l4 (continuous) -> l5 (revolute) -> tip
# (fixed); a gripper branch off l5 with a finger and a mimic finger, and a floating joint to a loose link.
ARM = """<?xml version="1.0"?>
<robot name="demo-arm">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="l5"/>
  <link name="tip"/><link name="finger_a"/><link name="finger_b"/><link name="loose"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3" rpy="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j_fixed" type="fixed"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.1 0 0.05" rpy="0.3 -0.2 0.1"/></joint>
  <joint name="j2" type="prismatic"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.2 0" rpy="-1.2 0.4 0.7"/><axis xyz="1 1 0"/>
    <limit lower="-0.1" upper="0.4" effort="1" velocity="1"/></joint>
  <joint name="j3" type="continuous"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.3 0 0.1" rpy="0 1.5707963267948966 0"/><axis xyz="0 1 0"/></joint>
  <joint name="j4" type="revolute"><parent link="l4"/><child link="l5"/>
    <origin xyz="0.05 -0.1 0.25" rpy="0.5 0.6 -0.7"/><axis xyz="0.2 -0.3 0.9"/>
    <limit lower="-7" upper="7" effort="1" velocity="1"/></joint>
  <joint name="j_tip" type="fixed"><parent link="l5"/><child link="tip"/><origin xyz="0 0 0.12" rpy="0 0 0.4"/></joint>
  <joint name="finger_a_joint" type="prismatic"><parent link="l5"/><child link="finger_a"/>
    <origin xyz="0 0.02 0.1"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="1" velocity="1"/></joint>
  <joint name="finger_b_joint" type="prismatic"><parent link="l5"/><child link="finger_b"/>
    <origin xyz="0 -0.02 0.1"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.04" effort="1" velocity="1"/>
    <mimic joint="finger_a_joint"/></joint>
  <joint name="float" type="floating"><parent link="base"/><child link="loose"/></joint>
</robot>
"""


# ----------------------------------------------- the file, read independently
def _floats(element, key, default):
    return np.array([float(v) for v in element.get(key, default).split()]) if element is not None else None


def reference(path, tip, q):
    """World pose of ``tip`` from the file's origins and axes (ElementTree, scipy), joints by name in ``q``."""
    root = ET.parse(path).getroot()
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    chain, link = [], tip
    while link in by_child:
        chain.append(by_child[link])
        link = by_child[link].find("parent").get("link")
    total = np.eye(4)
    for joint in reversed(chain):
        step = np.eye(4)
        origin = joint.find("origin")
        if origin is not None:
            step[:3, :3] = Rotation.from_euler("xyz", _floats(origin, "rpy", "0 0 0")).as_matrix()
            step[:3, 3] = _floats(origin, "xyz", "0 0 0")
        total = total @ step
        value = q.get(joint.get("name"), 0.0)
        axis = _floats(joint.find("axis"), "xyz", "1 0 0")
        axis = np.array([1.0, 0, 0]) if axis is None else axis / np.linalg.norm(axis)
        motion = np.eye(4)
        if joint.get("type") == "prismatic":
            motion[:3, 3] = value * axis
        elif joint.get("type") in ("revolute", "continuous"):
            motion[:3, :3] = Rotation.from_rotvec(value * axis).as_matrix()
        total = total @ motion
    return total


@pytest.fixture
def arm_file(tmp_path):
    path = tmp_path / "demo.urdf"
    path.write_text(ARM)
    return path


def load(path, **kw):
    with pytest.warns(
        UserWarning, match="3 moving joints on other branches left out: finger_a_joint, finger_b_joint, float"
    ):
        return ftws.load_urdf(path, **kw)


def test_the_chain_from_base_to_tip_matches_the_file(arm_file):
    arm = load(arm_file, tip_link="tip")
    assert arm.name == "demo-arm" and arm.joint_names == ("j1", "j2", "j3", "j4")
    assert arm.joint_types == ("revolute", "prismatic", "continuous", "revolute")
    # j4's [-7, 7] spans more than a full turn: it turns fully.
    assert arm.limits == ((-2.0, 2.0), (-0.1, 0.4), None, None)
    assert any("finger_b_joint" in note for note in arm.notes)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = np.array([rng.uniform(-2, 2), rng.uniform(-0.1, 0.4), rng.uniform(-3, 3), rng.uniform(-3, 3)])
        want = reference(arm_file, "tip", dict(zip(arm.joint_names, q)))
        np.testing.assert_allclose(ftws.position(arm, q), want[:3, 3], atol=1e-12)
    # The arm goes through the maps like any other.
    curve = ftws.max_k_curve(arm, failures=1, resolution=4, bins=8, dtype=np.float64, progress=False)
    assert curve.name == "demo-arm" and np.nanmax(curve.max_k) > 0


def test_float32_curve_keeps_to_the_limits_and_prints_each_joint_in_its_unit(arm_file):
    """j2 slides over [-0.1, 0.4], end points that float32 rounds outward (float32(-0.1) < -0.1)."""
    arm = load(arm_file, tip_link="tip")
    assert float(np.float32(-0.1)) < -0.1 and float(np.float32(0.4)) > 0.4
    # The grid and bins of the CLI's float32 runs below (one program for the three).
    curve = ftws.max_k_curve(arm, failures=1, resolution=3, bins=8, dtype=np.float32, refine=False, progress=False)
    q = curve.argmax_q[np.isfinite(curve.max_k)]
    assert np.isin(q[:, 1], [-0.1, 0.4]).any()  # the end points are hit, and land exactly on the limits
    assert q[:, 0].min() >= -2 and q[:, 0].max() <= 2 and q[:, 1].min() >= -0.1 and q[:, 1].max() <= 0.4
    edges = curve.bin_edges
    filled = np.isfinite(curve.argmax_distance)
    assert np.all(curve.argmax_distance[filled] >= edges[:-1][filled])
    assert np.all(curve.argmax_distance[filled] <= edges[1:][filled])
    # A distance a rounding past its bin's edge (as refinement in float32 can leave it) is put on the edge.
    b = int(np.flatnonzero(filled)[0])
    curve.argmax_distance[b] = edges[b + 1] + 1e-8
    assert curve_module.within_bounds(curve).argmax_distance[b] == edges[b + 1]
    # The summary prints the prismatic joint in length, the others in degrees.
    (label, text), best = _at_q(curve), curve.argmax_q[int(np.nanargmax(curve.max_k))]
    assert label == "at q" and text.startswith(f"[{best[0] * 180 / math.pi:.2f} deg, {best[1]:.4g}, ")
    assert text.endswith("(prismatic joint 2 in length)")


def _at_q(curve):
    (row,) = [row for row in curve_summary(curve) if row[0].startswith("at q")]
    return row


def test_base_tool_and_task(arm_file):
    tool = (0.0, 0.0, 0.05, 0.0, 0.0, 0.0)
    with pytest.warns(
        UserWarning, match=r"\(l2 -> l5\): 2 moving joints below the tip left out: finger_a_joint, finger_b_joint$"
    ):
        arm = ftws.load_urdf(arm_file, base_link="l2", tip_link="l5", tool=tool, task="full", length_scale=0.5)
    assert arm.joint_names == ("j2", "j3", "j4") and arm.task_dim == 6
    q = np.array([0.2, 1.0, -0.5])
    want = reference(arm_file, "l5", dict(zip(arm.joint_names, q)))
    base = reference(arm_file, "l2", {})
    want = np.linalg.inv(base) @ want
    np.testing.assert_allclose(ftws.position(arm, q), want[:3, 3] + want[:3, :3] @ [0, 0, 0.05], atol=1e-12)


def test_default_tip_is_the_end_of_the_longest_chain_of_moving_joints(arm_file, tmp_path):
    # Without the gripper the longest chain (j1..j4) ends at the tip frame; the floating branch moves nothing of it.
    path = tmp_path / "plain.urdf"
    fingers = re.compile(r'<link name="finger_a"/><link name="finger_b"/>|  <joint name="finger_.*?</joint>\n', re.S)
    path.write_text(fingers.sub("", ARM))
    with pytest.warns(UserWarning, match=r"the tip is 'tip', the end of the longest chain .* \(4 joints\)") as said:
        arm = ftws.load_urdf(path)
    assert "1 moving joint on other branches left out: float" in str(said[0].message)
    assert arm.joint_names == ("j1", "j2", "j3", "j4") and "the tip is 'tip'" in arm.notes[0]
    np.testing.assert_allclose(ftws.position(arm, np.zeros(4)), reference(path, "tip", {})[:3, 3], atol=1e-12)
    # With it, finger_a's chain has five (finger_b's mimic joint is not an independent one): the tip is finger_a.
    with pytest.warns(UserWarning, match="the tip is 'finger_a'.*5 joints"):
        arm = ftws.load_urdf(arm_file)
    assert arm.joint_names == ("j1", "j2", "j3", "j4", "finger_a_joint")
    # Two chains of equal length: the tip is the link where they part.
    twin = ARM.replace('<mimic joint="finger_a_joint"/>', "")
    path.write_text(twin)
    with pytest.warns(
        UserWarning, match=r"the tip is 'l5', where the longest chains .* \(5 joints, to finger_a, finger_b\)"
    ):
        arm = ftws.load_urdf(path)
    assert arm.joint_names == ("j1", "j2", "j3", "j4")


def test_joints_below_the_tip_are_reported_as_such(arm_file):
    with pytest.warns(UserWarning) as said:
        ftws.load_urdf(arm_file, base_link="l2", tip_link="l5")
    (message,) = [str(w.message) for w in said]
    assert "below the tip left out: finger_a_joint, finger_b_joint" in message and "other branches" not in message


def test_mimic_joint_with_its_master_on_the_chain_is_refused_naming_both(tmp_path):
    # finger_b hangs below finger_a and mimics it: both on the chain to finger_b.
    text = ARM.replace(
        '<joint name="finger_b_joint" type="prismatic"><parent link="l5"/>',
        '<joint name="finger_b_joint" type="prismatic"><parent link="finger_a"/>',
    )
    text = text.replace(
        '<mimic joint="finger_a_joint"/>', '<mimic joint="finger_a_joint" multiplier="-1" offset="0.01"/>'
    )
    path = tmp_path / "coupled.urdf"
    path.write_text(text)
    with pytest.raises(
        ValueError,
        match=r"'finger_b_joint' mimics joint 'finger_a_joint' \(multiplier -1, offset 0.01\)"
        r".*both are on the chain base -> finger_b.*tip_link above 'finger_b_joint' .*'finger_a'",
    ):
        ftws.load_urdf(path, tip_link="finger_b")
    with pytest.warns(UserWarning, match="below the tip left out: finger_a_joint, finger_b_joint"):
        ftws.load_urdf(path, tip_link="l5")


def test_mimic_joint_whose_master_is_off_the_chain_is_held_at_its_offset(tmp_path):
    path = tmp_path / "offset.urdf"
    path.write_text(
        ARM.replace('<mimic joint="finger_a_joint"/>', '<mimic joint="finger_a_joint" multiplier="2" offset="0.03"/>')
    )
    with pytest.warns(
        UserWarning, match=r"1 joint held on the chain: finger_b_joint \(mimic of finger_a_joint, at its offset 0.03\)"
    ):
        arm = ftws.load_urdf(path, tip_link="finger_b")
    q = np.array([0.3, 0.1, 0.2, -0.4])
    # The master at 0 puts the mimic joint at 2 * 0 + 0.03 along its axis (0, -1, 0).
    want = reference(path, "finger_b", {**dict(zip(arm.joint_names, q)), "finger_b_joint": 0.03})
    np.testing.assert_allclose(ftws.position(arm, q), want[:3, 3], atol=1e-12)


def test_warning_names_the_first_few_of_many_joints(tmp_path):
    fingers = "".join(
        f'<link name="f{i}"/><joint name="finger_{i}" type="revolute"><parent link="l5"/><child link="f{i}"/>'
        f'<axis xyz="0 0 1"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>'
        for i in range(40)
    )
    path = tmp_path / "hand.urdf"
    path.write_text(ARM.replace("</robot>", fingers + "</robot>"))
    with pytest.warns(UserWarning) as said:
        arm = ftws.load_urdf(path, tip_link="tip")
    (message,) = [str(w.message) for w in said]
    assert (
        "43 moving joints on other branches left out: finger_a_joint, finger_b_joint, float, finger_0 and 39 more"
        in message
    )
    assert len(message) < 400 and "finger_39" in " ".join(arm.notes)  # the notes keep every name


# ------------------------------------------------------------ robot files, CLI
def test_robot_file_points_to_a_urdf(arm_file, tmp_path):
    doc = {"name": "my-demo", "urdf": "demo.urdf", "tip": "tip", "task": "position", "limits": None}
    path = tmp_path / "demo.json"
    path.write_text(json.dumps({k: v for k, v in doc.items() if v is not None}))
    with pytest.warns(UserWarning, match="left out"):
        entry = ftws.resolve(path)
    assert entry.name == "my-demo" and entry.robot.joint_names == ("j1", "j2", "j3", "j4")
    toml = tmp_path / "demo.toml"
    toml.write_text(
        'urdf = "demo.urdf"\nbase = "base"\ntip = "l5"\nlength_scale = 0.5\n'
        'limits = [[-1, 1], [0, 0.2], "none", "none"]\n'
    )
    with pytest.warns(UserWarning, match="left out"):
        entry = ftws.resolve(toml)
    assert entry.robot.joint_names == ("j1", "j2", "j3", "j4") and entry.robot.length_scale == 0.5
    assert entry.robot.limits == ((-1.0, 1.0), (0.0, 0.2), None, None)
    assert entry.name == "demo-arm"
    toml.write_text('urdf = "demo.urdf"\ntip = "tip"\n[dh]\nd = [0]\n')
    with pytest.raises(ValueError, match="urdf.*not both"):
        ftws.resolve(toml)


def test_cli_takes_a_urdf_with_base_and_tip(arm_file, tmp_path, capsys):
    out = tmp_path / "c.h5"
    args = [
        "curve",
        str(arm_file),
        "--tip",
        "tip",
        "--resolution",
        "3",
        "--bins",
        "8",
        "-o",
        str(out),
        "--no-plot",
        "--no-refine",
        "-q",
    ]
    assert main(args) == 0, capsys.readouterr().err
    assert ftws.load(out).name == "demo-arm"
    capsys.readouterr()
    assert main(["curve", str(arm_file), "--tip", "nowhere", "--resolution", "3", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unknown tip link 'nowhere'" in err and "finger_a" in err
    assert main(["curve", "planar:1,1,1", "--tip", "tip", "-o", str(out)]) == 2
    assert "--base/--tip" in capsys.readouterr().err


def test_cli_task_length_scale_and_name(tmp_path, capsys):
    """--task / --length-scale give the pose task without a robot file; --name names the result."""
    out = tmp_path / "pose.h5"
    base = ["curve", "planar:1,1,1,1", "-r", "3", "-b", "4", "--no-plot", "--no-refine", "-q"]
    assert main(base + ["--task", "pose", "--length-scale", "0.5", "--name", "four", "-o", str(out)]) == 0
    curve = ftws.load(out)
    assert curve.name == "four" and curve.robot.task == "pose" and curve.robot.length_scale == 0.5
    assert curve.sigmas.shape[1] == 4  # C(4, 1) failure sets of a 3 x 4 Jacobian: the orientation row is there
    capsys.readouterr()
    for extra, said in [
        (["--task", "pose"], "--task pose mixes lengths and radians: give --length-scale"),
        (["--length-scale", "0.5"], "--length-scale weighs orientation rows: give it with --task full or pose"),
        (["--task", "full", "--length-scale", "1"], "--task full: unknown task 'full' for a planar arm"),
        (["--name", " "], "--name must not be empty"),
    ]:
        assert main(base + extra + ["-o", str(tmp_path / "x.h5")]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and said in err
    assert not (tmp_path / "x.h5").exists()


def test_cli_prints_a_robot_file_s_urdf_warning_in_its_one_line_format(arm_file, tmp_path, capsys):
    doc = tmp_path / "demo.json"
    doc.write_text(json.dumps({"urdf": "demo.urdf", "tip": "tip"}))
    out = tmp_path / "c.h5"
    args = ["curve", str(doc), "-r", "3", "-b", "8", "-o", str(out), "--no-plot", "--no-refine", "-q"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning that escaped the CLI's format would fail here
        assert main(args) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"ftws: warning: URDF {arm_file} (base -> tip): 3 moving joints on other branches left out: "
        "finger_a_joint, finger_b_joint, float"
    ]


# ------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "text, kw, match",
    [
        ('<robot name="x"><link name="a"/><joint', {}, "not well-formed XML at line 1"),
        ("not xml at all", {}, "not well-formed XML at line 1"),
        ('<robot name="x">\n<xacro:property name="l" value="1"/>\n</robot>', {}, "line 2: .*run xacro on it first"),
        ('<robot name="x"><link name="a"/></robot>', {}, "no moving joint below the base link 'a'"),
        (ARM, dict(tip_link="hand"), "unknown tip link 'hand'; its links are base, l1, l2"),
        (ARM, dict(base_link="nope", tip_link="tip"), "unknown base link 'nope'"),
        (ARM, dict(base_link="l4", tip_link="l1"), "tip link 'l1' is not downstream of the base link 'l4'"),
        (ARM, dict(base_link="l5", tip_link="tip"), "no moving joint between 'l5' and 'tip'"),
        (ARM.replace('lower="-2" upper="2"', 'lower="2" upper="-2"'), dict(tip_link="tip"), "'j1' has lower limit 2"),
        (
            ARM.replace('type="prismatic"><parent link="l2"/>', 'type="ball"><parent link="l2"/>'),
            dict(tip_link="tip"),
            "joint 'j2' has the unknown type 'ball'",
        ),
    ],
)
def test_bad_urdf_is_one_line_naming_the_problem(tmp_path, text, kw, match):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as info, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # what a good file's chain leaves out is not the point here
        ftws.load_urdf(path, **kw)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_a_truncated_file_is_an_error_naming_its_line(arm_file, tmp_path):
    """Cut inside the last (fixed) joint, the tool offset: a recovering parse loaded the arm without it."""
    text = ARM[: ARM.index('<origin xyz="0 0 0.12"')]
    path = tmp_path / "cut.urdf"
    path.write_text(text)
    line = text.count("\n") + 1
    with pytest.raises(ValueError, match=rf"URDF {re.escape(str(path))}: not well-formed XML at line {line}"):
        ftws.load_urdf(path, tip_link="l5")
    # The CLI says the same in one line, and writes nothing.
    out = tmp_path / "cut.h5"
    assert main(["curve", str(path), "--tip", "l5", "-r", "3", "-b", "4", "-o", str(out), "--no-plot", "-q"]) == 2
    assert not out.exists()


def test_missing_file_and_missing_parser(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="no such file"):
        ftws.load_urdf(tmp_path / "absent.urdf")
    monkeypatch.setattr(urdf_module, "HAVE_YOURDFPY", False)
    with pytest.raises(ImportError, match=r"pip install 'ftws\[urdf\]'"):
        ftws.load_urdf(tmp_path / "absent.urdf")


def test_import_ftws_does_not_load_the_urdf_parser():
    """yourdfpy (and trimesh with it) is imported by the first load_urdf, not by `import ftws`."""
    import subprocess
    import sys

    code = "import sys, ftws; print('yourdfpy' in sys.modules, 'trimesh' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_math_constant_rpy_is_read_exactly(arm_file):
    arm = load(arm_file, tip_link="tip")
    assert math.isclose(np.asarray(arm.rpy)[2][1], math.pi / 2, abs_tol=1e-15)
