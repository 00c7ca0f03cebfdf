"""HDF5 result files and the cache on them (ftws.io.hdf5).

Round trips are checked field by field against the saved object; the file
layout is read back with h5py directly (not through ``ftws.load``), and the
stored max K is checked against numpy's SVD at the stored configuration.
"""

import dataclasses
import datetime
import itertools
import json
import math
import re
from pathlib import Path

import h5py
import jax
import numpy as np
import pytest

import ftws
from ftws.io import cache, hdf5
from ftws.io.provenance import provenance
from ftws.kernel.grid import joint_grid
from ftws.maps.curve import curve_request
from ftws.results import kinds as results
from ftws.results.curve import MaxKCurve

# A 3R arm whose reach disk has a hole (|p| >= 0.6): the bins below are empty (NaN).
HOLE = ftws.Planar([1.0, 0.2, 0.2])
RES, BINS = 24, 20


@pytest.fixture(scope="module")
def curve64():
    return ftws.max_k_curve(
        HOLE, resolution=RES, bins=BINS, dtype=np.float64, k_opt=0.125, name="hole-3r", progress=False
    )


@pytest.fixture(scope="module")
def curve32():
    return ftws.max_k_curve(HOLE, resolution=RES, bins=BINS, dtype=np.float32, progress=False)


def synthetic_curve(robot, failures, seed=0, resolution=3, bins=7):
    """A curve with arbitrary values: storage does not care whether they are optimal."""
    rng = np.random.default_rng(seed)
    grid = joint_grid(robot, resolution)
    n, c = robot.n_joints, math.comb(robot.n_joints, failures)
    sigmas = rng.uniform(0.0, 1.0, (bins, c))
    q = rng.uniform(-np.pi, np.pi, (bins, n))
    empty = np.arange(bins) % 3 == 1
    sigmas[empty], q[empty] = np.nan, np.nan
    k = sigmas.min(axis=1)
    dist = np.where(empty, np.nan, rng.uniform(0.0, robot.reach(), bins))
    request = curve_request(robot, failures, grid, bins, np.float64, False)
    metadata = dict(provenance(np.float64, 0.25), request=request, note={"nested": [1, 2.5, None]})
    return MaxKCurve(
        robot=robot,
        failures=failures,
        bin_edges=np.linspace(0.0, robot.reach(), bins + 1),
        max_k=k,
        argmax_q=q,
        argmax_distance=dist,
        sigmas=sigmas,
        grid=grid,
        dtype="float64",
        metadata=metadata,
    )


SYNTHETIC = {
    "dh-full-prismatic": lambda: synthetic_curve(
        ftws.DH(
            d=[0.3, 0.0, 0.1, 0.0, 0.2, 0.0, 0.1],
            a=[0.0, 1.0, 0.5, 0.0, 0.4, 0.3, 0.0],
            alpha=[np.pi / 2, 0.0, -np.pi / 2, np.pi / 2, 0.0, -np.pi / 2, 0.0],
            offset=[0.0, 0.1, 0.0, -0.2, 0.0, 0.0, 0.3],
            prismatic=(False, False, True, False, False, False, False),
            task="full",
            length_scale=0.7,
            prismatic_range=(-0.5, 0.5),
        ),
        failures=1,
    ),
    "dh-position": lambda: synthetic_curve(ftws.catalog["pk1996-5dof"].robot, failures=2, seed=1),
    "planar-pose": lambda: synthetic_curve(
        ftws.Planar([1.0, 0.7, 0.5, 0.3, 0.2], task="pose", length_scale=0.5), failures=2, seed=2
    ),
}


def assert_same_curve(a: MaxKCurve, b: MaxKCurve):
    assert type(a.robot) is type(b.robot)
    assert a.robot.describe() == b.robot.describe()
    for field in dataclasses.fields(MaxKCurve):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, field.name
            np.testing.assert_array_equal(x, y, err_msg=field.name)  # NaN where NaN
        elif field.name == "metadata":  # "cache" says how each copy was obtained
            assert {k: v for k, v in x.items() if k != "cache"} == {k: v for k, v in y.items() if k != "cache"}
        elif field.name != "robot":
            assert x == y, field.name
            assert type(x) is type(y), field.name


def all_curves(request):
    if request.param in SYNTHETIC:
        return SYNTHETIC[request.param]()
    return request.getfixturevalue(request.param)


