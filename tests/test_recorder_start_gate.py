"""The recorder holds back its subscription to /vehicle/odom (the lockstep sim's start gate) until
every other listed topic is recorded, or until ``start_gate_wait_s`` has passed; in a namespace,
relative topic names and the gate are the namespace's; an invalid topic name is refused."""

from __future__ import annotations

from pathlib import Path

from nav_msgs.msg import Odometry
from std_msgs.msg import String

RECORDER = "fdwev_tools.recorder_node"
OTHER_TOPIC = "/test/other"


def _recorder_args(bag: Path, gate_wait_s: float) -> list[str]:
    return ["-p", f"bag_path:={bag}", "-p", f"topics:=['/vehicle/odom', '{OTHER_TOPIC}']",
            "-p", "record_discovered_topics:=false", "-p", f"start_gate_wait_s:={gate_wait_s}"]


def test_odometry_is_subscribed_only_after_the_other_listed_topics(
    ros_graph, node_process, tmp_path: Path
) -> None:
    node = ros_graph.node("gate_publisher")
    odom = node.create_publisher(Odometry, "/vehicle/odom", 10)
    recorder = node_process(RECORDER, _recorder_args(tmp_path / "bag", 60.0))
    ros_graph.spin_until(lambda: "recording to" in recorder.output(), timeout_s=30.0, what="recorder up")
    ros_graph.spin_for(1.5)  # several discovery passes with /vehicle/odom on the graph
    assert odom.get_subscription_count() == 0
    other = node.create_publisher(String, OTHER_TOPIC, 10)
    ros_graph.spin_until(lambda: odom.get_subscription_count() == 1, timeout_s=30.0, what="gate opened")
    assert other.get_subscription_count() == 1
    log = recorder.output()
    assert log.index(f"recording {OTHER_TOPIC}") < log.index("recording /vehicle/odom")


def test_the_gate_opens_after_its_wait_with_a_warning(ros_graph, node_process, tmp_path: Path) -> None:
    node = ros_graph.node("gate_publisher")
    odom = node.create_publisher(Odometry, "/vehicle/odom", 10)
    recorder = node_process(RECORDER, _recorder_args(tmp_path / "bag", 1.0))
    ros_graph.spin_until(lambda: odom.get_subscription_count() == 1, timeout_s=30.0, what="gate opened")
    assert f"without {OTHER_TOPIC}: not published yet" in recorder.output()


def test_in_a_namespace_relative_topics_and_the_gate_are_the_namespaces(
    ros_graph, node_process, tmp_path: Path
) -> None:
    node = ros_graph.node("gate_publisher", namespace="/car3")
    odom = node.create_publisher(Odometry, "vehicle/odom", 10)
    recorder = node_process(RECORDER, [
        "-r", "__ns:=/car3", "-p", f"bag_path:={tmp_path / 'bag'}",
        "-p", "topics:=['vehicle/odom', 'test/other']",
        "-p", "record_discovered_topics:=false", "-p", "start_gate_wait_s:=60.0",
    ])
    ros_graph.spin_until(lambda: "recording to" in recorder.output(), timeout_s=30.0, what="recorder up")
    ros_graph.spin_for(1.5)
    assert odom.get_subscription_count() == 0
    other = node.create_publisher(String, "test/other", 10)
    ros_graph.spin_until(lambda: odom.get_subscription_count() == 1, timeout_s=30.0, what="gate opened")
    assert other.get_subscription_count() == 1
    # The subscription is matched before the recorder's log line about it reaches its output.
    ros_graph.spin_until(lambda: "recording /car3/vehicle/odom" in recorder.output(), timeout_s=30.0,
                         what="the gate's log line")
    log = recorder.output()
    assert log.index("recording /car3/test/other") < log.index("recording /car3/vehicle/odom")


def test_an_invalid_topic_name_is_refused_in_one_line(node_process, tmp_path: Path) -> None:
    recorder = node_process(RECORDER, ["-p", f"bag_path:={tmp_path / 'bag'}", "-p", "topics:=['bad topic']"])
    assert recorder.process.wait(timeout=60) == 2
    refusal = [line for line in recorder.output().splitlines() if "bad topic" in line]
    assert len(refusal) == 1 and "invalid topic name 'bad topic': Invalid topic name: topic name must not " \
        "contain characters other than alphanumerics" in refusal[0], recorder.output()
