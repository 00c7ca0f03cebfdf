"""ftws.load_urdf against Pinocchio on the URDF files of the example-robot-data wheel.

End-effector positions, orientations and the 6 x n world-aligned Jacobian of the tip frame
(pin.LOCAL_WORLD_ALIGNED: linear rows, then angular ones) at random configurations within the joint
limits, to 1e-9 computed in float64 (``dtype=np.float64``); what a URDF user meets around the numbers
(the default tip, mimic joints, joints below the tip, the warning's length); and, in a fresh
interpreter where x64 is off, the float32 default and ``dtype=np.float64`` against Pinocchio.
"""

import dataclasses
import importlib.metadata
import json
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

import ftws

pin = pytest.importorskip("pinocchio")

# (file inside example-robot-data's robots folder, tip link); tip None: load_urdf's default tip.
ROBOTS = [
    ("panda_description/urdf/panda.urdf", "panda_hand_tcp"),
    ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    ("xarm_description/urdf/xarm7.urdf", None),
    ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    # A prismatic torso under a 7-joint arm, a hand of 40 joints below the tip and a mobile base beside it.
    ("tiago_description/robots/tiago.urdf", "arm_tool_link"),
    # PR2's right arm with its torso; continuous forearm and wrist rolls; to the finger (its master joint).
    ("pr2_description/urdf/pr2.urdf", "r_gripper_tool_frame"),
    ("pr2_description/urdf/pr2.urdf", "r_gripper_l_finger_link"),
    ("z1_description/urdf/z1.urdf", "gripperStator"),
    ("baxter_description/urdf/baxter.urdf", "left_gripper"),
    # Baxter's right finger mimics the left one, which is off this chain: held where the master's zero puts it.
    ("baxter_description/urdf/baxter.urdf", "l_gripper_r_finger"),
]


def robot_file(relative: str):
    """The file as the wheel installed it (wherever its cmeel prefix lies), or skip when it is not installed."""
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    suffix = "example-robot-data/robots/" + relative
    found = [f.locate() for f in files if str(f).replace("\\", "/").endswith(suffix)]
    if not found:
        pytest.skip(f"example-robot-data has no {relative}")
    return str(found[0])


def pinocchio_configuration(model, joints, qi):
    """Pinocchio's q for the chain's joint values ``qi``; the joints off the chain at their neutral values."""
    q_pin = pin.neutral(model)
    for joint, value in zip(joints, qi):
        if joint.nq == 2:  # a continuous joint: (cos, sin)
            q_pin[joint.idx_q : joint.idx_q + 2] = np.cos(value), np.sin(value)
        else:
            q_pin[joint.idx_q] = value
    return q_pin


