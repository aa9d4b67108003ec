"""The sweep report (markdown + PNG): per controller the pass rate against the paper's bounds,
the lateral-deviation statistics, collisions and time to goal; heatmaps of the max deviation over
mu x speed and over plant mismatch x speed; the worst cases with their bags and figures.

``docs/ROBUSTNESS.md`` is this report of ``config/sweeps/default.yaml`` (README, "Sweeps").
"""

from __future__ import annotations

import functools
import math
import platform
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from fdwev_common.scenario import Scenario, load_scenario
from fdwev_tools.demo import PAPER_MAX_DEVIATION_M
from fdwev_tools.sweep.case import source_commit
from fdwev_tools.sweep.runner import GOAL, PLANNING_FAILED, figure_path, max_deviation, worst_rows
from fdwev_tools.sweep.spec import SweepSpec

HEATMAP_FILE = "heatmaps.png"
#: The issue's targets (issue 15): the road of the reference cases (their speed: the one their
#: scenario defines), the plant perturbation named in the spec as the mismatch, and its scenario.
TARGET_MU = 0.85
TARGET_MPC_BOUND_M = 0.3
MISMATCH_SCENARIO = "park"
MISMATCH_PLANT = "mismatch"
#: The steering mode the targets are judged in; the others are reported beside it.
TARGET_STEERING_MODE = "front"
#: Worst cases listed in the report.
WORST_CASES = 8
TRACKING_CONTROLLERS = ("cc", "mpc")


def paper_bound_m(row: dict[str, Any]) -> float | None:
    """The paper's max lateral deviation for the case's controller and speed (section 5), if any."""
    p = row["parameters"]
    return PAPER_MAX_DEVIATION_M.get((p["controller"], float(p["speed_kmh"])))


def clean(row: dict[str, Any]) -> bool:
    """At the goal without contact."""
    return row["status"] == GOAL and (row.get("metrics") or {}).get("collisions", 1) == 0


def passes(row: dict[str, Any]) -> bool:
    """At the goal, no collision, and within the paper's bound (where the paper gives one)."""
    bound = paper_bound_m(row)
    return clean(row) and (bound is None or max_deviation(row) <= bound)


@functools.lru_cache(maxsize=256)
def _load_scenario(name: str) -> Scenario:
    return load_scenario(name)


def _scenario(row: dict[str, Any]) -> Scenario:
    return _load_scenario(row["parameters"]["scenario"])


def _stem(row: dict[str, Any]) -> str:
    return Path(row["parameters"]["scenario"]).stem


def _mu(row: dict[str, Any]) -> float:
    """The case's road adhesion: its override or its scenario's own."""
    mu = row["parameters"]["mu"]
    return _scenario(row).road_adhesion_mu if mu is None else float(mu)


def _at_own_speed(row: dict[str, Any]) -> bool:
    """The case runs at its scenario's set speed (the speed the scenario defines)."""
    return math.isclose(float(row["parameters"]["speed_kmh"]), _scenario(row).set_speed_kmh)


def miss_line(row: dict[str, Any], bound_m: float | None) -> str:
    """One missed case: how it ended and, from its metrics, where and how (the time of the largest
    deviation tells a start transient; the front wheel angle, a steering bound reached)."""
    m = row.get("metrics") or {}
    if row["status"] == PLANNING_FAILED:
        return f"  - `{row['label']}`: the planner refused it, no controller ran ({row.get('message', '')})"
    text = f"  - `{row['label']}`: {row['status']}, max dev {_fmt(max_deviation(row))} m"
    if math.isfinite(t := m.get("max_abs_lateral_deviation_time_s", math.nan)):
        text += f" at t = {t:.1f} s"
    if bound_m is not None:
        text += f" (bound {bound_m:g} m)"
    if math.isfinite(angle := m.get("max_abs_front_wheel_angle_deg", math.nan)):
        text += f"; peak front wheel angle {angle:.1f} deg"
    if m.get("collisions"):
        text += f"; {m['collisions']} contact(s)"
    return text


