"""The Magic Formula tyre: linear slope equals the controllers' cornering stiffness, peaks, load
sensitivity, combined-slip interaction."""

from __future__ import annotations

import numpy as np
import pytest

from fdwev_common.vehicle_params import load_vehicle_params, tyre_cornering_stiffness_npr
from fdwev_sim.tyre import MagicFormulaTyre

VEHICLE = load_vehicle_params()
TYRE = MagicFormulaTyre(VEHICLE.tyre)


@pytest.mark.parametrize("load_n", [2000.0, 3116.0, 4778.0, 7000.0])
@pytest.mark.parametrize("mu", [0.3, 0.85, 1.2])
def test_lateral_slope_at_zero_slip_is_the_linear_models_stiffness(load_n: float, mu: float) -> None:
    alpha = 1e-6
    _, fy = TYRE.forces(load_n, 0.0, np.array([-alpha, alpha]), mu)
    slope = (fy[1] - fy[0]) / (2 * alpha)
    assert slope == pytest.approx(tyre_cornering_stiffness_npr(VEHICLE.tyre, load_n), rel=1e-6)


def test_axle_stiffness_of_the_linear_model_comes_from_the_same_tyre() -> None:
    front, rear = VEHICLE.static_axle_loads_n()
    cf, cr = VEHICLE.axle_cornering_stiffness_npr()
    alpha = 1e-6
    for axle_load, c_axle in ((front, cf), (rear, cr)):
        _, fy = TYRE.forces(0.5 * axle_load, 0.0, alpha, 0.85)
        assert 2 * fy[0] / alpha == pytest.approx(c_axle, rel=1e-6)


def test_pure_slip_peaks_equal_mu_times_load_with_load_sensitivity() -> None:
    slips = np.linspace(0.0, 1.0, 20001)
    alphas = np.linspace(0.0, 0.6, 20001)
    peaks = []
    for load in (2000.0, 4000.0, 6000.0):
        fx, _ = TYRE.forces(load, slips, 0.0, 0.85)
        _, fy = TYRE.forces(load, 0.0, alphas, 0.85)
        expected = 0.85 * load * (1 + VEHICLE.tyre.peak_load_sensitivity * (load / 4000.0 - 1))
        assert fx.max() == pytest.approx(expected, rel=1e-4)
        assert fy.max() == pytest.approx(expected, rel=1e-4)
        # The curves fall beyond the peak (saturation), they do not grow.
        assert fx[-1] < fx.max() and fy[-1] < fy.max()
        peaks.append(fy.max() / load)
    # Load sensitivity: the friction coefficient falls as the load rises.
    assert peaks[0] > peaks[1] > peaks[2]


def test_forces_are_odd_in_slip() -> None:
    fx_p, fy_p = TYRE.forces(4000.0, 0.05, 0.04, 0.85)
    fx_n, fy_n = TYRE.forces(4000.0, -0.05, -0.04, 0.85)
    assert fx_n[0] == pytest.approx(-fx_p[0]) and fy_n[0] == pytest.approx(-fy_p[0])
    assert fx_p[0] > 0 and fy_p[0] > 0  # driving slip pushes forward, positive alpha pushes left


def test_combined_slip_reduces_each_force_and_stays_within_the_friction_circle() -> None:
    load, mu = 4000.0, 0.85
    fx_pure, _ = TYRE.forces(load, 0.08, 0.0, mu)
    _, fy_pure = TYRE.forces(load, 0.0, 0.08, mu)
    fx, fy = TYRE.forces(load, 0.08, 0.08, mu)
    assert 0 < fx[0] < 0.9 * fx_pure[0]
    assert 0 < fy[0] < 0.9 * fy_pure[0]
    kappa, alpha = np.meshgrid(np.linspace(-1, 1, 81), np.linspace(-0.5, 0.5, 81))
    fx, fy = TYRE.forces(load, kappa.ravel(), alpha.ravel(), mu)
    peak = TYRE.peak_force_n(load, mu)[0]
    # The MF 5.2 weighting functions do not enforce the friction circle exactly; with the vehicle
    # file's coefficients the resultant exceeds the peak by at most about 3% (at kappa 0.12, 4 deg).
    assert np.max(np.hypot(fx, fy)) <= 1.03 * peak


def test_unloaded_tyre_gives_no_force_and_no_nan() -> None:
    fx, fy = TYRE.forces(np.array([0.0, -10.0, 0.5]), 0.2, 0.2, 0.85)
    assert np.all(fx == 0.0) and np.all(fy == 0.0)


def test_forces_match_the_documented_mf52_formulas() -> None:
    """An independent numpy transcription of the module docstring's equations."""
    t = VEHICLE.tyre
    rng = np.random.default_rng(3)
    fz = rng.uniform(500, 8000, 50)
    kappa = rng.uniform(-0.5, 0.5, 50)
    alpha = rng.uniform(-0.3, 0.3, 50)
    mu = 0.85
    s_a = np.tan(alpha)
    peak = mu * fz * (1 + t.peak_load_sensitivity * (fz / t.nominal_load_n - 1))
    k_y = (
        t.cornering_stiffness_factor
        * t.nominal_load_n
        * np.sin(2 * np.arctan(fz / (t.cornering_stiffness_load_factor * t.nominal_load_n)))
    )
    b_y = k_y / (t.lateral_shape_factor * peak)

    def mf(b: float, c: float, e: float, s: np.ndarray) -> np.ndarray:
        return peak * np.sin(c * np.arctan(b * s - e * (b * s - np.arctan(b * s))))

    fx0 = mf(
        t.longitudinal_stiffness_factor, t.longitudinal_shape_factor, t.longitudinal_curvature_factor, kappa
    )
    fy0 = mf(b_y, t.lateral_shape_factor, t.lateral_curvature_factor, s_a)
    g_xa = np.cos(
        t.combined_x_rcx1 * np.arctan(t.combined_x_rbx1 * np.cos(np.arctan(t.combined_x_rbx2 * kappa)) * s_a)
    )
    g_yk = np.cos(
        t.combined_y_rcy1 * np.arctan(t.combined_y_rby1 * np.cos(np.arctan(t.combined_y_rby2 * s_a)) * kappa)
    )
    fx, fy = TYRE.forces(fz, kappa, alpha, mu)
    np.testing.assert_allclose(fx, g_xa * fx0, rtol=1e-10)
    np.testing.assert_allclose(fy, g_yk * fy0, rtol=1e-10)
