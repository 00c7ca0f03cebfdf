"""The checks of every input, used by every layer: one integer test, one message per kind of mistake.

Each check raises an :class:`InvalidValue` (a ValueError) or an
:class:`InvalidType` (a TypeError) that names the parameter and the value
given, so that the command line can say the same thing with its own option
names (``--lock-resolution`` for ``lock_resolution``).  This module imports
nothing of ftws: every subpackage may use it.  The robot models run their
checks only on concrete values (:func:`is_concrete`), never on what JAX
puts in their leaves when it rebuilds them inside a transformation.
Library code checks input here, never with ``assert`` (``python -O`` strips
those).
"""

from __future__ import annotations

import math

import jax
import numpy as np


# ------------------------------------------------------------------ errors
class RequestError(Exception):
    """A bad argument.

    ``parameter`` names it, ``value`` is what was passed, ``template`` the
    message with ``{name}`` and ``{value}`` left to fill in (see
    :meth:`message`), ``hint`` advice that only applies to Python callers
    (such as a keyword the command line does not have).
    """

    def __init__(self, parameter: str, value, template: str, hint: str = ""):
        self.parameter, self.value, self.template, self.hint = parameter, value, template, hint
        super().__init__(self.message(parameter, _shown(value)) + hint)

    def message(self, name: str, shown: str) -> str:
        """The message with the parameter called ``name`` and its value written ``shown``."""
        # str.replace, not str.format: the template may hold braces (a robot's repr, a dict).
        return self.template.replace("{name}", name).replace("{value}", shown)


class InvalidValue(RequestError, ValueError):
    """An argument of the right type with a value that cannot be used."""


class InvalidType(RequestError, TypeError):
    """An argument of a type that is not taken."""


def _shown(value) -> str:
    text = repr(value)
    # a huge array or list in a message helps nobody
    return text if len(text) <= 200 else text[:200] + "..."


# ---------------------------------------------------------- the basic tests
def is_integer(value) -> bool:
    """An int or numpy integer; bool (Python's and numpy's) is not one: ``failures=True`` is a mistake, not 1."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def is_real_number(value) -> bool:
    """An int, float or numpy real number (bool and complex are not)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def integer_at_least(name: str, value, minimum: int) -> int:
    """``value`` as an int, if it is an integer >= ``minimum``."""
    template = f"{{name}} must be an integer >= {minimum}, got {{value}}"
    if not is_integer(value):
        raise InvalidType(name, value, template)
    if value < minimum:
        raise InvalidValue(name, value, template)
    return int(value)


def positive_int(name: str, value) -> int:
    """``value`` as an int, if it is an integer >= 1."""
    return integer_at_least(name, value, 1)


def as_count(name: str, value, minimum: int | None = None) -> int:
    """``value`` as a Python int (at least ``minimum`` when given), or an InvalidType/InvalidValue naming ``name``."""
    if minimum is not None:
        return integer_at_least(name, value, minimum)
    if not is_integer(value):
        raise InvalidType(name, value, "{name} must be an integer, got {value}")
    return int(value)


def finite_number(name: str, value, *, above=None, at_least=None, below=None) -> float:
    """``value`` as a float, if it is a finite real number (and > ``above``, >= ``at_least``, < ``below``)."""
    bounds = [f"> {above:g}"] if above is not None else []
    bounds += [f">= {at_least:g}"] if at_least is not None else []
    bounds += [f"< {below:g}"] if below is not None else []
    template = f"{{name}} must be a finite number{' ' + ' and '.join(bounds) if bounds else ''}, got {{value}}"
    if not is_real_number(value):
        raise InvalidType(name, value, template)
    number = float(value)
    if (
        not math.isfinite(number)
        or (above is not None and not number > above)
        or (at_least is not None and not number >= at_least)
        or (below is not None and not number < below)
    ):
        raise InvalidValue(name, value, template)
    return number


def integers(name: str, value, length: int, minimum: int, meaning: str = "") -> tuple[int, ...]:
    """``value`` as a tuple of ``length`` integers >= ``minimum`` (an int counts as one when length is 1)."""
    what = f"{length} integer{'s' if length > 1 else ''} >= {minimum}{' ' + meaning if meaning else ''}"
    template = f"{{name}} must be {what}, got {{value}}"
    try:
        items = (value,) if is_integer(value) and length == 1 else tuple(value)
    except TypeError:
        raise InvalidType(name, value, template) from None
    if len(items) != length or not all(is_integer(v) for v in items) or min(items) < minimum:
        raise InvalidValue(name, value, template)
    return tuple(int(v) for v in items)


