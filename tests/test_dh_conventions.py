"""Standard and modified (Craig) DH tables against homogeneous 4x4 matrices multiplied out in numpy."""

import math

import numpy as np
import pytest

import ftws
from ftws.designs.catalog import load_robot_file, write_robot_file
from ftws.kinematics.robots import robot_from_description

PANDA = dict(
    a=[0, 0, 0, 0.0825, -0.0825, 0, 0.088],
    d=[0.333, 0, 0.316, 0, 0.384, 0, 0],
    alpha=[0, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2],
)
PANDA_FLANGE = 0.107


# ------------------------------------------------ the definitions, in numpy
def rot_x(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x, y, z):
    out = np.eye(4)
    out[:3, 3] = x, y, z
    return out


def frames(d, a, alpha, offset, prismatic, convention, q, tool=None):
    """(joint frames, end-effector frame): joint i's axis is the z column of its frame, its origin a point on it."""
    n = len(d)
    total = np.eye(4)
    joint_frames = []
    for i in range(n):
        theta = offset[i] + (0.0 if prismatic[i] else q[i])
        di = d[i] + (q[i] if prismatic[i] else 0.0)
        if convention == "standard":
            joint_frames.append(total.copy())  # joint i turns about z_{i-1}
            total = total @ rot_z(theta) @ trans(0, 0, di) @ trans(a[i], 0, 0) @ rot_x(alpha[i])
        else:
            total = total @ rot_x(alpha[i]) @ trans(a[i], 0, 0) @ rot_z(theta) @ trans(0, 0, di)
            joint_frames.append(total.copy())  # joint i turns about z_i
    if tool is not None:
        total = total @ trans(*tool)
    return joint_frames, total


def numpy_jacobian(joint_frames, end, prismatic, full):
    p = end[:3, 3]
    cols = []
    for f, is_prismatic in zip(joint_frames, prismatic):
        z, o = f[:3, 2], f[:3, 3]
        lin, ang = (z, np.zeros(3)) if is_prismatic else (np.cross(z, p - o), z)
        cols.append(np.concatenate([lin, ang]) if full else lin)
    return np.stack(cols, axis=1)


def random_table(rng, n):
    return dict(
        d=rng.uniform(-1, 1, n),
        a=rng.uniform(-1, 1, n),
        alpha=rng.uniform(-math.pi, math.pi, n),
        offset=rng.uniform(-math.pi, math.pi, n),
    )


# ------------------------------------------------------------------- tests
@pytest.mark.parametrize("convention", ["standard", "modified"])
@pytest.mark.parametrize("with_prismatic", [False, True])
def test_position_and_jacobians_match_numpy(convention, with_prismatic):
    rng = np.random.default_rng(7 if convention == "standard" else 11)
    n = 6
    table = random_table(rng, n)
    prismatic = [False, False, True, False, False, False] if with_prismatic else [False] * n
    tool = rng.uniform(-0.5, 0.5, 3)
    common = dict(**table, prismatic=prismatic, convention=convention, tool=tool)
    if with_prismatic:
        common["prismatic_range"] = (-0.5, 0.5)
    arm = ftws.DH(**common)
    full = ftws.DH(**common, task="full", length_scale=1.0)
    qs = rng.uniform(-math.pi, math.pi, (5, n))
    p = np.asarray(ftws.position(arm, qs))
    jac = np.asarray(ftws.jacobian(arm, qs))
    jac_full = np.asarray(ftws.jacobian(full, qs))
    points = np.asarray(ftws.joint_positions(arm, qs))
    for q, p_i, j_i, jf_i, pts in zip(qs, p, jac, jac_full, points):
        jf, end = frames(**table, prismatic=prismatic, convention=convention, q=q, tool=tool)
        np.testing.assert_allclose(p_i, end[:3, 3], atol=1e-12)
        expected = numpy_jacobian(jf, end, prismatic, full=True)
        np.testing.assert_allclose(j_i, expected[:3], atol=1e-12)
        np.testing.assert_allclose(jf_i, expected, atol=1e-12)
        # The angular rows are the joint z axes (zero for the prismatic joint).
        for i, f in enumerate(jf):
            np.testing.assert_allclose(jf_i[3:, i], 0.0 if prismatic[i] else f[:3, 2], atol=1e-12)
        np.testing.assert_allclose(pts[:-1], np.stack([f[:3, 3] for f in jf]), atol=1e-12)
        np.testing.assert_allclose(pts[-1], end[:3, 3], atol=1e-12)
        # The positional Jacobian is dp/dq, by central differences of the numpy position.
        h = 1e-6
        fd = np.stack(
            [
                (
                    frames(**table, prismatic=prismatic, convention=convention, q=q + h * e, tool=tool)[1][:3, 3]
                    - frames(**table, prismatic=prismatic, convention=convention, q=q - h * e, tool=tool)[1][:3, 3]
                )
                / (2 * h)
                for e in np.eye(n)
            ],
            axis=1,
        )
        np.testing.assert_allclose(j_i, fd, atol=1e-9)


