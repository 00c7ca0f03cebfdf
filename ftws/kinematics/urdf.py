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


def _check_well_formed(path: str) -> None:
    """A file that is not well-formed XML is an error naming its line: yourdfpy would fall back to a recovering
    parse and silently drop what follows the damage (a truncated file loses its last joints, the tool offset)."""
    from lxml import etree  # yourdfpy's XML parser, so installed with it

    try:
        etree.parse(path, etree.XMLParser(recover=False, resolve_entities=False, no_network=True))
    except etree.XMLSyntaxError as exc:
        line = exc.position[0] if exc.position else exc.lineno
        hint = "; an unexpanded xacro file? run xacro on it first" if "Namespace prefix" in str(exc.msg) else ""
        raise ValueError(f"URDF {path}: not well-formed XML at line {line}: {_one_line(exc.msg)}{hint}") from None


def _one_line(text) -> str:
    return " ".join(str(text).split())


def _parse(path: str):
    if not os.path.isfile(path):
        raise ValueError(f"URDF {path}: no such file")
    import yourdfpy  # deferred: see HAVE_YOURDFPY

    _check_well_formed(path)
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


def _subtree(link: str, children) -> list[str]:
    """Every link below ``link``, itself included."""
    out, stack = [], [link]
    while stack:
        here = stack.pop()
        out.append(here)
        stack += [joint.child for joint in children[here]]
    return out


def _moving_counts(base: str, children) -> dict[str, int]:
    """For every link below ``base``: how many independent moving joints (not mimic) lie between them."""
    counts, stack = {base: 0}, [base]
    while stack:
        here = stack.pop()
        for joint in children[here]:
            counts[joint.child] = counts[here] + _movable(joint)
            stack.append(joint.child)
    return counts


def _default_tip(path: str, base: str, children, by_child) -> tuple[str, str]:
    """(the tip link, a note saying how it was chosen): the end of the longest chain of moving joints below ``base``.

    Where several chains tie, the last link they share (a palm above equal fingers)."""
    counts = _moving_counts(base, children)
    leaves = [link for link in counts if not children[link]]
    longest = max(counts[link] for link in leaves)
    if longest == 0:
        raise ValueError(f"URDF {path}: no moving joint below the base link {base!r}")
    ends = sorted(link for link in leaves if counts[link] == longest)
    chains = [[base] + [j.child for j in _path(path, base, end, by_child)] for end in ends]
    shared = [links[0] for links in zip(*chains) if len(set(links)) == 1]
    tip = shared[-1]
    how = f"the end of the longest chain of moving joints below {base!r} ({longest} joints)"
    if len(ends) > 1:
        how = f"where the longest chains of moving joints below {base!r} ({longest} joints, to {_some(ends)}) part"
    return tip, f"no tip_link given: the tip is {tip!r}, {how}; pass tip_link= (CLI: --tip) to choose another"


def _count(items, noun: str) -> str:
    return f"{len(items)} {noun}{'' if len(items) == 1 else 's'}"


def _some(names, first: int = 4) -> str:
    """At most ``first`` names, then how many more: a warning a person reads, not a 2 KB list."""
    names = list(names)
    if len(names) <= first:
        return ", ".join(names)
    return ", ".join(names[:first]) + f" and {len(names) - first} more"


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


def _mimic_of(joint) -> tuple[str, float, float] | None:
    """(master joint, multiplier, offset) of a moving mimic joint: its value is multiplier * q_master + offset."""
    if joint.type not in _MOVING or joint.mimic is None:
        return None
    mimic = joint.mimic
    multiplier = 1.0 if mimic.multiplier is None else float(mimic.multiplier)
    return mimic.joint, multiplier, 0.0 if mimic.offset is None else float(mimic.offset)


def _check_mimics(path: str, joints, base: str, tip: str) -> None:
    """A mimic joint whose master is also on the chain moves with it: refused, since the chain's joints are
    independent (holding it still, as before, gave another mechanism than the file's)."""
    on_chain = {j.name for j in joints}
    for joint in joints:
        mimic = _mimic_of(joint)
        if mimic is not None and mimic[0] in on_chain:
            raise ValueError(
                f"URDF {path}: joint {joint.name!r} mimics joint {mimic[0]!r} (multiplier {mimic[1]:g}, offset "
                f"{mimic[2]:g}), and both are on the chain {base} -> {tip}; ftws does not couple joints: choose a "
                f"tip_link above {joint.name!r} (its parent link is {joint.parent!r})"
            )


