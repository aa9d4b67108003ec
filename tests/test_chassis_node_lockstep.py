"""Chassis node on a ROS graph: lockstep answers, repeated stamps, bad and stale input, params."""

from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from fdwev_msgs.msg import SteeringCommand, WheelCommand, WheelStates
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter

from fdwev_common.graph_contract import CHASSIS_STATUS
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.chassis_node import ChassisNode
from fdwev_msgs_py.conversions import ns_to_stamp, stamp_to_ns
from fdwev_node.topics import STREAM_QOS as QOS

VEHICLE = load_vehicle_params()
FRONT, REAR = (load / 2.0 for load in VEHICLE.static_axle_loads_n())
PERIOD_NS = 20_000_000
START_NS = 1_000_000_000


class Driver:
    """Plays the sim and the tracker around one in-process chassis node."""

    def __init__(self, graph, overrides: list[Parameter] | None = None) -> None:
        self.graph = graph
        self.chassis = graph.add(ChassisNode(context=graph.context, parameter_overrides=overrides or []))
        node = graph.node("chassis_test_driver")
        self.odom_pub = node.create_publisher(Odometry, "/vehicle/odom", QOS)
        self.wheels_pub = node.create_publisher(WheelStates, "/vehicle/wheel_states", QOS)
        self.steer_pub = node.create_publisher(SteeringCommand, "/control/steering_cmd", QOS)
        self.commands: list[WheelCommand] = []
        self.diagnostics: list[DiagnosticStatus] = []
        node.create_subscription(WheelCommand, "/chassis/wheel_cmd", self.commands.append, QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QOS)
        graph.spin_until(
            lambda: all(
                p.get_subscription_count() >= 1 for p in (self.odom_pub, self.wheels_pub, self.steer_pub)
            )
            and node.count_publishers("/chassis/wheel_cmd") >= 1,
            what="chassis node discovery",
        )

    def _on_diag(self, msg: DiagnosticArray) -> None:
        self.diagnostics += [s for s in msg.status if s.name == CHASSIS_STATUS]

    def sensors(self, stamp_ns: int, speed: float = 8.0) -> None:
        odom = Odometry()
        odom.header.stamp = ns_to_stamp(stamp_ns)
        odom.twist.twist.linear.x = speed
        self.odom_pub.publish(odom)
        wheels = WheelStates()
        wheels.header.stamp = ns_to_stamp(stamp_ns)
        wheels.normal_load_n = np.array([FRONT, FRONT, REAR, REAR])
        wheels.angular_speed_radps = np.full(4, speed / VEHICLE.chassis.wheel_radius_m)
        self.wheels_pub.publish(wheels)

    def steer(self, stamp_ns: int, angle: float = 0.1, speed: float = 9.0, accel: float = 0.5,
              refusal: str = "") -> None:
        msg = SteeringCommand()
        msg.header.stamp = ns_to_stamp(stamp_ns)
        msg.front_wheel_angle_rad = angle
        msg.curvature_1pm = angle / VEHICLE.wheelbase_m
        msg.target_speed_mps = speed
        msg.target_acceleration_mps2 = accel
        msg.controller = "cc"
        msg.refusal = refusal
        self.steer_pub.publish(msg)

    def wait_commands(self, count: int) -> WheelCommand:
        self.graph.spin_until(lambda: len(self.commands) >= count, what=f"{count} wheel commands")
        return self.commands[-1]

    def step(self, k: int, **steer_args: float) -> WheelCommand:
        """One lockstep period: sensors, then the steering command; wait for the answer."""
        count = len(self.commands)
        self.sensors(START_NS + k * PERIOD_NS)
        self.steer(START_NS + k * PERIOD_NS, **steer_args)
        return self.wait_commands(count + 1)


