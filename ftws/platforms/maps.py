"""Maps of a platform's fault tolerance over its pose workspace, streamed on the one grid engine.

The grid runs over the six pose coordinates [x, y, z, roll, pitch, yaw]
(a :class:`ftws.JointGrid` with one "joint" per coordinate).  Three of them
are *binned*: the cell centres of the map, one grid point per cell; the
others are either held at one value or *swept* over a set, and every cell
keeps the worst (and best) case over its set.  Per pose the kernel builds
the rows of M (:func:`ftws.platforms.model.strut_rows`), checks the
strokes, and evaluates the reduced sigma_6 of every failure set with the
serial arms' column-form kernel (:func:`ftws.kernel.measures.reduced_sigma_min_columns`,
on the columns of J = M^T) and the relative manipulability with
:func:`ftws.platforms.model.relative_manipulability_rows`; the engine folds
them into per-cell minima and maxima with the pose attaining them (and
for the worst K_k, the sigma_6 of every failure set there).  Nothing
but the per-cell carry is kept: memory is bounded by the cells, not the grid.

* ``workspace="position"``: cells over (x, y, z) at one orientation (the
  constant-orientation workspace);
* ``workspace="orientation"``: cells over (roll, pitch, yaw) at one position;
* ``workspace="total-orientation"``: cells over (x, y, z), each swept over a
  grid of orientations (a box of roll, pitch, yaw, endpoints included); a
  cell is reachable when every orientation of the set is (Merlet's
  total-orientation workspace), and its values are the worst case over the set.
"""

from __future__ import annotations

import functools
import math
import time

import jax.numpy as jnp
import numpy as np

from ftws.designs.catalog import CatalogEntry, resolve
from ftws.io.provenance import provenance
from ftws.kernel import engine, fusion, measures
from ftws.kernel.grid import JointGrid
from ftws.maps.options import check_options
from ftws.maps.request import dtype_of
from ftws.platforms.model import (
    StewartPlatform,
    as_pose,
    pose_vector,
    relative_manipulability_rows,
    rotation_product,
    rotation_rpy,
    rotation_tilt,
    rpy_of,
    strut_rows,
    tilt_matrix,
    within_strokes_rows,
)
from ftws.results.kinds import obtained
from ftws.results.platform import LAYOUT, WORKSPACES, PlatformMap
from ftws.validation import finite_number

DEFAULT_CELLS = (16, 16, 16)
DEFAULT_CHUNK = 1 << 10
DEFAULT_TILT = math.radians(10)
DEFAULT_ORIENTATIONS = ((-DEFAULT_TILT, DEFAULT_TILT), (-DEFAULT_TILT, DEFAULT_TILT), (0.0, 0.0))
DEFAULT_SAMPLES = (3, 3, 1)
DEFAULT_CONE_SAMPLES = (3, 8, 1)
DEFAULT_ORIENTATION_RANGE = math.radians(30)
MAX_POSES = 2**31 - 1  # the kernel numbers the poses in int32


# ------------------------------------------------------------ the front door
def platform_of(platform) -> tuple[StewartPlatform, CatalogEntry | None]:
    """The platform (and its catalog entry) of a :class:`ftws.StewartPlatform`, an entry, a name or a robot file."""
    if isinstance(platform, StewartPlatform):
        return platform, None
    entry = resolve(platform)
    if not isinstance(entry.robot, StewartPlatform):
        raise TypeError(f"platform must be a Gough-Stewart platform (ftws.StewartPlatform), got {entry.name!r}, "
                        f"a {type(entry.robot).__name__}")  # fmt: skip
    return entry.robot, entry


def _triple(name: str, value, what: str) -> tuple[float, float, float]:
    try:
        x = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be {what}, got {value!r}") from None
    if x.shape != (3,) or not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return (float(x[0]), float(x[1]), float(x[2]))


def _ranges(name: str, value, closed: bool) -> tuple[tuple[float, float], ...]:
    try:
        x = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be three (lo, hi) ranges, got {value!r}") from None
    if x.shape != (3, 2) or not np.all(np.isfinite(x)) or np.any(x[:, 0] > x[:, 1] if closed else x[:, 0] >= x[:, 1]):
        relation = "lo <= hi" if closed else "lo < hi"
        raise ValueError(f"{name} must be three finite (lo, hi) ranges with {relation}, got {value!r}")
    return tuple((float(lo), float(hi)) for lo, hi in x)