def _motion(joint, value: float) -> np.ndarray:
    """The 4 x 4 motion of a revolute or prismatic joint at ``value`` (radians or length) about its unit axis."""
    axis = np.array([1.0, 0.0, 0.0] if joint.axis is None else joint.axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    out = np.eye(4)
    if joint.type == "prismatic":
        out[:3, 3] = value * axis
        return out
    cross = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    out[:3, :3] = np.eye(3) + math.sin(value) * cross + (1.0 - math.cos(value)) * (cross @ cross)
    return out


def _held(joint) -> tuple[str, float] | None:
    """(why, the value) for a joint on the chain that is held still: a mimic one where its master's zero puts it
    (its offset: the master is not on the chain, so it stays at 0), a floating or planar one at zero."""
    mimic = _mimic_of(joint)
    if mimic is not None:
        return f"mimic of {mimic[0]}, at its offset {mimic[2]:g}", mimic[2]
    if joint.type in _HELD:
        return joint.type, 0.0
    return None


def load_urdf(
    path, base_link=None, tip_link=None, tool=None, task: str = "position", length_scale=None, *, name=None
) -> Chain:
    """The serial chain of a URDF file from ``base_link`` to ``tip_link`` as an :class:`ftws.Chain`.

    ``base_link`` default: the root link; positions are measured in its
    frame.  ``tip_link`` default: the end of the longest chain of moving
    joints below the base (the leaf link with the most revolute, continuous
    and prismatic joints above it, mimic joints not counted; where several
    tie, the last link their chains share, as the palm above equal
    fingers); the tip so chosen is said in the warning and the ``notes``.
    The end effector is the tip link's origin, moved by ``tool`` (a 4 x 4
    transform, (x, y, z, roll, pitch, yaw) or (x, y, z) in the tip link's
    frame) when given.  Revolute, continuous and prismatic joints become
    chain joints with the file's limits (a continuous joint, or a revolute
    one whose range spans a full turn or more, turns fully); fixed joints
    fold into the next joint.

    Mimic joints (URDF ``<mimic joint multiplier offset>``): one on the
    chain whose master is on it too would move with it, which a chain of
    independent joints cannot do, so that chain is refused with an error
    naming both joints (choose a tip above the mimic joint); one whose
    master is off the chain is held where the master's zero puts it (at its
    offset).  Floating and planar joints on the chain are held at zero.
    Those held joints, moving joints below the tip and moving joints on
    other branches are left out, and said in one warning (a count and the
    first few names) and in full in the chain's ``notes``.  ``task``,
    ``length_scale``: as for :class:`ftws.Chain`.  ``name`` default: the
    URDF's ``<robot name>``; the catalog entry of a URDF (``ftws.resolve``,
    the CLI's ROBOT) falls back to the file's stem when it is empty.

    Needs ``yourdfpy`` (``pip install 'ftws[urdf]'``).  A file that is not
    well-formed XML (the error names the line), an unknown link, a tip that
    is not below the base, a chain without a moving joint, a mimic joint
    with its master on the chain or limits with lower > upper raise a
    ValueError naming the file and the problem.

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
    notes, said = [], []  # the full record (kept in the chain), and the warning's summary of it
    if tip_link is None:
        tip, chosen = _default_tip(path, base, children, by_child)
        notes.append(chosen)
        said.append(chosen)
    else:
        tip = _check_link(path, "tip", tip_link, links)
    joints = _path(path, base, tip, by_child)
    for joint in joints:
        if joint.type not in _MOVING + _HELD + ("fixed",):
            raise ValueError(f"URDF {path}: joint {joint.name!r} has the unknown type {joint.type!r}")
    _check_mimics(path, joints, base, tip)
    held = []
    for joint in joints:
        hold = _held(joint)
        if hold is not None:
            held.append(f"{joint.name} ({hold[0]})")
    if held:
        notes.append("held on the chain: " + ", ".join(held))
        said.append(_count(held, "joint") + " held on the chain: " + _some(held))
    on_chain = {j.name for j in joints}
    under_tip = set(_subtree(tip, children)) - {tip}
    below = set(_subtree(base, children))
    left = [j for j in robot.joints if j.parent in below and j.name not in on_chain and j.type in _MOVING + _HELD]
    for where, group in (
        ("below the tip", [j.name for j in left if j.child in under_tip]),
        ("on other branches", [j.name for j in left if j.child not in under_tip]),
    ):
        if group:
            notes.append(f"moving joints {where} {tip} (chain {base} -> {tip}) left out: {', '.join(group)}")
            said.append(f"{_count(group, 'moving joint')} {where} left out: {_some(group)}")
    if not any(_movable(j) for j in joints):
        raise ValueError(f"URDF {path}: no moving joint between {base!r} and {tip!r}")
    xyz, rpy, axis, types, limits = [], [], [], [], []
    for joint in joints:
        origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
        hold = _held(joint)
        if hold is not None and hold[1] != 0.0:
            origin = origin @ _motion(joint, hold[1])
        xyz.append(origin[:3, 3])
        rpy.append(matrix_rpy(origin[:3, :3]))
        moving = _movable(joint)
        axis.append([1.0, 0.0, 0.0] if joint.axis is None or not moving else np.asarray(joint.axis, dtype=float))
        types.append(joint.type if moving else "fixed")
        limits.append(_limits(path, joint) if moving else None)
    if said:
        warnings.warn(f"URDF {path} ({base} -> {tip}): " + "; ".join(said), stacklevel=2)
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
