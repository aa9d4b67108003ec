"""The fork server (fdwev_tools.fork_server): each node process it forks is a process of its own
(session, log, command line, start gate), and the launcher sees its end as ``Popen`` would show it."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from fdwev_common.graph_contract import START_GATE_FD_ENV
from fdwev_tools.fork_server import ForkedProcess, ForkServer
from fdwev_tools.launch import FORK_ORDER, FORK_SERVER_NAME, GRAPH, GraphRun, NodeSpec, Supervisor
from process_table import parents, running

_PROBE = f'''
import os, signal, sys, time

def main():
    gate = int(os.environ["{START_GATE_FD_ENV}"])
    domain = os.read(gate, 16).decode().strip()
    print(f"argv={{sys.argv[1:]}} pid={{os.getpid()}} sid={{os.getsid(0)}} domain={{domain}}", flush=True)
    if not domain:  # a closed gate: the run was refused
        return 0
    action = "sleep" if sys.argv[1] == "--ros-args" else sys.argv[1]  # a launcher's node: runs on
    if action == "exit3":
        raise SystemExit(3)
    if action == "sleep":
        time.sleep(60)
    return 0
'''


def _probe_path(tmp_path: Path) -> str:
    (tmp_path / "fork_probe.py").write_text(textwrap.dedent(_PROBE))
    (tmp_path / "broken_probe.py").write_text("raise ImportError('broken on purpose')\n")
    return os.pathsep.join([str(tmp_path), *sys.path])


@pytest.fixture
def server(tmp_path: Path) -> Iterator[ForkServer]:
    env = {**os.environ, "PYTHONPATH": _probe_path(tmp_path)}
    fork_server = ForkServer(["fork_probe", "broken_probe"], str(tmp_path / "server.log"), env)
    yield fork_server
    fork_server.kill()


def _wait_for_main(log: Path) -> None:
    deadline = time.monotonic() + 30.0
    while "pid=" not in (log.read_text() if log.exists() else ""):  # running its main
        assert time.monotonic() < deadline
        time.sleep(0.05)


def _fork(server: ForkServer, tmp_path: Path, name: str, module: str, action: str,
          domain: str | None = "7") -> tuple[ForkedProcess, Path]:
    log = tmp_path / f"{name}.log"
    gate, write_end = os.pipe()
    with open(log, "wb") as out:
        proc = server.fork(name, module, [action, "--more"], out.fileno(), gate)
    os.close(gate)
    if domain is not None:
        os.write(write_end, f"{domain}\n".encode())
    os.close(write_end)
    return proc, log


def test_a_node_process_has_its_own_pid_session_log_and_command_line(
    server: ForkServer, tmp_path: Path,
) -> None:
    proc, log = _fork(server, tmp_path, "probe", "fork_probe", "ok")
    assert proc.wait(timeout=30.0) == 0
    text = log.read_text()
    assert f"argv=['ok', '--more'] pid={proc.pid} sid={proc.pid} domain=7" in text, text
    assert proc.pid != server.process.pid


def test_an_exit_status_and_a_death_by_signal_read_as_popen_returncodes(
    server: ForkServer, tmp_path: Path,
) -> None:
    exiting, _ = _fork(server, tmp_path, "exiting", "fork_probe", "exit3")
    sleeping, log = _fork(server, tmp_path, "sleeping", "fork_probe", "sleep")
    assert exiting.wait(timeout=30.0) == 3
    _wait_for_main(log)
    assert sleeping.poll() is None
    os.kill(sleeping.pid, signal.SIGKILL)
    assert sleeping.wait(timeout=30.0) == -signal.SIGKILL


def test_a_module_that_fails_to_import_fails_in_its_own_log(
    server: ForkServer, tmp_path: Path,
) -> None:
    proc, log = _fork(server, tmp_path, "broken", "broken_probe", "ok")
    assert proc.wait(timeout=30.0) == 1
    assert "ImportError: broken on purpose" in log.read_text()


def test_the_server_ends_once_the_requests_end_and_its_children_have_ended(
    server: ForkServer, tmp_path: Path,
) -> None:
    proc, _ = _fork(server, tmp_path, "probe", "fork_probe", "ok")
    server.end_requests()
    assert proc.wait(timeout=30.0) == 0
    assert server.process.wait(timeout=30.0) == 0


def test_a_killed_server_takes_its_node_processes_with_it(
    server: ForkServer, tmp_path: Path,
) -> None:
    proc, log = _fork(server, tmp_path, "sleeping", "fork_probe", "sleep")
    pid = proc.pid
    _wait_for_main(log)
    os.kill(server.process.pid, signal.SIGKILL)
    assert proc.wait(timeout=10.0) == -signal.SIGKILL  # the server's status: it could not report
    assert not running(pid)


def test_a_dead_fork_server_is_reported_as_itself_not_as_a_node(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("PYTHONPATH", _probe_path(tmp_path))
    supervisor = Supervisor(tmp_path, ["fork_probe"])
    try:
        supervisor.start(NodeSpec("probe", "fork_probe", "Unused"), tmp_path / "params.yaml")
        supervisor.open_gates(7)
        _wait_for_main(supervisor.log_path("probe"))
        assert supervisor.dead_child() is None
        os.kill(supervisor.children[0][1].pid, signal.SIGSTOP)  # so that it outlives the server
        os.kill(supervisor._server.process.pid, signal.SIGKILL)
        deadline = time.monotonic() + 10.0
        while (dead := supervisor.dead_child()) is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert dead == (FORK_SERVER_NAME, -signal.SIGKILL)
        assert supervisor.log_path(FORK_SERVER_NAME).name == "fork_server.log"
    finally:
        os.kill(supervisor.children[0][1].pid, signal.SIGCONT)  # then its parent-death signal
        supervisor.stop_all()


def test_a_refused_run_ends_the_server_and_every_node_process_before_it_returns(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("PYTHONPATH", _probe_path(tmp_path))
    supervisor = Supervisor(tmp_path, ["fork_probe"])
    for name in ("first", "second"):
        supervisor.start(NodeSpec(name, "fork_probe", "Unused"), tmp_path / "params.yaml")
    forked = [proc.pid for _, proc in supervisor.children]  # both forked, waiting at their gates
    supervisor.stop_all()  # before the gates opened
    assert supervisor._server.process.poll() is not None
    assert [pid for pid in forked if running(pid)] == []


def _fork_servers_of_this_process() -> list[int]:
    servers = []
    for pid, (parent, _name, _state) in parents().items():
        if parent == os.getpid():
            with contextlib.suppress(OSError):
                if b"fdwev_tools.fork_server" in Path(f"/proc/{pid}/cmdline").read_bytes():
                    servers.append(pid)
    return servers


def test_a_runs_declaration_checks_overlap_the_servers_imports_and_their_refusal_ends_it(
    tmp_path: Path,
) -> None:
    """The launcher's checks that import node modules run while the fork server imports them,
    before any node process is forked and the params file is written; a refusal there ends the
    server and leaves no logs."""
    seen: dict[str, list[int]] = {}

    def refuse() -> None:
        seen["servers"] = _fork_servers_of_this_process()
        seen["forked"] = [child for server in seen["servers"] for child in _children(server)]
        raise ValueError("--speed-kmh: refused by the test")

    with pytest.raises(ValueError, match="refused by the test"):
        GraphRun("short", "cc", 30.0, tmp_path, declaration_checks=refuse)
    assert len(seen["servers"]) == 1 and seen["forked"] == [], seen
    assert not running(seen["servers"][0])
    assert not (tmp_path / "cc_30kmh.logs").exists() and not (tmp_path / "cc_30kmh.params.yaml").exists()


def test_a_refused_run_keeps_a_params_file_it_did_not_create(tmp_path: Path) -> None:
    earlier = tmp_path / "cc_30kmh.params.yaml"
    earlier.write_text("# an earlier run's\n")

    def refuse() -> None:
        raise ValueError("refused by the test")

    with pytest.raises(ValueError):
        GraphRun("short", "cc", 30.0, tmp_path, record=False, declaration_checks=refuse)
    assert earlier.read_text() == "# an earlier run's\n"


def _children(pid: int) -> list[int]:
    """The children of a single-threaded process (the server, before it forks) from /proc."""
    return [int(child) for child in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]


def test_a_closed_gate_reaches_the_node_process_as_an_empty_read(
    server: ForkServer, tmp_path: Path,
) -> None:
    proc, log = _fork(server, tmp_path, "refused", "fork_probe", "ok", domain=None)
    assert proc.wait(timeout=30.0) == 0
    assert log.read_text().endswith("domain=\n"), log.read_text()


def test_the_servers_preparation_leaves_the_work_of_a_childs_first_log_line_done() -> None:
    """inspect's map of modules to files (what rclpy's logger builds at a first log line) is
    filled before the forks, so every child inherits it."""
    probe = ("import inspect, fdwev_tools.fork_server as server; before = len(inspect._filesbymodname); "
             "server._prepare_shared_state(); print(before, len(inspect._filesbymodname))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    before, after = map(int, out.split())
    assert before == 0 and after > 0, out


def test_a_node_process_is_forked_once_its_own_module_is_imported_not_after_every_module(
    tmp_path: Path,
) -> None:
    """The first request's process runs its main while the server still imports the second
    request's (slow) module: the server forks each node as soon as its module is in."""
    path = _probe_path(tmp_path)
    (tmp_path / "slow_probe.py").write_text(textwrap.dedent(f'''
        import pathlib, time
        time.sleep(3.0)
        pathlib.Path({str(tmp_path / "slow_imported")!r}).write_text(repr(time.monotonic()))
        {textwrap.indent(textwrap.dedent(_PROBE), "        ").strip()}
    '''))
    fork_server = ForkServer([], str(tmp_path / "server.log"), {**os.environ, "PYTHONPATH": path})
    try:
        quick, quick_log = _fork(fork_server, tmp_path, "quick", "fork_probe", "ok")
        slow, _ = _fork(fork_server, tmp_path, "slow", "slow_probe", "ok")
        _wait_for_main(quick_log)
        assert not (tmp_path / "slow_imported").exists(), "the quick node waited for the slow module"
        assert quick.wait(timeout=30.0) == 0 and slow.wait(timeout=30.0) == 0
        slow_imported_at = float((tmp_path / "slow_imported").read_text())
        assert fork_server.forked_at["quick"] < slow_imported_at <= fork_server.forked_at["slow"]
    finally:
        fork_server.kill()


def test_a_server_that_no_request_waits_for_imports_its_modules_ahead(tmp_path: Path) -> None:
    path = _probe_path(tmp_path)
    (tmp_path / "marking_probe.py").write_text(
        f"import pathlib\npathlib.Path({str(tmp_path / 'imported')!r}).write_text('')\n"
    )
    env = {**os.environ, "PYTHONPATH": path}
    fork_server = ForkServer(["marking_probe"], str(tmp_path / "server.log"), env)
    try:
        deadline = time.monotonic() + 30.0
        while not (tmp_path / "imported").exists():  # no request sent: imported ahead
            assert time.monotonic() < deadline, "the idle server did not import its module ahead"
            time.sleep(0.05)
        assert fork_server.forked_at == {}
    finally:
        fork_server.kill()


def test_the_fork_order_names_every_node_of_the_graph_once() -> None:
    assert sorted(FORK_ORDER) == sorted(spec.name for spec in GRAPH)
