"""Properties of the fault-tolerance measures that hold for every Jacobian and every arm (hypothesis).

Only the public API, in float64.  With ^F J the Jacobian J without the
columns of the failure set F, ^F sigma_m its smallest singular value,
K_k = min over |F| = k of ^F sigma_m and ^F rho = sqrt(det(^F J ^F J^T) / det(J J^T)):

* flipping the sign of a column, rotating the task frame (J -> R J) and
  renumbering the joints (with the failure sets renumbered alike) change no
  singular value, so none of the measures;
* K is a length: an arm scaled by s has K scaled by s, while rho, a ratio
  of two determinants of the same degree in s, does not change (nor under
  any invertible change of task coordinates);
* turning joint 1 of a planar arm, or joint 1 of a DH arm (about the base z
  axis), rotates the whole arm, so K and |p| do not depend on theta_1;
* dropping columns can only lower the smallest singular value (Cauchy
  interlacing), so K_{k+1} <= K_k <= sigma_m(J), and rho_F sigma_m(J)
  bounds ^F sigma_m from below;
* the squared rho over all failure sets sum to C(n - m, k) (Binet-Cauchy).

JAX compiles once per shape, so the shapes come from a small fixed set and
hypothesis draws the values (through a seed for the matrices, directly for
signs, permutations and scales).
"""

import itertools
import math

import jax
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ftws

PROPERTY = settings(max_examples=50, deadline=None, database=None)
BATCH = 4  # Jacobians or configurations per example (a fixed shape: one compilation)

# (m, n, k): task rows, joints, failures.
SHAPES = [(2, 4, 1), (2, 4, 2), (3, 5, 1), (3, 5, 2), (6, 8, 1)]
SEEDS = st.integers(0, 2**32 - 1)
MEASURES_OF = {
    "sigmas": ftws.reduced_sigmas_of,
    "k": ftws.fault_tolerance_of,
    "rho": ftws.relative_manipulability_of,
}


def random_jacobians(seed, m, n):
    """(BATCH, m, n) Gaussian entries, columns rescaled over two decades (unequal joints)."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=(BATCH, m, n)) * 10.0 ** rng.uniform(-1, 1, (BATCH, 1, n))


def random_orthogonal(rng, d):
    """Haar-distributed d x d orthogonal matrix: rotations and reflections."""
    q, r = np.linalg.qr(rng.normal(size=(d, d)))
    return q * np.sign(np.diag(r))


def task_rotation(rng, m):
    """A change of task frame: R for a position task, the same R on both 3-row blocks of a full pose."""
    if m == 6:
        r = random_orthogonal(rng, 3)
        return np.block([[r, np.zeros((3, 3))], [np.zeros((3, 3)), r]])
    return random_orthogonal(rng, m)


def assert_same(actual, expected, scale, rtol=1e-10):
    """Equal to rtol, above an absolute floor of 1e-13 scale (round-off of the largest entries)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape, (actual.shape, expected.shape)
    assert np.all(np.isfinite(actual)) and np.all(np.isfinite(expected))
    bound = rtol * np.abs(expected) + 1e-13 * scale
    err = np.abs(actual - expected)
    worst = np.unravel_index(np.argmax(err - bound), err.shape)
    assert np.all(err <= bound), (actual[worst], expected[worst])


def jac_scale(jac, out_ndim):
    """Frobenius norm of each Jacobian (>= sigma_max), shaped to broadcast over a measure's output."""
    norm = np.linalg.norm(jac, axis=(-2, -1))
    return norm.reshape(norm.shape + (1,) * (out_ndim - norm.ndim))


def all_measures_of(jac, k):
    return {name: fn(jac, k) for name, fn in MEASURES_OF.items()}


# ------------------------------------------------ invariance of one Jacobian
@pytest.mark.parametrize("m,n,k", SHAPES)
@PROPERTY
@given(seed=SEEDS, data=st.data())
def test_column_sign_flips_keep_every_measure(m, n, k, seed, data):
    jac = random_jacobians(seed, m, n)
    signs = np.array(data.draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=n, max_size=n), label="signs"))
    before, after = all_measures_of(jac, k), all_measures_of(jac * signs, k)
    for name in MEASURES_OF:
        assert_same(after[name], before[name], jac_scale(jac, before[name].ndim) if name != "rho" else 1.0)


@pytest.mark.parametrize("m,n,k", SHAPES)
@PROPERTY
@given(seed=SEEDS)
def test_rotating_the_task_frame_keeps_every_measure(m, n, k, seed):
    jac = random_jacobians(seed, m, n)
    rotation = task_rotation(np.random.default_rng(seed + 1), m)
    before, after = all_measures_of(jac, k), all_measures_of(rotation @ jac, k)
    for name in MEASURES_OF:
        assert_same(after[name], before[name], jac_scale(jac, before[name].ndim) if name != "rho" else 1.0)