def load_quietly(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # what is left out (fingers, heads, other arms) is said, and tested below
        return ftws.load_urdf(path, **kw)


@pytest.mark.parametrize("relative, tip", ROBOTS, ids=[f"{r.split('/')[-1]}-{t}" for r, t in ROBOTS])
def test_positions_and_jacobians_match_pinocchio(relative, tip):
    path = robot_file(relative)
    arm = load_quietly(path, tip_link=tip)
    full = dataclasses.replace(arm, task="full", length_scale=1.0)
    # mimic=True: Pinocchio couples each mimic joint to its master, as the URDF says.
    model = pin.buildModelFromUrdf(path, mimic=True)
    data = model.createData()
    frame = model.getFrameId(tip or "link_eef", pin.BODY)  # the link (a Z1 joint has the same name)
    assert frame < len(model.frames)
    joints = [model.joints[model.getJointId(name)] for name in arm.joint_names]
    limits = arm.limits or (None,) * arm.n_joints
    lo = np.array([-np.pi if lim is None else lim[0] for lim in limits])
    hi = np.array([np.pi if lim is None else lim[1] for lim in limits])
    rng = np.random.default_rng(7)
    q = rng.uniform(lo, hi, (20, arm.n_joints))
    positions = ftws.position(arm, q, dtype=np.float64)
    jacobians, poses = ftws.jacobian(full, q, dtype=np.float64), ftws.pose(arm, q, dtype=np.float64)
    for qi, p, jac, pose in zip(q, positions, jacobians, poses):
        q_pin = pinocchio_configuration(model, joints, qi)
        pin.framesForwardKinematics(model, data, q_pin)
        want = pin.computeFrameJacobian(model, data, q_pin, frame, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(p, data.oMf[frame].translation, rtol=0, atol=1e-9)
        np.testing.assert_allclose(pose[:3, :3], data.oMf[frame].rotation, rtol=0, atol=1e-9)
        np.testing.assert_allclose(jac, want[:, [joint.idx_v for joint in joints]], rtol=0, atol=1e-9)
    assert positions.dtype == jacobians.dtype == np.float64


# ------------------------------------------------ what a URDF user meets around the numbers
def test_mimic_joint_with_its_master_on_the_chain_is_refused_naming_both():
    """PR2's finger tip joint mimics the finger joint: held still, the tip turned away from Pinocchio's (coupled)."""
    path = robot_file("pr2_description/urdf/pr2.urdf")
    with pytest.raises(
        ValueError, match="'r_gripper_l_finger_tip_joint' mimics joint 'r_gripper_l_finger_joint'"
    ) as info:
        load_quietly(path, tip_link="r_gripper_l_finger_tip_link")
    assert "tip_link above 'r_gripper_l_finger_tip_joint'" in str(info.value) and "'r_gripper_l_finger_link'" in str(
        info.value
    )


def test_z1_default_tip_and_the_gripper_below_the_tip():
    path = robot_file("z1_description/urdf/z1.urdf")
    with pytest.warns(UserWarning, match="the tip is 'gripperMover', the end of the longest chain") as said:
        arm = ftws.load_urdf(path)
    assert len(said) == 1 and arm.joint_names[-1] == "jointGripper" and arm.n_joints == 7
    assert any("the tip is 'gripperMover'" in note for note in arm.notes)
    with pytest.warns(
        UserWarning, match=r"\(world -> gripperStator\): 1 moving joint below the tip left out: jointGripper$"
    ):
        arm = ftws.load_urdf(path, tip_link="gripperStator")
    assert arm.n_joints == 6


def test_tiago_warning_is_a_summary():
    path = robot_file("tiago_description/robots/tiago.urdf")
    with pytest.warns(UserWarning) as said:
        arm = ftws.load_urdf(path, tip_link="arm_tool_link")
    (message,) = [str(w.message) for w in said]
    assert "36 moving joints below the tip left out: " in message and " and 32 more" in message
    assert "4 moving joints on other branches left out: " in message
    assert len(message) < 400 + len(path)
    below = [note for note in arm.notes if "below the tip" in note]
    assert len(below) == 1 and below[0].count("hand_") == 36  # the notes keep every name


# ------------------------------------------------ precision, in a fresh interpreter (x64 off)
PRECISION = textwrap.dedent(
    """
    import json, sys, warnings

    import jax
    import numpy as np
    import pinocchio as pin

    import ftws

    path = sys.argv[1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        arm = ftws.load_urdf(path, tip_link="left_gripper")
    model = pin.buildModelFromUrdf(path)
    data = model.createData()
    frame = model.getFrameId("left_gripper")
    joints = [model.joints[model.getJointId(name)] for name in arm.joint_names]
    lo, hi = np.array(arm.limits).T
    q = np.random.default_rng(5).uniform(lo, hi, (20, arm.n_joints))
    want = []
    for qi in q:
        q_pin = pin.neutral(model)
        for joint, value in zip(joints, qi):
            q_pin[joint.idx_q] = value
        pin.framesForwardKinematics(model, data, q_pin)
        want.append(data.oMf[frame].translation.copy())
    want = np.array(want)
    report = {"x64": bool(jax.config.jax_enable_x64)}
    for key, dtype in (("default", None), ("float32", np.float32), ("float64", np.float64)):
        p = ftws.position(arm, q, dtype=dtype)
        report[key] = [str(p.dtype), float(np.abs(np.asarray(p, np.float64) - want).max())]
    report["after"] = str(ftws.position(arm, q).dtype)
    print(json.dumps(report))
    """
)


def test_precision_of_the_kinematics_without_x64():
    """float32 by default (to a few 1e-7 m on Baxter's 1.3 m reach); dtype=np.float64 to 1e-9 of Pinocchio."""
    path = robot_file("baxter_description/urdf/baxter.urdf")
    out = subprocess.run([sys.executable, "-c", PRECISION, path], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout.splitlines()[-1])
    assert report["x64"] is False and report["after"] == "float32"
    assert report["default"][0] == report["float32"][0] == "float32" and report["float64"][0] == "float64"
    assert 1e-9 < report["default"][1] < 2e-6 and report["float64"][1] < 1e-9
