"""Scaling of an arm by a power of two so that its kernel stays inside the dtype's exponent range."""

from __future__ import annotations

import math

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


def unit_robot(robot, measure, dtype):
    """(the robot the kernel runs on, the factor its K and sigmas are multiplied by).

    An arm so small or so large that its kernel would leave ``dtype``'s range
    runs scaled by a power of two (exact, see ``unit_scale``) to the edge of
    the range, no further: its Jacobian can be far smaller than its reach (a
    huge offset along the joint axes), and scaled to unit reach such an arm's
    entries fell below the smallest normal number, which the CPU flushes to
    zero.  Other arms run as given (so no new trace).  Prismatic joints have
    unit, not length, Jacobian columns, so those arms cannot be rescaled:
    outside the range they are refused.
    """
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
