"""What the viewer draws of a result, in numpy only: cells, their measures and volumes, points to show, arms.

A :class:`ViewScene` is independent of the browser: the viewer
(:mod:`ftws.view.viewer`) turns it into viser scene nodes, and the tests
check it against the result it came from.  A result type is drawn by the
builder registered for it in :data:`BUILDERS` (voxel maps, (rho, z) maps
revolved about the base z axis, max-K curves revolved into their annuli, a
Gough-Stewart platform's pose-workspace maps); another kind of result
registers its own builder with :func:`register` and, when it draws
something other than a serial arm, returns a scene whose ``mechanism(point)``
gives the :class:`Mechanism` to draw (as :class:`PlatformScene` does).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ftws.kernel.measures import failure_label, relative_manipulability
from ftws.kinematics.forward import joint_positions, position
from ftws.kinematics.robots import DH, Planar
from ftws.platforms.model import StewartPlatform
from ftws.results.binned import MaxKMap, MaxKVoxels
from ftws.results.curve import MaxKCurve
from ftws.results.kinds import load
from ftws.results.platform import PlatformMap

# Points drawn for a solid of revolution, at most: enough for a smooth solid, few enough for a browser.
MAX_POINTS = 100_000

K_MEASURE = "K (sigma_min)"
RHO_MEASURE = "relative manipulability"
WORST_CASE = "worst case (K_k)"


@dataclasses.dataclass
class Mechanism:
    """What is drawn of a mechanism at one pose: ``segments`` (S, 2, 3) drawn as cylinders of ``radii`` (S,)
    in ``colors`` (S, 3) uint8, spheres at ``joints`` (J, 3), and ``text``, a line saying what is shown."""

    segments: np.ndarray
    radii: np.ndarray
    colors: np.ndarray
    joints: np.ndarray
    text: str


@dataclasses.dataclass
class ViewScene:
    """A result as the viewer draws it.

    Cells (N of them, the result's bins that some configuration reaches):
    ``cells`` (N, 3) centres in the base frame (length unit), ``volumes``
    (N,) what each cell adds to W(tau) (``extent`` says which: "volume" in
    length^3, "area" in length^2 for a planar arm, "width" in length for a
    spatial max-K curve, whose W(tau) is a set of distances), ``sigmas``
    (N, C) the sigma_min of the Jacobian without each of the C
    ``failure_sets`` at ``configurations`` (N, n, radians), K the minimum
    over the C columns.  Drawn points (P of them): ``points`` (P, 3),
    ``owner`` (P,) the cell each belongs to, ``turn`` (P,) radians added to
    joint 1 to move the cell's configuration onto the point (nonzero where a
    cell stands for a ring about the base z axis), ``point_size`` in length.
    ``reach`` the arm's reach bound (sets the axes), ``k_opt`` the design's
    optimal K when known (the slider's start), ``title`` a line for the page.
    ``k_unit`` the unit of K and ``extent_unit`` that of W(tau)'s extent
    (None: length^3, length^2 or length as ``extent`` says); ``robot_word``
    what the page calls the mechanism ("arm"), ``notes`` a line saying what
    is drawn, ``axes`` extra labelled axes (label, start (3,), end (3,)) for
    a cloud that is not over positions; ``look_at`` the point the camera
    first looks at, from ``camera_scale`` times its usual distance.
    """

    title: str
    robot: object
    failures: int
    failure_sets: tuple[tuple[int, ...], ...]
    cells: np.ndarray
    volumes: np.ndarray
    sigmas: np.ndarray
    configurations: np.ndarray
    points: np.ndarray
    owner: np.ndarray
    turn: np.ndarray
    point_size: float
    reach: float
    extent: str = "volume"
    k_opt: float | None = None
    k_unit: str = "length/rad"
    extent_unit: str | None = None
    robot_word: str = "arm"
    notes: str = ""
    axes: tuple[tuple[str, np.ndarray, np.ndarray], ...] = ()
    look_at: tuple[float, float, float] = (0.0, 0.0, 0.0)
    camera_scale: float = 1.0
    _rho: np.ndarray | None = dataclasses.field(default=None, repr=False)

    @property
    def failure_choices(self) -> list[str]:
        """The failure selector's entries: the worst case, then each failure set (``failure_sets`` order)."""
        return [WORST_CASE] + [failure_label(f) for f in self.failure_sets]

    @property
    def measures(self) -> list[str]:
        return [K_MEASURE, RHO_MEASURE]

    def values(self, measure: str = K_MEASURE, failure: int = 0) -> np.ndarray:
        """(N,): the ``measure`` per cell for ``failure`` (0: the worst case, j: ``failure_sets[j - 1]``).

        K: sigma_min of the reduced Jacobian (length per radian); relative
        manipulability: sqrt(det(^F J ^F J^T) / det(J J^T)) (unitless), both at
        the cell's max-K configuration (relative manipulability is computed
        there, once, when first asked for).
        """
        if measure == K_MEASURE:
            table = self.sigmas
        elif measure == RHO_MEASURE:
            table = self.relative_manipulability()
        else:
            raise ValueError(f"measure must be one of {self.measures}, got {measure!r}")
        if not 0 <= failure <= table.shape[1]:
            raise ValueError(f"failure must be 0 (the worst case) .. {table.shape[1]}, got {failure!r}")
        return table.min(axis=1) if failure == 0 else table[:, failure - 1]

    def relative_manipulability(self) -> np.ndarray:
        """(N, C): the relative manipulability of each failure set at the cells' configurations."""
        if self._rho is None:
            self._rho = np.asarray(relative_manipulability(self.robot, self.configurations, self.failures), float)
        return self._rho

    def region(self, tau: float, measure: str = K_MEASURE, failure: int = 0) -> tuple[np.ndarray, float, float]:
        """W(tau) = the cells whose value is >= tau: their mask (N,), total ``extent`` and share of all cells'."""
        if not (isinstance(tau, (int, float, np.floating)) and math.isfinite(tau)):
            raise ValueError(f"tau must be a finite number, got {tau!r}")
        mask = self.values(measure, failure) >= tau
        total = float(self.volumes.sum())
        inside = float(self.volumes[mask].sum())
        return mask, inside, inside / total if total > 0 else float("nan")

    def configuration_at(self, point: int) -> np.ndarray:
        """(n,): the configuration drawn for drawn point ``point``: its cell's, joint 1 turned onto the point."""
        q = np.array(self.configurations[self.owner[point]], float)
        if self.turn[point] != 0:
            q[0] = np.angle(np.exp(1j * (q[0] + self.turn[point])))  # the turned joint 1 in (-pi, pi]
        return q

    def arm_points(self, q) -> np.ndarray:
        """(n + 1, 3): the joint origins and the tip at ``q``, in the base frame (z = 0 for a planar arm)."""
        p = np.asarray(joint_positions(self.robot, np.asarray(q, float)), float)
        return np.pad(p, ((0, 0), (0, 3 - p.shape[1])))

    def links(self, q) -> np.ndarray:
        """(S, 2, 3): the segments drawn as cylinders for the mechanism at ``q``, the last one ending at the tip.

        A serial arm's links, joint origin to joint origin (:meth:`arm_points`); a scene of another
        mechanism (a platform's struts) overrides this.
        """
        p = self.arm_points(q)
        return np.stack([p[:-1], p[1:]], axis=1)

    def mechanism(self, point: int) -> Mechanism | None:
        """What to draw of a mechanism other than a serial arm at drawn point ``point`` (None: the arm's links)."""
        return None

    def best_point(self, measure: str = K_MEASURE, failure: int = 0, azimuth: float = -math.pi / 4) -> int:
        """A drawn point of the cell with the largest value (the arm drawn when the page opens).

        Of a ring's points, the one nearest ``azimuth`` (radians about z; default -pi/4, the middle of
        the quarter the viewer cuts away, so that the arm there is in plain view).
        """
        values = self.values(measure, failure)
        best = np.flatnonzero(self.owner == int(np.argmax(np.where(np.isfinite(values), values, -np.inf))))
        offset = np.angle(np.exp(1j * (np.arctan2(self.points[best, 1], self.points[best, 0]) - azimuth)))
        return int(best[np.argmin(np.abs(offset))])

    def pick(self, origin, direction, shown: np.ndarray) -> int | None:
        """The drawn point nearest the ray ``origin`` + t ``direction`` (t > 0) among ``shown`` (P,) bool.

        Points within a point size of the ray compete by their distance along it (the first one hit wins);
        None when no shown point is that close.
        """
        origin, direction = np.asarray(origin, float), np.asarray(direction, float)
        direction = direction / np.linalg.norm(direction)
        rel = self.points - origin
        along = rel @ direction
        off = np.linalg.norm(rel - along[:, None] * direction, axis=1)
        hit = shown & (along > 0) & (off <= self.point_size)
        if not hit.any():
            return None
        return int(np.flatnonzero(hit)[np.argmin(along[hit])])


Builder = Callable[[Any], ViewScene]
BUILDERS: dict[type, Builder] = {}


def register(cls: type, builder: Builder) -> None:
    """Draw results of type ``cls`` with ``builder(result) -> ViewScene`` (the extension point of new kinds)."""
    BUILDERS[cls] = builder


def view_scene(result_or_path) -> ViewScene:
    """The :class:`ViewScene` of a result, or of the result file at a path (:func:`ftws.load`)."""
    result = (
        load(result_or_path)
        if isinstance(result_or_path, (str, bytes)) or hasattr(result_or_path, "__fspath__")
        else result_or_path
    )
    for cls, builder in BUILDERS.items():
        if isinstance(result, cls):
            return builder(result)
    known = ", ".join(sorted(cls.__name__ for cls in BUILDERS))
    raise TypeError(f"result must be one of {known} (or a path to one), got a {type(result).__name__}")


def _title(result, what: str) -> str:
    name = result.name or type(result.robot).__name__
    return f"{name}: {what}, k = {result.failures}"


# ------------------------------------------------------------ the builders
def _voxel_scene(v: MaxKVoxels) -> ViewScene:
    inside = np.flatnonzero(v.reachable.ravel())
    x, y, z = np.meshgrid(*v.centres, indexing="ij")
    cells = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)[inside]
    n = v.robot.n_joints
    return ViewScene(
        title=_title(v, "max-K voxels"),
        robot=v.robot,
        failures=v.failures,
        failure_sets=v.failure_sets,
        cells=cells,
        volumes=v.cell_volumes.ravel()[inside],
        sigmas=v.sigmas.reshape(-1, v.sigmas.shape[-1])[inside].astype(float),
        configurations=v.argmax_q.reshape(-1, n)[inside].astype(float),
        points=cells,
        owner=np.arange(len(inside)),
        turn=np.zeros(len(inside)),
        point_size=float(min(np.diff(e).min() for e in v.edges)),
        reach=float(v.robot.reach()),
        k_opt=v.k_opt,
    )