def failure_count(failures, n: int, m: int, what: str = "") -> int:
    """The number of failures k (joints that lock) for n joints and an m-dimensional task: 1 <= k <= n - m.

    With more, some reduced Jacobian has fewer columns than rows and loses
    rank m for sure.  ``what`` describes the arm or matrix in the message
    (default: "this n-joint arm with an m-dimensional task").
    """
    what = what or f"this {n}-joint arm with a {m}-dimensional task"
    if not is_integer(failures):
        raise InvalidType("failures", failures, "{name} must be an integer, got {value}")
    if not 1 <= failures <= n - m:
        raise InvalidValue(
            "failures", failures, f"{{name}} must be between 1 and n - m = {n - m} for {what}, got {{value}}"
        )
    return int(failures)


def resolution_per_joint(
    resolution, joints, minimum: int = 1, which: str = "gridded joint", note: str = ""
) -> tuple[int, ...]:
    """A grid's ``resolution``, an integer >= ``minimum`` or one per joint, as one int per joint of ``joints``.

    ``joints``: the 0-based joints the grid runs over (listed 1-based in the
    message); ``which`` names them ("gridded joint", "joint"), ``note`` adds
    why to the message.
    """
    count = len(joints)
    if is_integer(resolution):
        return (integer_at_least("resolution", resolution, minimum),) * count
    try:
        entries = tuple(resolution)
    except TypeError:
        raise InvalidType(
            "resolution", resolution, f"{{name}} must be an integer or one integer per {which}, got {{value}}"
        ) from None
    if len(entries) != count:
        listed = ", ".join(str(j + 1) for j in joints)
        raise InvalidValue(
            "resolution",
            resolution,
            f"{{name}} needs one entry per {which} ({count}, for joints {listed}{note}) or a single integer, "
            "got {value}",
        )
    if not all(is_integer(r) and r >= minimum for r in entries):
        raise InvalidValue("resolution", resolution, f"{{name}} entries must be integers >= {minimum}, got {{value}}")
    return tuple(int(r) for r in entries)


def real_array(name: str, value, dtype=np.float64) -> np.ndarray:
    """``value`` as a numpy array of ``dtype``, if it holds real numbers (bools count as 0 and 1).

    Complex input is an :class:`InvalidType` naming ``name``, not cut to its
    real part (numpy would only warn); so are strings and other objects.
    """
    try:
        kind = np.asarray(value).dtype.kind
    except (TypeError, ValueError):
        kind = "O"
    if kind not in "biuf":
        what = "complex numbers" if kind == "c" else "{value}"
        raise InvalidType(name, value, f"{{name}} must hold real numbers, got {what}")
    return np.asarray(value, dtype=dtype)


# ---------------------------------------------------------------- sizes
# The library refuses a request whose result arrays alone would need more memory than this (the command
# line has a stricter limit of its own, on the result file).
MAX_RESULT_BYTES = 1 << 32


def byte_text(n: float) -> str:
    """A number of bytes for a message: 512 bytes, 3.0 KiB, ..., 1.5 TiB."""
    if n < 1024:
        return f"{n:.0f} bytes"
    for unit in ("KiB", "MiB", "GiB"):
        n /= 1024
        if n < 1024:
            return f"{n:.1f} {unit}"
    return f"{n / 1024:.1f} TiB"


def check_result_size(name: str, value, nbytes: float, limit: float = MAX_RESULT_BYTES) -> None:
    """Refuse, before anything is allocated, a ``value`` of ``name`` whose result would need ``nbytes`` > ``limit``."""
    if nbytes > limit:
        raise InvalidValue(
            name,
            value,
            f"{{name}} {{value}} would need about {byte_text(nbytes)} of memory for the result, more than the "
            f"{byte_text(limit)} allowed; lower {{name}}",
        )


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
    """A length per radian, which turns a Jacobian's angular rows into lengths: a finite number > 0, as a float.

    A robot's ``length_scale`` is a pytree leaf: a tracer (a robot JAX rebuilds inside a transformation) is
    returned as it is, and a 0-d real array (a robot put on a device) is read as its number.
    """
    if length_scale is not None and not is_concrete(length_scale):
        return length_scale
    if isinstance(length_scale, (np.ndarray, jax.Array)) and length_scale.shape == ():
        if np.issubdtype(length_scale.dtype, np.floating) or np.issubdtype(length_scale.dtype, np.integer):
            length_scale = length_scale.item()
    if not is_real_number(length_scale):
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
