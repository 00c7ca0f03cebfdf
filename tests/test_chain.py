"""ftws.Chain against 4 x 4 transforms multiplied out with scipy's rotations, finite differences, and DH arms."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import ftws
from ftws.kinematics import forward
from ftws.kinematics.chain import chain_from_dh
from ftws.kinematics.robots import kinematic_description, robot_from_description

RNG = np.random.default_rng(11)


# ------------------------------------------------ the definition, in numpy
def origin(xyz, rpy):
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()  # extrinsic x, y, z: Rz(yaw) Ry(pitch) Rx(roll)
    out[:3, 3] = xyz
    return out


def motion(kind, axis, value):
    out = np.eye(4)
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    if kind == "prismatic":
        out[:3, 3] = value * axis
    elif kind != "fixed":
        out[:3, :3] = Rotation.from_rotvec(value * axis).as_matrix()
    return out


def as4(frame):
    if frame is None:
        return np.eye(4)
    frame = np.asarray(frame, float)
    if frame.shape == (3,):
        return origin(frame, (0, 0, 0))
    if frame.shape == (6,):
        return origin(frame[:3], frame[3:])
    return frame


def reference_pose(rows, q, base=None, tool=None):
    """End-effector pose of URDF-style rows (xyz, rpy, axis, kind); fixed rows take no joint value."""
    total = as4(base)
    values = iter(q)
    for xyz, rpy, axis, kind in rows:
        total = total @ origin(xyz, rpy) @ motion(kind, axis, 0.0 if kind == "fixed" else next(values))
    return total @ as4(tool)


def random_rows(n, kinds=None):
    kinds = kinds or ["revolute"] * n
    rows = []
    for kind in kinds:
        axis = RNG.normal(size=3) if RNG.random() < 0.5 else np.eye(3)[RNG.integers(3)] * RNG.choice([-1, 1])
        rows.append((RNG.uniform(-0.4, 0.4, 3), RNG.uniform(-math.pi, math.pi, 3), axis, kind))
    return rows


def chain_of(rows, **kw):
    limits = [((-0.3, 0.5) if kind == "prismatic" else None) for *_, kind in rows]
    return ftws.Chain(
        xyz=[r[0] for r in rows],
        rpy=[r[1] for r in rows],
        axis=[r[2] for r in rows],
        joint_types=tuple(r[3] for r in rows),
        limits=limits,
        **kw,
    )


BASE = (0.1, -0.2, 0.3, 0.4, -0.5, 0.6)
TOOL = (0.05, 0.02, 0.12, -0.3, 0.2, 0.1)
KINDS = ["revolute", "prismatic", "continuous", "revolute", "prismatic", "revolute"]


# ------------------------------------------------------------ kinematics
def test_pose_and_joint_positions_match_the_transform_product():
    rows = random_rows(6, KINDS)
    arm = chain_of(rows, base=BASE, tool=TOOL)
    for q in RNG.uniform(-2, 2, (10, 6)):
        want = reference_pose(rows, q, BASE, TOOL)
        got = np.asarray(jax.jit(forward.chain_pose_single)(arm, jnp.asarray(q)))
        np.testing.assert_allclose(got, want, atol=1e-12)
        np.testing.assert_allclose(ftws.position(arm, q), want[:3, 3], atol=1e-12)
        # Joint i's origin: the product up to its fixed transform, before its own motion.
        points = np.asarray(ftws.joint_positions(arm, q))
        for i in range(6):
            np.testing.assert_allclose(points[i], reference_pose(rows[:i], q[:i], BASE, rows[i][0])[:3, 3], atol=1e-12)
        np.testing.assert_allclose(points[-1], want[:3, 3], atol=1e-12)


@pytest.mark.parametrize("task", ["position", "full"])
def test_jacobian_matches_finite_differences(task):
    rows = random_rows(6, KINDS)
    scale = 0.7
    arm = chain_of(rows, base=BASE, tool=TOOL, task=task, length_scale=scale if task == "full" else None)
    h = 1e-6
    for q in RNG.uniform(-2, 2, (5, 6)):
        jac = np.asarray(ftws.jacobian(arm, q))
        assert jac.shape == (arm.task_dim, 6)
        for j in range(6):
            step = np.zeros(6)
            step[j] = h
            plus, minus = reference_pose(rows, q + step, BASE, TOOL), reference_pose(rows, q - step, BASE, TOOL)
            np.testing.assert_allclose(jac[:3, j], (plus[:3, 3] - minus[:3, 3]) / (2 * h), atol=1e-8)
            if task == "full":
                # Angular velocity: dR/dq R^T = [w]x.
                rot = reference_pose(rows, q, BASE, TOOL)[:3, :3]
                skew = (plus[:3, :3] - minus[:3, :3]) / (2 * h) @ rot.T
                w = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
                np.testing.assert_allclose(jac[3:, j], scale * w, atol=1e-8)


def test_prismatic_joints_slide_along_their_axis():
    arm = ftws.Chain(
        xyz=[[0, 0, 0.2], [0.1, 0, 0], [0, 0, 0.3]],
        rpy=[[0, 0, 0], [0, math.pi / 2, 0], [0, 0, 0]],
        axis=[[0, 0, 1], [0, 0, 1], [1, 0, 0]],
        joint_types=("prismatic", "prismatic", "revolute"),
        limits=[(0, 1), (-0.5, 0.5), None],
        tool=(0.25, 0, 0),
    )
    q = np.array([0.4, 0.3, 0.0])
    # z up by 0.2 + 0.4, then 0.1 along x; joint 2's z axis is the base x axis (pitch pi/2), 0.3 along it,
    # then 0.3 along the frame's z (world x) and 0.25 along its x (world -z).
    np.testing.assert_allclose(ftws.position(arm, q), [0.1 + 0.3 + 0.3, 0, 0.6 - 0.25], atol=1e-12)
    jac = np.asarray(ftws.jacobian(arm, q))
    np.testing.assert_allclose(jac[:, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(jac[:, 1], [1, 0, 0], atol=1e-12)
    assert arm.prismatic == (True, True, False) and arm.prismatic_range == (-0.5, 1.0)
    assert not arm.free_first_joint
    # Every |p| within the reach bound, over the limits.
    qs = np.column_stack([RNG.uniform(0, 1, 500), RNG.uniform(-0.5, 0.5, 500), RNG.uniform(-3, 3, 500)])
    assert np.max(np.linalg.norm(ftws.position(arm, qs), axis=-1)) <= arm.reach() + 1e-12


def test_fixed_joints_fold_into_the_next_origin_and_the_tool():
    kinds = ["fixed", "revolute", "fixed", "fixed", "prismatic", "revolute", "fixed"]
    rows = random_rows(len(kinds), kinds)
    limits = [None, (-1.0, 1.0), None, None, (-0.3, 0.5), (-2.0, 2.5), None]
    arm = ftws.Chain(
        xyz=[r[0] for r in rows],
        rpy=[r[1] for r in rows],
        axis=[r[2] for r in rows],
        joint_types=tuple(kinds),
        limits=limits,
        base=BASE,
        tool=TOOL,
    )
    assert arm.n_joints == 3 and arm.joint_types == ("revolute", "prismatic", "revolute")
    assert arm.limits == ((-1.0, 1.0), (-0.3, 0.5), (-2.0, 2.5))
    for q in RNG.uniform(-1, 1, (10, 3)):
        want = reference_pose(rows, q, BASE, TOOL)
        np.testing.assert_allclose(np.asarray(forward.chain_pose_single(arm, jnp.asarray(q))), want, atol=1e-12)
    # Folding is done once: the folded chain rebuilt from its fields is the same chain.
    again = robot_from_description(arm.describe())
    assert kinematic_description(again) == kinematic_description(arm)


# ----------------------------------------------------------- DH tables
def _dh_arms():
    panda = ftws.catalog["franka-panda"].robot
    return {
        "panda-modified": panda,
        "pk1996-standard": ftws.catalog["pk1996-5dof"].robot,
        "standard-offset-tool": ftws.DH(
            d=[0.3, 0, 0.1, 0.2], a=[0.1, 0.5, 0.2, 0], alpha=[1.2, -0.4, 0.3, 0.9], offset=[0.1, 0.2, -0.3, 0.4],
            tool=[0.1, 0.2, 0.3],
        ),
        "modified-prismatic-full": ftws.DH(
            d=[0.3, 0, 0.1, 0.2], a=[0.1, 0.5, 0.2, 0.3], alpha=[1.2, -0.4, 0.3, 0.9], offset=[0.1, 0.2, -0.3, 0.4],
            prismatic=[False, True, False, False], prismatic_range=(-0.2, 0.5), convention="modified",
            tool=[0.0, 0.1, 0.2], task="full", length_scale=0.8,
        ),
    }  # fmt: skip


@pytest.mark.parametrize("key", list(_dh_arms()))
def test_chain_from_dh_has_the_dh_arms_positions_and_jacobians(key):
    dh = _dh_arms()[key]
    arm = chain_from_dh(dh)
    assert (arm.n_joints, arm.task_dim, arm.free_first_joint) == (dh.n_joints, dh.task_dim, dh.free_first_joint)
    q = RNG.uniform(-3, 3, (50, dh.n_joints))
    for j in np.flatnonzero(dh.prismatic):
        q[:, j] = RNG.uniform(*dh.prismatic_range, 50)  # |p| <= reach within the ranges only
    np.testing.assert_allclose(ftws.position(arm, q), ftws.position(dh, q), atol=1e-12)
    np.testing.assert_allclose(ftws.jacobian(arm, q), ftws.jacobian(dh, q), atol=1e-12)
    if dh.n_joints > dh.task_dim:
        np.testing.assert_allclose(
            ftws.fault_tolerance(arm, q, 1, dtype=np.float64),
            ftws.fault_tolerance(dh, q, 1, dtype=np.float64),
            atol=1e-12,
        )
    # A bound on |p| either way (tighter for the chain when a tool follows a standard row).
    assert np.max(np.linalg.norm(ftws.position(arm, q), axis=-1)) <= arm.reach() <= dh.reach() + 1e-12


def test_the_panda_chain_keeps_the_limits_and_the_reach():
    dh = ftws.catalog["franka-panda"].robot
    arm = chain_from_dh(dh, name="panda-chain")
    assert arm.limits == dh.limits and math.isclose(arm.reach(), dh.reach(), rel_tol=1e-14)
    assert arm.name == "panda-chain"


# Two 7-joint grid programs (the DH kernel and the chain kernel), compiled for a minute and more; the
# fast set checks the chain's positions, Jacobians and K against the DH arm's at random points above.
@pytest.mark.slow
def test_max_k_curve_of_the_panda_chain_equals_the_dh_arms():
    dh = ftws.catalog["franka-panda"].robot
    arm = chain_from_dh(dh, name="panda-chain")
    assert arm.limits == dh.limits and math.isclose(arm.reach(), dh.reach(), rel_tol=1e-14)
    kw = dict(failures=1, resolution=4, bins=16, dtype=np.float64, progress=False)
    want, got = ftws.max_k_curve(dh, **kw), ftws.max_k_curve(arm, **kw)
    np.testing.assert_array_equal(np.isnan(got.max_k), np.isnan(want.max_k))
    np.testing.assert_allclose(got.max_k, want.max_k, atol=1e-12, equal_nan=True)
    assert got.name == "panda-chain"


# ------------------------------------------------------ model behaviour
def test_describe_round_trip_scaled_and_label():
    rows = random_rows(4, ["revolute", "prismatic", "continuous", "revolute"])
    arm = chain_of(rows, base=BASE, tool=TOOL, task="full", length_scale=0.5, name="demo", notes=("skipped x",))
    back = robot_from_description(arm.describe())
    assert back.describe() == arm.describe() and back.name == "demo" and back.notes == ("skipped x",)
    assert "notes" not in kinematic_description(arm) and "name" not in kinematic_description(arm)
    assert ftws.kinematics.robots.robot_label(arm) == "demo"
    assert ftws.kinematics.robots.robot_label(chain_of(rows)) == "4-joint serial chain"
    q = RNG.uniform(-1, 1, (20, 4))
    big = arm.scaled(2.0)
    scale_q = q * np.array([1, 2, 1, 1])  # a prismatic joint's value is a length
    np.testing.assert_allclose(ftws.position(big, scale_q), 2 * np.asarray(ftws.position(arm, q)), atol=1e-12)
    assert big.limits[1] == (-0.6, 1.0) and big.length_scale == 1.0
    assert "Chain(n=4" in repr(arm)


def test_free_first_joint():
    z = dict(xyz=[[0, 0, 0.3], [0.2, 0, 0]], rpy=[[0, 0, 0.5], [1.0, 0, 0]], axis=[[0, 0, 1], [0, 1, 0]])
    assert ftws.Chain(**z).free_first_joint
    assert ftws.Chain(**{**z, "axis": [[0, 0, -1], [0, 1, 0]]}).free_first_joint  # about -z too
    assert not ftws.Chain(**{**z, "xyz": [[0.1, 0, 0.3], [0.2, 0, 0]]}).free_first_joint  # axis off the origin
    assert not ftws.Chain(**z, base=(0, 0, 0, 0.3, 0, 0)).free_first_joint  # base tilts joint 1
    assert ftws.Chain(**z, base=(0, 0, 1.0, 0, 0, 1.0)).free_first_joint  # a base lift and turn keep it
    # |p| and K are invariant under q_1 when it is free.
    arm = ftws.Chain(**{**z, "xyz": [[0, 0, 0.3], [0.2, 0, 0], [0, 0.3, 0.1], [0.1, 0.1, 0.1]]}
                     | {"rpy": [[0, 0, 0.5], [1.0, 0, 0], [0.3, 0.2, 0.1], [0, 0, 0]],
                        "axis": [[0, 0, 1], [0, 1, 0], [1, 1, 0], [0, 0, 1]]})  # fmt: skip
    q = RNG.uniform(-3, 3, (10, 4))
    turned = q.copy()
    turned[:, 0] += 1.3
    np.testing.assert_allclose(ftws.distance(arm, q), ftws.distance(arm, turned), atol=1e-12)
    np.testing.assert_allclose(ftws.fault_tolerance(arm, q, 1), ftws.fault_tolerance(arm, turned, 1), atol=1e-12)


# ------------------------------------------------------------ bad input
ONE = dict(xyz=[[0, 0, 0.1]], rpy=[[0, 0, 0]], axis=[[0, 0, 1]])


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(xyz=[[0, 0]]), r"xyz must have shape \(n, 3\)"),
        (dict(rpy=[[0, 0, 0], [0, 0, 0]]), "one row per joint"),
        (dict(axis=[[0, 0, 0]]), "axis must be a nonzero vector"),
        (dict(joint_types=("ball",)), "unknown joint type 'ball'"),
        (dict(joint_types=("fixed",)), "no joint that moves"),
        (dict(joint_types=("prismatic",)), "prismatic: it needs limits"),
        (dict(joint_types=("continuous",), limits=[(0, 1)]), "continuous: its limits must be None"),
        (dict(limits=[(1.0, -1.0)]), "lo < hi"),
        (dict(tool=[[1, 0], [0, 1]]), "tool must be a 4 x 4 transform"),
        (dict(base=np.diag([1.0, 2.0, 1.0, 1.0])), "base must be a rigid transform"),
        (dict(task="pose"), "unknown task 'pose'"),
        (dict(task="full"), "pass length_scale"),
        (dict(xyz=[[0, 0, float("nan")]]), "must be finite"),
        (dict(xyz=[[0, 0, 0]]), "reach must be finite and > 0"),
    ],
)
def test_bad_input_is_named(change, match):
    with pytest.raises((ValueError, TypeError), match=match):
        ftws.Chain(**{**ONE, **change})


def test_wrong_joint_count_is_a_value_error():
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 1\)"):
        ftws.position(ftws.Chain(**ONE, tool=(0.1, 0, 0)), np.zeros(2))


@pytest.mark.parametrize("name", ["franka-panda", "kuka-iiwa14"])
def test_pose_of_a_chain_equals_the_pose_of_its_dh_arm(name):
    # ftws.pose builds a DH arm's pose from its elementary transforms, a chain's from its joint frames.
    dh = ftws.catalog[name].robot
    q = np.random.default_rng(3).uniform(-2.0, 2.0, (16, dh.n_joints))
    np.testing.assert_allclose(ftws.pose(chain_from_dh(dh), q), ftws.pose(dh, q), atol=1e-12)
