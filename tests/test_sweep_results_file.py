"""The sweep's results file: one row per case, a line cut short by a crash ignored and ended, and
the worst cases ranked failures first."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fdwev_tools.sweep.runner import ResultsFile, read_results, results_path, worst_rows


def _row(case_id: str, status: str = "goal_reached", deviation: float | None = 0.1) -> dict:
    metrics = None if deviation is None else {"max_abs_lateral_deviation_m": deviation}
    return {"case_id": case_id, "label": case_id, "status": status, "metrics": metrics}


def test_a_line_cut_short_by_a_crash_is_ignored_and_the_next_row_starts_a_new_line(tmp_path: Path) -> None:
    ResultsFile(tmp_path).append(_row("a"))
    with open(results_path(tmp_path), "a") as f:
        f.write(json.dumps(_row("b"))[:25])  # the crash: half a line
    assert [r["case_id"] for r in read_results(tmp_path)] == ["a"]
    ResultsFile(tmp_path).append(_row("b"))  # the rerun
    assert [r["case_id"] for r in read_results(tmp_path)] == ["a", "b"]


def test_a_case_counts_once_however_often_it_is_listed(tmp_path: Path) -> None:
    results = ResultsFile(tmp_path)
    results.append(_row("a", deviation=0.1))
    results.append(_row("a", deviation=0.2))
    assert [r["metrics"]["max_abs_lateral_deviation_m"] for r in read_results(tmp_path)] == [0.1]


def test_worst_cases_are_those_not_at_the_goal_then_the_largest_deviation() -> None:
    rows = [_row("ok_small", deviation=0.1), _row("hung", "hung", None), _row("ok_large", deviation=0.5),
            _row("collided", "collision", 0.05), _row("refused", "planning_failed", None)]
    assert [r["case_id"] for r in worst_rows(rows, 3)] == ["hung", "collided", "ok_large"]
    # A case the planner refused has no run to look at: it ranks after every case that ran.
    assert worst_rows(rows, None)[-1]["case_id"] == "refused"


@pytest.mark.ros  # checking the spec's controller reads the tracker's declarations (rclpy)
def test_a_resumed_sweep_says_when_its_rows_ran_on_other_code(tmp_path: Path) -> None:
    import io

    from fdwev_tools.sweep.case import source_commit
    from fdwev_tools.sweep.runner import run_sweep
    from fdwev_tools.sweep.spec import load_spec

    spec_file = tmp_path / "spec.yaml"
    spec_file.write_text("matrix: {scenario: [short], controller: [cc]}\n")
    spec = load_spec(spec_file)
    out = tmp_path / "out"
    out.mkdir()
    for case in spec.cases:  # every case done, by older code: nothing left to run
        ResultsFile(out).append({**_row(case.case_id), "commit": "0ld0ld0"})
    stream = io.StringIO()
    rows = run_sweep(spec, out, stream=stream)
    assert len(rows) == len(spec.cases)
    assert f"rows of other code (0ld0ld0) kept beside this one's ({source_commit()})" in stream.getvalue()
