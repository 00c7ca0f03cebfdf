"""No silent wrong answers, no lost work: bad input is an error or NaN, files are whole and checked.

Values are checked against independent references: numpy SVD of the same
Jacobian (tests/helpers.py), closed-form planar kinematics, and the exact
linear scaling of K with the arm's lengths.
"""

import re
import subprocess
import sys

import numpy as np
import pytest
from helpers import numpy_planar_jacobian, numpy_reduced_sigmas

import ftws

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
        with pytest.raises(TypeError, match="Planar or ftws.DH"):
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


class TestScaleRange:
    @pytest.mark.parametrize("robot", [ARM, SPATIAL, ftws.Planar([1.0, 0.7, 0.5, 0.3], task="pose", length_scale=0.5)])
    def test_k_over_reach_is_scale_free_in_float32(self, robot):
        """J scales linearly with the lengths, so K / reach and sigmas / reach must not depend on them."""
        q = np.random.default_rng(0).uniform(-np.pi, np.pi, (64, robot.n_joints))
        failures = 1
        unit = ftws.reduced_sigmas(robot, q, failures, dtype=np.float64) / robot.reach()
        for scale in SCALES:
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
