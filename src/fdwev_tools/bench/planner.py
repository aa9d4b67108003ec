"""Planner benchmark: APF variants and the paths (paper's smoothing, corridor QP) on random parks.

``scripts/bench_planner [--seed N] [--per-category N] [--park-repeats N]`` runs :func:`main`.

Parks: the seeded random parks of :mod:`fdwev_common.random_park` (four categories). Whether a
collision-free path exists is decided independently of the APF by a grid search: 0.25 m cells
whose centre clears every inflated circle by half a cell diagonal, 8-connected, start and goal in
the same component.

Reported per method: goal-reach rate over the parks where a path exists (standard APF; improved
APF as printed in the paper, i.e. without escape; improved APF with the boundary-following
escape, the planner's default). Then the full planner (APF + smoothing + speed profile +
clearance check) on the same parks three times: with the paper's path (``smoothing.optimizer:
none``), with the corridor QP after it (``corridor_qp``, this project's addition) as configured,
and with its sparse curvature term on (``SPARSE_TERM``): acceptance, the
rejections, how the accepted smoothings were found (first fit, wider or narrower fit spacing,
pushed fit samples, cut walk detours), the optimiser's fallbacks, planning time p50/p95/max, and
over the accepted paths the minimum footprint clearance, peak curvature and the wiggle of
straight-allowed sections (:mod:`fdwev_planning.path_quality`). Last the park scenario with
all three paths: planning time, length, peak and integrated kappa^2, peak kappa rate, min clearance, the
wiggle over the first 60 m and over its straight-allowed sections. Times are wall-clock on this
machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from collections import defaultdict

import numpy as np
from scipy import ndimage

from fdwev_common.random_park import CATEGORIES, random_park
from fdwev_common.scenario import CircleObstacle, Pose2D, Scenario, load_scenario
from fdwev_common.vehicle_params import VehicleParams, load_vehicle_params
from fdwev_planning.apf import plan_apf
from fdwev_planning.path_quality import path_quality, prefix_wiggle_m
from fdwev_planning.planner import (
    PlannerConfig,
    PlanResult,
    clearance_requirement,
    inflate,
    inflation_radius_m,
    plan,
)

#: Standard APF's repulsive gain: its field lacks the d_goal^2 factor, so it needs a larger eta
#: for the same avoidance distance; 20 keeps it off the inflated circles in the random parks.
STANDARD_REPULSIVE_GAIN = 20.0


def make_park(category: str, rng: np.random.Generator, index: int, inflation: float) -> Scenario:
    """A seeded random park (:mod:`fdwev_common.random_park`) as a scenario."""
    park = random_park(category, rng, inflation)
    return Scenario(
        name=f"{category}_{index}", start=Pose2D(*park.start_m, 0.0), goal=Pose2D(*park.goal_m, 0.0),
        obstacles=tuple(CircleObstacle(*o) for o in park.obstacles), road_adhesion_mu=0.85,
        set_speed_kmh=30.0, initial_speed_mps=8.33, bounds_m=park.bounds_m, goal_tolerance_m=1.5,
        time_limit_s=60.0, source="bench",
    )


def path_exists(scenario: Scenario, inflation: float, cell_m: float = 0.25) -> bool:
    """Grid search, independent of the APF: is there an 8-connected free path start -> goal?"""
    x0, y0, x1, y1 = (b + s * inflation for b, s in zip(scenario.bounds_m, (1, 1, -1, -1), strict=True))
    xs = np.arange(x0, x1 + 1e-9, cell_m)
    ys = np.arange(y0, y1 + 1e-9, cell_m)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = np.ones(gx.shape, dtype=bool)
    for o in scenario.obstacles:
        free &= np.hypot(gx - o.x_m, gy - o.y_m) > o.radius_m + inflation + 0.5 * math.sqrt(2.0) * cell_m
    labels, _ = ndimage.label(free, structure=np.ones((3, 3)))

    def cell(p: Pose2D) -> int:
        i, j = round((p.x_m - x0) / cell_m), round((p.y_m - y0) / cell_m)
        return int(labels[min(max(i, 0), len(xs) - 1), min(max(j, 0), len(ys) - 1)])

    a, b = cell(scenario.start), cell(scenario.goal)
    return a != 0 and a == b


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


#: The corridor QP's sparse curvature term on (its weight, and the rounds and curvature-rate
#: weight it needs; :mod:`fdwev_planning.path_optimizer`, step 3).
SPARSE_TERM = {"sparse_curvature_weight_1pm2": 0.003, "curvature_rate_weight_m2": 400.0, "iterations": 6}
#: The paths compared: the paper's (``smoothing.optimizer: none``) and this project's addition,
#: as configured and with the sparse term: the optimizer and corridor-QP overrides.
PATHS: dict[str, tuple[str, dict]] = {
    "paper's smoothing": ("none", {}),
    "corridor QP": ("corridor_qp", {}),
    "corridor QP, sparse": ("corridor_qp", SPARSE_TERM),
}
PAPER_PATH = "paper's smoothing"
#: The park's stretch over which the straight first leg's wiggle is reported [m].
PARK_STRAIGHT_M = 60.0


def path_config(config: PlannerConfig, optimizer: str, corridor_qp: dict | None = None) -> PlannerConfig:
    return dataclasses.replace(
        config, smoothing=dataclasses.replace(config.smoothing, optimizer=optimizer),
        corridor_qp=dataclasses.replace(config.corridor_qp, **(corridor_qp or {})),
    )


def rejection_kind(reason: str) -> str:
    return ("curvature above 1/R_min" if "curvature" in reason
            else "body clearance below the required" if "brings the body" in reason
            else "mass centre closer than the vehicle radius" if "circle radius" in reason
            else "APF blocked or failed" if reason.startswith("APF")
            else reason[:60])


@dataclasses.dataclass
class PathStats:
    """The full planner's figures over the random parks for one of PATHS."""

    accepted: list[bool] = dataclasses.field(default_factory=list)
    times_ms: list[float] = dataclasses.field(default_factory=list)
    clearances: list[float] = dataclasses.field(default_factory=list)
    curvatures: list[float] = dataclasses.field(default_factory=list)
    wiggles: list[float] = dataclasses.field(default_factory=list)
    rejections: dict[str, int] = dataclasses.field(default_factory=lambda: defaultdict(int))
    retries: dict[str, int] = dataclasses.field(default_factory=lambda: defaultdict(int))
    fallbacks: dict[str, int] = dataclasses.field(default_factory=lambda: defaultdict(int))

    def add(self, scenario: Scenario, result: PlanResult, time_ms: float, vehicle: VehicleParams,
            config: PlannerConfig) -> None:
        self.accepted.append(result.success)
        self.times_ms.append(time_ms)
        d = result.diagnostics
        if d.optimizer_fell_back:
            self.fallbacks[d.optimizer_result.split(": ", 1)[1][:70]] += 1
        if not result.success:
            self.rejections[rejection_kind(result.reason)] += 1
            return
        assert result.path is not None
        requirement = clearance_requirement(scenario.obstacles, scenario.bounds_m, vehicle, config)
        self.clearances.append(d.min_footprint_clearance_m)
        self.curvatures.append(d.max_abs_curvature_1pm)
        self.wiggles.append(path_quality(result.path, requirement).straight_section_wiggle_m)
        self.retries["accepted at once"] += int(d.smoothing_attempts == 1)
        self.retries["wider spacing"] += int(d.fit_spacing_m > config.smoothing.fit_spacing_m)
        self.retries["narrower spacing"] += int(d.fit_spacing_m < config.smoothing.fit_spacing_m)
        self.retries["pushed fit samples"] += int(d.clearance_pushes > 0)
        self.retries["detours cut"] += int(d.detours_removed)


