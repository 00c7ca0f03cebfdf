"""Fault-tolerant regions W(tau) of a max-K curve, and how a curve file stores them (Ben-Gharbia et al. 2014).

W(tau) = { p : M_k(|p|) >= tau } is, for a planar arm, a union of annuli
around the base.  On a curve of B distance bins a bin belongs to W when
its ``max_k`` (the maximum of M_k over the bin, exact once the curve is
refined) reaches tau (1 - rtol); consecutive such bins form one annulus
whose radii are bin edges, so radii are known to one bin width
(reach / B), from outside: a bin counts as soon as some distance in it
reaches the threshold.
"""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np

from ftws.io.hdf5 import read_attrs, write_attrs, write_dataset
from ftws.results.catalog import design_distance_of

# The one validator of the request module; it moves to the bottom validation module with the api work.
from ftws.validation import finite_number

# Refined float64 curves sit on a K_opt plateau to ~1e-15; float32 ones to a few float32 eps.
DEFAULT_RTOL = {"float64": 1e-9, "float32": 1e-6}


def default_rtol(curve) -> float:
    return DEFAULT_RTOL.get(str(curve.dtype), 1e-6)


@dataclasses.dataclass
class FTRegions:
    """The annuli of W(tau) of one max-K curve.

    ``annuli`` (P, 2): (r_in, r_out) per piece, outward; ``design_piece``
    the index of the annulus holding ``design_distance`` (None when the
    design point is outside W or its distance is unknown).
    ``area_fraction`` = sum pi (r_out^2 - r_in^2) / (pi reach^2),
    ``radial_fraction`` = sum (r_out - r_in) / reach.  ``in_region`` (B,)
    marks the bins in W.  ``threshold`` tau (length per radian, like K),
    ``fraction`` tau / K_opt when W was asked for as a fraction, ``rtol``
    the relative tolerance used; radii, ``reach`` and ``bin_width`` (the
    uncertainty of every radius) are in the robot's length unit.
    """

    threshold: float
    fraction: float | None  # threshold / k_opt, when given as a fraction
    rtol: float
    annuli: np.ndarray
    design_distance: float | None
    design_piece: int | None
    area_fraction: float
    radial_fraction: float
    reach: float
    bin_width: float
    in_region: np.ndarray

    @property
    def pieces(self) -> int:
        return int(self.annuli.shape[0])

    @property
    def piece_area_fractions(self) -> np.ndarray:
        """Area of each annulus over the reach disk's, pi (r_out^2 - r_in^2) / (pi reach^2): (P,)."""
        return (self.annuli[:, 1] ** 2 - self.annuli[:, 0] ** 2) / self.reach**2

    @property
    def largest_piece(self) -> int | None:
        """Index of the annulus of largest area (the innermost of equals); None when W is empty."""
        return int(np.argmax(self.piece_area_fractions)) if self.pieces else None

    @property
    def design_annulus(self) -> tuple[float, float] | None:
        if self.design_piece is None:
            return None
        r_in, r_out = self.annuli[self.design_piece]
        return float(r_in), float(r_out)

    def summary(self) -> dict:
        """Plain numbers, for tables and result files."""
        return {
            "threshold": self.threshold,
            "fraction": self.fraction,
            "rtol": self.rtol,
            "pieces": self.pieces,
            "annuli": self.annuli.tolist(),
            "design_distance": self.design_distance,
            "design_piece": self.design_piece,
            "area_fraction": self.area_fraction,
            "radial_fraction": self.radial_fraction,
            "reach": self.reach,
            "bin_width": self.bin_width,
        }