def _torsion(value) -> tuple[float, float]:
    """The torsion range (lo, hi) of a tilt cone, radians, lo <= hi (None: (0, 0))."""
    if value is None:
        return (0.0, 0.0)
    try:
        x = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"torsion must be a (lo, hi) range in radians, got {value!r}") from None
    if x.shape != (2,) or not np.all(np.isfinite(x)) or x[0] > x[1]:
        raise ValueError(f"torsion must be a finite (lo, hi) range in radians with lo <= hi, got {value!r}")
    return (float(x[0]), float(x[1]))


def _counts(name: str, value) -> tuple[int, int, int]:
    try:
        counts = tuple(value)
    except TypeError:
        raise TypeError(f"{name} must be three positive integers, got {value!r}") from None
    if len(counts) != 3 or any(isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 1 for c in counts):
        raise ValueError(f"{name} must be three positive integers, got {value!r}")
    return (int(counts[0]), int(counts[1]), int(counts[2]))


def workspace_box(platform: StewartPlatform, orientation) -> tuple[tuple[float, float], ...]:
    """A box holding every position reachable at ``orientation`` (roll, pitch, yaw): ((lo, hi),) * 3.

    Strut i reaches only positions p with |p - c_i| <= l_max,i, c_i = a_i - R b_i:
    the intersection of the boxes c_i -+ l_max,i.
    """
    _, r = as_pose(np.concatenate([np.zeros(3), orientation]))
    centres = platform.base - platform.platform @ r.T
    lo = np.max(centres - platform.l_max[:, None], axis=0)
    hi = np.min(centres + platform.l_max[:, None], axis=0)
    return tuple((float(a), float(b)) for a, b in zip(lo, hi))