@pytest.fixture(params=["curve64", "curve32", *SYNTHETIC])
def any_curve(request):
    return all_curves(request)


# ------------------------------------------------------------ round trips
class TestRoundTrip:
    def test_load_restores_every_field(self, any_curve, tmp_path):
        path = ftws.save(any_curve, tmp_path / "c.h5")
        assert path == tmp_path / "c.h5"
        assert_same_curve(ftws.load(path), any_curve)

    def test_empty_bins_stay_nan(self, curve64, tmp_path):
        empty = HOLE.reach() * np.arange(1, BINS + 1) / BINS <= 0.6 - 1e-9  # whole bin below the hole edge
        assert empty.any()
        loaded = ftws.load(ftws.save(curve64, tmp_path / "c.h5"))
        for name in ("max_k", "argmax_distance"):
            assert np.isnan(getattr(loaded, name)[empty]).all()
        assert np.isnan(loaded.argmax_q[empty]).all() and np.isnan(loaded.sigmas[empty]).all()
        assert np.isfinite(loaded.max_k[~empty]).any()
        assert (loaded.critical_failure[empty] == -1).all()

    def test_loaded_curve_still_works(self, curve64, tmp_path):
        loaded = ftws.load(ftws.save(curve64, tmp_path / "c.h5"))
        # the restored robot is a real robot: the kernel gives the stored K at the stored configuration
        valid = np.isfinite(loaded.max_k)
        k = ftws.fault_tolerance(loaded.robot, loaded.argmax_q[valid], failures=loaded.failures, dtype=np.float64)
        np.testing.assert_allclose(k, loaded.max_k[valid], rtol=1e-12)

    def test_save_creates_folders(self, curve64, tmp_path):
        path = tmp_path / "a" / "b" / "c.h5"
        ftws.save(curve64, path)
        assert_same_curve(ftws.load(path), curve64)

    def test_save_refuses_other_objects(self, tmp_path):
        with pytest.raises(TypeError, match="dict"):
            ftws.save({"max_k": [1.0]}, tmp_path / "x.h5")


# ------------------------------------------------- the file, read directly
def planar_k_numpy(lengths, q, failures):
    """K_k of a planar arm from its Jacobian (column i: p - p_i turned by +90 degrees) and numpy's SVD."""
    phi = np.cumsum(q)
    links = lengths * np.stack([np.cos(phi), np.sin(phi)])  # (2, n)
    p = links.sum(axis=1)
    joints = np.concatenate([np.zeros((2, 1)), np.cumsum(links, axis=1)[:, :-1]], axis=1)
    r = p[:, None] - joints
    jac = np.stack([-r[1], r[0]])  # R90 (p - p_i)
    sig = [
        np.linalg.svd(np.delete(jac, list(f), axis=1), compute_uv=False)[-1]
        for f in itertools.combinations(range(len(lengths)), failures)
    ]
    return min(sig), np.linalg.norm(p)


