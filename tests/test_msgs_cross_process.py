"""Every fdwev_msgs type published in one process arrives, field for field, in another."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from msg_samples import MESSAGE_TYPES, as_plain, message_class, sample_message


def test_every_custom_type_crosses_processes_field_for_field(ros_graph, tmp_path: Path) -> None:
    assert len(MESSAGE_TYPES) >= 9
    publisher = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("publish_samples.py"))],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
    )
    try:
        node = ros_graph.node("sample_listener")
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        received: dict[str, object] = {}
        for name in MESSAGE_TYPES:
            node.create_subscription(
                message_class(name), f"/sample/{name}",
                lambda msg, name=name: received.setdefault(name, msg), qos,
            )
        ros_graph.spin_until(lambda: len(received) == len(MESSAGE_TYPES), 30.0,
                             f"all of {MESSAGE_TYPES}, got {sorted(received)}")
        for name in MESSAGE_TYPES:
            assert type(received[name]).__module__.startswith("fdwev_msgs.msg")
            assert as_plain(received[name]) == as_plain(sample_message(message_class(name))), name
        # The graph knows them under their ROS 2 type names.
        types = dict(node.get_topic_names_and_types())
        assert types["/sample/WheelCommand"] == ["fdwev_msgs/msg/WheelCommand"]
    finally:
        publisher.terminate()
        publisher.wait(timeout=10)
