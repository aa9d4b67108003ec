"""The sim node on a ROS graph: lockstep determinism under CPU load, bad commands, timeouts, start-up,
bad files."""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from fdwev_msgs.msg import WheelCommand, WheelStates
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu

from fdwev_common.graph_contract import SIM_RUN_STATUS
from fdwev_msgs_py.conversions import stamp_to_ns, wheel_command_to_msg
from fdwev_node.reader_gate import START_MATCH_GRACE_S
from fdwev_node.topics import STREAM_QOS as QOS
from fdwev_sim.sim_node import START_WAIT_REPORT_S
from ros_harness import NodeProcess, RosGraph


def straight_scenario(name: str, goal_x_m: float) -> str:
    """An obstacle-free scenario along the x axis from the origin, at 5 m/s."""
    return (f"name: {name}\nstart: {{x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}}\n"
            f"goal: {{x_m: {goal_x_m}, y_m: 0.0}}\nobstacles: []\n"
            "initial_speed_mps: 5.0\ntime_limit_s: 600.0\n")


OPEN_FIELD = straight_scenario("open_field", 900.0)


class ScriptedChassis:
    """Answers every odometry sample with a WheelCommand of the same stamp (a trivial controller)."""

    def __init__(
        self,
        graph: RosGraph,
        name: str = "scripted_chassis",
        answer_until_step: int = 10**9,
        bad_step: int | None = None,
    ) -> None:
        self.node = graph.node(name)
        self.pub = self.node.create_publisher(WheelCommand, "/chassis/wheel_cmd", QOS)
        self.samples: dict[int, tuple[float, ...]] = {}
        self.imu: dict[int, Imu] = {}
        self.wheels: dict[int, WheelStates] = {}
        self.clock: list[int] = []
        self.status: dict[str, str] = {}
        self.answer_until_step = answer_until_step
        self.bad_step = bad_step
        self.odom_subscription = self.node.create_subscription(Odometry, "/vehicle/odom", self.on_odom, QOS)
        self.node.create_subscription(
            Imu, "/vehicle/imu", lambda m: self.imu.setdefault(stamp_to_ns(m.header.stamp), m), QOS
        )
        self.node.create_subscription(
            WheelStates,
            "/vehicle/wheel_states",
            lambda m: self.wheels.setdefault(stamp_to_ns(m.header.stamp), m),
            QOS,
        )
        self.node.create_subscription(Clock, "/clock", lambda m: self.clock.append(stamp_to_ns(m.clock)), QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, QOS)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == SIM_RUN_STATUS:
                self.status = {kv.key: kv.value for kv in status.values}

    def on_odom(self, msg: Odometry) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        p, t = msg.pose.pose, msg.twist.twist
        sample = (
            p.position.x,
            p.position.y,
            p.orientation.z,
            p.orientation.w,
            t.linear.x,
            t.linear.y,
            t.angular.z,
        )
        if stamp in self.samples:
            assert self.samples[stamp] == sample  # a re-send repeats the same content
        self.samples[stamp] = sample
        step = len(self.samples) - 1
        if step >= self.answer_until_step:
            return
        torque = np.full(4, float(np.clip(300.0 * (12.0 - t.linear.x), -1000.0, 1000.0)))
        angle = 0.04 * math.sin(0.3 * p.position.x)
        if step == self.bad_step:
            torque[1] = math.nan
        self.pub.publish(wheel_command_to_msg(np.array([angle, angle, 0.0, 0.0]), torque, msg.header.stamp))


def scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "open_field.yaml"
    path.write_text(OPEN_FIELD)
    return path


def run_lockstep(
    ros_graph: RosGraph,
    node_process,
    tmp_path: Path,
    steps: int,
    name: str = "sim",
    sim_args: tuple[str, ...] = (),
    **chassis_kwargs,
) -> tuple[ScriptedChassis, NodeProcess]:
    """Start a sim and a scripted chassis; spin until ``steps`` odometry samples have come."""
    chassis = ScriptedChassis(ros_graph, name=f"chassis_{name}", **chassis_kwargs)
    sim = node_process(
        "fdwev_sim.sim_node",
        [
            "-p",
            f"scenario:={scenario_file(tmp_path)}",
            "-p",
            f"start_nodes:=[chassis_{name}]",
            "-p",
            "command_timeout_s:=0.3",
            "-p",
            "resend_period_s:=0.05",
            *sim_args,
        ],
        name=name,
    )
    ros_graph.spin_until(
        lambda: len(chassis.samples) >= steps, timeout_s=60.0, what=f"{steps} odometry samples"
    )
    return chassis, sim


