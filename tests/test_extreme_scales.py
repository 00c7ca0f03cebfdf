"""Lengths beyond float32's range: refused with a message that names float64, never a silent 0 or inf.

float64 rescales such arms and Jacobians exactly (a power of two) and is the reference, with numpy SVD.
"""

import re

import numpy as np
import pytest
from helpers import numpy_reduced_sigmas

import ftws

FLOAT64 = re.escape("dtype=np.float64") + ".*" + re.escape("--dtype float64")
JAC = np.random.default_rng(3).normal(size=(8, 3, 4))


@pytest.mark.parametrize("scale", [1e-50, 1e-40, 1e300])
def test_float32_refuses_jacobians_it_cannot_hold(scale):
    """Cast to float32 first, a 1e-50 Jacobian became 0 (K = 0) and a 1e300 one inf (K NaN)."""
    with pytest.raises(ValueError, match=FLOAT64):
        ftws.fault_tolerance_of(JAC * scale, 1, dtype=np.float32)
    with pytest.raises(ValueError, match=FLOAT64):
        ftws.reduced_sigmas_of(JAC * scale, 1, dtype=np.float32)
    # float64 holds them: exactly rescaled, against numpy SVD of the same matrices.
    got = ftws.reduced_sigmas_of(JAC * scale, 1, dtype=np.float64)
    np.testing.assert_allclose(got / scale, numpy_reduced_sigmas(JAC, 1), rtol=1e-9)
    # The relative manipulability is unitless: any scale runs in float32, rescaled before the cast.
    rho = ftws.relative_manipulability_of(JAC * scale, 1, dtype=np.float32)
    np.testing.assert_allclose(rho, ftws.relative_manipulability_of(JAC, 1, dtype=np.float64), atol=1e-5)


@pytest.mark.parametrize("scale", [1e-45, 1e36])
def test_float32_refuses_arms_it_cannot_hold(scale):
    """An arm of reach ~1e-45 gave K = 0 in float32 (its power-of-two unit rounded to 0 in float32)."""
    arm = ftws.Planar([1.0, 0.8, 0.5])
    q = np.random.default_rng(4).uniform(-np.pi, np.pi, (8, 3))
    small = arm.scaled(scale)
    with pytest.raises(ValueError, match=FLOAT64):
        ftws.fault_tolerance(small, q, 1, dtype=np.float32)
    with pytest.raises(ValueError, match=FLOAT64):
        ftws.max_k_curve(small, resolution=8, bins=4, dtype=np.float32, progress=False)
    want = ftws.fault_tolerance(arm, q, 1, dtype=np.float64)
    np.testing.assert_allclose(ftws.fault_tolerance(small, q, 1, dtype=np.float64) / scale, want, rtol=1e-9)


def test_float32_keeps_what_it_can_hold():
    """The edges of the accepted range still agree with numpy SVD (no refusal inside the range)."""
    for scale in (1e-30, 1e30):
        got = ftws.reduced_sigmas_of(JAC * scale, 1, dtype=np.float32).astype(np.float64) / scale
        np.testing.assert_allclose(got, numpy_reduced_sigmas(JAC, 1), atol=2e-6 * np.abs(JAC).max())
