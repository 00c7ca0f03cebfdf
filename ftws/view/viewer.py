"""The browser viewer: a viser server that shows a result in 3-D, with W(tau) and its volume live.

``viser`` is an optional extra (``pip install 'ftws[view]'``), imported
when a viewer starts, never by ``import ftws``.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import math
import threading
import time
from pathlib import Path

import numpy as np
from matplotlib import colormaps

from ftws.io.atomic import atomic_write
from ftws.view import browser
from ftws.view.scene import K_MEASURE, WORST_CASE, Mechanism, ViewScene, view_scene

HAVE_VISER = importlib.util.find_spec("viser") is not None
INSTALL_HINT = "pip install 'ftws[view]'"
COLORMAP = "viridis"
DEFAULT_PORT = 8080
# The slider's steps over [0, the largest value shown].
SLIDER_STEPS = 200
ARM_COLOR = (90, 90, 100)
TIP_COLOR = (220, 40, 40)
AXIS_COLOR = (60, 60, 60)


def require_viser():
    """The viser module, or an ImportError that says how to install it."""
    if not HAVE_VISER:
        raise ImportError(f"the ftws viewer needs viser: {INSTALL_HINT}")
    import viser  # deferred: viser brings a web server and its client, which `import ftws` must not load

    return viser


def colors_of(values: np.ndarray, vmax: float) -> np.ndarray:
    """(..., 3) uint8: ``values`` on the colour map over [0, ``vmax``]."""
    scaled = np.clip(np.asarray(values, float) / (vmax if vmax > 0 else 1.0), 0.0, 1.0)
    return (255 * np.asarray(colormaps[COLORMAP](scaled))[..., :3]).round().astype(np.uint8)


def _colorbar_html(label: str, vmax: float) -> str:
    stops = ", ".join("rgb({}, {}, {})".format(*rgb) for rgb in colors_of(np.linspace(0, vmax, 9), vmax))
    return (
        f'<div style="font-size:0.8em">{label}'
        f'<div style="height:12px;background:linear-gradient(to right, {stops})"></div>'
        f'<div style="display:flex;justify-content:space-between"><span>0</span><span>{vmax:.4g}</span></div></div>'
    )


def _link_rotation(direction: np.ndarray) -> np.ndarray:
    """The quaternion (w, x, y, z) that turns the z axis onto the unit vector ``direction``."""
    axis = np.cross([0.0, 0.0, 1.0], direction)
    s, c = np.linalg.norm(axis), direction[2]
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    half = 0.5 * math.atan2(s, c)
    return np.concatenate([[math.cos(half)], math.sin(half) * axis / s])


def _check_port(port) -> int:
    if isinstance(port, bool) or not isinstance(port, (int, np.integer)) or not 0 <= port <= 65535:
        raise ValueError(f"port must be an integer in 0 .. 65535 (0: any free port), got {port!r}")
    return int(port)


class Viewer:
    """A running viewer of one :class:`ftws.view.scene.ViewScene` (see :func:`ftws.view`).

    ``url`` the page to open; ``tau``, ``measure``, ``failure`` the GUI's
    current choices (settable from Python, the page follows; a tau above
    the largest value shows the largest); ``shown`` the
    W(tau) now drawn: its cell mask (N,), extent (volume, area or width)
    and share of the reachable cells'; ``picked`` the drawn point whose arm
    is shown; ``stop()`` shuts the server down.
    """

    def __init__(
        self, scene: ViewScene, *, host: str = "127.0.0.1", port: int = DEFAULT_PORT, urdf=None, verbose: bool = False
    ):
        viser = require_viser()
        if not isinstance(host, str) or not host:
            raise ValueError(f"host must be a host name or address, got {host!r}")
        self.scene = scene
        self._lock = threading.RLock()
        port = _check_port(port)
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner of its own; view() prints the URL
            self.server = viser.ViserServer(host=host, port=port, verbose=verbose)
        self.server.gui.set_panel_label("ftws")
        self.server.scene.set_up_direction("+z")
        reach = scene.reach
        target = np.asarray(scene.look_at, float)
        distance = scene.camera_scale * reach
        self.server.initial_camera.position = tuple(target + distance * np.array([1.4, -1.8, 1.2]))
        self.server.initial_camera.look_at = tuple(target)
        gui = self.server.gui
        gui.add_markdown(f"**{scene.title}**")
        if scene.notes:
            gui.add_markdown(scene.notes)
        self._measure = gui.add_dropdown("measure", scene.measures, initial_value=K_MEASURE)
        self._failure = gui.add_dropdown("failure", scene.failure_choices, initial_value=WORST_CASE)
        vmax = self._vmax()
        # K_opt is the envelope's peak, so a grid's best K lies at or (by rounding) just below it.
        start = min(scene.k_opt, vmax) if scene.k_opt is not None else 0.0
        self._tau = gui.add_slider("tau", min=0.0, max=vmax, step=vmax / SLIDER_STEPS, initial_value=start)
        self._colorbar = gui.add_html(_colorbar_html(self._value_label(), vmax))
        self._volume = gui.add_markdown("")
        # A solid of revolution hides its inside: open it at first (a planar annulus hides nothing).
        solid = bool((scene.turn != 0).any()) and scene.extent != "area"
        self._cutaway = gui.add_checkbox("cut away a quarter", initial_value=solid)
        self._picked_text = gui.add_markdown("")
        best = gui.add_button(f"show the {scene.robot_word} at the best cell")
        self._add_frame()
        self.picked = scene.best_point()
        try:
            self._urdf = None if urdf is None else self._add_urdf(Path(urdf))
        except BaseException:
            self.stop()  # a refused URDF leaves no server behind
            raise
        self.shown: tuple[np.ndarray, float, float] = (np.zeros(len(scene.cells), bool), 0.0, 0.0)
        self._redraw()
        self._draw_arm()
        self._measure.on_update(lambda _: self._new_measure())
        self._failure.on_update(lambda _: self._new_measure())
        self._tau.on_update(lambda _: self._redraw())
        self._cutaway.on_update(lambda _: self._redraw())
        best.on_click(lambda _: self._pick(scene.best_point(self.measure, self.failure)))
        self.server.scene.on_click()(self._on_click)

    # ------------------------------------------------------------ state
    @property
    def url(self) -> str:
        host = self.server.get_host()
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{self.server.get_port()}"

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def tau(self) -> float:
        return float(self._tau.value)

    @tau.setter
    def tau(self, value: float) -> None:
        if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value >= 0):
            raise ValueError(f"tau must be a finite number >= 0, got {value!r}")
        self._tau.value = min(float(value), self._tau.max)
        self._redraw()

    @property
    def measure(self) -> str:
        """One of the scene's ``measures``: K or the relative manipulability."""
        return str(self._measure.value)

    @measure.setter
    def measure(self, value: str) -> None:
        if value not in self.scene.measures:
            raise ValueError(f"measure must be one of {self.scene.measures}, got {value!r}")
        self._measure.value = value
        self._new_measure()

    @property
    def failure(self) -> int:
        """0: the worst case over the failure sets; j: the scene's ``failure_sets[j - 1]``."""
        return self.scene.failure_choices.index(self._failure.value)

    @failure.setter
    def failure(self, value: int) -> None:
        choices = self.scene.failure_choices
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < len(choices):
            raise ValueError(f"failure must be 0 (the worst case) .. {len(choices) - 1}, got {value!r}")
        self._failure.value = choices[value]
        self._new_measure()

    def stop(self) -> None:
        """Shut the server down (its port is free again when this returns)."""
        with contextlib.redirect_stdout(io.StringIO()):  # viser's "Server stopped"
            self.server.stop()

    def wait(self) -> None:
        """Serve until interrupted (Ctrl-C), then stop."""
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
        finally:
            self.stop()

    def html(self) -> str:
        """The scene as one self-contained HTML page (viser's client inlined): opens offline, without the GUI."""
        return self.server.scene.as_html()

    def drawn_colors(self, most: int = 64) -> np.ndarray:
        """(K, 3) uint8, K <= ``most``: colours of the cells now drawn (what a screenshot of the page must show)."""
        shown = self._shown_points(self.shown[0])
        values = self.scene.values(self.measure, self.failure)[self.scene.owner[shown]]
        return np.unique(colors_of(np.unique(values)[:: max(1, len(np.unique(values)) // most)], self._tau.max), axis=0)

    # ------------------------------------------------------------ drawing
    def _vmax(self) -> float:
        values = self.scene.values(self.measure, self.failure)
        top = float(np.nanmax(values)) if np.isfinite(values).any() else 1.0
        return top if top > 0 else 1.0

    def _value_label(self) -> str:
        unit = self.scene.k_unit if self.measure == K_MEASURE else "unitless"
        return f"{self.measure}, {self._failure.value} ({unit})"

    def _new_measure(self) -> None:
        with self._lock:
            vmax = self._vmax()
            self._tau.max = vmax
            self._tau.step = vmax / SLIDER_STEPS
            if self._tau.value > vmax:
                self._tau.value = vmax
            self._colorbar.content = _colorbar_html(self._value_label(), vmax)
            self._redraw()

    def _shown_points(self, mask: np.ndarray) -> np.ndarray:
        shown = mask[self.scene.owner]
        if self._cutaway.value:
            x, y = self.scene.points[:, 0], self.scene.points[:, 1]
            shown &= ~((x > 0) & (y < 0))
        return shown

    def _redraw(self) -> None:
        with self._lock:
            scene = self.scene
            mask, extent, share = scene.region(self.tau, self.measure, self.failure)
            self.shown = (mask, extent, share)
            shown = self._shown_points(mask)
            values = scene.values(self.measure, self.failure)
            if shown.any():
                self.server.scene.add_point_cloud(
                    "/cells",
                    points=scene.points[shown].astype(np.float32),
                    colors=colors_of(values[scene.owner[shown]], self._tau.max),
                    point_size=scene.point_size,
                    point_shape="square",
                    precision="float32",
                )
            else:
                self.server.scene.remove_by_name("/cells")
            unit = scene.extent_unit or {"volume": "length^3", "area": "length^2", "width": "length"}[scene.extent]
            self._volume.content = (
                f"W(tau = {self.tau:.4g}): {scene.extent} **{extent:.4g}** {unit}, "
                f"{100 * share:.1f} % of the reachable {scene.extent} ({int(mask.sum())} of {len(mask)} cells)"
            )

    def _add_frame(self) -> None:
        reach = self.scene.reach
        scene = self.server.scene
        length = float(f"{0.25 * reach:.2g}")
        scene.add_frame("/base", axes_length=length, axes_radius=0.01 * reach)
        for axis, name in enumerate("xyz"):
            tip = np.zeros(3)
            tip[axis] = 1.15 * length
            scene.add_label(f"/base/{name}", name, position=tuple(tip))
        spacing = 10 ** math.floor(math.log10(reach / 2))
        scene.add_grid(
            "/grid", width=2 * reach, height=2 * reach, cell_size=spacing / 10, section_size=spacing, plane="xy"
        )
        self.server.gui.add_markdown(
            f"base frame: x red, y green, z blue, {length:g} long; grid in z = 0: {spacing:g} per section, "
            f"{spacing / 10:g} per cell (the {self.scene.robot_word}'s length unit)"
        )
        for i, (label, start, end) in enumerate(self.scene.axes):
            scene.add_line_segments(
                f"/axes/{i}", points=np.array([[start, end]], np.float32), colors=AXIS_COLOR, thickness=0.005 * reach
            )
            scene.add_label(f"/axes/{i}/label", label, position=tuple(end))

    def _draw_mechanism(self, mechanism: Mechanism) -> None:
        """Draw the scene's own mechanism (a platform's struts and polygons) at the picked point."""
        draw = self.server.scene
        draw.remove_by_name("/arm")
        for i, ((a, b), radius, color) in enumerate(zip(mechanism.segments, mechanism.radii, mechanism.colors)):
            length = float(np.linalg.norm(b - a))
            if length > 1e-9 * self.scene.reach:
                draw.add_cylinder(
                    f"/arm/link{i + 1}",
                    radius=float(radius),
                    height=length,
                    color=tuple(int(c) for c in color),
                    wxyz=_link_rotation((b - a) / length),
                    position=0.5 * (a + b),
                )
        for i, joint in enumerate(mechanism.joints):
            draw.add_icosphere(f"/arm/joint{i + 1}", radius=0.025 * self.scene.reach, color=ARM_COLOR, position=joint)
        self._picked_text.content = mechanism.text

    def _draw_arm(self) -> None:
        scene = self.scene
        mechanism = scene.mechanism(self.picked)
        if mechanism is not None:
            self._draw_mechanism(mechanism)
            return
        q = scene.configuration_at(self.picked)
        links = scene.links(q)
        radius = 0.02 * scene.reach
        self.server.scene.remove_by_name("/arm")
        for i, (a, b) in enumerate(links):
            self.server.scene.add_icosphere(f"/arm/joint{i + 1}", radius=2 * radius, color=ARM_COLOR, position=a)
            length = float(np.linalg.norm(b - a))
            if length > 1e-9 * scene.reach:
                self.server.scene.add_cylinder(
                    f"/arm/link{i + 1}",
                    radius=radius,
                    height=length,
                    color=ARM_COLOR,
                    wxyz=_link_rotation((b - a) / length),
                    position=0.5 * (a + b),
                )
        if self._urdf is not None:
            meshes, index = self._urdf
            cfg = np.zeros(len(meshes.get_actuated_joint_names()))
            cfg[index] = q
            meshes.update_cfg(cfg)
        tip = links[-1, 1]
        self.server.scene.add_icosphere("/arm/tip", radius=2 * radius, color=TIP_COLOR, position=tip)
        cell = scene.owner[self.picked]
        value = scene.values(self.measure, self.failure)[cell]
        self._picked_text.content = (
            f"arm at tip ({', '.join(f'{c:.3g}' for c in tip)}): {self.measure} = {value:.4g}; "
            f"q = ({', '.join(f'{a:.3f}' for a in q)}) rad"
        )

    def _add_urdf(self, path: Path):
        """The URDF's meshes (viser's ``ViserUrdf``) and where the result's joints sit in its joint order."""
        names = getattr(self.scene.robot, "joint_names", None)
        if names is None:
            raise ValueError(f"urdf {path}: the result's robot did not come from a URDF (it has no joint names)")
        if not path.is_file():
            raise ValueError(f"urdf {path}: no such file")
        from viser.extras import ViserUrdf  # deferred with viser (and yourdfpy, which it needs)

        try:
            meshes = ViserUrdf(self.server, path, root_node_name="/urdf")
        except Exception as exc:  # yourdfpy raises many kinds for a malformed file
            raise ValueError(f"urdf {path}: cannot read it ({type(exc).__name__}: {exc})") from None
        actuated = list(meshes.get_actuated_joint_names())
        missing = [name for name in names if name not in actuated]
        if missing:  # the caller stops the server, meshes and all
            raise ValueError(f"urdf {path} has no joints {', '.join(missing)} of the result's robot")
        return meshes, [actuated.index(name) for name in names]

    def _pick(self, point: int | None) -> None:
        if point is None:
            return
        with self._lock:
            self.picked = point
            self._draw_arm()

    def _on_click(self, event) -> None:
        shown = self._shown_points(self.shown[0])
        self._pick(self.scene.pick(event.ray_origin, event.ray_direction, shown))


def view(
    result_or_path, *, port: int = DEFAULT_PORT, host: str = "127.0.0.1", urdf=None, block: bool = True, verbose=True
):
    """Show a result in 3-D in the browser: a local viser server at ``http://host:port``.

    ``result_or_path``: a :class:`ftws.MaxKVoxels`, :class:`ftws.MaxKMap`
    (its (rho, z) cells revolved about the base z axis) or
    :class:`ftws.MaxKCurve` (each bin's best tip swept about the base z axis,
    so W(tau) is the annulus or its solid of revolution), a
    :class:`ftws.PlatformMap` (its reachable cells, K_k and the relative
    manipulability at each cell's worst pose, the platform drawn at the
    picked cell's pose: struts from a_i to the posed b_i, the critical ones
    red, base and platform polygons; an orientation map's cells over roll,
    pitch, yaw axes in degrees beside the platform), or the path of such a
    result file.  The page shows the cells reached as a cloud of
    boxes coloured by the chosen measure (K, the sigma_min of the reduced
    Jacobian in length per radian, or the relative manipulability, unitless,
    at each cell's max-K configuration; worst case over the failure sets or
    one failure set's), a colour bar, a slider for tau showing only W(tau)
    with its volume (area for a planar arm), the base frame with axes and a
    grid in the robot's length unit, and the arm (links as cylinders) at the
    configuration of the cell last clicked (at first the best one).

    ``port``: default 8080 (0: any free port; a taken one moves to the next
    free one, see the returned ``url``); ``host``: default ``127.0.0.1``
    (this machine only).  ``urdf``: the URDF file the result's robot was
    read from (:func:`ftws.load_urdf`, its root link the chain's base): its
    visual meshes are drawn at the picked configuration too (mesh files that
    do not exist are left out; needs ``yourdfpy``).  ``block``: serve until Ctrl-C, then stop (default);
    False returns the running :class:`ftws.view.viewer.Viewer` at once (call
    its ``stop()``).  ``verbose``: print the URL.  Needs ``viser``
    (``pip install 'ftws[view]'``); an ImportError says so otherwise.
    """
    viewer = Viewer(view_scene(result_or_path), host=host, port=port, urdf=urdf, verbose=False)
    if verbose:
        print(f"ftws viewer: {viewer.url} (Ctrl-C stops it)" if block else f"ftws viewer: {viewer.url}", flush=True)
    if block:
        viewer.wait()
    return viewer


def write_html(viewer: Viewer, path) -> Path:
    """Write the viewer's scene as a self-contained HTML page (atomically) and return the path."""
    path = Path(path)
    page = viewer.html()
    with atomic_write(path, suffix=".html") as tmp:
        Path(tmp).write_text(page, encoding="utf-8")
    return path


def screenshot(viewer: Viewer, path, *, size=(1200, 900), timeout: float = 60.0) -> Path:
    """Photograph the viewer's page in headless Chromium once its cells are drawn; write the PNG ``path``.

    ``size`` (width, height) pixels; ``timeout`` seconds to wait for the page and its cells.  A
    RuntimeError says what to install when Playwright or Chromium is missing.
    """
    path = Path(path)
    with browser.page(viewer.url, size=size, timeout=timeout) as tab:
        colors = viewer.drawn_colors()
        shot = browser.wait_for_colors(tab, colors, timeout if len(colors) else 2.0)
    with atomic_write(path, suffix=".png") as tmp:
        Path(tmp).write_bytes(shot)
    return path
