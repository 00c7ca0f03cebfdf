"""The options every map takes, defined once: their names, defaults, meaning and checks, and the size guard.

Every map function (:func:`ftws.max_k_curve`, :func:`ftws.max_k_map`,
:func:`ftws.max_k_voxels`, :func:`ftws.spatial_ftws`,
:func:`ftws.locked_joint_ftws`, :func:`ftws.singular_image`,
:func:`ftws.task_fault_tolerance`) takes those of these keyword-only
options that apply to it, under these names and with these defaults:

* ``dtype`` (None): the floating-point precision, ``np.float32`` or
  ``np.float64``; None is float32, or float64 when JAX runs in x64 mode.
* ``chunk_size`` (:data:`CHUNK_SIZE` = 2**15): grid points per compiled
  step; it changes the memory a step needs, not the values.  None is the
  map's default: 2**15 for the grid maps, and where a map's chunks are not
  grid points (``locked_joint_ftws``, ``task_fault_tolerance``) a size it
  picks itself.
* ``progress`` (True): a progress bar on stderr, shown only on runs that
  last more than a few seconds.
* ``name`` (None): the result's label; default the catalog entry's or the
  robot file's name, else the robot's own.
* ``k_opt`` (None): the design's optimal K_k, drawn and used for regions;
  default the catalog entry's when k is the design's.
* ``cache`` (None): an HDF5 file.  When it holds the result of this same
  request it is loaded instead of computed; else the result is computed
  and written there.  ``metadata["cache"]`` says which: ``"hit"``,
  ``"miss"`` or ``"overwrite"``.  A file holding another request is a
  ValueError naming what differs.
* ``overwrite`` (False): recompute and replace even when ``cache`` holds
  this result.

:func:`check_options` checks them; ``dtype``, ``name`` and ``k_opt`` are
checked with the robot by :func:`ftws.maps.request.map_request`.  Before
anything is computed, :func:`ftws.validation.check_result_size` refuses a
request whose result arrays alone would need more than
:data:`ftws.validation.MAX_RESULT_BYTES`, naming the parameter and the
memory; the estimates per map are below (the CLI uses the same).
"""

from __future__ import annotations

import math
import os
from typing import overload

from ftws.validation import InvalidType, positive_int

CHUNK_SIZE = 1 << 15
PROGRESS = True
OVERWRITE = False


@overload
def check_options(
    *, chunk_size: int | None = ..., progress=..., cache=..., overwrite=..., default_chunk: int
) -> int: ...
@overload
def check_options(
    *, chunk_size: int | None = ..., progress=..., cache=..., overwrite=..., default_chunk: None = ...
) -> int | None: ...
def check_options(*, chunk_size=CHUNK_SIZE, progress=PROGRESS, cache=None, overwrite=OVERWRITE, default_chunk=None):
    """Check the shared options a map was given; returns ``chunk_size`` as an int.

    None is the map's own choice: ``default_chunk`` (a grid map passes its ``DEFAULT_CHUNK``), or None
    where the map sizes its chunks itself.
    """
    for option, value in (("progress", progress), ("overwrite", overwrite)):
        if not isinstance(value, bool):
            raise InvalidType(option, value, "{name} must be True or False, got {value}")
    if cache is not None and not isinstance(cache, (str, os.PathLike)):
        raise InvalidType("cache", cache, "{name} must be a file path (str or os.PathLike) or None, got {value}")
    return default_chunk if chunk_size is None else positive_int("chunk_size", chunk_size)


# ------------------------------------------------- result sizes (bytes, about)
def curve_bytes(n: int, failures: int, bins: int) -> int:
    """A max-K curve: per bin max_k, argmax_q (n), argmax_distance, the C(n, k) sigmas and the regions' masks."""
    return bins * (8 * (6 + n + math.comb(n, failures)) + 2)


def binned_map_bytes(n: int, failures: int, bins) -> int:
    """A max-K map or voxel map: per cell max_k, argmax_q (n), the C(n, k) sigmas, sigma_min, ...."""
    return math.prod(bins) * (8 * (5 + n + math.comb(n, failures)) + 1)


def locked_bytes(n: int, failures: int, radii: int) -> int:
    """A planar locked-joint FTWS: per sampled radius and failure set a margin and k lock angles."""
    sampled = radii + 2 ** (n - 1) * 2  # + the critical and closure values
    return 8 * sampled * (1 + math.comb(n, failures) * (1 + failures))


def spatial_bytes(n: int, bins) -> int:
    """A spatial FTWS: n + 2 boolean (B_rho, B_z) cell sets."""
    return (n + 2) * math.prod(bins)


def task_bytes(n: int, points: int, beta_bins: int) -> int:
    """A task map: per sheet (2), path point and beta cell, a posture and margins (n each)."""
    return 8 * 6 * n * points * beta_bins