def test_lockstep_runs_are_bit_identical_also_under_cpu_load(ros_graph, node_process, tmp_path: Path) -> None:
    steps = 150
    first, first_sim = run_lockstep(ros_graph, node_process, tmp_path, steps, name="sim_a")
    first_sim.stop()
    trace_a = [first.samples[k] for k in sorted(first.samples)[:steps]]
    first.node.destroy_subscription(first.odom_subscription)  # the second run gets its own listener
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])  # loads a core meanwhile
    try:
        second, _ = run_lockstep(ros_graph, node_process, tmp_path, steps, name="sim_b")
    finally:
        burner.kill()
        burner.wait()
    trace_b = [second.samples[k] for k in sorted(second.samples)[:steps]]
    assert trace_a == trace_b
    stamps = sorted(first.samples)[:steps]
    assert stamps == [k * 20_000_000 for k in range(steps)]  # one sample per control period
    assert trace_a[-1][4] > trace_a[0][4]  # the vehicle accelerated towards 12 m/s


def test_sensor_messages_share_the_stamp_and_carry_the_state(ros_graph, node_process, tmp_path: Path) -> None:
    chassis, _ = run_lockstep(ros_graph, node_process, tmp_path, 60)
    ros_graph.spin_until(lambda: chassis.status.get("run_state") == "running", what="running status")
    stamp = sorted(chassis.samples)[50]
    ros_graph.spin_until(
        lambda: stamp in chassis.imu and stamp in chassis.wheels, what="imu and wheel states"
    )
    assert stamp in chassis.clock
    imu, wheels = chassis.imu[stamp], chassis.wheels[stamp]
    assert imu.angular_velocity.z == chassis.samples[stamp][6]
    assert imu.linear_acceleration.z > 9.0 and abs(imu.linear_acceleration.x) < 10.0
    assert min(wheels.normal_load_n) > 0.0 and max(np.abs(wheels.angular_speed_radps)) > 10.0
    for key in (
        "run_state",
        "sim_time_s",
        "steps",
        "command_timeouts",
        "real_time_factor",
        "min_clearance_m",
        "contacts",
    ):
        assert key in chassis.status
    assert float(chassis.status["real_time_factor"]) > 0.0


def test_nan_command_is_rejected_logged_and_the_run_goes_on(ros_graph, node_process, tmp_path: Path) -> None:
    chassis, sim = run_lockstep(ros_graph, node_process, tmp_path, 40, bad_step=10)
    ros_graph.spin_until(
        lambda: chassis.status.get("rejected_commands") == "1", what="rejection in diagnostics"
    )
    assert "rejected WheelCommand at 0.200 s: torque_nm[1] (FR) is nan" in sim.output()
    assert chassis.status["command_timeouts"] == "0"  # answered (and rejected), not timed out
    assert len(chassis.samples) >= 40


def test_lockstep_waits_for_a_late_command_and_reports_the_stall(
    ros_graph, node_process, tmp_path: Path
) -> None:
    chassis, sim = run_lockstep(ros_graph, node_process, tmp_path, 5, answer_until_step=5)
    ros_graph.spin_until(
        lambda: int(chassis.status.get("lockstep_stalls", "0")) >= 1, timeout_s=20.0, what="a stall"
    )
    ros_graph.spin_for(1.0)  # more than three command timeouts
    assert len(chassis.samples) == 6  # step 5 was never answered: the sim did not advance
    assert chassis.status["command_timeouts"] == "0"
    assert "still waiting for the WheelCommand of 0.100 s" in sim.output()
    chassis.answer_until_step = 10**9  # the late command comes: stepping goes on
    ros_graph.spin_until(lambda: len(chassis.samples) >= 20, timeout_s=20.0, what="stepping resumed")
    # At least the stall of step 5; a descheduled test process may have stalled another step.
    assert int(chassis.status["lockstep_stalls"]) >= 1 and chassis.status["command_timeouts"] == "0"


