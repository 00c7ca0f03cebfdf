"""Named robots: published fault-tolerant designs and templates.

``catalog[name]`` is a :class:`CatalogEntry`; :func:`resolve` also turns
the CLI's ROBOT argument (a name, ``planar:1.0,0.8,0.5``, or a JSON/TOML
robot file, see :func:`load_robot_file`) into one.

The Ben-Gharbia et al. designs are not a stored table: they are
enumerated at import from the optimal Jacobians
(:func:`ftws.optimal_jacobian_3r`, :func:`ftws.optimal_jacobian_4r`) (numpy only,
a few milliseconds), so names, link lengths and design configurations
cannot drift from :func:`ftws.enumerate_designs`.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import os
import pathlib
import sys
from typing import Any

import numpy as np

from ftws.designs import gram as designs
from ftws.designs import optimal, screws
from ftws.kinematics.chain import ROBOTS, AnyRobot, Chain
from ftws.kinematics.robots import DH, Planar, check_failures
from ftws.kinematics.urdf import URDF_SUFFIX, load_urdf
from ftws.platforms.designs import catalog_platforms
from ftws.platforms.model import StewartPlatform
from ftws.validation import is_integer, is_real_number

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


@dataclasses.dataclass(frozen=True)
class CatalogEntry:
    """A robot with what is known about it: an entry of :data:`ftws.catalog`, or a robot file's contents.

    ``name`` the catalog name; ``robot`` a :class:`ftws.Planar` or
    :class:`ftws.DH`.

    ``failures`` is the number of locked joints the design is made for,
    ``k_opt`` its optimal K_k (the threshold of its fault-tolerant region),
    ``design_distance`` the distance |p| of its design point and
    ``design_q`` a configuration where K_k = k_opt (all n joint angles,
    radians), where known.  ``source`` is the robot file the entry was read
    from (None for the built-in catalog and ``planar:...``).  ``unit`` the
    length unit of the robot's lengths (``"m"`` for the real arms), None
    where there is none (the unit-free designs) or it is not known; plots
    label lengths with it.
    """

    name: str
    robot: AnyRobot
    failures: int = 1
    k_opt: float | None = None
    design_distance: float | None = None
    reference: str = ""
    description: str = ""
    design_q: tuple | None = None
    source: str | None = None
    unit: str | None = None


_BG2014_REFERENCE = "Ben-Gharbia, Maciejewski & Roberts, IEEE T-RO 2014"
# (name prefix, optimal Jacobian, failures, k_opt with sigma = 1, symbols of the link lengths, their legend)
_BG2014 = (
    (
        "bg2014-3r",
        designs.optimal_jacobian_3r,
        1,
        1 / math.sqrt(3),
        {"L_s": math.sqrt(2 / 3), "L_l": math.sqrt(2)},
        "L_s = sqrt(2/3), L_l = sqrt(2)",
    ),
    (
        "bg2014-4r",
        designs.optimal_jacobian_4r,
        2,
        math.sqrt((1 - 1 / math.sqrt(2)) / 2),
        {
            "L_a": math.sqrt(1 - 1 / math.sqrt(2)),
            "L_b": 1 / math.sqrt(2),
            "L_c": 1.0,
            "L_d": math.sqrt(1 + 1 / math.sqrt(2)),
        },
        "L_a = sqrt(1 - 1/sqrt(2)), L_b = 1/sqrt(2), L_c = 1, L_d = sqrt(1 + 1/sqrt(2))",
    ),
)


def _symbol(length: float, symbols: dict[str, float]) -> str:
    name, value = min(symbols.items(), key=lambda kv: abs(kv[1] - length))
    # Every link of these designs is one of the published symbols; a miss is a bug.
    assert abs(value - length) < 1e-9, (length, symbols)
    return name


def _bg2014_entries(prefix, make_jacobian, failures, k_opt, symbols, legend):
    jac = make_jacobian()
    found = designs.ordered_designs(jac)
    n = jac.shape[1]
    # Named by the paper's Robot numbers, listed in their order; the order by reach stays in the description.
    for d in sorted(found, key=lambda d: d.paper_number):
        links = ", ".join(_symbol(a, symbols) for a in d.lengths)
        yield CatalogEntry(
            f"{prefix}-{d.paper_number}",
            d.robot(),
            failures=failures,
            k_opt=k_opt,
            design_distance=d.design_distance,
            design_q=tuple(float(x) for x in d.design_q),
            reference=_BG2014_REFERENCE,
            description=f"planar {n}R ({links}), {legend}; the paper's Robot {d.paper_number}, "
            f"design {d.number} of {len(found)} by reach",
        )


def _reduced(jac: np.ndarray) -> np.ndarray:
    """(n, m, n - 1): the Jacobian without each column in turn."""
    n = jac.shape[1]
    return np.stack([np.delete(jac, i, axis=1) for i in range(n)])


def _entries() -> dict[str, CatalogEntry]:
    out: dict[str, CatalogEntry] = {}

    def add(entry: CatalogEntry):
        out[entry.name] = entry

    for family in _BG2014:
        for entry in _bg2014_entries(*family):
            add(entry)
    # Equal-link templates (Paredis & Khosla): 2k + 2 links give an FTWS disk of radius 2l.
    for n in range(3, 9):
        add(CatalogEntry(f"equal-{n}r", Planar([1.0] * n), failures=1, description=f"planar {n}R, equal unit links"))
    # The 5-DOF spatial arm of Paredis & Khosla (IJRR 1996), with a = b = 0.  The offsets d = a, -a
    # lie along the parallel axes z_1, z_2 (alpha_2 = 0), b, -b along z_3, z_4, so they cancel:
    # the end effector's pose, hence its workspaces, does not depend on a and b.
    add(
        CatalogEntry(
            "pk1996-5dof",
            DH(d=[0, 0, 0, 0, 0], a=[1, 1, 1, 1, 1], alpha=[math.pi / 2, 0, math.pi / 2, 0, 0]),
            failures=1,
            reference="Paredis & Khosla, IJRR 1996",
            description="5-DOF spatial arm, single-fault tolerant (DH rows d, a, alpha), a = b = 0",
        )
    )
    # The Franka Emika Panda: Franka publishes its kinematics as a modified (Craig) DH table, with the
    # flange 0.107 m along the last z axis.  Read as a standard table the same numbers are another arm.
    add(
        CatalogEntry(
            "franka-panda",
            DH(
                a=[0, 0, 0, 0.0825, -0.0825, 0, 0.088],
                d=[0.333, 0, 0.316, 0, 0.384, 0, 0],
                alpha=[0, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2],
                convention="modified",
                tool=(0.0, 0.0, 0.107),
                limits=(
                    (-2.8973, 2.8973),
                    (-1.7628, 1.7628),
                    (-2.8973, 2.8973),
                    (-3.0718, -0.0698),
                    (-2.8973, 2.8973),
                    (-0.0175, 3.7525),
                    (-2.8973, 2.8973),
                ),
            ),
            failures=1,
            reference=(
                "Franka Emika, 'Robot and interface specifications' (Franka Control Interface documentation, "
                "frankaemika.github.io/docs/control_parameters.html): modified DH parameters and joint limits"
            ),
            description="Franka Emika Panda, 7R (modified DH, flange d = 0.107 m), metres; position task",
            unit="m",
        )
    )
    for entry in _REAL_ARMS:
        add(entry)
    # Ben-Gharbia et al. 2014, Section VI: the 8R arm whose Jacobian at its design configuration is their
    # optimally fault-tolerant 6 x 8 full-pose Jacobian (read off its screw axes, ftws.designs.screws).
    # That Jacobian is dimensionless, so length_scale = 1; the design point is (1, 0, 0) in the base frame.
    bg8 = screws.bg2014_8dof()
    add(
        CatalogEntry(
            "bg2014-8dof",
            bg8.robot,
            failures=1,
            k_opt=math.sqrt(2 / 3),
            design_distance=float(np.linalg.norm(bg8.design_point)),
            design_q=tuple(float(x) for x in bg8.design_q),
            reference=_BG2014_REFERENCE + ", Section VI",
            description=(
                "spatial 8R, full pose (length_scale 1: the published Jacobian is dimensionless), built from "
                "the screw axes of the published optimal 6 x 8 Jacobian; design point (1, 0, 0) in the base frame"
            ),
        )
    )
    # The best revolute 6 x 7 that ftws.optimal_jacobian found (no revolute 6 x 7 reached the bound
    # K_1 = sqrt(1/3)), read off its screw axes like bg2014-8dof; length_scale 1.
    opt7 = screws.arm_from_jacobian(optimal.REVOLUTE_6X7, name="optimal-6x7")
    opt7_k = float(np.min(np.linalg.svd(_reduced(optimal.REVOLUTE_6X7), compute_uv=False)[:, -1]))
    add(
        CatalogEntry(
            "optimal-6x7",
            opt7.robot,
            failures=1,
            k_opt=opt7_k,
            design_distance=float(np.linalg.norm(opt7.design_point)),
            design_q=tuple(float(x) for x in opt7.design_q),
            reference="ftws.optimal_jacobian(6, 7, joints='revolute'), seed 0, 32 starts",
            description=(
                f"spatial 7R, full pose (length_scale 1), the best revolute 6 x 7 found: isotropic, K_1 = {opt7_k:.4f} "
                f"(the bound sqrt(1/3) = {math.sqrt(1 / 3):.4f} is not met by any revolute 6 x 7 found)"
            ),
        )
    )
    # Paredis & Khosla (IJRR 1996), Table 2: the dextrous fault-tolerant 8-DOF arm, pk1996-5dof's positioning
    # joints (with its a = b = 0) carrying a zero-length 3-roll wrist; link 5 of the 5-DOF arm becomes the
    # offset d_6 = 1 to the wrist centre.  Full pose in the links' unit, length_scale 1.
    add(
        CatalogEntry(
            "pk1996-8dof",
            DH(
                d=[0, 0, 0, 0, 0, 1, 0, 0],
                a=[1, 1, 1, 1, 0, 0, 0, 0],
                alpha=[math.pi / 2, 0, math.pi / 2, 0, math.pi / 2, math.pi / 2, math.pi / 2, 0],
                task="full",
                length_scale=1.0,
            ),
            failures=1,
            reference="Paredis & Khosla, IJRR 1996, Table 2",
            description=(
                "8-DOF spatial arm (DH rows d, a, alpha), pk1996-5dof with a zero-length 3-roll wrist, a = b = 0; "
                "full pose, length_scale 1"
            ),
        )
    )
    # Gough-Stewart platforms (ftws.platforms): robot is a StewartPlatform, failures are struts lost.
    for fields in catalog_platforms():
        add(CatalogEntry(**fields))
    return out


_HALF_PI = math.pi / 2
_REAL_ARMS = (
    # KUKA publishes the LBR iiwa 14 R820's dimensions and axis ranges, not a DH table: base to
    # joint 2 0.36 m, joint 2 to joint 4 0.42 m, joint 4 to joint 6 0.40 m, joint 6 to the flange
    # 0.126 m, every other offset zero, neighbouring axes at right angles.  This standard table
    # holds them, with the twists' signs chosen so that each joint turns the way KUKA's (and the
    # ROS-Industrial URDF's) does: joints 1, 3, 5, 7 about the arm's axis, joints 2 and 6 about +y
    # and joint 4 about -y at q = 0, where the arm stands straight up.
    CatalogEntry(
        "kuka-iiwa14",
        DH(
            d=[0.36, 0, 0.42, 0, 0.4, 0, 0.126],
            a=[0, 0, 0, 0, 0, 0, 0],
            alpha=[-_HALF_PI, _HALF_PI, _HALF_PI, -_HALF_PI, -_HALF_PI, _HALF_PI, 0],
            limits=tuple((-math.radians(r), math.radians(r)) for r in (170, 120, 170, 120, 170, 120, 175)),
            name="kuka-iiwa14",
        ),
        failures=1,
        reference=(
            "KUKA, 'LBR iiwa 7 R800, LBR iiwa 14 R820 Specification' (Spez LBR iiwa V7): the dimension drawing "
            "of the LBR iiwa 14 R820 (0.36, 0.42, 0.40, 0.126 m) and the axis data table (ranges +-170, +-120, "
            "+-170, +-120, +-170, +-120, +-175 deg)"
        ),
        description="KUKA LBR iiwa 14 R820, 7R (standard DH from KUKA's dimensions, to the flange), metres; "
        "position task",
        unit="m",
    ),
    # Universal Robots' standard DH tables.  Six joints: for the full pose (m = 6) n - m = 0, so no
    # joint can fail and only position analyses (m = 3, up to 3 failures) apply; a full-pose map of
    # either arm is refused.  Every joint turns +-2 pi (two full turns: each angle twice).
    CatalogEntry(
        "ur5",
        DH(
            d=[0.089159, 0, 0, 0.10915, 0.09465, 0.0823],
            a=[0, -0.425, -0.39225, 0, 0, 0],
            alpha=[_HALF_PI, 0, 0, _HALF_PI, -_HALF_PI, 0],
            limits=((-2 * math.pi, 2 * math.pi),) * 6,
            name="ur5",
        ),
        failures=1,
        reference=(
            "Universal Robots, 'DH parameters for calculations of kinematics and dynamics' (support article, "
            "universal-robots.com/articles/ur/application-installation/dh-parameters-for-calculations-of-"
            "kinematics-and-dynamics): the UR5 row of the DH table; joint ranges +-360 deg (UR5 technical "
            "specifications)"
        ),
        description="Universal Robots UR5 (CB3), 6R (standard DH, to the tool flange), metres; position task "
        "only: with n - m = 0 for the full pose no joint may fail",
        unit="m",
    ),
    CatalogEntry(
        "ur5e",
        DH(
            d=[0.1625, 0, 0, 0.1333, 0.0997, 0.0996],
            a=[0, -0.425, -0.3922, 0, 0, 0],
            alpha=[_HALF_PI, 0, 0, _HALF_PI, -_HALF_PI, 0],
            limits=((-2 * math.pi, 2 * math.pi),) * 6,
            name="ur5e",
        ),
        failures=1,
        reference=(
            "Universal Robots, 'DH parameters for calculations of kinematics and dynamics' (support article, "
            "universal-robots.com/articles/ur/application-installation/dh-parameters-for-calculations-of-"
            "kinematics-and-dynamics): the UR5e row of the DH table; joint ranges +-360 deg (UR5e technical "
            "specifications)"
        ),
        description="Universal Robots UR5e, 6R (standard DH, to the tool flange), metres; position task only: "
        "with n - m = 0 for the full pose no joint may fail",
        unit="m",
    ),
    # Kinova prints the Gen3's classic DH table after a base row Rx(pi): frame 0 hangs upside down
    # below the base frame.  Rx(pi) Rz(theta_1) Tz(d_1) Rx(alpha_1) = Rz(-theta_1) Tz(-d_1) Rx(pi +
    # alpha_1), so that row is folded into row 1 (d_1 = +0.2848, alpha_1 = 3 pi / 2): the table then
    # starts at Kinova's base frame, z up, and joint 1 turns the other way (q_1 here is -q_1 in Kinova's
    # angles; it turns fully, so its range is unchanged).  Rows 2..7 are Kinova's, offsets pi included.
    CatalogEntry(
        "kinova-gen3",
        DH(
            d=[
                0.1564 + 0.1284,
                -(0.0054 + 0.0064),
                -(0.2104 + 0.2104),
                -(0.0064 + 0.0064),
                -(0.2084 + 0.1059),
                0,
                -(0.1059 + 0.0615),
            ],
            a=[0, 0, 0, 0, 0, 0, 0],
            alpha=[3 * _HALF_PI, _HALF_PI, _HALF_PI, _HALF_PI, _HALF_PI, _HALF_PI, math.pi],
            offset=[0, math.pi, math.pi, math.pi, math.pi, math.pi, math.pi],
            limits=(
                None,
                (-math.radians(128.9), math.radians(128.9)),
                None,
                (-math.radians(147.8), math.radians(147.8)),
                None,
                (-math.radians(120.3), math.radians(120.3)),
                None,
            ),
            name="kinova-gen3",
        ),
        failures=1,
        reference=(
            "Kinova, 'KINOVA Gen3 Ultra lightweight robot User Guide', the classic DH parameters of the 7-DOF "
            "arm (table of the kinematics section: base row alpha = pi, d_1 = -(0.1564 + 0.1284), ..., "
            "d_7 = -(0.1059 + 0.0615) m to the interface module) and the joint ranges of its specifications "
            "(joints 1, 3, 5, 7 continuous, 2 +-128.9, 4 +-147.8, 6 +-120.3 deg)"
        ),
        description="Kinova Gen3 7-DOF, 7R (Kinova's classic DH with the base flip folded into row 1: q_1 is "
        "minus Kinova's), metres; position task",
        unit="m",
    ),
)

catalog: dict[str, CatalogEntry] = _entries()
"""The named robots, name -> :class:`CatalogEntry`: ``bg2014-3r-1..4`` and ``bg2014-4r-1..14``
(the designs of Ben-Gharbia, Maciejewski & Roberts 2014, enumerated at import and named by the
paper's Robot numbers: ``bg2014-4r-3`` is its Robot 3, (L_d, L_a, L_a, L_b)), ``equal-3r`` ..
``equal-8r`` (unit links), ``pk1996-5dof`` (the 5-DOF DH arm of Paredis & Khosla 1996),
``bg2014-8dof`` (the spatial 8R design of Ben-Gharbia et al. 2014, Section VI, read off their published
6 x 8 Jacobian), ``optimal-6x7`` (the best revolute 6 x 7 of :func:`ftws.optimal_jacobian`, K_1 = 0.480
below the bound sqrt(1/3)), ``pk1996-8dof`` (the dextrous 8-DOF arm of Paredis & Khosla 1996, Table 2), and the real
arms ``franka-panda`` (the Franka Emika Panda, a modified DH table), ``kuka-iiwa14``, ``ur5``, ``ur5e`` and
``kinova-gen3`` (the manufacturers' tables, each entry's ``reference`` names it), and the Gough-Stewart
platforms ``ogsp-4-4``, ``ogsp-5-4``, ``ogsp-5-3``, ``ogsp-4-3`` (7 struts), ``ogsp-3-3`` and ``hexapod-6-6``
(:class:`ftws.StewartPlatform`; ``failures`` counts struts lost).
``ftws robots`` prints the table.  Example: ``ftws.catalog["bg2014-3r-1"].k_opt`` is 1/sqrt(3)."""


# ------------------------------------------------------------ robot files
ROBOT_FILE_SUFFIXES = (".json", ".toml")
_TOP_KEYS = (
    "name",
    "failures",
    "task",
    "length_scale",
    "limits",
    "k_opt",
    "design_distance",
    "design_q",
    "reference",
    "description",
    "dh",
    "planar",
    "urdf",
    "base",
    "tip",
    "platform",
)
_DH_KEYS = (
    "convention",
    "d",
    "a",
    "alpha",
    "alpha_deg",
    "offset",
    "offset_deg",
    "prismatic",
    "prismatic_range",
    "tool",
)
_PLANAR_KEYS = ("lengths",)
_PLATFORM_KEYS = ("base", "platform", "stroke", "home", "length_scale")


def _number(where: str, value, *, positive=False) -> float:
    if not is_real_number(value):
        raise ValueError(f"{where} must be a number, got {value!r}")
    if not math.isfinite(value) or (positive and value <= 0):
        raise ValueError(f"{where} must be a finite number{' > 0' if positive else ''}, got {value!r}")
    return float(value)


def _numbers(where: str, value, n: int | None = None) -> list[float]:
    if not isinstance(value, list):
        raise ValueError(f"{where} must be a list of numbers, got {value!r}")
    out = [_number(f"{where}[{i}]", v) for i, v in enumerate(value)]
    if n is not None and len(out) != n:
        raise ValueError(f"{where} must have {n} entries (one per joint), got {len(out)}: {value!r}")
    return out


def _text(where: str, value) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{where} must be a string, got {value!r}")
    return value


def _table(where: str, value, allowed) -> dict:
    if not isinstance(value, dict):
        raise ValueError(f"{where or 'the top level'} must be a table (JSON object), got {value!r}")
    unknown = [k for k in value if k not in allowed]
    if unknown:
        key = f"{where}.{unknown[0]}" if where else str(unknown[0])
        raise ValueError(f"unknown key {key!r}; allowed: {', '.join(allowed)}")
    # JSON null means "not given", as an absent key does in TOML.
    return {k: v for k, v in value.items() if v is not None}


def _angles(table: dict, key: str, n: int | None):
    """``key`` in radians or ``key_deg`` in degrees (not both)."""
    if key in table and key + "_deg" in table:
        raise ValueError(f"give dh.{key} (radians) or dh.{key}_deg (degrees), not both")
    if key + "_deg" in table:
        return [math.radians(x) for x in _numbers(f"dh.{key}_deg", table[key + "_deg"], n)]
    if key in table:
        return _numbers(f"dh.{key}", table[key], n)
    return None


def _limits(doc: dict) -> tuple | None:
    """``limits``: one [lo, hi] or "none" (JSON: also null) per joint; None when absent."""
    if "limits" not in doc:
        return None
    value = doc["limits"]
    if not isinstance(value, list):
        raise ValueError(f'limits must be a list of [lo, hi] or "none", one per joint, got {value!r}')
    out: list = []
    for j, entry in enumerate(value):
        if entry is None or (isinstance(entry, str) and entry.lower() == "none"):
            out.append(None)
        else:
            out.append(tuple(_numbers(f"limits[{j}] (joint {j + 1})", entry, 2)))
    return tuple(out)


def _robot_from_urdf(doc: dict, folder: pathlib.Path) -> Chain:
    """``urdf = "arm.urdf"`` (relative to the robot file), with optional ``base``, ``tip``, ``task``,
    ``length_scale`` and ``limits`` (which replace the URDF's)."""
    if "dh" in doc or "planar" in doc:
        raise ValueError("a robot file gives a urdf or a 'dh' / 'planar' table, not both")
    urdf = folder / _text("urdf", doc["urdf"])
    links = {key: _text(key, doc[key]) for key in ("base", "tip") if key in doc}
    robot = load_urdf(
        urdf,
        base_link=links.get("base"),
        tip_link=links.get("tip"),
        task=_text("task", doc.get("task", "position")),
        length_scale=_number("length_scale", doc["length_scale"], positive=True) if "length_scale" in doc else None,
    )
    limits = _limits(doc)
    return robot if limits is None else dataclasses.replace(robot, limits=limits)


def urdf_entry(path, base_link=None, tip_link=None) -> CatalogEntry:
    """A :class:`CatalogEntry` of a URDF file's chain (:func:`ftws.load_urdf`), named after its robot."""
    robot = load_urdf(path, base_link=base_link, tip_link=tip_link)
    name = robot.name or pathlib.Path(path).stem
    return CatalogEntry(name=name, robot=robot, description="; ".join(robot.notes), source=os.fspath(path))


def _platform_from_table(doc: dict) -> StewartPlatform:
    table = _table("platform", doc["platform"], _PLATFORM_KEYS)
    for key in ("base", "platform", "stroke"):
        if key not in table:
            raise ValueError(f"platform.{key} is missing")
    try:
        return StewartPlatform(
            base=table["base"],
            platform=table["platform"],
            stroke=tuple(table["stroke"]),
            home=table.get("home"),
            length_scale=table.get("length_scale", 1.0),
        )
    except (ValueError, TypeError) as exc:
        raise ValueError(f"platform: {exc}") from None


def _robot_from_table(doc: dict, folder: pathlib.Path | None = None) -> AnyRobot:
    if "platform" in doc:
        return _platform_from_table(doc)  # type: ignore[return-value]
    if "urdf" in doc and folder is not None:
        return _robot_from_urdf(doc, folder)
    for key in ("urdf", "base", "tip"):
        if key in doc:
            raise ValueError(f'{key!r} is a key of robot files that point to a URDF (urdf = "arm.urdf")')
    if ("dh" in doc) == ("planar" in doc):
        raise ValueError(
            "a robot file needs exactly one of the tables 'dh' or 'planar'" + (", got both" if "dh" in doc else "")
        )
    task = _text("task", doc.get("task", "position"))
    scale = _number("length_scale", doc["length_scale"], positive=True) if "length_scale" in doc else None
    limits = _limits(doc)
    if "planar" in doc:
        table = _table("planar", doc["planar"], _PLANAR_KEYS)
        if "lengths" not in table:
            raise ValueError("planar.lengths (the link lengths a_1..a_n) is missing")
        lengths = _numbers("planar.lengths", table["lengths"])
        try:
            return Planar(lengths, task=task, length_scale=1.0 if scale is None else scale, limits=limits)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"planar: {exc}") from None
    table = _table("dh", doc["dh"], _DH_KEYS)
    for key in ("d", "a"):
        if key not in table:
            raise ValueError(f"dh.{key} is missing")
    d = _numbers("dh.d", table["d"])
    n = len(d)
    a = _numbers("dh.a", table["a"], n)
    alpha = _angles(table, "alpha", n)
    if alpha is None:
        raise ValueError("dh.alpha (radians) or dh.alpha_deg (degrees) is missing")
    offset = _angles(table, "offset", n)
    prismatic = table.get("prismatic")
    if prismatic is not None:
        if not (isinstance(prismatic, list) and len(prismatic) == n and all(isinstance(p, bool) for p in prismatic)):
            raise ValueError(f"dh.prismatic must be {n} booleans (one per joint), got {prismatic!r}")
        prismatic = tuple(prismatic)
    prismatic_range = table.get("prismatic_range")
    if prismatic_range is not None:
        prismatic_range = tuple(_numbers("dh.prismatic_range", prismatic_range, 2))
    convention = _text("dh.convention", table.get("convention", "standard"))
    tool = table.get("tool")
    if tool is not None:
        tool = _numbers("dh.tool", tool, 3)
    try:
        return DH(
            d=d,
            a=a,
            alpha=alpha,
            offset=offset,
            prismatic=prismatic,
            task=task,
            length_scale=scale,
            prismatic_range=prismatic_range,
            convention=convention,
            tool=tool,
            limits=limits,
        )
    except (ValueError, TypeError) as exc:
        raise ValueError(f"dh: {exc}") from None


def _entry_from_table(doc, default_name: str, folder: pathlib.Path | None = None) -> CatalogEntry:
    doc = _table("", doc, _TOP_KEYS)
    robot = _robot_from_table(doc, folder)
    if robot.name is not None and "name" not in doc:
        default_name = robot.name  # a URDF's robot name
    failures = doc.get("failures", 1)
    if not is_integer(failures):
        raise ValueError(f"failures must be an integer, got {failures!r}")
    if isinstance(robot, StewartPlatform):
        if failures or robot.n_struts > 6:
            robot.check_failures(failures)
        return CatalogEntry(
            name=_text("name", doc.get("name", default_name)),
            robot=robot,
            failures=failures,
            reference=_text("reference", doc.get("reference", "")),
            description=_text("description", doc.get("description", "")),
        )
    if robot.n_joints <= robot.task_dim:
        raise ValueError(
            f"the arm is not redundant: {robot.n_joints} joint{'s' if robot.n_joints > 1 else ''} for a "
            f"{robot.task_dim}-dimensional task leave no joint to spare, so it tolerates no failure"
        )
    check_failures(robot, failures)
    design_q = doc.get("design_q")
    if design_q is not None:
        design_q = tuple(_numbers("design_q", design_q, robot.n_joints))
    optional: dict[str, Any] = {key: _number(key, doc[key]) for key in ("k_opt", "design_distance") if key in doc}
    return CatalogEntry(
        name=_text("name", doc.get("name", default_name)),
        robot=robot,
        failures=failures,
        reference=_text("reference", doc.get("reference", "")),
        description=_text("description", doc.get("description", "")),
        design_q=design_q,
        **optional,
    )


def load_robot_file(path) -> CatalogEntry:
    """A :class:`CatalogEntry` from a JSON or TOML robot file.

    Format (JSON shown; TOML has the same keys, with ``[dh]`` / ``[planar]``
    tables and no nulls)::

        {"name": "my-arm",                  # optional, default: the file name without suffix
         "failures": 1,                     # optional, default 1
         "task": "position",                # optional: "position" | "full" (DH), "position" | "pose" (planar)
         "length_scale": 1.0,               # DH task "full": length per radian; planar "pose": orientation row
         "limits": [[lo, hi], "none", ...], # optional: joint limits (rad; length if prismatic), "none": full turn
         "dh": {"convention": "standard",                   # optional: "standard" | "modified" (Craig)
                "d": [...], "a": [...],
                "alpha": [...] or "alpha_deg": [...],
                "offset": [...] or "offset_deg": [...],         # optional
                "prismatic": [false, ...],                      # optional
                "prismatic_range": [lo, hi],                    # needed with a prismatic joint
                "tool": [x, y, z]},                             # optional: end effector in the last frame
         "k_opt": ..., "design_distance": ..., "design_q": [...],  # optional, what is known
         "reference": "...", "description": "..."}

    or ``"planar": {"lengths": [a_1, ..., a_n]}`` instead of ``"dh"``, or
    ``"urdf": "arm.urdf"`` (a path relative to the robot file; needs
    ``ftws[urdf]``) with optional ``"base"`` and ``"tip"`` link names: the
    chain of :func:`ftws.load_urdf`, named after the URDF's robot unless
    ``"name"`` is given; ``task``, ``length_scale`` and ``limits`` (which
    replace the URDF's) apply to it too.  A Gough-Stewart platform is
    ``"platform": {"base": [[x, y, z], ...], "platform": [[x, y, z], ...],
    "stroke": [l_min, l_max], "home": [x, y, z, roll, pitch, yaw] or a 4 x 4
    transform, "length_scale": 1.0}`` (home and length_scale optional; each
    stroke bound a number or one per strut) instead of ``"dh"``, with
    ``"failures"`` the struts lost (0 for a 6-strut platform).
    Any malformed file raises a ValueError naming the file and the bad key
    or value.
    """
    path = pathlib.Path(path)
    suffix = path.suffix.lower()
    if suffix not in ROBOT_FILE_SUFFIXES:
        raise ValueError(f"robot file {path}: expected a .json or .toml file, got suffix {path.suffix!r}")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"robot file {path}: cannot read it ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
        doc = json.loads(text) if suffix == ".json" else tomllib.loads(text)
    except (UnicodeDecodeError, ValueError) as exc:  # JSONDecodeError and TOMLDecodeError are ValueErrors
        kind = "JSON" if suffix == ".json" else "TOML"
        raise ValueError(f"robot file {path}: not valid {kind}: {exc}") from None
    try:
        entry = _entry_from_table(doc, path.stem, path.parent)
    except (ValueError, TypeError) as exc:  # ours, and the robot constructors' own checks
        raise ValueError(f"robot file {path}: {exc}") from None
    return dataclasses.replace(entry, source=str(path))


def robot_file_dict(entry: CatalogEntry) -> dict:
    """The robot-file document of an entry (angles in radians); :func:`load_robot_file` inverts it."""
    robot = entry.robot
    if isinstance(robot, StewartPlatform):
        desc = robot.describe()
        table = {key: desc[key] for key in ("base", "platform", "home", "length_scale")}
        table["stroke"] = [desc["l_min"], desc["l_max"]]
        about = {key: getattr(entry, key) for key in ("reference", "description") if getattr(entry, key)}
        return {"name": entry.name, "failures": entry.failures, "platform": table, **about}
    if isinstance(robot, Chain):
        raise ValueError(
            f"{entry.name}: a serial chain is not written as a robot file; write one that points to its URDF "
            '(urdf = "arm.urdf", base, tip)'
        )
    doc: dict = {"name": entry.name, "failures": entry.failures, "task": robot.task}
    if robot.limits is not None:
        # "none" rather than null: TOML has no null.
        doc["limits"] = ["none" if lim is None else list(lim) for lim in robot.limits]
    if isinstance(robot, Planar):
        if robot.task != "position":
            doc["length_scale"] = robot.length_scale
        doc["planar"] = {"lengths": np.asarray(robot.lengths).tolist()}
    else:
        if robot.length_scale is not None:
            doc["length_scale"] = robot.length_scale
        dh: dict = {"convention": robot.convention} if robot.convention != "standard" else {}
        dh.update({key: np.asarray(getattr(robot, key)).tolist() for key in ("d", "a", "alpha", "offset")})
        dh["prismatic"] = list(robot.prismatic)
        if robot.prismatic_range is not None:
            dh["prismatic_range"] = list(robot.prismatic_range)
        if robot.tool is not None:
            dh["tool"] = np.asarray(robot.tool).tolist()
        doc["dh"] = dh
    for key in ("k_opt", "design_distance"):
        if getattr(entry, key) is not None:
            doc[key] = getattr(entry, key)
    if entry.design_q is not None:
        doc["design_q"] = list(entry.design_q)
    for key in ("reference", "description"):
        if getattr(entry, key):
            doc[key] = getattr(entry, key)
    return doc


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def write_robot_file(entry, path) -> pathlib.Path:
    """Write ``entry`` (a catalog entry, name or robot) as a JSON or TOML robot file, by the suffix of ``path``.

    Angles are written in radians; :func:`load_robot_file` reads the file
    back into an equal entry.  Returns the path.
    """
    entry = resolve(entry)
    path = pathlib.Path(path)
    doc = robot_file_dict(entry)
    if path.suffix.lower() == ".json":
        text = json.dumps(doc, indent=2) + "\n"
    elif path.suffix.lower() == ".toml":
        tables = {k: doc.pop(k) for k in ("dh", "planar", "platform") if k in doc}
        lines = [f"{key} = {_toml_value(value)}" for key, value in doc.items()]
        for name, table in tables.items():
            lines += ["", f"[{name}]"] + [f"{key} = {_toml_value(value)}" for key, value in table.items()]
        text = "\n".join(lines) + "\n"
    else:
        raise ValueError(f"robot file {path}: expected a .json or .toml file, got suffix {path.suffix!r}")
    path.write_text(text, encoding="utf-8")
    return path


# ------------------------------------------------------------------ resolve
def resolve(spec) -> CatalogEntry:
    """A :class:`CatalogEntry` from a catalog name, ``planar:a1,a2,...``, a JSON/TOML robot file
    (:func:`load_robot_file`), a ``.urdf`` file (its chain from the root to the default tip of :func:`ftws.load_urdf`,
    :func:`urdf_entry`), an :class:`ftws.Planar` / :class:`ftws.DH` / :class:`ftws.Chain` (named "custom") or an
    entry.

    An unknown name raises a ValueError that suggests the nearest catalog names.
    """
    if isinstance(spec, CatalogEntry):
        return spec
    if isinstance(spec, ROBOTS):
        return CatalogEntry(name="custom", robot=spec)
    if isinstance(spec, StewartPlatform):
        return CatalogEntry(name=spec.name or "custom", robot=spec, failures=min(1, spec.n_struts - 6))  # type: ignore[arg-type]
    if isinstance(spec, os.PathLike) and os.fspath(spec).lower().endswith(URDF_SUFFIX):
        return urdf_entry(spec)
    if isinstance(spec, os.PathLike):
        return load_robot_file(spec)
    if not isinstance(spec, str):
        raise TypeError(f"expected a robot name, 'planar:a1,a2,...' or a file, got {spec!r}")
    if spec in catalog:
        return catalog[spec]
    if spec.startswith("planar:"):
        lengths = planar_lengths(spec[len("planar:") :])
        try:
            robot = Planar(lengths)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"planar link lengths {spec[len('planar:') :]!r}: {exc}") from None
        return CatalogEntry(name="planar-" + "-".join(f"{x:g}" for x in lengths), robot=robot)
    if spec.lower().endswith(URDF_SUFFIX):
        return urdf_entry(spec)
    if spec.lower().endswith(ROBOT_FILE_SUFFIXES) or os.path.isfile(spec):
        return load_robot_file(spec)
    close = nearest_names(spec)
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    raise ValueError(f"unknown robot {spec!r}: not a catalog name (see `ftws robots`), 'planar:...' or a file{hint}")


