"""``scripts/results [DEMO_DIR]``: write ``docs/RESULTS.md`` from a demo's output, never by hand.

Copies the demo's figures to ``docs/figures/`` and writes the page: the four runs, their
figures, the comparison with the paper and, for every target missed, that it was missed; then
the path-quality table of both paths (the paper's smoothing; the corridor QP after it, this
project's addition) and the tracking runs on the optimised path against issue 17's targets;
with ``--steering-modes DIR`` (the output of ``scripts/steering_modes``) the steering-mode
comparison and its figures too (:func:`fdwev_tools.steering_modes.steering_mode_section`).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import shutil
import subprocess
from pathlib import Path

import yaml

from fdwev_common.scenario import load_scenario
from fdwev_common.vehicle_params import GRAVITY_MPS2
from fdwev_planning.speed_profile import (
    FRONT_WHEEL_RATE_SHARE,
    PAPER_FRONT_WHEEL_RATE_RADPS,
    SpeedProfileConfig,
    lateral_acceleration_limit_mps2,
)
from fdwev_sim.runner import SimConfig
from fdwev_tools.demo import PAPER_MAX_DEVIATION_M, PATH_LABELS, comparison_markdown
from fdwev_tools.launch import run_name
from fdwev_tools.steering_modes import steering_mode_section

ROOT = Path(__file__).resolve().parents[2]
#: The demo's target for the whole graph's lockstep real-time factor (issue 8).
TARGET_REAL_TIME_FACTOR = 10.0
#: Issue 17's target for the CC on the optimised path: max |lateral deviation| [m].
TARGET_CC_DEVIATION_OPTIMIZED_M = 0.15
#: Issue 17's target for the wiggle of the path where a straight line is allowed [m].
TARGET_WIGGLE_M = 0.03


def path_quality_section(quality: list[dict], rows: list[dict]) -> list[str]:
    """Both paths' geometry and the tracking runs on the optimised one, against issue 17's targets."""
    lines = [
        "## Path quality: the paper's smoothing and the corridor QP after it",
        "",
        "The paper's path is the improved APF walk -> cubic spline -> piecewise quintic (section 5). "
        "The corridor QP (`smoothing.optimizer: corridor_qp`, the planner's default; "
        "`src/fdwev_planning/path_optimizer.py`) is this project's addition, not the paper's: it moves "
        "the path's points sideways to minimise squared curvature and curvature rate inside a clearance "
        "corridor, with |kappa| <= 0.9 / R_min and the start pose fixed. The six runs above named without "
        "`optimized-path` track the paper's path. Figures from `src/fdwev_planning/path_quality.py`; "
        "wiggle: the largest distance from the best-fit line over the sections whose chord the car could "
        "drive instead (straight-allowed sections); planning time: wall clock, median of the demo's plans.",
        "",
        "| path | length [m] | peak abs kappa [1/m] | integral kappa^2 ds [1/m] | peak abs dkappa/ds [1/m^2] "
        "| min body clearance [m] (required) | straight-section wiggle [m] | curvature sign changes "
        "| planning time p50 [ms] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for q in quality:
        if "failure" in q:
            lines.append(f"| {q['label']} | planning failed: {q['failure']} |||||||| ")
            continue
        lines.append(
            f"| {q['label']} | {q['length_m']:.1f} | {q['peak_curvature_1pm']:.4f} | "
            f"{q['integrated_curvature_sq_1pm']:.4f} | {q['peak_curvature_rate_1pm2']:.4f} | "
            f"{q['min_footprint_clearance_m']:.2f} ({q['required_footprint_clearance_m']:g}) | "
            f"{q['straight_section_wiggle_m']:.2f} | {q['curvature_sign_changes']} | "
            f"{q['planning_time_p50_ms']:.1f} |"
        )
    lines += ["", "Tracking on the optimised path (issue 17's targets):", ""]
    by_path = runs_by_path(rows)
    target = TARGET_CC_DEVIATION_OPTIMIZED_M
    for r in rows:
        if r.get("path") != "optimized":
            continue
        controller, speed = r["controller"], r["speed_kmh"]
        ours = r["max_abs_lateral_deviation_m"]
        paper = by_path.get((controller, speed, "paper"))
        before = math.nan if paper is None else paper["max_abs_lateral_deviation_m"]
        if controller == "cc":
            verdict = f"max |lateral deviation| {ours:.3f} m vs the target {target} m: " + (
                "met" if ours <= target else "**missed**")
        else:
            verdict = f"max |lateral deviation| {ours:.3f} m, target no worse than on the paper's path: " + (
                "met" if ours <= before else "**missed**")
        verdict += f" (on the paper's path {before:.3f} m)"
        verdict += "; goal reached" if r["reached_goal"] else f"; **goal not reached** ({r['run_state']})"
        verdict += "; no collision" if r["collisions"] == 0 else f"; **{r['collisions']} collisions**"
        lines.append(f"- {controller.upper()} {speed:g} km/h: {verdict}.")
    return [*lines, ""]


def _commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def run_parameter(demo_dir: Path, run: str, node: str, name: str, default: float) -> float:
    """A node parameter as a run had it: from the run's parameter file (the launcher writes it
    next to the bag), else ``default``."""
    params_file = demo_dir / f"{run}.params.yaml"
    if not params_file.exists():
        return default
    params = yaml.safe_load(params_file.read_text()) or {}
    return float((params.get(node) or {}).get("ros__parameters", {}).get(name, default))


def runs_by_path(rows: list[dict]) -> dict[tuple[str, float, str], dict]:
    """The paper's four runs and their optimised-path twins by (controller, speed, path)."""
    return {
        (r["controller"], r["speed_kmh"], r.get("path", "paper")): r
        for r in rows
        if r.get("path") == "optimized" or not r.get("variant")
    }


