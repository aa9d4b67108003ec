"""Steering rate limit: measured from the geometry the wheels hold (the previous step's, or the one
a reset continues from), with the per-wheel maximum as numpy's (NaN propagates)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.allocation import ChassisConfig, SteeringAllocator, SteeringGeometry

VEHICLE = load_vehicle_params()
RATE_LIMIT = VEHICLE.steering_actuator.rate_limit_radps
DT_S = 0.02


def test_each_step_moves_every_wheel_at_most_the_rate_from_the_last_step() -> None:
    steering = SteeringAllocator(VEHICLE)
    config = ChassisConfig()
    previous = steering.step(0.0, 5.0, None, config)[0]
    for command in (0.3, 0.3, -0.2, -0.2, 0.05):
        angles, _, _ = steering.step(command, 5.0, DT_S, config)
        assert np.max(np.abs(angles - previous)) <= RATE_LIMIT * DT_S + 1e-12
        np.testing.assert_array_equal(angles, steering.wheel_angles(steering.geometry))
        previous = angles


@pytest.mark.parametrize("held", [SteeringGeometry(0.2, 0.05), SteeringGeometry(-0.1, -0.02)])
def test_after_a_reset_to_a_geometry_the_rate_counts_from_that_geometry(held: SteeringGeometry) -> None:
    steering = SteeringAllocator(VEHICLE)
    config = ChassisConfig()
    steering.step(0.0, 5.0, None, config)
    steering.step(0.0, 5.0, DT_S, config)
    steering.reset(held)
    angles, _, limits = steering.step(0.0, 5.0, DT_S, config)
    start = steering.wheel_angles(held)
    assert "steering_rate_limit" in limits
    assert np.max(np.abs(angles - start)) <= RATE_LIMIT * DT_S + 1e-12
    assert np.max(np.abs(angles - start)) > 0.5 * RATE_LIMIT * DT_S


def test_the_rate_check_is_numpys_max_of_the_changes_nan_included() -> None:
    steering = SteeringAllocator(VEHICLE)
    config = ChassisConfig()
    steering.step(0.1, 5.0, None, config)
    start = steering.wheel_angles(steering.geometry)
    rng = np.random.default_rng(5)
    for _ in range(2000):
        angles = start + rng.normal(0.0, 0.01, 4)
        if rng.random() < 0.2:
            angles[rng.integers(4)] = rng.choice([math.nan, math.inf, -math.inf])
        max_change = float(rng.choice([0.0, 0.005, 0.01, 0.02, math.inf]))
        expected = bool(np.max(np.abs(angles - start)) <= max_change)
        assert steering._within_rate(angles, max_change) is expected
