"""The browser viewer (ftws view): its scenes against the results and numpy, and the page in headless Chromium."""

import dataclasses
import itertools
import math
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import ftws
from ftws.cli.main import main
from ftws.view import browser, viewer
from ftws.view.scene import K_MEASURE, RHO_MEASURE, view_scene

F64 = np.float64
RESULTS = Path(__file__).resolve().parent.parent / "results"

# Joint 1 limited, so every joint is gridded and the voxels are a real 3-D map (as in test_voxels.py).
ARM = ftws.DH(
    d=[0.3, 0.1, -0.2, 0.15], a=[0.2, 1.0, 0.8, 0.6], alpha=[1.5, -0.7, 1.2, 0.0], offset=[0.05, 0.1, 0.2, 0],
    limits=[(-1.0, 2.0), (-2.0, 2.5), None, None],
)  # fmt: skip

PLATFORM_FILE = RESULTS / "ogsp-4-4-platform-position-k1.h5"

needs_viser = pytest.mark.skipif(not viewer.HAVE_VISER, reason="viser is not installed (pip install 'ftws[view]')")


@pytest.fixture(scope="module")
def voxel_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("view") / "voxels.h5"
    ftws.max_k_voxels(ARM, 1, resolution=6, bins=(8, 8, 8), dtype=F64, progress=False, cache=path)
    return path


