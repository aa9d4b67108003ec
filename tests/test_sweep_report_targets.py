"""The sweep report's targets: the reference cases run at the speed their scenario defines, the
front steering mode is judged and the others beside it, a miss names the case and how it ended,
and a planner's refusal is told apart from a controller's failure."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fdwev_tools.sweep.report import _grid, scenario_table, target_lines


def _row(scenario: str, controller: str, speed_kmh: float, deviation: float, *, mode: str = "front",
         status: str = "goal_reached", plant: str = "nominal", at_s: float = 5.0) -> dict[str, Any]:
    label = f"{scenario}/{controller}/{speed_kmh:g}kmh/{mode}/{plant}"
    metrics = {"max_abs_lateral_deviation_m": deviation, "collisions": 0,
               "max_abs_lateral_deviation_time_s": at_s, "max_abs_front_wheel_angle_deg": 12.0}
    return {"case_id": label, "label": label, "status": status, "message": f"launcher: {status}",
            "parameters": {"scenario": scenario, "controller": controller, "speed_kmh": speed_kmh,
                           "steering_mode": mode, "mu": None, "plant": plant},
            "metrics": metrics}


def _said(lines: list[str], *parts: str) -> bool:
    return any(all(part in line for part in parts) for line in lines)


def test_a_low_speed_scenario_is_judged_at_its_own_speed_and_not_at_30_kmh() -> None:
    rows = [_row("hairpin", "mpc", 15.0, 3.8, status="timeout", at_s=14.0), _row("hairpin", "cc", 15.0, 0.2),
            _row("hairpin", "mpc", 30.0, 0.1), _row("park", "mpc", 30.0, 0.05), _row("park", "cc", 30.0, 0.2),
            _row("short", "cc", 50.0, 0.3), _row("park_mu03", "cc", 30.0, 0.1)]
    lines = target_lines(rows)
    # short runs only at 50 km/h: no reference case; park_mu03 is another road, not a missing case.
    assert _said(lines, "not run at mu 0.85, nominal plant, at their own speed in front mode: short")
    assert not _said(lines, "not run", "park_mu03")
    assert _said(lines, "both controllers reach the goal without contact (2 scenarios: hairpin, park)",
                 "**missed** (3/4)")
    assert _said(lines, "`hairpin/mpc/15kmh/front/nominal`: timeout, max dev 3.800 m at t = 14.0 s",
                 "peak front wheel angle 12.0 deg")
    assert not _said(lines, "hairpin/mpc/30kmh")  # hairpin defines 15 km/h: 30 km/h is no reference case


def test_front_mode_is_the_target_and_another_mode_is_judged_beside_it() -> None:
    rows = [_row("hairpin", "mpc", 15.0, 3.8, status="timeout"), _row("hairpin", "cc", 15.0, 2.1),
            _row("hairpin", "mpc", 15.0, 0.03, mode="four_wheel"),
            _row("hairpin", "cc", 15.0, 0.19, mode="four_wheel")]
    lines = target_lines(rows)
    front = next(i for i, line in enumerate(lines) if "both controllers" in line and "also in" not in line)
    four_wheel = next(i for i, line in enumerate(lines) if "also in steering mode four_wheel: both" in line)
    assert front < four_wheel
    assert "**missed** (1/2)" in lines[front] and "met (2/2)" in lines[four_wheel]
    assert _said(lines, "within 0.3 m on every such case; also in steering mode four_wheel: met (1/1)")
    assert _said(lines, "`hairpin/mpc/15kmh/front/nominal`: timeout", "(bound 0.3 m)")
    table = "\n".join(scenario_table(rows))
    # No paper's bound at 15 km/h: reaching the goal cleanly is all a case there can pass.
    assert "| hairpin | MPC | four_wheel | 1 | 1 | - (+1 without a bound) | 0.030 | 0 |" in table


def test_a_planner_refusal_is_named_as_such_and_not_as_a_controller_miss() -> None:
    refused = _row("obstacle_avoidance", "cc", 30.0, math.nan, status="planning_failed")
    rows = [refused, _row("park", "cc", 30.0, 0.2), _row("park", "mpc", 30.0, 0.05),
            _row("park", "mpc", 50.0, 0.4, status="timeout")]
    lines = target_lines(rows)
    assert _said(lines, "`obstacle_avoidance/cc/30kmh/front/nominal`: the planner refused it, no controller")
    table = "\n".join(scenario_table(rows))
    assert "| obstacle_avoidance | CC | front | 1 | 0 (1 refused by the planner) |" in table
    speeds, _, grid, failed, by_planner = _grid(rows, lambda r: float(r["parameters"]["speed_kmh"]),
                                                lambda r: "all")
    assert speeds == [30.0, 50.0]
    assert grid[0, 0] == 0.2 and np.isnan(grid[0, 1])  # the timed-out case is no deviation of its cell
    assert failed.tolist() == [[1, 1]] and by_planner.tolist() == [[1, 0]]


def test_heatmap_speeds_sort_as_numbers() -> None:
    rows = [_row("park", "cc", s, 0.1) for s in (100.0, 15.0, 5.0, 30.0)]
    speeds, *_ = _grid(rows, lambda r: float(r["parameters"]["speed_kmh"]), lambda r: "all")
    assert speeds == [5.0, 15.0, 30.0, 100.0]
