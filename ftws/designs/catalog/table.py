"""The catalog itself (name -> entry) and the lookup of a ROBOT argument: a name, ``planar:...``, a file, a model."""

from __future__ import annotations

import difflib
import math
import os
import pathlib

from ftws.designs.catalog.arms import real_arm_entries
from ftws.designs.catalog.entry import CatalogEntry
from ftws.designs.catalog.files import ROBOT_FILE_SUFFIXES, load_robot_file, urdf_entry, write_entry
from ftws.designs.catalog.planar import planar_entries
from ftws.designs.catalog.spatial import PK1996_5DOF, optimal_entries
from ftws.kinematics.chain import ROBOTS
from ftws.kinematics.robots import Planar
from ftws.kinematics.urdf import URDF_SUFFIX
from ftws.platforms.designs import catalog_platforms
from ftws.platforms.model import StewartPlatform


def _entries() -> dict[str, CatalogEntry]:
    out: dict[str, CatalogEntry] = {}
    for entry in (
        *planar_entries(),
        PK1996_5DOF,
        *real_arm_entries(),
        *optimal_entries(),
        # Gough-Stewart platforms (ftws.platforms): robot is a StewartPlatform, failures are struts lost.
        *(CatalogEntry(**fields) for fields in catalog_platforms()),
    ):
        out[entry.name] = entry
    return out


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


def write_robot_file(entry, path) -> pathlib.Path:
    """Write ``entry`` (a catalog entry, name or robot) as a JSON or TOML robot file, by the suffix of ``path``.

    Angles are written in radians; :func:`load_robot_file` reads the file
    back into an equal entry.  Returns the path.
    """
    return write_entry(resolve(entry), path)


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