@pytest.fixture(scope="module")
def voxels(voxel_file):
    return ftws.load(voxel_file)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_is_free(port: int) -> bool:
    """Whether a server could listen on ``port`` now (closed connections may linger in TIME_WAIT, as servers allow)."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


# ------------------------------------------------------------ scenes (numpy only)
def test_voxel_scene_volumes_and_configurations(voxels):
    scene = view_scene(voxels)
    dx, dy, dz = (np.diff(e) for e in voxels.edges)
    reached = np.isfinite(voxels.max_k)
    assert len(scene.cells) == reached.sum() > 10
    for tau in (0.0, 0.5 * np.nanmax(voxels.max_k), np.nanmax(voxels.max_k)):
        # brute force: every voxel with M_k >= tau, its volume dx dy dz
        expected = sum(
            dx[i] * dy[j] * dz[k]
            for i, j, k in itertools.product(*map(range, voxels.bins))
            if reached[i, j, k] and voxels.max_k[i, j, k] >= tau
        )
        mask, volume, share = scene.region(tau)
        assert volume == pytest.approx(expected, rel=1e-12)
        assert share == pytest.approx(expected / np.sum((dx[:, None, None] * dy[:, None] * dz)[reached]), rel=1e-12)
    # the arm drawn at a cell has its tip in that voxel
    tips = scene.arm_points(scene.configurations[0])[-1], np.asarray(ftws.position(ARM, scene.configurations))
    half = np.array([dx[0], dy[0], dz[0]]) / 2
    assert np.all(np.abs(tips[1] - scene.cells) <= half + 1e-12)
    np.testing.assert_allclose(tips[0], tips[1][0], atol=1e-12)


def test_revolved_map_rings_and_turned_arm():
    result = ftws.load(RESULTS / "pk1996-5dof-max-k-map-k1.h5")
    scene = view_scene(result)
    rho, _ = result.centres
    drho, dz = np.diff(result.rho_edges)[0], np.diff(result.z_edges)[0]
    # a (rho, z) cell stands for the ring it sweeps about z: volume 2 pi rho d_rho d_z
    expected = sum(2 * np.pi * rho[i] * drho * dz for i, j in zip(*np.nonzero(np.isfinite(result.max_k))))
    assert scene.region(0.0)[1] == pytest.approx(expected, rel=1e-9)
    # every drawn point lies on its cell's ring, and joint 1 turned by the point's turn puts the tip on it
    np.testing.assert_allclose(np.hypot(scene.points[:, 0], scene.points[:, 1]), scene.cells[scene.owner, 0], 1e-12)
    some = np.random.default_rng(0).choice(len(scene.points), 20, replace=False)
    q = np.array([scene.configuration_at(p) for p in some])
    tips = np.asarray(ftws.position(result.robot, q), F64)
    np.testing.assert_allclose(tips, scene.points[some], atol=0.51 * max(drho, dz) * math.sqrt(3))
    azimuth = np.angle(np.exp(1j * (np.arctan2(tips[:, 1], tips[:, 0]) - np.arctan2(*scene.points[some, 1::-1].T))))
    assert np.max(np.abs(azimuth)) < 1e-4


def test_planar_curve_area_is_the_annuli_of_ft_regions():
    curve = ftws.load(RESULTS / "bg2014-3r-1-k1.h5")
    scene = view_scene(curve)
    assert scene.extent == "area" and scene.k_opt == pytest.approx(1 / math.sqrt(3))
    tau = 0.9 * curve.k_opt
    annuli = ftws.ft_regions(curve, tau).annuli
    assert scene.region(tau)[1] == pytest.approx(sum(np.pi * (b**2 - a**2) for a, b in annuli), rel=1e-9)
    assert np.allclose(scene.points[:, 2], 0)


def test_measures_against_numpy(voxels):
    scene = view_scene(voxels)
    q = scene.configurations[:5]
    jac = np.asarray(ftws.jacobian(ARM, q), F64)  # (5, 3, 4)
    for j, failed in enumerate(scene.failure_sets, start=1):
        kept = [c for c in range(4) if c not in failed]
        reduced = jac[:, :, kept]
        sigma = np.linalg.svd(reduced, compute_uv=False)[:, -1]
        np.testing.assert_allclose(scene.values(K_MEASURE, j)[:5], sigma, rtol=1e-9)
        rho = np.sqrt(np.linalg.det(reduced @ reduced.transpose(0, 2, 1)) / np.linalg.det(jac @ jac.transpose(0, 2, 1)))
        np.testing.assert_allclose(scene.values(RHO_MEASURE, j)[:5], rho, rtol=1e-9)
    np.testing.assert_allclose(scene.values(K_MEASURE), voxels.max_k[np.isfinite(voxels.max_k)], rtol=1e-12)
    with pytest.raises(ValueError, match="measure"):
        scene.values("volume")
    with pytest.raises(ValueError, match="failure"):
        scene.values(K_MEASURE, 99)
    with pytest.raises(ValueError, match="tau"):
        scene.region(float("nan"))


def test_pick_finds_the_point_a_ray_passes_through(voxels):
    scene = view_scene(voxels)
    target = len(scene.points) // 2
    origin = scene.points[target] + np.array([0.0, 0.0, 10.0])
    shown = np.ones(len(scene.points), bool)
    hit = scene.pick(origin, (0.0, 0.0, -1.0), shown)
    # the first point along the ray: the highest of the column through the target
    column = np.flatnonzero(np.all(np.isclose(scene.points[:, :2], scene.points[target, :2]), axis=1))
    assert hit == column[np.argmax(scene.points[column, 2])]
    assert scene.pick(origin, (0.0, 0.0, 1.0), shown) is None  # pointing away


def rotation_numpy(roll, pitch, yaw):
    """Rz(yaw) Ry(pitch) Rx(roll), built from the three elementary rotations."""
    c, s = np.cos, np.sin
    rx = np.array([[1, 0, 0], [0, c(roll), -s(roll)], [0, s(roll), c(roll)]])
    ry = np.array([[c(pitch), 0, s(pitch)], [0, 1, 0], [-s(pitch), 0, c(pitch)]])
    rz = np.array([[c(yaw), -s(yaw), 0], [s(yaw), c(yaw), 0], [0, 0, 1]])
    return rz @ ry @ rx


def check_platform_scene(result, scene):
    """The drawn struts, critical struts and measures of a platform scene against numpy at each cell's pose."""
    gsp = result.platform
    n = gsp.n_struts
    assert len(scene.cells) == result.reachable.sum() > 3
    for tau in (0.0, 0.5 * np.nanmax(result.k_worst)):
        volume = scene.region(tau)[1]
        expected = sum(result.cell_volumes[i] for i in zip(*np.nonzero(result.reachable)) if result.k_worst[i] >= tau)
        assert volume == pytest.approx(expected, rel=1e-12)
        assert scene.region(tau, RHO_MEASURE)[1] == pytest.approx(result.region(tau).volume, rel=1e-12)
    for point in np.random.default_rng(1).choice(len(scene.points), min(12, len(scene.points)), replace=False):
        pose = scene.configuration_at(point)
        r = rotation_numpy(*pose[3:])
        posed = pose[:3] + gsp.platform @ r.T  # b_i in the base frame
        mechanism = scene.mechanism(point)
        np.testing.assert_allclose(mechanism.segments[:n, 0], gsp.base, atol=1e-12)
        np.testing.assert_allclose(mechanism.segments[:n, 1], posed, atol=1e-12)
        lengths = np.linalg.norm(posed - gsp.base, axis=1)
        assert np.all((lengths >= gsp.l_min * (1 - 1e-9)) & (lengths <= gsp.l_max * (1 + 1e-9)))
        # the platform polygon joins the posed b_i, each twice (a closed loop)
        loop = mechanism.segments[2 * n :]
        for b in posed:
            assert np.sum(np.all(np.isclose(loop.reshape(-1, 3), b, atol=1e-12), axis=1)) == 2
        u = (posed - gsp.base) / lengths[:, None]
        m = np.concatenate([u, np.cross(posed - pose[:3], u) / gsp.length_scale], axis=1)
        sigmas = [np.linalg.svd(np.delete(m, f, axis=0), compute_uv=False)[-1] for f in map(list, scene.failure_sets)]
        assert scene.values(K_MEASURE)[scene.owner[point]] == pytest.approx(min(sigmas), rel=1e-4)
        # the critical set attains the minimum (a symmetric platform's struts may tie)
        critical = scene.critical_struts(point)
        assert sigmas[scene.failure_sets.index(critical)] == pytest.approx(min(sigmas), rel=1e-4)
        red = np.all(mechanism.colors[:n] == (220, 40, 40), axis=1)
        assert set(np.flatnonzero(red)) == set(critical)
        full = np.linalg.det(m.T @ m)
        rho = [
            np.sqrt(max(np.linalg.det(np.delete(m, f, 0).T @ np.delete(m, f, 0)), 0.0) / full)
            for f in map(list, scene.failure_sets)
        ]
        np.testing.assert_allclose(scene.relative_manipulability()[scene.owner[point]], rho, rtol=1e-9, atol=1e-6)