def target_lines(rows: list[dict[str, Any]]) -> list[str]:
    """The issue's targets, each met or missed with the cases that miss it, judged in the front
    steering mode; the same targets in another steering mode follow, for the scenarios run in it."""
    p = lambda r: r["parameters"]  # noqa: E731
    tracked = [r for r in rows if p(r)["controller"] in TRACKING_CONTROLLERS]
    reference = [r for r in tracked if math.isclose(_mu(r), TARGET_MU) and p(r)["plant"] == "nominal"
                 and _at_own_speed(r)]
    mismatch = [r for r in tracked if _stem(r) == MISMATCH_SCENARIO and p(r)["plant"] == MISMATCH_PLANT
                and math.isclose(_mu(r), TARGET_MU) and p(r)["steering_mode"] == TARGET_STEERING_MODE
                and paper_bound_m(r) is not None]
    others = sorted({p(r)["steering_mode"] for r in reference} - {TARGET_STEERING_MODE})
    modes = [TARGET_STEERING_MODE, *others]
    lines: list[str] = []

    def judge(text: str, group: list[dict[str, Any]], check: Callable[[dict[str, Any]], bool],
              bound: Callable[[dict[str, Any]], float | None]) -> None:
        misses = [r for r in group if not check(r)]
        verdict = "not tested (no such case)" if not group else "**missed**" if misses else "met"
        lines.append(f"- {text}: {verdict} ({len(group) - len(misses)}/{len(group)})")
        lines.extend(miss_line(r, bound(r)) for r in misses)

    for mode in modes:
        group = [r for r in reference if p(r)["steering_mode"] == mode]
        scenarios = sorted({_stem(r) for r in group})
        covered = f" ({len(scenarios)} scenarios: {', '.join(scenarios)})" if scenarios else ""
        where = "" if mode == TARGET_STEERING_MODE else f"; also in steering mode {mode}"
        judge(f"at mu {TARGET_MU}, nominal plant, at the speed the scenario defines{where}: both "
              f"controllers reach the goal without contact{covered}", group, clean, lambda r: None)
        if mode == TARGET_STEERING_MODE:
            # The suite's scenarios on this road (a low-adhesion variant is its own road, not this one).
            absent = sorted({_stem(r) for r in rows if math.isclose(_scenario(r).road_adhesion_mu, TARGET_MU)}
                            - set(scenarios))
            if absent:
                lines.append(f"  - not run at mu {TARGET_MU}, nominal plant, at their own speed in "
                             f"{mode} mode: {', '.join(absent)}")
        judge(f"the MPC within {TARGET_MPC_BOUND_M} m on every such case{where}",
              [r for r in group if p(r)["controller"] == "mpc"],
              lambda r: clean(r) and max_deviation(r) <= TARGET_MPC_BOUND_M, lambda r: TARGET_MPC_BOUND_M)
    judge(f"under the plant mismatch (`{MISMATCH_PLANT}`) on the {MISMATCH_SCENARIO} at mu {TARGET_MU}: "
          "both controllers within the paper's bounds", mismatch, passes, paper_bound_m)
    return lines