def optimized_path_misses(quality: list[dict], rows: list[dict]) -> list[str]:
    """The reasons for issue 17's targets the optimised path misses, with the runs' figures."""
    lines = []
    optimized = next((q for q in quality if q["path"] == "optimized" and "failure" not in q), None)
    if optimized is not None and optimized["straight_section_wiggle_m"] > TARGET_WIGGLE_M:
        lines.append(
            f"- Wiggle (target {TARGET_WIGGLE_M} m): the optimised path's "
            f"{optimized['straight_section_wiggle_m']:.2f} m is no ripple but its one S-bend round the "
            "obstacles: minimising the integral of kappa^2 spreads the bends over the whole path (peak "
            f"{optimized['peak_curvature_1pm']:.3f} 1/m, "
            f"{optimized['curvature_sign_changes']} sign changes), "
            "so no stretch between the start and the bend is straight to within the target. The corridor "
            "QP's sparse curvature term (`corridor_qp.sparse_curvature_weight_1pm2`, off by default; "
            "`scripts/bench_planner` measures the path with it) straightens the stretches between short "
            "bends, but the CC tracks those worse than the long arcs, and the car's start heading is not "
            "the straight stretch's, so a bend stays within the first metres."
        )
    by_path = runs_by_path(rows)
    for (controller, speed, path), r in by_path.items():
        paper = by_path.get((controller, speed, "paper"))
        if controller != "cc" or path != "optimized" or paper is None:
            continue
        if r["max_abs_lateral_deviation_m"] <= TARGET_CC_DEVIATION_OPTIMIZED_M:
            continue
        lines.append(
            f"- CC {speed:g} km/h on the optimised path ({r['max_abs_lateral_deviation_m']:.3f} m): the "
            "gentler bends let the speed profile keep more speed (the run takes "
            f"{r['sim_time_s']:.1f} s, on the paper's path {paper['sim_time_s']:.1f} s), and the CC's "
            "deviation is made where the S-bend's "
            "curvature reverses at that speed (panel (d) of its figure): the fuzzy-preview CC lags the "
            "reversal; the MPC, which predicts over it, does not."
        )
    return lines


