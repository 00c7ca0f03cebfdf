"""URDF import: the serial chain from a base link to a tip link, as an :class:`ftws.Chain`.

Parsed with ``yourdfpy`` (the optional extra ``pip install 'ftws[urdf]'``);
meshes are never loaded, so a URDF file is enough without its packages.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import math
import os
import warnings

import numpy as np

from ftws.kinematics.chain import Chain, matrix_rpy

# Whether the optional extra is installed (load_urdf says how to get it if not).  Looked up, not
# imported: yourdfpy brings trimesh, and importing them took 0.75 s of `import ftws` for everyone,
# whether or not they read a URDF.
HAVE_YOURDFPY = importlib.util.find_spec("yourdfpy") is not None

URDF_SUFFIX = ".urdf"
# URDF joint types that become chain joints; the others are held fixed (and reported).
_MOVING = ("revolute", "continuous", "prismatic")
_HELD = ("floating", "planar")


@contextlib.contextmanager
def _quiet_parser():
    """yourdfpy logs each parse error before raising (or recovering); our error says it in one line."""
    logger = logging.getLogger("yourdfpy")
    level = logger.level
    logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        logger.setLevel(level)


def _parse(path: str):
    if not os.path.isfile(path):
        raise ValueError(f"URDF {path}: no such file")
    import yourdfpy  # deferred: see HAVE_YOURDFPY

    try:
        with _quiet_parser(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = yourdfpy.URDF.load(
                path,
                build_scene_graph=False,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
            )
        robot = model.robot
        if robot is None or not robot.links:
            raise ValueError("no <link> in it")
    except Exception as exc:  # yourdfpy raises KeyError, TypeError, lxml errors, ... for a malformed file
        raise ValueError(f"URDF {path}: cannot parse it ({type(exc).__name__}: {exc})") from None
    return robot


def _movable(joint) -> bool:
    return joint.type in _MOVING and joint.mimic is None


def _tree(robot, path: str):
    """(links, joint by child link, children by parent link, the root link)."""
    links = [link.name for link in robot.links]
    by_child: dict = {}
    children: dict[str, list] = {name: [] for name in links}
    for joint in robot.joints:
        for end in (joint.parent, joint.child):
            if end not in children:
                raise ValueError(f"URDF {path}: joint {joint.name!r} names the unknown link {end!r}")
        if joint.child in by_child:
            raise ValueError(f"URDF {path}: link {joint.child!r} is the child of two joints (not a tree)")
        by_child[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [name for name in links if name not in by_child]
    if len(roots) != 1:
        raise ValueError(f"URDF {path}: expected one root link (the child of no joint), got {roots}")
    return links, by_child, children, roots[0]


def _check_link(path: str, role: str, name, links) -> str:
    if not isinstance(name, str) or name not in links:
        raise ValueError(f"URDF {path}: unknown {role} link {name!r}; its links are {', '.join(links)}")
    return name


def _leaves(link: str, children) -> list[str]:
    return sorted(here for here in _subtree(link, children) if not children[here])


def _subtree(link: str, children) -> list[str]:
    """Every link below ``link``, itself included."""
    out, stack = [], [link]
    while stack:
        here = stack.pop()
        out.append(here)
        stack += [joint.child for joint in children[here]]
    return out


def _moves(joint, children) -> bool:
    """Does ``joint`` or any joint below it move (revolute, continuous, prismatic, mimic or not)?"""
    if joint.type in _MOVING:
        return True
    return any(_moves(j, children) for j in children[joint.child])


def _default_tip(path: str, base: str, children) -> str:
    """Down from ``base`` while the chain is serial: branches where nothing moves (a frame, a TCP) are passed
    by; where several branches move (fingers), or several fixed ones end the chain, the tip is ambiguous."""
    link = base
    while children[link]:
        moving = [j for j in children[link] if _moves(j, children)]
        if len(moving) == 1 or len(children[link]) == 1:
            link = (moving or children[link])[0].child
            continue
        raise ValueError(
            f"URDF {path}: the chain branches at link {link!r}; pass tip_link= (CLI: --tip), one of the links "
            f"below it: {', '.join(_leaves(link, children))}"
        )
    return link


def _path(path: str, base: str, tip: str, by_child) -> list:
    """The joints from ``base`` down to ``tip``, in order."""
    joints, link = [], tip
    while link != base:
        if link not in by_child:
            raise ValueError(f"URDF {path}: tip link {tip!r} is not downstream of the base link {base!r}")
        joints.append(by_child[link])
        link = by_child[link].parent
    return joints[::-1]


def _limits(path: str, joint):
    """(lo, hi), or None for a full turn (no limits, a continuous joint, or a range of a full turn or more)."""
    if joint.type == "continuous":
        return None
    limit = joint.limit
    lo = None if limit is None else limit.lower
    hi = None if limit is None else limit.upper
    if lo is None and hi is None:
        if joint.type == "prismatic":
            raise ValueError(f"URDF {path}: prismatic joint {joint.name!r} has no <limit lower upper>")
        return None
    lo, hi = float(0.0 if lo is None else lo), float(0.0 if hi is None else hi)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"URDF {path}: joint {joint.name!r} has limits that are not finite: {lo}, {hi}")
    if lo >= hi:
        raise ValueError(f"URDF {path}: joint {joint.name!r} has lower limit {lo} >= upper limit {hi}")
    if joint.type == "revolute" and hi - lo >= 2 * math.pi:
        return None  # at least a full turn: every angle is reachable, and the grid wraps
    return (lo, hi)


def load_urdf(
    path, base_link=None, tip_link=None, tool=None, task: str = "position", length_scale=None, *, name=None
) -> Chain:
    """The serial chain of a URDF file from ``base_link`` to ``tip_link`` as an :class:`ftws.Chain`.

    ``base_link`` default: the root link; positions are measured in its
    frame.  ``tip_link`` default: the leaf below the base with the most
    moving joints above it (an error lists them when several tie, as for a
    hand with fingers); the end effector is the tip link's origin, moved by
    ``tool`` (a 4 x 4 transform, (x, y, z, roll, pitch, yaw) or (x, y, z)
    in the tip link's frame) when given.  Revolute, continuous and prismatic
    joints become chain joints with the file's limits (a continuous joint,
    or a revolute one whose range spans a full turn or more, turns fully);
    fixed joints fold into the next joint.  Mimic, floating and planar
    joints on the chain are held at zero, and moving joints off it (other
    branches) are left out: both are reported by a warning and in the
    chain's ``notes``.  ``task``, ``length_scale``: as for
    :class:`ftws.Chain`; ``name`` default: the URDF's robot name.

    Needs ``yourdfpy`` (``pip install 'ftws[urdf]'``).  A file that does
    not parse, an unknown link, a tip that is not below the base, a chain
    without a moving joint or limits with lower > upper raise a ValueError
    naming the file and the problem.

    Example::

        arm = ftws.load_urdf("panda.urdf", tip_link="panda_hand_tcp")
        arm.n_joints, arm.name  # (7, 'panda')
    """
    if not HAVE_YOURDFPY:
        raise ImportError("ftws.load_urdf needs yourdfpy: pip install 'ftws[urdf]'")
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a file name, got {path!r}")
    path = os.fspath(path)
    robot = _parse(path)
    links, by_child, children, root = _tree(robot, path)
    base = root if base_link is None else _check_link(path, "base", base_link, links)
    tip = _default_tip(path, base, children) if tip_link is None else _check_link(path, "tip", tip_link, links)
    joints = _path(path, base, tip, by_child)
    for joint in joints:
        if joint.type not in _MOVING + _HELD + ("fixed",):
            raise ValueError(f"URDF {path}: joint {joint.name!r} has the unknown type {joint.type!r}")
    notes = []
    held = [j for j in joints if j.type in _HELD or (j.type in _MOVING and j.mimic is not None)]
    if held:
        notes.append(
            "held at zero on the chain: "
            + ", ".join(f"{j.name} ({'mimic' if j.mimic is not None else j.type})" for j in held)
        )
    on_chain = {j.name for j in joints}
    below = set(_subtree(base, children))
    off = [j.name for j in robot.joints if j.parent in below and j.name not in on_chain and j.type in _MOVING + _HELD]
    if off:
        notes.append(f"moving joints off the chain {base} -> {tip} (other branches) left out: {', '.join(off)}")
    if not any(_movable(j) for j in joints):
        raise ValueError(f"URDF {path}: no moving joint between {base!r} and {tip!r}")
    xyz, rpy, axis, types, limits = [], [], [], [], []
    for joint in joints:
        origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
        xyz.append(origin[:3, 3])
        rpy.append(matrix_rpy(origin[:3, :3]))
        moving = _movable(joint)
        axis.append([1.0, 0.0, 0.0] if joint.axis is None or not moving else np.asarray(joint.axis, dtype=float))
        types.append(joint.type if moving else "fixed")
        limits.append(_limits(path, joint) if moving else None)
    if notes:
        warnings.warn(f"URDF {path}: " + "; ".join(notes), stacklevel=2)
    try:
        return Chain(
            xyz=xyz,
            rpy=rpy,
            axis=np.asarray(axis, dtype=float),
            joint_types=tuple(types),
            tool=tool,
            task=task,
            length_scale=length_scale,
            limits=tuple(limits),
            name=(robot.name or None) if name is None else name,
            notes=tuple(notes),
            joint_names=tuple(j.name for j in joints),
        )
    except (ValueError, TypeError) as exc:
        raise type(exc)(f"URDF {path} ({base} -> {tip}): {exc}") from None
