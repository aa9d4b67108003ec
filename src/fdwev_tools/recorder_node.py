"""Recorder node: every topic of the graph into a rosbag2 bag in MCAP storage (rosbags).

Subscriptions are raw (the serialised CDR bytes go to the bag undecoded), to the topics listed in
``topics`` (by default every topic of the graph contract, :mod:`fdwev_common.graph_contract`;
relative names resolve in the recorder's namespace, like every node's) and, with
``record_discovered_topics``, to every other topic that appears on the graph
(discovery every ``discovery_period_s`` of wall time). Each subscription is created once the
topic has a publisher, with a QoS matching its publishers (transient local where they all are,
so the planner's latched outputs reach a recorder that started late); their offered QoS profiles
are stored in the bag so that a replay publishes with the same durability and reliability.

Limitation: a subscription's QoS is fixed when it is made; a publisher that appears later with
a weaker QoS (volatile on a latched topic, best effort on a reliable one) does not connect, which
the recorder logs as a warning.

Log times come from the node clock, i.e. sim time under ``use_sim_time`` (a ``/clock`` message is
logged at the time it carries), so a replay follows sim time.

Crash safety (see :mod:`fdwev_tools.bag_io`): the bag is written in splits of
``split_period_s`` of wall time, each closed split is complete and listed in ``metadata.yaml``
at once. Ctrl-C (SIGINT), SIGTERM or the end of the run close the bag with everything recorded;
a SIGKILL or crash loses at most the split that was open (``split_period_s``).

Messages recorded per topic are published on ``/diagnostics`` (status
``graph_contract.RECORDER_STATUS``) and logged as a summary when the bag is closed.
"""

from __future__ import annotations

import sys
import time
from datetime import datetime
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.validate_topic_name import validate_topic_name
from rosgraph_msgs.msg import Clock as ClockMsg

from fdwev_common import graph_contract as contract
from fdwev_node import topics
from fdwev_node.parameters import ParameterSet, ParamSpec
from fdwev_node.runtime import run_node
from fdwev_tools.bag_io import COMPRESSIONS, BagError, SplitBagWriter, TypeCatalogue
from fdwev_tools.graph_util import describe_qos, matching_qos, qos_to_bag

NODE_NAME = contract.RECORDER_NODE

#: The graph contract's topics that a node of the graph publishes (inputs from outside, such as a
#: goal, are recorded as discovered), and ROS's parameter events (parameter changes of the run).
RECORDED_TOPICS = [*(t.name for t in contract.TOPICS if t.publishers), contract.PARAMETER_EVENTS]


def _check_topic_names(names: Any) -> str | None:
    for name in names:
        try:
            validate_topic_name(name)
        except Exception as exc:  # rclpy's InvalidTopicNameException: the reason, then a caret line
            return f"invalid topic name {name!r}: {str(exc).splitlines()[0].rstrip(':')}"
    return None


PARAM_SPECS = (
    ParamSpec("bag_path", "", "bag folder to create (must not exist); empty: rosbag2_<date-time> "
              "in the working directory", read_only=True),
    ParamSpec("topics", RECORDED_TOPICS, "topics to record (relative names resolve in the recorder's "
              "namespace)", read_only=True, check=_check_topic_names),
    ParamSpec("record_discovered_topics", True, "also record every other topic found on the graph "
              "(in the recorder's namespace, when it has one)",
              read_only=True),
    ParamSpec("exclude_topics", [contract.ROSOUT], "topics never recorded (log output is in the process "
              "logs)", read_only=True, check=_check_topic_names),
    ParamSpec("discovery_period_s", 0.2, "wall-clock period of graph discovery [s]", 0.02, 10.0),
    ParamSpec("split_period_s", 1.0, "wall-clock length of a bag split: at most this much is lost "
              "if the recorder is killed abruptly (SIGKILL) [s]", 0.1, 3600.0),
    ParamSpec("queue_depth", 1000, "subscription queue depth (messages buffered per topic while "
              "the recorder is busy)", 1, 100000, read_only=True),
    ParamSpec("compression", "none", "MCAP chunk compression", choices=COMPRESSIONS, read_only=True),
    ParamSpec("diagnostics_period_s", 1.0, "wall-clock period of the /diagnostics report [s]",
              0.05, 60.0),
    ParamSpec("start_gate_wait_s", 30.0, "wall time, from the first odometry publisher on, "
              "during which the subscription to it (the lockstep sim's start gate) waits for every "
              "other listed topic to be recorded [s]", 0.0, 600.0, read_only=True),
)


