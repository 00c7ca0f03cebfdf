"""The public measures over batches of configurations or of Jacobians: the jitted cores and their numpy entry points."""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ftws.kernel.measures.columns import (
    columns_of,
    reduced_sigma_min_columns,
    reduced_sigmas_and_tip,
    relative_manipulability_single,
)
from ftws.kernel.measures.policy import _host_chunk, _in_chunks, kernel_dtype, precision
from ftws.kernel.measures.scaling import check_representable, unit_robot
from ftws.kernel.measures.traces import structure_only, traced
from ftws.kinematics import forward as kinematics
from ftws.kinematics.batches import in_buckets
from ftws.kinematics.robots import check_failures
from ftws.validation import failure_count, real_array


def _as_q(robot, q, dtype):
    q = real_array("q", q, dtype)
    if q.ndim < 1 or q.shape[-1] != robot.n_joints:
        raise ValueError(
            f"q must have shape (..., {robot.n_joints}) for this {robot.n_joints}-joint arm, got {q.shape}"
        )
    return q


def _as_jac(jac, dtype):
    jac = real_array("jac", jac, dtype)
    if jac.ndim < 2:
        raise ValueError(f"a Jacobian must have shape (..., m, n), got {jac.shape}")
    return jac


def _batch_jac(fn, jac, *args):
    lead = jac.shape[:-2]
    flat = jac.reshape((-1,) + jac.shape[-2:])
    out = jax.vmap(lambda j: fn(j, *args))(flat)
    return out.reshape(lead + out.shape[1:])


@functools.partial(jax.jit, static_argnames=("failures", "measure"))
def _robot_core(robot, q, failures, measure):
    """``q`` (*batch, n) -> (*batch, C(n, k)) for "sigmas" (K callers take the min), "rho"; (*batch, m)."""
    traced(("robot", measure))
    if measure == "sigmas":

        def kernel(flat):
            # Structure of arrays: one (N,) array per joint, so the kinematics and
            # the closed forms are elementwise over configurations.
            sigmas, _ = reduced_sigmas_and_tip(robot, list(flat.T), failures, q.dtype)
            return _stacked(sigmas, flat.shape[:1], q.dtype)

        out = _in_chunks(kernel, q.reshape((-1, q.shape[-1])), _host_chunk(robot.task_dim))
        return out.reshape(q.shape[:-1] + out.shape[1:])
    jac = kinematics.jacobian(robot, q)
    return _jacobian_measure(jac, failures, measure)


@functools.partial(jax.jit, static_argnames=("failures", "measure"))
def _jacobian_core(jac, failures, measure):
    """``jac`` (*batch, m, n) -> (*batch, C(n, k)), or (*batch, m) for "singular_values"."""
    traced(("jacobian", measure))
    return _jacobian_measure(jac, failures, measure)


def _stacked(sigmas, lead, dtype):
    """The C sigmas (each broadcastable to ``lead``) as one array (*lead, C)."""
    n_configs = math.prod(lead)
    sig = [jnp.broadcast_to(jnp.asarray(s, dtype), (n_configs,)) for s in sigmas]
    return jnp.stack(sig, axis=-1).reshape(lead + (len(sig),))


def _core_measure(measure: str) -> str:
    """The jitted cores' measure for a public one: K runs the "sigmas" program and takes the min on the host.

    XLA contracts multiplies and adds differently in different fusions, so a
    min fused into the kernel could differ in the last bit from the min of
    the sigmas the "sigmas" measure returns; the same program for both makes
    K exactly the smallest reported sigma, and compiles once for both.
    """
    return "sigmas" if measure == "k" else measure


