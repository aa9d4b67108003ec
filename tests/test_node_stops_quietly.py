"""A stop is quiet: SIGINT or SIGTERM to a node busy publishing, a normal end of the graph and a
stop mid-run leave no traceback, FATAL or exception in any node's output.

Run as a script, this file is the busy node: ``python test_node_stops_quietly.py``.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fdwev_tools.launch import FORK_SERVER_LOG, GRAPH, GraphRun, run_graph

NOISE = ("Traceback", "FATAL", "Exception")
BUSY_PUBLISHES_PER_ANSWER = 2
NODE_LOGS = sorted(f"{spec.name}.log" for spec in GRAPH)


def run_busy_node() -> int:
    """A node that answers each of its own messages with the next one (as the lockstep graph
    does across nodes), with a burst of publishes each time: a signal nearly always lands while
    a callback publishes, or while answers are queued."""
    from rclpy.node import Node
    from std_msgs.msg import UInt64

    from fdwev_node.runtime import run_node

    class BusyNode(Node):
        def __init__(self) -> None:
            super().__init__("busy_publisher")
            self._pub = self.create_publisher(UInt64, "/test/busy", 100)
            self.create_subscription(UInt64, "/test/busy", self._answer, 100)
            self.create_timer(0.001, self._tick)
            self._announced = False

        def _tick(self) -> None:
            self._pub.publish(UInt64(data=0))

        def _answer(self, msg: UInt64) -> None:
            for _ in range(BUSY_PUBLISHES_PER_ANSWER):
                self._pub.publish(UInt64(data=msg.data + 1))
            if not self._announced:
                self._announced = True
                print("publishing", flush=True)

    return run_node(BusyNode, label="busy")


def _noise(text: str) -> list[str]:
    return [line for line in text.splitlines() if any(word in line for word in NOISE)]


@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM])
def test_signal_to_a_node_busy_publishing_stops_it_without_noise(stop_signal: signal.Signals) -> None:
    proc = subprocess.Popen([sys.executable, __file__], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "publishing"
        time.sleep(0.3)
        proc.send_signal(stop_signal)
        output, _ = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, output
    assert _noise(output) == [], output


def _node_log_noise(out: Path) -> dict[str, list[str]]:
    logs = sorted(out.glob("*.logs/*.log"))
    # one per node process, and the fork server's that started them
    assert sorted(log.name for log in logs if log.name != FORK_SERVER_LOG) == NODE_LOGS, logs
    assert any(log.name == FORK_SERVER_LOG for log in logs), logs
    return {log.name: noise for log in logs if (noise := _noise(log.read_text(errors="replace")))}


def test_a_normal_end_of_the_graph_leaves_quiet_node_logs(tmp_path: Path) -> None:
    result = run_graph("short", "cc", 30.0, tmp_path)
    assert result.exit_code == 0, result.message
    assert _node_log_noise(tmp_path) == {}


def test_a_stop_mid_run_leaves_quiet_node_logs(tmp_path: Path) -> None:
    run = GraphRun("short", "mpc", 30.0, tmp_path, realtime=True)
    try:
        deadline = time.monotonic() + 60.0
        while float(run.watcher.values.get("sim_time_s", 0.0)) < 1.0:
            assert run.poll() is None, "the run ended before it was stopped"
            assert time.monotonic() < deadline, "the run did not start"
    finally:
        run.stop()
    assert _node_log_noise(tmp_path) == {}


if __name__ == "__main__":
    sys.exit(run_busy_node())