@pytest.mark.parametrize("m,n,k", SHAPES)
@PROPERTY
@given(seed=SEEDS, log_cond=st.floats(0, 2))
def test_any_invertible_change_of_task_coordinates_keeps_rho(m, n, k, seed, log_cond):
    """det(A M A^T) = det(A)^2 det(M): the ratio of determinants forgets A (singular values do not)."""
    rng = np.random.default_rng(seed + 1)
    jac = random_jacobians(seed, m, n)
    stretch = 10.0 ** rng.uniform(-log_cond / 2, log_cond / 2, m)
    transform = random_orthogonal(rng, m) @ np.diag(stretch) @ random_orthogonal(rng, m)
    assert_same(
        ftws.relative_manipulability_of(transform @ jac, k), ftws.relative_manipulability_of(jac, k), 1.0, rtol=1e-8
    )


@pytest.mark.parametrize("m,n,k", SHAPES)
@PROPERTY
@given(seed=SEEDS, data=st.data())
def test_renumbering_the_joints_renumbers_the_failure_sets(m, n, k, seed, data):
    jac = random_jacobians(seed, m, n)
    perm = data.draw(st.permutations(range(n)), label="perm")
    renumbered = jac[..., perm]  # its column j is column perm[j] of jac
    sets = ftws.failure_sets(n, k)
    index_of = {f: i for i, f in enumerate(sets)}
    # Failure set F of the renumbered arm is the set {perm[j] : j in F} of the original one.
    matching = [index_of[tuple(sorted(perm[j] for j in failed))] for failed in sets]
    before, after = all_measures_of(jac, k), all_measures_of(renumbered, k)
    scale = jac_scale(jac, 2)
    assert_same(after["sigmas"], before["sigmas"][..., matching], scale)
    assert_same(after["rho"], before["rho"][..., matching], 1.0)
    assert_same(after["k"], before["k"], scale[..., 0])


# ------------------------------------------------------ inequalities
@pytest.mark.parametrize("m,n", [(2, 4), (3, 5)])
@PROPERTY
@given(seed=SEEDS)
def test_locking_one_more_joint_never_raises_sigma_min(m, n, seed):
    """For F a subset of G, ^G J is ^F J without some columns: ^G sigma_m <= ^F sigma_m (interlacing)."""
    jac = random_jacobians(seed, m, n)
    smallest = np.linalg.svd(jac, compute_uv=False)[:, -1]
    slack = 1e-12 * jac_scale(jac, 1)
    for k in range(1, n - m):
        sig_k, sig_more = ftws.reduced_sigmas_of(jac, k), ftws.reduced_sigmas_of(jac, k + 1)
        index = {f: i for i, f in enumerate(ftws.failure_sets(n, k))}
        for g, bigger in enumerate(ftws.failure_sets(n, k + 1)):
            for smaller in itertools.combinations(bigger, k):
                assert np.all(sig_more[:, g] <= sig_k[:, index[smaller]] + slack)
        assert np.all(ftws.fault_tolerance_of(jac, k + 1) <= ftws.fault_tolerance_of(jac, k) + slack)
        assert np.all(ftws.fault_tolerance_of(jac, k) <= smallest + slack)


@pytest.mark.parametrize("m,n,k", SHAPES)
@PROPERTY
@given(seed=SEEDS)
def test_sigma_min_is_bracketed_by_rho(m, n, k, seed):
    """rho_F sigma_m(J) <= ^F sigma_m <= sigma_m(J).

    The upper bound is interlacing.  The lower: prod_i ^F sigma_i = rho_F prod_i sigma_i(J)
    and ^F sigma_i <= sigma_i(J) for i < m, so ^F sigma_m >= rho_F sigma_m(J).
    """
    jac = random_jacobians(seed, m, n)
    smallest = np.linalg.svd(jac, compute_uv=False)[:, -1:]
    sigmas, rho = ftws.reduced_sigmas_of(jac, k), ftws.relative_manipulability_of(jac, k)
    slack = 1e-12 * jac_scale(jac, 2)
    assert np.all(rho * smallest <= sigmas * (1 + 1e-9) + slack)
    assert np.all(sigmas <= smallest + slack)
    assert np.all((rho >= 0) & (rho <= 1 + 1e-12))


@pytest.mark.parametrize("m,n,k", SHAPES)
@PROPERTY
@given(seed=SEEDS)
def test_squared_rho_sums_to_a_binomial_whatever_the_geometry(m, n, k, seed):
    """Binet-Cauchy: each m-column minor survives the C(n - m, k) failure sets that miss it."""
    rho = ftws.relative_manipulability_of(random_jacobians(seed, m, n), k)
    assert_same(np.sum(rho**2, axis=-1), np.full(BATCH, math.comb(n - m, k)), 1.0, rtol=1e-9)


# ------------------------------------------------------------ arms
# The kinematics are jitted here only to keep the examples fast (they run op by op otherwise).
position = jax.jit(ftws.position)
jacobian = jax.jit(ftws.jacobian)


def random_planar(rng, n=4):
    return ftws.Planar(rng.uniform(0.1, 2.0, n))


