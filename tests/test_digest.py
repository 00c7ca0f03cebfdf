"""Result files that were damaged or edited never give an answer: the digest, the shapes, the inputs.

Each file is damaged below ftws, through its raw bytes or through h5py (which rewrites HDF5's own
checksums), and must then be refused by ``ftws.load`` (a ValueError naming the file and what differs),
recomputed with a CacheWarning by the cache, and reported part by part by ``ftws info --verify``.
A valid file on read-only media is served without a lock.
"""

import ast
import errno
import os
import re
from pathlib import Path

import h5py
import numpy as np
import pytest

import ftws
from ftws.cli import common as cli_common
from ftws.cli import main as cli
from ftws.io import atomic, cache, hdf5

ARM = ftws.Planar([1.0, 0.8, 0.5])
RES, BINS = 16, 12


def small_curve(**kw):
    return ftws.max_k_curve(ARM, resolution=RES, bins=BINS, dtype=np.float64, progress=False, **kw)


@pytest.fixture
def cached_curve(tmp_path, compute_calls):
    path = tmp_path / "c.h5"
    curve = small_curve(cache=path)
    assert len(compute_calls) == 1
    return path, curve


def refused_then_recomputed(path, want, compute_calls, fragment):
    """``ftws.load`` refuses the file naming it and ``fragment``; the cache recomputes it with a warning."""
    with pytest.raises(ValueError, match=re.escape(str(path)) + ".*" + fragment):
        ftws.load(path)
    with pytest.warns(cache.CacheWarning, match=fragment):
        again = small_curve(cache=path)
    assert again.metadata["cache"] == "overwrite" and len(compute_calls) == 2
    np.testing.assert_array_equal(again.max_k, want.max_k)
    np.testing.assert_array_equal(ftws.load(path).max_k, want.max_k)  # whole again


# ------------------------------------------------------------------ attributes
def test_a_flipped_byte_in_the_stored_robot_is_refused(cached_curve, compute_calls):
    """Fletcher-32 covers datasets only: the robot is an attribute, and only the digest sees it changed."""
    path, want = cached_curve
    original = path.read_bytes()
    with h5py.File(path, "r") as f:
        stored = f["inputs"].attrs["robot"]
    assert '"lengths": [1.0, 0.8, 0.5]' in stored
    # The request holds the same robot text: flip the digit in the copy that is the inputs' attribute.
    starts = [m.start() for m in re.finditer(re.escape(stored.encode()), original)]
    for start in starts:
        raw = bytearray(original)
        raw[start + stored.index("0.8") + 2] = ord("9")
        path.write_bytes(bytes(raw))
        with h5py.File(path, "r") as f:
            if '"lengths": [1.0, 0.9, 0.5]' in f["inputs"].attrs["robot"]:  # still valid HDF5, still a robot
                break
    else:
        pytest.fail(f"no copy of the robot among {len(starts)} is the inputs' attribute")
    refused_then_recomputed(path, want, compute_calls, "'inputs' differs")


def test_an_h5py_edit_of_the_stored_bins_is_refused(cached_curve, compute_calls):
    path, want = cached_curve
    with h5py.File(path, "r+") as f:
        f["inputs"].attrs["bins"] = np.int64(BINS + 1)
    refused_then_recomputed(path, want, compute_calls, "'inputs' differs")


def test_consistent_rewritten_datasets_are_refused(cached_curve, compute_calls):
    """max K raised in one bin with sigmas to match: checksums and invariants hold, the digest does not."""
    path, want = cached_curve
    best = int(np.nanargmax(want.max_k))
    with h5py.File(path, "r+") as f:
        sigmas = f["sigmas"][()]
        sigmas[best] *= 1.5
        f["sigmas"][...] = sigmas
        f["max_k"][best] = sigmas[best].min()
    refused_then_recomputed(path, want, compute_calls, "'max_k' differs")


def test_a_changed_kind_is_damage_not_a_newer_kind(cached_curve):
    path, _ = cached_curve
    with h5py.File(path, "r+") as f:
        f.attrs["kind"] = "max_k_curvf"
    with pytest.raises(ValueError, match="fails its digest.*root attributes"):
        ftws.load(path)


