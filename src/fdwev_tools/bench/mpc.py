"""Solve time of one MPC tick (issue 6, item 4): OSQP against cvxpy and the closed form.

Run: ``scripts/bench_mpc``.

1. States: the MPC drives the paper's linear 2-DOF model in closed loop
   (:func:`fdwev_control.linear_closed_loop.simulate`, 0.02 s control period, fuzzy preview)
   over full scenarios: the park scenario's planned path (``config/scenarios/park.yaml``,
   improved APF + smoothing) at the constant speed its tightest bend allows
   (0.65 sqrt(g mu / kappa_max)), and an S-curve (one sine period of curvature) at 50 km/h.
   The sequence of tracker inputs is recorded.
2. OSQP tick: a fresh :class:`MpcTracker` replays the recorded inputs in order (so warm starts
   and u(k-1) are those of the closed loop; the replay's commands are checked to be identical);
   each ``step`` is timed: yaw-rate preview + model rebuild + ZOH discretisation + condensing +
   OSQP update and solve + command.
3. The same tick through cvxpy: the same model update and condensing, then the QP rebuilt as a
   cvxpy problem and solved with Clarabel (hard problem first, soft if infeasible, as the
   OSQP path does).
4. The unconstrained closed form dU = 1/2 N^-1 M after the same model update and condensing.

Each is repeated (``--repeats``) to give the spread of p50/p95/p99 over repeats. Printed: times,
ratios to OSQP, and the largest differences between the solutions (over all ticks, and for the
closed form over the ticks where no constraint is active). Wall-clock timings depend on the
machine's load, which is printed.

Before and after (issue 16): the OSQP tick's p50/p99 are printed beside those of the code
before the compiled prediction and condensing, which is not kept: :data:`BEFORE_FIGURES` holds
the figures this bench printed for it (``--record-figures``), measured on the development
machine in the same session just before the change, with the load average then. Target: tick
p50 <= 0.12 ms and p99 <= 0.5 ms, commands identical to the code before within 1e-12 rad
(``tests/test_mpc_tick_commands_match_reference.py``).

Same run, same machine (``--baseline-src DIR``, e.g. the ``src`` of a git worktree at an older
commit): the recorded inputs are replayed through this checkout's tracker and through the one
importable from DIR, each replay a fresh process, the two alternating ``--repeats`` times
(:func:`compare_with_baseline`): both ticks' p50/p99 (median and range over the repeats), their
ratio, and the largest difference between the two checkouts' commands. ``--breakdown`` prints
where a tick's time goes, stage by stage (:func:`print_tick_breakdown`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PERIOD_S = 0.02
#: The OSQP tick's figures of the code before the compiled condensing (module docstring).
BEFORE_FIGURES = Path(__file__).with_name("mpc_tick_before.json")
#: Issue 16's targets for the OSQP tick [ms].
TARGET_P50_MS, TARGET_P99_MS = 0.12, 0.5
#: Keys of :func:`scenarios` in a figures file.
SCENARIO_KEYS = ("park", "s_curve")


@dataclass
class Scenario:
    name: str
    path: object
    speed_mps: float


def scenarios() -> list[Scenario]:
    from fdwev_common.scenario import load_scenario
    from fdwev_common.vehicle_params import GRAVITY_MPS2, load_vehicle_params
    from fdwev_planning.planner import plan

    vehicle = load_vehicle_params()
    park = load_scenario("park")
    result = plan(park, vehicle, set_speed_kmh=30.0)
    if not result.success:
        sys.exit(f"bench_mpc: planning the park scenario failed: {result.reason}")
    kappa_max = float(np.max(np.abs(result.path.curvature)))
    park_speed = 0.65 * math.sqrt(GRAVITY_MPS2 * park.road_adhesion_mu / kappa_max)

    speed = 50.0 / 3.6
    path, kappa = s_curve_path(speed, periods=2)
    return [
        Scenario(f"park path ({result.path.length_m:.0f} m, max |kappa| {kappa_max:.3f} 1/m) "
                 f"at {park_speed:.2f} m/s", result.path, park_speed),
        Scenario(f"S-curve (2 sine periods, max |kappa| {kappa:.4f} 1/m) at 50 km/h", path, speed),
    ]


def s_curve_path(speed_mps: float, periods: int):
    """(path, peak curvature): 20 m straight, ``periods`` sine periods of curvature of 60 m each
    peaking at 0.65^2 g mu / V^2 (mu 0.85), 25 m straight."""
    from fdwev_common.path_geometry import ReferencePath
    from fdwev_common.vehicle_params import GRAVITY_MPS2

    kappa = 0.65**2 * GRAVITY_MPS2 * 0.85 / speed_mps**2
    step = 0.25
    curved_m = 60.0 * periods
    s = np.arange(0.0, 20.0 + curved_m + 25.0, step)
    curvature = np.where(
        (s >= 20.0) & (s < 20.0 + curved_m), kappa * np.sin(2.0 * math.pi * (s - 20.0) / 60.0), 0.0
    )
    yaw = np.concatenate(([0.0], np.cumsum(curvature[:-1] * step)))
    x = np.concatenate(([0.0], np.cumsum(np.cos(yaw[:-1]) * step)))
    y = np.concatenate(([0.0], np.cumsum(np.sin(yaw[:-1]) * step)))
    return ReferencePath(x, y, yaw, curvature), kappa


class Recorder:
    """Passes calls to the tracker, keeping inputs and outputs."""

    def __init__(self, tracker) -> None:
        self.tracker = tracker
        self.name = tracker.name
        self.inputs: list = []
        self.outputs: list = []

    def reset(self, angle: float) -> None:
        self.tracker.reset(angle)

    def step(self, inp):
        out = self.tracker.step(inp)
        self.inputs.append(inp)
        self.outputs.append(out)
        return out


def percentiles_ms(samples_s: list[float]) -> np.ndarray:
    return np.percentile(np.asarray(samples_s) * 1e3, [50, 95, 99])


def spread(rows: list[np.ndarray]) -> str:
    """'p50 a [lo-hi]  p95 ...' over repeats (median and range)."""
    table = np.array(rows)
    parts = []
    for j, label in enumerate(("p50", "p95", "p99")):
        col = table[:, j]
        parts.append(f"{label} {statistics.median(col):7.3f} [{col.min():.3f}-{col.max():.3f}]")
    return "  ".join(parts) + " ms"


def bench_scenario(sc: Scenario, repeats: int, sensing_delay_s: float = 0.0,
                   actuator_delay_s: float = 0.0, baseline_src: Path | None = None,
                   tick_only: bool = False, breakdown: bool = False) -> dict[str, float]:
    from fdwev_common.vehicle_params import load_vehicle_params
    from fdwev_control.linear_closed_loop import simulate
    from fdwev_control.mpc_controller import MpcConfig, MpcTracker
    from fdwev_control.mpc_cvxpy import solve_with_cvxpy
    from fdwev_control.mpc_model import preview_yaw_rate_demand
    from fdwev_control.mpc_qp import CondensedQpBuilder, unconstrained_input_changes

    vehicle = load_vehicle_params()
    # With delays the tick includes the delay compensation's state prediction (mpc_controller).
    config = MpcConfig(sensing_delay_s=sensing_delay_s, actuator_delay_s=actuator_delay_s)
    recorder = Recorder(MpcTracker(vehicle, config))
    result = simulate(recorder, sc.path, vehicle, sc.speed_mps, duration_s=sc.path.length_m / sc.speed_mps)
    inputs = recorder.inputs
    print(f"\n== {sc.name}: {len(inputs)} ticks, closed-loop max |lateral deviation| "
          f"{np.max(np.abs(result.lateral_deviation_m)):.3f} m")

    osqp_rows, cvx_rows, closed_rows = [], [], []
    for _ in range(repeats):
        # OSQP: replay the closed loop's inputs through a fresh tracker, timing each tick.
        tracker = MpcTracker(vehicle, config)
        tracker.reset(0.0)
        times, qps, solutions, outputs, initial = [], [], [], [], []
        for inp in inputs:
            start = time.perf_counter()
            out = tracker.step(inp)
            times.append(time.perf_counter() - start)
            outputs.append(out)
            qps.append(tracker.last_qp)
            solutions.append(tracker.last_solution)
            initial.append((tracker.last_initial_state, tracker.last_initial_arc_length_m))
        osqp_rows.append(percentiles_ms(times))
        identical = all(a.front_wheel_angle_rad == b.front_wheel_angle_rad
                        for a, b in zip(outputs, recorder.outputs, strict=True))
        if tick_only:
            continue

        # cvxpy and closed form: the same model update + condensing, then their own solve.
        builder = CondensedQpBuilder(tracker.bicycle, config)
        cvx_times, closed_times = [], []
        diff_cvx = diff_cvx_first = diff_closed_free = diff_closed_all = 0.0
        cvx_fail = 0
        for inp, qp, sol, (state, arc_length_m) in zip(inputs, qps, solutions, initial, strict=True):
            if qp is None or sol is None or not sol.accepted:
                continue  # a tick that did not solve (first tick's state is the same for all)
            p = inp.preview

            # From the OSQP tick's initial state (after its delay prediction, which is not timed
            # here: with delays this favours cvxpy and the closed form by that prediction's cost).
            def condense(state=state, arc_length_m=arc_length_m, p=p, inp=inp, qp=qp, builder=builder):
                demand = preview_yaw_rate_demand(
                    inp.path, arc_length_m, inp.vx_mps, config.sample_time_s, config.prediction_horizon
                )
                return builder.build(state, qp.previous_steer_rad, inp.vx_mps, p.preview_distance_m, demand)

            start = time.perf_counter()
            qp_c = condense()
            ref = solve_with_cvxpy(qp_c, allow_slack=False)
            if ref.status != "optimal":
                ref = solve_with_cvxpy(qp_c, allow_slack=True)
            cvx_times.append(time.perf_counter() - start)

            start = time.perf_counter()
            qp_f = condense()
            closed = unconstrained_input_changes(qp_f.hessian_n, qp_f.gradient_m)
            closed_times.append(time.perf_counter() - start)

            if ref.status != "optimal":
                cvx_fail += 1
            else:
                diff_cvx = max(diff_cvx, float(np.max(np.abs(sol.input_changes - ref.input_changes))))
                diff_cvx_first = max(diff_cvx_first, abs(float(sol.input_changes[0] - ref.input_changes[0])))
            gap = float(np.max(np.abs(sol.input_changes - closed)))
            diff_closed_all = max(diff_closed_all, gap)
            if not qp.active_constraints(sol.input_changes, sol.slack):
                diff_closed_free = max(diff_closed_free, gap)
        cvx_rows.append(percentiles_ms(cvx_times))
        closed_rows.append(percentiles_ms(closed_times))

    iterations = np.array([s.iterations for s in solutions if s is not None])
    active = sum(bool(qp.active_constraints(s.input_changes, s.slack))
                 for qp, s in zip(qps, solutions, strict=True) if s is not None and s.accepted)
    fallbacks = sum(o.fallback_used for o in outputs)
    soft = sum(s.hard_infeasible for s in solutions if s is not None)
    print(f"replayed commands identical to the closed loop: {'yes' if identical else 'NO'}; "
          f"fallbacks {fallbacks}; ticks with an active constraint {active}/{len(inputs)}; "
          f"hard problem infeasible (slack used) {soft}")
    print(f"OSQP iterations per tick: p50 {np.median(iterations):.0f}, "
          f"p99 {np.percentile(iterations, 99):.0f}, max {iterations.max()}")
    print(f"  OSQP tick (model update + QP):   {spread(osqp_rows)}")
    p50 = statistics.median(r[0] for r in osqp_rows)
    p99 = statistics.median(r[2] for r in osqp_rows)
    if not tick_only:
        print(f"  cvxpy/Clarabel (rebuilt):        {spread(cvx_rows)}")
        print(f"  closed form 1/2 N^-1 M:          {spread(closed_rows)}")
        print(f"  ratio p50 cvxpy/OSQP {statistics.median(r[0] for r in cvx_rows) / p50:.1f}x, "
              f"closed form/OSQP {statistics.median(r[0] for r in closed_rows) / p50:.2f}x")
        print(f"  largest |dU_OSQP - dU_cvxpy|: {diff_cvx:.2e} rad (first move {diff_cvx_first:.2e} rad)"
              f"{f'; cvxpy failed on {cvx_fail} ticks' if cvx_fail else ''}")
        print(f"  largest |dU_OSQP - dU_closed form|: {diff_closed_free:.2e} rad on ticks with no active "
              f"constraint, {diff_closed_all:.2e} rad over all ticks (the constraints at work)")
    if breakdown:
        print_tick_breakdown(inputs, config, repeats)
    if baseline_src is not None:
        delays = {"sensing_delay_s": sensing_delay_s, "actuator_delay_s": actuator_delay_s}
        compare_with_baseline(inputs, baseline_src, repeats, delays)
    return {"p50": p50, "p99": p99}


#: The stages of a tick that :func:`print_tick_breakdown` times, in tick order.
BREAKDOWN_STAGES = (
    "delay compensation", "yaw-rate preview", "QP build (model, prediction, condensing)",
    "OSQP update (P, A, q, l, u)", "OSQP warm start", "OSQP solve",
    "solver glue (OSQP data, result, objective)", "active constraint groups",
)


class TimedProxy:
    """An object's attributes, some of them replaced (by timed versions of its methods)."""

    def __init__(self, target: object, replaced: dict[str, object]) -> None:
        self._target = target
        self.__dict__.update(replaced)

    def __getattr__(self, name: str) -> object:
        return getattr(self._target, name)