def test_one_answer_per_command_with_its_stamp_once_all_inputs_of_that_stamp_arrived(ros_graph) -> None:
    driver = Driver(ros_graph)
    stamp = START_NS
    driver.steer(stamp)  # command first: no odometry / wheel states of its stamp yet
    ros_graph.spin_for(0.2)
    assert driver.commands == []
    driver.sensors(stamp)
    answer = driver.wait_commands(1)
    assert stamp_to_ns(answer.header.stamp) == stamp
    assert answer.steering_angle_rad[0] > answer.steering_angle_rad[1] > 0.0  # left turn, Ackermann
    assert np.all(np.array(answer.steering_angle_rad[2:]) == 0.0)  # default mode: front
    for k in range(1, 6):
        answer = driver.step(k)
        assert stamp_to_ns(answer.header.stamp) == START_NS + k * PERIOD_NS
    ros_graph.spin_for(0.2)
    assert len(driver.commands) == 6


def test_a_repeated_stamp_is_answered_by_republishing(ros_graph) -> None:
    driver = Driver(ros_graph)
    for k in range(3):
        first = driver.step(k)
    driver.sensors(START_NS + 2 * PERIOD_NS)  # the sim re-sends the step, the tracker answers again
    driver.steer(START_NS + 2 * PERIOD_NS, angle=0.3, speed=20.0)
    again = driver.wait_commands(4)
    assert stamp_to_ns(again.header.stamp) == START_NS + 2 * PERIOD_NS
    assert list(again.torque_nm) == list(first.torque_nm)
    assert list(again.steering_angle_rad) == list(first.steering_angle_rad)


