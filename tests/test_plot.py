"""Figures (ftws.plot.curve): real image files, and the drawn data is the curve's."""

import dataclasses
import re
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure

import ftws
from ftws.maps.request import gridded_joints
from ftws.plot.results import plot  # not re-exported by ftws: `ftws plot FILE` is its public face

ENTRY = ftws.catalog["bg2014-3r-1"]


@pytest.fixture(scope="module")
def curve():
    return ftws.max_k_curve(ENTRY, resolution=24, bins=20, dtype=np.float64, progress=False)


def assert_real_png(path, min_size=(300, 500)):
    """A PNG that decodes, is at least min_size (h, w) pixels and is not blank."""
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] >= min_size[0] and image.shape[1] >= min_size[1]
    rgb = image[..., :3]
    ink = np.any(rgb < 0.9, axis=-1).mean()  # fraction of pixels that are not (near) white
    assert 0.01 < ink < 0.6, ink
    # several distinct colours: text and axes (black), curves (colours), background (white)
    colours = np.unique((rgb.reshape(-1, 3) * 8).astype(int), axis=0)
    assert len(colours) > 10


def test_png_is_a_real_image(curve, tmp_path):
    fig = ftws.plot_curve(curve, tmp_path / "c.png", design_distance=ENTRY.design_distance)
    assert isinstance(fig, Figure)
    assert_real_png(tmp_path / "c.png")


@pytest.mark.parametrize("suffix, magic", [(".pdf", b"%PDF"), (".svg", b"<?xml")])
def test_vector_formats_by_suffix(curve, tmp_path, suffix, magic):
    path = tmp_path / f"c{suffix}"
    ftws.plot_curve(curve, path)
    assert path.read_bytes().startswith(magic)


def test_unknown_suffix_is_a_clear_error(curve, tmp_path):
    path = tmp_path / "c.xyz"
    with pytest.raises(ValueError, match=re.escape(str(path)) + ".*suffix"):
        ftws.plot_curve(curve, path)
    assert not list(tmp_path.iterdir())


def _lines_by_label(ax):
    return {line.get_label(): line for line in ax.get_lines()}


def test_drawn_curve_is_the_data(curve):
    ax = ftws.plot_curve(curve).axes[0]
    lines = _lines_by_label(ax)
    main = next(line for label, line in lines.items() if "max $K$" in label)
    np.testing.assert_array_equal(main.get_xdata(), curve.argmax_distance)
    np.testing.assert_array_equal(main.get_ydata(), curve.max_k)
    # the light per-failure lines are the sigma_min columns, and the curve is their minimum
    light = [line for line in ax.get_lines() if line.get_alpha() is not None and line.get_alpha() < 1]
    assert len(light) == len(curve.failure_sets)
    stacked = np.stack([line.get_ydata() for line in light], axis=1)
    np.testing.assert_array_equal(stacked, curve.sigmas)
    valid = np.isfinite(curve.max_k)
    np.testing.assert_allclose(stacked[valid].min(axis=1), curve.max_k[valid], rtol=1e-12)
    # the markers along the curve carry the colour of the failure set that is critical there
    (markers,) = [c for c in ax.collections if isinstance(c, PathCollection)]
    critical = np.argmin(curve.sigmas[valid], axis=1)  # recomputed here from the sigmas
    expected = np.array([light[i].get_color() for i in critical])
    np.testing.assert_allclose(markers.get_facecolors()[:, :3], np.asarray(expected)[:, :3])
    np.testing.assert_allclose(markers.get_offsets(), np.c_[curve.argmax_distance[valid], curve.max_k[valid]])


def test_threshold_line_only_when_known(curve):
    assert curve.k_opt == pytest.approx(1 / np.sqrt(3))  # Ben-Gharbia et al. 2014: the 3R optimum
    lines = _lines_by_label(ftws.plot_curve(curve).axes[0])
    (k_opt,) = [line for label, line in lines.items() if "K_{opt}" in label]
    np.testing.assert_allclose(k_opt.get_ydata(), [1 / np.sqrt(3)] * 2)
    unknown = dataclasses.replace(curve, k_opt=None)
    assert not [label for label in _lines_by_label(ftws.plot_curve(unknown).axes[0]) if "K_{opt}" in label]


