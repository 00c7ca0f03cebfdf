"""The real arms: manufacturers' kinematics tables (Franka Emika, KUKA, Universal Robots, Kinova)."""

from __future__ import annotations

import math

from ftws.designs.catalog.entry import CatalogEntry
from ftws.kinematics.robots import DH

# The Franka Emika Panda: Franka publishes its kinematics as a modified (Craig) DH table, with the
# flange 0.107 m along the last z axis.  Read as a standard table the same numbers are another arm.
FRANKA_PANDA = CatalogEntry(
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


def real_arm_entries():
    """The real arms, in catalog order: the Franka Emika Panda, then the manufacturers' standard tables."""
    return (FRANKA_PANDA,) + _REAL_ARMS
