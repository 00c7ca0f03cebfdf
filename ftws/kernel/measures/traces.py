"""What a jitted core is traced for, and how often: robots keyed by structure, scoped trace counters.

A compiled program is keyed on its arguments' pytree structure, which for a robot includes its static
fields.  Its name and (for revolute joints) joint limits change no kernel program, so
:func:`structure_only` drops them before a robot enters a jitted core: a second arm with the same joint
count, joint types and task reuses the programs of the first, whatever its link parameters (leaves,
traced as data).

Each jitted core calls :func:`traced` with its key when JAX traces it; :func:`counting` collects those
calls in a scope, as Equinox's ``assert_max_traces`` does per function::

    with counting() as traces:
        ftws.fault_tolerance(arm, q)
    assert traces["robot", "sigmas"] <= 1
"""

from __future__ import annotations

import collections
import contextlib
import copy
from collections.abc import Iterator

import jax

from ftws.kinematics.chain import Chain
from ftws.kinematics.robots import DH, Planar, has_prismatic

_SCOPES: list[collections.Counter] = []


def traced(key) -> None:
    """Count one trace of the jitted core ``key`` in every open :func:`counting` scope (call it in the core's
    body: it runs once per trace; outside a scope it counts nothing)."""
    for scope in _SCOPES:
        scope[key] += 1


@contextlib.contextmanager
def counting() -> Iterator[collections.Counter]:
    """A Counter of the traces (by core key) made inside the block; scopes nest."""
    scope: collections.Counter = collections.Counter()
    _SCOPES.append(scope)
    try:
        yield scope
    finally:
        # By identity: Counters with equal counts compare equal, so list.remove could drop another scope.
        del _SCOPES[next(i for i, s in enumerate(_SCOPES) if s is scope)]


# Static fields of the robot classes that no kernel reads: labels, and the joint limits of arms without
# prismatic joints (those shape the grids, outside the compiled programs; a prismatic joint's limits
# are its range, part of the structure).
_LABELS = ("name", "notes", "joint_names")


def _is_robot(x) -> bool:
    return isinstance(x, (DH, Planar, Chain))


def _bare(robot):
    """A copy of ``robot`` without what no kernel reads (not re-validated: the values are the robot's own)."""
    drop = [f for f in _LABELS if getattr(robot, f, None) not in (None, ())]
    if robot.limits is not None and not has_prismatic(robot):
        drop.append("limits")
    if not drop:
        return robot
    out = copy.copy(robot)
    for field in drop:
        object.__setattr__(out, field, () if field == "notes" else None)
    return out


def structure_only(tree):
    """``tree`` with every robot in it (``DH``, ``Planar``, ``Chain``) without its labels and, unless it has
    prismatic joints, its joint limits: what a jitted core needs, so that arms that differ only there share
    its compiled program."""
    return jax.tree_util.tree_map(lambda x: _bare(x) if _is_robot(x) else x, tree, is_leaf=_is_robot)
