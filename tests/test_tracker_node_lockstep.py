"""Tracker + preview nodes in-process: lockstep answers, controller swap, bad input (no ROS CLI)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from fdwev_msgs.msg import ControllerStatus, PreviewState, ReferenceTrajectory, SteeringCommand, SteeringMode
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from fdwev_common.path_geometry import ReferencePath
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.preview_node import PreviewNode
from fdwev_control.tracker_node import TrackerNode
from fdwev_msgs_py.conversions import ns_to_stamp, stamp_to_ns, trajectory_to_msg
from fdwev_node.topics import LATCHED_QOS as LATCHED
from fdwev_node.topics import STREAM_QOS as QOS

DT_NS = 20_000_000
SPEED = 8.0


class Rig:
    """Preview and tracker nodes plus a test node that plays the sim, the planner and the chassis'
    steering mode."""

    def __init__(self, graph) -> None:
        self.graph = graph
        self.preview = graph.add(PreviewNode(context=graph.context))
        self.tracker = graph.add(TrackerNode(context=graph.context))
        self.io = graph.node("test_io")
        self.odom_pub = self.io.create_publisher(Odometry, "/vehicle/odom", QOS)
        self.traj_pub = self.io.create_publisher(ReferenceTrajectory, "/planning/trajectory", LATCHED)
        self.mode_pub = self.io.create_publisher(SteeringMode, "/chassis/steering_mode", LATCHED)
        self.commands: list[SteeringCommand] = []
        self.statuses: list[ControllerStatus] = []
        self.previews: list[PreviewState] = []
        self.diagnostics: list[str] = []
        self.io.create_subscription(SteeringCommand, "/control/steering_cmd", self.commands.append, QOS)
        self.io.create_subscription(ControllerStatus, "/control/status", self.statuses.append, QOS)
        self.io.create_subscription(PreviewState, "/control/preview", self.previews.append, QOS)
        self.io.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QOS)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        self.diagnostics += [f"{s.name}|{s.level}|{s.message}" for s in msg.status]

    def publish_mode(self, mode: str, ratio_min: float = -1.0, ratio_max: float = 0.5) -> None:
        """Publish the chassis' steering mode; wait until the tracker has taken or refused it."""
        msg = SteeringMode(steering_mode=mode, four_wheel_ratio_min=ratio_min, four_wheel_ratio_max=ratio_max)
        before = (self.tracker._steering, self.tracker._steering_error)
        self.mode_pub.publish(msg)
        self.graph.spin_until(
            lambda: (self.tracker._steering, self.tracker._steering_error) != before, 10.0, f"mode {mode}"
        )

    def publish_path(self, path: ReferencePath, stamp_ns: int = 0) -> None:
        self.traj_pub.publish(trajectory_to_msg(path, ns_to_stamp(stamp_ns)))

    def odometry(self, stamp_ns: int, x: float, y: float, yaw: float = 0.0) -> Odometry:
        msg = Odometry()
        msg.header.stamp = ns_to_stamp(stamp_ns)
        msg.header.frame_id = "map"
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        msg.twist.twist.linear.x = SPEED
        return msg

    def set_parameters(self, *params: Parameter) -> SetParametersResult:
        """Set on the tracker in one call; wait until a controller build it queued is swapped in."""
        results = self.tracker.set_parameters(list(params))
        self.graph.spin_until(lambda: not self.tracker.build_pending, 60.0, "controller build")
        return results[-1]

    def step(self, stamp_ns: int, x: float, y: float, expect_command: bool = True) -> SteeringCommand | None:
        before, diags, statuses = len(self.commands), len(self.diagnostics), len(self.statuses)
        self.odom_pub.publish(self.odometry(stamp_ns, x, y))
        if expect_command:
            self.graph.spin_until(
                lambda: len(self.commands) > before and len(self.statuses) > statuses,
                10.0,
                f"command and status for {stamp_ns}",
            )
            cmd = self.commands[-1]
            assert stamp_to_ns(cmd.header.stamp) == stamp_ns
            return cmd
        self.graph.spin_until(lambda: len(self.diagnostics) > diags, 10.0, f"diagnostic for {stamp_ns}")
        assert len(self.commands) == before
        return None


    def refused_step(self, stamp_ns: int, x: float, y: float) -> SteeringCommand:
        """A step the tracker refuses: one SteeringCommand with the reason and NaN values, an
        ERROR diagnostic, no ControllerStatus (the controller did not run)."""
        before, diags, statuses = len(self.commands), len(self.diagnostics), len(self.statuses)
        self.odom_pub.publish(self.odometry(stamp_ns, x, y))
        self.graph.spin_until(lambda: len(self.commands) > before and len(self.diagnostics) > diags, 10.0,
                              f"refusal for {stamp_ns}")
        self.graph.spin_for(0.1)
        cmd = self.commands[-1]
        assert stamp_to_ns(cmd.header.stamp) == stamp_ns and cmd.refusal
        assert math.isnan(cmd.front_wheel_angle_rad) and math.isnan(cmd.target_speed_mps)
        assert len(self.statuses) == statuses
        return cmd