class TestFileLayout:
    def test_format_marker_and_kind(self, curve64, tmp_path):
        with h5py.File(ftws.save(curve64, tmp_path / "c.h5"), "r") as f:
            assert f.attrs["ftws_format"] == "ftws-result"
            assert int(f.attrs["ftws_format_version"]) == hdf5.FORMAT_VERSION
            assert f.attrs["kind"] == "max_k_curve"

    def test_inputs_are_attributes(self, curve64, tmp_path):
        with h5py.File(ftws.save(curve64, tmp_path / "c.h5"), "r") as f:
            inputs = dict(f["inputs"].attrs)
            assert json.loads(inputs["robot"]) == {
                "type": "Planar",
                "lengths": [1.0, 0.2, 0.2],
                "task": "position",
                "length_scale": 1.0,
            }
            assert int(inputs["failures"]) == 1 and int(inputs["bins"]) == BINS
            assert inputs["dtype"] == "float64" and inputs["name"] == "hole-3r"
            assert float(inputs["k_opt"]) == 0.125
            grid = json.loads(inputs["grid"])
            assert grid["joints"] == [1, 2] and grid["resolution"] == [RES, RES]  # theta_1 is dropped
            assert grid["lower"] == [-np.pi] * 2 and grid["upper"] == [np.pi] * 2
            request = json.loads(f.attrs["request"])
        assert request == {
            "kind": "max_k_curve",
            "robot": json.loads(inputs["robot"]),
            "failures": 1,
            "grid": grid,
            "bins": BINS,
            "dtype": "float64",
            "refine": False,
        }

    def test_provenance(self, curve64, tmp_path):
        with h5py.File(ftws.save(curve64, tmp_path / "c.h5"), "r") as f:
            prov = hdf5.read_attrs(f["provenance"])
        assert prov["ftws_version"] == ftws.__version__
        assert prov["jax_version"] == jax.__version__ and prov["numpy_version"] == np.__version__
        assert prov["devices"] == [str(d) for d in jax.devices()] and prov["backend"] == jax.default_backend()
        assert prov["dtype"] == "float64"
        assert prov["wall_time_s"] > 0
        created = datetime.datetime.strptime(prov["created"], "%Y-%m-%dT%H:%M:%S%z")
        assert abs((datetime.datetime.now(datetime.timezone.utc) - created).total_seconds()) < 3600

    def test_datasets_hold_a_consistent_curve(self, curve64, tmp_path):
        """Read with h5py only; every stored max_k is K at the stored q (numpy SVD), in its bin."""
        with h5py.File(ftws.save(curve64, tmp_path / "c.h5"), "r") as f:
            data = {name: f[name][()] for name in f if isinstance(f[name], h5py.Dataset)}
            for name in data:
                assert f[name].attrs["description"]
        edges, max_k, q, sig = data["bin_edges"], data["max_k"], data["argmax_q"], data["sigmas"]
        np.testing.assert_allclose(edges, np.linspace(0.0, 1.4, BINS + 1), rtol=1e-15)
        np.testing.assert_allclose(data["distance"], 0.5 * (edges[1:] + edges[:-1]), rtol=1e-15)
        np.testing.assert_array_equal(data["failure_sets"], [[0], [1], [2]])
        valid = np.isfinite(max_k)
        for b in np.flatnonzero(valid):
            k, dist = planar_k_numpy(np.array([1.0, 0.2, 0.2]), q[b], 1)
            assert max_k[b] == pytest.approx(k, rel=1e-9, abs=1e-12)
            assert data["argmax_distance"][b] == pytest.approx(dist, rel=1e-12)
            assert edges[b] - 1e-12 <= dist <= edges[b + 1] + 1e-12
            assert data["critical_failure"][b] == np.argmin(sig[b])

    def test_attributes_round_trip_exactly(self, tmp_path):
        values = {
            "i": 3,
            "f": 0.1,
            "nan": float("nan"),
            "s": "text",
            "b": True,
            "none": None,
            "list": [1, 2.5, "x"],
            "dict": {"a": [1, {"b": None}]},
            "big": 2**40,
        }
        with h5py.File(tmp_path / "a.h5", "w") as f:
            hdf5.write_attrs(f, values)
        with h5py.File(tmp_path / "a.h5", "r") as f:
            back = hdf5.read_attrs(f)
        assert math.isnan(back.pop("nan"))
        del values["nan"]
        assert back == values
        assert {k: type(v) for k, v in back.items()} == {k: type(v) for k, v in values.items()}


# ------------------------------------------------- files that are not results
def _text(path):
    path.write_text("distance,max_k\n0.1,0.5\n")


def _foreign_h5(path):
    with h5py.File(path, "w") as f:
        f["max_k"] = np.ones(3)


def _future_version(path, curve):
    ftws.save(curve, path)
    with h5py.File(path, "r+") as f:
        f.attrs["ftws_format_version"] = 99


