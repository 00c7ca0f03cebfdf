"""The planar study robots: the Ben-Gharbia et al. 2014 designs, enumerated from their optimal Jacobians, and
the equal-link templates."""

from __future__ import annotations

import math

from ftws.designs import gram as designs
from ftws.designs.catalog.entry import CatalogEntry
from ftws.kinematics.robots import Planar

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


def planar_entries():
    """The planar study robots, in catalog order: the Ben-Gharbia et al. designs, then the equal-link templates."""
    for family in _BG2014:
        yield from _bg2014_entries(*family)
    # Equal-link templates (Paredis & Khosla): 2k + 2 links give an FTWS disk of radius 2l.
    for n in range(3, 9):
        yield CatalogEntry(f"equal-{n}r", Planar([1.0] * n), failures=1, description=f"planar {n}R, equal unit links")