def test_hold_on_timeout_advances_on_the_last_command(
    ros_graph, node_process, tmp_path: Path
) -> None:
    chassis, sim = run_lockstep(
        ros_graph, node_process, tmp_path, 8, sim_args=("-p", "lockstep_on_timeout:=hold"),
        answer_until_step=5,
    )
    ros_graph.spin_until(
        lambda: int(chassis.status.get("command_timeouts", "0")) >= 2, timeout_s=20.0, what="two timeouts"
    )
    assert len(chassis.samples) >= 8  # the sim kept stepping on the held command
    assert "no WheelCommand for 0.100 s within 0.3 s (wall)" in sim.output()


def test_sim_waits_for_its_named_start_nodes_not_for_any_subscriber(
    ros_graph, node_process, tmp_path: Path
) -> None:
    outsider = ros_graph.node("outsider")  # like `ros2 topic echo /vehicle/odom`, before the sim
    outsider.create_subscription(Odometry, "/vehicle/odom", lambda _m: None, QOS)
    chassis = ScriptedChassis(ros_graph)
    node_process(
        "fdwev_sim.sim_node",
        [
            "-p", f"scenario:={scenario_file(tmp_path)}",
            "-p", "start_nodes:=[scripted_chassis, second_listener]",
        ],
    )
    ros_graph.spin_until(lambda: chassis.status.get("run_state") == "waiting", timeout_s=30.0, what="waiting")
    ros_graph.spin_for(1.0)
    assert not chassis.samples  # two odometry readers, but only one of the named nodes
    second = ros_graph.node("second_listener")
    second.create_subscription(Odometry, "/vehicle/odom", lambda _m: None, QOS)
    ros_graph.spin_until(
        lambda: len(chassis.samples) >= 5, timeout_s=30.0, what="stepping after the second start node"
    )


def test_sim_waits_for_its_named_status_reader_before_the_first_step(
    ros_graph, node_process, tmp_path: Path
) -> None:
    chassis = ScriptedChassis(ros_graph)  # reads /diagnostics too, but is not the named reader
    node_process(
        "fdwev_sim.sim_node",
        [
            "-p", f"scenario:={scenario_file(tmp_path)}",
            "-p", "start_nodes:=[scripted_chassis]",
            "-p", "start_status_reader:=run_watcher",
        ],
    )
    ros_graph.spin_until(lambda: chassis.status.get("run_state") == "waiting", timeout_s=30.0, what="waiting")
    ros_graph.spin_for(1.5 * START_MATCH_GRACE_S)  # past the grace: an absent named reader still holds
    assert not chassis.samples  # the start node is there, the status reader is not
    watcher_status: list[str] = []
    watcher = ros_graph.node("run_watcher")
    watcher.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: watcher_status.extend(s.name for s in m.status if s.name == SIM_RUN_STATUS), QOS,
    )
    ros_graph.spin_until(
        lambda: len(chassis.samples) >= 5, timeout_s=30.0, what="stepping after the status reader"
    )
    ros_graph.spin_until(lambda: bool(watcher_status), timeout_s=30.0, what="the run status at the watcher")


def test_a_sim_waiting_for_an_absent_start_node_names_it(ros_graph, node_process, tmp_path: Path) -> None:
    proc = node_process("fdwev_sim.sim_node", ["-p", f"scenario:={scenario_file(tmp_path)}",
                                               "-p", "start_nodes:=[absent_chassis]"])
    deadline = time.monotonic() + START_WAIT_REPORT_S + 30.0
    while "still waiting to start: absent_chassis on /vehicle/odom" not in proc.output():
        assert time.monotonic() < deadline, proc.output()
        ros_graph.spin_for(0.5)


