"""The checks of ftws.validation, seen through the public functions that use them: one message per mistake."""

from __future__ import annotations

import numpy as np
import pytest

import ftws
from ftws import validation

ARM = ftws.Planar([1.0, 1.0, 1.0])


@pytest.mark.parametrize("value", [True, np.bool_(True), 2.0, "2", None])
def test_the_integer_test_refuses_what_is_not_an_integer(value):
    # bool is an int to Python, but failures=True is a mistake, not 1; numpy's bool too
    assert not validation.is_integer(value)
    with pytest.raises(TypeError, match="failures must be an integer"):
        validation.failure_count(value, 3, 2)


@pytest.mark.parametrize("value", [2, np.int64(2), np.uint8(2)])
def test_the_integer_test_takes_python_and_numpy_integers(value):
    assert validation.is_integer(value)
    assert validation.integer_at_least("bins", value, 1) == 2 and type(validation.positive_int("bins", value)) is int


@pytest.mark.parametrize(
    "call",
    [
        lambda f: ftws.fault_tolerance(ARM, np.zeros(3), f),
        lambda f: ftws.reduced_sigmas(ARM, np.zeros(3), f),
        lambda f: ftws.fault_tolerance_of(np.ones((2, 3)), f),
        lambda f: ftws.relative_manipulability_of(np.ones((2, 3)), f),
        lambda f: ftws.enumerate_designs(ftws.optimal_jacobian_4r(), f),
        lambda f: ftws.optimal_relative_manipulability(3, 2, f),
    ],
)
@pytest.mark.parametrize("failures", [None, True, 1.0])
def test_every_layer_says_the_same_about_a_bad_failure_count(call, failures):
    # one check (kernel, designs and the measures alike), a TypeError that names failures and the value
    with pytest.raises(TypeError, match=f"failures must be an integer, got {failures!r}"):
        call(failures)


@pytest.mark.parametrize(
    "call",
    [
        lambda f: ftws.fault_tolerance(ARM, np.zeros(3), f),
        lambda f: ftws.fault_tolerance_of(np.ones((2, 3)), f),
        lambda f: ftws.max_k_curve(ARM, f),
    ],
)
def test_a_failure_count_out_of_range_names_n_minus_m(call):
    # n = 3 joints, m = 2 task coordinates: k = 2 would leave a 2 x 1 reduced Jacobian, of rank <= 1
    with pytest.raises(ValueError, match=r"failures must be between 1 and n - m = 1 .*got 2"):
        call(2)


def test_complex_joint_angles_and_jacobians_are_a_type_error():
    # numpy would keep the real part with only a ComplexWarning; the imaginary part is not a small error
    q = np.zeros((4, 3)) + 1e-3j
    for call in (ftws.fault_tolerance, ftws.reduced_sigmas, ftws.relative_manipulability):
        with pytest.raises(TypeError, match="q must hold real numbers, got complex numbers"):
            call(ARM, q, 1)
    with pytest.raises(TypeError, match="q must hold real numbers"):
        ftws.singular_values(ARM, q)
    with pytest.raises(TypeError, match="q must hold real numbers"):
        ftws.position(ARM, q)
    jac = np.ones((2, 3)) * (1 + 1j)
    for call in (ftws.fault_tolerance_of, ftws.reduced_sigmas_of, ftws.relative_manipulability_of):
        with pytest.raises(TypeError, match="jac must hold real numbers, got complex numbers"):
            call(jac, 1)
    with pytest.raises(TypeError, match="jacobian must hold real numbers, got complex numbers"):
        ftws.arm_from_jacobian(np.ones((6, 8)) * 1j)


def test_real_input_still_passes_the_complex_check():
    # integers and bools are real numbers: K_1 of the stretched arm (q = 0) is 0 whatever the input type
    for q in (np.zeros(3, dtype=int), [0, 0, 0], np.zeros(3, dtype=bool)):
        assert ftws.fault_tolerance(ARM, q, 1) == 0.0


def test_a_result_too_large_for_memory_is_refused_naming_the_parameter_and_the_memory():
    # 10**10 bins of a 3R curve hold 10**10 x (6 + 3 + C(3, 1)) float64s and 2 bools: 9.8e11 bytes = 912.7 GiB
    with pytest.raises(ValueError, match=r"bins 10000000000 would need about 912\.7 GiB of memory .*lower bins"):
        ftws.max_k_curve(ARM, bins=10**10, progress=False)
    arm = ftws.catalog["pk1996-5dof"].robot
    with pytest.raises(ValueError, match=r"bins \(1000000, 1000000\) would need about .* TiB of memory"):
        ftws.max_k_map(arm, bins=(10**6, 10**6), progress=False)
    with pytest.raises(ValueError, match=r"bins \(10000, 10000, 10000\) would need"):
        ftws.max_k_voxels(arm, bins=(10**4,) * 3, progress=False)
    with pytest.raises(ValueError, match=r"radii 10000000000 would need"):
        ftws.locked_joint_ftws(ARM, radii=10**10, progress=False)


def test_the_byte_estimate_is_the_arrays_a_curve_holds():
    # per bin: max_k, argmax_distance, 4 region numbers, argmax_q (n) and the C(n, k) sigmas in float64,
    # and one bool per stored region
    from ftws.maps.options import curve_bytes

    assert curve_bytes(3, 1, 10) == 10 * (8 * (6 + 3 + 3) + 2)
    assert validation.byte_text(3 * 2**30) == "3.0 GiB" and validation.byte_text(100) == "100 bytes"


@pytest.mark.parametrize(
    "option, value, message",
    [
        ("progress", "yes", "progress must be True or False, got 'yes'"),
        ("overwrite", 1, "overwrite must be True or False, got 1"),
        ("cache", 3, "cache must be a file path"),
        ("chunk_size", 0, "chunk_size must be an integer >= 1, got 0"),
    ],
)
def test_the_options_every_map_shares_are_checked_in_one_place(option, value, message):
    for call in (ftws.max_k_curve, ftws.locked_joint_ftws):
        with pytest.raises((TypeError, ValueError), match=message):
            call(ARM, **{option: value})


def test_chunk_size_none_is_each_maps_own_default():
    # None is the default chunking (a wrapper passing its own optional chunk_size through), and the
    # chunking never changes the values: the same curve as the explicit default and as a small chunk.
    from ftws.maps.options import CHUNK_SIZE

    given = dict(resolution=12, bins=20, dtype=np.float64, progress=False)
    default = ftws.max_k_curve(ARM, 1, chunk_size=None, **given)
    assert (
        default.metadata["chunk_size"]
        == ftws.max_k_curve(ARM, 1, chunk_size=CHUNK_SIZE, **given).metadata["chunk_size"]
    )
    np.testing.assert_array_equal(default.max_k, ftws.max_k_curve(ARM, 1, chunk_size=64, **given).max_k)
