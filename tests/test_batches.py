"""Eager calls run in canonical batch sizes (``ftws.kinematics.batches``): a few compiles serve every size.

The measures' cores count their traces (``measures.counting``): batches of 3, 5 and 7 rows, and a (2, 3)
batch, share the 8-row bucket and trace once.  The values are those of an unpadded call of the same
kernel, bit for bit, and match numpy SVD; the kinematics' eager operations see only canonical shapes.
"""

import jax
import numpy as np
import pytest
from helpers import numpy_planar_jacobian, numpy_reduced_sigmas

import ftws
from ftws.kernel import measures
from ftws.kernel.measures import batched
from ftws.kinematics import batches, forward

LENGTHS = [1.0, 0.9, 0.8, 0.7, 0.6, 0.5]
ARM = ftws.Planar(LENGTHS)  # 6 joints, k = 3: a structure that no other test compiles
SHAPES = [(3,), (5,), (7,), (2, 3)]


def configurations(shape, seed=0):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, shape + (ARM.n_joints,))


def unpadded_sigmas(q):
    """The reduced sigmas of q from the jitted core called on q's own shape, as before the buckets."""
    with measures.precision(np.float64):
        return np.asarray(batched._robot_core(measures.structure_only(ARM), q, 3, "sigmas"))


def test_batches_of_one_bucket_trace_the_core_once():
    qs = [configurations(shape, seed) for seed, shape in enumerate(SHAPES)]
    with measures.counting() as traces:
        sigmas = [ftws.reduced_sigmas(ARM, q, 3, dtype=np.float64) for q in qs]
        ks = [ftws.fault_tolerance(ARM, q, 3, dtype=np.float64) for q in qs]
    # Once each, or not at all if this process has run that bucket already; one trace per shape before.
    # K runs the sigmas' program: no trace of its own.
    assert traces[("robot", "sigmas")] <= 1 and len(traces) <= 1, dict(traces)
    for q, sigma, k in zip(qs, sigmas, ks):
        assert sigma.shape == q.shape[:-1] + (20,) and k.shape == q.shape[:-1]
        np.testing.assert_array_equal(sigma, unpadded_sigmas(q))
        np.testing.assert_array_equal(k, sigma.min(axis=-1))
        np.testing.assert_allclose(sigma, numpy_reduced_sigmas(numpy_planar_jacobian(LENGTHS, q), 3), rtol=1e-9)


def test_jacobian_measures_of_one_bucket_trace_once():
    jacs = [numpy_planar_jacobian(LENGTHS, configurations(shape, seed)) for seed, shape in enumerate(SHAPES)]
    with measures.counting() as traces:
        sigmas = [ftws.reduced_sigmas_of(jac, 3, dtype=np.float64) for jac in jacs]
    assert traces[("jacobian", "sigmas")] <= 1, dict(traces)
    for jac, sigma in zip(jacs, sigmas):
        np.testing.assert_allclose(sigma, numpy_reduced_sigmas(jac, 3), rtol=1e-9)


def test_non_finite_rows_are_nan_and_the_others_unchanged():
    q = configurations((5,))
    q[1, 2], q[3, 0] = np.nan, np.inf
    k = ftws.fault_tolerance(ARM, q, 3, dtype=np.float64)
    finite = np.isfinite(q).all(axis=-1)
    assert np.isnan(k[~finite]).all()
    np.testing.assert_array_equal(k[finite], unpadded_sigmas(q[finite]).min(axis=-1))


@pytest.mark.parametrize("shape", [(), (0,), (1,), (2, 0)])
def test_single_and_empty_batches_keep_their_shape(shape):
    q = configurations(shape)
    k = ftws.fault_tolerance(ARM, q, 3, dtype=np.float64)
    assert k.shape == shape
    np.testing.assert_array_equal(k, unpadded_sigmas(q).min(axis=-1))
    jac = ftws.jacobian(ARM, q, dtype=np.float64)
    assert jac.shape == shape + (2, ARM.n_joints)
    np.testing.assert_allclose(jac, numpy_planar_jacobian(LENGTHS, q), rtol=1e-12, atol=1e-15)


def test_kinematics_see_only_canonical_shapes_and_keep_their_values(monkeypatch):
    """Every eager kinematics call reaches the lifted kernel with a bucket's rows; the values are those of
    the kernel on the unpadded batch, bit for bit."""
    unpadded = {name: forward.batched(getattr(forward, f"{name}_single")) for name in ("position", "jacobian")}
    seen = []
    lift = forward.batched

    def recording(single):
        lifted = lift(single)

        def wrapper(robot, q, *args):
            seen.append(q.shape)
            return lifted(robot, q, *args)

        return wrapper

    monkeypatch.setattr(forward, "batched", recording)
    for seed, shape in enumerate(SHAPES):
        q = configurations(shape, seed)
        for name, lifted in unpadded.items():
            for dtype in (np.float32, np.float64, None):
                out = getattr(ftws, name)(ARM, q, dtype=dtype)
                with measures.precision(dtype or np.float32):
                    expected = np.asarray(lifted(ARM, forward.as_joint_values(ARM, q).astype(out.dtype)))
                assert out.dtype == expected.dtype
                np.testing.assert_array_equal(np.asarray(out), expected)
    assert set(seen) == {(8, ARM.n_joints)}, set(seen)


def test_a_batch_above_the_ceiling_runs_in_pieces_of_one_program(monkeypatch):
    monkeypatch.setattr(batches, "MAX_BUCKET", 16)
    q = configurations((41,))
    with measures.counting() as traces:
        k = ftws.fault_tolerance(ARM, q, 3, dtype=np.float64)  # 16 + 16 rows, and 9 padded to 16
    assert traces[("robot", "sigmas")] <= 1 and len(traces) <= 1, dict(traces)
    np.testing.assert_array_equal(k, unpadded_sigmas(q).min(axis=-1))


@pytest.mark.parametrize(
    ("rows", "calls"),
    [(0, [8]), (1, [8]), (8, [8]), (9, [16]), (16, [16]), (17, [16, 8]), (40, [16, 16, 8]), (48, [16, 16, 16])],
)
def test_in_buckets_pads_to_powers_of_two_and_slices_back(monkeypatch, rows, calls):
    monkeypatch.setattr(batches, "MAX_BUCKET", 16)
    x = np.arange(rows * 6, dtype=float).reshape(rows, 2, 3)
    sizes = []

    def row_sums(block):
        sizes.append(block.shape[0])
        return block.sum(axis=-1)

    out = batches.in_buckets(row_sums, x, event_dims=2)
    assert sizes == calls
    np.testing.assert_array_equal(out, x.sum(axis=-1))
    out = batches.in_buckets(lambda block: block.sum(axis=(-2, -1)), x.reshape((1, rows, 2, 3)), event_dims=2)
    np.testing.assert_array_equal(out, x.sum(axis=(-2, -1))[None])


def test_traced_kinematics_run_on_the_traced_shape():
    """Under jit, vmap and jacfwd q is a tracer: no padding, no host loop, and the same values."""
    q = configurations((5,))
    expected = numpy_planar_jacobian(LENGTHS, q)
    np.testing.assert_allclose(jax.jit(lambda x: ftws.jacobian(ARM, x))(q), expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(jax.vmap(lambda x: ftws.jacobian(ARM, x))(q), expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(jax.jacfwd(lambda x: ftws.position(ARM, x))(q[0]), expected[0], rtol=1e-12, atol=1e-15)