def _straight() -> ReferencePath:
    x = np.arange(0.0, 300.0, 0.5)
    return ReferencePath(x, np.zeros_like(x), speed=np.full_like(x, SPEED), acceleration=np.full_like(x, 0.1))


@pytest.fixture
def rig(ros_graph) -> Rig:
    rig = Rig(ros_graph)
    rig.publish_mode("front")
    rig.publish_path(_straight())
    ros_graph.spin_until(
        lambda: rig.tracker._path is not None and rig.preview._path is not None, 10.0, "trajectory latched"
    )
    return rig


def test_one_command_per_sample_with_its_stamp_and_repeats_republished(rig: Rig) -> None:
    cmd = None
    for k in range(5):
        cmd = rig.step(k * DT_NS, k * DT_NS * 1e-9 * SPEED, -0.4)
    assert cmd is not None and cmd.controller == "cc"
    assert cmd.front_wheel_angle_rad > 0.0, "right of the path: steer left"
    assert cmd.steering_wheel_angle_rad == pytest.approx(16.0 * cmd.front_wheel_angle_rad)
    assert cmd.target_speed_mps == pytest.approx(SPEED)
    assert cmd.target_acceleration_mps2 == pytest.approx(0.1)
    assert len(rig.commands) == 5 and len(rig.statuses) == 5
    # The same stamp again: the identical message, nothing recomputed.
    rig.odom_pub.publish(rig.odometry(4 * DT_NS, 0.0, 5.0))
    rig.graph.spin_until(lambda: len(rig.commands) == 6 and len(rig.statuses) == 6, 10.0, "republished")
    assert rig.commands[-1].front_wheel_angle_rad == cmd.front_wheel_angle_rad
    assert stamp_to_ns(rig.statuses[-1].header.stamp) == 4 * DT_NS


def test_bad_controller_value_is_refused_with_a_reason(rig: Rig) -> None:
    result = rig.tracker.set_parameters([Parameter("controller", value="pid")])[0]
    assert not result.successful
    assert "controller must be one of ['cc', 'mpc']" in result.reason
    result = rig.tracker.set_parameters([Parameter("cc.preview_gain_linear", value=1.5)])[0]
    assert not result.successful and "cc.preview_gain_linear out of range" in result.reason
    assert rig.tracker.controller_name == "cc"


def test_swap_during_a_run_gives_a_continuous_command(rig: Rig) -> None:
    rate = load_vehicle_params().steering_actuator.rate_limit_radps  # the tracker's limit
    angles, names = [], []
    y = -0.5
    for k in range(60):
        if k == 20:
            assert rig.set_parameters(Parameter("controller", value="mpc")).successful
        if k == 40:
            assert rig.set_parameters(Parameter("controller", value="cc")).successful
        cmd = rig.step(k * DT_NS, k * DT_NS * 1e-9 * SPEED, y)
        angles.append(cmd.front_wheel_angle_rad)
        names.append(cmd.controller)
        y += 0.01  # drifting towards the path
    assert names[19] == "cc" and names[20] == "mpc" and names[40] == "cc"
    steps = np.abs(np.diff(angles))
    assert steps.max() <= rate * DT_NS * 1e-9 + 1e-12
    assert rig.statuses[25].controller == "mpc" and rig.statuses[25].solve_time_ms > 0.0


def test_bad_input_gives_no_command_a_stale_trajectory_a_refusal_and_both_recover(rig: Rig) -> None:
    rig.step(0, 0.0, -0.2)
    rig.step(DT_NS, 0.16, float("nan"), expect_command=False)
    assert "non-finite pose.position.y" in rig.diagnostics[-1]
    rig.step(2 * DT_NS, 0.32, -0.2)
    assert rig.diagnostics[-1].endswith("input good again")

    rig.step(3 * DT_NS, 0.48, -0.2)
    rig.step(4 * DT_NS, 0.64, -0.2)

    assert rig.tracker.set_parameters([Parameter("trajectory_max_age_s", value=1.0)])[0].successful
    stale_stamp = 3 * 1_000_000_000
    refusal = rig.refused_step(stale_stamp, 0.8, -0.2)
    assert refusal.refusal.startswith("trajectory stale") and "trajectory stale" in rig.diagnostics[-1]
    rig.publish_path(_straight(), stamp_ns=stale_stamp)
    rig.graph.spin_until(lambda: rig.tracker._path_stamp_ns == stale_stamp, 10.0, "fresh trajectory")
    cmd = rig.step(stale_stamp + DT_NS, 0.96, -0.2)
    assert cmd is not None and math.isfinite(cmd.front_wheel_angle_rad)


