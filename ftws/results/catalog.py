"""What the catalog knows about the design a result was computed for: its entry, its design distance."""

from __future__ import annotations

from ftws.designs.catalog import CatalogEntry, catalog
from ftws.kinematics.robots import kinematic_description


def catalog_design(result) -> CatalogEntry | None:
    """The catalog entry a result (a curve, an FTWS, ...) was computed for, if it names one.

    It must be that very design: the same robot and the design's own k, since
    what is known about a design (its K_opt, its design point) holds for its
    k only.
    """
    entry = catalog.get(getattr(result, "name", None) or "")
    if (
        entry is None
        or entry.failures != result.failures
        or kinematic_description(entry.robot) != kinematic_description(result.robot)
    ):
        return None
    return entry


def design_distance_of(curve) -> float | None:
    """The design distance of the catalog design a curve was computed for (same robot, same k), else None."""
    entry = catalog_design(curve)
    if getattr(curve, "center", None) is not None:
        return None  # the catalog's design distance is from the base, not from the curve's centre
    return None if entry is None or entry.design_distance is None else float(entry.design_distance)
