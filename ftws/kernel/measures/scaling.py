"""Scaling of an arm by a power of two so that its kernel stays inside the dtype's exponent range."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ftws.kinematics.robots import has_prismatic, unit_scale


def _largest_power(m: int, measure: str) -> int:
    """The highest power of a length the measure's kernel forms (its squares of minors).

    The m = 2, 3 closed forms sum squared m x m minors (length^(2m)), as does
    the relative manipulability; the m >= 4 kernel scales each Jacobian to unit
    entries first and the SVD of the intact singular values only squares.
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


def power_of_two_unit(largest):
    """(1 / u, u): u the power of two just above ``largest`` (a Jacobian's largest |entry|, any batch shape).

    Every kernel that scales its Jacobians (the m = 3 closed form at the kinematics stage, the m >= 4
    kernel at its own first stage) divides each by this u, so that its entries lie in [1/2, 1) in
    magnitude, and multiplies the sigmas back by u: exact, since a power of two changes only the
    exponent, and min and max commute with it.  Products of m squared entries (the minors, the
    determinants) then stay inside the dtype's range whatever the arm's length unit.
    """
    _, exponent = jnp.frexp(largest)
    one = jnp.ones_like(largest)
    return jnp.ldexp(one, -exponent), jnp.ldexp(one, exponent)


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