def test_platform_scene_struts_against_inverse_kinematics():
    result = ftws.load(PLATFORM_FILE)
    scene = view_scene(result)
    check_platform_scene(result, scene)
    np.testing.assert_allclose(scene.points, scene.cells)  # a position map's cloud is where its cells are
    assert scene.extent_unit == "length^3" and "platform" in scene.notes + scene.robot_word


# An orientation map (ogsp-4-3, 3 x 3 x 2 cells of roll, pitch, yaw, float64) as ftws.platform_map computed it:
# its 7-strut orientation program is one no other fast test compiles, and the scene only reads the result.
ORIENTATION_FILE = Path(__file__).resolve().parent / "data" / "ogsp-4-3-platform-orientation-k1.h5"
ORIENTATION = dict(bins=(3, 3, 2), dtype=F64, progress=False)


def check_orientation_scene(result):
    scene = view_scene(result)
    check_platform_scene(result, scene)
    # each cell drawn at its angles in degrees, angle_scale length units per degree from angle_origin
    angles = np.degrees(scene.cells)
    np.testing.assert_allclose(scene.points, scene.angle_origin + scene.angle_scale * angles, atol=1e-12)
    inside = np.nonzero(result.reachable)
    np.testing.assert_allclose(angles, np.degrees(np.stack([c[i] for c, i in zip(result.centres, inside)], 1)))
    assert [label.split()[0] for label, _, _ in scene.axes] == ["roll", "pitch", "yaw"]
    assert all("deg" in label for label, _, _ in scene.axes) and "degrees" in scene.notes
    assert scene.extent_unit == "rad^3" and scene.region(0.0)[1] == pytest.approx(result.region(-1.0).volume)


