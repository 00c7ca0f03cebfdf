"""The one reader and writer of result files: the common fields, and a field table per kind of result.

A kind of result lists what it stores in a :class:`Layout`: its ``/inputs``
attributes (:class:`Input`) and its datasets (:class:`Array`), each with the
result attribute it comes from and goes back to.  :func:`write_layout` writes
any result by its layout and :func:`read_layout` reads it back, with the
checks every kind gets:

* every dataset the layout needs is there, with the shape its symbols give
  (``"B"``, ``"n"``, ``"C"``, ...): ``n`` the robot's joints (a platform's
  struts), ``k`` the
  failures, ``C`` = C(n, k) the failure sets, ``m`` the task dimension, the
  kind's own sizes from its inputs (``Layout.sizes``), and any other symbol
  the same wherever it appears; ``"X+1"`` is one more than ``X``, ``"2"`` is 2;
* a stored joint grid has the robot's joint count (a platform's: the six
  pose coordinates);
* the inputs agree with the request stored beside them (the cache key): the
  robot (its kinematic description; a platform's description), the
  failures, the dtype and the kind's ``Layout.matches``;
* the kind's own invariants (``Layout.check``).

A failed check is a :class:`ftws.io.hdf5.CorruptResultError`.

How the robot itself is stored is the layout's :class:`Machine`:
:data:`SERIAL` for serial arms (``inputs.robot``, a kinematic description),
a platform's own for Gough-Stewart platforms (``inputs.platform``).  A kind
whose datasets are named by the result (a platform map's axes are ``x, y,
z`` or ``roll, pitch, yaw``, by its workspace) gives ``Layout.arrays`` as a
function of the inputs instead of a fixed tuple.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from typing import Any

import h5py
import numpy as np

from ftws.io.hdf5 import CorruptResultError, read_attrs, to_json, write_attrs, write_dataset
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


def index_scale(name: str, description: str, symbol: str, count: Callable[[Any], int], start: int = 0) -> Array:
    """A dimension scale that numbers axis ``symbol``: start, start + 1, ..., ``count(result)`` values,
    written for readers only (the failure sets, the joints, a pose's coordinates)."""
    return Array(
        name,
        description,
        (symbol,),
        value=lambda result: np.arange(start, start + count(result)),
        field=None,
        scale=True,
    )


def _canonical(value):
    return json.loads(to_json(value))


@dataclasses.dataclass(frozen=True)
class Machine:
    """How a kind of result stores its robot (a serial arm, a platform) in ``/inputs``.

    ``field``: the result's attribute holding it; ``attrs(robot)``: the
    ``/inputs`` attributes written first, before the layout's inputs;
    ``read(inputs)``: the robot back from the ``/inputs`` attributes;
    ``sizes(robot)``: the shape symbols it fixes (``n``, ...);
    ``coordinates(robot)``: the dimension of a grid stored in ``inputs.grid``;
    ``description``: the name of the input that ``request[description]``
    must equal, and ``describe(robot)`` its value there (canonical JSON).
    """

    field: str
    attrs: Callable[[Any], dict]
    read: Callable[[dict], Any]
    sizes: Callable[[Any], dict]
    coordinates: Callable[[Any], int]
    description: str
    describe: Callable[[Any], Any]

    def check_grid(self, robot, inputs: dict) -> None:
        """A stored grid must have the robot's coordinates."""
        if "grid" not in inputs:
            return
        grid = grid_from_description(inputs["grid"])
        n = self.coordinates(robot)
        if grid.n_joints != n:
            has = f"the robot has {n}" if self.field == "robot" else f"a {self.field}'s poses have {n} coordinates"
            raise CorruptResultError(f"inputs.grid is a grid of {grid.n_joints} joints, but {has}")

    def check_request(self, robot, request: dict) -> None:
        """The robot of the file must be the robot of the request it is stored under."""
        key = self.description
        if key in request and _canonical(self.describe(robot)) != request[key]:
            raise CorruptResultError(f"inputs.{key} is not the {key} of the stored request: the file was changed")


SERIAL = Machine(
    "robot",
    attrs=lambda robot: {"robot": robot.describe(), "robot_type": type(robot).__name__, "n_joints": robot.n_joints},
    read=lambda inputs: robot_from_description(inputs["robot"]),
    sizes=lambda robot: {"n": robot.n_joints, "m": robot.task_dim},
    coordinates=lambda robot: robot.n_joints,
    description="robot",
    describe=kinematic_description,
)


@dataclasses.dataclass(frozen=True)
class Layout:
    """The field table of one kind of result.

    ``kind`` (the file's ``kind`` attribute) and ``cls`` (the result type);
    ``inputs`` and ``arrays`` in the order they are written (``arrays`` a
    tuple, or ``arrays(inputs)`` of the ``/inputs`` attributes for datasets
    named by the result); ``sizes(inputs)`` the sizes of the kind's shape
    symbols that its inputs fix; ``matches`` the inputs that must equal the
    request's entries of the same name; ``check(result, arrays)`` the kind's
    own invariants; ``extra(result, root)`` writes what is derived and not
    read back (a curve's regions); ``machine`` how the robot is stored
    (:data:`SERIAL`: a serial arm); ``collect(arrays, inputs)`` the result's
    fields made of several datasets (a platform map's edges), from the
    datasets read.
    """

    kind: str
    cls: type
    inputs: tuple[Input, ...]
    arrays: tuple[Array, ...] | Callable[[dict], tuple[Array, ...]]
    sizes: Callable[[dict], dict] = lambda inputs: {}
    matches: tuple[str, ...] = ()
    check: Callable[[Any, dict], None] | None = None
    extra: Callable[[Any, h5py.Group], None] | None = None
    machine: Machine = SERIAL
    collect: Callable[[dict, dict], dict] | None = None

    def arrays_for(self, inputs: dict) -> tuple[Array, ...]:
        """The datasets of a result whose ``/inputs`` attributes are ``inputs``."""
        return self.arrays(inputs) if callable(self.arrays) else self.arrays


# The inputs every kind stores besides the robot (which the layout's machine writes).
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
    write_attrs(root.create_group("inputs"), {**layout.machine.attrs(getattr(result, layout.machine.field)), **inputs})
    scales: dict[str, h5py.Dataset] = {}
    for array in layout.arrays_for(_canonical(inputs)):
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
    layout.machine.check_request(robot, request)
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
    robot = layout.machine.read(inputs)
    fields: dict[str, Any] = {layout.machine.field: robot, "metadata": metadata}
    for item in layout.inputs:
        if item.field is None:
            continue
        if item.name not in inputs and not item.optional:
            raise CorruptResultError(f"inputs.{item.name} is missing")
        raw = inputs.get(item.name)
        fields[item.field or item.name] = None if raw is None and item.optional else item.read(raw)
    k = int(inputs["failures"])
    sizes = {"k": k, **layout.machine.sizes(robot), **layout.sizes(inputs)}
    if 0 <= k <= sizes["n"]:
        sizes["C"] = math.comb(sizes["n"], k)
    layout.machine.check_grid(robot, inputs)
    arrays: dict[str, np.ndarray] = {}
    for array in layout.arrays_for(inputs):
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
    if layout.collect is not None:
        fields.update(layout.collect(arrays, inputs))
    _check_request(inputs, robot, metadata.get("request"), layout)
    result = layout.cls(**fields)
    if layout.check is not None:
        layout.check(result, arrays)
    return result
