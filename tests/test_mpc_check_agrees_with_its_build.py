"""The MPC plugin's check (ControllerPlugin.check, the launcher's check before a run) refuses
exactly what building the MPC and giving it the chassis' steering mode refuses, with the same line."""

from __future__ import annotations

import dataclasses
import itertools

import pytest

from fdwev_common.lateral_model import AxleSteering
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.mpc_config import MpcConfig
from fdwev_control.tracker_node import BUILTIN_CONTROLLERS, apply_steering

#: A vehicle whose steering actuator stops short of the MPC's largest configurable angle.
LIMIT = 0.3
_DEFAULT = load_vehicle_params(None)
VEHICLE = dataclasses.replace(
    _DEFAULT, steering_actuator=dataclasses.replace(_DEFAULT.steering_actuator, angle_limit_rad=LIMIT))
MODES = ["front", "four_wheel"]


def _refusal_of_a_build(config: MpcConfig, steering: AxleSteering) -> str:
    try:
        apply_steering(BUILTIN_CONTROLLERS["mpc"].build(VEHICLE, config), steering)
    except ValueError as exc:
        return str(exc)
    return ""


@pytest.mark.parametrize(
    ("max_angle_rad", "rear_steering", "mode"),
    list(itertools.product([0.5 * LIMIT, LIMIT, 1.1 * LIMIT], ["scheduled", "free"], MODES)),
)
def test_the_check_refuses_what_the_build_refuses(
    max_angle_rad: float, rear_steering: str, mode: str,
) -> None:
    config = dataclasses.replace(
        MpcConfig(), max_front_wheel_angle_rad=max_angle_rad, rear_steering=rear_steering)
    steering = AxleSteering(mode, 0.0, 0.5) if mode == "four_wheel" else AxleSteering(mode)
    check = BUILTIN_CONTROLLERS["mpc"].check
    assert check is not None
    assert check(VEHICLE, config, steering) == _refusal_of_a_build(config, steering)


def test_both_refusals_occur_among_the_cases() -> None:
    over = dataclasses.replace(MpcConfig(), max_front_wheel_angle_rad=1.1 * LIMIT)
    free = dataclasses.replace(MpcConfig(), rear_steering="free", max_front_wheel_angle_rad=0.5 * LIMIT)
    assert "exceeds the steering actuator" in _refusal_of_a_build(over, AxleSteering("front"))
    assert "needs steering_mode 'four_wheel'" in _refusal_of_a_build(free, AxleSteering("front"))