def test_platform_orientation_scene_is_drawn_over_degrees():
    result = ftws.load(ORIENTATION_FILE)
    assert result.workspace == "orientation" and result.bins == ORIENTATION["bins"]
    check_orientation_scene(result)


@pytest.mark.slow  # the file's map computed afresh: a 7-strut program no other fast test compiles
def test_platform_orientation_map_computed_now_is_drawn_over_degrees():
    result = ftws.platform_map("ogsp-4-3", 1, "orientation", **ORIENTATION)
    committed = ftws.load(ORIENTATION_FILE)
    np.testing.assert_array_equal(result.reachable, committed.reachable)
    np.testing.assert_allclose(result.k_worst[result.reachable], committed.k_worst[committed.reachable], rtol=1e-12)
    check_orientation_scene(result)


def test_other_results_are_refused():
    with pytest.raises(TypeError, match="MaxKCurve.*PlatformMap"):
        view_scene(ftws.load(RESULTS / "pk1996-5dof-ftws-k1.h5"))


def test_import_ftws_does_not_load_the_viewer_packages():
    code = "import sys, ftws; print('viser' in sys.modules, 'playwright' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split() == [
        "False",
        "False",
    ]


def test_missing_viser_says_how_to_install(monkeypatch, voxel_file, capsys):
    monkeypatch.setattr(viewer, "HAVE_VISER", False)
    with pytest.raises(ImportError, match=r"pip install 'ftws\[view\]'"):
        ftws.view(voxel_file, block=False)
    from ftws.cli import view as view_command

    monkeypatch.setattr(view_command, "HAVE_VISER", False)
    assert main(["view", str(voxel_file)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("ftws: error:") and "pip install 'ftws[view]'" in err and err.count("\n") == 1


# ------------------------------------------------------------ the server
@needs_viser
def test_html_export_and_cli_errors(voxel_file, tmp_path, capsys):
    page = tmp_path / "scene.html"
    assert main(["view", str(voxel_file), "--html", str(page)]) == 0
    text = page.read_text()
    assert "window.__VISER_EMBED_DATA__=" in text and len(text) > 100_000
    assert main(["view", str(voxel_file), "--port", "70000"]) == 2
    # A missing FILE is a bad argument (exit 2), as for info and plot.
    assert main(["view", str(tmp_path / "none.h5"), "--html", str(tmp_path / "x.html")]) == 2
    assert main(["view", str(voxel_file), "--screenshot", str(tmp_path / "x.jpg")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and all(line.startswith("ftws: error:") for line in err)
    assert "--port" in err[0] and "70000" in err[0] and "none.h5" in err[1] and ".png" in err[2]


@needs_viser
def test_screenshot_without_a_browser_says_what_to_install(voxel_file, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("FTWS_CHROMIUM", str(tmp_path / "no-such-browser"))
    monkeypatch.setattr(browser, "HAVE_PLAYWRIGHT", True)
    old = tmp_path / "old.png"
    old.write_bytes(b"keep")
    assert main(["view", str(voxel_file), "--screenshot", str(old)]) == 1
    err = capsys.readouterr().err
    assert "chromium" in err.lower() and err.count("\n") == 1
    assert old.read_bytes() == b"keep"


@needs_viser
def test_viewer_state_follows_tau_and_the_failure(voxels):
    v = ftws.view(voxels, port=free_port(), block=False, verbose=False)
    try:
        scene = v.scene
        assert v.url.startswith("http://127.0.0.1:")
        v.tau = 0.5 * np.nanmax(voxels.max_k)
        assert v.shown[1] == pytest.approx(voxels.region(v.tau).volume, rel=1e-12)
        v.failure = 2
        assert v.shown[1] == pytest.approx(scene.region(v.tau, K_MEASURE, 2)[1], rel=1e-12)
        worst = scene.relative_manipulability().min(axis=1)
        v.measure, v.failure, v.tau = RHO_MEASURE, 0, 0.5 * worst.max()
        # W(tau) of the relative manipulability by brute force: the cells whose worst failure keeps that much
        kept = worst >= v.tau
        assert v.shown[1] == pytest.approx(scene.volumes[kept].sum(), rel=1e-12) and 0 < kept.sum() < len(kept)
        for name, bad in (("tau", -1.0), ("failure", 9), ("measure", "volume")):
            with pytest.raises(ValueError, match=name):
                setattr(v, name, bad)
    finally:
        v.stop()


@needs_viser
def test_a_design_curve_opens_on_its_annulus_w_k_opt():
    curve = ftws.load(RESULTS / "bg2014-3r-1-k1.h5")
    v = ftws.view(curve, port=free_port(), block=False, verbose=False)
    try:
        # the slider starts at K_opt (or the grid's best K, where rounding left it just below)
        assert v.tau == pytest.approx(min(curve.k_opt, float(np.nanmax(curve.max_k))), rel=1e-12)
        annuli = ftws.ft_regions(curve, v.tau).annuli
        assert len(annuli) >= 1 and v.shown[1] == pytest.approx(sum(np.pi * (b**2 - a**2) for a, b in annuli), 1e-9)
    finally:
        v.stop()


# ------------------------------------------------------------ the page in headless Chromium
def _browser_reason() -> str | None:
    if not viewer.HAVE_VISER:
        return "viser is not installed (pip install 'ftws[view]')"
    return browser.missing()


needs_browser = pytest.mark.skipif(_browser_reason() is not None, reason=f"no browser test: {_browser_reason()}")


@pytest.fixture(scope="module")
def chromium():
    """One headless Chromium for the file's pages (each in a context of its own): Playwright's driver and the
    browser start once, not once per test."""
    with browser.launch() as launched:
        yield launched


@needs_browser
@pytest.mark.parametrize("kind", ["voxels", "platform"])
def test_page_in_headless_chromium(kind, voxels, chromium, tmp_path):
    if kind == "voxels":
        result, top, volume_of = voxels, float(np.nanmax(voxels.max_k)), lambda tau: voxels.region(tau).volume
    else:
        result = ftws.load(PLATFORM_FILE)
        top, volume_of = float(np.nanmax(result.k_worst)), lambda tau: result.region(tau, "k").volume
    port = free_port()
    v = ftws.view(result, port=port, block=False, verbose=False)
    try:
        assert v.port == port
        with browser.page(v.url, size=(800, 600), timeout=90, chromium=chromium) as tab:
            shot = browser.wait_for_colors(tab, v.drawn_colors(), timeout=90)
            pixels = browser.png_pixels(shot)
            # the cells are drawn in the colour map's colours, which the page has nowhere else
            assert browser.has_colors(pixels, v.drawn_colors())
            start = tab.get_by_text("W(tau =").first.inner_text()
            assert f"{v.shown[1]:.4g}" in start
            # move the slider in the page: its number box takes the new tau
            boxes = tab.locator("input:visible")
            box = next(boxes.nth(i) for i in range(boxes.count()) if boxes.nth(i).input_value() == f"{v.tau:g}")
            tau = 0.75 * top
            box.fill(f"{tau:.4f}")
            box.press("Enter")
            deadline = time.monotonic() + 30
            while abs(v.tau - tau) > 1e-3 and time.monotonic() < deadline:
                time.sleep(0.2)
            assert v.tau == pytest.approx(tau, abs=1e-3)
            expected = volume_of(v.tau)
            assert v.shown[1] == pytest.approx(expected, rel=1e-12) and expected < volume_of(0.0)
            tab.get_by_text(f"{expected:.4g}").first.wait_for(timeout=30_000)
            assert tab.get_by_text("W(tau =").first.inner_text() != start
            after = browser.wait_for_colors(tab, v.drawn_colors(), timeout=60)
            assert after != shot
    finally:
        v.stop()
    # the server is gone and its port free again
    assert port_is_free(port)
    with pytest.raises(OSError), socket.create_connection(("127.0.0.1", port), timeout=2):
        pass


# A four-joint URDF arm with a mesh on its first link (the mesh file is written beside it) and one whose
# file is missing: the meshes follow the picked configuration, the missing one is left out.
URDF = """<robot name="view-arm">
  <link name="base"><visual><geometry><mesh filename="link.stl"/></geometry></visual></link>
  <link name="l1"><visual><geometry><mesh filename="missing.stl"/></geometry></visual></link>
  <link name="l2"/><link name="l3"/><link name="l4"/><link name="tip"/>
  <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.1 0 0.2" rpy="1.5 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="j3" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.9 0 0" rpy="-0.7 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="j4" type="continuous"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.7 0 0.1" rpy="1.2 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="tool" type="fixed"><parent link="l4"/><child link="tip"/><origin xyz="0.5 0 0"/></joint>
</robot>
"""

STL = """solid t
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 0.1 0 0
vertex 0 0.1 0
endloop
endfacet
endsolid t
"""


@needs_viser
def test_urdf_meshes_follow_the_picked_configuration(voxels, tmp_path):
    pytest.importorskip("yourdfpy")
    path = tmp_path / "arm.urdf"
    path.write_text(URDF)
    (tmp_path / "link.stl").write_text(STL)
    chain = ftws.load_urdf(path, tip_link="tip")
    assert chain.joint_names == ("j1", "j2", "j3", "j4")
    # the voxel map's cells and configurations, drawn with this arm (four joints too)
    scene = dataclasses.replace(view_scene(voxels), robot=chain)
    v = viewer.Viewer(scene, port=free_port(), urdf=path)
    try:
        meshes, index = v._urdf
        assert index == [meshes.get_actuated_joint_names().index(f"j{i}") for i in range(1, 5)]
        for point in (v.picked, 0, len(scene.points) - 1):
            v._pick(point)
            q = scene.configuration_at(point)
            # yourdfpy's forward kinematics of the file against ftws's of the chain read from it
            tip = meshes._urdf.get_transform("tip", "base")[:3, 3]
            np.testing.assert_allclose(tip, np.asarray(ftws.position(chain, q), F64), atol=1e-9)
        assert len(meshes._meshes) == 1  # link.stl drawn; missing.stl left out
    finally:
        v.stop()
    with pytest.raises(ValueError, match="did not come from a URDF"):
        viewer.Viewer(view_scene(voxels), port=free_port(), urdf=path)
    other = tmp_path / "other.urdf"
    other.write_text(URDF.replace('"j3"', '"k3"'))
    with pytest.raises(ValueError, match="has no joints j3"):
        viewer.Viewer(scene, port=free_port(), urdf=other)


@needs_browser
def test_html_export_opens_offline_in_chromium(voxels, chromium, tmp_path):
    v = ftws.view(voxels, port=free_port(), block=False, verbose=False)
    try:
        page = viewer.write_html(v, tmp_path / "scene.html")
        colors = v.drawn_colors()
    finally:
        v.stop()
    tab = chromium.new_page(viewport={"width": 800, "height": 600})  # a context of its own: its routes stay there
    try:
        tab.set_default_timeout(120_000)  # the page decodes its inlined scene first
        requested = []
        # offline: every request but the file itself fails, so the page must carry all it needs
        tab.route("**/*", lambda route: route.continue_() if route.request.url.startswith("file:") else (
            requested.append(route.request.url), route.abort()))  # fmt: skip
        tab.goto(page.as_uri())
        shot = browser.wait_for_colors(tab, colors, timeout=90)
        assert browser.has_colors(browser.png_pixels(shot), colors)
        assert requested == []  # it asked for nothing beyond the file
    finally:
        tab.context.close()
