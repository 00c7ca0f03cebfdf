"""No silent wrong answers, no lost work: bad input is an error or NaN, files are whole and checked.

Values are checked against independent references: numpy SVD of the same
Jacobian (tests/helpers.py), closed-form planar kinematics, and the exact
linear scaling of K with the arm's lengths.
"""

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from helpers import numpy_planar_jacobian, numpy_reduced_sigmas
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import ftws
from ftws.io import cache, hdf5

ARM = ftws.Planar([1.0, 0.8, 0.5])
SPATIAL = ftws.DH(d=[0.3, 0, 0, 0], a=[0, 1.0, 0.8, 0.4], alpha=[np.pi / 2, 0, 0, np.pi / 2])


# ------------------------------------------------------- integer angles
class TestIntegerAngles:
    def test_position_of_integer_q_is_the_float_position(self):
        # q = 0: the arm lies along x, so p = (sum of lengths, 0).
        np.testing.assert_allclose(np.asarray(ftws.position(ARM, np.array([0, 0, 0]))), [2.3, 0.0], rtol=1e-12)

    @pytest.mark.parametrize("fn", [ftws.position, ftws.jacobian, ftws.distance, ftws.joint_positions])
    @pytest.mark.parametrize("robot", [ARM, SPATIAL], ids=["planar", "dh"])
    def test_integer_and_bool_q_equal_float_q(self, fn, robot):
        q_int = np.array([[0, 1, -1, 2][: robot.n_joints], [1, 0, 0, 1][: robot.n_joints]])
        for q in (q_int, q_int.astype(np.int8), q_int != 0):
            got = np.asarray(fn(robot, q))
            assert np.issubdtype(got.dtype, np.floating)
            np.testing.assert_allclose(got, np.asarray(fn(robot, q.astype(np.float64))), rtol=1e-12, atol=1e-15)

    def test_integer_jacobian_matches_numpy(self):
        q = np.array([[0, 1, 2], [3, -1, 0]])
        np.testing.assert_allclose(np.asarray(ftws.jacobian(ARM, q)), numpy_planar_jacobian(ARM.lengths, q), rtol=1e-12)

    def test_float32_default_under_float32(self):
        got = np.asarray(ftws.position(ARM, np.array([0, 0, 0], dtype=np.float32)))
        np.testing.assert_allclose(got, [2.3, 0.0], rtol=1e-6)


# ------------------------------------------------- validation of q
class TestJointValues:
    @pytest.mark.parametrize("fn", [ftws.position, ftws.jacobian, ftws.distance, ftws.joint_positions])
    def test_wrong_last_axis_is_a_value_error(self, fn):
        with pytest.raises(ValueError, match=re.escape("q must have shape (..., 3)") + ".*got \\(2,\\)"):
            fn(ARM, np.zeros(2))
        with pytest.raises(ValueError, match="q must have shape"):
            fn(ARM, np.float64(0.5))

    @pytest.mark.parametrize("fn", [ftws.position, ftws.jacobian, ftws.distance, ftws.joint_positions])
    def test_lists_and_tuples(self, fn):
        want = np.asarray(fn(ARM, np.array([0.1, 0.2, 0.3])))
        np.testing.assert_array_equal(np.asarray(fn(ARM, [0.1, 0.2, 0.3])), want)
        np.testing.assert_array_equal(np.asarray(fn(ARM, (0.1, 0.2, 0.3))), want)

    def test_not_numbers_is_a_type_error(self):
        with pytest.raises(TypeError, match="q must"):
            ftws.position(ARM, ["a", "b", "c"])
        with pytest.raises(TypeError, match="ftws.Planar, ftws.DH or ftws.Chain"):
            ftws.position("planar:1,1", [0.0, 0.0])

    def test_validation_survives_python_O(self):
        code = "import ftws, numpy as np\ntry:\n ftws.jacobian(ftws.Planar([1, 1, 1]), np.zeros(2))\n"
        code += "except ValueError as e:\n print('ValueError', e)\n"
        out = subprocess.run([sys.executable, "-O", "-c", code], capture_output=True, text=True, timeout=120)
        assert "ValueError q must have shape" in out.stdout, out.stderr


