"""Foreign bad data on every input topic of the graph: one message with every number NaN, stamped
at the current step, from a node outside the graph, mid-run. The receiving node refuses it and
the run goes on to its goal without contact."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from fault_cases import SHORT

from fdwev_common import graph_contract as contract
from fdwev_msgs_py.conversions import ns_to_stamp
from fdwev_node import topics
from fdwev_tools.launch import GraphRun

pytestmark = pytest.mark.ros

#: Sim time at which the bad message comes [s]: under way, before the first obstacle.
BAD_AT_SIM_S = 1.0
#: A run of the short scenario takes seconds; a stuck one is a failure, not a wait.
WALL_TIMEOUT_S = 40.0
#: Every topic some node of the graph subscribes to (the clock is the sim's own time base).
INPUT_TOPICS = [t for t in contract.TOPICS if t.subscribers and t is not contract.CLOCK
                and t is not contract.DIAGNOSTICS]
#: Inputs whose refusal still needs another stream's work (topic name -> reason); none since
#: the safety stream's tracker keeps its last valid trajectory.
NEEDS_SAFETY: dict[str, str] = {}


def _readers(topic: contract.Topic) -> set[str]:
    """The nodes that read ``topic`` during a run without replans (the planner reads odometry
    only on a replan request)."""
    readers = set(topic.subscribers)
    return readers - {contract.PLANNER_NODE} if topic is contract.ODOM else readers


def nan_message(cls: type, stamp_ns: int) -> Any:
    """A message of ``cls`` with every floating-point field NaN (arrays too, 4 long when
    unbounded) and every header stamped ``stamp_ns``."""
    msg = cls()
    for name, kind in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if kind in ("double", "float"):
            setattr(msg, name, math.nan)
        elif kind.startswith("sequence<double") or kind.startswith("sequence<float"):
            setattr(msg, name, [math.nan] * 4)
        elif kind.startswith(("double[", "float[")):
            setattr(msg, name, np.full(len(value), math.nan))
        elif kind == "std_msgs/Header":
            value.stamp = ns_to_stamp(stamp_ns)
        elif "/" in kind and not kind.startswith("sequence<"):
            setattr(msg, name, _nan_nested(value, stamp_ns))
    return msg


def _nan_nested(value: Any, stamp_ns: int) -> Any:
    if type(value).__name__ in ("Time", "Duration"):
        return value
    return nan_message(type(value), stamp_ns)


def _params(topic: contract.Topic) -> Any:
    reason = NEEDS_SAFETY.get(topic.name)
    marks = [] if reason is None else [pytest.mark.xfail(strict=True, reason=reason)]
    return pytest.param(topic, id=topic.name.replace("/", "."), marks=marks)


def _run_with_one_message(
    tmp_path: Path, topic: contract.Topic, message: Callable[[int], Any],
    statuses: list[Any] | None = None,
) -> tuple[Any, GraphRun]:
    """A lockstep run of the short scenario that gets ``message(stamp_ns)`` once on ``topic``,
    from a node outside the graph, at BAD_AT_SIM_S: its result and the run. ``statuses``
    collects every status on /diagnostics."""
    run = GraphRun(SHORT, "cc", 30.0, tmp_path, single_process=True, record=False, quiet=True,
                   wall_timeout_s=WALL_TIMEOUT_S)
    if statuses is not None:
        run.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name,
                                     lambda msg: statuses.extend(msg.status), 100)
    publisher = None  # from the start on: a publisher on a lockstep topic before it is another graph
    sent = False
    result = None
    try:
        while (result := run.poll()) is None:
            values = run.watcher.values
            if publisher is None and run.watcher.state == "running":
                publisher = topics.publisher(run.node, topic)
            matched = publisher is not None and publisher.get_subscription_count() >= len(_readers(topic))
            if not sent and matched and float(values.get("sim_time_s", "0")) >= BAD_AT_SIM_S:
                publisher.publish(message(round(float(values["sim_time_s"]) * 1e9)))
                sent = True
    finally:
        run.stop(finished=result is not None)
    assert sent
    return result, run


@pytest.mark.parametrize("topic", [_params(t) for t in INPUT_TOPICS])
def test_one_foreign_nan_message_on_an_input_topic_leaves_the_run_safe(
    topic: contract.Topic, tmp_path: Path
) -> None:
    result, _ = _run_with_one_message(
        tmp_path, topic, lambda stamp_ns: nan_message(topics.message_class(topic.type), stamp_ns)
    )
    # Safe: at the goal, without contact; a node that counted the refused message makes the
    # outcome goal_reached_degraded (exit 4), which is as safe.
    assert result.state in ("goal_reached", "goal_reached_degraded"), result.message
    assert result.values["contacts"] == "0"


@pytest.mark.parametrize("garbage", [b"\x00\x07\x00\x00" + bytes(64), b"\x00\x01\x00\x00" + bytes(6),
                                     b"\x00\x01\x00\x00\xff\xff\xff\xff" + bytes(600)],
                         ids=["xcdr2", "truncated", "negative_stamp"])
def test_undecodable_odometry_bytes_are_dropped_and_counted_never_stopping_a_node(
    garbage: bytes, tmp_path: Path
) -> None:
    """Bytes on vehicle/odom that are no plain-CDR Odometry (another encoding, cut short, a stamp
    before 1970) reach the raw readers' decoder: each reader drops and counts them, and the run
    goes on to its goal, the chassis' count making it goal_reached_degraded."""
    # rclpy publishes bytes as the serialised message.
    result, run = _run_with_one_message(tmp_path, contract.ODOM, lambda _stamp_ns: garbage)
    assert result.state == "goal_reached_degraded", result.message
    assert run.watcher.faults.get("chassis.rejected_odometry") == 1, run.watcher.faults
    assert run.watcher.faults.get("tracker.rejected_inputs") == 1, run.watcher.faults
    assert result.values["contacts"] == "0"