def _rings(rho: np.ndarray, z: np.ndarray, spacing: float, max_points: int = MAX_POINTS):
    """Points on the circles of radius ``rho`` (N,) at heights ``z`` about the z axis, about ``spacing`` apart.

    Returns points (P, 3), the circle each lies on (P,) and its azimuth (P,); the spacing grows where
    ``max_points`` would be passed.
    """
    per_ring = np.maximum(1, np.ceil(2 * np.pi * rho / spacing)).astype(int)
    if per_ring.sum() > max_points:
        per_ring = np.maximum(1, np.ceil(per_ring * max_points / per_ring.sum())).astype(int)
    owner = np.repeat(np.arange(len(rho)), per_ring)
    start = np.cumsum(per_ring) - per_ring
    phi = 2 * np.pi * (np.arange(len(owner)) - start[owner]) / per_ring[owner]
    r = rho[owner]
    return np.stack([r * np.cos(phi), r * np.sin(phi), z[owner]], axis=1), owner, phi


def _map_scene(m: MaxKMap) -> ViewScene:
    rho_c, z_c = m.centres
    inside = np.flatnonzero(m.reachable.ravel())
    rho, z = (a.ravel()[inside] for a in np.meshgrid(rho_c, z_c, indexing="ij"))
    n = m.robot.n_joints
    q = m.argmax_q.reshape(-1, n)[inside].astype(float)
    spacing = float(min(np.diff(m.rho_edges).min(), np.diff(m.z_edges).min()))
    points, owner, phi = _rings(rho, z, spacing)
    # The stored configurations hold joint 1 at 0; their tips lie at some azimuth, which the turn corrects.
    tips = np.asarray(position(m.robot, q), float)
    turn = phi - np.arctan2(tips[:, 1], tips[:, 0])[owner]
    return ViewScene(
        title=_title(m, "max-K map over (rho, z), revolved about z"),
        robot=m.robot,
        failures=m.failures,
        failure_sets=m.failure_sets,
        cells=np.stack([rho, np.zeros_like(rho), z], axis=1),
        volumes=m.cell_volumes.ravel()[inside],
        sigmas=m.sigmas.reshape(-1, m.sigmas.shape[-1])[inside].astype(float),
        configurations=q,
        points=points,
        owner=owner,
        turn=turn,
        point_size=spacing,
        reach=float(m.robot.reach()),
        k_opt=m.k_opt,
    )