def test_planar_modified_equals_standard_with_rows_shifted():
    # With every alpha = 0, Rx is the identity and Tx, Rz, Tz compose in any order that keeps
    # Tx(a_{i-1}) before Rz(theta_i): a modified table (a shifted down one row, a_0 = 0) is the
    # standard table whose last link is moved into the tool.
    rng = np.random.default_rng(3)
    n = 4
    a = rng.uniform(0.2, 1.0, n)
    d = rng.uniform(-0.5, 0.5, n)
    standard = ftws.DH(d=d, a=a, alpha=np.zeros(n))
    modified = ftws.DH(
        d=d, a=np.concatenate([[0.0], a[:-1]]), alpha=np.zeros(n), convention="modified", tool=(a[-1], 0, 0)
    )
    qs = rng.uniform(-math.pi, math.pi, (20, n))
    np.testing.assert_allclose(ftws.position(modified, qs), ftws.position(standard, qs), atol=1e-12)
    np.testing.assert_allclose(ftws.jacobian(modified, qs), ftws.jacobian(standard, qs), atol=1e-12)
    # And the planar arm with the same links is the xy part.
    planar = ftws.Planar(a)
    np.testing.assert_allclose(np.asarray(ftws.position(modified, qs))[:, :2], ftws.position(planar, qs), atol=1e-12)


def panda():
    return ftws.DH(**PANDA, convention="modified", tool=(0, 0, PANDA_FLANGE))


def test_panda_flange_at_zero():
    # At q = 0 the arm stands upright with the flange pointing down: x = a_4 - a_5 + a_7 = 0.088 and
    # z = d_1 + d_3 + d_5 - flange = 0.333 + 0.316 + 0.384 - 0.107.
    np.testing.assert_allclose(ftws.position(panda(), np.zeros(7)), [0.088, 0.0, 0.926], atol=1e-12)


def test_panda_ready_pose():
    # Franka's "ready" pose q = (0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4), worked out by hand in the xz plane
    # (joints 1, 3, 5 at 0 keep every link there; (x, z) pairs below).  The shoulder sits at z = d_1;
    # q_2 = -pi/4 tips the upper arm (d_3 along it, the elbow offset a_4 at right angles) 45 deg back;
    # q_4 = -3pi/4 folds the forearm 135 deg the other way, so it points along +x, its offset a_5 = -0.0825
    # at right angles (+z); q_6 = pi/2 then points the last link a_7 along +x and the flange straight down.
    s = math.sqrt(0.5)
    elbow = np.array([0.0, 0.333]) + 0.316 * np.array([-s, s]) + 0.0825 * np.array([s, s])
    wrist = elbow - 0.0825 * np.array([0.0, -1.0]) + 0.384 * np.array([1.0, 0.0])
    flange = wrist + np.array([0.088, -PANDA_FLANGE])
    q = np.array([0, -math.pi / 4, 0, -3 * math.pi / 4, 0, math.pi / 2, math.pi / 4])
    p = np.asarray(ftws.position(panda(), q))
    np.testing.assert_allclose(p, [flange[0], 0.0, flange[1]], atol=1e-12)
    # As Franka's ready pose is usually quoted: the flange (hand frame plus 0.1034 along z) near (0.307, 0, 0.590).
    np.testing.assert_allclose(p, [0.3069, 0.0, 0.5903], atol=2e-4)
    # Flange pointing down: the joint-7 axis (the last angular column) is -z.
    full = ftws.DH(**PANDA, convention="modified", tool=(0, 0, PANDA_FLANGE), task="full", length_scale=1.0)
    np.testing.assert_allclose(np.asarray(ftws.jacobian(full, q))[3:, 6], [0, 0, -1], atol=1e-12)