def _fmt(value: float | None, digits: int = 3) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def controller_table(rows: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| controller | cases | at goal | pass (paper's bound) | median dev [m] | p95 dev [m] | max dev [m] "
        "| collisions | median time to goal [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for controller in sorted({r["parameters"]["controller"] for r in rows}):
        group = [r for r in rows if r["parameters"]["controller"] == controller]
        deviations = np.array([d for r in group if math.isfinite(d := max_deviation(r))])
        times = [t for r in group if (t := (r.get("metrics") or {}).get("time_to_goal_s")) is not None]
        collisions = sum((r.get("metrics") or {}).get("collisions", 0) for r in group)
        stats = [float(np.percentile(deviations, q)) if deviations.size else None for q in (50, 95, 100)]
        lines.append(
            f"| {controller.upper()} | {len(group)} | {sum(r['status'] == GOAL for r in group)} "
            f"| {_pass_cell(group)} | {_fmt(stats[0])} | {_fmt(stats[1])} "
            f"| {_fmt(stats[2])} | {collisions} | {_fmt(float(np.median(times)) if times else None, 1)} |"
        )
    return lines


def _pass_cell(group: list[dict[str, Any]]) -> str:
    """Passes of the group's cases with a paper's bound; the others only reach the goal cleanly."""
    bounded = [r for r in group if paper_bound_m(r) is not None]
    text = f"{sum(passes(r) for r in bounded)}/{len(bounded)}" if bounded else "-"
    if len(bounded) < len(group):
        text += f" (+{len(group) - len(bounded)} without a bound)"
    return text


def scenario_table(rows: list[dict[str, Any]]) -> list[str]:
    """Per scenario, controller and steering mode: how many cases reach the goal and pass."""
    lines = [
        "| scenario | controller | steering mode | cases | at goal | pass (paper's bound) | max dev [m] "
        "| collisions |",
        "|---|---|---|---|---|---|---|---|",
    ]
    key = lambda r: (_stem(r), r["parameters"]["controller"], r["parameters"]["steering_mode"])  # noqa: E731
    for scenario, controller, mode in sorted({key(r) for r in rows}):
        group = [r for r in rows if key(r) == (scenario, controller, mode)]
        deviations = [d for r in group if math.isfinite(d := max_deviation(r))]
        refused = sum(r["status"] == PLANNING_FAILED for r in group)
        at_goal = f"{sum(r['status'] == GOAL for r in group)}" + (f" ({refused} refused by the planner)"
                                                                 if refused else "")
        worst = max(deviations) if deviations else None
        collisions = sum((r.get("metrics") or {}).get("collisions", 0) for r in group)
        lines.append(
            f"| {scenario} | {controller.upper()} | {mode} | {len(group)} | {at_goal} "
            f"| {_pass_cell(group)} | {_fmt(worst)} | {collisions} |"
        )
    return lines


def _grid(
    rows: list[dict], x: Callable[[dict], Any], y: Callable[[dict], Any],
) -> tuple[list, list, np.ndarray, np.ndarray, np.ndarray]:
    """On the grid of ``x`` by ``y`` values (numbers sorted as numbers): the largest max deviation
    of the cases in a cell that reached the goal (over the other axes), how many in it did not,
    and how many of those the planner refused."""
    def order(value: Any) -> tuple[int, Any]:
        return (0, value) if isinstance(value, (int, float)) else (1, str(value))

    xs = sorted({x(r) for r in rows}, key=order)
    ys = sorted({y(r) for r in rows}, key=order)
    grid = np.full((len(ys), len(xs)), np.nan)
    failed = np.zeros((len(ys), len(xs)), dtype=int)
    refused = np.zeros((len(ys), len(xs)), dtype=int)
    for r in rows:
        i, j = ys.index(y(r)), xs.index(x(r))
        if r["status"] == GOAL and math.isfinite(max_deviation(r)):
            grid[i, j] = np.nanmax([grid[i, j], max_deviation(r)])
        else:
            failed[i, j] += 1
            refused[i, j] += r["status"] == PLANNING_FAILED
    return xs, ys, grid, failed, refused


def _compared_plants(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The cases of the scenarios the sweep runs on more than one plant (nominal beside mismatch)."""
    plants: dict[str, set[str]] = {}
    for r in rows:
        plants.setdefault(Path(r["parameters"]["scenario"]).stem, set()).add(r["parameters"]["plant"])
    return [r for r in rows if len(plants[Path(r["parameters"]["scenario"]).stem]) > 1]


def plot_heatmaps(rows: list[dict[str, Any]], out_png: Path) -> Path:
    """Per controller: max deviation over mu x speed (every case) and over plant x speed (the
    scenarios run on more than one plant); a cell's cases that did not reach the goal are counted
    in it ('n not at goal'), not in its deviation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    controllers = sorted({r["parameters"]["controller"] for r in rows})
    speed = lambda r: float(r["parameters"]["speed_kmh"])  # noqa: E731
    views = [("road adhesion mu", _mu, lambda group: group),
             ("plant (scenarios run on both)", lambda r: r["parameters"]["plant"], _compared_plants)]
    fig, axes = plt.subplots(len(controllers), len(views), figsize=(6.5 * len(views), 3.4 * len(controllers)),
                             squeeze=False)
    for row_axes, controller in zip(axes, controllers, strict=True):
        group = [r for r in rows if r["parameters"]["controller"] == controller]
        for ax, (name, y, select) in zip(row_axes, views, strict=True):
            cases = select(group)
            if not cases:
                ax.set_axis_off()
                continue
            xs, ys, grid, failed, refused = _grid(cases, speed, y)
            image = ax.imshow(grid, cmap="YlOrRd", aspect="auto", origin="lower")
            for i in range(len(ys)):
                for j in range(len(xs)):
                    text = _fmt(grid[i, j], 2) if np.isfinite(grid[i, j]) else ""
                    if failed[i, j] > refused[i, j]:
                        text += f"\n{failed[i, j] - refused[i, j]} not at goal"
                    if refused[i, j]:
                        text += f"\n{refused[i, j]} refused"
                    ax.text(j, i, text.strip() or "-", ha="center", va="center", fontsize=7,
                            bbox={"facecolor": "white", "alpha": 0.7, "edgecolor": "none"})
            ax.set_xticks(range(len(xs)), [f"{v:g} km/h" for v in xs])
            ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else v for v in ys])
            ax.set_ylabel(name)
            ax.set_title(f"{controller.upper()}: max |lateral deviation| [m]")
            fig.colorbar(image, ax=ax)
    fig.tight_layout()
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=100)
    plt.close(fig)
    return out_png