def _truncated(path, curve):
    ftws.save(curve, path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _no_datasets(path, curve):
    ftws.save(curve, path)
    with h5py.File(path, "r+") as f:
        del f["max_k"]


BAD_FILES = {
    "missing": (lambda p, c: None, "no such file"),
    "directory": (lambda p, c: p.mkdir(), "directory"),
    "text": (lambda p, c: _text(p), "not readable as HDF5"),
    "empty": (lambda p, c: p.write_bytes(b""), "not readable as HDF5"),
    "foreign-hdf5": (lambda p, c: _foreign_h5(p), "not an ftws result"),
    "future-version": (_future_version, "format version 99"),
    "truncated": (_truncated, ""),
    "missing-dataset": (_no_datasets, "corrupt or incomplete"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_not_a_result_is_a_clear_value_error(case, curve64, tmp_path):
    make, fragment = BAD_FILES[case]
    path = tmp_path / "bad.h5"
    make(path, curve64)
    with pytest.raises(ValueError, match=re.escape(str(path)) + ".*" + re.escape(fragment)):
        ftws.load(path)
    if case != "missing-dataset":  # the header alone is intact there
        with pytest.raises(ValueError, match=re.escape(str(path))):
            hdf5.read_header(path)


# -------------------------------------------------------------- atomic save
@pytest.mark.parametrize("error", [OSError("disk full"), KeyboardInterrupt()])
def test_failed_save_keeps_the_existing_file(error, curve64, curve32, tmp_path, monkeypatch):
    path = ftws.save(curve64, tmp_path / "c.h5")
    before = path.read_bytes()
    entry = results.KINDS["max_k_curve"]

    def half_written(curve, root):
        root.create_dataset("max_k", data=np.zeros(3))
        raise error

    monkeypatch.setitem(results.KINDS, "max_k_curve", dataclasses.replace(entry, to_h5=half_written))
    with pytest.raises(type(error)):
        ftws.save(curve32, path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert_same_curve(ftws.load(path), curve64)
    assert sorted(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_a_new_kind_in_the_table(tmp_path, monkeypatch):
    """A result type is savable and loadable by its entry in the table of kinds, and only then."""

    @dataclasses.dataclass
    class Annuli:
        radii: np.ndarray
        threshold: float
        metadata: dict

    def to_h5(result, root):
        hdf5.write_attrs(root.create_group("inputs"), {"threshold": result.threshold})
        hdf5.write_dataset(root, "radii", result.radii, "(r_in, r_out) per annulus")

    def from_h5(root, metadata):
        return Annuli(root["radii"][()], hdf5.read_attrs(root["inputs"])["threshold"], metadata)

    with monkeypatch.context() as patch:
        patch.setitem(results.KINDS, "test_annuli", hdf5.ResultKind("test_annuli", Annuli, to_h5, from_h5))
        original = Annuli(np.array([[0.5, 1.0], [1.5, 2.0]]), 0.9, {"request": {"kind": "test_annuli", "x": 1}})
        loaded = ftws.load(ftws.save(original, tmp_path / "a.h5"))
        assert isinstance(loaded, Annuli) and loaded.threshold == 0.9 and loaded.metadata == original.metadata
        np.testing.assert_array_equal(loaded.radii, original.radii)
        assert hdf5.read_header(tmp_path / "a.h5").kind == "test_annuli"
    with pytest.raises(ValueError, match=r"kind 'test_annuli'.*cannot read"):
        ftws.load(tmp_path / "a.h5")


# -------------------------------------------------------------------- cache
BASE = dict(resolution=8, bins=BINS, dtype=np.float64)
ARM4 = [1.0, 0.8, 0.6, 0.4]


@pytest.fixture
def cached_file(tmp_path, compute_calls):
    path = tmp_path / "cache.h5"
    curve = ftws.max_k_curve(ftws.Planar(ARM4), failures=1, cache=path, progress=False, **BASE)
    assert len(compute_calls) == 1 and path.exists()
    return path, curve


class TestCache:
    def test_cached_computes_once(self, curve64, tmp_path):
        calls = []

        def compute():
            calls.append(1)
            return curve64

        path = tmp_path / "c.h5"
        request = curve64.metadata["request"]
        first = cache.cached(path, request, compute, results.KINDS["max_k_curve"])
        second = cache.cached(path, request, compute, results.KINDS["max_k_curve"])
        assert len(calls) == 1
        assert_same_curve(second, first)
        # overwrite recomputes even when the file holds the same request
        cache.cached(path, request, compute, results.KINDS["max_k_curve"], overwrite=True)
        assert len(calls) == 2

    def test_same_request_is_served_from_the_file(self, cached_file, compute_calls):
        path, curve = cached_file
        stamp = path.stat().st_mtime_ns
        assert curve.metadata["cache"] == "miss"
        # chunk size and progress do not change the values, so they are not part of the key
        again = ftws.max_k_curve(ftws.Planar(ARM4), failures=1, cache=path, chunk_size=100, progress=True, **BASE)
        assert len(compute_calls) == 1
        assert again.metadata["cache"] == "hit"
        assert path.stat().st_mtime_ns == stamp
        assert "cache" not in ftws.load(path).metadata  # how a copy was obtained is never stored
        assert_same_curve(again, curve)

    @pytest.mark.parametrize(
        "change, differs",
        [
            (dict(failures=2), "failures"),
            (dict(resolution=9), "grid.resolution"),
            (dict(bins=BINS + 1), "bins"),
            (dict(robot=[1.0, 0.8, 0.6, 0.5]), "robot.lengths"),
            (dict(dtype=np.float32), "dtype"),
            (dict(refine=True), "refine"),
            (dict(ranges=[None, (-1.0, 1.0), None, None]), "grid.lower"),
        ],
    )
    def test_changed_input_misses(self, change, differs, cached_file, compute_calls):
        path, _ = cached_file
        before = path.read_bytes()
        kwargs = dict(BASE, failures=1)
        kwargs.update(change)
        robot = ftws.Planar(kwargs.pop("robot", ARM4))
        with pytest.raises(ValueError, match=re.escape(str(path)) + ".*" + re.escape(differs) + ".*overwrite"):
            ftws.max_k_curve(robot, cache=path, progress=False, **kwargs)
        assert len(compute_calls) == 1  # nothing was computed
        assert path.read_bytes() == before

    def test_overwrite_replaces_a_different_result(self, cached_file, compute_calls):
        path, _ = cached_file
        other = ftws.Planar([1.0, 0.8, 0.6, 0.5])
        curve = ftws.max_k_curve(other, failures=1, cache=path, overwrite=True, progress=False, **BASE)
        assert len(compute_calls) == 2
        assert ftws.load(path).robot.describe() == other.describe()
        assert_same_curve(ftws.load(path), curve)

    @pytest.mark.parametrize("case", ["text", "foreign-hdf5"])
    def test_a_file_that_is_not_a_result_is_not_replaced(self, case, tmp_path, compute_calls):
        path = tmp_path / "notes.h5"
        BAD_FILES[case][0](path, None)
        before = path.read_bytes()
        with pytest.raises(ValueError, match=re.escape(str(path))):
            ftws.max_k_curve(ftws.Planar(ARM4), failures=1, cache=path, progress=False, **BASE)
        assert path.read_bytes() == before and not compute_calls
        if case == "text":  # not HDF5 at all (a robot file, say): not even overwrite replaces it
            with pytest.raises(ValueError, match=re.escape(str(path)) + ".*not an HDF5 file"):
                ftws.max_k_curve(ftws.Planar(ARM4), failures=1, cache=path, overwrite=True, progress=False, **BASE)
            assert path.read_bytes() == before and not compute_calls
            return
        ftws.max_k_curve(ftws.Planar(ARM4), failures=1, cache=path, overwrite=True, progress=False, **BASE)
        assert ftws.load(path).failures == 1 and len(compute_calls) == 1


def test_a_home_relative_path_is_expanded(curve64, tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    written = ftws.save(curve64, "~/sub/c.h5")
    assert written == tmp_path / "sub" / "c.h5" and written.is_file()
    assert_same_curve(ftws.load("~/sub/c.h5"), curve64)
    assert not (Path.cwd() / "~").exists()


# -------------------------------------------------------------------- platform maps
# Written before the platform map was on the common reader/writer (its own codec), and committed.
PLATFORM_FILE = Path(__file__).resolve().parent.parent / "results" / "ogsp-4-4-platform-position-k1.h5"
PLATFORM_FIELDS = ("reachable", "reachable_any", "k_worst", "k_best", "rho_worst", "rho_best", "worst_pose",
                   "best_pose", "sigmas")  # fmt: skip


def h5_contents(path) -> dict:
    """Every dataset and group of a file by h5py: values, attributes, dimension labels and attached scales."""
    out = {}
    with h5py.File(path, "r") as f:

        def visit(name, obj):
            attrs = {k: v for k, v in obj.attrs.items() if k not in ("DIMENSION_LIST", "REFERENCE_LIST")}
            if isinstance(obj, h5py.Dataset):
                dims = [(d.label, [s.name for s in d.values()]) for d in obj.dims]
                out[name] = (obj[()].tobytes(), obj.dtype.str, obj.shape, obj.is_scale, repr(attrs), dims)
            elif name != "provenance":  # the time and place of the save
                out[name] = repr(attrs)

        f.visititems(visit)
    return out


def test_an_old_platform_file_reads_and_writes_back_the_same(tmp_path):
    """The platform map on the common reader/writer keeps its datasets, attributes and dimension scales."""
    old = ftws.load(PLATFORM_FILE)
    assert old.workspace == "position" and old.axes == ("x", "y", "z") and old.platform.n_struts == 8
    with h5py.File(PLATFORM_FILE, "r") as f:  # the fields as h5py reads them, against the loaded result
        for field in PLATFORM_FIELDS:
            np.testing.assert_array_equal(getattr(old, field), f[field][()])
        for axis, edges in zip("xyz", old.edges):
            np.testing.assert_array_equal(edges, f[f"{axis}_edges"][()])
    written = ftws.save(old, tmp_path / "again.h5")
    assert h5_contents(written) == h5_contents(PLATFORM_FILE)


def test_a_platform_map_names_its_dimensions_by_its_workspace(tmp_path):
    """An orientation map's scales are roll, pitch, yaw (and their edges), attached to every per-cell dataset."""
    old = ftws.load(PLATFORM_FILE)
    request = dict(old.metadata["request"], workspace="orientation")
    turned = dataclasses.replace(old, workspace="orientation", binned=(3, 4, 5), metadata={"request": request})
    path = ftws.save(turned, tmp_path / "orientation.h5")
    with h5py.File(path, "r") as f:
        assert not {"x", "x_edges"} & set(f)
        for label, centres in zip(("roll", "pitch", "yaw"), turned.centres):
            assert f[label].is_scale and f[f"{label}_edges"].is_scale
            np.testing.assert_array_equal(f[label][()], centres)
        for field in PLATFORM_FIELDS:
            dims = [d.label for d in f[field].dims]
            assert dims[:3] == ["roll", "pitch", "yaw"]
            assert [s.name for s in f[field].dims[0].values()] == ["/roll"]
        assert [d.label for d in f["failure_sets"].dims] == ["failure_set", "failure"]
    loaded = ftws.load(path)
    assert loaded.axes == ("roll", "pitch", "yaw") and loaded.binned == (3, 4, 5)
    for a, b in zip(loaded.edges, old.edges):
        np.testing.assert_array_equal(a, b)


def rewritten(path, edit):
    """Edit a file through h5py and store a fresh digest: only the checks behind the digest can tell."""
    with h5py.File(path, "r+") as f:
        edit(f)
        hdf5.write_digest(f)
    return path


def platform_edits():
    def other_platform(f):
        inputs = hdf5.read_attrs(f["inputs"])
        inputs["platform"]["l_max"] = [x + 0.01 for x in inputs["platform"]["l_max"]]
        f["inputs"].attrs["platform"] = hdf5.to_json(inputs["platform"])

    def other_grid(f):
        grid = dict(hdf5.read_attrs(f["inputs"])["grid"])
        grid["fixed"] = list(grid["fixed"]) + [0.0]
        f["inputs"].attrs["grid"] = hdf5.to_json(grid)

    def other_sigmas(f):
        sigmas = f["sigmas"][()]
        f["sigmas"][...] = sigmas + 1.0

    def fewer_cells(f):
        k = f["k_best"][()]
        del f["k_best"]
        hdf5.write_dataset(f, "k_best", k[:-1], "one row short")

    return {
        "platform": (other_platform, "inputs.platform is not the platform of the stored request"),
        "grid": (other_grid, "inputs.grid is a grid of 7 joints, but a platform's poses have 6 coordinates"),
        "sigmas": (other_sigmas, "k_worst is not the minimum of sigmas"),
        "cells": (fewer_cells, r"'k_best' has shape \(9, 10, 10\).*should be 10"),
    }


@pytest.mark.parametrize("case", sorted(platform_edits()))
def test_an_edited_platform_file_is_refused(case, tmp_path):
    edit, message = platform_edits()[case]
    path = ftws.save(ftws.load(PLATFORM_FILE), tmp_path / "edited.h5")
    with pytest.raises(ValueError, match=message):
        ftws.load(rewritten(path, edit))
