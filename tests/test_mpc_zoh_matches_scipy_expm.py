"""The MPC's own matrix exponential (numpy Pade 13, used for the per-tick ZOH) equals
scipy.linalg.expm to rounding over the speeds and sample times the controller uses."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from fdwev_common.lateral_model import LinearBicycle
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.mpc_model import discretise_zoh, matrix_exponential, power_columns

BICYCLE = LinearBicycle.from_vehicle(load_vehicle_params())


@pytest.mark.parametrize("vx_mps", [0.0, 1.0, 3.0, 8.3, 13.9, 30.0])
@pytest.mark.parametrize("sample_time_s", [0.001, 0.0095833, 0.05, 0.5])
def test_zoh_equals_scipy_expm_of_the_augmented_matrix(vx_mps: float, sample_time_s: float) -> None:
    a, b = BICYCLE.error_dynamics(vx_mps)
    augmented = np.zeros((6, 6))
    augmented[:4, :4] = a
    augmented[:4, 4:] = b
    reference = scipy.linalg.expm(augmented * sample_time_s)
    ad, bd = discretise_zoh(a, b, sample_time_s)
    scale = np.max(np.abs(reference))
    np.testing.assert_allclose(ad, reference[:4, :4], rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(bd, reference[:4, 4:], rtol=0, atol=1e-13 * scale)


def test_matrix_exponential_of_a_large_norm_and_a_zero_matrix() -> None:
    rng = np.random.default_rng(3)
    matrix = 20.0 * rng.standard_normal((5, 5))  # 1-norm far above the Pade-13 threshold
    reference = scipy.linalg.expm(matrix)
    np.testing.assert_allclose(matrix_exponential(matrix), reference, rtol=1e-10)
    np.testing.assert_allclose(matrix_exponential(np.zeros((3, 3))), np.eye(3), rtol=0, atol=1e-15)


@pytest.mark.parametrize("count", [0, 1, 2, 7, 25])
def test_power_columns_equal_repeated_products(count: int) -> None:
    rng = np.random.default_rng(count)
    ad = 0.3 * rng.standard_normal((4, 4))
    columns = rng.standard_normal((4, 3))
    out = power_columns(ad, columns, count)
    expected = columns
    for n in range(count + 1):
        np.testing.assert_allclose(out[n], expected, rtol=1e-12, atol=1e-14)
        expected = ad @ expected
