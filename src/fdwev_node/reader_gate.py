"""Start gates on named readers: a node waits until the nodes it names read its topics.

A reader is known to a publisher's process when discovery there has seen it, and only then does
the publisher send it anything: a subscription made in another process exists at once on its own
side, but a publisher's process that is busy (starting, or on a loaded machine) may see it late,
and what it publishes before then does not reach it. So whether a named node reads a topic is
asked on the publisher's side, from the publisher's own graph and match counts.

The lockstep sim waits this way for the nodes that must see its first step (``start_nodes`` on
odometry, the launcher's run watcher on ``/diagnostics``); every node that publishes per step
waits for its ``start_reader`` (the recorder, when the launcher records) on each stream topic it
publishes (:func:`stream_publishers`) before it subscribes to odometry (the preview, the tracker,
the chassis: the sim's first step waits for that subscription) or steps (the sim), so the bag
holds every topic from the first step (docs/ARCHITECTURE.md, "Lockstep protocol").
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Sequence
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSCompatibility, QoSProfile, qos_check_compatible

from fdwev_common import graph_contract as contract
from fdwev_node.parameters import ParamSpec

#: The sim's own start gates (``start_nodes``, ``start_status_reader``): a named reader that
#: discovery lists but that is still unmatched after this wall time is waited for no longer, as
#: long as the publisher has as many matches as named readers (a reader of another type version
#: is listed and never matched).
START_MATCH_GRACE_S = 2.0
#: Period of the check of a node that holds its odometry subscription for its start reader [s].
HOLD_CHECK_PERIOD_S = 0.02


def is_node_name(name: Any) -> bool:
    """A ROS node name without a namespace (letters, digits, underscores; not a digit first)."""
    return isinstance(name, str) and bool(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name))


def _start_reader_problem(value: Any) -> str | None:
    if value and not is_node_name(value):
        return f"start_reader needs a node name without a namespace ('' for none), got {value!r}"
    return None


#: The start reader's parameters, the same for every node that publishes per step.
START_READER_SPECS = (
    ParamSpec("start_reader", "", "a node (in this node's namespace; the launcher names the recorder "
              "when it records) that must read every stream topic this node publishes before this "
              "node takes part in the first step ('': none)", read_only=True,
              check=_start_reader_problem),
    ParamSpec("start_reader_wait_s", 30.0, "wall time this node waits for its start_reader before it "
              "takes part in the first step without it, with a warning", 0.0, 600.0, read_only=True,
              unit="s"),
)


def stream_publishers(node: Node, node_name: str) -> list[Publisher]:
    """``node``'s publishers of the contract's stream topics that ``node_name`` publishes."""
    names = {node.resolve_topic_name(t.name) for t in contract.TOPICS
             if t.qos is contract.QosClass.STREAM and node_name in t.publishers}
    return [p for p in node.publishers if p.topic_name in names]


class ReaderGate:
    """Open once every named node (in ``node``'s namespace) subscribes to the topic of every one
    of ``publishers`` and each publisher has as many matches as it has readers it can serve in
    that namespace.

    Graph entries and match counts both: a reader known to discovery may not be matched yet,
    and would miss the first sample; the match count alone counts other readers too. A reader
    whose QoS the publisher cannot serve (``qos_check_compatible``) is never matched and not
    counted; a named one is named in :attr:`incompatible`. Readers of other namespaces (another
    graph's) are not counted either. A listed reader that is never matched for another reason
    (another version of the message type) holds the gate; with ``grace_s`` it is waited for no
    longer that long after every named one is listed, as long as the publisher has as many
    matches as named readers.
    """

    def __init__(self, node: Node, publishers: Sequence[Publisher], names: Sequence[str],
                 grace_s: float | None = None) -> None:
        self._node = node
        self.publishers = tuple(publishers)
        self.names = tuple(names)
        self._grace_s = grace_s
        self._listed_at: float | None = None
        self._offered: dict[str, QoSProfile] = {}
        #: Named readers on a topic whose QoS its publisher cannot serve, e.g. ``recorder on /tf``.
        self.incompatible: list[str] = []

    def is_open(self, now: float) -> bool:
        if not self.names:
            return True
        namespace = self._node.get_namespace()
        counts = []
        incompatible = []
        for publisher in self.publishers:
            readers = self._node.get_subscriptions_info_by_topic(publisher.topic_name)
            ours = [r for r in readers if r.node_namespace == namespace and r.node_name in self.names]
            if {r.node_name for r in ours} != set(self.names):
                self._listed_at = None
                return False
            offered = self._offered_qos(publisher)
            served = [r for r in readers if r.node_namespace == namespace and _can_serve(offered, r)]
            incompatible += [f"{r.node_name} on {publisher.topic_name}" for r in ours
                             if not _can_serve(offered, r)]
            counts.append((publisher.get_subscription_count(), len(served), len(ours)))
        self.incompatible = incompatible
        if self._listed_at is None:
            self._listed_at = now
        if all(matched >= served for matched, served, _ in counts):
            return True
        return (self._grace_s is not None and now - self._listed_at > self._grace_s
                and all(matched >= ours for matched, _, ours in counts))

    def _offered_qos(self, publisher: Publisher) -> QoSProfile | None:
        """The publisher's QoS as discovery reports it (its own profile spells the defaults
        otherwise: a zero deadline where discovery says infinite, which no check takes as equal)."""
        topic = publisher.topic_name
        if topic not in self._offered:
            for endpoint in self._node.get_publishers_info_by_topic(topic):
                if (endpoint.node_name == self._node.get_name()
                        and endpoint.node_namespace == self._node.get_namespace()):
                    self._offered[topic] = endpoint.qos_profile
        return self._offered.get(topic)

    def missing(self) -> list[str]:
        """The named readers each topic has not yet, e.g. ``['tracker on /vehicle/odom']``."""
        missing = []
        for publisher in self.publishers:
            present = {r.node_name for r in self._node.get_subscriptions_info_by_topic(publisher.topic_name)
                       if r.node_namespace == self._node.get_namespace()}
            absent = [n for n in self.names if n not in present]
            if absent:
                missing.append(f"{', '.join(absent)} on {publisher.topic_name}")
        return missing

    def shortfall(self) -> str:
        """What the gate still waits for: the named readers missing, else their matches."""
        return "; ".join(self.missing()) or f"{self.description()} matched"

    def description(self) -> str:
        topics = ", ".join(p.topic_name for p in self.publishers)
        return f"{', '.join(self.names)} on {topics}" if self.names else ""


def _can_serve(offered: QoSProfile | None, reader: Any) -> bool:
    if offered is None:  # not in the node's own graph yet: no reason to leave the reader out
        return True
    compatibility, _reason = qos_check_compatible(offered, reader.qos_profile)
    return compatibility != QoSCompatibility.ERROR  # pybind11 enum values: equal, not identical


class StartReaderWait:
    """The node's ``start_reader`` on every stream topic it publishes (:class:`ReaderGate`; the
    publishers the node has made so far), waited for ``start_reader_wait_s`` from the first
    :meth:`passed` at most. The node's :class:`~fdwev_node.parameters.ParameterSet` has declared
    :data:`START_READER_SPECS`; ``action`` names what the node does once past (for the warning
    when the wait ran out, e.g. ``"starting"``)."""

    def __init__(self, node: Node, node_name: str, action: str) -> None:
        reader = node.get_parameter("start_reader").value
        self._node = node
        self.gate = ReaderGate(node, stream_publishers(node, node_name), [reader] if reader else [])
        self._wait_s = node.get_parameter("start_reader_wait_s").value
        self._action = action
        self._since: float | None = None
        #: Past the wait: the reader reads every topic, or the wait ran out, or there is no reader.
        self.done = not reader

    def passed(self, now: float) -> bool:
        """Whether the node may go on; warns once of a start reader it cannot serve or of a wait
        that ran out."""
        if self.done:
            return True
        # From the first look: a node may take long to construct (the tracker builds its
        # controllers) before anything looks.
        self._since = now if self._since is None else self._since
        if self.gate.is_open(now):
            if self.gate.incompatible:
                self._node.get_logger().warning(
                    f"{'; '.join(self.gate.incompatible)}: a QoS this node's publisher cannot serve; "
                    "it gets none of its messages")
        elif now - self._since > self._wait_s:
            self._node.get_logger().warning(
                f"{self._action} after start_reader_wait_s ({self._wait_s:g} s) without "
                f"{self.gate.shortfall()}: their first messages may be missing")
        else:
            return False
        self.done = True
        return True


def subscribe_once_read(node: Node, node_name: str, subscribe: Callable[[], Any]) -> None:
    """Call ``subscribe`` (the node's odometry subscription) once the node is past its
    :class:`StartReaderWait`: at once without a start reader, else from a timer."""
    wait = StartReaderWait(node, node_name, "taking part in the first step")
    if wait.done:
        subscribe()
        return
    timer: Any = None

    def check() -> None:
        if wait.passed(time.monotonic()):
            node.destroy_timer(timer)
            subscribe()

    # Wall time: the node's clock may be sim time, which does not run before the first step.
    timer = node.create_timer(HOLD_CHECK_PERIOD_S, check, clock=Clock(clock_type=ClockType.STEADY_TIME))
