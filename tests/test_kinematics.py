"""Forward kinematics and Jacobians: closed forms, finite differences, invariances, validation."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_close, numpy_planar_jacobian

import ftws
from ftws.kinematics import forward as _kinematics

RNG = np.random.default_rng(7)


def dh_arms():
    n = 7
    return [
        ftws.DH(
            d=RNG.uniform(-1, 1, n), a=RNG.uniform(0, 1, n), alpha=RNG.uniform(-3, 3, n), offset=RNG.uniform(-3, 3, n)
        ),
        ftws.DH(
            d=RNG.uniform(-1, 1, n),
            a=RNG.uniform(0, 1, n),
            alpha=RNG.uniform(-3, 3, n),
            prismatic=(False, True, False, False, True, False, False),
            prismatic_range=(-0.5, 0.5),
        ),
        ftws.DH(
            d=RNG.uniform(-1, 1, n),
            a=RNG.uniform(0, 1, n),
            alpha=RNG.uniform(-3, 3, n),
            task="full",
            length_scale=0.5,
            prismatic=(False, False, True, False, False, False, False),
            prismatic_range=(0, 1),
        ),
    ]


def test_planar_jacobian_is_the_spec_formula():
    lengths = [0.7, 1.3, 0.4, 1.1]
    q = RNG.uniform(-np.pi, np.pi, (50, 4))
    assert_close(ftws.jacobian(ftws.Planar(lengths), q), numpy_planar_jacobian(lengths, q), rtol=1e-12, atol=1e-14)


def test_planar_pose_adds_a_row_of_length_scale():
    q = RNG.uniform(-np.pi, np.pi, (10, 3))
    jac = np.asarray(ftws.jacobian(ftws.Planar([1, 2, 3], task="pose", length_scale=0.25), q))
    assert_close(jac[:, 2], np.full((10, 3), 0.25), rtol=0)
    assert_close(jac[:, :2], numpy_planar_jacobian([1, 2, 3], q), rtol=1e-12, atol=1e-14)


def test_planar_arm_equals_its_dh_table():
    """A planar nR arm is the DH arm with d = alpha = 0 and a = link lengths."""
    lengths = [0.5, 1.0, 0.75, 0.25]
    q = RNG.uniform(-np.pi, np.pi, (20, 4))
    planar, dh = ftws.Planar(lengths), ftws.DH(d=[0] * 4, a=lengths, alpha=[0] * 4)
    assert_close(np.asarray(ftws.position(dh, q))[:, :2], ftws.position(planar, q), rtol=1e-12, atol=1e-14)
    assert_close(np.asarray(ftws.jacobian(dh, q))[:, :2], ftws.jacobian(planar, q), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("robot", [ftws.Planar([1.0, 0.5, 0.8])] + dh_arms(), ids=lambda r: repr(r))
def test_linear_jacobian_matches_finite_differences(robot):
    q = RNG.uniform(-np.pi, np.pi, (8, robot.n_joints))
    jac = np.asarray(ftws.jacobian(robot, q))
    h = 1e-6
    for j in range(robot.n_joints):
        dq = np.zeros(robot.n_joints)
        dq[j] = h
        fd = (np.asarray(ftws.position(robot, q + dq)) - np.asarray(ftws.position(robot, q - dq))) / (2 * h)
        dim = fd.shape[-1]
        assert_close(jac[:, :dim, j], fd, rtol=1e-7, atol=1e-8)


def _rotation(robot, q):
    """The end-effector rotation, composed from the link transforms in numpy."""
    rot = np.eye(3)
    prismatic = np.asarray(robot.prismatic)
    theta = np.where(prismatic, robot.offset, q + robot.offset)
    for t, al in zip(theta, robot.alpha):
        rz = np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])
        rx = np.array([[1, 0, 0], [0, math.cos(al), -math.sin(al)], [0, math.sin(al), math.cos(al)]])
        rot = rot @ rz @ rx
    return rot


def test_angular_rows_match_finite_differences_of_rotation():
    """Angular rows = length_scale * omega, with [omega]x = dR/dq_j R^T (from numpy link products)."""
    robot = dh_arms()[2]
    q = RNG.uniform(-np.pi, np.pi, robot.n_joints)
    jac = np.asarray(ftws.jacobian(robot, q))
    h = 1e-6
    for j in range(robot.n_joints):
        dq = np.zeros(robot.n_joints)
        dq[j] = h
        d_rot = (_rotation(robot, q + dq) - _rotation(robot, q - dq)) / (2 * h)
        skew = d_rot @ _rotation(robot, q).T
        omega = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        assert_close(jac[3:, j], robot.length_scale * omega, rtol=1e-6, atol=1e-8)


def test_autodiff_of_position_equals_jacobian():
    robot = dh_arms()[0]
    q = jnp.asarray(RNG.uniform(-np.pi, np.pi, robot.n_joints))
    auto = jax.jacfwd(lambda x: _kinematics.position_single(robot, x))(q)
    assert_close(auto, _kinematics.jacobian_single(robot, q), rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize(
    "robot", [ftws.Planar([1.0, 0.5, 0.8, 0.3])] + dh_arms()[:2] + [dh_arms()[2]], ids=lambda r: repr(r)
)
def test_distance_and_k_do_not_depend_on_the_first_joint(robot):
    """Why grids drop theta_1: it rotates the whole arm about the base axis."""
    if not robot.free_first_joint:
        pytest.skip("first joint is prismatic")
    q = RNG.uniform(-np.pi, np.pi, (20, robot.n_joints))
    turned = q.copy()
    turned[:, 0] += RNG.uniform(-np.pi, np.pi, 20)
    assert_close(ftws.distance(robot, turned), ftws.distance(robot, q), rtol=1e-12)
    k = robot.n_joints - robot.task_dim
    assert_close(
        ftws.reduced_sigmas(robot, turned, failures=k), ftws.reduced_sigmas(robot, q, failures=k), rtol=1e-9, atol=1e-12
    )


def test_joint_positions_end_at_the_end_effector():
    robot = ftws.Planar([1.0, 2.0, 0.5])
    q = RNG.uniform(-np.pi, np.pi, (5, 3))
    joints = np.asarray(ftws.joint_positions(robot, q))
    assert joints.shape == (5, 4, 2)
    assert_close(joints[:, -1], ftws.position(robot, q), rtol=1e-12)
    assert_close(np.linalg.norm(np.diff(joints, axis=1), axis=-1), np.broadcast_to([1.0, 2.0, 0.5], (5, 3)), rtol=1e-12)


# ---------------------------------------------------------- validation
@pytest.mark.parametrize(
    "lengths,match",
    [
        ([1, -0.5, 1], "-0.5"),
        ([1, float("nan")], "nan"),
        ([1, float("inf")], "inf"),
        ([0, 0], "all be zero"),
        ([], "at least one"),
        ([[1, 2]], "one-dimensional"),
    ],
)
def test_planar_rejects_bad_lengths(lengths, match):
    with pytest.raises(ValueError, match=match):
        ftws.Planar(lengths)


def test_planar_rejects_unknown_task():
    with pytest.raises(ValueError, match="'orientation'"):
        ftws.Planar([1, 1, 1], task="orientation")


def test_dh_validation():
    with pytest.raises(ValueError, match="a must have 3 entries"):
        ftws.DH(d=[0, 0, 0], a=[1, 1], alpha=[0, 0, 0])
    with pytest.raises(ValueError, match="length_scale"):
        ftws.DH(d=[0] * 7, a=[1] * 7, alpha=[0] * 7, task="full")
    with pytest.raises(ValueError, match="'pose'"):
        ftws.DH(d=[0] * 7, a=[1] * 7, alpha=[0] * 7, task="pose")
    with pytest.raises(ValueError, match="prismatic_range"):
        ftws.DH(d=[0] * 3, a=[1] * 3, alpha=[0] * 3, prismatic=(False, True, False))
    with pytest.raises(ValueError, match="length_scale must be finite and > 0, got -1"):
        ftws.DH(d=[0] * 7, a=[1] * 7, alpha=[0] * 7, task="full", length_scale=-1)


def test_robots_are_pytrees_with_static_structure():
    arm = ftws.Planar([1.0, 2.0, 3.0], task="pose")
    leaves, treedef = jax.tree_util.tree_flatten(arm)
    assert len(leaves) == 2 and leaves[0].shape == (3,) and leaves[1] == 1.0  # the lengths and length_scale: data
    assert jax.tree_util.tree_unflatten(treedef, leaves).task == "pose"
    dh = dh_arms()[1]
    assert len(jax.tree_util.tree_leaves(dh)) == 4  # d, a, alpha, offset; joint types are structure


@pytest.mark.parametrize("robot", [ftws.Planar([1.0, 0.5, 0.8], task="pose")] + dh_arms(), ids=lambda r: repr(r))
def test_kernels_lower_ahead_of_time_with_robot_arguments(robot):
    """jax.jit(f).lower(robot, q) rebuilds the robot from placeholder leaves; validation must let it."""
    q = RNG.uniform(-1, 1, (5, robot.n_joints))
    compiled = jax.jit(_kinematics.jacobian).lower(robot, q).compile()
    assert_close(compiled(robot, q), _kinematics.jacobian(robot, q), rtol=1e-12)
    abstract = jax.ShapeDtypeStruct(q.shape, q.dtype)
    position = jax.jit(_kinematics.position).lower(robot, abstract).compile()
    assert_close(position(robot, q), _kinematics.position(robot, q), rtol=1e-12)
