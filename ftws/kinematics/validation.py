"""The checks every robot model runs on its parameters when it is built (Planar, DH, Chain).

Each raises a ValueError or TypeError that names the parameter and the bad
value.  The models run them only on concrete values (:func:`is_concrete`),
never on what JAX puts in their leaves when it rebuilds them inside a
transformation.
"""

from __future__ import annotations

import math

import jax
import numpy as np


def is_concrete(x) -> bool:
    """Real parameter values, not what JAX puts in the leaves when it rebuilds a pytree.

    Those are tracers, ``object()`` sentinels, and, when a jitted function
    is lowered (``jax.jit(f).lower(robot, ...)``), placeholders that carry
    an abstract value (``ArgInfo``, ``ShapeDtypeStruct``).
    """
    if isinstance(x, jax.core.Tracer):
        return False
    if isinstance(x, jax.Array):
        return True
    return not (
        type(x) is object
        or x is None
        or isinstance(x, jax.ShapeDtypeStruct)
        or hasattr(x, "_aval")
        or hasattr(x, "aval")
    )


def as_vector(name: str, value, n: int | None = None) -> np.ndarray:
    """``value`` as a finite float64 vector (of ``n`` entries, one per joint, when ``n`` is given), or a
    ValueError/TypeError naming the parameter ``name`` and ``value``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a sequence of numbers, got {value!r}") from None
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}: {value!r}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} must have {n} entries (one per joint), got {arr.shape[0]}: {value!r}")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ValueError(f"{name} must be finite, got {arr[bad][0]} at index {int(np.argmax(bad))}")
    return arr


def joint_limits(limits, n: int) -> tuple | None:
    """Joint limits as n entries, each None (no limit) or a (lo, hi) pair of finite floats with lo < hi;
    None when ``limits`` is None or limits no joint."""
    if limits is None:
        return None
    try:
        entries = list(limits)
    except TypeError:
        raise TypeError(f"limits must be one None or (lo, hi) per joint, got {limits!r}") from None
    if len(entries) != n:
        raise ValueError(f"limits must have {n} entries (one per joint), got {len(entries)}: {limits!r}")
    out: list = []
    for j, entry in enumerate(entries):
        if entry is None:
            out.append(None)
            continue
        try:
            lo, hi = (float(v) for v in entry)
        except (TypeError, ValueError):
            raise ValueError(f"limits of joint {j + 1} must be None or (lo, hi), got {entry!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"limits of joint {j + 1} must be finite with lo < hi, got {entry!r}")
        out.append((lo, hi))
    # No limit anywhere is no limits: one description (and cache key) for one arm.
    return None if all(e is None for e in out) else tuple(out)


def describe_limits(limits: tuple) -> list:
    """Joint limits (as :func:`joint_limits` gives them) as plain lists, for a robot's description."""
    return [None if e is None else list(e) for e in limits]


def limits_from_description(limits) -> tuple | None:
    """The inverse of :func:`describe_limits` (None stays None)."""
    return None if limits is None else tuple(None if e is None else tuple(e) for e in limits)


def check_name(name) -> None:
    """A robot's label: a non-empty string, or None for none."""
    if name is not None and (not isinstance(name, str) or not name.strip()):
        raise TypeError(f"name must be a non-empty string or None, got {name!r}")


def check_task(task: str, tasks: tuple[str, ...], model: str) -> None:
    """``task`` is one of the ``tasks`` that the ``model`` ("planar arm", "DH arm", ...) knows."""
    if task not in tasks:
        raise ValueError(f"unknown task {task!r} for a {model}; expected one of {tasks}")


def as_length_scale(length_scale) -> float:
    """A length per radian, which turns a Jacobian's angular rows into lengths: a finite number > 0, as a float."""
    if not (isinstance(length_scale, (int, float, np.floating, np.integer)) and not isinstance(length_scale, bool)):
        raise TypeError(f"length_scale must be a number, got {length_scale!r}")
    if not (math.isfinite(length_scale) and length_scale > 0):
        raise ValueError(f"length_scale must be finite and > 0, got {length_scale!r}")
    return float(length_scale)


def as_spatial_length_scale(task: str, length_scale) -> float | None:
    """A spatial arm's ``length_scale`` (:func:`as_length_scale`), or None for none.

    The full-pose task (``task="full"``) needs one: without it the angular
    rows of the Jacobian are in radians and the linear ones in lengths, and
    its singular values mix the two units.
    """
    if length_scale is None:
        if task == "full":
            raise ValueError("task='full' mixes metres and radians: pass length_scale= (length per radian)")
        return None
    return as_length_scale(length_scale)


def check_reach(robot, values: str) -> None:
    """Refuse an arm whose reach is 0 (no workspace, nothing to bin) or overflows float64; ``values`` says
    which parameters gave it."""
    reach = robot.reach()
    if not (math.isfinite(reach) and reach > 0):
        raise ValueError(
            f"the arm's reach must be finite and > 0, got {reach!r} from {values}"
            + ("" if reach > 0 else ": every link has zero length")
        )


def as_count(name: str, value, minimum: int | None = None) -> int:
    """``value`` as a Python int (at least ``minimum`` when given), or a TypeError/ValueError naming ``name``.

    bool is refused although Python counts it as an int: ``failures=True`` is a mistake, not 1.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be at least {minimum}, got {value}")
    return int(value)