def random_dh(rng, n=5, task="position"):
    """Revolute joints, so that the arm scales with (a, d) and joint 1 turns about the base z axis."""
    return ftws.DH(
        d=rng.uniform(-1, 1, n),
        a=rng.uniform(0, 1.5, n),
        alpha=rng.uniform(-np.pi, np.pi, n),
        offset=rng.uniform(-np.pi, np.pi, n),
        task=task,
        length_scale=0.7 if task == "full" else None,
    )


def random_dh_full(rng):
    return random_dh(rng, 7, "full")


def scaled(robot, s):
    if isinstance(robot, ftws.Planar):
        return ftws.Planar(s * robot.lengths)
    return ftws.DH(d=s * robot.d, a=s * robot.a, alpha=robot.alpha, offset=robot.offset)


ARMS = [("planar4", random_planar), ("dh5", random_dh)]


@pytest.mark.parametrize("name,make", ARMS)
@PROPERTY
@given(seed=SEEDS, decades=st.floats(-8, 8))
def test_k_is_a_length(name, make, seed, decades):
    rng = np.random.default_rng(seed)
    robot, s = make(rng), 10.0**decades
    q = rng.uniform(-np.pi, np.pi, (BATCH, robot.n_joints))
    big = scaled(robot, s)
    scale = s * robot.reach()
    assert_same(position(big, q), s * np.asarray(position(robot, q)), scale)
    for k in (1, 2):
        assert_same(ftws.fault_tolerance(big, q, k), s * ftws.fault_tolerance(robot, q, k), scale)
        assert_same(ftws.reduced_sigmas(big, q, k), s * ftws.reduced_sigmas(robot, q, k), scale)
        rho = ftws.relative_manipulability(robot, q, k)
        assert_same(ftws.relative_manipulability(big, q, k), rho, 1.0, rtol=1e-9)


def rotation_about_z(angle, dim):
    c, s = np.cos(angle), np.sin(angle)
    r = np.array([[c, -s], [s, c]])
    return r if dim == 2 else np.block([[r, np.zeros((2, 1))], [np.zeros((1, 2)), np.ones((1, 1))]])


@pytest.mark.parametrize("name,make", ARMS)
@PROPERTY
@given(seed=SEEDS, turn=st.floats(-10, 10))
def test_turning_joint_1_turns_the_whole_arm(name, make, seed, turn):
    rng = np.random.default_rng(seed)
    robot = make(rng)
    q = rng.uniform(-np.pi, np.pi, (BATCH, robot.n_joints))
    turned = q.copy()
    turned[:, 0] += turn
    rotation = rotation_about_z(turn, robot.task_dim)
    scale = robot.reach()
    # The kinematics: p and every column of J rotate about the base z axis ...
    p, p_turned = np.asarray(position(robot, q)), np.asarray(position(robot, turned))
    assert_same(p_turned, p @ rotation.T, scale)
    assert_same(jacobian(robot, turned), rotation @ np.asarray(jacobian(robot, q)), scale)
    # ... so |p| and the measures do not depend on theta_1.
    assert_same(np.linalg.norm(p_turned, axis=-1), np.linalg.norm(p, axis=-1), scale)
    for k in (1, 2):
        assert_same(ftws.fault_tolerance(robot, turned, k), ftws.fault_tolerance(robot, q, k), scale)
        assert_same(ftws.reduced_sigmas(robot, turned, k), ftws.reduced_sigmas(robot, q, k), scale)
        rho = ftws.relative_manipulability(robot, q, k)
        assert_same(ftws.relative_manipulability(robot, turned, k), rho, 1.0, rtol=1e-9)


@PROPERTY
@given(seed=SEEDS, turn=st.floats(-10, 10))
def test_k_of_a_full_pose_arm_does_not_depend_on_joint_1(seed, turn):
    """Turning the whole arm turns both halves of the pose (the J -> R J of a full pose)."""
    rng = np.random.default_rng(seed)
    robot = random_dh_full(rng)
    q = rng.uniform(-np.pi, np.pi, (BATCH, robot.n_joints))
    turned = q.copy()
    turned[:, 0] += turn
    scale = robot.reach() + robot.length_scale
    distance = lambda q: np.linalg.norm(position(robot, q), axis=-1)
    assert_same(distance(turned), distance(q), scale)
    assert_same(ftws.fault_tolerance(robot, turned, 1), ftws.fault_tolerance(robot, q, 1), scale)


@pytest.mark.parametrize("name,make", ARMS)
@PROPERTY
@given(seed=SEEDS)
def test_k_of_an_arm_falls_with_each_locked_joint(name, make, seed):
    rng = np.random.default_rng(seed)
    robot = make(rng)
    q = rng.uniform(-np.pi, np.pi, (BATCH, robot.n_joints))
    slack = 1e-12 * robot.reach()
    k1, k2 = ftws.fault_tolerance(robot, q, 1), ftws.fault_tolerance(robot, q, 2)
    sigma_m = ftws.singular_values(robot, q)[:, -1]
    assert np.all(k2 <= k1 + slack) and np.all(k1 <= sigma_m + slack)
    assert_same(sigma_m, np.linalg.svd(np.asarray(jacobian(robot, q)), compute_uv=False)[:, -1], robot.reach())
