"""The sweep report (markdown + PNG): per controller the pass rate against the paper's bounds,
the lateral-deviation statistics, collisions and time to goal; heatmaps of the max deviation over
mu x speed and over plant mismatch x speed; the worst cases with their bags and figures.

``docs/ROBUSTNESS.md`` is this report of ``config/sweeps/default.yaml`` (README, "Sweeps").
"""

from __future__ import annotations

import math
import platform
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from fdwev_tools.demo import PAPER_MAX_DEVIATION_M
from fdwev_tools.sweep.runner import GOAL, figure_path, max_deviation, worst_rows
from fdwev_tools.sweep.spec import SweepSpec

HEATMAP_FILE = "heatmaps.png"
#: The issue's targets (issue 15): the road of the reference cases (their speed: the scenario's own,
#: 30 km/h unless the scenario defines another), the park.
TARGET_MU = 0.85
TARGET_MPC_BOUND_M = 0.3
MISMATCH_SCENARIO = "park"
#: Worst cases listed in the report.
WORST_CASES = 8


def paper_bound_m(row: dict[str, Any]) -> float | None:
    """The paper's max lateral deviation for the case's controller and speed (section 5), if any."""
    p = row["parameters"]
    return PAPER_MAX_DEVIATION_M.get((p["controller"], float(p["speed_kmh"])))


def passes(row: dict[str, Any]) -> bool:
    """At the goal, no collision, and within the paper's bound (where the paper gives one)."""
    metrics = row.get("metrics") or {}
    bound = paper_bound_m(row)
    return (row["status"] == GOAL and metrics.get("collisions", 1) == 0
            and (bound is None or max_deviation(row) <= bound))


def _scenario(row: dict[str, Any]) -> Any:
    from fdwev_common.scenario import load_scenario

    return load_scenario(row["parameters"]["scenario"])


def _mu(row: dict[str, Any]) -> float:
    """The case's road adhesion: its override or its scenario's own."""
    mu = row["parameters"]["mu"]
    return _scenario(row).road_adhesion_mu if mu is None else float(mu)


def _at_own_speed(row: dict[str, Any]) -> bool:
    """The case runs at its scenario's set speed (the speed the scenario defines)."""
    return math.isclose(float(row["parameters"]["speed_kmh"]), _scenario(row).set_speed_kmh)


def target_lines(rows: list[dict[str, Any]]) -> list[str]:
    """The issue's targets, each met or missed with the cases that miss it."""
    def clean(r: dict[str, Any]) -> bool:
        return r["status"] == GOAL and (r.get("metrics") or {}).get("collisions", 1) == 0

    p = lambda r: r["parameters"]  # noqa: E731
    reference = [r for r in rows if math.isclose(_mu(r), TARGET_MU) and p(r)["plant"] == "nominal"
                 and _at_own_speed(r) and p(r)["controller"] in ("cc", "mpc")]
    mismatch = [r for r in rows if Path(p(r)["scenario"]).stem == MISMATCH_SCENARIO
                and p(r)["plant"] != "nominal" and math.isclose(_mu(r), TARGET_MU)
                and p(r)["controller"] in ("cc", "mpc") and paper_bound_m(r) is not None]
    modes = sorted({p(r)["steering_mode"] for r in reference}) or ["front"]
    targets = []
    for mode in modes:
        group = [r for r in reference if p(r)["steering_mode"] == mode]
        where = "" if modes == ["front"] else f", steering mode {mode}"
        targets += [
            (f"every scenario at mu {TARGET_MU}, nominal plant, at the scenario's speed (30 km/h unless it "
             f"defines another){where}: both controllers reach the goal without contact", group, clean),
            (f"the MPC within {TARGET_MPC_BOUND_M} m on every such case{where}",
             [r for r in group if p(r)["controller"] == "mpc"],
             lambda r: clean(r) and max_deviation(r) <= TARGET_MPC_BOUND_M),
        ]
    targets.append(
        (f"under plant mismatch on the {MISMATCH_SCENARIO} at mu {TARGET_MU}: both controllers within "
         "the paper's bounds",
         mismatch, passes),
    )
    lines = []
    for text, group, check in targets:
        misses = [r for r in group if not check(r)]
        verdict = "not tested (no such case)" if not group else "**missed**" if misses else "met"
        lines.append(f"- {text}: {verdict} ({len(group) - len(misses)}/{len(group)})")
        lines += [f"  - `{r['label']}`: {r['status']}, max dev {_fmt(max_deviation(r))} m"
                  + (f" (bound {paper_bound_m(r)} m)" if paper_bound_m(r) else "") for r in misses]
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
            f"| {sum(passes(r) for r in group)}/{len(group)} | {_fmt(stats[0])} | {_fmt(stats[1])} "
            f"| {_fmt(stats[2])} | {collisions} | {_fmt(float(np.median(times)) if times else None, 1)} |"
        )
    return lines