def print_tick_breakdown(inputs: list, config, repeats: int) -> None:
    """Where a tick's time goes: each stage's time per tick (summed when a tick solves twice),
    median over the ticks of all repeats, and the rest of the tick (the tracker's own glue: input
    check, state, plan, clipping, command). The timers add a little to each."""
    from fdwev_common.vehicle_params import load_vehicle_params
    from fdwev_control import mpc_controller
    from fdwev_control.mpc_controller import MpcTracker
    from fdwev_control.mpc_qp import CondensedQp

    per_tick: dict[str, float] = {}

    def timed(stage: str, function):
        def call(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                per_tick[stage] = per_tick.get(stage, 0.0) + time.perf_counter() - start
        return call

    rows: dict[str, list[float]] = {stage: [] for stage in ("tick", *BREAKDOWN_STAGES, "rest")}
    preview, active = mpc_controller.preview_yaw_rate_demand, CondensedQp.active_constraints
    mpc_controller.preview_yaw_rate_demand = timed(BREAKDOWN_STAGES[1], preview)
    CondensedQp.active_constraints = timed(BREAKDOWN_STAGES[7], active)
    osqp_stages = BREAKDOWN_STAGES[3:6]
    try:
        for _ in range(repeats):
            tracker = MpcTracker(load_vehicle_params(), config)
            tracker.reset(0.0)
            tracker.step(inputs[0])  # sets OSQP up (not timed)
            tracker._compensate_delays = timed(BREAKDOWN_STAGES[0], tracker._compensate_delays)
            tracker._builder.build = timed(BREAKDOWN_STAGES[2], tracker._builder.build)
            tracker._solver.solve = timed("solver", tracker._solver.solve)
            # The extension solver's methods are read-only: a proxy times them.
            wrapper = tracker._solver._solver
            wrapper._solver = TimedProxy(wrapper._solver, {
                "update_data_vec": timed(BREAKDOWN_STAGES[3], wrapper._solver.update_data_vec),
                "update_data_mat": timed(BREAKDOWN_STAGES[3], wrapper._solver.update_data_mat),
                "warm_start": timed(BREAKDOWN_STAGES[4], wrapper._solver.warm_start),
                "solve": timed(BREAKDOWN_STAGES[5], wrapper._solver.solve),
            })
            for inp in inputs[1:]:
                per_tick.clear()
                start = time.perf_counter()
                tracker.step(inp)
                tick = time.perf_counter() - start
                rows["tick"].append(tick)
                osqp_time = sum(per_tick.get(stage, 0.0) for stage in osqp_stages)
                per_tick[BREAKDOWN_STAGES[6]] = per_tick.pop("solver", 0.0) - osqp_time
                for stage in BREAKDOWN_STAGES:
                    rows[stage].append(per_tick.get(stage, 0.0))
                rows["rest"].append(tick - sum(per_tick.values()))
    finally:
        mpc_controller.preview_yaw_rate_demand = preview
        CondensedQp.active_constraints = active
    tick_median = statistics.median(rows["tick"])
    print(f"  tick breakdown (median per tick over {len(rows['tick'])} ticks, timers included):")
    for stage, samples in rows.items():
        median = statistics.median(samples)
        print(f"    {stage:42s} {median * 1e3:6.3f} ms  {100.0 * median / tick_median:5.1f} %")


def print_against_before(key: str, now: dict[str, float]) -> None:
    """The tick's p50/p99 beside the code before's recorded figures, and the target."""
    before = json.loads(BEFORE_FIGURES.read_text())
    old = before[key]
    load = " ".join(f"{x:.2f}" for x in before["load_average_end"])
    print(f"  OSQP tick now:    p50 {now['p50']:.3f} ms, p99 {now['p99']:.3f} ms")
    print(f"  code before (recorded, {before['repeats']} repeats, load average then {load}): "
          f"p50 {old['p50']:.3f} ms, p99 {old['p99']:.3f} ms; ratio before/now p50 "
          f"{old['p50'] / now['p50']:.2f}x, p99 {old['p99'] / now['p99']:.2f}x")
    met = now["p50"] <= TARGET_P50_MS and now["p99"] <= TARGET_P99_MS
    verdict = "met" if met else "NOT met"
    print(f"  target tick p50 <= {TARGET_P50_MS} ms, p99 <= {TARGET_P99_MS} ms: {verdict}")


#: One replay in a fresh process (argv: the pickled inputs, the config's delays as JSON): the
#: tracker of whatever checkout ``PYTHONPATH`` leads to; prints the tick times [s] and commands.
REPLAY_SCRIPT = """
import json, pickle, sys, time
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.mpc_controller import MpcConfig, MpcTracker
with open(sys.argv[1], "rb") as f:
    inputs = pickle.load(f)
tracker = MpcTracker(load_vehicle_params(), MpcConfig(**json.loads(sys.argv[2])))
tracker.reset(0.0)
times, commands = [], []
for inp in inputs:
    start = time.perf_counter()
    out = tracker.step(inp)
    times.append(time.perf_counter() - start)
    commands.append(out.front_wheel_angle_rad)
print(json.dumps({"times": times, "commands": commands}))
"""


def replay_in_process(src: Path, inputs_file: Path, delays: dict[str, float]) -> dict[str, list[float]]:
    """:data:`REPLAY_SCRIPT` with ``src`` first on the import path."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(src), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run(
        [sys.executable, "-c", REPLAY_SCRIPT, str(inputs_file), json.dumps(delays)],
        env=env, capture_output=True, text=True, check=False,
    )
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        sys.exit(f"bench_mpc: the replay with {src} failed: {last}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def compare_with_baseline(inputs: list, baseline_src: Path, repeats: int, delays: dict[str, float]) -> None:
    """This checkout's tick beside ``baseline_src``'s on the same inputs, alternating processes."""
    own_src = Path(__file__).resolve().parents[2]
    rows: dict[str, list[np.ndarray]] = {"this": [], "baseline": []}
    largest_difference = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        inputs_file = Path(tmp) / "inputs.pkl"
        inputs_file.write_bytes(pickle.dumps(inputs))
        for _ in range(repeats):
            this = replay_in_process(own_src, inputs_file, delays)
            baseline = replay_in_process(baseline_src, inputs_file, delays)
            rows["this"].append(percentiles_ms(this["times"]))
            rows["baseline"].append(percentiles_ms(baseline["times"]))
            difference = np.abs(np.subtract(this["commands"], baseline["commands"]))
            largest_difference = max(largest_difference, float(np.max(difference)))
    print(f"  same run, alternating processes ({repeats} each):")
    print(f"    this checkout:         {spread(rows['this'])}")
    print(f"    baseline {baseline_src}: {spread(rows['baseline'])}")
    medians = {name: [statistics.median(r[j] for r in table) for j in (0, 2)] for name, table in rows.items()}
    (p50, p99), (base_p50, base_p99) = medians["this"], medians["baseline"]
    print(f"    ratio baseline/this: p50 {base_p50 / p50:.2f}x, p99 {base_p99 / p99:.2f}x; "
          f"largest |command difference| {largest_difference:.1e} rad")
    verdict = "met" if p50 <= TARGET_P50_MS and p99 <= TARGET_P99_MS else "NOT met"
    print(f"    target tick p50 <= {TARGET_P50_MS} ms, p99 <= {TARGET_P99_MS} ms: {verdict}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="repetitions of every measurement")
    parser.add_argument("--sensing-delay-s", type=float, default=0.0,
                        help="MpcConfig.sensing_delay_s of the timed tracker (the graph: 0.065)")
    parser.add_argument("--actuator-delay-s", type=float, default=0.0,
                        help="MpcConfig.actuator_delay_s of the timed tracker (the graph: 0.05)")
    parser.add_argument("--record-figures", type=Path, default=None,
                        help="write each scenario's OSQP tick p50/p99 (and the load) to this JSON file")
    parser.add_argument("--baseline-src", type=Path, default=None,
                        help="also replay each scenario's inputs through the tracker of this source tree "
                             "(a checkout's src), alternating processes with this checkout")
    parser.add_argument("--tick-only", action="store_true",
                        help="time the OSQP tick only (no cvxpy, no closed form)")
    parser.add_argument("--breakdown", action="store_true",
                        help="also print where the OSQP tick's time goes, stage by stage")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    baseline = args.baseline_src
    if baseline is not None and not (baseline / "fdwev_control" / "mpc_controller.py").is_file():
        parser.error(f"--baseline-src: {args.baseline_src} has no fdwev_control/mpc_controller.py")
    import cvxpy
    import osqp

    print(f"bench_mpc: osqp {osqp.__version__}, cvxpy {cvxpy.__version__}, {os.cpu_count()} CPUs, "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}, repeats {args.repeats}")
    figures = {}
    for index, sc in enumerate(scenarios()):
        figures[SCENARIO_KEYS[index]] = bench_scenario(
            sc, args.repeats, args.sensing_delay_s, args.actuator_delay_s, args.baseline_src, args.tick_only,
            args.breakdown,
        )
        if args.record_figures is None and not (args.sensing_delay_s or args.actuator_delay_s):
            print_against_before(SCENARIO_KEYS[index], figures[SCENARIO_KEYS[index]])
    load_end = os.getloadavg()
    print(f"\nload average at the end: {' '.join(f'{x:.2f}' for x in load_end)}")
    if args.record_figures is not None:
        figures["load_average_end"] = list(load_end)
        figures["repeats"] = args.repeats
        args.record_figures.write_text(json.dumps(figures, indent=2) + "\n")
        print(f"bench_mpc: wrote {args.record_figures}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
