"""The sweep report's targets: the reference cases run at the speed their scenario defines, each
steering mode is judged on its own, and a miss names the case."""

from __future__ import annotations

from typing import Any

from fdwev_tools.sweep.report import scenario_table, target_lines


def _row(scenario: str, controller: str, speed_kmh: float, deviation: float, *, mode: str = "front",
         status: str = "goal_reached", plant: str = "nominal") -> dict[str, Any]:
    label = f"{scenario}/{controller}/{speed_kmh:g}kmh/{mode}/{plant}"
    return {"case_id": label, "label": label, "status": status,
            "parameters": {"scenario": scenario, "controller": controller, "speed_kmh": speed_kmh,
                           "steering_mode": mode, "mu": None, "plant": plant},
            "metrics": {"max_abs_lateral_deviation_m": deviation, "collisions": 0}}


def test_a_low_speed_scenario_is_judged_at_its_own_speed_and_not_at_30_kmh() -> None:
    rows = [_row("hairpin", "mpc", 15.0, 3.8, status="timeout"), _row("hairpin", "cc", 15.0, 0.2),
            _row("hairpin", "mpc", 30.0, 0.1), _row("park", "mpc", 30.0, 0.05), _row("park", "cc", 30.0, 0.2)]
    lines = "\n".join(target_lines(rows))
    assert "both controllers reach the goal without contact: **missed** (3/4)" in lines
    assert "`hairpin/mpc/15kmh/front/nominal`: timeout" in lines
    assert "hairpin/mpc/30kmh" not in lines  # hairpin defines 15 km/h: 30 km/h is no reference case


def test_each_steering_mode_meets_or_misses_the_targets_on_its_own() -> None:
    rows = [_row("hairpin", "mpc", 15.0, 3.8, status="timeout"), _row("hairpin", "cc", 15.0, 2.1),
            _row("hairpin", "mpc", 15.0, 0.03, mode="four_wheel"),
            _row("hairpin", "cc", 15.0, 0.19, mode="four_wheel")]
    lines = target_lines(rows)

    def said(*parts: str) -> bool:
        return any(all(part in line for part in parts) for line in lines)

    assert said("steering mode front: both controllers", "**missed** (1/2)")
    assert said("steering mode four_wheel: both controllers", "met (2/2)")
    assert said("within 0.3 m on every such case, steering mode four_wheel: met (1/1)")
    table = "\n".join(scenario_table(rows))
    assert "| hairpin | MPC | four_wheel | 1 | 1 | 1/1 | 0.030 | 0 |" in table
    assert "| hairpin | MPC | front | 1 | 0 | 0/1 |" in table
