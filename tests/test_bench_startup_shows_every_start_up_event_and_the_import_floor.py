"""scripts/bench_startup: a run to its first step, composed and one process per node, shown event
by event from GraphRun.start_up (and the fork server's forks), beside the floor of the imports
and numba's first kernel."""

from __future__ import annotations

import re

import pytest

from fdwev_tools.bench import startup
from fdwev_tools.launch import FORK_ORDER, GRAPH

pytestmark = pytest.mark.ros


def _table(out: str, title: str) -> dict[str, float]:
    """The seconds of each event in the table after ``title``."""
    block = out.split(title, 1)[1].split("\n\n", 1)[0]
    return {m[1]: float(m[2]) for m in re.finditer(r"^\| (.+?) \| ([\d.]+) \(", block, re.MULTILINE)}


def test_the_first_step_is_shown_event_by_event_for_both_graphs_beside_the_floor(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert startup.main(["--repeats", "1", "--controllers", "cc", "--scenario", "short"]) == 0
    out = capsys.readouterr().out
    composed = _table(out, "cc, composed: first step")
    for spec in GRAPH:  # each node's import and construction, in the order the graph builds them
        assert f"{spec.name}: import {spec.module}" in composed
        assert f"{spec.name}: node constructed" in composed
    first_step = float(re.search(r"cc, composed: first step ([\d.]+)", out)[1])
    # One run: the events' times add up to the first step's.
    assert sum(composed.values()) == pytest.approx(first_step, abs=0.01)
    separate = _table(out, "cc, separate: first step")
    # The fork server's own timeline: every node forked, in the launcher's fork order.
    forks = [event.split()[2] for event in separate if event.startswith("fork server: ")]
    assert forks == list(FORK_ORDER), separate
    assert "start gates opened" in separate
    floor = re.search(r"imports ([\d.]+) .* numba's first kernel ([\d.]+) .*: ([\d.]+) \(", out)
    assert floor is not None and float(floor[1]) > 0.0 and float(floor[2]) > 0.0, out
