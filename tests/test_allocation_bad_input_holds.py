"""Bad input to the allocation core: angles held, torques ramped to zero, reason given."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.allocation import ChassisAllocator, ChassisCommand, ChassisConfig, ChassisMeasurement

VEHICLE = load_vehicle_params()
FRONT, REAR = (load / 2.0 for load in VEHICLE.static_axle_loads_n())
MEASUREMENT = ChassisMeasurement(8.0, 0.0, (FRONT, FRONT, REAR, REAR), (0.0,) * 4, (8.0 / 0.31,) * 4)


def driving_allocator() -> tuple[ChassisAllocator, float]:
    allocator = ChassisAllocator(VEHICLE)
    stamp = 0.0
    for _ in range(20):
        allocator.step(ChassisCommand(stamp, 0.1, 0.04, 10.0, 1.0), MEASUREMENT)
        stamp += 0.02
    return allocator, stamp


@pytest.mark.parametrize("field", ["front_wheel_angle_rad", "target_speed_mps", "target_acceleration_mps2"])
def test_nan_command_holds_angles_and_ramps_torque_to_zero(field: str) -> None:
    allocator, stamp = driving_allocator()
    last = allocator.last_output
    assert last is not None and min(last.torque_nm) > 100.0
    ramp = ChassisConfig().fallback_torque_ramp_nmps
    values = {"stamp_s": stamp, "front_wheel_angle_rad": 0.1, "curvature_1pm": 0.04,
              "target_speed_mps": 10.0, "target_acceleration_mps2": 1.0}
    torques = [np.array(last.torque_nm)]
    for _ in range(60):
        values[field] = math.nan
        out = allocator.step(ChassisCommand(**values), MEASUREMENT)
        assert field in out.fallback_reason
        assert out.steering_angle_rad == last.steering_angle_rad
        torques.append(np.array(out.torque_nm))
        values["stamp_s"] += 0.02
    steps = np.diff(np.abs(np.array(torques)), axis=0)
    assert np.all(steps <= 1e-12)  # never grows
    assert np.all(steps >= -ramp * 0.02 - 1e-9)  # ramps, does not jump
    assert np.all(torques[-1] == 0.0)


def test_non_finite_measurement_also_holds() -> None:
    allocator, stamp = driving_allocator()
    bad = ChassisMeasurement(8.0, 0.0, (FRONT, math.inf, REAR, REAR), (0.0,) * 4, (25.0,) * 4)
    out = allocator.step(ChassisCommand(stamp, 0.1, 0.04, 10.0, 1.0), bad)
    assert "measurement.normal_load_n" in out.fallback_reason


def test_after_the_fallback_the_allocator_continues_from_the_held_angles() -> None:
    allocator, stamp = driving_allocator()
    held = allocator.hold(stamp, "stale").steering_angle_rad
    out = allocator.step(ChassisCommand(stamp + 0.02, -0.3, -0.1, 10.0, 0.0), MEASUREMENT)
    assert out.fallback_reason == ""
    rate_step = VEHICLE.steering_actuator.rate_limit_radps * 0.02
    assert np.max(np.abs(np.array(out.steering_angle_rad) - held)) <= rate_step + 1e-9
    assert "steering_rate_limit" in out.active_limits
    assert allocator.speed.integral_mps2 == 0.0