class RecorderNode(Node):
    """Records the graph's topics to a split MCAP bag; closes it in :meth:`close_bag`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = ParameterSet(self, PARAM_SPECS, self._on_params)
        bag_path = self.params["bag_path"] or datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        self.writer = SplitBagWriter(bag_path, compression=self.params["compression"])
        self.writer.open()  # raises BagError if the folder exists
        self.types = TypeCatalogue()
        self._wanted = list(dict.fromkeys(self.resolve_topic_name(t) for t in self.params["topics"]))
        self._excluded = {self.resolve_topic_name(t) for t in self.params["exclude_topics"]}
        #: The lockstep sim starts stepping once odometry has all its subscribers. The recorder
        #: subscribes to it only after every other listed topic (or after ``start_gate_wait_s``), so
        #: that the first step of every lockstep topic is recorded: in one discovery pass the sim's
        #: other topics or another node's may not be visible yet.
        self._gate_topic = self.resolve_topic_name(contract.START_GATE.name)
        self._subscribed: dict[str, Any] = {}
        self._skipped: dict[str, str] = {}
        self._qos_warned: set[str] = set()
        #: Publishers per subscribed topic when they were last compared with its subscription.
        self._publisher_counts: dict[str, int] = {}
        self._latest_clock_ns = 0
        # The node clock's handle, read once per message: rclpy's Clock.now() builds a Time each call.
        self._clock_handle = self.get_clock().handle
        self._ros_clock = self.get_clock().clock_type == ClockType.ROS_TIME
        self._closed = False
        # Wall-clock timers: discovery, splits and reports must run before /clock exists too.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timers = [
            self.create_timer(self.params["discovery_period_s"], self._discover, clock=steady),
            self.create_timer(self.params["split_period_s"], self._rotate, clock=steady),
            self.create_timer(self.params["diagnostics_period_s"], self._report, clock=steady),
        ]
        self._diagnostics = topics.publisher(self, contract.DIAGNOSTICS)
        self._started = time.monotonic()
        self._gate_seen_at: float | None = None
        self.get_logger().info(f"recording to {self.writer.path} (split every "
                               f"{self.params['split_period_s']:g} s)")
        self._discover()

    # -- parameters -----------------------------------------------------------------------
    def _on_params(self, changes: dict[str, Any]) -> str | None:
        periods = {"discovery_period_s": 0, "split_period_s": 1, "diagnostics_period_s": 2}
        for name, value in changes.items():
            if name in periods:
                timer = self._timers[periods[name]]
                timer.timer_period_ns = int(value * 1e9)
                timer.reset()
        return None

    # -- discovery ------------------------------------------------------------------------
    def _discover(self) -> None:
        if self._closed:
            return
        graph = dict(self.get_topic_names_and_types())
        candidates = [t for t in self._wanted if t in graph]
        if self.params["record_discovered_topics"]:
            candidates += sorted(t for t in graph if t not in self._wanted and self._in_namespace(t))
        candidates.sort(key=lambda t: t == self._gate_topic)  # stable: the gate topic last
        pending = [t for t in self._wanted if t != self._gate_topic and t not in self._subscribed
                   and t not in self._excluded and t not in self._skipped]
        if self._gate_seen_at is None and self._gate_topic in graph:
            # The wait counts from the sim's appearance: other nodes may take long to come up (a
            # cold numba compile of a fresh clone) before the recorder's own start matters.
            self._gate_seen_at = time.monotonic()
        waited = 0.0 if self._gate_seen_at is None else time.monotonic() - self._gate_seen_at
        hold_gate = bool(pending) and waited < self.params["start_gate_wait_s"]
        for topic in candidates:
            if topic == self._gate_topic and topic not in self._subscribed:
                if hold_gate:
                    continue
                if pending:
                    self.get_logger().warning(
                        f"subscribing to {topic} (the sim's start gate) after "
                        f"{self.params['start_gate_wait_s']:g} s without {', '.join(pending)}: not "
                        "published yet, their first messages may be missing")
            if topic in self._subscribed:
                self._check_late_publishers(topic)
            elif topic not in self._excluded and topic not in self._skipped:
                self._subscribe(topic, graph[topic])

    def _in_namespace(self, topic: str) -> bool:
        """A discovered topic of this recorder's graph: in its namespace (a namespaced graph
        shares the domain with others, whose topics are theirs); in the root namespace, all."""
        namespace = self.get_namespace().rstrip("/")
        return not namespace or topic.startswith(namespace + "/")

    def _check_late_publishers(self, topic: str) -> None:
        """Warn (once per topic) when a publisher that appeared later offers a weaker QoS than the
        subscription was made for: DDS does not connect them, so its messages are not recorded."""
        if topic in self._qos_warned:
            return
        # Only when the count changed: the endpoint infos cost more than the rest of a pass.
        count = self.count_publishers(topic)
        if count == self._publisher_counts.get(topic):
            return
        self._publisher_counts[topic] = count
        qos = self._subscribed[topic].qos_profile
        weaker = [
            p for p in self.get_publishers_info_by_topic(topic)
            if (qos.reliability == ReliabilityPolicy.RELIABLE
                and p.qos_profile.reliability != ReliabilityPolicy.RELIABLE)
            or (qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
                and p.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL)
        ]
        if weaker:
            self._qos_warned.add(topic)
            names = ", ".join(sorted({f"{p.node_namespace.rstrip('/')}/{p.node_name}" for p in weaker}))
            self.get_logger().warning(
                f"{topic}: publisher(s) {names} appeared later with a QoS weaker than the recorder's "
                f"subscription ({describe_qos(qos)}); their messages are not recorded")

    def _subscribe(self, topic: str, types: list[str]) -> None:
        if len(types) != 1:
            self._skip(topic, f"published with several types {types}")
            return
        msgtype = types[0]
        publishers = [p for p in self.get_publishers_info_by_topic(topic) if p.topic_type == msgtype]
        if not publishers:
            return  # only subscribers so far: wait for a publisher to learn its QoS
        try:
            cls = topics.message_class(msgtype)
            msgdef, rihs01 = self.types.definition(msgtype)
        except LookupError as err:
            self._skip(topic, str(err))
            return
        conn = self.writer.add_connection(
            topic, msgtype, msgdef, rihs01, [qos_to_bag(p.qos_profile) for p in publishers]
        )
        qos = matching_qos(publishers, self.params["queue_depth"])
        if topic == self.resolve_topic_name(contract.CLOCK.name):  # remapped in a namespaced graph
            callback = self._clock_callback(conn)
        else:
            def callback(data: bytes, conn: Any = conn) -> None:
                self._write(conn, data, self._log_time_ns())
        self._subscribed[topic] = self.create_subscription(cls, topic, callback, qos, raw=True)
        self._publisher_counts[topic] = len(publishers)
        self.get_logger().info(
            f"recording {topic} [{msgtype}] ({qos.reliability.name.lower()}, "
            f"{qos.durability.name.lower()})"
        )

    def _skip(self, topic: str, reason: str) -> None:
        self._skipped[topic] = reason
        self.get_logger().warning(f"not recording {topic}: {reason}")

    # -- writing --------------------------------------------------------------------------
    def _clock_callback(self, conn: Any) -> Any:
        def on_clock(data: bytes) -> None:
            stamp = deserialize_message(data, ClockMsg).clock
            self._latest_clock_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
            self._write(conn, data, self._latest_clock_ns)

        return on_clock

    def _log_time_ns(self) -> int:
        """Receive time on the node clock; never behind the latest /clock seen (the time source's
        own /clock subscription may be served after this node's in the same executor pass)."""
        with self._clock_handle:
            now = self._clock_handle.get_now().nanoseconds
        if self._ros_clock and self._latest_clock_ns > now:
            return self._latest_clock_ns
        return now

    def _write(self, conn: Any, data: bytes, log_time_ns: int) -> None:
        if not self._closed:
            self.writer.write(conn, log_time_ns, data)

    def _rotate(self) -> None:
        if not self._closed:
            self.writer.rotate()

    # -- reports --------------------------------------------------------------------------
    def _status(self) -> DiagnosticStatus:
        counts = self.writer.topic_counts()
        values = [
            KeyValue(key="bag_path", value=str(self.writer.path)),
            KeyValue(key="messages_total", value=str(self.writer.message_count)),
            KeyValue(key="closed_splits", value=str(self.writer.closed_splits)),
            KeyValue(key="messages_in_closed_splits", value=str(self.writer.closed_message_count)),
            KeyValue(key="topics_recorded", value=str(len(self._subscribed))),
            *(KeyValue(key=topic, value=str(n)) for topic, n in sorted(counts.items())),
            *(KeyValue(key=f"skipped {topic}", value=reason) for topic, reason in self._skipped.items()),
        ]
        return DiagnosticStatus(
            level=DiagnosticStatus.OK if not self._skipped else DiagnosticStatus.WARN,
            name=contract.RECORDER_STATUS,
            message=f"{self.writer.message_count} messages on {len(self._subscribed)} topics",
            hardware_id=NODE_NAME,
            values=values,
        )

    def _report(self) -> None:
        if self._closed:
            return
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self._status()]
        self._diagnostics.publish(msg)

    def summary(self) -> str:
        counts = self.writer.topic_counts()
        lines = [f"bag {self.writer.path}: {self.writer.message_count} messages on {len(counts)} "
                 f"topics, {self.writer.closed_splits} split(s), "
                 f"{time.monotonic() - self._started:.1f} s wall"]
        lines += [f"  {topic}: {n}" for topic, n in sorted(counts.items())]
        lines += [f"  not recorded {topic}: {reason}" for topic, reason in sorted(self._skipped.items())]
        return "\n".join(lines)

    # -- shutdown -------------------------------------------------------------------------
    def close_bag(self) -> None:
        """Close the bag (last split, final metadata.yaml) and log the summary. Idempotent."""
        if self._closed:
            return
        self._closed = True
        # The bag first: closing it must not depend on the rclpy teardown below succeeding.
        self.writer.close()
        for sub in self._subscribed.values():
            self.destroy_subscription(sub)
        summary = self.summary()
        if self.context.ok():
            self.get_logger().info(summary)
        else:  # the context was shut down under the node (in-process use): /rosout is gone
            print(f"[recorder] {summary}", file=sys.stderr, flush=True)

    def destroy_node(self) -> None:
        self.close_bag()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """``fdwev-recorder --ros-args -p bag_path:=DIR``; exit 0 after a clean close, 2 on a bad bag path."""
    # run_node's signal handling only ends the spin loop: a Ctrl-C, or a second one while the bag
    # is closed, never interrupts a bag operation half-way.
    return run_node(RecorderNode, args, label="recorder", more_configuration_errors=(BagError,))


if __name__ == "__main__":
    sys.exit(main())