def test_info_verify_names_the_part_that_differs(cached_curve, capsys):
    path, _ = cached_curve
    assert cli.main(["info", "--verify", str(path)]) == 0
    assert re.search(r"digest: +ok: \d+ parts", capsys.readouterr().out)
    with h5py.File(path, "r+") as f:
        f["provenance"].attrs["dtype"] = "float32"
    assert cli.main(["info", "--verify", str(path)]) == 1
    captured = capsys.readouterr()
    assert re.search(r"digest: +FAILED: 'provenance' differs from what was written", captured.out)
    assert "ftws: error:" in captured.err and "'provenance' differs" in captured.err
    assert cli.main(["info", str(path)]) == 1  # plain info checks it too
    assert "'provenance' differs" in capsys.readouterr().err


# ------------------------------------------------------------------ shapes, inputs
def rewrite(path, edit):
    """Edit a file through h5py and store a fresh digest: only the checks behind the digest can tell."""
    with h5py.File(path, "r+") as f:
        edit(f)
        hdf5.write_digest(f)
    assert not hdf5.digest_differences(h5py.File(path, "r"))


def test_arrays_that_disagree_with_the_failure_sets_are_refused(cached_curve, compute_calls):
    """sigmas with a column too many (max_k still their row minimum): caught by shape, not by a crash."""
    path, want = cached_curve

    def widen(f):
        sigmas = f["sigmas"][()]
        del f["sigmas"]
        hdf5.write_dataset(f, "sigmas", np.concatenate([sigmas, sigmas[:, :1] + 1.0], axis=1), "too wide")

    rewrite(path, widen)
    refused_then_recomputed(path, want, compute_calls, r"'sigmas' has shape \(12, 4\).*should be 3")


def test_arrays_that_disagree_with_the_bins_are_refused(cached_curve, compute_calls):
    path, want = cached_curve

    def shorten(f):
        for name in ("argmax_distance",):
            values = f[name][()]
            del f[name]
            hdf5.write_dataset(f, name, values[:-1], "one bin short")

    rewrite(path, shorten)
    refused_then_recomputed(path, want, compute_calls, "'argmax_distance' has shape")


def test_inputs_are_compared_with_the_request(cached_curve, compute_calls):
    """A robot edited consistently (digest rewritten) is not the robot of the request it is stored under."""
    path, want = cached_curve

    def other_robot(f):
        stored = f["inputs"].attrs["robot"]
        f["inputs"].attrs["robot"] = stored.replace("0.8", "0.7")

    rewrite(path, other_robot)
    refused_then_recomputed(path, want, compute_calls, "inputs.robot is not the robot of the stored request")


def test_a_grid_of_other_joints_is_refused(cached_curve):
    path, _ = cached_curve

    def bigger_grid(f):
        inputs = hdf5.read_attrs(f["inputs"])
        grid = dict(inputs["grid"])
        grid["fixed"] = list(grid["fixed"]) + [0.0]
        f["inputs"].attrs["grid"] = hdf5.to_json(grid)

    rewrite(path, bigger_grid)
    with pytest.raises(ValueError, match="inputs.grid is a grid of 4 joints, but the robot has 3"):
        ftws.load(path)


# ------------------------------------------------------------------ files before the digest
def as_format_2(path):
    """The file as format 2 wrote it: no digest."""
    with h5py.File(path, "r+") as f:
        del f.attrs[hdf5.DIGEST]
        del f.attrs[hdf5.DIGEST_PARTS]
        f.attrs["ftws_format_version"] = np.int64(2)


def test_files_without_a_digest_load_unverified_and_are_recomputed(cached_curve, compute_calls):
    path, want = cached_curve
    as_format_2(path)
    with pytest.warns(hdf5.UnverifiedResultWarning, match="no digest.*attributes.*were not"):
        old = ftws.load(path)
    np.testing.assert_array_equal(old.max_k, want.max_k)
    np.testing.assert_array_equal(old.sigmas, want.sigmas)
    with pytest.warns(cache.CacheWarning, match="no digest"):
        again = small_curve(cache=path)
    assert len(compute_calls) == 2 and again.metadata["cache"] == "overwrite"
    assert hdf5.read_header(path).digest is not None


