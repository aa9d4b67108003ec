"""The launcher's run watcher reads the sim's run status of its own run only (the status names
the run by the sim's ``run_id`` parameter, which the launcher sets anew for each run): a status
of a graph started before in the domain, still in flight, neither ends the run nor shows as its
progress."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

from fdwev_common import graph_contract as contract
from fdwev_tools import launch
from fdwev_tools.launch import DEFAULT_PARAMS_FILE, RunWatcher, write_run_params


class _Node:
    """Stands in for the launcher's node: keeps the watcher's /diagnostics callback."""

    def create_subscription(self, _type: Any, topic: str, callback: Any, _depth: int) -> None:
        assert topic == contract.DIAGNOSTICS.name
        self.callback = callback


def _sim_status(run_id: str, run_state: str, sim_time_s: str, **more: str) -> SimpleNamespace:
    values = {contract.RUN_ID_KEY: run_id, "run_state": run_state, "sim_time_s": sim_time_s, "steps": "1",
              **more}
    status = SimpleNamespace(name=contract.SIM_RUN_STATUS,
                             values=[SimpleNamespace(key=k, value=v) for k, v in values.items()])
    return SimpleNamespace(status=[status])


def test_a_final_status_of_another_run_neither_ends_this_run_nor_shows_as_its_progress() -> None:
    node = _Node()
    watcher = RunWatcher(node, "this-run")
    node.callback(_sim_status("earlier-run", "goal_reached", "14.420"))
    node.callback(_sim_status("earlier-run", "running", "1.200"))
    assert (watcher.state, watcher.values) == ("waiting", {})
    run = SimpleNamespace(watcher=watcher, single_process=True, started=0.0, timeout_s=1e9,
                          _next_graph_check=float("inf"), supervisor=SimpleNamespace(dead_child=lambda: None))
    assert launch.GraphRun.current_result(run) is None  # type: ignore[arg-type]
    node.callback(_sim_status("this-run", "running", "0.020"))
    assert (watcher.state, watcher.values["sim_time_s"]) == ("running", "0.020")


def test_the_run_parameters_give_the_sim_the_runs_identifier(tmp_path: Path) -> None:
    params = write_run_params(DEFAULT_PARAMS_FILE, tmp_path / "run.yaml", "short", "cc", 30.0, True, None,
                              run_id="this-run")
    assert params["sim"]["ros__parameters"][contract.RUN_ID_KEY] == "this-run"


def test_the_fault_counts_of_another_runs_sim_are_not_this_runs() -> None:
    node = _Node()
    watcher = RunWatcher(node, "this-run")
    node.callback(_sim_status("earlier-run", "running", "3.000", rejected_commands="3", command_timeouts="1"))
    node.callback(_sim_status("this-run", "goal_reached", "9.500", rejected_commands="0",
                              command_timeouts="0"))
    assert watcher.fault_summary() == ""
    assert watcher.state == "goal_reached"
