"""Scaling by powers of two (exact) that keeps a kernel inside the dtype's exponent range: of an arm, of a Jacobian.

Two levels, each multiplied back in one place: :func:`unit_robot` rescales an arm whose reach leaves the
range (its factor is multiplied back by the map or measure that asked for it), and :func:`unit_scaled`
divides every Jacobian of m >= 3 rows by the power of two of its largest entry before its kernel runs
(multiplied back by ``ftws.kernel.measures.columns``, the one place, for every caller).
"""

from __future__ import annotations

import functools
import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from ftws.kinematics.robots import has_prismatic, unit_scale


def _largest_power(m: int, measure: str) -> int:
    """The highest power of a length the measure's kernel forms (its squares of minors).

    The m = 2 closed form sums squared 2 x 2 minors (length^4), as the relative
    manipulability sums squared maximal minors; the SVD of the intact singular
    values only squares.  The m >= 3 kernels run on each Jacobian scaled to unit
    entries (:func:`unit_scaled`), so the m >= 4 bound is that of an SVD; the m = 3
    bound stays that of its minors (length^6), conservative, so that the same arms
    as ever run rescaled (no result changes).
    """
    if measure == "rho" or (measure in ("sigmas", "k") and m <= 3):
        return 2 * m
    return 2


def _safe_exponent(dtype, m: int, measure: str) -> int:
    """|log2 reach| up to which the kernel of ``measure`` runs on the arm as given, in ``dtype``.

    Half the exponent range is left for the values' own spread (small
    sigmas near singularities are squared too), so that
    ``reach ** _largest_power`` takes at most the other half.
    """
    return (np.finfo(dtype).maxexp // 2) // _largest_power(m, measure)


def representable_range(dtype) -> tuple[float, float]:
    """The lengths (reach, largest Jacobian entry) whose sigmas ``dtype`` holds: [tiny / eps, max * eps].

    Inside it a value of that size and its rounding error (eps times it) are normal numbers; outside, a
    float32 result of the exact rescaling would underflow to 0 or overflow to inf.
    """
    info = np.finfo(dtype)
    return float(info.tiny) / float(info.eps), float(info.max) * float(info.eps)


def check_representable(magnitude: float, dtype, what: str) -> None:
    """Refuse a length ``magnitude`` whose sigmas ``dtype`` cannot hold (never a silent 0 or inf).

    Only float32 refuses: float64 rescales exactly by a power of two whatever the size, as far as its own
    range reaches, and float64 is the way out that the message names.
    """
    if np.dtype(dtype) == np.float64 or not magnitude > 0:
        return
    lo, hi = representable_range(dtype)
    if not lo <= magnitude <= hi:
        raise ValueError(
            f"{what} {magnitude:.3g} is outside the {np.dtype(dtype)} range {lo:.3g}..{hi:.3g} of its sigmas "
            "(they would round to 0 or overflow): pass dtype=np.float64 (CLI: --dtype float64), or change the "
            "length unit"
        )


def unit_scaled(jac: Float[Array, "m n *batch"]) -> tuple[Float[Array, "m n *batch"], Int[Array, "*batch"]]:
    """(``jac`` / 2^e, e): each Jacobian divided by the power of two that brings its largest |entry| into
    [1/2, 1) (e = 0 for a zero Jacobian).  Exact, so a kernel's sigmas times 2^e (:func:`power_of_two`)
    are those of ``jac``.

    Shapes: ``jac`` (m, n, *batch) -> the same, and e (*batch), integers.  The m >= 3 kernels form
    squared minors and products of eigenvalues up to length^(2m): on unit entries they stay inside the
    dtype's range whatever the arm's units, also where the Jacobian is far smaller than the reach (a huge
    offset along the joint axes), which :func:`unit_robot` alone cannot see.  A max over unrolled
    entries (elementwise over the batch), so that it fuses into the kinematics stage that computes
    ``jac``: as a stage of its own it made the 7-DOF positional curve twice as slow.
    """
    m, n = jac.shape[:2]
    largest = functools.reduce(jnp.maximum, [jnp.abs(jac[r, c]) for r in range(m) for c in range(n)])
    _, exponent = jnp.frexp(largest)
    return jac * jnp.ldexp(jnp.ones_like(largest), -exponent), exponent


def power_of_two(exponent: Int[Array, "*batch"], dtype) -> Float[Array, "*batch"]:
    """2^``exponent`` in ``dtype``, elementwise: the unit of :func:`unit_scaled`."""
    return jnp.ldexp(jnp.ones(exponent.shape, dtype), exponent)


def unit_robot(robot, measure, dtype):
    """(the robot the kernel runs on, the factor its K and sigmas are multiplied by).

    An arm so small or so large that its kernel would leave ``dtype``'s range
    runs scaled by a power of two (exact, see ``unit_scale``) to the edge of
    the range, no further: its Jacobian can be far smaller than its reach (a
    huge offset along the joint axes), and scaled to unit reach such an arm's
    entries fell below the smallest normal number, which the CPU flushes to
    zero.  Other arms run as given (so no new trace).  Prismatic joints have
    unit, not length, Jacobian columns, so those arms cannot be rescaled:
    outside the range they are refused, as is, in float32, an arm whose sigmas float32 cannot hold
    (:func:`check_representable`; the unitless relative manipulability always runs).
    """
    if measure != "rho":
        check_representable(robot.reach(), dtype, "this arm's reach")
    bound = _safe_exponent(dtype, robot.task_dim, measure)
    exponent = round(math.log2(unit_scale(robot)))
    if abs(exponent) <= bound:
        return robot, 1.0
    scale = math.ldexp(1.0, exponent - bound if exponent > 0 else exponent + bound)
    if has_prismatic(robot):
        lo, hi = math.ldexp(1.0, -bound), math.ldexp(1.0, bound)
        raise ValueError(
            f"this arm's reach {robot.reach():g} is outside the {np.dtype(dtype)} range {lo:.3g}..{hi:.3g} "
            f"of its {measure!r} kernel: pass dtype=np.float64 (CLI: --dtype float64), or change the length unit"
        )
    return robot.scaled(1.0 / scale), (1.0 if measure == "rho" else scale)