def test_a_status_reader_with_a_namespace_is_refused_at_start(node_process) -> None:
    for bad in ("/car1/watcher", "run watcher"):
        proc = node_process("fdwev_sim.sim_node", ["-p", f"start_status_reader:={bad}"])
        assert proc.process.wait(timeout=30) == 2
        assert "start_status_reader" in proc.output() and "without a namespace" in proc.output()


VEHICLE_FILE_TEXT = (Path(__file__).resolve().parents[1] / "config" / "vehicle.yaml").read_text()


@pytest.mark.parametrize(
    ("parameter", "text", "field", "reason"),
    [
        ("scenario", OPEN_FIELD.replace("initial_speed_mps: 5.0", "road_adhesion_mu: -0.2"),
         "road_adhesion_mu", "positive"),
        ("vehicle_file", VEHICLE_FILE_TEXT.replace("mass_kg: 1610.0", "mass_kg: .nan"),
         "vehicle.mass_kg", "finite"),
    ],
)
def test_invalid_scenario_or_vehicle_file_fails_at_start_naming_file_and_field(
    node_process, tmp_path: Path, parameter: str, text: str, field: str, reason: str
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    proc = node_process("fdwev_sim.sim_node", ["-p", f"{parameter}:={bad}"])
    assert proc.process.wait(timeout=30) == 2
    output = proc.output()
    assert str(bad) in output and field in output and reason in output


def test_realtime_mode_is_paced_by_the_wall_clock(ros_graph, node_process, tmp_path: Path) -> None:
    chassis = ScriptedChassis(ros_graph)
    node_process(
        "fdwev_sim.sim_node",
        [
            "-p",
            f"scenario:={scenario_file(tmp_path)}",
            "-p",
            "start_nodes:=[scripted_chassis]",
            "-p",
            "mode:=realtime",
            "-p",
            "command_timeout_s:=5.0",
        ],
    )
    ros_graph.spin_until(lambda: len(chassis.samples) >= 5, timeout_s=30.0, what="realtime samples")
    first_stamp = max(chassis.samples)
    start = time.monotonic()
    ros_graph.spin_for(2.0)
    elapsed_wall = time.monotonic() - start
    elapsed_sim = (max(chassis.samples) - first_stamp) / 1e9
    # Paced: about one sim second per wall second, not as fast as the graph allows (lockstep
    # reaches tens of sim seconds per wall second here). Lenient bounds for a shared machine.
    # The upper bound allows a catch-up (at most 5 steps per tick) after a start-up stall.
    assert 0.3 * elapsed_wall < elapsed_sim < 3.0 * elapsed_wall
    assert chassis.status.get("mode") == "realtime"


def test_out_of_range_parameter_fails_at_start_with_the_reason(node_process) -> None:
    proc = node_process("fdwev_sim.sim_node", ["-p", "integration_rate_hz:=100.0"])
    assert proc.process.wait(timeout=30) == 2
    assert "integration_rate_hz" in proc.output() and "500.0" in proc.output()




def test_real_time_factor_is_of_the_run_and_stays_after_its_end(
    ros_graph, node_process, tmp_path: Path
) -> None:
    scenario = tmp_path / "short_straight.yaml"
    scenario.write_text(straight_scenario("short_straight", 15.0))
    factors: list[tuple[str, str]] = []

    class Recording(ScriptedChassis):
        def on_diagnostics(self, msg: DiagnosticArray) -> None:
            super().on_diagnostics(msg)
            if self.status:
                factors.append((self.status["run_state"], self.status["real_time_factor"]))

    chassis = Recording(ros_graph)
    node_process("fdwev_sim.sim_node", ["-p", f"scenario:={scenario}", "-p", "diagnostics_period_s:=0.1",
                                        "-p", "start_nodes:=[scripted_chassis]"])
    ros_graph.spin_until(lambda: chassis.status.get("run_state") == "goal_reached", 60.0, "the goal")
    ended = len(factors)
    ros_graph.spin_for(1.0)  # several periodic reports after the end
    after = {rtf for state, rtf in factors[ended - 1:]}
    assert len(factors) - ended >= 3
    assert len(after) == 1 and float(after.pop()) > 1.0
