"""The run's outcome: a reached goal with any fault counted is goal_reached_degraded, in the
launcher (exit status 4) and in metrics.json, with the counts."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from fdwev_common import graph_contract as contract
from fdwev_common.run_outcome import FAULT_COUNTERS, RunState, fault_counts, run_outcome
from fdwev_tools import launch
from fdwev_tools.metrics import compute_metrics
from fdwev_tools.run_data import RunData


def status(name: str, **values: str) -> SimpleNamespace:
    return SimpleNamespace(name=name, values=[SimpleNamespace(key=k, value=v) for k, v in values.items()])


@pytest.mark.parametrize(("name", "key"), [(n, k) for n, keys in FAULT_COUNTERS.items() for k in keys])
def test_any_fault_counter_makes_a_reached_goal_degraded(name: str, key: str) -> None:
    counts: dict[str, int] = {}
    fault_counts(name, {key: "0"}, counts)
    assert run_outcome("goal_reached", counts) == "goal_reached"
    fault_counts(name, {key: "2"}, counts)
    fault_counts(name, {}, counts)  # a status without the key keeps the count
    assert run_outcome("goal_reached", counts) == RunState.GOAL_REACHED_DEGRADED.value
    assert run_outcome("collision", counts) == "collision"  # a failure stays a failure


def test_the_launcher_exits_4_on_a_degraded_goal_and_names_the_counts() -> None:
    watcher = launch.RunWatcher.__new__(launch.RunWatcher)
    watcher.state, watcher.values, watcher.faults, watcher.run_id = "running", {}, {}, "this-run"
    chassis = status(contract.CHASSIS_STATUS, fallback_episodes="1", stale_steps="12", rejected_commands="0")
    sim = status(contract.SIM_RUN_STATUS, run_state="goal_reached", sim_time_s="9.5", run_id="this-run")
    watcher._on_diagnostics(SimpleNamespace(status=[chassis]))
    watcher._on_diagnostics(SimpleNamespace(status=[sim]))
    run = SimpleNamespace(watcher=watcher, single_process=True, started=0.0, supervisor=None, timeout_s=1e9)
    result = launch.GraphRun.current_result(run)  # type: ignore[arg-type]
    assert (result.exit_code, result.state) == (4, "goal_reached_degraded")
    assert "chassis.fallback_episodes 1" in result.message and "chassis.stale_steps 12" in result.message
    assert launch.FINAL_STATES["goal_reached"] == 0


def _run_data(faults: dict[str, int], chassis: dict[str, str]) -> RunData:
    t = np.linspace(0.0, 1.0, 11)
    zeros = np.zeros_like(t)
    empty = np.zeros(0)
    return RunData(
        bag="bag", odom_t=t, x_m=t, y_m=zeros, yaw_rad=zeros, vx_mps=zeros + 1.0, vy_mps=zeros,
        yaw_rate_radps=zeros, front_wheel_angle_rad=empty, rear_wheel_angle_rad=empty,
        imu_t=empty, lateral_accel_mps2=empty, preview_t=empty, preview_time_s=empty,
        preview_distance_m=empty, reference_speed_mps=empty, steering_t=empty,
        steering_wheel_angle_rad=empty, target_speed_mps=empty, controllers=["cc"], status_t=empty,
        solve_time_ms=empty, fallbacks=0, trajectory=None, obstacles=[],
        sim_status={"run_state": "goal_reached", "sim_time_s": "1.0"}, chassis_status=chassis, faults=faults,
    )


def test_metrics_count_the_fallbacks_and_report_the_degraded_outcome() -> None:
    chassis = {"fallback_episodes": "2", "fallback_total_s": "0.480", "fallback_longest_s": "0.300"}
    faults = {"chassis.fallback_episodes": 2, "chassis.stale_steps": 20, "chassis.rejected_commands": 1,
              "tracker.rejected_trajectories": 1, "chassis.tracker_refusals": 7,
              "chassis.rejected_odometry": 3}
    metrics = compute_metrics(_run_data(faults, chassis), 30.0)
    assert metrics.run_state == "goal_reached_degraded" and metrics.reached_goal
    assert (metrics.chassis_fallback_episodes, metrics.chassis_stale_steps) == (2, 20)
    assert metrics.chassis_fallback_total_s == pytest.approx(0.48)
    assert metrics.chassis_fallback_longest_s == pytest.approx(0.3)
    assert (metrics.chassis_rejected_commands, metrics.rejected_trajectories) == (1, 1)
    assert (metrics.chassis_tracker_refusals, metrics.chassis_rejected_odometry) == (7, 3)
    clean = compute_metrics(_run_data({}, {}), 30.0)
    assert clean.run_state == "goal_reached" and clean.chassis_fallback_episodes == 0
