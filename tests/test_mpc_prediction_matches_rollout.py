"""The MPC's discrete model, prediction matrices and objective equal a brute-force roll-out."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fdwev_common.lateral_model import LinearBicycle
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.mpc_config import MpcConfig
from fdwev_control.mpc_model import NUM_WEIGHTED_OUTPUTS, Predictor, build_error_model
from fdwev_control.mpc_qp import CondensedQpBuilder


@pytest.fixture(scope="module")
def bicycle() -> LinearBicycle:
    return LinearBicycle.from_vehicle(load_vehicle_params())


def rollout(model, state, previous_steer, input_changes, demand, horizon, control_horizon):
    """Step the discrete model one sample at a time; outputs z(k+i) use u(k+i-1)."""
    steer = previous_steer + np.cumsum(input_changes)
    x = np.array(state, dtype=float)
    outputs = []
    for i in range(horizon):
        u = steer[min(i, control_horizon - 1)]
        x = model.ad @ x + model.b_steer * u + model.b_demand * demand[i]
        outputs.append(model.c @ x + model.d_steer * u + model.d_demand * demand[i])
    return np.array(outputs)


@pytest.mark.parametrize("vx", [2.0, 8.33, 13.89, 25.0])
def test_zero_order_hold_equals_integrating_the_continuous_model(bicycle, vx):
    t = 0.05
    model = build_error_model(bicycle, vx, 6.0, t)
    a, b = bicycle.error_dynamics(vx)
    x0 = np.array([0.3, -0.2, 0.05, 0.1])
    u = np.array([0.04, 0.2])  # delta_f and phi_dot_des held over the step
    sol = solve_ivp(lambda _, x: a @ x + b @ u, (0.0, t), x0, rtol=1e-12, atol=1e-14, method="DOP853")
    expected = sol.y[:, -1]
    got = model.ad @ x0 + model.b_steer * u[0] + model.b_demand * u[1]
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)


def test_outputs_are_the_paper_output_equation_plus_slip_angle(bicycle):
    vx, lp = 10.0, 7.0
    model = build_error_model(bicycle, vx, lp, 0.05)
    c, d = bicycle.error_outputs(vx, lp)
    np.testing.assert_array_equal(model.c[:4], c)
    np.testing.assert_array_equal(model.d_steer[:4], d[:, 0])
    np.testing.assert_array_equal(model.d_demand[:4], d[:, 1])
    # alpha_f = delta_f - (y_dot + l_f phi_dot) / V_x
    x = np.array([0.1, 0.5, 0.02, 0.3])
    slip = model.c[4] @ x + model.d_steer[4] * 0.05
    assert slip == pytest.approx(0.05 - (0.5 + bicycle.lf_m * 0.3) / vx)


@pytest.mark.parametrize(("n_p", "n_c"), [(25, 10), (7, 7), (12, 1)])
def test_free_response_and_input_response_equal_rollout(bicycle, n_p, n_c):
    rng = np.random.default_rng(n_p * 100 + n_c)
    model = build_error_model(bicycle, 11.0, 9.0, 0.05)
    predictor = Predictor(n_p, n_c)
    for _ in range(5):
        state = rng.normal(scale=[0.3, 0.2, 0.05, 0.1])
        previous = float(rng.normal(scale=0.05))
        demand = rng.normal(scale=0.2, size=n_p)
        du = rng.normal(scale=0.005, size=n_c)
        free, response = predictor.predict(model, state, previous, demand)
        held = rollout(model, state, previous, np.zeros(n_c), demand, n_p, n_c)
        moved = rollout(model, state, previous, du, demand, n_p, n_c)
        np.testing.assert_allclose(free, held, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(free + response @ du, moved, rtol=1e-10, atol=1e-12)
        # Causality: z(k+i) does not depend on moves j >= i.
        for i in range(min(n_p, n_c)):
            assert np.all(response[i, :, i + 1:] == 0.0)


def test_objective_n_m_equal_brute_force_cost(bicycle):
    config = MpcConfig(weight_input=3.0e3)  # exercise the paper's R_u term too
    builder = CondensedQpBuilder(bicycle, config)
    rng = np.random.default_rng(7)
    n_p, n_c = config.prediction_horizon, config.control_horizon
    state = np.array([0.2, 0.1, -0.03, 0.05])
    previous = 0.02
    demand = rng.normal(scale=0.1, size=n_p)
    qp = builder.build(state, previous, 12.0, 10.0, demand)
    model = build_error_model(bicycle, 12.0, 10.0, config.sample_time_s)
    q = config.output_weights
    for _ in range(5):
        du = rng.normal(scale=0.004, size=n_c)
        z = rollout(model, state, previous, du, demand, n_p, n_c)[:, :NUM_WEIGHTED_OUTPUTS]
        steer = previous + np.cumsum(du)
        cost = (np.sum(q * (z - qp.reference) ** 2) + config.weight_input_change * np.sum(du**2)
                + config.weight_input * np.sum(steer**2))
        assert qp.objective(du) == pytest.approx(cost, rel=1e-10)


def test_references_vanish_on_exact_steady_cornering(bicycle):
    """On the 2-DOF model's steady state for a constant-curvature path every output error is 0."""
    vx, lp, curvature = 10.0, 8.0, 0.04
    demand_rate = curvature * vx
    delta = bicycle.curvature_to_front_angle_gain(vx) * curvature
    a, b = bicycle.error_dynamics(vx)
    sub = np.ix_([1, 3], [1, 3])
    y_dot, r = np.linalg.solve(a[sub], -b[[1, 3], 0] * delta)
    dphi = y_dot / vx  # d(dy)/dt = -y_dot + V_x dphi = 0
    state = np.array([0.0, y_dot, dphi, r])
    config = MpcConfig()
    qp = CondensedQpBuilder(bicycle, config).build(
        state, delta, vx, lp, np.full(config.prediction_horizon, demand_rate)
    )
    np.testing.assert_allclose(qp.free_outputs[:, :NUM_WEIGHTED_OUTPUTS], qp.reference, atol=1e-9)
    np.testing.assert_allclose(qp.gradient_m, 0.0, atol=1e-6 * np.abs(qp.hessian_n).max())