def ft_regions(curve, threshold=None, *, fraction=None, rtol: float | None = None, design_distance=None) -> FTRegions:
    """The fault-tolerant region W(tau) = { p : M_k(|p|) >= tau } of a max-K ``curve``, as annuli.

    Give either ``threshold`` (an absolute K, > 0) or ``fraction`` (> 0:
    tau = fraction times the curve's ``k_opt``, the design's optimal K);
    with neither, tau = k_opt.  A bin is in W when its max_k >= tau (1 -
    ``rtol``): the relative tolerance (0 <= rtol < 1) absorbs rounding where
    M_k sits exactly on a plateau at tau, as it does at K_opt for most
    designs; default 1e-9 for float64 curves, 1e-6 for float32 ones (refined
    curves reach such plateaus to ~1e-15, and to a few float32 eps: within
    2e-7 on the bg2014 designs).  Near a smooth maximum that just touches
    tau a tolerance eps widens W by about sqrt(eps) in distance.  A
    grid-only curve needs a much larger rtol (its plateau values are below
    K_opt by the grid error) and still fragments: refine it.

    ``design_distance`` (>= 0, length units) picks the annulus holding the
    design point; by default the catalog's, when the curve is of a catalog
    design at its own k.  Returns annuli (P, 2) (r_in, r_out) in length
    units, outward, and the per-bin membership ``in_region`` (B,).  Bad
    arguments raise a ValueError or TypeError naming the parameter and the
    value.
    """
    if threshold is not None and fraction is not None:
        raise ValueError(f"give threshold= or fraction=, not both (got {threshold!r} and {fraction!r})")
    if threshold is None:
        fraction = 1.0 if fraction is None else finite_number("fraction", fraction, above=0)
        if curve.k_opt is None:
            raise ValueError("this curve has no k_opt (not a catalog design); pass an absolute threshold=")
        tau = fraction * float(curve.k_opt)
    else:
        tau = finite_number("threshold", threshold, above=0)
    rtol = default_rtol(curve) if rtol is None else finite_number("rtol", rtol, at_least=0, below=1)
    if design_distance is None:
        design_distance = design_distance_of(curve)
    else:
        design_distance = finite_number("design_distance", design_distance, at_least=0)

    edges = np.asarray(curve.bin_edges, np.float64)
    reach = float(edges[-1])
    values = np.asarray(curve.max_k, np.float64)
    inside = np.isfinite(values) & (np.where(np.isfinite(values), values, -np.inf) >= tau * (1 - rtol))
    # Runs of consecutive bins: starts where a run begins, stops one past its end.
    padded = np.concatenate([[False], inside, [False]])
    change = np.diff(padded.astype(np.int8))
    starts, stops = np.nonzero(change == 1)[0], np.nonzero(change == -1)[0]
    annuli = np.stack([edges[starts], edges[stops]], axis=1) if starts.size else np.zeros((0, 2))
    assert annuli.shape == (starts.size, 2)

    piece = None
    if design_distance is not None:
        hits = np.nonzero((annuli[:, 0] <= design_distance) & (design_distance <= annuli[:, 1]))[0]
        piece = int(hits[0]) if hits.size else None
    area = float(np.sum(annuli[:, 1] ** 2 - annuli[:, 0] ** 2) / reach**2)
    radial = float(np.sum(annuli[:, 1] - annuli[:, 0]) / reach)
    return FTRegions(
        threshold=tau,
        fraction=fraction if threshold is None else None,
        rtol=rtol,
        annuli=annuli,
        design_distance=design_distance,
        design_piece=piece,
        area_fraction=area,
        radial_fraction=radial,
        reach=reach,
        bin_width=reach / values.shape[0],
        in_region=inside,
    )


# ---------------------------------------------------------------- storage
def write_regions(curve, root, fractions=(1.0, 0.9)) -> None:
    """Store W(fraction K_opt) of a curve under ``/ft_regions/fraction_<f>`` of an open result file.

    Called when a curve is saved; a curve without k_opt has no threshold
    to store.  Each group holds ``annuli`` (P, 2), ``in_region`` (B,) and
    the summary numbers as attributes.
    """
    if curve.k_opt is None or not np.any(np.isfinite(curve.max_k)):
        return
    top = root.create_group("ft_regions")
    for fraction in fractions:
        regions = ft_regions(curve, fraction=fraction)
        group = top.create_group(f"fraction_{fraction:g}")
        write_attrs(group, {k: v for k, v in regions.summary().items() if k != "annuli"})
        write_dataset(
            group,
            "annuli",
            regions.annuli,
            f"W(tau), tau = {fraction:g} K_opt: (r_in, r_out) of each annulus, outward, (P, 2)",
        )
        write_dataset(group, "in_region", regions.in_region, "bins with max_k >= tau (1 - rtol), (B,)")


def read_regions(path) -> dict:
    """The regions stored with a curve file: {"fraction_1": summary dict with "annuli", ...}."""
    out = {}
    with h5py.File(path, "r") as f:
        for name, group in f.get("ft_regions", {}).items():
            summary = read_attrs(group)
            summary["annuli"] = np.asarray(group["annuli"][()])
            out[name] = summary
    return out
