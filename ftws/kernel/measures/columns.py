"""The measures of the Jacobians in column form: the kinematics once, then the kernel of its row count m."""

from __future__ import annotations

import functools
import math

import jax.numpy as jnp

from ftws.kernel import fusion
from ftws.kernel.measures.closed_forms import _sigma_min_m2, _sigma_min_m3
from ftws.kernel.measures.combinatorics import _masked, keep_masks
from ftws.kernel.measures.gram import _sigma_min_gram
from ftws.kernel.measures.minors import _maximal_minors_sq
from ftws.kernel.measures.scaling import power_of_two_unit
from ftws.kinematics import forward as kinematics


def jacobian_columns_once(robot, values, dtype):
    """``(columns, tip position, unit)`` of the kinematics on per-joint ``values``, for m >= 3 computed once.

    Shapes: ``values`` n x (*batch) (a list of n broadcastable arrays) -> columns n x m x (*batch),
    tip d x (*batch), unit (*batch) or None.

    Every closed-form term and every Gram or minor entry reads the columns; without
    :func:`ftws.kernel.fusion.computed_once` XLA recomputes the whole chain inside each reader (measured:
    the 7-DOF full-pose kernel took 1.9x as long).  For m = 2 the recomputation is cheaper than the
    round trip through memory.

    For m = 3 the columns come divided by ``unit``, the power of two of each Jacobian's largest entry
    (exact; None for other m): multiply the sigmas by it.  The closed form sums squared 3 x 3 minors
    (length^6), and the arm's own scaling (:func:`unit_robot`) keeps them in range only where the
    Jacobian is not much smaller than the reach (a huge offset along the joint axes makes it so).  The
    m >= 4 kernel scales inside; for m = 2 the last link's column bounds the Jacobian from below.
    Done here, inside the stage that is computed anyway, it costs nothing measurable; as a stage of its
    own it made the 7-DOF positional curve twice as slow.
    """
    if robot.task_dim == 2:
        cols, p = kinematics.jacobian_columns(robot, values)
        return cols, p, None

    def columns_and_tip(*values):
        cols, p = kinematics.jacobian_columns(robot, list(values))
        jac = kinematics.stack_columns(cols, dtype)
        tip = tuple(jnp.asarray(x, dtype) for x in p)
        if robot.task_dim != 3:
            return jac, tip, ()
        largest = functools.reduce(jnp.maximum, [jnp.abs(jac[r, c]) for r in range(3) for c in range(jac.shape[1])])
        inverse, _ = power_of_two_unit(largest)
        # The loop hands out the largest entry and the unit is made from it after the loop, where XLA
        # fuses it into the sigmas' product: handing out the unit itself made the 7-DOF positional
        # curve 5x slower (2.6 against 0.5 CPU s for 10^6 points), with the same values.
        return jac * inverse, tip, largest

    jac, p, largest = fusion.computed_once(columns_and_tip, *values)
    return columns_of(jac), p, (None if robot.task_dim != 3 else power_of_two_unit(largest)[1])


def columns_of(jac):
    """Column form of a Jacobian array (m, n, *batch)."""
    m, n = jac.shape[:2]
    return [tuple(jac[r, c] for r in range(m)) for c in range(n)]


def reduced_sigma_min_columns(cols, k: int, dtype=None):
    """^F sigma_m for every failure set F of size k, a list of C(n, k) arrays, from column form.

    Shapes: ``cols`` n x m x (*batch) (lists of tuples of arrays) -> C(n, k) x (*batch).

    Every form broadcasts over any batch shape: the closed forms for m = 2, 3,
    the shared Gram eigensystem for m >= 4.
    """
    m, n = len(cols[0]), len(cols)
    if m == 2:
        out = _sigma_min_m2(cols, k)
    else:
        # One batch shape for all entries (a pose row of constants, say), so
        # that the failure-set axis leads every array.
        flat = jnp.broadcast_arrays(*[jnp.asarray(e, dtype) for col in cols for e in col])
        cols = [tuple(flat[m * c : m * c + m]) for c in range(n)]
        out = _sigma_min_m3(cols, k) if m == 3 else _sigma_min_gram(cols, k, dtype)
    assert len(out) == math.comb(n, k), (len(out), n, k)
    return out


def reduced_sigmas_and_tip(robot, values, k: int, dtype):
    """(^F sigma_m for every F of size k, tip position) on per-joint ``values``: kinematics once, then the kernel.

    The one place where the unit of :func:`jacobian_columns_once` is multiplied back (an exact power of
    two per configuration, so min and max commute with it): every kernel that starts from joint values
    calls this, not the two steps.  Shapes: ``values`` n x (*batch) -> C(n, k) x (*batch), tip d x (*batch).
    """
    cols, p, unit = jacobian_columns_once(robot, values, dtype)
    sigmas = reduced_sigma_min_columns(cols, k, dtype)
    return (sigmas if unit is None else [s * unit for s in sigmas]), p


def fault_tolerance_and_tip(robot, values, k: int, dtype):
    """(K_k, tip position) on per-joint ``values``: :func:`reduced_sigmas_and_tip` and the min over the sets."""
    sigmas, p = reduced_sigmas_and_tip(robot, values, k, dtype)
    return functools.reduce(jnp.minimum, sigmas), p


def fault_tolerance_columns(cols, k: int, dtype=None):
    """K_k = min over failure sets, elementwise over the batch: ``cols`` n x m x (*batch) -> (*batch)."""
    return functools.reduce(jnp.minimum, reduced_sigma_min_columns(cols, k, dtype))


def reduced_sigma_min_single(jac, k: int):
    """^F sigma_m for every failure set F of size k: ``jac`` (m, n) -> (C(n, k),)."""
    m, n = jac.shape
    out = jnp.stack([jnp.asarray(s, jac.dtype) for s in reduced_sigma_min_columns(columns_of(jac), k, jac.dtype)])
    assert out.shape == (math.comb(n, k),), out.shape
    return out


def relative_manipulability_single(jac, k: int):
    """^F rho = sqrt(det(^F J ^F J^T) / det(J J^T)) for every F: ``jac`` (m, n) -> (C(n, k),).

    Both determinants are Binet-Cauchy sums of squared maximal minors, so
    they come from one set of minors; NaN where J itself is singular.
    """
    m, n = jac.shape
    minors = _maximal_minors_sq(jac)
    full = jnp.sum(minors)
    reduced = _masked(keep_masks(n, k, m), minors)
    return jnp.sqrt(reduced / full)