def _curve_scene(c: MaxKCurve) -> ViewScene:
    inside = np.flatnonzero(np.isfinite(c.max_k))
    q = c.argmax_q[inside].astype(float)
    tips = np.asarray(position(c.robot, q), float)
    tips = np.pad(tips, ((0, 0), (0, 3 - tips.shape[1])))
    edges = c.bin_edges
    planar = isinstance(c.robot, Planar)
    revolve = c.center is None and isinstance(c.robot, (Planar, DH)) and c.robot.free_first_joint
    width = float(np.diff(edges).min())
    if revolve:
        # Joint 1 turns the whole arm about the base z axis, K unchanged: each bin's best tip sweeps a circle.
        points, owner, phi = _rings(np.hypot(tips[:, 0], tips[:, 1]), tips[:, 2], width)
        turn = phi - np.arctan2(tips[:, 1], tips[:, 0])[owner]
    else:
        points, owner, turn = tips, np.arange(len(inside)), np.zeros(len(inside))
    if planar:
        volumes, extent = np.pi * (edges[inside + 1] ** 2 - edges[inside] ** 2), "area"
    else:
        volumes, extent = np.diff(edges)[inside], "width"
    return ViewScene(
        title=_title(c, "max-K curve, W(tau) revolved about z" if revolve else "max-K curve, best tips"),
        robot=c.robot,
        failures=c.failures,
        failure_sets=c.failure_sets,
        cells=tips,
        volumes=volumes,
        sigmas=c.sigmas[inside].astype(float),
        configurations=q,
        points=points,
        owner=owner,
        turn=turn,
        point_size=width,
        reach=float(c.robot.reach()),
        extent=extent,
        k_opt=c.k_opt,
    )


