"""The closed-loop harness integrates the paper's 2-DOF model in world coordinates correctly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdwev_common.lateral_model import LinearBicycle
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.linear_closed_loop import simulate
from fdwev_control.tracking import TrackingInput, TrackingOutput

VEHICLE = load_vehicle_params()


class ConstantAngle:
    """A tracker that holds one front wheel angle (records what it was given)."""

    name = "constant"

    def __init__(self, angle: float) -> None:
        self.angle = angle
        self.inputs: list[TrackingInput] = []

    def reset(self, front_wheel_angle_rad: float) -> None:
        self.inputs.clear()

    def step(self, inp: TrackingInput) -> TrackingOutput:
        self.inputs.append(inp)
        return TrackingOutput(self.angle, 0.0)


def _straight() -> ReferencePath:
    x = np.arange(0.0, 400.0, 0.5)
    return ReferencePath(x, np.zeros_like(x))


def test_straight_ahead_keeps_the_offset_and_stamps_are_fixed_steps() -> None:
    tracker = ConstantAngle(0.0)
    result = simulate(tracker, _straight(), VEHICLE, 10.0, 3.0, initial_offset_m=0.4)
    assert np.allclose(result.lateral_deviation_m, 0.4)
    assert result.x_m[-1] == pytest.approx(30.0, abs=1e-9)
    assert [i.stamp_s for i in tracker.inputs[:3]] == pytest.approx([0.0, 0.02, 0.04])
    assert tracker.inputs[5].preview.reference_speed_mps == 10.0


def test_constant_angle_reaches_the_steady_state_yaw_rate_of_the_2dof_model() -> None:
    speed, angle = 12.0, 0.02
    result = simulate(ConstantAngle(angle), _straight(), VEHICLE, speed, 6.0)
    model = LinearBicycle.from_vehicle(VEHICLE)
    assert result.yaw_rate_radps[-1] == pytest.approx(model.yaw_rate_gain(speed) * angle, rel=1e-4)
    assert result.lateral_velocity_mps[-1] == pytest.approx(
        model.lateral_velocity_gain(speed) * angle, rel=1e-3
    )
    assert result.lateral_acceleration_mps2[-1] == pytest.approx(speed * result.yaw_rate_radps[-1], rel=1e-3)
    # The vehicle turns left of the straight: positive REP-103 deviation, growing.
    assert result.lateral_deviation_m[-1] > 1.0


def test_stops_at_the_path_end_and_refuses_bad_arguments() -> None:
    short = ReferencePath(np.array([0.0, 10.0]), np.array([0.0, 0.0]))
    result = simulate(ConstantAngle(0.0), short, VEHICLE, 10.0, 5.0)
    assert result.time_s[-1] == pytest.approx(1.0, abs=0.021)
    with pytest.raises(ValueError):
        simulate(ConstantAngle(0.0), short, VEHICLE, 0.0, 5.0)
    assert math.isfinite(result.heading_error_rad[-1])