# ------------------------------------------- non-finite input gives NaN
class TestNonFinite:
    @pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
    def test_robot_measures_give_nan_rows(self, bad):
        q = np.array([[0.3, 0.7, -0.4], [bad, 0.7, -0.4], [0.1, -1.2, 2.0]])
        good = q[[0, 2]]
        for fn, kw in [
            (ftws.fault_tolerance, dict(failures=1)),
            (ftws.reduced_sigmas, dict(failures=1)),
            (ftws.relative_manipulability, dict(failures=1)),
            (ftws.singular_values, {}),
        ]:
            out = fn(ARM, q, **kw)
            assert np.all(np.isnan(out[1])), fn.__name__
            np.testing.assert_array_equal(out[[0, 2]], fn(ARM, good, **kw))
        assert np.isnan(ftws.fault_tolerance(ARM, [np.nan, 0.7, -0.4], 1))

    def test_jacobian_measures_give_nan_rows(self):
        jac = np.array([[[1.0, 0, np.nan], [0, 1, 1]], [[1.0, 0, 0.5], [0, 1, 1]]])
        want = numpy_reduced_sigmas(jac[1], 1)
        for fn in (ftws.reduced_sigmas_of, ftws.fault_tolerance_of, ftws.relative_manipulability_of):
            out = fn(jac, 1)
            assert np.all(np.isnan(out[0])), fn.__name__
        np.testing.assert_allclose(ftws.reduced_sigmas_of(jac, 1)[1], want, rtol=1e-12)
        np.testing.assert_allclose(ftws.fault_tolerance_of(jac, 1)[1], want.min(), rtol=1e-12)
        assert np.all(np.isnan(ftws.reduced_sigmas_of([[1, 0, np.nan], [0, 1, 1]], 1)))


# ------------------------------------------------------ float32 range
SCALES = [1e-9, 1e-6, 1e-3, 1.0, 1e3, 1e6, 1e9, 1e11]
# A pose arm's length_scale is static, so each scale compiles its four float32 kernels anew (seconds each):
# one scale per way they run for this arm (reach 2.5): 1e-3 and 1 as given; 1e-9 and 1e6 rescaled to unit
# reach by the sigma, K and rho kernels (their squared minors would leave float32) but not by the
# singular values'; 1e11 rescaled by all four.
POSE_SCALES = [1e-9, 1e-3, 1.0, 1e6, 1e11]
POSE = ftws.Planar([1.0, 0.7, 0.5, 0.3], task="pose", length_scale=0.5)