STRUT_COLOR = np.array([90, 90, 100], np.uint8)
CRITICAL_COLOR = np.array([220, 40, 40], np.uint8)
BASE_COLOR = np.array([40, 40, 40], np.uint8)
PLATFORM_COLOR = np.array([40, 90, 200], np.uint8)


def _polygon(points: np.ndarray, frame_points: np.ndarray) -> np.ndarray:
    """(V, 2, 3): the closed polygon through ``points`` (V, 3), ordered by the angle of ``frame_points``
    (the same points in their own frame, whose z axis the polygon winds about)."""
    centre = frame_points.mean(axis=0)
    order = np.argsort(np.arctan2(frame_points[:, 1] - centre[1], frame_points[:, 0] - centre[0]))
    loop = points[order]
    return np.stack([loop, np.roll(loop, -1, axis=0)], axis=1)


@dataclasses.dataclass
class PlatformScene(ViewScene):
    """The scene of a :class:`ftws.PlatformMap`: its reachable cells, and the platform at a cell's pose.

    ``configurations`` (N, 6) are the cells' worst poses [x, y, z, roll,
    pitch, yaw] (the pose attaining K_k; radians), ``sigmas`` (N, C) the
    reduced sigma_6 there; K is unitless (M's rows [u, (R b) x u / L]).  The
    worst-case relative manipulability of a cell is the map's ``rho_worst``
    (the worst over its set of orientations in a total-orientation map), a
    failure set's the one at the worst pose.  Over positions the cloud is
    drawn where the cells are; an orientation map's cells (roll, pitch, yaw)
    are drawn beside the platform, ``angle_scale`` length units per degree
    from ``angle_origin`` (the cloud's (0, 0, 0) degrees), with labelled
    axes.
    """

    result: PlatformMap | None = None
    angle_scale: float | None = None
    angle_origin: np.ndarray | None = None
    rho_worst: np.ndarray | None = None

    @property
    def failure_choices(self) -> list[str]:
        """As :attr:`ViewScene.failure_choices`; with k = 0 the one failure set is no strut failure."""
        return super().failure_choices if self.failures else [WORST_CASE, "no strut failure"]

    @property
    def platform(self) -> StewartPlatform:
        """The scene's robot, a :class:`ftws.StewartPlatform`."""
        assert isinstance(self.robot, StewartPlatform)
        return self.robot

    def values(self, measure: str = K_MEASURE, failure: int = 0) -> np.ndarray:
        """As :meth:`ViewScene.values`; the relative manipulability's worst case is the map's ``rho_worst``."""
        if measure == RHO_MEASURE and failure == 0 and self.rho_worst is not None:
            return self.rho_worst
        return super().values(measure, failure)

    def relative_manipulability(self) -> np.ndarray:
        """(N, C): ^F rho of each failure set at the cells' worst poses (numpy, float64)."""
        if self._rho is None:
            rho = self.platform.relative_manipulability(self.configurations, self.failures)
            self._rho = np.asarray(rho, float).reshape(len(self.configurations), -1)
        return self._rho

    def configuration_at(self, point: int) -> np.ndarray:
        """(6,): the pose drawn for drawn point ``point``, its cell's worst pose."""
        return np.array(self.configurations[self.owner[point]], float)

    def strut_ends(self, pose) -> tuple[np.ndarray, np.ndarray]:
        """(a (n, 3), p + R b (n, 3)): the struts' base and platform ends at ``pose``, in the base frame."""
        lengths, u, _ = self.platform.struts(pose)
        return np.array(self.platform.base, float), self.platform.base + lengths[:, None] * u

    def critical_struts(self, point: int) -> tuple[int, ...]:
        """The failure set (0-based struts) attaining K_k at ``point``'s cell (empty when k = 0)."""
        return self.failure_sets[int(np.argmin(self.sigmas[self.owner[point]]))]

    def links(self, q) -> np.ndarray:
        """(n, 2, 3): the struts at pose ``q``, from a_i to the posed b_i."""
        a, b = self.strut_ends(q)
        return np.stack([a, b], axis=1)

    def mechanism(self, point: int) -> Mechanism:
        """The platform at ``point``'s pose: struts (the critical ones red), base and platform polygons."""
        gsp = self.platform
        pose = self.configuration_at(point)
        a, b = self.strut_ends(pose)
        n = gsp.n_struts
        critical = self.critical_struts(point)
        base_loop = _polygon(a, gsp.base)
        platform_loop = _polygon(b, gsp.platform)
        radius = 0.012 * self.reach
        segments = np.concatenate([np.stack([a, b], axis=1), base_loop, platform_loop])
        failed = np.isin(np.arange(n), critical)
        colors = np.concatenate([
            np.where(failed[:, None], CRITICAL_COLOR, STRUT_COLOR),
            np.broadcast_to(BASE_COLOR, (n, 3)),
            np.broadcast_to(PLATFORM_COLOR, (n, 3)),
        ]).astype(np.uint8)  # fmt: skip
        radii = np.concatenate([np.where(failed, 1.6 * radius, radius), np.full(2 * n, 0.6 * radius)])
        cell = self.owner[point]
        k = self.values(K_MEASURE)[cell]
        which = "no strut failure" if not critical else failure_label(critical).replace("F = ", "critical struts ")
        measure = f"K_{self.failures}" if self.failures else "sigma_6"
        angles = ", ".join(f"{math.degrees(x):.3g}" for x in pose[3:])
        text = (
            f"platform at ({', '.join(f'{x:.3g}' for x in pose[:3])}), roll, pitch, yaw ({angles}) deg: "
            f"{measure} = {k:.4g}, {which}{' (red)' if critical else ''}; lengths "
            f"{', '.join(f'{x:.3g}' for x in gsp.strut_lengths(pose))}"
        )
        return Mechanism(segments, radii, colors, np.concatenate([a, b]), text)