def print_path_stats(label: str, stats: PathStats, config: PlannerConfig) -> None:
    ok = stats.accepted
    print(f"{label}: full planner acceptance (APF + smoothing + speed + clearance >= "
          f"{config.required_footprint_clearance_m} m) {100.0 * np.mean(ok):.1f}% ({sum(ok)}/{len(ok)})")
    for reason, count in sorted(stats.rejections.items(), key=lambda kv: -kv[1])[:6]:
        print(f"{'':<4}rejected {count}: {reason}")
    for reason, count in sorted(stats.fallbacks.items(), key=lambda kv: -kv[1])[:6]:
        print(f"{'':<4}optimiser fell back to the paper's path {count}: {reason}")
    print(f"{'':<4}accepted smoothings: " + ", ".join(f"{k} {v}" for k, v in stats.retries.items()))
    print(f"{'':<4}planning time: p50 {percentile(stats.times_ms, 50):.1f} ms, "
          f"p95 {percentile(stats.times_ms, 95):.1f} ms, max {max(stats.times_ms, default=math.nan):.1f} ms")
    if stats.clearances:
        print(f"{'':<4}accepted paths: min footprint clearance {min(stats.clearances):.2f} m "
              f"(p5 {percentile(stats.clearances, 5):.2f} m), peak curvature max {max(stats.curvatures):.3f} "
              f"1/m (p50 {percentile(stats.curvatures, 50):.3f} 1/m), straight-section wiggle p50 "
              f"{percentile(stats.wiggles, 50):.2f} m (p95 {percentile(stats.wiggles, 95):.2f} m)")