def _relative(path: Path, start: Path) -> str:
    import os

    return os.path.relpath(path.resolve(), start.resolve())


def report_markdown(
    spec: SweepSpec, rows: list[dict[str, Any]], out: Path, report: Path, figures: Path,
) -> str:
    bounds = ", ".join(f"{c.upper()} {s:g} km/h {b} m" for (c, s), b in sorted(PAPER_MAX_DEVIATION_M.items()))
    lines = [
        "# Robustness sweep",
        "",
        f"Generated by `scripts/sweep {spec.file}` (commit {source_commit()}, Python "
        f"{platform.python_version()}, {platform.machine()}; the rows ran on commit(s) "
        f"{', '.join(sorted({r.get('commit', 'unknown') for r in rows})) or '-'}). Do not edit by hand.",
        "",
        spec.description,
        "",
        f"{len(rows)} of {len(spec.cases)} cases have a result. A case passes when it reaches the goal "
        f"without collision and within the paper's max lateral deviation for its controller and speed "
        f"({bounds}; section 5); without a bound, reaching the goal without collision passes. Every "
        "node runs with `config/params.yaml` (the planner: the corridor QP after the paper's smoothing, "
        "unless `planner.smoothing.optimizer` says otherwise)"
        + (f", and the spec's `set`: `{spec.parameter_overrides}`" if spec.parameter_overrides else "")
        + "; the lateral deviation is recomputed from each case's bag. Case labels: "
        "scenario/controller/speed/mu/plant/steering mode/noise seed.",
        "",
        "## Targets",
        "",
        *target_lines(rows),
        "",
        "## Per controller",
        "",
        *controller_table(rows),
        "",
        "## Per scenario",
        "",
        *scenario_table(rows),
        "",
        "## Max lateral deviation over road adhesion, plant mismatch and speed",
        "",
        "Each cell: the largest max |lateral deviation| of the cases in it that reached the goal "
        "(over the other axes), how many of its cases did not, and how many of those the planner "
        "refused; the plant view shows the scenarios the sweep runs on both plants. The tables' max "
        "dev is over every case that ran, at the goal or not.",
        "",
        f"![heatmaps]({_relative(figures / HEATMAP_FILE, report.parent)})",
        "",
        "## Every case",
        "",
        "| case | status | max dev [m] | RMS dev [m] | paper's bound [m] | passes | collisions "
        "| min clearance [m] | time to goal [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        m = r.get("metrics") or {}
        lines.append(
            f"| `{r['label']}` | {r['status']} | {_fmt(max_deviation(r))} "
            f"| {_fmt(m.get('rms_lateral_deviation_m'))} "
            f"| {paper_bound_m(r) or '-'} | {'yes' if passes(r) else '**no**'} | {m.get('collisions', '-')} "
            f"| {_fmt(m.get('min_clearance_m'), 2)} | {_fmt(m.get('time_to_goal_s'), 1)} |"
        )
    refused = [r for r in rows if r["status"] == PLANNING_FAILED]
    lines += ["", "## Worst cases", ""]
    if refused:
        lines += [f"The planner refused {len(refused)} case(s) (no controller ran): "
                  f"{', '.join(sorted({_stem(r) for r in refused}))}. The worst of the cases that ran:", ""]
    for r in worst_rows([r for r in rows if r["status"] != PLANNING_FAILED], WORST_CASES):
        figure = figure_path(out, r["case_id"])
        bag = f"bag `{r['bag']}` in the sweep's output" if r.get("bag") and (out / r["bag"]).exists() \
            else "bag removed (not among the kept worst cases)"
        lines.append(f"- `{r['label']}`: {r['status']}, max dev {_fmt(max_deviation(r))} m; {bag}; "
                     f"{r.get('message', '')}")
        if figure.exists():
            copy = figures / f"{r['case_id']}.png"
            if copy.resolve() != figure.resolve():
                shutil.copyfile(figure, copy)
            lines += ["", f"  ![{r['label']}]({_relative(copy, report.parent)})", ""]
    return "\n".join(lines) + "\n"


def write_report(spec: SweepSpec, rows: list[dict[str, Any]], out: Path, report: Path) -> Path:
    """The report's markdown at ``report``, its PNGs in ``figures/<report stem>/`` beside it."""
    figures = report.parent / "figures" / report.stem.lower()
    figures.mkdir(parents=True, exist_ok=True)
    if rows:
        plot_heatmaps(rows, figures / HEATMAP_FILE)
    report.write_text(report_markdown(spec, rows, out, report, figures), encoding="utf-8")
    return report
