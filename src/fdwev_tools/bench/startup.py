"""Where the wall time before a lockstep graph's first step goes (issue 16), beside the floor the
imports and numba's first compiled call cost a process that builds no node.

Run: ``scripts/bench_startup [--controllers cc mpc] [--graphs composed separate] [--repeats N]``.

1. **The first step, event by event.** Each run is a fresh process of this tree's Python that
   starts the graph as ``scripts/demo`` does (the launcher's ``GraphRun``, the recorder
   included) and stops at the first answered step (the sim's run status leaves ``waiting``, as
   ``scripts/bench_graph`` times it). The events come from ``GraphRun.start_up``: the launcher's
   checks, its ROS context, and, composed, each node's import and construction in the order the
   graph builds them, each shown with the wall time since the one before it. Before them:
   Python's own start (the interpreter, site and the ROS wheels' bootstrap) and the launcher's
   import. With one process per node, the launcher's fork server has a timeline of its own: it
   imports the node modules while the launcher checks and forks each node process once its
   module is imported (``Supervisor.fork_times``), each fork shown with the time since the one
   before it (the first: since the server was started); the node processes make their ROS
   contexts and nodes once the start gates open. The last row: from the later of the two
   timelines' last events to the first answered step.
2. **The floor.** A fresh process that imports the launcher and the graph's node modules, then
   calls one compiled kernel of the sim (numba loads it from its cache on disk; its first call
   in a process also sets up numba's own registries), and constructs nothing: what a process of
   these libraries costs before any node exists. A composed graph pays it once, in its one
   process; numba's share falls in the first node that calls a kernel (the tracker's MPC build).

Per event the median and the range over the repeats (each event's own median, so the medians need
not add up to the first step's); the target issue 16 sets for the first step beside the median.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fdwev_tools.arguments import OneLineParser
from fdwev_tools.bench.graph import GRAPHS, TARGET_FIRST_STEP_S, THIS_TREE, add_run_arguments

#: One run to its first step in a fresh process; prints its marks (CLOCK_MONOTONIC, one clock
#: for every process of the host) as one JSON line.
_ONE_START = """
import json, sys, time
python_started = time.monotonic()
from pathlib import Path
scenario, controller, speed, out, single = sys.argv[1:6]
from fdwev_tools.launch import GraphRun
marks = [("Python's start (interpreter, site, the ROS wheels' bootstrap)", python_started),
         ("launcher imported", time.monotonic())]
run = GraphRun(scenario, controller, float(speed), Path(out), single_process=single == "1",
               record=True, quiet=True)
result = None
try:
    while (result := run.poll()) is None and run.watcher.state == "waiting":
        pass
    first_step = time.monotonic() if result is None else None
    server_started, forked_at = run.supervisor.fork_times()
finally:
    run.stop()
marks += run.start_up
forks = sorted((at, name) for name, at in forked_at.items())
print(json.dumps({"marks": marks, "server_started": server_started, "forks": forks,
                  "first_step": first_step,
                  "failure": None if result is None else f"{result.state}: {result.message}"}))
"""

#: The floor: the launcher's and the node modules' imports, then one kernel of the sim's from
#: numba's cache; prints the two durations and whether the kernel came from the cache.
_FLOOR = """
import importlib, json, sys, time
started = time.monotonic()
import fdwev_tools.launch as launch
for spec in launch.GRAPH:
    importlib.import_module(spec.module)
imported = time.monotonic()
import numpy as np
from fdwev_sim.collision import obstacles_within
hits = sum(obstacles_within.stats.cache_hits.values())
obstacles_within(np.zeros((2, 3)), np.array([[10.0, 0.0, 1.0]]), 1.0, 1.0)
loaded = time.monotonic()
print(json.dumps({"script_started": started, "imports_s": imported - started,
                  "first_kernel_s": loaded - imported,
                  "from_cache": sum(obstacles_within.stats.cache_hits.values()) > hits}))
