"""Cases per minute of a sweep on Ray against the same cases one after another through
``scripts/launch`` (issue 15, item 5), with identical per-case metrics asserted.

Run: ``scripts/bench_sweep [--spec FILE] [--repeats N] [--num-cpus N]``.

Each repeat runs the spec's cases (default ``config/sweeps/bench.yaml``) twice: one after another,
each through ``scripts/launch --single-process`` (the graph composed, as a sweep case runs it)
with a claimed domain id, its metrics read from its bag; then as a sweep on local Ray
(:func:`fdwev_tools.sweep.runner.run_sweep`, Ray's start-up included). Every case's metrics must
be identical between the two (lockstep runs are bit-identical; wall-clock fields and the files'
folders left out): a difference fails the benchmark. Printed: cases per minute of each, median
and range over the repeats, and the speed-up against the >= 1.7x target on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from fdwev_tools.domain_claim import claim_domain_id
from fdwev_tools.sweep.case import bag_of, case_dir, case_metrics, launch_arguments
from fdwev_tools.sweep.runner import SweepOptions, run_sweep
from fdwev_tools.sweep.spec import SpecError, SweepSpec, load_spec

ROOT = Path(__file__).resolve().parents[3]
BENCH_SPEC = ROOT / "config" / "sweeps" / "bench.yaml"
TARGET_SPEEDUP = 1.7
#: Metrics measured on the wall clock: they differ between any two runs.
TIMING_FIELDS = {"controller_tick_p50_ms", "controller_tick_p99_ms", "wall_time_s", "real_time_factor"}


def comparable(metrics: dict[str, Any]) -> dict[str, Any]:
    """A case's metrics without the wall-clock fields, files named without their folders."""
    kept = {k: v for k, v in metrics.items() if k not in TIMING_FIELDS}
    kept["model_mismatch"] = [re.sub(r"\S*/", "", text) for text in kept.get("model_mismatch", [])]
    return kept


def sequential_through_launch(spec: SweepSpec, out: Path) -> dict[str, dict[str, Any]]:
    """Each case through ``scripts/launch``, one after another; case id -> metrics."""
    metrics = {}
    for case in spec.cases:
        folder = case_dir(out, case)
        argv = launch_arguments(case, folder, spec.parameter_overrides, spec.wall_timeout_s)
        with claim_domain_id() as claim:
            env = {**os.environ, "ROS_DOMAIN_ID": str(claim.domain_id),
                   "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
            done = subprocess.run([str(ROOT / "scripts" / "launch"), *argv, "--single-process"], env=env,
                                  capture_output=True, text=True, timeout=spec.wall_timeout_s + 60.0)
        if done.returncode != 0:
            raise RuntimeError(f"{case.label}: scripts/launch exit {done.returncode}: {done.stdout[-300:]}")
        metrics[case.case_id] = case_metrics(case, bag_of(out, case), None)
    return metrics


def _spread(values: list[float]) -> str:
    return f"{statistics.median(values):6.2f} (range {min(values):.2f}-{max(values):.2f})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", type=Path, default=BENCH_SPEC)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--num-cpus", type=int, default=os.cpu_count() or 1, help="Ray's cases at a time")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    try:
        spec = load_spec(args.spec)
    except SpecError as exc:
        parser.error(str(exc))
    n = len(spec.cases)
    print(f"{n} cases of {args.spec.name}; load average before: {os.getloadavg()[0]:.2f} "
          f"({os.cpu_count()} CPUs)")
    rates: dict[str, list[float]] = {"sequential": [], "ray": [], "ray_running": []}
    startups: list[float] = []
    differences = 0
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        for repeat in range(args.repeats):
            started = time.monotonic()
            sequential = sequential_through_launch(spec, Path(tmp) / f"{repeat}_sequential")
            rates["sequential"].append(60.0 * n / (time.monotonic() - started))
            started, started_wall = time.monotonic(), time.time()
            rows = run_sweep(spec, Path(tmp) / f"{repeat}_ray", SweepOptions(num_cpus=args.num_cpus))
            elapsed = time.monotonic() - started
            rates["ray"].append(60.0 * n / elapsed)
            # Ray's start (its local cluster and workers) comes once per sweep: from the sweep's
            # start to the first case's domain claim.
            startups.append(min(row["claimed_at_s"] for row in rows) - started_wall)
            rates["ray_running"].append(60.0 * n / (elapsed - startups[-1]))
            for row in rows:
                if comparable(row.get("metrics") or {}) != comparable(sequential[row["case_id"]]):
                    differences += 1
                    print(f"  {row['label']}: metrics differ between Ray and scripts/launch")
            print(f"  repeat {repeat + 1}: sequential {rates['sequential'][-1]:.2f} cases/min, "
                  f"Ray ({args.num_cpus} CPUs) {rates['ray'][-1]:.2f} cases/min "
                  f"({startups[-1]:.1f} s of it Ray's start)", flush=True)
    speedups = [r / s for r, s in zip(rates["ray"], rates["sequential"], strict=True)]
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    print(f"\n| run | cases/min, median (range over {args.repeats} repeats) |\n|---|---|")
    print(f"| one after another through scripts/launch | {_spread(rates['sequential'])} |")
    print(f"| sweep on local Ray, {args.num_cpus} CPUs | {_spread(rates['ray'])} |")
    print(f"| the same once Ray has started (its start: {_spread(startups)} s once per sweep) "
          f"| {_spread(rates['ray_running'])} |")
    met = "met" if statistics.median(speedups) >= TARGET_SPEEDUP else "MISSED"
    print(f"\nspeed-up Ray / sequential: {_spread(speedups)}x, target >= {TARGET_SPEEDUP}x: {met}")
    running = [r / s for r, s in zip(rates["ray_running"], rates["sequential"], strict=True)]
    print(f"speed-up once Ray has started (a long sweep, where its start is amortised): {_spread(running)}x")
    print(f"per-case metrics identical (wall-clock fields aside): {'yes' if not differences else 'NO'}")
    print(f"Ray on this node: {60.0 * statistics.median(rates['ray']):.0f} cases/hour with its start, "
          f"{60.0 * statistics.median(rates['ray_running']):.0f} once started")
    return 1 if differences else 0


if __name__ == "__main__":
    raise SystemExit(main())
