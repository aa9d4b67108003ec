"""Ctrl-C during a run: everything stops within about 2 s, no process is left behind, and the
bag holds the run up to the interruption."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from fdwev_tools.run_data import load_run
from process_table import parents, process_stat

pytestmark = pytest.mark.ros  # the launcher and its node processes


def _graph_processes(launcher_pid: int) -> dict[int, str]:
    """The launcher's descendants (its fork server and the node processes) by pid: command name."""
    table = parents()
    found, frontier = {}, [launcher_pid]
    while frontier:
        parent = frontier.pop()
        for pid, (ppid, name, _) in table.items():
            if ppid == parent and pid not in found:
                found[pid] = name
                frontier.append(pid)
    return found


def _node_processes(launcher_pid: int) -> dict[int, str]:
    """The run's node processes (named ``fdwev-<node>`` by the fork server)."""
    return {pid: name for pid, name in _graph_processes(launcher_pid).items() if name.startswith("fdwev-")}


def _still_running(processes: dict[int, str]) -> list[str]:
    """Those of ``processes`` that still run (the same pid and command name, not a zombie)."""
    left = []
    for pid, name in processes.items():
        stat = process_stat(pid)
        if stat is not None and stat[1] == name and stat[2] != "Z":
            left.append(f"{pid} {name}")
    return left


def _kill_leftovers(processes: dict[int, str]) -> None:
    for line in _still_running(processes):
        with contextlib.suppress(ProcessLookupError, ValueError):
            os.kill(int(line.split()[0]), signal.SIGKILL)


def _wait_gone(processes: dict[int, str], within_s: float) -> list[str]:
    deadline = time.monotonic() + within_s
    while (left := _still_running(processes)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


def _recorded_odometry(bag: Path) -> int:
    """Odometry messages in the bag's closed splits (metadata.yaml is rewritten after each)."""
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return 0
    for topic in info.get("topics_with_message_count") or []:
        if topic["topic_metadata"]["name"] == "/vehicle/odom":
            return int(topic["message_count"])
    return 0


def test_ctrl_c_stops_every_node_quickly_and_keeps_the_bag(tmp_path: Path) -> None:
    out = tmp_path / "run"
    launcher = subprocess.Popen(
        [sys.executable, "-m", "fdwev_tools.launch", "--scenario", "park", "--controller", "cc",
         "--speed-kmh", "30", "--realtime", "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
    )
    bag = out / "cc_30kmh"
    graph: dict[int, str] = {}
    try:
        try:
            deadline = time.monotonic() + 60.0
            # Realtime pacing: wait until closed splits hold about a second of the running loop.
            while _recorded_odometry(bag) < 50:
                assert launcher.poll() is None, launcher.stderr.read().decode()
                assert time.monotonic() < deadline, "the run did not start recording"
                time.sleep(0.1)
            graph = _graph_processes(launcher.pid)
            assert len(_node_processes(launcher.pid)) == 6, graph  # the six nodes run
            interrupted = time.monotonic()
            launcher.send_signal(signal.SIGINT)
            code = launcher.wait(timeout=10.0)
            stop_s = time.monotonic() - interrupted
        finally:
            if launcher.poll() is None:  # the test failed before its Ctrl-C: stop the run anyway
                launcher.send_signal(signal.SIGINT)
                try:
                    launcher.wait(timeout=10.0)
                except subprocess.TimeoutExpired:
                    launcher.kill()  # its nodes follow (they die with their parent)
                    launcher.wait()
        print(f"stopped {stop_s:.2f} s after Ctrl-C")
        assert code == 130
        # About 1.5 s by design; the bound leaves slack for a loaded 2-core machine and still catches
        # the normal-end path, which gives the recorder up to 10 s.
        assert stop_s < 5.0
        assert _still_running(graph) == []
    finally:
        _kill_leftovers(graph)  # a failed test must not leave a graph on the session's domain
    run = load_run(bag)
    assert run.message_counts["/vehicle/odom"] >= 50  # about 1 s of a 0.02 s loop, at least
    assert run.trajectory is not None


def test_a_killed_launcher_leaves_no_node_behind(tmp_path: Path) -> None:
    out = tmp_path / "run"
    launcher = subprocess.Popen(
        [sys.executable, "-m", "fdwev_tools.launch", "--scenario", "short", "--realtime", "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    graph: dict[int, str] = {}
    try:
        deadline = time.monotonic() + 60.0
        while len(_node_processes(launcher.pid)) < 6:
            assert launcher.poll() is None and time.monotonic() < deadline, "the nodes did not start"
            time.sleep(0.1)
        graph = _graph_processes(launcher.pid)
        launcher.kill()
        launcher.wait()
        assert _wait_gone(graph, within_s=10.0) == []
    finally:
        launcher.kill()
        launcher.wait()
        _kill_leftovers(graph)  # a failed test must not leave a graph on the session's domain


def test_sigint_stops_a_launcher_started_with_a_plain_ampersand(tmp_path: Path) -> None:
    # A non-interactive shell starts a background command with SIGINT ignored.
    out, log = tmp_path / "run", tmp_path / "launcher.out"
    script = ('"$0" -m fdwev_tools.launch --scenario short --realtime --out "$1" > "$2" 2>&1 & '
              'echo $!; wait $!')
    shell = subprocess.Popen(["bash", "-c", script, sys.executable, str(out), str(log)],
                             stdout=subprocess.PIPE, text=True, start_new_session=True)
    launcher_pid = int(shell.stdout.readline())
    graph: dict[int, str] = {}
    try:
        deadline = time.monotonic() + 60.0
        while "running:" not in (log.read_text() if log.exists() else ""):
            assert shell.poll() is None and time.monotonic() < deadline, "the run did not start"
            time.sleep(0.1)
        graph = _graph_processes(launcher_pid)
        assert len(_node_processes(launcher_pid)) == 6, graph
        os.kill(launcher_pid, signal.SIGINT)
        assert shell.wait(timeout=10.0) == 130, log.read_text()
        assert "interrupted; all nodes stopped" in log.read_text()
        assert _still_running(graph) == []
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(launcher_pid, signal.SIGKILL)  # its nodes follow (they die with their parent)
        shell.wait()
        _kill_leftovers(graph)