def print_park(vehicle: VehicleParams, configs: dict[str, PlannerConfig], repeats: int) -> None:
    park = load_scenario("park")
    print(f"park scenario ({repeats} plans each for the times):")
    print(f"{'path':<20}{'ok':>4}{'p50 [ms]':>10}{'p95 [ms]':>10}{'length [m]':>12}{'peak k [1/m]':>14}"
          f"{'int k^2 [1/m]':>15}{'peak dk/ds':>12}{'min clear [m]':>15}"
          f"{f'wiggle {PARK_STRAIGHT_M:g} m':>13}{'straight wiggle [m]':>21}{'optimiser':>12}")
    for label, config in configs.items():
        times, last = [], None
        for _ in range(repeats):
            t = time.perf_counter()
            last = plan(park, vehicle, config)
            times.append(1e3 * (time.perf_counter() - t))
        assert last is not None and last.path is not None
        q = path_quality(last.path, clearance_requirement(park.obstacles, park.bounds_m, vehicle, config))
        print(f"{label:<20}{'yes' if last.success else 'no':>4}{percentile(times, 50):>10.1f}"
              f"{percentile(times, 95):>10.1f}{q.length_m:>12.1f}{q.peak_curvature_1pm:>14.4f}"
              f"{q.integrated_curvature_sq_1pm:>15.4f}{q.peak_curvature_rate_1pm2:>12.4f}"
              f"{q.min_footprint_clearance_m:>15.2f}{prefix_wiggle_m(last.path, PARK_STRAIGHT_M):>13.3f}"
              f"{q.straight_section_wiggle_m:>21.3f}{last.diagnostics.optimizer_result[:40]:>12}")
    print(f"required min footprint clearance {PlannerConfig().required_footprint_clearance_m:g} m")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bench_planner", description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=2024, help="seed of the random parks")
    parser.add_argument("--per-category", type=int, default=60, help="random parks per category")
    parser.add_argument("--park-repeats", type=int, default=50, help="plans of the park for its times")
    args = parser.parse_args(argv)
    if args.per_category < 1 or args.park_repeats < 1:
        parser.error("--per-category and --park-repeats must be >= 1")

    vehicle = load_vehicle_params()
    config = PlannerConfig()
    configs = {label: path_config(config, *settings) for label, settings in PATHS.items()}
    inflation = inflation_radius_m(vehicle, config)
    standard = dataclasses.replace(config.apf, method="standard", escape_enabled=False,
                                   repulsive_gain=STANDARD_REPULSIVE_GAIN)
    improved_plain = dataclasses.replace(config.apf, escape_enabled=False)
    methods = {"standard APF": standard, "improved APF (paper, no escape)": improved_plain,
               "improved APF + escape (planner)": config.apf}
    rng = np.random.default_rng(args.seed)
    reached: dict[str, dict[str, list[bool]]] = {m: defaultdict(list) for m in methods}
    failures: dict[str, dict[str, int]] = {m: defaultdict(int) for m in methods}
    stats = {label: PathStats() for label in configs}
    higher_peak: dict[str, int] = defaultdict(int)
    no_path = 0
    no_path_reported = 0
    total = 0
    for category in CATEGORIES:
        for k in range(args.per_category):
            scenario = make_park(category, rng, k, inflation)
            total += 1
            exists = path_exists(scenario, inflation)
            if not exists:
                no_path += 1
                result = plan(scenario, vehicle, config)
                no_path_reported += int(not result.success)
                continue
            inflated = inflate(scenario.obstacles, inflation)
            x0, y0, x1, y1 = scenario.bounds_m
            walk_bounds = (x0 + inflation, y0 + inflation, x1 - inflation, y1 - inflation)
            start, goal = (scenario.start.x_m, scenario.start.y_m), (scenario.goal.x_m, scenario.goal.y_m)
            for name, apf_config in methods.items():
                apf = plan_apf(start, goal, inflated, walk_bounds, apf_config)
                reached[name][category].append(apf.reached)
                if not apf.reached:
                    failures[name][apf.status.value] += 1
            peaks = {}
            for label, path_cfg in configs.items():
                t = time.perf_counter()
                result = plan(scenario, vehicle, path_cfg)
                stats[label].add(scenario, result, 1e3 * (time.perf_counter() - t), vehicle, path_cfg)
                peaks[label] = result.diagnostics.max_abs_curvature_1pm if result.success else math.nan
            paper_peak = peaks[PAPER_PATH]
            for label, peak in peaks.items():
                higher_peak[label] += int(peak > paper_peak + 1e-9)

    print(f"bench_planner: seed {args.seed}, {total} parks ({args.per_category} per category), "
          f"inflation {inflation:.2f} m (vehicle circle {vehicle.circle_radius_m:.2f} m + margin "
          f"{config.safety_margin_m:.2f} m)")
    print(f"parks without a collision-free path (grid search): {no_path}; planner reported failure "
          f"on {no_path_reported} of them")
    print(f"standard APF repulsive gain {STANDARD_REPULSIVE_GAIN}, improved {config.apf.repulsive_gain}; "
          f"Q* {config.apf.influence_range_m} m, step {config.apf.step_m} m")
    header = f"{'goal-reach rate where a path exists':<36}" + "".join(f"{c:>20}" for c in CATEGORIES)
    print(header + f"{'all':>10}")
    for name in methods:
        cells = []
        everything: list[bool] = []
        for category in CATEGORIES:
            values = reached[name][category]
            everything += values
            rate = f"{100.0 * np.mean(values):6.1f}% ({sum(values)}/{len(values)})" if values else "n/a"
            cells.append(rate)
        print(f"{name:<36}" + "".join(f"{c:>20}" for c in cells) + f"{100.0 * np.mean(everything):9.1f}%")
        if failures[name]:
            print(f"{'':<4}failures: " + ", ".join(f"{k} {v}" for k, v in sorted(failures[name].items())))
    for label, path_cfg in configs.items():
        print_path_stats(label, stats[label], path_cfg)
    for label in configs:
        if label != PAPER_PATH:
            print(f"parks accepted on both where the peak curvature of '{label}' is above the paper's "
                  f"path's: {higher_peak[label]}")
    print_park(vehicle, configs, args.park_repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