def test_draws_into_a_given_axes(curve):
    fig = Figure()
    left, right = fig.subplots(1, 2)
    assert ftws.plot_curve(curve, ax=right) is fig
    assert not left.get_lines() and right.get_lines()
    assert right.get_xlim() == (0.0, pytest.approx(ENTRY.robot.reach()))


def test_failed_save_keeps_the_existing_figure(curve, tmp_path, monkeypatch):
    path = tmp_path / "c.png"
    ftws.plot_curve(curve, path)
    before = path.read_bytes()

    def broken(self, fname, *args, **kwargs):
        Path(fname).write_bytes(b"half a figure")  # a write that fails part way
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(OSError, match="disk full"):
        ftws.plot_curve(curve, path)
    assert path.read_bytes() == before and sorted(tmp_path.iterdir()) == [path]


def test_plot_dispatches_on_the_result_type(curve):
    assert plot(curve).axes[0].get_lines()
    with pytest.raises(TypeError, match="no plot for a dict"):
        plot({"max_k": [1.0]})


# ------------------------------------------------------ names and units
RESULTS = Path(__file__).resolve().parent.parent / "results"
IIWA = ftws.catalog["kuka-iiwa14"]
# Joint 7 turns about the flange's own axis: one grid point is enough for it.
IIWA_RESOLUTION = tuple(1 if j == 6 else 3 for j in gridded_joints(IIWA.robot))


def iiwa_curve(robot=IIWA, **options):
    return ftws.max_k_curve(robot, resolution=IIWA_RESOLUTION, bins=6, dtype=np.float64, progress=False, **options)


def assert_named_with_units(fig, name, unit):
    """The title (each axes') names the robot, no repr; every drawn axis says its unit."""
    titles = " ".join(ax.get_title() for ax in fig.axes)
    assert name in titles and "DH(" not in titles and "Planar(" not in titles, titles
    for ax in fig.axes:
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            if label:  # a colour bar's axes has one label only
                assert f"({unit}" in label, label


def test_real_arm_curve_is_named_and_in_metres():
    fig = ftws.plot_curve(iiwa_curve())
    assert_named_with_units(fig, "kuka-iiwa14", "m")
    (ax,) = fig.axes
    assert ax.get_xlabel().endswith("(m)") and ax.get_ylabel().endswith("(m / rad)")


def test_bare_arm_curve_is_described_in_length_units():
    """No catalog entry: the robot's own name, or a plain description; lengths in "length unit"."""
    bare = dataclasses.replace(IIWA.robot, name=None)
    fig = ftws.plot_curve(iiwa_curve(bare))
    assert_named_with_units(fig, "7-joint DH arm", "length unit")
    named = ftws.plot_curve(iiwa_curve(dataclasses.replace(IIWA.robot, name="my arm")))
    assert_named_with_units(named, "my arm", "length unit")
    assert "(m)" not in named.axes[0].get_xlabel()


def test_a_catalog_name_on_another_arm_does_not_lend_its_unit():
    """A scaled copy under the catalog's name is not in metres any more."""
    fig = ftws.plot_curve(iiwa_curve(IIWA.robot.scaled(2.0), name="kuka-iiwa14"))
    assert_named_with_units(fig, "kuka-iiwa14", "length unit")


@pytest.mark.parametrize(
    "file, name",
    [
        ("pk1996-5dof-ftws-k1.h5", "pk1996-5dof"),
        ("pk1996-5dof-max-k-map-k1.h5", "pk1996-5dof"),
        ("ftws_equal-4r_k1.h5", "equal-4r"),
    ],
)
def test_every_map_figure_is_named_with_units(file, name):
    """The unit-free designs of the catalog: named, "length unit" on every axis (and K per radian)."""
    fig = plot(ftws.load(RESULTS / file))
    assert_named_with_units(fig, name, "length unit")
    result = ftws.load(RESULTS / file)
    nameless = plot(dataclasses.replace(result, name=None, robot=dataclasses.replace(result.robot, name=None)))
    described = "planar 4R arm" if name == "equal-4r" else "5-joint DH arm"
    assert_named_with_units(nameless, described, "length unit")