def nearest_names(name: str, names=None, n: int = 3) -> list[str]:
    """Up to ``n`` catalog names (or ``names``) like ``name`` (difflib ratio >= 0.6 ignoring case), nearest
    first, ties by name."""
    names = list(catalog if names is None else names)
    scored = [(difflib.SequenceMatcher(None, name.lower(), other.lower()).ratio(), other) for other in names]
    return [other for score, other in sorted(scored, key=lambda so: (-so[0], so[1])) if score >= 0.6][:n]


def planar_lengths(text: str) -> list[float]:
    """The link lengths of ``planar:a1,a2,...``: one finite number per comma-separated entry, none empty."""
    entries = text.split(",")
    if not text.strip():
        raise ValueError("planar: needs at least one link length, e.g. planar:1.0,0.8,0.5")
    lengths = []
    for i, entry in enumerate(entries, start=1):
        entry = entry.strip()
        if not entry:
            raise ValueError(f"planar link lengths {text!r}: length {i} is empty (lengths are separated by commas)")
        try:
            value = float(entry)
        except ValueError:
            raise ValueError(
                f"planar link lengths must be numbers separated by commas; length {i} of {text!r} is {entry!r}"
            ) from None
        if not math.isfinite(value):
            raise ValueError(f"planar link lengths must be finite; length {i} of {text!r} is {entry!r}")
        lengths.append(value)
    return lengths
