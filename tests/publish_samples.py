"""Publish one sample of every fdwev_msgs type on /sample/<Type> until stopped (test helper)."""

from __future__ import annotations

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from msg_samples import MESSAGE_TYPES, message_class, sample_message


def main() -> None:
    rclpy.init()
    node = Node("sample_publisher")
    qos = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    publishers = [
        (
            node.create_publisher(message_class(name), f"/sample/{name}", qos),
            sample_message(message_class(name)),
        )
        for name in MESSAGE_TYPES
    ]
    for publisher, msg in publishers:
        publisher.publish(msg)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