def scenario_table(rows: list[dict[str, Any]]) -> list[str]:
    """Per scenario, controller and steering mode: how many cases reach the goal and pass."""
    lines = [
        "| scenario | controller | steering mode | cases | at goal | pass (paper's bound) | max dev [m] "
        "| collisions |",
        "|---|---|---|---|---|---|---|---|",
    ]
    key = lambda r: (Path(r["parameters"]["scenario"]).stem, r["parameters"]["controller"],  # noqa: E731
                     r["parameters"]["steering_mode"])
    for scenario, controller, mode in sorted({key(r) for r in rows}):
        group = [r for r in rows if key(r) == (scenario, controller, mode)]
        deviations = [d for r in group if math.isfinite(d := max_deviation(r))]
        at_goal = sum(r["status"] == GOAL for r in group)
        worst = max(deviations) if deviations else None
        collisions = sum((r.get("metrics") or {}).get("collisions", 0) for r in group)
        lines.append(
            f"| {scenario} | {controller.upper()} | {mode} | {len(group)} | {at_goal} "
            f"| {sum(passes(r) for r in group)}/{len(group)} | {_fmt(worst)} | {collisions} |"
        )
    return lines


def _grid(
    rows: list[dict], x: Callable[[dict], Any], y: Callable[[dict], Any],
) -> tuple[list, list, np.ndarray, np.ndarray]:
    """On the grid of ``x`` by ``y`` values: the largest max deviation of the cases in a cell that
    reached the goal (over the other axes), and how many in it did not."""
    xs = sorted({x(r) for r in rows}, key=str)
    ys = sorted({y(r) for r in rows}, key=str)
    grid = np.full((len(ys), len(xs)), np.nan)
    failed = np.zeros((len(ys), len(xs)), dtype=int)
    for r in rows:
        i, j = ys.index(y(r)), xs.index(x(r))
        if r["status"] == GOAL:
            grid[i, j] = np.nanmax([grid[i, j], max_deviation(r)])
        else:
            failed[i, j] += 1
    return xs, ys, grid, failed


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
    speed = lambda r: f"{r['parameters']['speed_kmh']:g} km/h"  # noqa: E731
    views = [("mu (own: the scenario's)", lambda r: "own" if r["parameters"]["mu"] is None
              else f"{r['parameters']['mu']:g}", lambda group: group),
             ("plant (scenarios run on both)", lambda r: r["parameters"]["plant"], _compared_plants)]
    fig, axes = plt.subplots(len(controllers), len(views), figsize=(5.5 * len(views), 3.2 * len(controllers)),
                             squeeze=False)
    for row_axes, controller in zip(axes, controllers, strict=True):
        group = [r for r in rows if r["parameters"]["controller"] == controller]
        for ax, (name, y, select) in zip(row_axes, views, strict=True):
            cases = select(group)
            if not cases:
                ax.set_axis_off()
                continue
            xs, ys, grid, failed = _grid(cases, speed, y)
            image = ax.imshow(grid, cmap="YlOrRd", aspect="auto", origin="lower")
            for i in range(len(ys)):
                for j in range(len(xs)):
                    text = _fmt(grid[i, j], 2) if np.isfinite(grid[i, j]) else ""
                    if failed[i, j]:
                        text += f"\n{failed[i, j]} not at goal"
                    ax.text(j, i, text.strip() or "-", ha="center", va="center", fontsize=8,
                            bbox={"facecolor": "white", "alpha": 0.7, "edgecolor": "none"})
            ax.set_xticks(range(len(xs)), xs)
            ax.set_yticks(range(len(ys)), ys)
            ax.set_ylabel(name)
            ax.set_title(f"{controller.upper()}: max |lateral deviation| [m]")
            fig.colorbar(image, ax=ax)
    fig.tight_layout()
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=100)
    plt.close(fig)
    return out_png


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True, cwd=Path(__file__).parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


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
        f"Generated by `scripts/sweep {spec.file}` (commit {_commit()}, Python {platform.python_version()}, "
        f"{platform.machine()}). Do not edit by hand.",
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
        "(over the other axes), and how many of its cases did not; the plant view shows the "
        "scenarios the sweep runs on both plants.",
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
    lines += ["", "## Worst cases", ""]
    for r in worst_rows(rows, WORST_CASES):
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