def _jacobian_measure(jac, failures, measure):
    """The measure of the Jacobians: "sigmas", "rho" or "singular_values" (K: :func:`_core_measure`)."""
    if measure == "sigmas":

        def kernel(flat):
            cols = columns_of(jnp.moveaxis(flat, 0, -1))
            return _stacked(reduced_sigma_min_columns(cols, failures, jac.dtype), flat.shape[:1], jac.dtype)

        out = _in_chunks(kernel, jac.reshape((-1,) + jac.shape[-2:]), _host_chunk(jac.shape[-2]))
        return out.reshape(jac.shape[:-2] + out.shape[1:])
    if measure == "rho":
        return _batch_jac(relative_manipulability_single, jac, failures)
    if measure == "singular_values":
        return jnp.linalg.svd(jac, compute_uv=False)
    raise AssertionError(measure)


def _check_jac_failures(jac, failures):
    m, n = jac.shape[-2:]
    return failure_count(failures, n, m, f"a {m} x {n} Jacobian")


def _finite_rows(x, event_dims: int):
    """(mask of the configurations whose entries are all finite, x with the others set to 0)."""
    finite = np.all(np.isfinite(x), axis=tuple(range(-event_dims, 0)))
    if finite.all():
        return finite, x
    return finite, np.where(finite.reshape(finite.shape + (1,) * event_dims), x, 0)


def _with_nan_rows(out, finite):
    """NaN in the rows of non-finite input: a wrong q or J is never read as a singularity."""
    if finite.all():
        return out
    out = np.array(out, dtype=np.result_type(out, np.float32))
    out[~finite] = np.nan
    return out


def _robot_measure(robot, q, failures, measure, dtype):
    dtype = kernel_dtype(dtype)
    if measure != "singular_values":  # None is not "no failures": it is a mistake, named as such
        failures = check_failures(robot, failures)
    unit, scale = unit_robot(robot, measure, dtype)
    with precision(dtype):
        q = _as_q(robot, q, dtype)
        finite, q = _finite_rows(q, 1)
        robot = structure_only(unit)
        core = _core_measure(measure)
        out = in_buckets(lambda rows: _robot_core(robot, rows, failures, core), q)
    if measure == "k":
        out = out.min(axis=-1)
    if scale != 1.0:
        out = out * np.asarray(scale, out.dtype)
    return _with_nan_rows(out, finite)


def _jacobian_measure_np(jac, failures, measure, dtype):
    dtype = kernel_dtype(dtype)
    # Read in float64 and scaled there, before the cast to ``dtype``: a float32 cast first turned
    # entries beyond its range into 0 or inf.
    jac = _as_jac(jac, np.float64)
    if measure != "singular_values":
        failures = _check_jac_failures(jac, failures)
    finite, jac = _finite_rows(jac, 2)
    # Each Jacobian scaled by the power of two nearest its largest entry (exact), so that the squared
    # minors of the closed forms stay inside the dtype's range whatever the units.
    largest = np.max(np.abs(jac), axis=(-2, -1), initial=0.0)
    if measure != "rho" and largest.size:
        positive = largest[largest > 0]
        for extreme in (positive.min(), positive.max()) if positive.size else ():
            check_representable(float(extreme), dtype, "a Jacobian whose largest entry is")
    _, exponent = np.frexp(np.where(largest > 0, largest, 1))
    scale = np.ldexp(np.ones_like(largest), exponent - 1)  # entries in [1, 2): 2^exponent can overflow
    with precision(dtype):
        scaled = (jac / scale[..., None, None]).astype(dtype)
        core = _core_measure(measure)
        out = in_buckets(lambda rows: _jacobian_core(rows, failures, core), scaled, event_dims=2)
    if measure == "k":
        out = out.min(axis=-1)
    if measure != "rho":
        out = out * (scale[..., None] if out.ndim > scale.ndim else scale).astype(out.dtype)
    return _with_nan_rows(out, finite)


