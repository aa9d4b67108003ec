"""The graph contract (:mod:`fdwev_common.graph_contract`) resolved for rclpy: message classes,
the QoS profile of each QoS class, and the publishers and subscriptions nodes create from it."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from fdwev_common.graph_contract import QosClass, Topic

#: Sensor, command and status topics: reliable (the lockstep must not lose a step), depth 10.
STREAM_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)

#: The planner's outputs: reliable and transient local, so a late joiner gets the last plan.
LATCHED_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

QOS_PROFILES: dict[QosClass, QoSProfile] = {QosClass.STREAM: STREAM_QOS, QosClass.LATCHED: LATCHED_QOS}


def message_class(msgtype: str) -> type:
    """The Python class of ``pkg/msg/Name`` (imports ``pkg.msg``); LookupError says what is missing."""
    parts = msgtype.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise LookupError(f"{msgtype!r} is not a message type name (pkg/msg/Name)")
    pkg, _, name = parts
    try:
        module = importlib.import_module(f"{pkg}.msg")
    except ImportError as err:
        raise LookupError(f"{msgtype}: the Python package '{pkg}' is not installed ({err})") from err
    try:
        return getattr(module, name)
    except AttributeError:
        raise LookupError(f"{msgtype}: package '{pkg}' has no message '{name}'") from None


def publisher(node: Node, topic: Topic) -> Publisher:
    """``node``'s publisher of ``topic`` (its name resolved in the node's namespace)."""
    return node.create_publisher(message_class(topic.type), topic.name, QOS_PROFILES[topic.qos])


def subscription(
    node: Node, topic: Topic, callback: Callable[[Any], None], raw: bool = False
) -> Subscription:
    """``node``'s subscription to ``topic`` (its name resolved in the node's namespace);
    ``raw``: the callback gets the serialised CDR bytes, undecoded."""
    return node.create_subscription(
        message_class(topic.type), topic.name, callback, QOS_PROFILES[topic.qos], raw=raw
    )
