"""The sim's ROS-free core: lockstep stamps, command validation, run states, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fdwev_common.run_outcome import RunState
from fdwev_common.scenario import CircleObstacle, Pose2D, load_scenario
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_sim.plant_interface import VehicleSample
from fdwev_sim.runner import CommandOutcome, SimConfig, SimulationRunner
from fdwev_sim.sensing import SensorNoiseConfig

VEHICLE = load_vehicle_params()
PARK = load_scenario("park")
OPEN_FIELD = dataclasses.replace(
    PARK, obstacles=(), start=Pose2D(0.0, 0.0, 0.0), goal=Pose2D(500.0, 0.0, 0.0), time_limit_s=60.0
)


def trivial_controller(sample: VehicleSample) -> tuple[np.ndarray, np.ndarray]:
    """Speed loop to 10 m/s and a slow weave: a deterministic function of the sample."""
    torque = np.full(4, float(np.clip(300.0 * (10.0 - sample.vx_mps), -1000, 1000)))
    angle = 0.03 * np.sin(0.5 * sample.x_m)
    return np.array([angle, angle, 0.0, 0.0]), torque


def run_closed_loop(runner: SimulationRunner, steps: int) -> list[tuple[float, ...]]:
    trace = []
    for _ in range(steps):
        m = runner.measurement()
        trace.append((runner.stamp_ns, m.x_m, m.y_m, m.yaw_rad, m.vx_mps, m.vy_mps, m.yaw_rate_radps))
        steer, torque = trivial_controller(m)
        assert runner.offer_command(runner.stamp_ns, steer, torque) is CommandOutcome.ADVANCED
    return trace


def test_two_runs_with_the_same_inputs_are_bit_identical() -> None:
    noise = SensorNoiseConfig(position_std_m=0.02, yaw_rate_std_radps=0.002, seed=11)
    config = SimConfig(noise=noise)
    first = run_closed_loop(SimulationRunner(VEHICLE, OPEN_FIELD, config), 200)
    second = run_closed_loop(SimulationRunner(VEHICLE, OPEN_FIELD, config), 200)
    assert first == second
    assert first[-1][4] > 9.0  # the loop did drive


def test_only_the_command_of_the_current_stamp_advances_the_plant() -> None:
    runner = SimulationRunner(VEHICLE, OPEN_FIELD)
    assert runner.run_state is RunState.WAITING
    assert runner.offer_command(runner.stamp_ns + runner.period_ns, np.zeros(4), np.zeros(4)) is (
        CommandOutcome.STALE
    )
    assert runner.step_index == 0
    assert runner.offer_command(0, np.zeros(4), np.full(4, 100.0)) is CommandOutcome.ADVANCED
    assert runner.step_index == 1 and runner.stamp_ns == 20_000_000
    assert runner.run_state is RunState.RUNNING
    # The answer to a re-sent sample of the step already advanced is ignored.
    assert runner.offer_command(0, np.zeros(4), np.full(4, 100.0)) is CommandOutcome.STALE
    assert runner.step_index == 1


def test_repeated_measurement_of_a_step_is_identical_even_with_noise() -> None:
    runner = SimulationRunner(VEHICLE, OPEN_FIELD, SimConfig(noise=SensorNoiseConfig(position_std_m=0.1)))
    assert runner.measurement() is runner.measurement()


@pytest.mark.parametrize(
    ("steer", "torque", "field"),
    [
        ([0.0, 0.0, np.nan, 0.0], [0.0] * 4, "steering_angle_rad[2] (RL) is nan"),
        ([0.0] * 4, [0.0, np.inf, 0.0, 0.0], "torque_nm[1] (FR) is inf"),
        ([0.0] * 4, [0.0, 0.0, 0.0, 1500.0], "torque_nm[3] (RR) = 1500.0 is outside"),
        ([0.9, 0.0, 0.0, 0.0], [0.0] * 4, "steering_angle_rad[0] (FL) = 0.9 is outside"),
    ],
)
def test_bad_command_is_rejected_naming_the_field_and_the_last_valid_one_held(
    steer: list[float], torque: list[float], field: str
) -> None:
    runner = SimulationRunner(VEHICLE, OPEN_FIELD)
    good_torque = np.full(4, 250.0)
    runner.offer_command(runner.stamp_ns, np.full(4, 0.01), good_torque)
    outcome = runner.offer_command(runner.stamp_ns, np.array(steer), np.array(torque))
    assert outcome is CommandOutcome.REJECTED
    assert field in (runner.last_rejection or "")
    assert runner.rejected_commands == 1
    np.testing.assert_array_equal(runner.held.torque_nm, good_torque)
    assert runner.step_index == 2  # the step was answered: the plant went on with the held command


def test_timeout_counts_and_holds_the_last_command() -> None:
    runner = SimulationRunner(VEHICLE, OPEN_FIELD)
    runner.offer_command(0, np.zeros(4), np.full(4, 300.0))
    runner.advance_on_timeout()
    runner.advance_on_timeout()
    assert runner.command_timeouts == 2 and runner.step_index == 3
    assert runner.diagnostic_values()["command_timeouts"] == "2"


def test_run_ends_on_goal_collision_or_time_limit() -> None:
    goal_near = dataclasses.replace(OPEN_FIELD, goal=Pose2D(12.0, 0.0, 0.0), goal_tolerance_m=1.0)
    wall = dataclasses.replace(OPEN_FIELD, obstacles=(CircleObstacle("wall", 15.0, 0.0, 1.0),))
    short = dataclasses.replace(OPEN_FIELD, time_limit_s=1.0)
    outcomes = {}
    for name, scenario in (("goal", goal_near), ("wall", wall), ("short", short)):
        runner = SimulationRunner(VEHICLE, scenario)
        for _ in range(2000):
            if runner.run_state.finished:
                break
            runner.offer_command(runner.stamp_ns, np.zeros(4), np.full(4, 300.0))
        outcomes[name] = runner
    assert outcomes["goal"].run_state is RunState.GOAL_REACHED
    assert outcomes["wall"].run_state is RunState.COLLISION
    values = outcomes["wall"].diagnostic_values()
    assert values["contacts"] == "1" and values["contact_obstacles"] == "wall"
    assert float(values["min_clearance_m"]) <= 0.0
    assert outcomes["short"].run_state is RunState.TIMEOUT
    assert outcomes["short"].sim_time_s == pytest.approx(1.0)
    # A finished run ignores further commands.
    assert outcomes["short"].offer_command(outcomes["short"].stamp_ns, np.zeros(4), np.zeros(4)) is (
        CommandOutcome.FINISHED
    )


def test_scenario_mu_reaches_the_plant() -> None:
    icy = dataclasses.replace(OPEN_FIELD, road_adhesion_mu=0.3)
    assert SimulationRunner(VEHICLE, icy).plant.mu == 0.3
