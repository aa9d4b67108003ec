"""The full multi-process graph: goal, no collision and the paper's deviation bound on the park;
on the short scenario a live controller swap, a goal changed mid-run, determinism (also between
separate processes and one composed process), and a bag that matches what the graph published."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters

from fdwev_common.scenario import load_scenario
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_tools.launch import GraphRun, run_graph, run_name
from fdwev_tools.metrics import compute_metrics, lateral_deviation_series
from fdwev_tools.run_data import load_run

pytestmark = pytest.mark.ros  # the launcher's graph

#: The park of the demo for the accuracy check, the short scenario for the graph's mechanics.
PARK = "park"
SCENARIO = "short"
#: The paper's bound at 30 km/h for both controllers.
DEVIATION_BOUND_M = 0.3
#: Sim time of the controller swap, and how much of the run the new controller must drive [s].
SWAP_AT_SIM_S = 1.5
MIN_SIM_S_AFTER_SWAP = 1.0
#: Figures that depend on the machine, not on the simulation.
WALL_CLOCK_KEYS = {"wall_time_s", "real_time_factor", "controller_tick_p50_ms", "controller_tick_p99_ms"}


@pytest.mark.parametrize("controller", ["cc", "mpc"])
def test_graph_reaches_the_goal_without_collision_within_the_deviation_bound(
    controller: str, tmp_path: Path
) -> None:
    result = run_graph(PARK, controller, 30.0, tmp_path)
    assert result.exit_code == 0, result.message
    metrics = compute_metrics(load_run(tmp_path / run_name(controller, 30.0)), 30.0)
    assert metrics.reached_goal
    assert metrics.collisions == 0
    assert metrics.max_abs_lateral_deviation_m <= DEVIATION_BOUND_M
    assert metrics.min_clearance_m > 0.0
    assert metrics.command_timeouts == 0  # every step advanced on its own command


def test_two_lockstep_runs_separate_and_composed_give_identical_metrics(tmp_path: Path) -> None:
    # One process per node, then the same nodes under one executor (the demo's default).
    first = run_graph(SCENARIO, "mpc", 30.0, tmp_path / "a")
    second = run_graph(SCENARIO, "mpc", 30.0, tmp_path / "b", single_process=True)
    assert first.exit_code == 0 and second.exit_code == 0
    metrics = [
        {k: v for k, v in compute_metrics(load_run(d / run_name("mpc", 30.0)), 30.0).as_dict().items()
         if k not in WALL_CLOCK_KEYS}
        for d in (tmp_path / "a", tmp_path / "b")
    ]
    assert metrics[0] == metrics[1]


def _distinct_stamps(bag: Path, topics: tuple[str, ...]) -> dict[str, int]:
    """Distinct header stamps per topic: the sim re-sends a step (same stamp) until it is
    answered, so raw message counts include repeats."""
    from rosbags.rosbag2 import Reader

    from fdwev_msgs_py.bag_types import fdwev_typestore

    store = fdwev_typestore()
    stamps: dict[str, set[tuple[int, int]]] = {t: set() for t in topics}
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in stamps]
        for conn, _t, raw in reader.messages(connections=conns):
            header = store.deserialize_cdr(raw, conn.msgtype).header
            stamps[conn.topic].add((header.stamp.sec, header.stamp.nanosec))
    return {t: len(v) for t, v in stamps.items()}


def test_bag_holds_every_step_of_the_graph_with_its_custom_types(tmp_path: Path) -> None:
    result = run_graph(SCENARIO, "cc", 30.0, tmp_path)
    assert result.exit_code == 0, result.message
    bag = tmp_path / run_name("cc", 30.0)
    run = load_run(bag)
    lockstep = ("/vehicle/odom", "/vehicle/imu", "/vehicle/wheel_states", "/control/preview",
                "/control/steering_cmd", "/control/status", "/chassis/wheel_cmd")
    steps = _distinct_stamps(bag, lockstep)
    assert steps["/vehicle/odom"] > 100
    # Lockstep: one preview, one command and one wheel command per odometry sample; the last
    # sample may be cut by the stop.
    for topic in lockstep:
        assert steps["/vehicle/odom"] - 1 <= steps[topic] <= steps["/vehicle/odom"], (topic, steps)
    counts = run.message_counts
    assert counts["/planning/trajectory"] >= 1
    assert counts["/clock"] >= steps["/vehicle/odom"] - 1
    assert run.trajectory is not None and len(run.trajectory) > 10
    assert len(run.obstacles) >= 2


def _set_controller(run: GraphRun, client, value: str, name: str = "controller") -> bool:
    request = SetParameters.Request(
        parameters=[Parameter(name=name,
                              value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value))]
    )
    future = client.call_async(request)
    while not future.done():
        run.executor.spin_once(timeout_sec=0.05)
    return future.result().results[0].successful


def _recorded_commands(run: GraphRun, label: str) -> list[tuple[float, float, str]]:
    """(stamp, front wheel angle, the field ``label``) of each SteeringCommand the run publishes."""
    from fdwev_msgs.msg import SteeringCommand

    commands: list[tuple[float, float, str]] = []
    run.node.create_subscription(
        SteeringCommand, "/control/steering_cmd",
        lambda m: commands.append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                                   m.front_wheel_angle_rad, getattr(m, label))),
        100,
    )
    return commands


def test_controller_swap_mid_run_keeps_the_command_continuous(tmp_path: Path) -> None:
    run = GraphRun(SCENARIO, "cc", 30.0, tmp_path, realtime=False)
    commands = _recorded_commands(run, "controller")
    client = run.node.create_client(SetParameters, "/tracker/set_parameters")
    swapped_at_s: float | None = None
    try:
        # The swap is triggered by the commands' own stamps (not the wall-clock-paced
        # diagnostics), early enough that most of the run is left for the new controller.
        while (result := run.poll()) is None:
            if swapped_at_s is None and commands and commands[-1][0] > SWAP_AT_SIM_S:
                assert client.wait_for_service(timeout_sec=10.0)
                assert _set_controller(run, client, "mpc")
                assert not _set_controller(run, client, "no_such_controller")  # refused with a reason
                swapped_at_s = commands[-1][0]
        assert result.exit_code == 0, result.message
    finally:
        run.stop()
    assert swapped_at_s is not None
    names = [c[2] for c in commands]
    first_mpc = names.index("mpc")  # ValueError: the swap never took effect
    assert set(names[:first_mpc]) == {"cc"} and set(names[first_mpc:]) == {"mpc"}
    assert commands[-1][0] - commands[first_mpc][0] >= MIN_SIM_S_AFTER_SWAP, (swapped_at_s, commands[-1][0])
    t = np.array([c[0] for c in commands])
    angle = np.array([c[1] for c in commands])
    rate_limit = load_vehicle_params().steering_actuator.rate_limit_radps
    steps = np.abs(np.diff(angle)) / np.maximum(np.diff(t), 1e-6)
    assert float(steps.max()) <= rate_limit * 1.001 + 1e-9, math.degrees(float(steps.max()))


def test_a_goal_sent_mid_run_is_driven_to_from_where_the_car_is_and_ends_the_run_there(
    tmp_path: Path,
) -> None:
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry

    new_goal = (52.0, 10.0)  # the short scenario's goal is (52, 15)
    run = GraphRun(SCENARIO, "mpc", 30.0, tmp_path, single_process=True)
    goal_pub = run.node.create_publisher(PoseStamped, "/planning/goal", 10)
    odometry: list[tuple[float, float, float, float]] = []
    sent_at_s: float | None = None

    def on_odometry(m: Odometry) -> None:
        # Sent from the odometry's own callback, in the step it names: the sim time of the new
        # goal (and with it where the car is for the new plan) does not depend on the poll.
        nonlocal sent_at_s
        stamp = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
        odometry.append((stamp, m.pose.pose.position.x, m.pose.pose.position.y, m.twist.twist.linear.x))
        if sent_at_s is None and stamp > SWAP_AT_SIM_S:
            goal = PoseStamped()
            goal.header.frame_id = "map"
            goal.pose.position.x, goal.pose.position.y = new_goal
            goal.pose.orientation.w = 1.0
            goal_pub.publish(goal)
            sent_at_s = stamp

    run.node.create_subscription(Odometry, "/vehicle/odom", on_odometry, 100)
    result = None
    try:
        while (result := run.poll()) is None:
            pass
    finally:
        run.stop(finished=result is not None)
    assert sent_at_s is not None
    # The run ends as goal_reached at the new goal (not as a timeout after the scenario's limit).
    assert result.state == "goal_reached", result.message
    tolerance = load_scenario(SCENARIO).goal_tolerance_m
    assert float(result.values["distance_to_goal_m"]) <= tolerance  # the plant's true pose
    # The last odometry lags it by the sensing delay and a step (the car arrives moving).
    assert math.dist(odometry[-1][1:3], new_goal) <= tolerance + 0.5, odometry[-1]
    assert result.values["contacts"] == "0"
    data = load_run(tmp_path / run_name("mpc", 30.0))
    assert data.message_counts["/planning/trajectory"] == 2
    start = load_scenario(SCENARIO).start
    assert math.dist((data.trajectory.x[0], data.trajectory.y[0]), (start.x_m, start.y_m)) > 5.0
    stamps, deviation = lateral_deviation_series(data)
    assert float(np.max(np.abs(deviation[stamps > sent_at_s + 0.2]))) <= DEVIATION_BOUND_M
    metrics = compute_metrics(data, 30.0)
    assert metrics.reached_goal and metrics.goal_source == "outside"
    assert metrics.goal_pose == [*new_goal, 0.0]


def test_a_run_without_an_outside_goal_ends_at_the_scenarios_goal(tmp_path: Path) -> None:
    result = run_graph(SCENARIO, "cc", 30.0, tmp_path, single_process=True)
    assert result.state == "goal_reached", result.message
    goal = load_scenario(SCENARIO).goal
    metrics = compute_metrics(load_run(tmp_path / run_name("cc", 30.0)), 30.0)
    assert metrics.goal_source == "scenario"
    assert metrics.goal_pose == [goal.x_m, goal.y_m, goal.yaw_rad]


def test_a_steering_mode_change_on_the_chassis_mid_run_is_followed_bumplessly_and_recorded(
    tmp_path: Path,
) -> None:
    from fdwev_tools.steering_modes import mode_changes

    run = GraphRun(SCENARIO, "mpc", 30.0, tmp_path, single_process=True, quiet=True)
    commands = _recorded_commands(run, "steering_mode")
    client = run.node.create_client(SetParameters, "/chassis/set_parameters")
    changed = False
    try:
        while (result := run.poll()) is None:
            if not changed and commands and commands[-1][0] > SWAP_AT_SIM_S:
                assert client.wait_for_service(timeout_sec=10.0)
                assert _set_controller(run, client, "four_wheel", name="steering_mode")
                changed = True
        # Goal reached: the chassis never refused a command (it would have stopped the car).
        assert result.exit_code == 0, result.message
    finally:
        run.stop()
    modes = [c[2] for c in commands]
    first = modes.index("four_wheel")
    assert set(modes[:first]) == {"front"} and set(modes[first:]) == {"four_wheel"}
    t = np.array([c[0] for c in commands])
    steps = np.abs(np.diff([c[1] for c in commands])) / np.maximum(np.diff(t), 1e-6)
    assert float(steps.max()) <= load_vehicle_params().steering_actuator.rate_limit_radps * 1.001 + 1e-9
    recorded = load_run(tmp_path / run_name("mpc", 30.0))
    assert [(frm, to) for _t, frm, to in mode_changes(recorded)] == [("front", "four_wheel")]
    assert recorded.message_counts["/chassis/steering_mode"] == 2  # the start's mode and the change