def results_page(
    rows: list[dict], figure_dir: str, scenario: str, curve_speed_factor: float, control_period_s: float,
    quality: list[dict] | None = None, steering_modes: list[dict] | None = None,
) -> str:
    """The Markdown of docs/RESULTS.md; lambda_d and the control period are the runs' own."""
    mu = load_scenario(scenario).road_adhesion_mu
    lateral_limit = lateral_acceleration_limit_mps2(mu, curve_speed_factor)
    mpc_ticks = [r["controller_tick_p50_ms"] for r in rows if r["controller"] == "mpc"]
    step_budget_ms = 1e3 * control_period_s / TARGET_REAL_TIME_FACTOR
    lines = [
        "# Results",
        "",
        "Generated by `scripts/results` from the output of `scripts/demo` "
        f"(commit {_commit()}, Python {platform.python_version()}, {platform.machine()}). "
        "Do not edit by hand.",
        "",
        "Each run: lockstep simulation of the full graph (planner, fuzzy preview, tracker, chassis "
        "allocation, nonlinear plant with 0.065 s sensing delay, mu = 0.85), recorded to an MCAP bag; "
        "every number and panel below is computed from the bag alone (`scripts/report`).",
        "",
        comparison_markdown(rows, scenario).split("\n", 2)[2],
        "## Against the paper's targets",
        "",
        f"The planner's lateral limit is lambda_d^2 mu g = {lateral_limit:.2f} m/s^2 (lambda_d "
        f"{curve_speed_factor:g} as the runs' planner had it, mu {mu}).",
        "",
    ]
    for r in rows:
        paper = PAPER_MAX_DEVIATION_M.get((r["controller"], r["speed_kmh"]))
        ours = r["max_abs_lateral_deviation_m"]
        verdict = []
        if paper is not None:
            verdict.append(
                f"max |lateral deviation| {ours:.3f} m vs the paper's {paper} m: "
                + ("met" if ours <= paper else "**missed**")
            )
        verdict.append("goal reached" if r["reached_goal"] else f"**goal not reached** ({r['run_state']})")
        verdict.append("no collision" if r["collisions"] == 0 else f"**{r['collisions']} collisions**")
        lat, planned = r["max_abs_lateral_accel_mps2"], r["planned_max_lateral_accel_mps2"]
        verdict.append(
            f"max |a_y| {lat:.2f} m/s^2 vs the planner's limit {lateral_limit:.2f} m/s^2: "
            + (
                "within" if lat <= lateral_limit
                else f"**above by {100.0 * (lat / lateral_limit - 1.0):.0f} %**"
            )
            + f" (the plan's own peak {planned:.2f} m/s^2)"
        )
        variant = f" ({r['variant']})" if r.get("variant") else ""
        lines.append(
            f"- {r['controller'].upper()}{variant} {r['speed_kmh']:g} km/h: " + "; ".join(verdict) + "."
        )
    lines += [""]
    if quality:
        lines += path_quality_section(quality, rows)
    if steering_modes:
        lines += steering_mode_section(steering_modes, figure_dir)
    lines += [
        "## Why, where a target is missed",
        "",
        *optimized_path_misses(quality or [], rows),
        "- Lateral acceleration: the speed profile plans at most lambda_d^2 mu g from the reference "
        "path's curvature. Where the curvature changes, the vehicle's yaw rate and side-slip lag the "
        "path and then overshoot it, which adds to the measured a_y. The profile leaves "
        f"{100.0 * (1.0 - FRONT_WHEEL_RATE_SHARE):.0f} % of the front-wheel rate to the feedback "
        "(`FRONT_WHEEL_RATE_SHARE` in `src/fdwev_planning/speed_profile.py`); planned with the whole "
        "rate, the steering runs into its rate limit at a bend entry and the car overshoots after "
        "it (`scripts/sweep_param planner speed.max_front_wheel_rate_radps "
        f"{PAPER_FRONT_WHEEL_RATE_RADPS:.4f} {SpeedProfileConfig().max_front_wheel_rate_radps:.4f}` "
        "prints both). A run still above the limit overshoots where the plan itself runs at the "
        "limit, or, for the CC (letter), by its larger deviations, i.e. larger path curvatures. "
        f"All stay far within the tyres' mu g = {mu * GRAVITY_MPS2:.1f} m/s^2.",
        "- CC (letter): with G_out < 1 applied to all of y_L2, the path's own bend ahead is scaled "
        "down too and the vehicle settles outside the bend until the feedback makes up the rest; "
        "the default CC applies G_out to the feedback part only (`cc.unscaled_path_term`, see "
        "`src/fdwev_control/cc_controller.py`).",
        "",
        "## Speed of the graph",
        "",
        "Lockstep real-time factor of the whole graph (all six nodes, the recorder included), as "
        f"the sim reports it; target >= {TARGET_REAL_TIME_FACTOR:g}x. `composed`: the nodes under one "
        "executor in one process; `separate processes`: one per node (`scripts/demo --separate-processes`). "
        "One run each, so one sample of a noisy figure: `scripts/bench_graph` compares both "
        "graphs for CC and MPC side by side over repeats."
        + (
            f" The MPC's tick takes {max(mpc_ticks):.2f} ms (p50) of the {step_budget_ms:.0f} ms "
            "that all six nodes together may take per step at 10x."
            if mpc_ticks else ""
        ),
        "",
        "| run | graph | sim time [s] | wall time [s] | real-time factor | >= 10x |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        name = r.get("run") or run_name(r["controller"], r["speed_kmh"])
        wall = r.get("wall_time_s")
        rtf = r.get("real_time_factor")
        meets = "-" if rtf is None else ("yes" if rtf >= TARGET_REAL_TIME_FACTOR else "**no**")
        lines.append(
            f"| {name} | {r.get('graph', 'separate processes')} | {r['sim_time_s']:.1f} | "
            f"{'-' if wall is None else f'{wall:.1f}'} | {'-' if rtf is None else f'{rtf:.1f}'} | {meets} |"
        )
    lines += ["", "## Figures", ""]
    for r in rows:
        name = r.get("run") or run_name(r["controller"], r["speed_kmh"])
        variant = f" ({r['variant']})" if r.get("variant") else ""
        lines += [
            f"### {r['controller'].upper()}{variant} at {r['speed_kmh']:g} km/h, on the "
            f"{PATH_LABELS[r.get('path', 'paper')]}",
            "",
            f"![{name}]({figure_dir}/{name}.png)",
            "",
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="results", description=__doc__.splitlines()[0])
    parser.add_argument("demo_dir", nargs="?", type=Path, default=ROOT / "runs" / "demo")
    parser.add_argument("--docs", type=Path, default=ROOT / "docs")
    parser.add_argument("--scenario", default="park")
    parser.add_argument("--steering-modes", type=Path, default=None, metavar="DIR",
                        help="output of scripts/steering_modes: adds the steering-mode comparison")
    args = parser.parse_args(argv)
    metrics_file = args.demo_dir / "metrics.json"
    if not metrics_file.exists():
        parser.error(f"{metrics_file} not found: run scripts/demo first")
    rows = json.loads(metrics_file.read_text())
    figures = args.docs / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    for r in rows:
        name = r.get("run") or run_name(r["controller"], r["speed_kmh"])
        shutil.copyfile(args.demo_dir / f"{name}.png", figures / f"{name}.png")
    names = [r.get("run") or run_name(r["controller"], r["speed_kmh"]) for r in rows]
    shared = []
    run_values = (
        ("planner", "speed.curve_speed_factor", SpeedProfileConfig().curve_speed_factor),
        ("sim", "control_period_s", SimConfig().control_period_s),
    )
    for node, name, default in run_values:
        values = {run_parameter(args.demo_dir, run, node, name, default) for run in names}
        if len(values) != 1:
            parser.error(f"the runs in {args.demo_dir} differ in {node} {name}: {sorted(values)}")
        shared.append(values.pop())
    quality_file = args.demo_dir / "path_quality.json"
    quality = json.loads(quality_file.read_text()) if quality_file.exists() else None
    modes = None
    if args.steering_modes is not None:
        modes_file = args.steering_modes / "steering_modes.json"
        if not modes_file.exists():
            parser.error(f"{modes_file} not found: run scripts/steering_modes --out {args.steering_modes}")
        modes = json.loads(modes_file.read_text())
        for r in modes:
            shutil.copyfile(args.steering_modes / f"{r['run']}.png", figures / f"{r['run']}.png")
    page = results_page(rows, "figures", args.scenario, *shared, quality=quality, steering_modes=modes)
    (args.docs / "RESULTS.md").write_text(page)
    print(f"results: wrote {args.docs / 'RESULTS.md'} and {len(rows)} figures")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