def test_a_format_3_file_that_lost_its_digest_is_refused(cached_curve):
    path, _ = cached_curve
    with h5py.File(path, "r+") as f:
        del f.attrs[hdf5.DIGEST]
        del f.attrs[hdf5.DIGEST_PARTS]
    with pytest.raises(ValueError, match="digest is missing"):
        ftws.load(path)


@pytest.mark.parametrize("path", sorted(Path("results").rglob("*.h5")), ids=str)
def test_committed_results_carry_a_digest(path):
    assert hdf5.read_header(path).digest is not None
    assert not hdf5.digest_differences(h5py.File(path, "r"))


# ------------------------------------------------------------------ read-only media
def read_only_media(monkeypatch):
    """From now on, creating any file fails as it does on a read-only file system (root passes chmod)."""

    def refuse(lock, target):
        raise OSError(errno.EROFS, "Read-only file system", str(lock))

    monkeypatch.setattr(atomic, "_acquire", refuse)
    monkeypatch.setattr(cli_common, "_takes_files", lambda directory: False)


def test_a_valid_cached_result_on_read_only_media_is_served(cached_curve, compute_calls, monkeypatch):
    path, want = cached_curve
    read_only_media(monkeypatch)
    hit = small_curve(cache=path)
    assert hit.metadata["cache"] == "hit" and len(compute_calls) == 1
    np.testing.assert_array_equal(hit.max_k, want.max_k)
    with pytest.raises(OSError, match="Read-only"):
        small_curve(cache=path, overwrite=True)  # writing still needs the lock


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in a read-only folder")
def test_a_read_only_folder_serves_its_cached_result(cached_curve, compute_calls):
    path, want = cached_curve
    path.parent.chmod(0o555)
    try:
        assert small_curve(cache=path).metadata["cache"] == "hit"
    finally:
        path.parent.chmod(0o755)


def test_the_cli_serves_a_cached_result_on_read_only_media(tmp_path, capsys, monkeypatch):
    path = tmp_path / "c.h5"
    args = ["curve", "planar:1,0.8,0.5", "-r", str(RES), "-b", str(BINS), "--dtype", "float64", "-o", str(path)]
    assert cli.main([*args, "--quiet", "--no-plot"]) == 0
    read_only_media(monkeypatch)
    assert cli.main([*args, "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "read-only" in captured.err and "no figure is drawn" in captured.err
    assert not path.with_suffix(".png").exists()


# ------------------------------------------------------------------ layers
PACKAGE = Path(ftws.__file__).parent


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
    return {name for name in out if name.startswith("ftws")}


def test_results_sit_below_the_maps_and_plots_use_result_types():
    """io imports no result or map; the results wing imports no map; the plots import no map (but the request's
    robot helpers)."""
    for path in (PACKAGE / "io").glob("*.py"):
        assert not {m for m in imported_modules(path) if m.startswith(("ftws.maps", "ftws.results"))}, path
    for path in (PACKAGE / "results").glob("*.py"):
        upward = {m for m in imported_modules(path) if m.startswith(("ftws.maps", "ftws.plot", "ftws.cli"))}
        assert not upward, path
    for path in (PACKAGE / "plot").glob("*.py"):
        assert {m for m in imported_modules(path) if m.startswith("ftws.maps")} <= {"ftws.maps.request"}, path


def test_one_compute_or_load_step():
    """Every map goes through ftws.results.kinds.obtained: none imports the cache or the file format itself."""
    for path in [*(PACKAGE / "maps").rglob("*.py"), *(PACKAGE / "platforms").rglob("*.py")]:
        assert not {m for m in imported_modules(path) if m.startswith("ftws.io") and m != "ftws.io.provenance"}, path