class TestScaleRange:
    @pytest.mark.parametrize(
        "robot,scales", [(ARM, SCALES), (SPATIAL, SCALES), (POSE, POSE_SCALES)], ids=["robot0", "robot1", "robot2"]
    )
    def test_k_over_reach_is_scale_free_in_float32(self, robot, scales):
        """J scales linearly with the lengths, so K / reach and sigmas / reach must not depend on them."""
        q = np.random.default_rng(0).uniform(-np.pi, np.pi, (64, robot.n_joints))
        failures = 1
        unit = ftws.reduced_sigmas(robot, q, failures, dtype=np.float64) / robot.reach()
        for scale in scales:
            arm = robot.scaled(scale)
            got = ftws.reduced_sigmas(arm, q, failures, dtype=np.float32) / arm.reach()
            assert np.all(np.isfinite(got)), scale
            np.testing.assert_allclose(got, unit, atol=2e-6, rtol=0, err_msg=f"scale {scale}")
            k = ftws.fault_tolerance(arm, q, failures, dtype=np.float32) / arm.reach()
            np.testing.assert_allclose(k, unit.min(axis=-1), atol=2e-6, rtol=0, err_msg=f"scale {scale}")
            sv = ftws.singular_values(arm, q, dtype=np.float32) / arm.reach()
            np.testing.assert_allclose(sv, ftws.singular_values(robot, q, dtype=np.float64) / robot.reach(), atol=2e-6)
            rho = ftws.relative_manipulability(arm, q, failures, dtype=np.float32)
            np.testing.assert_allclose(rho, ftws.relative_manipulability(robot, q, failures), atol=1e-4)

    def test_raw_jacobians_of_any_scale(self):
        jac = np.random.default_rng(1).normal(size=(32, 3, 5))
        want = numpy_reduced_sigmas(jac, 2)
        for scale in (1e-15, 1e-9, 1e9, 1e15):
            got = ftws.reduced_sigmas_of(jac * scale, 2, dtype=np.float32) / scale
            np.testing.assert_allclose(got, want, atol=2e-6 * np.abs(jac).max())

    def test_max_k_curve_of_a_huge_arm(self):
        small = ftws.max_k_curve(ftws.Planar([1.0, 0.8, 0.5]), resolution=32, bins=20, dtype=np.float32, progress=False)
        big = ftws.max_k_curve(
            ftws.Planar([1e12, 8e11, 5e11]), resolution=32, bins=20, dtype=np.float32, progress=False
        )
        assert np.nanmax(big.max_k) > 0
        np.testing.assert_allclose(big.max_k / 1e12, small.max_k, atol=2e-6 * 2.3, equal_nan=True)

    def test_prismatic_arm_out_of_range_names_float64(self):
        arm = ftws.DH(
            d=[0.0, 0.0, 0.0, 0.0],
            a=[0.0, 1.0, 1.0, 1.0],
            alpha=[np.pi / 2, 0, 0, 0],
            prismatic=(True, False, False, False),
            prismatic_range=(0.0, 1.0),
        ).scaled(1e12)
        with pytest.raises(ValueError, match=re.escape("dtype=np.float64") + ".*--dtype float64"):
            ftws.fault_tolerance(arm, np.zeros(4), 1, dtype=np.float32)
        assert np.isfinite(ftws.fault_tolerance(arm, np.zeros(4), 1, dtype=np.float64))


# -------------------------------------------------- robots that cannot be
class TestDegenerateRobots:
    def test_zero_reach_dh_is_rejected(self):
        with pytest.raises(ValueError, match=r"reach must be finite and > 0.*d = \[0.0, 0.0\], a = \[0.0, 0.0\]"):
            ftws.DH(d=[0, 0], a=[0, 0], alpha=[0.5, 0.5])

    def test_overflowing_reach_is_rejected(self):
        with pytest.raises(ValueError, match=r"reach must be finite.*inf.*1e\+308"):
            ftws.Planar([1, 1e308, 1e308])
        with pytest.raises(ValueError, match=r"reach must be finite.*inf"):
            ftws.resolve("planar:1,1e308,1e308")
        with pytest.raises(ValueError, match=r"reach must be finite.*inf"):
            ftws.DH(d=[1e308, 1e308], a=[0, 0], alpha=[0, 0])

    def test_prismatic_arm_with_zero_links_still_reaches(self):
        arm = ftws.DH(d=[0.0], a=[0.0], alpha=[0.0], prismatic=(True,), prismatic_range=(0.0, 1.0))
        assert arm.reach() == 1.0


# ================================================================= files
RES, BINS = 16, 12


def small_curve(robot=ARM, **kw):
    return ftws.max_k_curve(robot, resolution=RES, bins=BINS, dtype=np.float64, progress=False, **kw)


