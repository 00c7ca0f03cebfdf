"""Refined max-K envelopes against independent computation (Ben-Gharbia et al. 2014; Paredis & Khosla 1996).

Independent references: numpy forward kinematics and SVDs, a much finer
brute-force grid in numpy, finite differences, and the closed-form values
of the 3R designs (Ben-Gharbia et al. 2014, Section V).
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import numpy_reduced_sigmas

import ftws
from ftws.kernel.grid import wrap_angle
from ftws.maps import refine as _refine
from ftws.maps.refine import cells, sqp
from ftws.maps.refine import discovery as _discovery
from ftws.maps.request import grid_for

SQRT_2_3 = math.sqrt(2 / 3)
BINS = 40  # one bin count (one compiled shape) for every curve here


# ------------------------------------------------------------ numpy reference
def planar_fk(lengths, q):
    """End effector (..., 2) and Jacobian (..., 2, n) of a planar arm, numpy."""
    lengths = np.asarray(lengths, float)
    phi = np.cumsum(q, axis=-1)
    links = lengths * np.stack([np.cos(phi), np.sin(phi)], axis=-2)  # (..., 2, n)
    tail = np.cumsum(links[..., ::-1], axis=-1)[..., ::-1]
    jac = np.stack([-tail[..., 1, :], tail[..., 0, :]], axis=-2)
    return links.sum(axis=-1), jac


def numpy_k(jac, k):
    """min over failure sets of the smallest singular value of the reduced Jacobian, by numpy SVD."""
    return numpy_reduced_sigmas(jac, k).min(axis=-1)


def brute_force_curve(lengths, failures, resolution, edges, chunk=1 << 16):
    """Per-bin max of K over a regular grid of theta_2..theta_n (theta_1 = 0), numpy."""
    n = len(lengths)
    axis = -np.pi + 2 * np.pi * np.arange(resolution) / resolution
    best = np.full(len(edges) - 1, -np.inf)
    total = resolution ** (n - 1)
    for start in range(0, total, chunk):
        idx = np.arange(start, min(start + chunk, total))
        digits = np.stack(np.unravel_index(idx, (resolution,) * (n - 1)), axis=-1)
        q = np.concatenate([np.zeros((idx.size, 1)), axis[digits]], axis=1)
        p, jac = planar_fk(lengths, q)
        k = numpy_k(jac, failures)
        b = np.clip(np.floor(np.hypot(p[:, 0], p[:, 1]) / edges[-1] * (len(edges) - 1)).astype(int), 0, len(edges) - 2)
        np.maximum.at(best, b, k)
    return best


THREE_R = [f"bg2014-3r-{i}" for i in range(1, 5)]


@pytest.fixture(scope="module")
def refined_3r():
    return {name: ftws.max_k_curve(name, resolution=48, bins=BINS, refine=True, progress=False) for name in THREE_R}


# -------------------------------------------------- the local model is right
@pytest.mark.parametrize(
    "robot, failures, seed",
    [
        (ftws.Planar([0.7, 1.1, 0.5]), 1, 0),
        (ftws.catalog["bg2014-4r-7"].robot, 2, 1),
        (ftws.Planar([0.7, 1.1, 0.5, 0.9], task="pose", length_scale=0.8), 1, 2),  # m = 3: the cross products
        (ftws.catalog["pk1996-5dof"].robot, 1, 3),
    ],
)
def test_sigma_gradients_match_finite_differences(robot, failures, seed):
    grid = ftws.joint_grid(robot, 4)
    local = jax.jit(_refine.sigmas_and_gradients, static_argnums=(1, 3))
    space = _refine.JointSpace.of(grid)
    rng = np.random.default_rng(seed)
    x = rng.uniform(-np.pi, np.pi, len(grid.joints))
    sig, grad = (np.asarray(a) for a in local(robot, space, x, failures))
    h = 1e-6
    fd = np.stack(
        [
            (
                np.asarray(local(robot, space, x + h * e, failures)[0])
                - np.asarray(local(robot, space, x - h * e, failures)[0])
            )
            / (2 * h)
            for e in np.eye(x.size)
        ],
        axis=1,
    )
    np.testing.assert_allclose(grad, fd, atol=1e-7 * (1 + np.abs(fd).max()))


def test_min_eigenprojector_of_3x3_is_numpys_at_simple_double_and_triple_eigenvalues():
    """The elementwise projector (no LAPACK) against numpy's eigh: the same projector where lambda_min is
    simple; where it is double or triple, a projector P = u u^T on a unit vector of its eigenspace
    (G P = lambda P, tr P = 1): an element of the subdifferential of lambda_min."""
    rng = np.random.default_rng(7)
    rot = np.linalg.qr(rng.normal(size=(6, 3, 3)))[0]
    spectra = np.array(
        [[0.2, 1.0, 3.0], [1e-9, 0.5, 2.0], [0.0, 0.0, 4.0], [0.7, 0.7, 2.0], [0.3, 2.0, 2.0], [1.5] * 3]
    )
    gram = np.einsum("cij,cj,ckj->cik", rot, spectra, rot)
    lam = np.linalg.eigvalsh(gram)[:, 0]
    proj = np.asarray(_refine.model._min_eigenprojector(jnp.asarray(gram), jnp.asarray(lam)))
    np.testing.assert_allclose(np.trace(proj, axis1=1, axis2=2), 1.0, rtol=1e-12)
    np.testing.assert_allclose(gram @ proj, lam[:, None, None] * proj, atol=1e-10)
    simple = spectra[:, 1] - spectra[:, 0] > 1e-6
    u = np.linalg.eigh(gram)[1][:, :, 0]
    np.testing.assert_allclose(proj[simple], np.einsum("ci,cj->cij", u, u)[simple], atol=1e-10)


def test_gradient_is_finite_where_a_reduced_jacobian_is_isotropic():
    # Links (1, sqrt 2, 1) at theta_3 = 135 deg: with joint 1 locked, columns 2 and 3
    # are orthogonal with equal norms, a double singular value where sqrt/hypot
    # derivatives are 0/0.
    robot = ftws.Planar([1.0, math.sqrt(2), 1.0])
    q = np.array([0.0, 0.3, 3 * np.pi / 4])
    _, jac = planar_fk(robot.lengths, q)
    reduced = np.linalg.svd(jac[:, 1:], compute_uv=False)
    assert reduced[0] == pytest.approx(reduced[1], rel=1e-12)
    space = _refine.JointSpace.of(ftws.joint_grid(robot, 4))
    sig, grad = (np.asarray(a) for a in _refine.sigmas_and_gradients(robot, space, q[1:], 1))
    assert np.all(np.isfinite(grad))
    np.testing.assert_allclose(sig[0], reduced[1], rtol=1e-12)


# ------------------------------------------------------- branch bookkeeping
def test_branches_keep_distinct_maxima_best_first_and_identify_mirror_images():
    # A planar arm at q and at -q (its mirror image), or at q + 2 pi, has the
    # same K and |p|: one local maximum, not three.
    robot = ftws.Planar([1.0, 1.0, 1.0])
    branches = _discovery.Branches(robot, joints=[1, 2], bins=2, keep=2)
    a, b, c = np.array([0.0, 0.4, -1.0]), np.array([0.0, 1.2, 0.7]), np.array([0.0, 2.0, 0.1])
    q = np.stack([a, -a, a + [0, 2 * np.pi, 0], b, c])
    k = np.array([0.5, 0.5, 0.5, 0.7, 0.1])
    assert branches.merge(np.zeros(5, int), q, k) == 1
    np.testing.assert_array_equal(branches.k[0], [0.7, 0.5])  # c, the third distinct one, does not fit
    np.testing.assert_array_equal(branches.q[0, 0], b)
    assert branches.fresh[0].all() and not np.isfinite(branches.k[1]).any()
    # The same maxima again, within the tolerance: nothing new, nothing raised.
    assert branches.merge(np.zeros(2, int), np.stack([b + 1e-5, a]), np.array([0.7, 0.5])) == 0
    assert not branches.fresh.any()
    # A better maximum 0.05 rad from b (beyond the tolerance) is a new branch and pushes a out.
    d = b + [0, 0, 0.05]
    assert branches.merge(np.array([0]), d[None], np.array([0.9])) == 1
    np.testing.assert_array_equal(branches.k[0], [0.9, 0.7])
    np.testing.assert_array_equal(branches.fresh[0], [True, False])


def test_wrap_angle_maps_into_minus_pi_to_pi():
    angles = np.array([-3 * np.pi, -np.pi, 0.0, np.pi, 2.5 * np.pi, 7.0])
    wrapped = wrap_angle(angles)
    assert np.all((wrapped >= -np.pi) & (wrapped < np.pi))
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(angles), atol=1e-12)


# ------------------------------------------------- reported values are exact
@pytest.mark.parametrize("name", THREE_R)
def test_reported_k_is_k_at_the_reported_configuration(refined_3r, name):
    curve = refined_3r[name]
    assert curve.metadata["refined"] is True and curve.metadata["request"]["refine"] is True
    assert np.all(np.isfinite(curve.max_k))
    p, jac = planar_fk(curve.robot.lengths, curve.argmax_q)
    np.testing.assert_allclose(curve.max_k, numpy_k(jac, 1), rtol=1e-10, atol=1e-13)
    dist = np.hypot(p[:, 0], p[:, 1])
    np.testing.assert_allclose(curve.argmax_distance, dist, rtol=1e-12, atol=1e-13)
    slack = 1e-9 * curve.bin_edges[-1]
    assert np.all(dist >= curve.bin_edges[:-1] - slack) and np.all(dist <= curve.bin_edges[1:] + slack)


@pytest.mark.parametrize("name", THREE_R)
def test_refined_is_not_below_the_grid_nor_a_much_finer_brute_force_grid(refined_3r, name):
    curve = refined_3r[name]
    grid_only = ftws.max_k_curve(name, resolution=48, bins=BINS, progress=False)
    seen = np.isfinite(grid_only.max_k)
    assert np.all(curve.max_k[seen] >= grid_only.max_k[seen])
    fine = brute_force_curve(curve.robot.lengths, 1, 720, curve.bin_edges)  # 0.5 degree steps
    hit = np.isfinite(fine)
    assert np.all(curve.max_k[hit] >= fine[hit] - 1e-12)


# --------------------------------------------------------- Ben-Gharbia et al. 2014, Section V values
def test_three_short_links_peak_at_one_over_sqrt3_at_the_design_distance(refined_3r):
    curve = refined_3r["bg2014-3r-1"]
    peak = int(np.nanargmax(curve.max_k))
    assert curve.max_k[peak] == pytest.approx(1 / math.sqrt(3), abs=1e-10)
    assert curve.argmax_distance[peak] == pytest.approx(SQRT_2_3, abs=1e-6)
    # Isotropy bound (Ben-Gharbia et al. 2014): no configuration anywhere beats 1/sqrt(3).
    assert np.all(curve.max_k <= 1 / math.sqrt(3) + 1e-12)


def test_long_long_short_design_beats_the_optimum_at_the_design_distance(refined_3r):
    entry = ftws.catalog["bg2014-3r-4"]
    assert sorted(np.round(entry.robot.lengths, 9)) == sorted(np.round([math.sqrt(2)] * 2 + [SQRT_2_3], 9))
    k, q = _refine.max_k_at(refined_3r["bg2014-3r-4"], [SQRT_2_3])
    p, jac = planar_fk(entry.robot.lengths, q)
    assert np.hypot(*p[0]) == pytest.approx(SQRT_2_3, abs=1e-12)
    assert numpy_k(jac, 1)[0] == pytest.approx(k[0], rel=1e-10)
    assert k[0] > 1 / math.sqrt(3) + 1e-3


def test_max_k_at_pins_the_distance_and_never_beats_its_bin(refined_3r):
    curve = refined_3r["bg2014-3r-2"]
    d = np.linspace(0.1, curve.bin_edges[-1] - 0.1, 7)
    k, q = _refine.max_k_at(curve, d)
    p, jac = planar_fk(curve.robot.lengths, q)
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1]), d, atol=1e-12)
    np.testing.assert_allclose(numpy_k(jac, 1), k, rtol=1e-10)
    home = np.searchsorted(curve.bin_edges, d, side="right") - 1
    assert np.all(k <= curve.max_k[home] + 1e-12)
    with pytest.raises(ValueError, match="within"):
        _refine.max_k_at(curve, [-0.1])


# -------------------------------------------------------- grid independence
# The 4R arms refine a 256^3 grid (16.8 million configurations): the slow set.
@pytest.mark.parametrize(
    "name", THREE_R + [pytest.param(n, marks=pytest.mark.slow) for n in ("bg2014-4r-1", "bg2014-4r-2")]
)
def test_resolutions_48_and_256_agree(refined_3r, name):
    coarse = (
        refined_3r[name]
        if name in refined_3r
        else ftws.max_k_curve(name, resolution=48, bins=BINS, refine=True, progress=False)
    )
    fine = ftws.max_k_curve(name, resolution=256, bins=BINS, refine=True, progress=False)
    np.testing.assert_allclose(coarse.max_k, fine.max_k, atol=1e-6, rtol=0)


def test_refinement_fills_bins_the_grid_misses():
    # 12 x 12 grid points over 40 bins: most bins are empty before refinement.
    grid_only = ftws.max_k_curve("bg2014-3r-3", resolution=12, bins=BINS, progress=False)
    assert np.isnan(grid_only.max_k).sum() > 5
    curve = ftws.max_k_curve("bg2014-3r-3", resolution=12, bins=BINS, refine=True, progress=False)
    assert np.all(np.isfinite(curve.max_k))
    assert curve.metadata["refine_filled_bins"] == np.isnan(grid_only.max_k).sum()
    _, jac = planar_fk(curve.robot.lengths, curve.argmax_q)
    np.testing.assert_allclose(curve.max_k, numpy_k(jac, 1), rtol=1e-10, atol=1e-13)


def test_refining_no_starts_gives_empty_results_for_curves_and_cells():
    """Nothing to refine (every bin empty) returns empty arrays of the right shapes, not numpy's
    "need at least one array to concatenate", for the distance bins and for map cells alike."""
    robot = ftws.Planar([1.0, 0.8, 0.5])
    grid = grid_for(robot, 8)
    q, k, dist = sqp.maximize_k(robot, 1, np.zeros((0, 3)), np.zeros(0), np.zeros(0), grid=grid)
    assert q.shape == (0, 3) and k.shape == (0,) and dist.shape == (0,)
    arm = ftws.catalog["pk1996-5dof"].robot
    q, k, tip = cells.maximize_in_boxes(
        arm, 1, np.zeros((0, 5)), np.zeros((0, 2)), np.zeros((0, 2)), grid=grid_for(arm, 4), coordinates="rho2_z"
    )
    assert q.shape == (0, 5) and k.shape == (0,) and tip.shape == (0, 2)


def test_the_queue_gives_each_start_the_result_of_its_own_sqp_loop():
    """The queued SQP (lanes that take the next start when theirs stops) against the plain loop, one
    while loop per start: the same x, K and |p|^2 for every start, whatever lane or queue position ran it,
    and the queue's padding never runs (only ``count`` starts are real)."""

    from ftws.kernel import measures
    from ftws.maps.refine.model import JointSpace

    robot = ftws.Planar([1.0, 0.8, 0.5])
    grid = grid_for(robot, 8)
    rng = np.random.default_rng(11)
    count, size, lanes = 9, 12, 4  # more starts than lanes, so lanes are refilled
    x0 = rng.uniform(-np.pi, np.pi, (size, 2))
    lo = rng.uniform(0.2, 1.8, size)
    hi = lo + rng.choice([0.0, 0.05], size)  # pinned and interval bins alike
    space = JointSpace.of(grid)
    with measures.precision(np.float64):
        scale = jnp.asarray(float(robot.reach()))

        def parts(a, b):
            interval = sqp.DistanceInterval(robot, space, a, b, scale)
            return sqp.sqp_parts(robot, interval, scale, grid=space, failures=1, iterations=sqp.ITERATIONS)

        args = (jnp.asarray(x0), jnp.asarray(lo**2), jnp.asarray(hi**2))
        queue = jax.jit(lambda *a: sqp.queued(parts, *a, jnp.int32(count), lanes))(*args)
        single = jax.jit(
            jax.vmap(lambda x, a, b: sqp.maximize_single(robot, x, a, b, scale, grid=space, failures=1, iterations=60))
        )(*args)
    x, k, c, inside = (np.asarray(a) for a in queue)
    np.testing.assert_allclose(x[:count], np.asarray(single[0])[:count], rtol=0, atol=1e-12)
    np.testing.assert_allclose(k[:count], np.asarray(single[1])[:count], rtol=1e-12)
    np.testing.assert_allclose(c[:count, 0], np.asarray(single[2])[:count], rtol=1e-12)
    assert np.array_equal(inside[:count], np.asarray(single[3])[:count]) and inside[:count].any()
    assert not inside[count:].any() and np.all(x[count:] == 0)  # the padding: never loaded
    # Independent check of what the loop reports: |p|^2 and K at x by numpy.
    q = np.concatenate([np.zeros((count, 1)), x[:count]], axis=1)
    p, jac = planar_fk(robot.lengths, q)
    np.testing.assert_allclose(c[:count, 0], np.sum(p * p, axis=-1), rtol=1e-12)
    found = inside[:count]
    np.testing.assert_allclose(k[:count][found], numpy_k(jac[found], 1), rtol=1e-10)