def test_a_vehicle_too_far_off_the_trajectory_gets_a_refusal_repeated_on_a_resend(rig: Rig) -> None:
    """Valid input the tracker cannot track from is answered explicitly (the chassis stops the
    car at once), and a re-sent step gets the same refusal; garbage input gets no answer."""
    rig.step(0, 0.0, -0.2)
    refusal = rig.refused_step(DT_NS, 0.16, -6.0)
    assert "6.00 m off the trajectory (max_lateral_deviation_m 5.0)" in refusal.refusal
    assert "no command: vehicle" in rig.diagnostics[-1]
    rig.odom_pub.publish(rig.odometry(DT_NS, 0.16, -6.0))
    rig.graph.spin_until(lambda: len(rig.commands) == 3, 10.0, "refusal republished")
    assert rig.commands[-1].refusal == refusal.refusal
    rig.step(2 * DT_NS, 0.32, float("nan"), expect_command=False)  # garbage: the re-send heals it
    cmd = rig.step(3 * DT_NS, 0.48, -0.2)
    assert cmd is not None and cmd.refusal == "" and math.isfinite(cmd.front_wheel_angle_rad)


def test_a_first_step_before_the_trajectory_gets_no_answer_and_its_resend_a_command(rig: Rig) -> None:
    """No trajectory yet is start-up, not a refusal: the tracker stays silent (the sim re-sends
    its first step until the chassis answers), and once the latched trajectory is in, the
    re-sent step gets its command."""
    tracker = rig.tracker
    path, tracker._path, tracker._path_error = tracker._path, None, "no trajectory received yet"
    rig.step(0, 0.0, -0.2, expect_command=False)
    assert "no command: no trajectory received yet" in rig.diagnostics[-1]
    tracker._path = path  # as the latched trajectory's late delivery sets it
    cmd = rig.step(0, 0.0, -0.2)
    assert cmd is not None and cmd.refusal == "" and math.isfinite(cmd.front_wheel_angle_rad)


@pytest.mark.parametrize("points", ["empty", "one", "non_finite"])
def test_a_bad_trajectory_keeps_the_last_valid_one_and_says_so(rig: Rig, points: str) -> None:
    rig.step(0, 0.0, -0.2)
    bad = ReferenceTrajectory()
    valid_points = trajectory_to_msg(_straight(), ns_to_stamp(DT_NS)).points
    if points == "one":
        bad.points = valid_points[:1]
    elif points == "non_finite":
        bad.points = valid_points
        bad.points[3].x_m = float("nan")
    bad.header.stamp = ns_to_stamp(DT_NS)
    rig.traj_pub.publish(bad)
    rig.graph.spin_until(lambda: any("keeping the last valid trajectory" in d for d in rig.diagnostics),
                         10.0, "the bad trajectory reported")
    for k in range(1, 4):  # the tracker goes on with the path it had
        rig.step(k * DT_NS, k * DT_NS * 1e-9 * SPEED, -0.2)


def test_a_preview_with_non_finite_values_is_no_input_and_names_each_of_them(rig: Rig) -> None:
    from rclpy.serialization import serialize_message

    from fdwev_control.tracker_node import _PREVIEW_STATE
    from fdwev_node.odometry import OdometrySample

    odom = OdometrySample.from_cdr(serialize_message(rig.odometry(DT_NS, 0.16, -0.2)))
    preview = PreviewState(preview_distance_m=5.0, lateral_deviation_m=math.nan, reference_speed_mps=math.inf)
    named = r"^preview has non-finite lateral_deviation_m, reference_speed_mps$"
    with pytest.raises(ValueError, match=named):
        rig.tracker._tracking_input(DT_NS, odom, _PREVIEW_STATE.decode(serialize_message(preview)))
    preview = PreviewState(preview_distance_m=5.0, arc_length_m=1.5)
    good = rig.tracker._tracking_input(DT_NS, odom, _PREVIEW_STATE.decode(serialize_message(preview)))
    assert good.preview.preview_distance_m == 5.0 and good.preview.arc_length_m == 1.5
    assert type(good.preview.arc_length_m) is float and good.x_m == pytest.approx(0.16)