def _platform_reach(gsp) -> float:
    home = gsp.home[:3, 3] + gsp.platform @ gsp.home[:3, :3].T
    return float(max(np.linalg.norm(gsp.base, axis=1).max(), np.linalg.norm(home, axis=1).max()))


def _platform_scene(m: PlatformMap) -> PlatformScene:
    gsp = m.platform
    inside = np.flatnonzero(m.reachable.ravel())
    grids = np.meshgrid(*m.centres, indexing="ij")
    cells = np.stack([g.ravel() for g in grids], axis=1)[inside]
    reach = _platform_reach(gsp)
    sizes = [float(np.diff(e).min()) for e in m.edges]
    axes: tuple = ()
    notes = f"cells over ({', '.join(m.axes)}) in the platform's length unit, at the cells' worst poses"
    points, scale, origin = cells, None, None
    if m.workspace == "orientation":
        # Angles are no positions: the cloud goes beside the platform, on axes of degrees.
        spans = [math.degrees(e[-1] - e[0]) for e in m.edges]
        scale = reach / max(spans)
        lows = np.array([math.degrees(e[0]) for e in m.edges])
        # On -x, which the opening camera shows on the left, clear of the control panel.
        origin = np.array([-2.2 * reach, 0.0, 0.0]) - scale * (lows + 0.5 * np.array(spans))
        points = origin + scale * np.degrees(cells)
        corner = origin + scale * lows
        axes = tuple(
            (f"{name} {lo:.3g}..{lo + span:.3g} deg", corner, corner + scale * span * np.eye(3)[i])
            for i, (name, lo, span) in enumerate(zip(m.axes, lows, spans))
        )
        sizes = [scale * math.degrees(s) for s in sizes]
        notes = (
            "orientation map: the cells are drawn over roll, pitch, yaw axes in degrees "
            f"({1 / scale:.3g} deg per length unit) beside the platform, which is drawn at the picked cell's pose "
            f"(at position {', '.join(f'{x:.3g}' for x in m.grid.lower[:3])})"
        )
    elif m.workspace == "total-orientation":
        notes = (
            "total-orientation map: cells over (x, y, z) reachable at every orientation of the set; "
            "each cell's values are the worst over the set, the platform is drawn at the worst orientation"
        )
    volumes = m.cell_volumes.ravel()[inside]
    return PlatformScene(
        title=f"{m.name or repr(gsp)}: {m.workspace} workspace, k = {m.failures}",
        robot=gsp,
        failures=m.failures,
        failure_sets=m.failure_sets,
        cells=cells,
        volumes=volumes,
        sigmas=m.sigmas.reshape(-1, m.sigmas.shape[-1])[inside].astype(float),
        configurations=m.worst_pose.reshape(-1, 6)[inside].astype(float),
        points=points,
        owner=np.arange(len(inside)),
        turn=np.zeros(len(inside)),
        point_size=min(sizes),
        reach=reach,
        k_unit="unitless: M's rows [u, (R b) x u / L]",
        extent_unit="rad^3" if m.workspace == "orientation" else "length^3",
        robot_word="platform",
        notes=notes,
        axes=axes,
        result=m,
        angle_scale=scale,
        angle_origin=origin,
        rho_worst=m.rho_worst.ravel()[inside].astype(float),
        look_at=(-0.7 * reach, 0.0, 0.0) if m.workspace == "orientation" else (0.0, 0.0, 0.0),
        camera_scale=1.5 if m.workspace == "orientation" else 1.0,
    )


register(MaxKVoxels, _voxel_scene)
register(MaxKMap, _map_scene)
register(MaxKCurve, _curve_scene)
register(PlatformMap, _platform_scene)