def test_the_sqp_program_evaluates_the_sigma_kernel_in_one_place(monkeypatch):
    """The optimizer's program holds the sigma kernel once (its compile time grows with every copy): tracing
    the queue of SQP runs calls the kernel once, though each step needs it at the gradients' stencil, the
    correction's point, the trial points and a new start's point."""
    import jax.numpy as jnp

    from ftws.kernel import measures
    from ftws.maps.refine.model import JointSpace

    calls = []
    kernel = measures.reduced_sigma_min_single
    monkeypatch.setattr(measures, "reduced_sigma_min_single", lambda *a: calls.append(a) or kernel(*a))
    robot = ftws.Planar([1.0, 0.8, 0.5])
    space = JointSpace.of(grid_for(robot, 8))
    with measures.precision(np.float64):
        scale = jnp.asarray(float(robot.reach()))

        def parts(a, b):
            interval = sqp.DistanceInterval(robot, space, a, b, scale)
            return sqp.sqp_parts(robot, interval, scale, grid=space, failures=1, iterations=sqp.ITERATIONS)

        bounds = jnp.ones(6)
        jax.make_jaxpr(lambda x0: sqp.queued(parts, x0, bounds, bounds, jnp.int32(6), 4))(jnp.zeros((6, 2)))
    assert len(calls) == 1