def test_panda_typed_as_standard_is_a_different_arm():
    # The failure this convention exists for: the same numbers read as a standard table.
    standard = ftws.DH(**PANDA, tool=(0, 0, PANDA_FLANGE))
    gap = np.linalg.norm(ftws.position(standard, np.zeros(7)) - ftws.position(panda(), np.zeros(7)))
    assert gap > 0.1


def test_description_round_trip_and_standard_description_unchanged():
    arm = panda()
    desc = arm.describe()
    assert desc["convention"] == "modified" and desc["tool"] == [0.0, 0.0, PANDA_FLANGE]
    again = robot_from_description(desc)
    assert again.describe() == desc
    q = np.random.default_rng(0).uniform(-1, 1, (4, 7))
    np.testing.assert_allclose(ftws.position(again, q), ftws.position(arm, q), atol=0)
    # A standard arm without a tool keeps exactly the keys it had (so its cache keys still hit).
    standard = ftws.DH(d=[0, 0, 0], a=[1, 1, 1], alpha=[0, 0, 0], tool=[0, 0, 0])
    assert list(standard.describe()) == [
        "type",
        "d",
        "a",
        "alpha",
        "offset",
        "prismatic",
        "task",
        "length_scale",
        "prismatic_range",
    ]


def test_free_first_joint_in_the_modified_convention():
    assert panda().free_first_joint  # a_0 = alpha_0 = 0: joint 1 is the base z axis
    shifted = ftws.DH(d=[0, 0, 0, 0], a=[0.5, 1, 1, 1], alpha=[0, 0, 0, 0], convention="modified")
    assert not shifted.free_first_joint
    # Indeed |p| changes with q_1 about an axis off the base origin.
    q = np.zeros((2, 4))
    q[1, 0] = 1.0
    r = np.asarray(ftws.distance(shifted, q))
    assert abs(r[0] - r[1]) > 0.1


def test_scaled_keeps_convention_and_scales_tool():
    arm = panda().scaled(2.0)
    assert arm.convention == "modified"
    np.testing.assert_allclose(ftws.position(arm, np.zeros(7)), 2 * np.array([0.088, 0.0, 0.926]), atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(convention="craig"), "convention"),
        (dict(tool=[0, 0]), "tool"),
        (dict(tool=[0, 0, math.inf]), "tool"),
    ],
)
def test_bad_convention_or_tool(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ftws.DH(d=[0, 0, 0], a=[1, 1, 1], alpha=[0, 0, 0], **kwargs)


def test_panda_catalog_entry_is_the_published_table():
    entry = ftws.catalog["franka-panda"]
    assert entry.failures == 1 and entry.robot.task == "position" and "Franka" in entry.reference
    q = np.random.default_rng(5).uniform(-1.5, 1.5, (6, 7))
    for qi in q:
        _, end = frames(
            **PANDA, offset=[0.0] * 7, prismatic=[False] * 7, convention="modified", q=qi, tool=(0, 0, PANDA_FLANGE)
        )
        np.testing.assert_allclose(ftws.position(entry.robot, qi), end[:3, 3], atol=1e-12)


@pytest.mark.parametrize("suffix", [".json", ".toml"])
def test_robot_file_round_trip_keeps_convention_and_tool(tmp_path, suffix):
    path = write_robot_file("franka-panda", tmp_path / f"panda{suffix}")
    text = path.read_text()
    assert "modified" in text and "tool" in text
    back = load_robot_file(path)
    assert back.robot.describe() == ftws.catalog["franka-panda"].robot.describe()
    # A standard arm's file has no convention key (older readers keep reading it).
    std = write_robot_file("pk1996-5dof", tmp_path / f"pk{suffix}")
    assert "convention" not in std.read_text() and "tool" not in std.read_text()


def test_robot_file_bad_convention(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(
        'failures = 1\n[dh]\nconvention = "craig"\nd = [0, 0, 0, 0]\na = [1, 1, 1, 1]\nalpha = [0, 0, 0, 0]\n'
    )
    with pytest.raises(ValueError, match="craig"):
        load_robot_file(path)