#: The per-step inputs read raw through fdwev_node.cdr.CdrDecoder, with the fault counter
#: (graph-wide name, fdwev_common.run_outcome.FAULT_COUNTERS) that counts their undecodable bytes; the
#: tracker also reports an undecodable PreviewState as an ERROR input fault on its status.
RAW_INPUTS = {
    contract.WHEEL_STATES.name: (contract.WHEEL_STATES, "chassis.rejected_wheel_states"),
    contract.STEERING_CMD.name: (contract.STEERING_CMD, "chassis.rejected_commands"),
    contract.WHEEL_CMD.name: (contract.WHEEL_CMD, "sim.rejected_commands"),
    contract.PREVIEW.name: (contract.PREVIEW, "tracker.rejected_inputs"),
}


@pytest.mark.parametrize("garbage", [b"\x00\x07\x00\x00" + bytes(64), b"\x00\x01\x00\x00" + bytes(6)],
                         ids=["xcdr2", "truncated"])
@pytest.mark.parametrize("topic_name", list(RAW_INPUTS))
def test_undecodable_bytes_on_a_raw_lockstep_input_are_dropped_and_counted(
    topic_name: str, garbage: bytes, tmp_path: Path
) -> None:
    """Bytes that are no plain-CDR message on wheel states, steering or wheel commands or the
    preview: the reader drops them (the step's re-send brings its own message) and counts them,
    and the run goes on to its goal without contact."""
    topic, counter = RAW_INPUTS[topic_name]
    statuses: list[Any] = []
    result, run = _run_with_one_message(tmp_path, topic, lambda _stamp_ns: garbage, statuses)
    assert result.values["contacts"] == "0"
    assert result.state == "goal_reached_degraded", result.message
    assert run.watcher.faults.get(counter) == 1, run.watcher.faults
    if topic is contract.PREVIEW:
        faults = [s for s in statuses if s.name == contract.TRACKER_STATUS
                  and s.level == DiagnosticStatus.ERROR and "undecodable preview state" in s.message]
        assert len(faults) == 1, [s.message for s in statuses if s.name == contract.TRACKER_STATUS]
