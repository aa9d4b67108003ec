"""Two graphs in one domain: the second refuses to start (exit 2), naming the domain and the other
node; ``--domain auto`` picks a domain no live participant on this host uses, and prints it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fault_cases import SHORT, composed_run

from fdwev_tools.launch import ForeignGraphError
from fdwev_tools.ros_domain import claim_free_domain, other_participant_ports

pytestmark = pytest.mark.ros

DOMAIN = int(os.environ["ROS_DOMAIN_ID"])
#: Another process publishing odometry, as a tool or another robot's driver would.
ODOMETRY_IMPOSTOR = (
    "import rclpy, time; from nav_msgs.msg import Odometry; rclpy.init(); "
    "node = rclpy.create_node('impostor'); node.create_publisher(Odometry, '/vehicle/odom', 10); "
    "time.sleep(60)"
)
#: A process with one live participant (in the domain of its environment).
BUSY_PARTICIPANT = "import rclpy, time; rclpy.init(); node = rclpy.create_node('busy'); time.sleep(60)"


def _foreign_sim(node_process, ros_graph):
    """Another graph's sim, waiting for its start nodes (it never steps), once discovery has it."""
    sim = node_process("fdwev_sim.sim_node", ["-p", f"scenario:={SHORT}"], name="foreign_sim")
    probe = ros_graph.node("probe")
    ros_graph.spin_until(lambda: ("sim", "/") in probe.get_node_names_and_namespaces(), 30.0, "foreign sim")
    return sim


def _refusal(tmp_path: Path) -> str:
    """Why a composed run of the short scenario did not start: refused before its nodes start,
    or (discovery slower than the launcher listens, on a loaded machine) on the second publisher
    of a lockstep topic before the first step."""
    try:
        result = composed_run(SHORT, tmp_path / "out")
    except ForeignGraphError as error:
        return str(error)
    assert (result.exit_code, result.state) == (2, "foreign_graph"), result.message
    return result.message


def test_a_graph_refuses_to_start_beside_another_graphs_sim(node_process, ros_graph, tmp_path: Path) -> None:
    sim = _foreign_sim(node_process, ros_graph)
    refusal = _refusal(tmp_path)
    assert f"ROS domain {DOMAIN} already has another graph" in refusal
    assert "'/sim'" in refusal and "--domain auto" in refusal
    assert sim.alive()  # the other graph is left alone


def test_a_graph_refuses_a_second_publisher_on_its_lockstep_topics(ros_graph, tmp_path: Path) -> None:
    impostor = subprocess.Popen([sys.executable, "-c", ODOMETRY_IMPOSTOR])
    try:
        probe = ros_graph.node("probe")
        ros_graph.spin_until(lambda: probe.count_publishers("/vehicle/odom") == 1, 30.0, "the impostor")
        assert "node '/impostor' (publishes /vehicle/odom" in _refusal(tmp_path)
    finally:
        impostor.kill()
        impostor.wait()


def test_the_launcher_exits_2_naming_the_domain_and_the_other_node(
    node_process, ros_graph, tmp_path: Path
) -> None:
    _foreign_sim(node_process, ros_graph)
    proc = subprocess.run(
        [sys.executable, "-m", "fdwev_tools.launch", "--scenario", SHORT, "--out", str(tmp_path / "o"),
         "--single-process"],
        capture_output=True, text=True, timeout=180,
    )
    # Refused before its nodes start, or (discovery slower than the launcher's listening on a
    # loaded machine) on the second /clock publisher before the first step.
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"ROS domain {DOMAIN} already has another graph: node '/sim'" in proc.stdout + proc.stderr


def test_domain_auto_runs_beside_a_busy_domain_and_prints_the_free_one(
    node_process, ros_graph, tmp_path: Path
) -> None:
    _foreign_sim(node_process, ros_graph)  # the session's domain is busy
    proc = subprocess.run(
        [sys.executable, "-m", "fdwev_tools.launch", "--scenario", SHORT, "--out", str(tmp_path / "o"),
         "--single-process", "--no-record", "--controller", "cc", "--domain", "auto"],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    match = re.search(r"fdwev-launch: ROS domain (\d+) \(free on this host\)", proc.stdout)
    assert match and int(match.group(1)) != DOMAIN


def test_a_claimed_domain_skips_locked_ids_and_ids_with_live_participants() -> None:
    assert other_participant_ports(DOMAIN) == []  # only this process is in the session's domain
    busy_domain, spare = 103, list(range(200, 210))
    busy = subprocess.Popen(
        [sys.executable, "-c", BUSY_PARTICIPANT],
        env={**os.environ, "ROS_DOMAIN_ID": str(busy_domain)},
    )
    try:
        start = time.monotonic()
        while not other_participant_ports(busy_domain):
            assert time.monotonic() - start < 30.0, "the busy participant never bound its ports"
            time.sleep(0.1)
        first, lock = claim_free_domain([busy_domain, *spare])
        with lock:
            assert first != busy_domain
            second, other_lock = claim_free_domain([first, busy_domain, *spare])
            with other_lock:
                assert second not in (first, busy_domain)  # the first one's lock holds
    finally:
        busy.kill()
        busy.wait()


def test_a_bad_domain_is_refused_before_anything_starts(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "fdwev_tools.launch", "--domain", "999", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "fdwev-launch: --domain: expected auto or an id in 0-232, got '999'"
    assert not (tmp_path / "o").exists()
