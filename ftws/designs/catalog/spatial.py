"""The spatial study arms and designs: Paredis & Khosla's 5- and 8-DOF arms, the arms read off optimal
Jacobians (bg2014-8dof, optimal-6x7)."""

from __future__ import annotations

import math

import numpy as np

from ftws.designs import optimal, screws
from ftws.designs.catalog.entry import CatalogEntry
from ftws.designs.catalog.planar import _BG2014_REFERENCE
from ftws.kinematics.robots import DH


def _reduced(jac: np.ndarray) -> np.ndarray:
    """(n, m, n - 1): the Jacobian without each column in turn."""
    n = jac.shape[1]
    return np.stack([np.delete(jac, i, axis=1) for i in range(n)])


# The 5-DOF spatial arm of Paredis & Khosla (IJRR 1996), with a = b = 0.  The offsets d = a, -a
# lie along the parallel axes z_1, z_2 (alpha_2 = 0), b, -b along z_3, z_4, so they cancel:
# the end effector's pose, hence its workspaces, does not depend on a and b.
PK1996_5DOF = CatalogEntry(
    "pk1996-5dof",
    DH(d=[0, 0, 0, 0, 0], a=[1, 1, 1, 1, 1], alpha=[math.pi / 2, 0, math.pi / 2, 0, 0]),
    failures=1,
    reference="Paredis & Khosla, IJRR 1996",
    description="5-DOF spatial arm, single-fault tolerant (DH rows d, a, alpha), a = b = 0",
)


def optimal_entries():
    """The spatial designs from optimal Jacobians and the dextrous 8-DOF arm, in catalog order."""
    # Ben-Gharbia et al. 2014, Section VI: the 8R arm whose Jacobian at its design configuration is their
    # optimally fault-tolerant 6 x 8 full-pose Jacobian (read off its screw axes, ftws.designs.screws).
    # That Jacobian is dimensionless, so length_scale = 1; the design point is (1, 0, 0) in the base frame.
    bg8 = screws.bg2014_8dof()
    yield (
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
    yield (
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
    yield (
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