def leftovers(folder):
    """Everything beside the result files: temporaries, lock files."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def float_offset(path, name, index):
    """Byte offset in the file of element ``index`` of the 1-D float64 dataset ``name``."""
    with h5py.File(path, "r") as f:
        ds = f[name]
        base = ds.id.get_chunk_info(0).byte_offset if ds.chunks else ds.id.get_offset()
        return base + index * ds.dtype.itemsize


class TestCorruption:
    def test_one_changed_float_is_not_served(self, tmp_path, compute_calls):
        path = tmp_path / "c.h5"
        want = small_curve(cache=path)
        bin_ = int(np.nanargmax(want.max_k))
        raw = bytearray(path.read_bytes())
        offset = float_offset(path, "max_k", bin_)
        raw[offset : offset + 8] = np.float64(want.max_k[bin_] * 1.5).tobytes()
        path.write_bytes(bytes(raw))
        with pytest.raises(ValueError, match=re.escape(str(path))):
            ftws.load(path)
        with pytest.warns(cache.CacheWarning, match=re.escape(str(path))):
            again = small_curve(cache=path)
        assert len(compute_calls) == 2 and again.metadata["cache"] == "overwrite"
        np.testing.assert_array_equal(again.max_k, want.max_k)
        np.testing.assert_array_equal(ftws.load(path).max_k, want.max_k)  # the file is whole again

    @pytest.mark.parametrize(
        "damage, fragment",
        [
            (lambda f, b: f["max_k"].__setitem__(b, f["max_k"][b] * 1.5), "max_k is not the minimum of sigmas"),
            (lambda f, b: (f["max_k"].__setitem__(b, -1.0), f["sigmas"].__setitem__(b, -1.0)), "K >= 0"),
        ],
        ids=["max_k-not-min", "negative"],
    )
    def test_broken_invariants_with_valid_checksums(self, damage, fragment, tmp_path, compute_calls):
        path = tmp_path / "c.h5"
        want = small_curve(cache=path)
        with h5py.File(path, "r+") as f:  # h5py recomputes the checksums: only the invariants can tell
            damage(f, int(np.nanargmax(want.max_k)))
        with pytest.raises(ValueError, match=re.escape(str(path)) + ".*" + re.escape(fragment)):
            ftws.load(path)
        with pytest.warns(cache.CacheWarning, match=re.escape(fragment)):
            small_curve(cache=path)
        assert len(compute_calls) == 2
        np.testing.assert_array_equal(ftws.load(path).max_k, want.max_k)

    def test_every_dataset_is_checksummed(self, tmp_path):
        path = ftws.save(small_curve(k_opt=0.3), tmp_path / "c.h5")
        with h5py.File(path, "r") as f:
            arrays = []
            f.visititems(lambda name, obj: arrays.append(obj) if isinstance(obj, h5py.Dataset) else None)
            assert arrays and all(ds.fletcher32 for ds in arrays if ds.size > 0 and ds.ndim > 0)


def as_format_1(path):
    """Rewrite a result file the way format version 1 stored it: no checksums, no revision."""
    old = path.with_name("v1.h5")
    with h5py.File(path, "r") as src, h5py.File(old, "w") as dst:
        for key, value in src.attrs.items():
            if key not in ("ftws_revision", hdf5.DIGEST, hdf5.DIGEST_PARTS):
                dst.attrs[key] = value
        dst.attrs["ftws_format_version"] = np.int64(1)

        def copy(name, obj):
            if isinstance(obj, h5py.Group):
                group = dst.require_group(name)
            else:
                group = dst.create_dataset(name, data=obj[()])
            for key, value in obj.attrs.items():
                group.attrs[key] = value

        src.visititems(copy)
    os.replace(old, path)


class TestRevision:
    def test_other_revision_is_recomputed(self, tmp_path, compute_calls):
        path = tmp_path / "c.h5"
        want = small_curve(cache=path)
        with h5py.File(path, "r+") as f:
            f.attrs["ftws_revision"] = np.int64(hdf5.RESULT_REVISION + 1)
        with pytest.warns(cache.CacheWarning, match="revision"):
            again = small_curve(cache=path)
        assert len(compute_calls) == 2 and again.metadata["cache"] == "overwrite"
        assert hdf5.read_header(path).revision == hdf5.RESULT_REVISION
        np.testing.assert_array_equal(again.max_k, want.max_k)

    def test_format_1_files_still_load_but_are_not_reused(self, tmp_path, compute_calls):
        path = tmp_path / "c.h5"
        want = small_curve(cache=path, k_opt=0.3)
        as_format_1(path)
        assert hdf5.read_header(path).format_version == 1
        with pytest.warns(hdf5.UnverifiedResultWarning, match="no digest"):
            old = ftws.load(path)
        for name in ("max_k", "sigmas", "argmax_q", "bin_edges"):
            np.testing.assert_array_equal(getattr(old, name), getattr(want, name))
        with pytest.warns(cache.CacheWarning, match="revision"):
            small_curve(cache=path, k_opt=0.3)
        assert len(compute_calls) == 2 and hdf5.read_header(path).format_version == hdf5.FORMAT_VERSION


LOCKER = """
import fcntl, os, sys, time
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)
fcntl.flock(fd, fcntl.LOCK_EX)
print("locked", flush=True)
time.sleep(60)
"""


class TestConcurrentWriters:
    def test_a_second_writer_is_refused(self, tmp_path, compute_calls):
        path = tmp_path / "c.h5"
        curve = small_curve()
        holder = subprocess.Popen(
            [sys.executable, "-c", LOCKER, str(tmp_path / ".c.h5.lock")], stdout=subprocess.PIPE, text=True
        )
        try:
            assert holder.stdout.readline().strip() == "locked"
            with pytest.raises(RuntimeError, match="another ftws run is writing " + re.escape(str(path))):
                ftws.save(curve, path)
            with pytest.raises(RuntimeError, match="another ftws run is writing"):
                small_curve(cache=path)
            assert len(compute_calls) == 1 and not path.exists()  # refused before computing
        finally:
            holder.kill()
            holder.wait()
            holder.stdout.close()
        ftws.save(curve, path)  # the lock went with its holder
        assert leftovers(tmp_path) == []


class TestOverwriting:
    def test_a_symlink_is_written_through(self, tmp_path):
        target = tmp_path / "store" / "c.h5"
        target.parent.mkdir()
        ftws.save(small_curve(), target)
        link = tmp_path / "link.h5"
        link.symlink_to(target)
        other = small_curve(ftws.Planar([1.0, 0.5, 0.5]))
        ftws.save(other, link)
        assert link.is_symlink() and link.resolve() == target.resolve()
        assert ftws.load(target).robot.describe() == other.robot.describe()

    def test_the_files_mode_is_kept(self, tmp_path):
        path = ftws.save(small_curve(), tmp_path / "c.h5")
        path.chmod(0o640)
        ftws.save(small_curve(ftws.Planar([1.0, 0.5, 0.5])), path)
        assert path.stat().st_mode & 0o777 == 0o640

    def test_a_read_only_file_is_refused(self, tmp_path):
        path = ftws.save(small_curve(), tmp_path / "c.h5")
        before = path.read_bytes()
        path.chmod(0o444)
        with pytest.raises(PermissionError, match=re.escape(str(path)) + ".*read-only"):
            ftws.save(small_curve(ftws.Planar([1.0, 0.5, 0.5])), path)
        assert path.read_bytes() == before and path.stat().st_mode & 0o777 == 0o444
        assert leftovers(tmp_path) == []

    def test_a_robot_file_is_never_replaced(self, tmp_path):
        robot_file = tmp_path / "arm.json"
        ftws.write_robot_file(ARM, robot_file)
        before = robot_file.read_bytes()
        with pytest.raises(ValueError, match=re.escape(str(robot_file)) + ".*not an HDF5 file"):
            ftws.save(small_curve(), robot_file)
        with pytest.raises(ValueError, match="not an HDF5 file"):
            small_curve(cache=robot_file, overwrite=True)
        assert robot_file.read_bytes() == before


# ------------------------------------------------------- killed writes
KILLED_WRITE = """
import os, signal, sys
import jax
jax.config.update("jax_enable_x64", True)
import numpy as np
import ftws
from ftws.results import fields as curve_module  # the one writer of every kind's datasets

