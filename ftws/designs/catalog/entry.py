"""One catalog entry: a robot with what is known about it."""

from __future__ import annotations

import dataclasses

from ftws.kinematics.chain import AnyRobot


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