def values_of(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_nan_command_holds_the_steering_brakes_and_is_counted(ros_graph) -> None:
    driver = Driver(ros_graph)
    for k in range(5):
        valid = driver.step(k)
    assert min(valid.torque_nm) > 50.0
    for k in range(5, 40):
        answer = driver.step(k, speed=math.nan)
        assert list(answer.steering_angle_rad) == pytest.approx(list(valid.steering_angle_rad), abs=1e-12)
        assert sum(answer.torque_nm) < 0.0  # braking towards a standstill, not coasting
    ros_graph.spin_until(lambda: any(d.level == DiagnosticStatus.ERROR for d in driver.diagnostics))
    error = next(d for d in driver.diagnostics if d.level == DiagnosticStatus.ERROR)
    assert "target_speed_mps" in error.message
    assert values_of(error)["rejected_commands"] == "1" and values_of(error)["fallback_episodes"] == "1"
    driver.step(40)
    ros_graph.spin_until(lambda: values_of(driver.diagnostics[-1])["rejected_commands"] == "35",
                         what="35 rejected commands counted")


def test_a_refused_step_is_answered_by_the_minimum_risk_stop_from_its_own_inputs_and_counted(
    ros_graph,
) -> None:
    """The tracker refuses (valid inputs, e.g. the car 5 m off the trajectory): each refused step
    gets its wheel command (a lockstep sim must not wait for ever), once the step's odometry and
    wheel states are in, steering held and braking, counted as tracker_refusals, not as rejected
    commands; a re-sent step is answered by the same command."""
    driver = Driver(ros_graph)
    for k in range(5):
        valid = driver.step(k)
    reason = "vehicle 5.02 m off the trajectory (max_lateral_deviation_m 5.0)"
    for k in range(5, 20):
        answer = driver.step(k, angle=math.nan, speed=math.nan, accel=math.nan, refusal=reason)
        assert stamp_to_ns(answer.header.stamp) == START_NS + k * PERIOD_NS
        assert list(answer.steering_angle_rad) == pytest.approx(list(valid.steering_angle_rad), abs=1e-12)
        assert sum(answer.torque_nm) < 0.0
    driver.sensors(START_NS + 19 * PERIOD_NS)  # the sim re-sends the last step: the same answer
    driver.steer(START_NS + 19 * PERIOD_NS, angle=math.nan, speed=math.nan, accel=math.nan, refusal=reason)
    again = driver.wait_commands(21)
    assert list(again.torque_nm) == list(answer.torque_nm)
    # The refusal before the step's sensors: answered only once they are in.
    driver.steer(START_NS + 20 * PERIOD_NS, angle=math.nan, speed=math.nan, accel=math.nan, refusal=reason)
    ros_graph.spin_for(0.2)
    assert len(driver.commands) == 21
    driver.sensors(START_NS + 20 * PERIOD_NS)
    assert stamp_to_ns(driver.wait_commands(22).header.stamp) == START_NS + 20 * PERIOD_NS
    ros_graph.spin_until(lambda: values_of(driver.diagnostics[-1]).get("tracker_refusals") == "16",
                         what="16 refusals counted")
    last = values_of(driver.diagnostics[-1])
    assert last["rejected_commands"] == "0" and last["fallback_episodes"] == "1"
    error = next(d for d in driver.diagnostics if d.level == DiagnosticStatus.ERROR)
    assert "tracker refuses to command: vehicle 5.02 m off" in error.message


def test_a_refused_first_step_is_answered_with_straight_wheels_braking_and_counted(ros_graph) -> None:
    """A refusal before any valid command (e.g. the car starts beyond max_lateral_deviation_m):
    the step is answered all the same, the wheels straight as at the start and the car braking,
    not coasting; a valid command then takes over within the recovery window."""
    driver = Driver(ros_graph)
    driver.sensors(START_NS)
    driver.steer(START_NS, angle=math.nan, speed=math.nan, accel=math.nan,
                 refusal="vehicle 6.00 m off the trajectory (max_lateral_deviation_m 5.0)")
    first = driver.wait_commands(1)
    assert stamp_to_ns(first.header.stamp) == START_NS
    assert list(first.steering_angle_rad) == [0.0, 0.0, 0.0, 0.0]
    assert sum(first.torque_nm) < 0.0
    ros_graph.spin_until(lambda: any(values_of(d).get("tracker_refusals") == "1" for d in driver.diagnostics),
                         what="the refusal counted")
    answer = driver.step(1)
    assert answer.steering_angle_rad[0] > 0.0 and sum(answer.torque_nm) > 0.0  # the command took over


def test_the_watchdog_releases_when_the_tracker_comes_back_whatever_the_order(ros_graph) -> None:
    """Realtime order: each step's sensors arrive before its command; the watchdog answers the
    first step after the stall itself, the tracker's command for it is late, the next is on time."""
    driver = Driver(ros_graph, [Parameter("steering_timeout_s", value=0.1)])
    for k in range(3):
        driver.step(k)
    for k in range(3, 9):  # the tracker stalls; the last of these is answered by the watchdog
        driver.sensors(START_NS + k * PERIOD_NS)
    driver.wait_commands(4)
    late_order = [12, 10, 11]  # then its commands of the stall come back out of order
    for k in late_order:
        driver.steer(START_NS + (k - 5) * PERIOD_NS)
    drive_torques = []
    for k in range(9, 20):
        count = len(driver.commands)
        driver.sensors(START_NS + k * PERIOD_NS)
        driver.steer(START_NS + k * PERIOD_NS)
        answer = driver.wait_commands(count + 1)
        if stamp_to_ns(answer.header.stamp) != START_NS + k * PERIOD_NS:
            answer = driver.wait_commands(count + 2)
        assert stamp_to_ns(answer.header.stamp) == START_NS + k * PERIOD_NS
        assert min(answer.torque_nm) > 0.0, f"step {k} still answered by the fallback"
        drive_torques.append(sum(answer.torque_nm))
    # The speed loop drives again (its integrator grows); a held fallback would ramp down.
    assert np.all(np.diff(drive_torques) >= 0.0)
    ros_graph.spin_until(lambda: values_of(driver.diagnostics[-1])["fallback_active"] == "false",
                         what="the fallback episode ended")
    counts = values_of(driver.diagnostics[-1])
    assert counts["fallback_episodes"] == "1" and counts["stale_steps"] == "1"
    assert float(counts["fallback_longest_s"]) == pytest.approx(0.02)


def test_a_silent_tracker_makes_the_chassis_hold_after_the_timeout(ros_graph) -> None:
    driver = Driver(ros_graph, [Parameter("steering_timeout_s", value=0.1)])
    for k in range(3):
        valid = driver.step(k)
    # The tracker stops; the sim goes on (after its own command timeout) with new samples.
    def answered(step: int) -> bool:
        stamp = START_NS + step * PERIOD_NS
        return bool(driver.commands) and stamp_to_ns(driver.commands[-1].header.stamp) == stamp

    for k in range(3, 8):  # within the steering timeout: no answer (waiting 0.1 s cannot fail falsely)
        driver.sensors(START_NS + k * PERIOD_NS)
        ros_graph.spin_for(0.1)
        assert not answered(k), f"the chassis answered step {k} before the steering timeout"
    driver.sensors(START_NS + 8 * PERIOD_NS)
    ros_graph.spin_until(lambda: answered(8), timeout_s=10.0, what="the held command of step 8")
    held = driver.commands[-1]
    # Newest command at step 2; step 8 is the first more than 0.1 s later.
    assert len(driver.commands) == 4
    assert list(held.steering_angle_rad) == list(valid.steering_angle_rad)
    assert sum(held.torque_nm) < 0.0  # the minimum-risk stop brakes
    ros_graph.spin_until(lambda: any("stale" in d.message for d in driver.diagnostics))
    driver.sensors(START_NS + 8 * PERIOD_NS)  # the sim re-sends the step: the hold is republished
    again = driver.wait_commands(5)
    assert list(again.torque_nm) == list(held.torque_nm) and again.header.stamp == held.header.stamp
    # When the tracker comes back, normal commands resume.
    answer = driver.step(9)
    assert len(driver.commands) == 6
    assert stamp_to_ns(answer.header.stamp) == START_NS + 9 * PERIOD_NS
    assert min(answer.torque_nm) > 0.0


def test_binding_limits_are_reported_on_diagnostics(ros_graph) -> None:
    driver = Driver(ros_graph)
    driver.step(0, speed=8.0, accel=0.0)
    driver.step(1, speed=30.0, accel=0.0)  # a big speed error: feedback acceleration clipped
    ros_graph.spin_until(lambda: any(d.level == DiagnosticStatus.WARN for d in driver.diagnostics))
    warn = next(d for d in driver.diagnostics if d.level == DiagnosticStatus.WARN)
    assert "speed_feedback_limit" in {kv.value for kv in warn.values if kv.key == "active_limits"}.pop()
    driver.step(2, speed=8.0, accel=0.0)
    ros_graph.spin_until(lambda: driver.diagnostics[-1].level == DiagnosticStatus.OK, what="OK after clear")


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("steering_mode", "diagonal", "one of"),
        ("speed_kp_1ps", -1.0, "out of range"),
        ("four_wheel_ratio_max", float("nan"), "out of range"),
    ],
)
def test_invalid_parameters_are_rejected_with_a_reason(ros_graph, name, value, reason) -> None:
    node = ros_graph.add(ChassisNode(context=ros_graph.context))
    (result,) = node.set_parameters([Parameter(name, value=value)])
    assert not result.successful and reason in result.reason