path, signame = sys.argv[1], sys.argv[2]
write_dataset = curve_module.write_dataset

def dying(group, name, data, description):
    ds = write_dataset(group, name, data, description)
    if name == "sigmas":  # half the datasets are in the temporary file
        os.kill(os.getpid(), getattr(signal, signame))
    return ds

curve_module.write_dataset = dying
ftws.max_k_curve(ftws.Planar([1.0, 0.8, 0.5]), resolution=48, bins=50000, dtype=np.float64, progress=False,
                 cache=path)
print("not killed")
"""


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGKILL"])
def test_a_killed_save_leaves_nothing_and_the_next_run_is_whole(signame, tmp_path, compute_calls):
    path = tmp_path / "c.h5"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(ftws.__file__).parents[1]), *sys.path]))
    run = subprocess.run(
        [sys.executable, "-c", KILLED_WRITE, str(path), signame], capture_output=True, text=True, timeout=300, env=env
    )
    assert run.returncode == -getattr(signal, signame), run.stderr[-2000:]
    assert not path.exists()
    if signame == "SIGTERM":  # cleaned up by the process itself
        assert leftovers(tmp_path) == []
    else:  # SIGKILL cannot be caught: the next write removes what was left (and the unheld lock file)
        assert sorted(name.endswith(".tmp") for name in leftovers(tmp_path) if name != ".c.h5.lock") == [True]
    again = ftws.max_k_curve(ARM, resolution=48, bins=50000, dtype=np.float64, progress=False, cache=path)
    assert again.metadata["cache"] == "miss" and leftovers(tmp_path) == []
    fresh = ftws.max_k_curve(ARM, resolution=48, bins=50000, dtype=np.float64, progress=False)
    loaded = ftws.load(path)
    for name in ("max_k", "sigmas", "argmax_q", "argmax_distance", "bin_edges"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(fresh, name), err_msg=name)


def test_leftovers_of_dead_or_reused_pids_are_removed(tmp_path):
    path = ftws.save(small_curve(), tmp_path / "c.h5")
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
        names = {
            "dead": f".c.h5.{int(dead.stdout)}.0a1b.tmp",  # its process is gone
            "reused": f".c.h5.{sleeper.pid}.0a1c.tmp",  # written long before its pid's process started
            "live": ".c.h5.1.0a1d.tmp",  # pid 1 started before it was written: not ours to remove
            "other-target": f".d.h5.{int(dead.stdout)}.0a1e.tmp",
        }
        for name in names.values():
            (tmp_path / name).write_bytes(b"partial")
        hour_ago = path.stat().st_mtime - 3600
        os.utime(tmp_path / names["reused"], (hour_ago, hour_ago))
        ftws.save(small_curve(), path)
        assert leftovers(tmp_path) == sorted([names["live"], names["other-target"]])
    finally:
        sleeper.kill()
        sleeper.wait()


# ------------------------------------------------ random robots and arrays
def often(good, bad):
    """Mostly good values (three in four), so that most examples get as far as the numbers."""
    return st.one_of(good, good, good, bad)


def lengths_strategy(n):
    bad_entry = st.sampled_from([0.0, -1.0, np.nan, np.inf, 1e308])
    bad = st.lists(st.one_of(st.floats(1e-3, 1e3), bad_entry), min_size=0, max_size=5)
    return often(st.lists(st.floats(1e-2, 1e2), min_size=n, max_size=n), bad)


@st.composite
def robots(draw):
    n = draw(st.integers(3, 5))
    if draw(st.booleans()):
        task = draw(often(st.just("position"), st.sampled_from(["pose", "spin"])))
        return ("Planar", dict(lengths=draw(lengths_strategy(n)), task=task, length_scale=draw(st.floats(0.1, 2.0))))
    n = draw(st.integers(4, 5))
    angles = st.lists(st.floats(-np.pi, np.pi), min_size=n, max_size=n)
    d, a = draw(lengths_strategy(n)), draw(lengths_strategy(n))
    return ("DH", dict(d=d[:n], a=(a + [0.5] * n)[:n], alpha=draw(angles)))


def configurations(n):
    value = often(st.floats(-4, 4), st.sampled_from([np.nan, np.inf, 0, 1]))
    width = often(st.just(n), st.integers(0, 6))
    return width.flatmap(lambda w: st.lists(st.lists(value, min_size=w, max_size=w), min_size=1, max_size=4))


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(robots(), st.data())
def test_random_input_is_a_clean_error_or_a_correct_result(spec, data):
    kind, kwargs = spec
    try:
        robot = ftws.Planar(**kwargs) if kind == "Planar" else ftws.DH(**kwargs)
    except (ValueError, TypeError) as exc:
        event(f"bad robot: {type(exc).__name__}")
        return
    n, m = robot.n_joints, robot.task_dim
    q = data.draw(configurations(n))
    failures = data.draw(often(st.integers(1, max(1, n - m)), st.one_of(st.integers(-1, 4), st.just(True))))
    try:
        jac = np.asarray(ftws.jacobian(robot, q))
        sigmas = ftws.reduced_sigmas(robot, q, failures)
        k = ftws.fault_tolerance(robot, q, failures)
        p = np.asarray(ftws.position(robot, q))
    except (ValueError, TypeError) as exc:
        event(f"bad q or failures: {str(exc)[:40]}")
        return
    q = np.asarray(q, dtype=np.float64)
    assert q.shape[-1] == n and isinstance(failures, int) and 1 <= failures <= n - m
    finite = np.all(np.isfinite(q), axis=-1)
    assert np.all(np.isnan(sigmas[~finite])) and np.all(np.isnan(k[~finite]))
    if kind == "Planar" and robot.task == "position":  # the Jacobian itself, written out in numpy
        np.testing.assert_allclose(jac[finite], numpy_planar_jacobian(robot.lengths, q[finite]), atol=1e-12)
        phi = np.cumsum(q[finite], axis=-1)
        np.testing.assert_allclose(p[finite, 0], (robot.lengths * np.cos(phi)).sum(-1), atol=1e-12)
    want = numpy_reduced_sigmas(jac[finite], failures)
    floor = 64 * np.finfo(np.float64).eps * np.linalg.norm(jac[finite], 2, axis=(-2, -1))[..., None]
    assert np.all(np.isfinite(sigmas[finite]))
    assert np.all(np.abs(sigmas[finite] - want) <= 1e-9 * want + floor)
    np.testing.assert_array_equal(k[finite], sigmas[finite].min(axis=-1))
    event("checked against numpy" + (" (with non-finite rows)" if not finite.all() else ""))


@pytest.mark.parametrize("offset, dtype", [(1e308, np.float64), (1e30, np.float32)])
def test_a_jacobian_far_smaller_than_the_reach_keeps_its_sigmas(offset, dtype):
    """A huge offset along a joint axis makes the reach huge but leaves the Jacobian O(1) (found by the
    property test above): scaled to unit reach, its entries left the range of the squared minors (or
    fell below the smallest normal number) and every sigma came out 0.  Against numpy SVD in float64."""
    robot = ftws.DH(d=[1.0, 1.0, offset, 1.0], a=[1.0] * 4, alpha=[0.0, 0.0, 1.0, 0.0])
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (64, 4))
    q[0] = 0.0  # the configuration hypothesis found
    jac = np.asarray(ftws.jacobian(robot, q), dtype=np.float64)
    want = numpy_reduced_sigmas(jac, 1)
    got = ftws.reduced_sigmas(robot, q.astype(dtype), 1, dtype=dtype)
    scale = np.linalg.norm(jac, 2, axis=(-2, -1))[..., None]
    tol = 1e-9 if dtype == np.float64 else 1e-5
    assert np.all(np.abs(got - want) <= tol * scale)
    assert want.max() > 0.1  # not all zero: the case the old scaling got wrong
