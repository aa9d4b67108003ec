"""A node that refuses its configuration in its constructor leaves the graph at once, also in a
process that ends without the interpreter's finalization (as the fork server's node processes
do): run_node collects the half-built node, whose DDS participant goes with it."""

from __future__ import annotations

import subprocess
import sys
import time

from ros_harness import RosGraph

_REFUSING_NODE = """
import os, sys, time
from rclpy.node import Node
from fdwev_node.runtime import run_node

class Refusing(Node):
    def __init__(self):
        super().__init__("refusing_probe")
        self.create_timer(1.0, self._tick)  # a cycle, as every node has: node, timer, bound method
        time.sleep(float(sys.argv[1]))  # long enough for the test to see it in the graph
        raise ValueError("refused on purpose")

    def _tick(self):
        pass

status = run_node(Refusing, label="refusing_probe")
sys.stdout.flush()
os._exit(status)
"""


def test_a_node_refused_in_its_constructor_is_gone_from_the_graph_when_its_process_ends(
    ros_graph: RosGraph,
) -> None:
    watcher = ros_graph.node("refusal_watcher")

    def listed() -> bool:
        return "refusing_probe" in watcher.get_node_names()

    proc = subprocess.Popen([sys.executable, "-c", _REFUSING_NODE, "3.0"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        ros_graph.spin_until(listed, timeout_s=30.0, what="the refusing node in the graph")
        out, _ = proc.communicate(timeout=30.0)
    finally:
        proc.kill()
    assert proc.returncode == 2 and "refusing_probe: refused on purpose" in out, out
    ended = time.monotonic()
    ros_graph.spin_until(lambda: not listed(), timeout_s=10.0, what="the refused node to leave")
    assert time.monotonic() - ended < 5.0  # a participant left behind stays for its 20 s lease
