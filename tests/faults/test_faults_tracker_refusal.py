"""A tracker that refuses to command mid-run (valid inputs it cannot track from: here the car
beyond a tight ``max_lateral_deviation_m``) does not stall a lockstep run: the chassis answers
every refused step with its minimum-risk stop, the car stops without contact, and the run ends
in sim time, its faults counted, the same way every time."""

from __future__ import annotations

from pathlib import Path

import pytest
from fault_cases import SHORT

from fdwev_tools.launch import run_graph

pytestmark = pytest.mark.ros

#: Tight enough that the CC leaves it on the short scenario's bend (the parameter's lowest value).
TIGHT_DEVIATION_M = 0.1
#: Far above the run's own wall time: a stall would end here as wall_timeout.
WALL_TIMEOUT_S = 120.0


def _refused_run(out_dir: Path):
    return run_graph(
        SHORT, "cc", 30.0, out_dir, single_process=True, record=False, quiet=True,
        wall_timeout_s=WALL_TIMEOUT_S,
        parameter_overrides={"tracker": {"max_lateral_deviation_m": TIGHT_DEVIATION_M}},
    )


def test_refused_steps_stop_the_car_and_end_the_lockstep_run_in_sim_time_deterministically(
    tmp_path: Path,
) -> None:
    first = _refused_run(tmp_path / "first")
    assert first.state == "timeout", first.message  # in sim time, not wall_timeout
    assert first.values["contacts"] == "0"
    faults = _fault_counts(first.message)
    assert faults["chassis.fallback_episodes"] == 1 and faults["chassis.tracker_refusals"] > 0, faults
    again = _refused_run(tmp_path / "again")
    for key in ("sim_time_s", "steps", "min_clearance_m", "distance_to_goal_m"):
        assert again.values[key] == first.values[key], key
    assert _fault_counts(again.message) == faults


def _fault_counts(message: str) -> dict[str, int]:
    """The launcher's final line's ``faults: name count, ...`` as a dict."""
    listed = message.split("faults:")[1].split("(")[0]
    return {name: int(count) for name, count in (item.split() for item in listed.split(","))}
