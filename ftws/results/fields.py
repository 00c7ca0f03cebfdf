"""The one reader and writer of result files: the common fields, and a field table per kind of result.

A kind of result lists what it stores in a :class:`Layout`: its ``/inputs``
attributes (:class:`Input`) and its datasets (:class:`Array`), each with the
result attribute it comes from and goes back to.  :func:`write_layout` writes
any result by its layout and :func:`read_layout` reads it back, with the
checks every kind gets:

* every dataset the layout needs is there, with the shape its symbols give
  (``"B"``, ``"n"``, ``"C"``, ...): ``n`` the robot's joints, ``k`` the
  failures, ``C`` = C(n, k) the failure sets, ``m`` the task dimension, the
  kind's own sizes from its inputs (``Layout.sizes``), and any other symbol
  the same wherever it appears; ``"X+1"`` is one more than ``X``, ``"2"`` is 2;
* a stored joint grid has the robot's joint count;
* the inputs agree with the request stored beside them (the cache key): the
  robot (its kinematic description), the failures, the dtype and the kind's
  ``Layout.matches``;
* the kind's own invariants (``Layout.check``).

A failed check is a :class:`ftws.io.hdf5.CorruptResultError`.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from typing import Any

import h5py
import numpy as np

from ftws.io.hdf5 import CorruptResultError, read_attrs, to_json, write_dataset, write_inputs
from ftws.kernel.grid import grid_from_description
from ftws.kinematics.robots import kinematic_description, robot_from_description


def _same(value):
    return value


@dataclasses.dataclass(frozen=True)
class Input:
    """One attribute of ``/inputs``.

    ``value(result)`` is what is written (default: the result's attribute
    ``name``); it is read back into the result's attribute ``field``
    (default ``name``; None: written for readers only, such as
    ``grid_size``) through ``read``.  ``optional``: read as None when absent
    (files written before it existed); ``omit_none``: not written when None.
    """

    name: str
    value: Callable[[Any], Any] | None = None
    field: str | None = ""
    read: Callable[[Any], Any] = _same
    optional: bool = False
    omit_none: bool = False


@dataclasses.dataclass(frozen=True)
class Array:
    """One dataset: ``name``, its one-line ``description`` (a str, or ``description(result)``) and its
    ``shape`` in symbols (module doc).

    ``value(result)`` is what is written (default: the result's attribute
    ``name``), read back into ``field`` (default ``name``; None: written
    for readers only) through ``read``.  ``optional``: written only when
    the value is not None, read as None when absent.  ``units`` becomes the
    dataset's ``units`` attribute; ``scale`` makes it a dimension scale;
    ``dims`` names the scale of each of its axes.
    """

    name: str
    description: str | Callable[[Any], str]
    shape: tuple[str, ...]
    value: Callable[[Any], Any] | None = None
    field: str | None = ""
    read: Callable[[np.ndarray], Any] = _same
    optional: bool = False
    units: str | None = None
    scale: bool = False
    dims: tuple[str, ...] | None = None


@dataclasses.dataclass(frozen=True)
class Layout:
    """The field table of one kind of result.

    ``kind`` (the file's ``kind`` attribute) and ``cls`` (the result type);
    ``inputs`` and ``arrays`` in the order they are written; ``sizes(inputs)``
    the sizes of the kind's shape symbols that its inputs fix; ``matches``
    the inputs that must equal the request's entries of the same name;
    ``check(result, arrays)`` the kind's own invariants; ``extra(result,
    root)`` writes what is derived and not read back (a curve's regions).
    """

    kind: str
    cls: type
    inputs: tuple[Input, ...]
    arrays: tuple[Array, ...]
    sizes: Callable[[dict], dict] = lambda inputs: {}
    matches: tuple[str, ...] = ()
    check: Callable[[Any, dict], None] | None = None
    extra: Callable[[Any, h5py.Group], None] | None = None


# The inputs every kind stores besides the robot (which write_inputs adds).
FAILURES = Input("failures", read=int)
DTYPE = Input("dtype", read=str)
NAME = Input("name")


def _input_value(item: Input, result):
    return item.value(result) if item.value is not None else getattr(result, item.name)


def _array_value(item: Array, result):
    return item.value(result) if item.value is not None else getattr(result, item.name)


def write_layout(result, root: h5py.Group, layout: Layout) -> None:
    """Write ``result``'s inputs and datasets into the open root group of a result file by ``layout``."""
    inputs = {}
    for item in layout.inputs:
        value = _input_value(item, result)
        if value is None and item.omit_none:
            continue
        inputs[item.name] = value
    write_inputs(root, result.robot, inputs)
    scales: dict[str, h5py.Dataset] = {}
    for array in layout.arrays:
        value = _array_value(array, result)
        if value is None and array.optional:
            continue
        description = array.description(result) if callable(array.description) else array.description
        ds = write_dataset(root, array.name, value, description)
        if array.units is not None:
            ds.attrs["units"] = array.units
        if array.scale:
            ds.make_scale(array.name)
            scales[array.name] = ds
        for axis, label in enumerate(array.dims or ()):
            ds.dims[axis].attach_scale(scales[label])
            ds.dims[axis].label = label
    if layout.extra is not None:
        layout.extra(result, root)


def _canonical(value):
    return json.loads(to_json(value))


def check_shape(name: str, shape: tuple[int, ...], spec: tuple[str, ...], sizes: dict) -> None:
    """Raise :class:`CorruptResultError` unless ``shape`` is what ``spec`` gives (binding new symbols in ``sizes``)."""
    if len(shape) != len(spec):
        raise CorruptResultError(
            f"dataset {name!r} has shape {shape}, but a result of this kind stores it as ({', '.join(spec)})"
        )
    for axis, (size, symbol) in enumerate(zip(shape, spec)):
        base, plus = (symbol[:-2], 1) if symbol.endswith("+1") else (symbol, 0)
        if base.isdigit():
            sizes[base] = int(base)
        elif base not in sizes:
            sizes[base] = size - plus
        if size != sizes[base] + plus:
            raise CorruptResultError(
                f"dataset {name!r} has shape {shape}: its axis {axis} ({symbol}) should be {sizes[base] + plus}, "
                f"as the grid, the failure sets and the other arrays give it"
            )


def _check_request(inputs: dict, robot, request: dict | None, layout: Layout) -> None:
    """The inputs read back must be those of the request the file is stored under (its cache key)."""
    if request is None:
        return
    if "robot" in request and _canonical(kinematic_description(robot)) != request["robot"]:
        raise CorruptResultError("inputs.robot is not the robot of the stored request: the file was changed")
    for key in ("failures", "dtype", *layout.matches):
        if key in request or key in inputs:
            stored, wanted = _canonical(inputs.get(key)), request.get(key)
            if stored != wanted:
                raise CorruptResultError(
                    f"inputs.{key} is {stored!r} but the stored request has {wanted!r}: the file was changed"
                )


def read_layout(root: h5py.Group, metadata: dict, layout: Layout):
    """The result stored in the open root group by ``layout``, checked (module doc)."""
    inputs = read_attrs(root["inputs"])
    robot = robot_from_description(inputs["robot"])
    fields: dict[str, Any] = {"robot": robot, "metadata": metadata}
    for item in layout.inputs:
        if item.field is None:
            continue
        if item.name not in inputs and not item.optional:
            raise CorruptResultError(f"inputs.{item.name} is missing")
        raw = inputs.get(item.name)
        fields[item.field or item.name] = None if raw is None and item.optional else item.read(raw)
    n, k = robot.n_joints, int(inputs["failures"])
    sizes = {"n": n, "k": k, "m": robot.task_dim, **layout.sizes(inputs)}
    if 0 <= k <= n:
        sizes["C"] = math.comb(n, k)
    if "grid" in inputs:
        grid = grid_from_description(inputs["grid"])
        if grid.n_joints != n:
            raise CorruptResultError(f"inputs.grid is a grid of {grid.n_joints} joints, but the robot has {n}")
    arrays: dict[str, np.ndarray] = {}
    for array in layout.arrays:
        if array.name not in root:
            if not array.optional:
                raise CorruptResultError(f"dataset {array.name!r} is missing")
            if array.field is not None:
                fields[array.field or array.name] = None
            continue
        values = np.asarray(root[array.name][()])
        check_shape(array.name, values.shape, array.shape, sizes)
        arrays[array.name] = values
        if array.field is not None:
            fields[array.field or array.name] = array.read(values)
    _check_request(inputs, robot, metadata.get("request"), layout)
    result = layout.cls(**fields)
    if layout.check is not None:
        layout.check(result, arrays)
    return result