def _cell_axis(lo: float, hi: float, cells: int) -> tuple[float, float, np.ndarray]:
    """The first and last cell centre of ``cells`` cells on [lo, hi], and the edges."""
    edges = np.linspace(lo, hi, cells + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    return float(centres[0]), float(centres[-1]), edges


def pose_grid(workspace: str, cells, box, orientation, position, orientations, samples, cone: bool = False):
    """(the grid over [x, y, z, roll, pitch, yaw], the binned axes, the cells' edges).

    With ``cone`` (a total-orientation map over a tilt cone) the last three coordinates are the
    tilt-and-torsion angles (tilt, azimuth, torsion) of :func:`ftws.platforms.model.rotation_tilt`
    instead, ``orientations`` their ranges: the azimuth runs over a full turn, endpoint left out.
    """
    lower, upper, resolution, edges = [0.0] * 6, [0.0] * 6, [1] * 6, []
    periodic = [False] * 6
    binned = (3, 4, 5) if workspace == "orientation" else (0, 1, 2)
    bin_ranges = orientations if workspace == "orientation" else box
    for axis, (lo, hi), count in zip(binned, bin_ranges, cells):
        lower[axis], upper[axis], e = _cell_axis(lo, hi, count)
        resolution[axis] = count
        edges.append(e)
    held = [a for a in range(6) if a not in binned]
    if workspace == "position":
        values = dict(zip(held, orientation))
    elif workspace == "orientation":
        values = dict(zip(held, position))
    else:
        values = {}
        for axis, (lo, hi), count in zip(held, orientations, samples):
            if cone and axis == 4:
                lower[axis], upper[axis], resolution[axis], periodic[axis] = lo, hi, count, True
            elif count == 1 or lo == hi:
                values[axis] = 0.5 * (lo + hi)
            else:
                lower[axis], upper[axis], resolution[axis] = lo, hi, count  # closed: the extremes are in the set
    for axis, value in values.items():
        lower[axis] = upper[axis] = value
    grid = JointGrid(6, tuple(range(6)), tuple(resolution), tuple(lower), tuple(upper), tuple(periodic), (0.0,) * 6)
    return grid, binned, tuple(edges)


# ------------------------------------------------------------ the kernel
def _pose_kernel(replicated, chunk, *, failures, resolution, binned, cone):
    """Per pose of a chunk: strokes, K_k and min_F rho, and the cell it falls in (a kernel of engine.scan).

    ``replicated``: the platform's kernel parameters and the 3 x 3 orientation a tilt cone is about;
    with ``cone`` the last three coordinates are (tilt, azimuth, torsion), else (roll, pitch, yaw).
    """
    parameters, centre = replicated[:-1], replicated[-1]
    dtype = parameters[0].dtype
    poses = chunk.points(dtype)  # (P, 6)
    coordinates = [poses[:, a] for a in range(6)]
    # The pose's cell: its digits along the binned axes (last axis fastest, as the grid numbers its points).
    index = chunk.number * chunk.layout.points + jnp.arange(chunk.layout.points, dtype=jnp.int32)
    digits = [None] * 6
    rest = index
    for axis in reversed(range(6)):
        digits[axis] = rest % resolution[axis]
        rest = rest // resolution[axis]
    cell = functools.reduce(lambda acc, a: acc * resolution[a] + digits[a], binned[1:], digits[binned[0]])

    def orientation(angles):
        if not cone:
            return rotation_rpy(*angles, xp=jnp)
        return rotation_product(rotation_tilt(*angles, xp=jnp), [[centre[i, j] for j in range(3)] for i in range(3)])

    # Each computed once and kept (ftws.kernel.fusion): fused, the 48 entries of M were recomputed inside
    # each of their consumers (the strokes, every failure set's sigma and rho), and each entry recomputed
    # the orientation's sines and cosines.
    rotation = fusion.computed_once(orientation, coordinates[3:])
    rows, lengths = fusion.computed_once(
        lambda p, r: strut_rows(parameters, p, None, jnp, rotation=r), coordinates[:3], rotation
    )
    inside = within_strokes_rows(parameters, rows, lengths, jnp)
    sigmas = measures.reduced_sigma_min_columns(rows, failures, dtype)
    k = functools.reduce(jnp.minimum, sigmas)
    rho = functools.reduce(jnp.minimum, relative_manipulability_rows(rows, failures, jnp))
    low = jnp.asarray(-jnp.inf, dtype)
    k, rho = jnp.where(inside, k, low), jnp.where(inside, rho, low)
    # The winners' payloads from what was computed: the pose, and for the worst its sigmas (k their minimum).
    return {
        "k_worst": engine.Contribution(k, cell, jnp.concatenate([poses, jnp.stack(sigmas, axis=-1)], axis=-1)),
        "k_best": engine.Contribution(k, cell, poses),
        "rho_worst": engine.Contribution(rho, cell),
        "rho_best": engine.Contribution(rho, cell),
    }


def scan_poses(platform: StewartPlatform, failures: int, grid: JointGrid, binned, dtype, chunk_size: int,
               progress: bool, centre=None) -> dict:  # fmt: skip
    """The engine's per-cell carry over ``grid``: Extremes for k and rho, worst and best (-inf: unreachable).

    The payload of ``k_worst`` is the pose (6) and the C(n, k) reduced sigma_6 there; of ``k_best``, the pose.

    ``centre`` (3, 3): the orientation a tilt cone is about, whose grid's last three coordinates are then
    tilt-and-torsion angles; None: they are roll, pitch, yaw.
    """
    cells = tuple(grid.resolution[a] for a in binned)
    spec = {
        "k_worst": engine.Min(
            cells, np.dtype(dtype), payload=(6 + len(measures.failure_sets(platform.n_struts, failures)),)
        ),
        "k_best": engine.Max(cells, np.dtype(dtype), payload=(6,)),
        "rho_worst": engine.Min(cells, np.dtype(dtype)),
        "rho_best": engine.Max(cells, np.dtype(dtype)),
    }
    with measures.precision(dtype):
        return engine.scan(
            _pose_kernel,
            spec,
            grid,
            chunk_size,
            platform.kernel_parameters(dtype) + (np.asarray(np.eye(3) if centre is None else centre, dtype),),
            statics=dict(
                failures=failures, resolution=tuple(grid.resolution), binned=tuple(binned), cone=centre is not None
            ),
            progress=progress,
            desc=f"platform map k={failures}",
            name="platform_step",
            cpu_chunk=measures.cpu_chunk_limit(6),
        )


# ------------------------------------------------------------------ public
def platform_map(
    platform,
    failures: int | None = None,
    workspace: str = "position",
    *,
    bins=DEFAULT_CELLS,
    box=None,
    orientation=None,
    position=None,
    orientations=None,
    tilt=None,
    torsion=None,
    samples=None,
    dtype=None,
    chunk_size: int | None = DEFAULT_CHUNK,
    progress: bool = True,
    name: str | None = None,
    cache=None,
    overwrite: bool = False,
) -> PlatformMap:
    """A Gough-Stewart platform's fault tolerance over its pose workspace: worst-case K_k and rho per cell.

    ``platform``: an :class:`ftws.StewartPlatform`, its catalog entry or
    name (``"ogsp-4-4"``) or a robot file.  ``failures`` k struts lost,
    0 <= k <= n - 6 (default the entry's, else 1, or 0 for a 6-strut
    platform, which tolerates no failure: its map is the intact platform's
    reachability and sigma_6).  ``workspace``:

    * ``"position"`` (default): ``bins`` = (B_x, B_y, B_z) over ``box``
      ((lo, hi) per axis, length; default :func:`workspace_box`, which holds
      every reachable position) at ``orientation`` (roll, pitch, yaw in
      radians; default the home pose's);
    * ``"orientation"``: ``bins`` = (B_roll, B_pitch, B_yaw) over
      ``orientations`` ((lo, hi) radians per angle; default -+30 degrees
      each) at ``position`` (default the home pose's);
    * ``"total-orientation"``: cells over ``box`` as for "position", each
      with a set of orientations: with ``tilt`` = alpha (radians, 0 < alpha
      < pi/2) the tilt cone, every orientation R = Rz(phi) Ry(theta)
      Rz(sigma - phi) R_0 tilted by theta <= alpha about a horizontal axis
      through the platform centre (theta the angle between the platform's
      and the base's normals), turned by the torsion sigma in ``torsion``
      ((lo, hi) radians, default (0, 0)) about its normal, about R_0 the
      ``orientation`` (default the home pose's), sampled on a ``samples`` =
      (S_tilt, S_azimuth, S_torsion) grid (tilts 0 .. alpha ends included,
      S_tilt >= 2; azimuths phi over a full turn; torsions ends included;
      default (3, 8, 1)); else the box of ``orientations`` (closed (lo, hi)
      ranges of roll, pitch, yaw; default roll and pitch -+10 degrees about
      the orientation, yaw 0) sampled on a (S_roll, S_pitch, S_yaw) grid
      (default (3, 3, 1)).

    The values are per cell the worst case (and the best) over its poses,
    NaN where some pose is outside the strokes (:class:`ftws.PlatformMap`).
    The shared map options (:mod:`ftws.maps.options`, checked by
    :func:`ftws.maps.options.check_options`): ``dtype`` float32 (default)
    or float64; ``chunk_size`` poses per streamed chunk (default 1024; no
    effect on the values); ``progress`` a progress bar on stderr; ``name``
    the result's label; ``cache`` an HDF5 file that holds the result
    (loaded when it holds this request, else computed and written),
    ``overwrite`` to recompute it.

    Example::

        m = ftws.platform_map("ogsp-4-4", 1, bins=(8, 8, 8))
        m.region(0.5).fraction  # share of the reachable volume keeping rho >= 0.5 after any one strut failure
    """
    gsp, entry = platform_of(platform)
    if failures is None:
        failures = entry.failures if entry is not None and entry.failures is not None else min(1, gsp.n_struts - 6)
    failures = gsp.check_failures(failures)
    if workspace not in WORKSPACES:
        raise ValueError(f"workspace must be one of {', '.join(map(repr, WORKSPACES))}, got {workspace!r}")
    cells = _counts("bins", bins)
    cone = tilt is not None
    if (cone or torsion is not None) and workspace != "total-orientation":
        raise ValueError(
            f"tilt and torsion set the orientations of a total-orientation map, got workspace={workspace!r}"
        )
    if cone and orientations is not None:
        raise ValueError(f"give either orientations (a roll-pitch-yaw box) or tilt (a cone), got both: tilt={tilt!r}")
    if cone:
        tilt = finite_number("tilt", tilt, above=0.0, below=math.pi / 2)
    torsion = _torsion(torsion)
    if torsion != (0.0, 0.0) and not cone:
        raise ValueError(f"torsion applies to a tilt cone (give tilt), got torsion={torsion!r}")
    home = pose_vector(gsp.home)
    orientation = _triple("orientation", home[3:] if orientation is None else orientation, "(roll, pitch, yaw) in rad")
    position = _triple("position", home[:3] if position is None else position, "(x, y, z)")
    if cone:
        orientations = ((0.0, tilt), (0.0, 2 * math.pi), torsion)
    elif orientations is None:
        centre = orientation if workspace == "total-orientation" else home[3:]
        spread = DEFAULT_TILT if workspace == "total-orientation" else DEFAULT_ORIENTATION_RANGE
        widths = (spread, spread, 0.0 if workspace == "total-orientation" else spread)
        orientations = tuple((c - w, c + w) for c, w in zip(centre, widths))
    orientations = _ranges("orientations", orientations, closed=workspace == "total-orientation")
    centre_orientation = orientation if cone else tuple(0.5 * (lo + hi) for lo, hi in orientations)
    if box is None:
        box = workspace_box(gsp, orientation if workspace == "position" else centre_orientation)
    box = _ranges("box", box, closed=False)
    samples = _counts("samples", (DEFAULT_CONE_SAMPLES if cone else DEFAULT_SAMPLES) if samples is None else samples)
    if cone and samples[0] < 2:
        raise ValueError(f"samples of a tilt cone must have S_tilt >= 2 (tilt 0 and alpha at least), got {samples!r}")
    chunk_size = check_options(
        chunk_size=chunk_size, progress=progress, cache=cache, overwrite=overwrite, default_chunk=DEFAULT_CHUNK
    )
    dtype = dtype_of(dtype)
    grid, binned, edges = pose_grid(workspace, cells, box, orientation, position, orientations, samples, cone)
    if grid.size > MAX_POSES:
        raise ValueError(f"bins {cells} and samples {samples} give {grid.size:,} poses, more than 2^31 - 1; lower them")
    name = name if name is not None else (entry.name if entry is not None else gsp.name)
    key = {
        "kind": LAYOUT.kind,
        "platform": gsp.describe(),
        "failures": failures,
        "workspace": workspace,
        "grid": grid.describe(),
        "dtype": str(dtype),
    }
    if cone:
        key["orientation_set"] = {"tilt": tilt, "torsion": list(torsion), "centre": list(orientation)}

    def compute() -> PlatformMap:
        cone_set = (tilt, torsion, orientation) if cone else None
        result = _compute(gsp, failures, workspace, grid, binned, edges, dtype, int(chunk_size), progress, name,
                          cone_set)  # fmt: skip
        result.metadata["request"] = key
        return result

    return obtained(PlatformMap, key, compute, cache=cache, overwrite=overwrite)


def _compute(gsp, failures, workspace, grid, binned, edges, dtype, chunk_size, progress, name, cone) -> PlatformMap:
    start = time.perf_counter()
    centre = None if cone is None else as_pose(np.concatenate([np.zeros(3), cone[2]]))[1]
    carry = scan_poses(gsp, failures, grid, binned, dtype, chunk_size, progress, centre)
    worst, best = carry["k_worst"], carry["k_best"]
    reachable = np.isfinite(worst.value) & (worst.value > -np.inf)
    some = best.value > -np.inf  # the best over the set is -inf only where no pose of it is reachable

    def poses(payload):
        payload = payload.astype(np.float64)
        if centre is None:
            return payload
        # The grid's (tilt, azimuth, torsion) as the roll-pitch-yaw of every stored pose.
        r = tilt_matrix(payload[..., 3], payload[..., 4], payload[..., 5], centre)
        return np.concatenate([payload[..., :3], rpy_of(r)], axis=-1)

    worst_pose = np.where(reachable[..., None], poses(worst.payload[..., :6]), np.nan)
    best_pose = np.where(some[..., None], poses(best.payload), np.nan)
    # The sigmas the kernel computed at each cell's worst pose: k_worst is their minimum exactly.
    sigmas = worst.payload[..., 6:].astype(np.float64)
    sigmas[~reachable] = np.nan
    k_worst = np.where(reachable, sigmas.min(axis=-1), np.nan)

    def finite(extreme, where):
        return np.where(where, np.asarray(extreme.value, dtype=np.float64), np.nan)

    meta = provenance(dtype, time.perf_counter() - start)
    meta.update(
        chunk_size=engine.chunk_size_used(chunk_size, measures.cpu_chunk_limit(6)),
        grid_size=grid.size,
        **{k: v for k, v in engine.describe().items() if k != "devices"},
    )
    return PlatformMap(
        platform=gsp,
        failures=failures,
        workspace=workspace,
        grid=grid,
        binned=tuple(binned),
        edges=edges,
        reachable=reachable,
        reachable_any=some,
        k_worst=k_worst,
        k_best=finite(best, some),
        rho_worst=finite(carry["rho_worst"], reachable),
        rho_best=finite(carry["rho_best"], some),
        worst_pose=worst_pose,
        best_pose=best_pose,
        sigmas=sigmas,
        dtype=str(dtype),
        metadata=meta,
        name=name,
        cone=None if cone is None else (float(cone[0]), tuple(cone[1]), tuple(cone[2])),
    )
