"""The nodes that take part in the first step wait, on their own side of each connection, for
their ``start_reader`` (the recorder, when the launcher records) to read every stream topic they
publish: the chassis, tracker and preview before they subscribe to odometry (which the sim's
first step waits for), the sim before it steps; each for at most ``start_reader_wait_s``, then
with a warning; a start reader they cannot serve is named and not waited for; a start reader with
a namespace is refused in one line; the launcher names the recorder when it records every stream
topic of these nodes, and no start reader (saying why) when its parameters leave one out."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from fdwev_msgs.msg import ControllerStatus, PreviewState, SteeringCommand, WheelCommand, WheelStates
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from tf2_msgs.msg import TFMessage

from fdwev_common import graph_contract as contract
from fdwev_node.topics import STREAM_QOS as QOS
from fdwev_tools.launch import recorder_leaves_out, write_run_params
from fdwev_tools.recorder_node import RECORDED_TOPICS

READER = "bag_reader"
CHASSIS = "fdwev_control.chassis_node"
#: Each node of the first step but the sim: its module, and the stream topics it publishes.
FIRST_STEP_NODES = {
    contract.CHASSIS_NODE: (CHASSIS, [(WheelCommand, "/chassis/wheel_cmd")]),
    contract.PREVIEW_NODE: ("fdwev_control.preview_node", [(PreviewState, "/control/preview")]),
    contract.TRACKER_NODE: ("fdwev_control.tracker_node", [(SteeringCommand, "/control/steering_cmd"),
                                                            (ControllerStatus, "/control/status")]),
}


def _read(node, msg_type, topic: str, qos=QOS):
    return node.create_subscription(msg_type, topic, lambda _m: None, qos)


@pytest.mark.parametrize("name", list(FIRST_STEP_NODES))
def test_a_node_subscribes_to_odometry_once_its_start_reader_reads_each_of_its_stream_topics(
    ros_graph, node_process, name: str
) -> None:
    module, topics = FIRST_STEP_NODES[name]
    node = ros_graph.node("fake_sim")
    odom = node.create_publisher(Odometry, "/vehicle/odom", QOS)
    proc = node_process(module, ["-p", f"start_reader:={READER}"])
    ros_graph.spin_until(lambda: all(node.count_publishers(t) == 1 for _, t in topics), timeout_s=60.0,
                         what=f"the {name} up")
    reader = ros_graph.node(READER)
    for msg_type, topic in topics:
        _read(reader, msg_type, topic)
    ros_graph.spin_for(1.5)
    assert odom.get_subscription_count() == 0, proc.output()  # /diagnostics is not read yet
    _read(reader, DiagnosticArray, "/diagnostics")
    ros_graph.spin_until(lambda: odom.get_subscription_count() == 1, timeout_s=60.0,
                         what=f"the {name}'s odometry subscription")
    assert "start_reader_wait_s" not in proc.output() and "cannot serve" not in proc.output()


def test_a_start_reader_whose_qos_the_node_cannot_serve_is_named_and_not_waited_for(
    ros_graph, node_process
) -> None:
    node = ros_graph.node("fake_sim")
    odom = node.create_publisher(Odometry, "/vehicle/odom", QOS)
    chassis = node_process(CHASSIS, ["-p", f"start_reader:={READER}"])
    _read(node, WheelCommand, "/chassis/wheel_cmd")  # another reader, which the chassis serves
    reader = ros_graph.node(READER)
    _read(reader, WheelCommand, "/chassis/wheel_cmd",
          QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL))
    _read(reader, DiagnosticArray, "/diagnostics")
    ros_graph.spin_until(lambda: odom.get_subscription_count() == 1, timeout_s=60.0,
                         what="the chassis' odometry subscription")
    ros_graph.spin_until(lambda: f"{READER} on /chassis/wheel_cmd: a QoS this node's publisher cannot "
                         "serve" in chassis.output(), timeout_s=30.0, what="the warning")


def test_a_node_takes_part_without_an_absent_start_reader_after_its_wait_with_a_warning(
    ros_graph, node_process
) -> None:
    node = ros_graph.node("fake_sim")
    odom = node.create_publisher(Odometry, "/vehicle/odom", QOS)
    chassis = node_process(CHASSIS, ["-p", "start_reader:=absent_reader", "-p", "start_reader_wait_s:=1.0"])
    ros_graph.spin_until(lambda: odom.get_subscription_count() == 1, timeout_s=60.0,
                         what="the chassis' odometry subscription")
    ros_graph.spin_until(lambda: "taking part in the first step after start_reader_wait_s (1 s) without "
                         "absent_reader on /chassis/wheel_cmd" in chassis.output(), timeout_s=30.0,
                         what="the warning")


def _sim_with_a_start_node(ros_graph, node_process, start_reader: str, more_args: list[str] | None = None):
    """A sim whose one start node (here) collects the odometry stamps it gets."""
    stamps: list[int] = []
    ros_graph.node("start_node").create_subscription(
        Odometry, "/vehicle/odom", lambda m: stamps.append(m.header.stamp.nanosec), QOS)
    sim = node_process("fdwev_sim.sim_node", ["-p", "start_nodes:=[start_node]",
                                              "-p", f"start_reader:={start_reader}", *(more_args or [])])
    return stamps, sim


def test_the_sim_steps_once_its_start_reader_reads_each_of_its_stream_topics(
    ros_graph, node_process
) -> None:
    stamps, sim = _sim_with_a_start_node(ros_graph, node_process, READER)
    ros_graph.spin_until(lambda: "waiting for" in sim.output(), timeout_s=60.0, what="the sim up")
    reader = ros_graph.node(READER)
    for msg_type, topic in ((Clock, "/clock"), (Odometry, "/vehicle/odom"), (Imu, "/vehicle/imu"),
                            (WheelStates, "/vehicle/wheel_states"), (DiagnosticArray, "/diagnostics")):
        _read(reader, msg_type, topic)
    ros_graph.spin_for(1.5)
    assert not stamps, sim.output()  # /tf is not read yet
    _read(reader, TFMessage, "/tf")
    ros_graph.spin_until(lambda: bool(stamps), timeout_s=30.0, what="the first step")


def test_the_sim_steps_without_an_absent_start_reader_after_its_wait_with_a_warning(
    ros_graph, node_process
) -> None:
    stamps, sim = _sim_with_a_start_node(ros_graph, node_process, "absent_reader",
                                         ["-p", "start_reader_wait_s:=1.0"])
    ros_graph.spin_until(lambda: bool(stamps), timeout_s=60.0, what="the first step")
    assert "starting after start_reader_wait_s (1 s) without absent_reader on /clock" in sim.output()


@pytest.mark.parametrize("module", [CHASSIS, "fdwev_sim.sim_node"])
def test_a_start_reader_with_a_namespace_is_refused_in_one_line(node_process, module: str) -> None:
    proc = node_process(module, ["-p", "start_reader:=/car1/recorder"])
    assert proc.process.wait(timeout=60) == 2
    refusal = [line for line in proc.output().splitlines() if "start_reader needs" in line]
    assert len(refusal) == 1 and "a node name without a namespace" in refusal[0], proc.output()


def test_a_recorded_run_names_the_recorder_as_start_reader_of_every_node_of_the_first_step(
    tmp_path: Path
) -> None:
    base = tmp_path / "base.yaml"
    base.write_text("{}\n")
    for bag, expected in ((tmp_path / "bag", contract.RECORDER_NODE), (None, None)):
        params = write_run_params(base, tmp_path / "run.yaml", "park", "cc", 30.0, False, bag)
        for node in (contract.SIM_NODE, contract.PREVIEW_NODE, contract.TRACKER_NODE, contract.CHASSIS_NODE):
            assert params.get(node, {}).get("ros__parameters", {}).get("start_reader") == expected


def test_a_recorder_that_leaves_out_a_stream_topic_is_waited_for_by_no_node(tmp_path: Path, caplog) -> None:
    assert recorder_leaves_out({"topics": list(RECORDED_TOPICS)}, "/car1") == []
    assert recorder_leaves_out({"topics": ["/vehicle/odom"], "record_discovered_topics": False}, "/") == [
        "/clock", "/diagnostics", "/tf", "/vehicle/imu", "/vehicle/wheel_states", "/control/preview",
        "/control/steering_cmd", "/control/status", "/chassis/wheel_cmd"]
    # As the recorder resolves them: a graph-wide topic by its name or by its remapped name.
    for excluded in ("/tf", "tf", "/car1/tf"):
        assert recorder_leaves_out({"exclude_topics": [excluded]}, "/car1") == ["/car1/tf"]
    base = tmp_path / "base.yaml"
    base.write_text("/car1/recorder:\n  ros__parameters:\n    exclude_topics: [/rosout, /tf]\n")
    with caplog.at_level(logging.WARNING, logger="fdwev_tools.launch"):
        params = write_run_params(base, tmp_path / "run.yaml", "park", "cc", 30.0, False, tmp_path / "bag",
                                  namespace="/car1")
    assert all("start_reader" not in section["ros__parameters"] for section in params.values())
    assert ("the recorder's parameters leave out /car1/tf: the nodes of the first step do not wait for "
            "the recorder") in caplog.text
