"""Node stall and kill, lockstep and realtime, one process per node: a killed node ends the run at
once with exit 3 naming it; a stalled node in lockstep changes nothing (the sim waits); in
realtime a stall ends in a minimum-risk manoeuvre that the outcome reports."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
from fault_cases import SHORT

from fdwev_common import graph_contract as contract
from fdwev_tools.launch import GraphRun, RunResult

pytestmark = pytest.mark.ros

#: Sim time at which the fault happens [s]: under way, before the first obstacle.
FAULT_AT_SIM_S = 1.0
#: How long a stall lasts (the issue's 0.3 s SIGSTOP) [s].
STALL_S = 0.3
#: A killed node's run ends within this much wall time [s] (load-tolerant).
KILL_REPORTED_WITHIN_S = 5.0
#: Realtime cases run this often: enough to catch a 1-in-3 failure.
REALTIME_REPEATS = 3


def _run_with_fault(tmp_path: Path, realtime: bool, fault) -> tuple[RunResult, float, dict[str, str]]:
    """A run with ``fault(pid_of_tracker)`` at FAULT_AT_SIM_S; the result, the wall time from the
    fault to the result and the run status when the fault came (empty in lockstep)."""
    # Realtime on the park: long enough in wall time that the fault lands mid-run even when the
    # launcher's status reader joins the graph seconds late.
    scenario = "park" if realtime else SHORT
    run = GraphRun(scenario, "cc", 30.0, tmp_path, realtime=realtime, record=False, wall_timeout_s=120.0)
    faulted_at = None
    at_fault: dict[str, str] = {}
    result = None
    try:
        while (result := run.poll()) is None:
            # Realtime: at FAULT_AT_SIM_S of this run's status (the watcher reads only the status
            # naming its run, never one of the session's previous graph still in flight). A
            # lockstep run is over in well under a second of wall time, sooner than discovery
            # may match the launcher's status reader to the sim; and in lockstep every moment is
            # alike (the sim waits for each step), so the fault comes at once, while the graph
            # starts.
            values = run.watcher.values
            under_way = not realtime or float(values.get("sim_time_s", "0")) >= FAULT_AT_SIM_S
            if faulted_at is None and under_way:
                tracker = next(proc for name, proc in run.supervisor.children if name == "tracker")
                faulted_at = time.monotonic()
                at_fault = dict(values)
                fault(tracker.pid)
    finally:
        run.stop(finished=result is not None and result.exit_code != 3)
    assert faulted_at is not None, result.message
    if realtime:  # the fault landed mid-run: this run was stepping
        assert (at_fault["run_state"], at_fault[contract.RUN_ID_KEY]) == ("running", run.run_id)
        assert int(at_fault["steps"]) > 0
    return result, time.monotonic() - faulted_at, at_fault


def _kill(pid: int) -> None:
    os.kill(pid, signal.SIGKILL)


def _stall(pid: int) -> None:
    os.kill(pid, signal.SIGSTOP)
    time.sleep(STALL_S)
    os.kill(pid, signal.SIGCONT)


@pytest.mark.parametrize("realtime", [False] + [True] * REALTIME_REPEATS,
                         ids=["lockstep"] + [f"realtime{k}" for k in range(REALTIME_REPEATS)])
def test_a_killed_node_ends_the_run_at_once_with_exit_3_naming_it(realtime: bool, tmp_path: Path) -> None:
    result, after, _ = _run_with_fault(tmp_path, realtime, _kill)
    assert (result.exit_code, result.state) == (3, "child_died"), result.message
    assert "'tracker'" in result.message and after < KILL_REPORTED_WITHIN_S


def test_a_stalled_node_in_lockstep_changes_nothing(tmp_path: Path) -> None:
    result, _, _ = _run_with_fault(tmp_path / "stalled", False, _stall)
    assert result.state == "goal_reached", result.message
    alone = GraphRun(SHORT, "cc", 30.0, tmp_path / "alone", record=False)
    try:
        while (reference := alone.poll()) is None:
            pass
    finally:
        alone.stop(finished=True)
    for key in ("sim_time_s", "min_clearance_m", "contacts", "steps"):
        assert result.values[key] == reference.values[key], key


@pytest.mark.parametrize("repeat", range(REALTIME_REPEATS))
def test_a_stalled_tracker_in_realtime_is_no_contact_and_no_plain_success(
    repeat: int, tmp_path: Path
) -> None:
    result, _, at_fault = _run_with_fault(tmp_path, True, _stall)
    assert int(result.values["steps"]) > int(at_fault["steps"])  # the run went on after the stall
    assert result.values.get("contacts") == "0", result.message
    assert result.state != "child_died"
    assert result.exit_code != 0  # a run with a fallback episode does not end as plain success
    assert result.state in ("goal_reached_degraded", "timeout"), result.message
