"""Test-session set-up: an isolated ROS domain, and fixtures for ROS graphs and node processes."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

# Before anything imports rclpy: one domain per test session (0-101 are safe on Linux), discovery
# on this host only. FDWEV_TEST_DOMAIN_ID lets CI choose explicitly.
os.environ["ROS_DOMAIN_ID"] = os.environ.get("FDWEV_TEST_DOMAIN_ID", str(10 + os.getpid() % 90))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("MPLBACKEND", "Agg")

from ros_harness import NodeProcess, RosGraph


@pytest.fixture
def ros_graph() -> Iterator[RosGraph]:
    """An rclpy context + executor for nodes created inside the test process."""
    graph = RosGraph()
    try:
        yield graph
    finally:
        graph.close()


@pytest.fixture
def node_process(tmp_path: Path) -> Iterator:
    """Start node subprocesses: ``node_process("fdwev_sim.sim_node", ["-p", "mode:=lockstep"])``.

    Every process started is stopped and reaped after the test, pass or fail; its output is
    printed when the test fails.
    """
    started: list[NodeProcess] = []

    def start(module: str, ros_args: list[str] | None = None, name: str | None = None) -> NodeProcess:
        proc = NodeProcess(module, ros_args or [], tmp_path, name)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop()
        print(f"----- output of {proc.name} -----\n{proc.output()[-4000:]}")
