"""The MPC's compiled prediction, output-bound rows, yaw-rate preview and delay prediction give
bit for bit what the plain numpy expressions of the paper's equations give (the compiled products
follow OpenBLAS's FMA order, :func:`fdwev_control.mpc_model.blas_order_matmul`: bitwise where
numpy's BLAS computes that way on this CPU, else within a rounding)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdwev_common.lateral_model import LinearBicycle
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.mpc_config import MpcConfig
from fdwev_control.mpc_model import (
    FRONT_SLIP_ANGLE,
    LATERAL_DEVIATION,
    YAW_RATE,
    blas_order_matmul,
    build_error_model,
    discretise_zoh,
    model_speed_mps,
    power_columns,
    predict_state_over_delay,
    preview_yaw_rate_demand,
)
from fdwev_control.mpc_qp import CondensedQpBuilder


def numpy_blas_chains_in_order(x: np.ndarray, y: np.ndarray) -> bool:
    """Whether numpy's ``x @ y`` gives the in-order FMA chains the compiled products follow:
    OpenBLAS picks its dgemm kernel by CPU and shape, and some (seen on an AMD EPYC for the
    25 x 25 demand product) split the sum otherwise, a rounding apart."""
    expected = x @ y
    chained = np.empty_like(expected)
    blas_order_matmul(np.ascontiguousarray(x), np.ascontiguousarray(y), chained)
    return bool(np.array_equal(expected, chained))


def numpy_prediction(predictor, model, state, previous_steer, demand):
    """Free response and S as numpy expressions (the pre-compiled implementation)."""
    n_p = predictor.prediction_horizon
    powers = power_columns(model.ad, np.column_stack((model.b_steer, model.b_demand, state)), n_p)
    outputs = model.c @ powers
    step = np.zeros((n_p + 1, 5))
    step[1:] = np.cumsum(outputs[:-1, :, 0], axis=0) + model.d_steer
    response = step[predictor._input_lag]
    free = outputs[1:, :, 2] + step[1:] * previous_steer
    padded = np.concatenate(([0.0], demand))
    free += padded[predictor._toeplitz_index] @ outputs[:n_p, :, 1]
    free += np.outer(demand, model.d_demand)
    return free, np.ascontiguousarray(response.transpose(0, 2, 1))


def front_steering_builder() -> tuple[MpcConfig, LinearBicycle, CondensedQpBuilder]:
    config = MpcConfig()
    bicycle = LinearBicycle.from_vehicle(load_vehicle_params())
    return config, bicycle, CondensedQpBuilder(bicycle, config)


def random_state_and_demand(rng: np.random.Generator, config: MpcConfig) -> tuple[np.ndarray, np.ndarray]:
    """An error state and a yaw-rate demand over the horizon of typical size."""
    return rng.normal(scale=[0.3, 0.5, 0.05, 0.2]), rng.normal(scale=0.3, size=config.prediction_horizon)


@pytest.mark.parametrize(
    "vx, preview_m, previous_steer", [(3.0, 2.5, 0.0), (13.89, 7.0, -0.21), (25.0, 12.0, 0.05)]
)
def test_prediction_and_output_rows_equal_numpy_bitwise(vx, preview_m, previous_steer):
    config, bicycle, builder = front_steering_builder()
    rng = np.random.default_rng(7)
    for _ in range(5):
        state, demand = random_state_and_demand(rng, config)
        model = build_error_model(bicycle, vx, preview_m, config.sample_time_s)
        free, response = builder.predictor.predict(model, state, previous_steer, demand)
        free_np, response_np = numpy_prediction(builder.predictor, model, state, previous_steer, demand)
        assert np.array_equal(response, response_np)
        padded = np.concatenate(([0.0], demand))
        outputs = model.c @ power_columns(
            model.ad, np.column_stack((model.b_steer, model.b_demand, state)), config.prediction_horizon)
        if numpy_blas_chains_in_order(padded[builder.predictor._toeplitz_index],
                                      outputs[:config.prediction_horizon, :, 1]):
            assert np.array_equal(free, free_np)
        else:  # this CPU's BLAS sums the demand's product in another order: a rounding apart
            np.testing.assert_allclose(free, free_np, rtol=1e-12, atol=1e-15)

        qp = builder.build(state, previous_steer, vx, preview_m, demand, model)
        g = qp.groups
        yaw_max = config.yaw_rate_limit_radps(vx)
        dy_max, slip_max = config.max_lateral_deviation_m, config.max_front_slip_angle_rad
        unbounded = np.full(config.prediction_horizon, np.inf)
        for name, output, low, high in (
            ("lateral_deviation_upper", LATERAL_DEVIATION, -unbounded, dy_max - free[:, LATERAL_DEVIATION]),
            ("lateral_deviation_lower", LATERAL_DEVIATION, -dy_max - free[:, LATERAL_DEVIATION], unbounded),
            ("yaw_rate", YAW_RATE, -yaw_max - free[:, YAW_RATE], yaw_max - free[:, YAW_RATE]),
            ("front_slip_angle", FRONT_SLIP_ANGLE, -slip_max - free[:, FRONT_SLIP_ANGLE],
             slip_max - free[:, FRONT_SLIP_ANGLE]),
        ):
            rows = g[name]
            assert np.array_equal(qp.constraint_matrix[rows, :-1], response[:, output, :])
            assert np.array_equal(qp.lower[rows], low)
            assert np.array_equal(qp.upper[rows], high)


@pytest.mark.parametrize("rear_steering", ["scheduled", "free"])
def test_condensed_hessian_gradient_equal_numpy_bitwise(rear_steering):
    config = MpcConfig(rear_steering=rear_steering)
    bicycle = LinearBicycle.from_vehicle(load_vehicle_params())
    builder = CondensedQpBuilder(bicycle, config)
    rng = np.random.default_rng(11)
    n_p = config.prediction_horizon
    weights = config.output_weights
    weighted = list(range(4))
    if rear_steering == "free":
        weights = np.append(weights, config.weight_side_slip)
        weighted = [0, 1, 2, 3, 5]
    q_diag = np.tile(weights, n_p)
    for _ in range(5):
        state = rng.normal(scale=[0.3, 0.5, 0.05, 0.2])
        demand = rng.normal(scale=0.3, size=n_p)
        qp = builder.build(state, 0.02, rng.uniform(2.0, 25.0), rng.uniform(0.0, 12.0), demand,
                           previous_rear_rad=-0.01)
        s_w = qp.response[:, weighted, :].reshape(n_p * len(weighted), -1)
        error = (qp.reference - qp.free_outputs[:, weighted]).reshape(-1)
        qs = q_diag[:, None] * s_w
        n_moves = s_w.shape[1]
        input_hessian = np.zeros((n_moves, n_moves))
        n_c = config.control_horizon
        input_hessian[:n_c, :n_c] = config.weight_input_change * np.eye(n_c)
        if rear_steering == "free":
            input_hessian[n_c:, n_c:] = config.weight_rear_input_change * np.eye(n_c)
        assert np.array_equal(qp.hessian_n, s_w.T @ qs + input_hessian)
        assert np.array_equal(qp.gradient_m, 2.0 * (qs.T @ error))


def numpy_yaw_rate_demand(path, arc_length_m, vx_mps, sample_time_s, steps):
    """The yaw-rate preview as numpy expressions (the pre-compiled implementation)."""
    speed_now = max(vx_mps, 0.0)
    offsets = np.arange(steps) * sample_time_s
    profile_here = float(np.interp(arc_length_m, path.s, path.speed))
    s_guess = arc_length_m + speed_now * offsets
    speeds = np.maximum(speed_now + np.interp(s_guess, path.s, path.speed) - profile_here, 0.0)
    arc = np.empty(steps)
    arc[0] = arc_length_m
    np.cumsum(speeds[:-1] * sample_time_s, out=arc[1:])
    arc[1:] += arc_length_m
    curvature = np.interp(arc, path.s, path.curvature)
    curvature[arc > path.length_m] = 0.0
    return curvature * speeds


def numpy_state_over_delay(bicycle, state, vx_mps, path, arc_length_m, duration_s, change_times, angles,
                           rear_ratio, rear_angles):
    """The delay prediction as numpy expressions (the pre-compiled implementation)."""
    vx = model_speed_mps(vx_mps)
    steps = max(1, math.ceil(duration_s / 0.01 - 1.0e-9))
    substep = duration_s / steps
    if rear_angles is None:
        a, b = bicycle.error_dynamics(vx, rear_ratio)
    else:
        a, b = bicycle.error_dynamics_both_axles(vx)
    ad, bd = discretise_zoh(a, b, substep)
    mid_times = (np.arange(steps) + 0.5) * substep
    index = np.maximum(np.searchsorted(change_times, mid_times, side="right") - 1, 0)
    speed = max(vx_mps, 0.0)
    arc = arc_length_m + speed * mid_times
    curvature = np.interp(arc, path.s, path.curvature)
    curvature[arc > path.length_m] = 0.0
    width = bd.shape[1]
    powers = power_columns(ad, np.column_stack((bd, state)), steps)
    inputs = np.empty((steps, width))
    inputs[:, 0] = angles[index][::-1]
    if rear_angles is not None:
        inputs[:, 1] = rear_angles[index][::-1]
    inputs[:, width - 1] = (curvature * speed)[::-1]
    x = powers[steps, :, width] + np.einsum("nij,nj->i", powers[:steps, :, :width], inputs)
    return x, float(arc_length_m + speed * duration_s)


def s_curve_with_speed_profile() -> ReferencePath:
    s = np.arange(0.0, 80.0, 0.5)
    curvature = 0.02 * np.sin(2.0 * math.pi * s / 40.0)
    yaw = np.concatenate(([0.0], np.cumsum(curvature[:-1] * 0.5)))
    x = np.concatenate(([0.0], np.cumsum(np.cos(yaw[:-1]) * 0.5)))
    y = np.concatenate(([0.0], np.cumsum(np.sin(yaw[:-1]) * 0.5)))
    return ReferencePath(x, y, yaw, curvature, speed=8.0 + 3.0 * np.cos(s / 13.0))


def test_yaw_rate_preview_equals_numpy_bitwise_inside_and_beyond_the_path():
    path = s_curve_with_speed_profile()
    rng = np.random.default_rng(5)
    for _ in range(300):
        arc_length = rng.uniform(-2.0, path.length_m + 5.0)
        vx = rng.uniform(-1.0, 30.0)
        expected = numpy_yaw_rate_demand(path, arc_length, vx, 0.05, 25)
        assert np.array_equal(preview_yaw_rate_demand(path, arc_length, vx, 0.05, 25), expected)


@pytest.mark.parametrize("rear", ["scheduled", "free"])
def test_delay_prediction_equals_numpy_bitwise(rear):
    bicycle = LinearBicycle.from_vehicle(load_vehicle_params())
    path = s_curve_with_speed_profile()
    rng = np.random.default_rng(9)
    for _ in range(100):
        state = rng.normal(scale=[0.3, 0.5, 0.05, 0.2])
        count = int(rng.integers(1, 8))
        change_times = np.sort(rng.uniform(-0.1, 0.15, size=count))
        angles = rng.normal(scale=0.1, size=count)
        rear_angles = rng.normal(scale=0.05, size=count) if rear == "free" else None
        rear_ratio = rng.uniform(-0.3, 0.3) if rear == "scheduled" else 0.0
        args = (bicycle, state, rng.uniform(0.0, 25.0), path, rng.uniform(0.0, path.length_m + 2.0),
                rng.uniform(0.005, 0.2), change_times, angles)
        x, arc = predict_state_over_delay(*args, rear_ratio=rear_ratio, rear_angles_rad=rear_angles)
        x_np, arc_np = numpy_state_over_delay(*args, rear_ratio, rear_angles)
        assert np.array_equal(x, x_np)
        assert arc == arc_np


def test_condensed_qp_of_the_compiled_model_equals_that_of_a_given_model_bitwise():
    config, bicycle, builder = front_steering_builder()
    rng = np.random.default_rng(13)
    for _ in range(10):
        state, demand = random_state_and_demand(rng, config)
        vx, preview_m, rear_ratio = rng.uniform(0.0, 25.0), rng.uniform(0.0, 12.0), rng.uniform(-0.3, 0.3)
        model = build_error_model(bicycle, vx, preview_m, config.sample_time_s, rear_ratio)
        given = builder.build(state, 0.03, vx, preview_m, demand, model, rear_ratio=rear_ratio)
        compiled = builder.build(state, 0.03, vx, preview_m, demand, rear_ratio=rear_ratio)
        for name in ("hessian_n", "gradient_m", "constraint_matrix", "lower", "upper", "bound_scale",
                     "free_outputs", "response", "reference"):
            assert np.array_equal(getattr(compiled, name), getattr(given, name)), name
        assert compiled.constant == given.constant