def reduced_sigmas(robot, q, failures: int = 1, *, dtype=None) -> np.ndarray:
    """^F sigma_m, the smallest singular value of each reduced Jacobian: shape (..., C(n, k)).

    ``robot`` a :class:`ftws.Planar` or :class:`ftws.DH`; ``q`` joint values
    of shape (..., n) (radians; length for prismatic joints), any leading
    batch shape; ``failures`` k, 1 <= k <= n - m (default 1).  Column c is
    the failure set ``failure_sets(n, k)[c]``: the Jacobian with those
    columns removed.  Values in the robot's length unit per radian.
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).

    Example::

        arm = ftws.Planar([1.0, 1.0, 1.0])
        ftws.reduced_sigmas(arm, [[0.0, 1.0, 1.0]], failures=1)  # shape (1, 3)
    """
    return _robot_measure(robot, q, failures, "sigmas", dtype)


def fault_tolerance(robot, q, failures: int = 1, *, dtype=None) -> np.ndarray:
    """K_k = min over the failure sets F of ^F sigma_m: shape (...), one value per configuration.

    The worst-case dexterity of configuration q after any ``failures`` = k
    locked joints (default 1; 1 <= k <= n - m).  ``q`` has shape (..., n),
    radians (length for prismatic joints); the result is in the robot's
    length unit per radian.  The minimum over the columns of
    :func:`reduced_sigmas`.
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).

    Example::

        arm = ftws.Planar([2**0.5, 2**0.5, (2 / 3) ** 0.5])
        q = np.random.default_rng(0).uniform(-np.pi, np.pi, (1000, 3))
        ftws.fault_tolerance(arm, q, failures=1)  # shape (1000,)
    """
    return _robot_measure(robot, q, failures, "k", dtype)


def relative_manipulability(robot, q, failures: int = 1, *, dtype=None) -> np.ndarray:
    """^F rho = sqrt(det(^F J ^F J^T) / det(J J^T)) for each failure set: shape (..., C(n, k)).

    The fraction of the intact arm's manipulability (the volume of its
    velocity ellipsoid) left after the failure F; unitless, in [0, 1].
    ``q`` (..., n), ``failures`` k (default 1), columns in
    :func:`failure_sets` order.
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).
    """
    return _robot_measure(robot, q, failures, "rho", dtype)


def singular_values(robot, q, *, dtype=None) -> np.ndarray:
    """All m singular values of the intact Jacobian J(q), descending: shape (..., m).

    ``q`` (..., n); values in the robot's length unit per radian.
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).
    """
    return _robot_measure(robot, q, None, "singular_values", dtype)


def reduced_sigmas_of(jac, failures: int = 1, *, dtype=None) -> np.ndarray:
    """:func:`reduced_sigmas` of given Jacobians ``jac`` of shape (..., m, n): shape (..., C(n, k)).

    ``failures`` k, 1 <= k <= n - m (default 1); columns in
    :func:`failure_sets` order.  ``jac`` is any array-like (numpy or JAX).
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).
    """
    return _jacobian_measure_np(jac, failures, "sigmas", dtype)


def fault_tolerance_of(jac, failures: int = 1, *, dtype=None) -> np.ndarray:
    """:func:`fault_tolerance` of given Jacobians ``jac`` of shape (..., m, n): shape (...).

    ``failures`` k, 1 <= k <= n - m (default 1).
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).

    Example (the optimal 3R Jacobian: K_1 = 1/sqrt(3))::

        ftws.fault_tolerance_of(ftws.optimal_jacobian_3r(), 1)  # 0.57735 = 1/sqrt(3)
    """
    return _jacobian_measure_np(jac, failures, "k", dtype)


def relative_manipulability_of(jac, failures: int = 1, *, dtype=None) -> np.ndarray:
    """:func:`relative_manipulability` of given Jacobians ``jac`` of shape (..., m, n): shape (..., C(n, k)).

    ``failures`` k, 1 <= k <= n - m (default 1).
    ``dtype``: float32 or float64; default float32, or float64 when JAX's
    x64 mode is on (float64 switches x64 on for this call only).
    """
    return _jacobian_measure_np(jac, failures, "rho", dtype)
