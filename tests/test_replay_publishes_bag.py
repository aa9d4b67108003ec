"""The player publishes every message of a bag in order, with /clock from the bag's log times,
keeps latched topics latched, paces by --rate and filters by --topics."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from fdwev_tools.bag_io import SplitBagWriter, TypeCatalogue
from fdwev_tools.graph_util import qos_to_bag

STEP_NS = 20_000_000  # 0.02 s: the graph's control period
START_NS = 5_000_000_000
COUNT = 150
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def write_bag(path: Path, count: int = COUNT) -> None:
    """A lockstep-like bag over two splits: /clock, a WheelCommand per step, a latched trajectory."""
    from fdwev_msgs.msg import ReferenceTrajectory, WheelCommand
    from rosgraph_msgs.msg import Clock

    types = TypeCatalogue()
    writer = SplitBagWriter(path)
    writer.open()

    def connection(topic: str, msgtype: str, qos: QoSProfile):
        return writer.add_connection(topic, msgtype, *types.definition(msgtype), [qos_to_bag(qos)])

    clock = connection("/clock", "rosgraph_msgs/msg/Clock", RELIABLE)
    wheel = connection("/test/wheel_cmd", "fdwev_msgs/msg/WheelCommand", RELIABLE)
    trajectory = connection("/test/trajectory", "fdwev_msgs/msg/ReferenceTrajectory", LATCHED)
    writer.write(trajectory, START_NS, serialize_message(ReferenceTrajectory()))
    for i in range(count):
        t = START_NS + i * STEP_NS
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t, 1_000_000_000)
        writer.write(clock, t, serialize_message(msg))
        cmd = WheelCommand()
        cmd.header.stamp.sec, cmd.header.stamp.nanosec = divmod(t, 1_000_000_000)
        cmd.torque_nm = [float(i)] * 4
        writer.write(wheel, t, serialize_message(cmd))
        if i == count // 2:
            writer.rotate()
    writer.close()


def start_replay(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "fdwev_tools.replay", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def listen(ros_graph):
    from fdwev_msgs.msg import ReferenceTrajectory, WheelCommand
    from rosgraph_msgs.msg import Clock

    got: dict[str, list] = {"wheel": [], "clock": [], "trajectory": [], "wheel_wall": []}
    node = ros_graph.node("replay_listener")

    def on_wheel(msg) -> None:
        got["wheel"].append(msg)
        got["wheel_wall"].append(time.monotonic())

    node.create_subscription(WheelCommand, "/test/wheel_cmd", on_wheel, RELIABLE)
    node.create_subscription(Clock, "/clock", got["clock"].append, RELIABLE)
    node.create_subscription(ReferenceTrajectory, "/test/trajectory", got["trajectory"].append, LATCHED)
    return got


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_rate_zero_publishes_every_message_in_order_with_clock(ros_graph, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    write_bag(bag)
    got = listen(ros_graph)
    proc = start_replay([str(bag), "--rate", "0", "--wait-for-subscriber", "/test/wheel_cmd",
                         "--wait-for-subscriber", "/clock", "--wait-for-subscriber", "/test/trajectory"])
    try:
        ros_graph.spin_until(lambda: proc.poll() is not None and len(got["wheel"]) == COUNT, 30.0,
                             f"{COUNT} wheel commands and the end of the replay")
        ros_graph.spin_until(lambda: len(got["trajectory"]) == 1, 5.0, "the latched trajectory")
    finally:
        if proc.poll() is None:
            proc.kill()
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    expected = [START_NS + i * STEP_NS for i in range(COUNT)]
    assert [_ns(m.header.stamp) for m in got["wheel"]] == expected
    assert [m.torque_nm[0] for m in got["wheel"]] == [float(i) for i in range(COUNT)]
    # One /clock per distinct log time, from the log times (the bag's own /clock is not doubled).
    assert [_ns(c.clock) for c in got["clock"]] == expected
    assert f"published {COUNT + 1} messages on 2 topics and {COUNT} /clock" in out


def test_rate_paces_by_log_time_and_topics_filter(ros_graph, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    count = 100  # 1.98 s of log time: 0.99 s of replay at rate 2
    write_bag(bag, count)
    got = listen(ros_graph)
    proc = start_replay([str(bag), "--rate", "2", "--topics", "/test/wheel_cmd", "--no-clock",
                         "--wait-for-subscriber", "/test/wheel_cmd", "--ack-timeout", "0.5"])
    try:
        ros_graph.spin_until(lambda: proc.poll() is not None and len(got["wheel"]) == count, 30.0,
                             "the end of the replay")
        ros_graph.spin_for(0.3)
    finally:
        if proc.poll() is None:
            proc.kill()
        _out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert got["clock"] == [] and got["trajectory"] == []  # filtered out
    # At rate 2 the messages cannot arrive faster than half the recorded span. Arrival times are
    # taken in this (loaded) process, from the 20th message on: the first ones may come late (a
    # scheduling delay, a late-matched reliable reader) and bunch up; the 25 % margin absorbs the
    # rest, while an unpaced replay arrives within a few ms.
    first = 20
    span_s = (count - 1 - first) * STEP_NS * 1e-9
    arrival_span_s = got["wheel_wall"][-1] - got["wheel_wall"][first]
    assert arrival_span_s >= 0.75 * span_s / 2.0, (arrival_span_s, span_s)


def test_unknown_topic_names_the_bags_topics(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    write_bag(bag, 3)
    proc = start_replay([str(bag), "--topics", "/nope"])
    _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert "not in the bag: /nope" in err
    assert "/test/wheel_cmd" in err and "/clock" in err


def test_ctrl_c_ends_a_looping_replay_cleanly(ros_graph, tmp_path: Path) -> None:
    import signal

    bag = tmp_path / "bag"
    write_bag(bag, 20)
    got = listen(ros_graph)
    proc = start_replay([str(bag), "--loop", "--rate", "1", "--wait-for-subscriber", "/test/wheel_cmd"])
    try:
        ros_graph.spin_until(lambda: len(got["wheel"]) > 20, 30.0, "the second loop")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "(interrupted)" in out
    assert "Traceback" not in err
