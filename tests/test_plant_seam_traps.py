"""The traps a new plant used to hit, each now refused or reported: a sim on sim time (its own
clock), wheel states without normal loads, the run status under another name, and the states
that end a run as the launcher and docs/ARCHITECTURE.md see them."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from fdwev_msgs.msg import WheelStates
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter

from fdwev_common import graph_contract as contract
from fdwev_common.run_outcome import RunState
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.allocation import ChassisAllocator, ChassisCommand, ChassisMeasurement
from fdwev_msgs_py.conversions import ns_to_stamp
from fdwev_sim import sim_node
from fdwev_tools import launch, run_data
from test_chassis_node_lockstep import PERIOD_NS, START_NS, Driver

VEHICLE = load_vehicle_params()
ARCHITECTURE = Path(__file__).resolve().parents[1] / "docs" / "ARCHITECTURE.md"


def test_a_sim_node_on_sim_time_is_refused_naming_the_fix(ros_graph) -> None:
    on_sim_time = [Parameter("use_sim_time", value=True)]
    with pytest.raises(ValueError, match="use_sim_time true, but it publishes /clock itself") as refused:
        sim_node.SimNode(context=ros_graph.context, parameter_overrides=on_sim_time)
    assert "set use_sim_time:=false" in str(refused.value)


def test_a_sim_renamed_under_the_launchers_params_file_exits_with_the_reason(
    node_process, tmp_path: Path
) -> None:
    # The launcher's file sets use_sim_time for every node and clears it in the section "sim"
    # only: a sim started under another name would wait for its own clock forever.
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"use_sim_time": True}},
        "sim": {"ros__parameters": {"use_sim_time": False}},
    }))
    proc = node_process("fdwev_sim.sim_node", ["-r", "__node:=my_plant", "--params-file", str(params)])
    assert proc.process.wait(timeout=30) == 2
    assert "node '/my_plant' has use_sim_time true" in proc.output()


def test_wheel_states_without_normal_loads_give_an_error_not_zero_torque_in_silence() -> None:
    allocator = ChassisAllocator(VEHICLE)
    weightless = ChassisMeasurement(8.0, 0.0, (0.0,) * 4, (0.0,) * 4, (8.0 / 0.31,) * 4)
    out = allocator.step(ChassisCommand(0.0, 0.05, 0.02, 10.0, 1.0), weightless)
    assert "wheel states carry no normal load" in out.fallback_reason
    assert "fallback" in out.active_limits


def test_the_chassis_node_publishes_an_error_diagnostic_for_missing_normal_loads(ros_graph) -> None:
    driver = Driver(ros_graph)
    for k in range(3):
        stamp = START_NS + k * PERIOD_NS
        odom = Odometry()
        odom.header.stamp = ns_to_stamp(stamp)
        odom.twist.twist.linear.x = 8.0
        driver.odom_pub.publish(odom)
        wheels = WheelStates()  # what a plant that fills only the spin speeds sends
        wheels.header.stamp = ns_to_stamp(stamp)
        wheels.angular_speed_radps = np.full(4, 8.0 / VEHICLE.chassis.wheel_radius_m)
        driver.wheels_pub.publish(wheels)
        driver.steer(stamp)
        driver.wait_commands(k + 1)
    ros_graph.spin_until(lambda: any(d.level == DiagnosticStatus.ERROR for d in driver.diagnostics))
    error = next(d for d in driver.diagnostics if d.level == DiagnosticStatus.ERROR)
    assert "wheel states carry no normal load" in error.message
    assert all(d.level != DiagnosticStatus.WARN for d in driver.diagnostics)


def test_the_run_status_has_one_name_for_the_sim_the_launcher_and_the_report() -> None:
    # Written once, in the graph contract; the sim, the launcher and the report read it there.
    sources = Path(contract.__file__).parents[1]
    spelled = [p for p in sources.rglob("*.py") if contract.SIM_RUN_STATUS in p.read_text(encoding="utf-8")]
    assert spelled == [Path(contract.__file__)]
    for module in (sim_node, launch, run_data):
        assert "contract.SIM_RUN_STATUS" in Path(module.__file__).read_text(encoding="utf-8")


def test_the_launcher_and_the_architecture_end_a_run_on_exactly_the_finished_states() -> None:
    finished = {state.value for state in RunState if state.finished}
    assert set(launch.FINAL_STATES) == finished
    text = " ".join(ARCHITECTURE.read_text().split())
    sentence = re.search(r"The launcher ends a run [^.]*\.", text)
    assert sentence is not None, "docs/ARCHITECTURE.md says when the launcher ends a run"
    named = set(re.findall(r"`([a-z_]+)`", sentence.group(0)))
    # The sim never enters the outcome goal_reached_degraded; the launcher derives it (run_outcome).
    assert named == finished - {RunState.GOAL_REACHED_DEGRADED.value}, sentence.group(0)
