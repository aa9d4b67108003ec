"""MPC delay compensation: the state is predicted over the sensing delay and the actuator delay
with the commands already sent, exactly as the error model rolls out, before the QP."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdwev_common.lateral_model import LinearBicycle
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.linear_closed_loop import simulate
from fdwev_control.mpc_controller import MpcConfig, MpcTracker
from fdwev_control.mpc_model import discretise_zoh, predict_state_over_delay, preview_yaw_rate_demand
from fdwev_control.mpc_qp import CondensedQpBuilder
from fdwev_control.tracking import PreviewInfo, TrackingInput

VEHICLE = load_vehicle_params()
BICYCLE = LinearBicycle.from_vehicle(VEHICLE)
VX = 10.0
STATE = np.array([0.2, 0.3, -0.05, 0.1])


def arc(kappa: float, length_m: float = 200.0) -> ReferencePath:
    s = np.linspace(0.0, length_m, 801)
    yaw = kappa * s
    if kappa == 0.0:
        x, y = s, np.zeros_like(s)
    else:
        x, y = np.sin(yaw) / kappa, (1.0 - np.cos(yaw)) / kappa
    return ReferencePath(x, y, yaw, np.full_like(s, kappa), speed=np.full_like(s, VX))


def exact(state: np.ndarray, steer: float, demand: float, duration: float) -> np.ndarray:
    a, b = BICYCLE.error_dynamics(VX)
    ad, bd = discretise_zoh(a, b, duration)
    return ad @ state + bd @ np.array([steer, demand])


def test_constant_inputs_match_the_exact_zero_order_hold_solution():
    kappa = 0.02
    x, arc_length = predict_state_over_delay(
        BICYCLE, STATE, VX, arc(kappa), 10.0, 0.115, np.array([-1.0]), np.array([0.05])
    )
    np.testing.assert_allclose(x, exact(STATE, 0.05, kappa * VX, 0.115), rtol=1e-9, atol=1e-12)
    assert arc_length == pytest.approx(10.0 + VX * 0.115)


def test_a_command_change_takes_effect_at_its_time():
    # Substeps of 0.01 s: the change at 0.04 s falls on a substep boundary, so two exact pieces.
    x, _ = predict_state_over_delay(
        BICYCLE, STATE, VX, arc(0.0), 10.0, 0.1, np.array([-0.5, 0.04]), np.array([0.0, 0.08])
    )
    expected = exact(exact(STATE, 0.0, 0.0, 0.04), 0.08, 0.0, 0.06)
    np.testing.assert_allclose(x, expected, rtol=1e-9, atol=1e-12)


def test_zero_duration_returns_the_measured_state():
    x, arc_length = predict_state_over_delay(
        BICYCLE, STATE, VX, arc(0.0), 3.0, 0.0, np.array([0.0]), np.array([0.1])
    )
    np.testing.assert_array_equal(x, STATE)
    assert arc_length == 3.0


def tick(stamp: float, path: ReferencePath, offset: float, s: float) -> TrackingInput:
    info = PreviewInfo(
        preview_time_s=0.8, preview_distance_m=8.0, arc_length_m=s, lateral_deviation_m=offset,
        heading_error_rad=0.0, curvature_at_vehicle_1pm=0.0, curvature_at_preview_1pm=0.0,
        preview_lateral_offset_m=-offset, reference_speed_mps=VX, reference_acceleration_mps2=0.0,
    )
    return TrackingInput(stamp, s, offset, 0.0, VX, 0.0, 0.0, info, path)


def test_tracker_builds_its_qp_from_the_state_predicted_with_the_commands_sent():
    config = MpcConfig(sensing_delay_s=0.06, actuator_delay_s=0.04)
    tracker = MpcTracker(VEHICLE, config)
    path = arc(0.0)
    tracker.reset(0.0)
    sent = []
    for k in range(6):
        out = tracker.step(tick(0.02 * k, path, 0.3, 10.0 + VX * 0.02 * k))
        sent.append((0.02 * k, out.front_wheel_angle_rad))
    stamp, s_now = 0.12, 10.0 + VX * 0.12
    tracker.step(tick(stamp, path, 0.3, s_now))
    # The measurement is 0.06 s old; the wheels act 0.04 s after each command.
    times = np.array([t for t, _ in sent]) - (stamp - 0.06) + 0.04
    angles = np.array([a for _, a in sent])
    measured = np.array([-0.3, 0.0, 0.0, 0.0])
    predicted, s_pred = predict_state_over_delay(BICYCLE, measured, VX, path, s_now, 0.1, times, angles)
    assert not np.allclose(predicted, measured)
    demand = preview_yaw_rate_demand(path, s_pred, VX, config.sample_time_s, config.prediction_horizon)
    qp = CondensedQpBuilder(BICYCLE, config).build(predicted, sent[-1][1], VX, 8.0, demand)
    np.testing.assert_allclose(tracker.last_qp.free_outputs, qp.free_outputs, rtol=1e-9, atol=1e-12)


def test_without_delays_the_measured_state_is_used_unchanged():
    path = arc(0.0)
    plain, zero = MpcTracker(VEHICLE), MpcTracker(VEHICLE, MpcConfig(sensing_delay_s=0.0))
    for tracker in (plain, zero):
        tracker.reset(0.0)
    for k in range(5):
        inp = tick(0.02 * k, path, 0.3, 10.0 + VX * 0.02 * k)
        assert plain.step(inp).front_wheel_angle_rad == zero.step(inp).front_wheel_angle_rad


@pytest.mark.parametrize("field", ["sensing_delay_s", "actuator_delay_s"])
def test_negative_or_non_finite_delays_are_rejected(field):
    for value in (-0.01, math.nan):
        with pytest.raises(ValueError, match=field):
            MpcConfig(**{field: value})


def s_curve(kappa: float, step_m: float = 0.25) -> ReferencePath:
    s = np.arange(0.0, 105.0, step_m)
    curvature = np.where((s >= 20.0) & (s < 80.0), kappa * np.sin(2.0 * math.pi * (s - 20.0) / 60.0), 0.0)
    yaw = np.concatenate(([0.0], np.cumsum(curvature[:-1] * step_m)))
    x = np.concatenate(([0.0], np.cumsum(np.cos(yaw[:-1]) * step_m)))
    y = np.concatenate(([0.0], np.cumsum(np.sin(yaw[:-1]) * step_m)))
    return ReferencePath(x, y, yaw, curvature)


def test_compensating_a_steering_lag_reduces_the_deviation_in_closed_loop():
    speed = 30.0 / 3.6
    path = s_curve(0.65**2 * 9.81 * 0.85 / speed**2)
    lag = VEHICLE.steering_actuator.time_constant_s
    deviations = {}
    for delay in (0.0, lag):
        tracker = MpcTracker(VEHICLE, MpcConfig(actuator_delay_s=delay))
        result = simulate(tracker, path, VEHICLE, speed, path.length_m / speed, steering_time_constant_s=lag)
        deviations[delay] = float(np.max(np.abs(result.lateral_deviation_m)))
    assert deviations[lag] < 0.9 * deviations[0.0], deviations