def test_mode_switch_while_running_takes_effect(ros_graph) -> None:
    driver = Driver(ros_graph)
    driver.step(0, angle=0.05)
    (result,) = driver.chassis.set_parameters([Parameter("steering_mode", value="crab")])
    assert result.successful
    for k in range(1, 12):
        answer = driver.step(k, angle=0.05)
    np.testing.assert_allclose(answer.steering_angle_rad, 0.05, atol=1e-12)


def test_the_steering_mode_is_published_latched_at_start_and_on_each_change(ros_graph) -> None:
    from fdwev_msgs.msg import SteeringMode

    from fdwev_node.topics import LATCHED_QOS

    driver = Driver(ros_graph, [Parameter("four_wheel_ratio_min", value=-0.8)])
    driver.step(0)
    modes: list[SteeringMode] = []
    # A late joiner gets the mode the chassis is in (transient local).
    ros_graph.node("mode_listener").create_subscription(
        SteeringMode, "/chassis/steering_mode", modes.append, LATCHED_QOS
    )
    ros_graph.spin_until(lambda: len(modes) == 1, what="latched steering mode")
    assert (modes[0].steering_mode, modes[0].four_wheel_ratio_min) == ("front", -0.8)
    (result,) = driver.chassis.set_parameters([Parameter("steering_mode", value="four_wheel")])
    assert result.successful
    ros_graph.spin_until(lambda: len(modes) == 2, what="changed steering mode")
    assert modes[1].steering_mode == "four_wheel"
    assert stamp_to_ns(modes[1].header.stamp) == START_NS  # when: the newest odometry held
    driver.chassis.set_parameters([Parameter("speed_kp_1ps", value=2.0)])
    ros_graph.spin_for(0.2)
    assert len(modes) == 2  # no mode change, nothing published