"""


#: The last event, by ``single_process``.
FIRST_STEP_LABEL = {
    True: "first step answered (after the last node: discovery, the first step itself)",
    False: "first step answered (after the later of the launcher's last event and the last fork: "
           "each process's ROS context and node, discovery, the first step)",
}


def _python(script: str, args: list[str]) -> tuple[dict | None, str, float]:
    """Run ``script`` in a fresh process of this tree's Python: (its JSON line or None, the last
    line of its error output, the monotonic time just before it was started)."""
    started = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True,
                          cwd=THIS_TREE, check=False)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not lines:
        return None, (proc.stderr.strip().splitlines() or ["no output"])[-1], started
    return json.loads(lines[-1]), "", started


def start_up_events(scenario: str, controller: str, speed_kmh: float, out: Path,
                    single_process: bool) -> tuple[list[tuple[str, float]], float] | str:
    """One run to its first step: ([(event, seconds since the one before)], seconds from the
    process's start to the first step), or what went wrong."""
    figures, error, spawned = _python(
        _ONE_START, [scenario, controller, str(speed_kmh), str(out), "1" if single_process else "0"]
    )
    if figures is None:
        return f"the run's process failed: {error}"
    if figures["first_step"] is None:
        return f"no first step: {figures['failure']}"
    events: list[tuple[str, float]] = []
    last = _timeline(events, [(label, float(at)) for label, at in figures["marks"]], spawned)
    if figures["forks"]:
        forks = [(f"fork server: {name} forked (its module imported)", float(at))
                 for at, name in figures["forks"]]
        last = max(last, _timeline(events, forks, float(figures["server_started"])))
    events.append((FIRST_STEP_LABEL[single_process], figures["first_step"] - last))
    return events, figures["first_step"] - spawned


def _timeline(events: list[tuple[str, float]], marks: list[tuple[str, float]], start: float) -> float:
    """Append each of ``marks`` (event, when) to ``events`` with the time since the one before
    (the first: since ``start``); the time of the last."""
    previous = start
    for label, at in marks:
        events.append((label, at - previous))
        previous = at
    return previous


def floor() -> dict[str, float] | str:
    """The floor's figures (Python's start, the imports, numba's first kernel [s]), or what went
    wrong."""
    figures, error, spawned = _python(_FLOOR, [])
    if figures is None:
        return f"the floor's process failed: {error}"
    if not figures["from_cache"]:
        return "the sim's kernel was compiled, not loaded from numba's cache: run scripts/setup first"
    return {"python_start_s": figures["script_started"] - spawned,
            "imports_s": figures["imports_s"], "first_kernel_s": figures["first_kernel_s"]}


def _spread(values: list[float]) -> str:
    return f"{statistics.median(values):.3f} ({min(values):.3f}-{max(values):.3f})"


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="bench_startup", description=__doc__.splitlines()[0])
    add_run_arguments(parser)
    parser.add_argument("--graphs", nargs="+", default=list(GRAPHS), choices=list(GRAPHS))
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs)")
    events: dict[tuple[str, str], dict[str, list[float]]] = {}
    first: dict[tuple[str, str], list[float]] = {}
    floors: list[dict[str, float]] = []
    failures = 0
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        for repeat in range(args.repeats):
            for controller in args.controllers:
                for graph in args.graphs:
                    out = Path(tmp) / f"{repeat}_{controller}_{graph}"
                    run = start_up_events(args.scenario, controller, args.speed_kmh, out, GRAPHS[graph])
                    if isinstance(run, str):
                        failures += 1
                        print(f"  repeat {repeat + 1}: {controller} {graph}: {run}")
                        continue
                    run_events, first_step_s = run
                    for label, seconds in run_events:
                        events.setdefault((controller, graph), {}).setdefault(label, []).append(seconds)
                    first.setdefault((controller, graph), []).append(first_step_s)
                    print(f"  repeat {repeat + 1}: {controller:4s} {graph:9s} first step "
                          f"{first_step_s:.2f} s", flush=True)
            figures = floor()
            if isinstance(figures, str):
                failures += 1
                print(f"  repeat {repeat + 1}: {figures}")
            else:
                floors.append(figures)
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    print(f"\n{args.scenario} at {args.speed_kmh:g} km/h, {args.repeats} repeats; seconds, median (min-max):")
    for (controller, graph), by_label in events.items():
        target = TARGET_FIRST_STEP_S[graph]
        median_first = statistics.median(first[(controller, graph)])
        print(f"\n{controller}, {graph}: first step {_spread(first[(controller, graph)])} s from the "
              f"process's start; target <= {target:g} s: {'met' if median_first <= target else 'missed'}")
        print("| done | s since the one before it on its timeline | share of the first step |")
        print("|---|---|---|")
        for label, values in by_label.items():
            print(f"| {label} | {_spread(values)} | {100 * statistics.median(values) / median_first:.0f} % |")
    if floors:
        parts = {key: [f[key] for f in floors] for key in floors[0]}
        total = [sum(f.values()) for f in floors]
        print("\nfloor: a fresh process that imports the launcher and the graph's node modules and calls one "
              "kernel of the sim's (from numba's cache), constructing nothing:")
        print(f"  Python's start {_spread(parts['python_start_s'])} s, imports {_spread(parts['imports_s'])} "
              f"s, numba's first kernel {_spread(parts['first_kernel_s'])} s: {_spread(total)} s before "
              "any node")
        print(f"  of the composed target {TARGET_FIRST_STEP_S['composed']:g} s that leaves "
              f"{TARGET_FIRST_STEP_S['composed'] - statistics.median(total):.2f} s for the nodes, discovery "
              "and the first step")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
