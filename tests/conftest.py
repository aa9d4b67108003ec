"""Test-session set-up: an isolated ROS domain, and fixtures for ROS graphs and node processes."""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import pytest

#: Domain ids a test session may claim (0-101 are safe on Linux; 0 is everyone's default).
TEST_DOMAIN_IDS = range(10, 100)


def _claim_domain_id() -> str:
    """A domain id no other test session on this host holds: an exclusive lock on one file per
    id, kept for the life of the process (the OS drops it when the session ends, however)."""
    start = os.getpid() % len(TEST_DOMAIN_IDS)
    for k in range(len(TEST_DOMAIN_IDS)):
        domain = TEST_DOMAIN_IDS[(start + k) % len(TEST_DOMAIN_IDS)]
        try:
            handle = open(Path(tempfile.gettempdir()) / f"fdwev-test-domain-{domain}.lock", "a")  # noqa: SIM115
        except OSError:  # e.g. another user's lock file
            continue
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _DOMAIN_LOCKS.append(handle)
        return str(domain)
    raise RuntimeError(f"every test domain id {TEST_DOMAIN_IDS.start}-{TEST_DOMAIN_IDS.stop - 1} is held")


_DOMAIN_LOCKS: list[IO[str]] = []
# Before anything imports rclpy: one domain per test session, discovery on this host only.
# FDWEV_TEST_DOMAIN_ID lets CI choose explicitly.
os.environ["ROS_DOMAIN_ID"] = os.environ.get("FDWEV_TEST_DOMAIN_ID") or _claim_domain_id()
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("MPLBACKEND", "Agg")

from ros_harness import NodeProcess, RosGraph  # noqa: E402 - after the domain is set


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
