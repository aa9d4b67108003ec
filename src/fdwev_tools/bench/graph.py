"""Real-time factor and start-up time of the whole lockstep graph (issues 8 and 16): composed in
one process against one process per node, CC and MPC, side by side in one run.

Run: ``scripts/bench_graph [--repeats N] [--baseline-tree DIR] [--via-launcher]``.

Each repeat runs, in turn, every (controller, graph) pair through the scenario (default: the
park at 30 km/h) with all six nodes, the recorder included, exactly as ``scripts/demo`` and
``scripts/launch`` do. Every run is a fresh process of the tree's own Python, so its start-up
(imports, node construction, discovery) is measured as a user sees it. Two figures per run:

* the real-time factor, the sim's own (sim time advanced over wall time since its first step,
  start-up excluded);
* the first step: wall time from the start of the process until the launcher sees the sim
  running (the run status on ``/diagnostics`` leaves ``waiting`` at the first answered step).

Also printed: the CPU time per step of the launcher and every node process together, from the
first step to the end: on a machine shared with other work the wall-clock figures above swing
with its load, the work a step costs much less.

Runs go through the launcher's ``GraphRun``, as ``scripts/demo`` starts them; with
``--via-launcher`` through the launcher's ``main`` as ``scripts/launch`` starts them, its
argument checks before the graph included (the first step then counts them too).

``--baseline-tree DIR`` runs another checkout of the project (with its own ``.venv``, e.g. a
``git worktree`` of an older commit) in the same loop, alternating with this one run by run, so
both see the same load of a shared machine: compare the ratios, not the absolute figures. Printed
per tree and pair: the median and the range over the repeats, the ratio composed / separate, and
with a baseline the ratio of each median to the baseline's. Every run must reach the goal; a run
that does not is reported and counts as a failure (exit status 1).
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

#: The real-time factors issue 16 asks for, by (controller, graph).
TARGET_RTF = {("cc", "composed"): 25.0, ("mpc", "composed"): 20.0,
              ("cc", "separate"): 12.0, ("mpc", "separate"): 10.0}
#: The first step's wall time from the launch issue 16 asks for, by graph [s].
TARGET_FIRST_STEP_S = {"composed": 1.5, "separate": 2.5}
GRAPHS = {"composed": True, "separate": False}
THIS_TREE = Path(__file__).resolve().parents[3]

#: The start of both one-run scripts: their arguments and the CPU time of a set of processes.
_RUN_PRELUDE = """
import json, os, sys, time
from pathlib import Path
scenario, controller, speed, out, single = sys.argv[1:6]

def cpu_s(pids):
    total = 0
    for pid in pids:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        total += int(fields[11]) + int(fields[12])  # utime, stime
    return total / os.sysconf("SC_CLK_TCK")
"""

#: One run in a fresh process of a tree's Python: only the launcher's GraphRun, which every
#: version of the project has; prints the run's figures as one JSON line.
_ONE_RUN = _RUN_PRELUDE + """
from fdwev_tools.launch import FINAL_STATES, GraphRun
run = GraphRun(scenario, controller, float(speed), Path(out), single_process=single == "1",
               record=True, quiet=True)
pids = [os.getpid(), *(proc.pid for _, proc in run.supervisor.children)]
first_step = first_cpu = result = None
try:
    while (result := run.poll()) is None:
        if first_step is None and run.watcher.state != "waiting":
            first_step, first_cpu = time.monotonic(), cpu_s(pids)
    end_cpu = cpu_s(pids)
finally:
    run.stop(finished=result is not None and result.state in FINAL_STATES)
steps = int(result.values.get("steps", 0))
print(json.dumps({"exit_code": result.exit_code, "state": result.state, "message": result.message,
                  "rtf": float(result.values.get("real_time_factor", "nan")),
                  "cpu_ms_per_step": 1e3 * (end_cpu - first_cpu) / steps if steps else float("nan"),
                  "first_step_monotonic": first_step}))
"""

#: One run as ``scripts/launch`` makes it (``--via-launcher``): the launcher's ``main`` with the
#: run's arguments, its argument checks included; the figures are read at each of its polls.
_ONE_LAUNCH = _RUN_PRELUDE + """
from fdwev_tools import launch
seen = {}
poll = launch.GraphRun.poll

def watched_poll(self):
    result = poll(self)
    if "first_step" not in seen and self.watcher.state != "waiting":
        seen["pids"] = [os.getpid(), *(proc.pid for _, proc in self.supervisor.children)]
        seen["first_step"], seen["first_cpu"] = time.monotonic(), cpu_s(seen["pids"])
    if result is not None and "first_step" in seen:
        seen["end_cpu"], seen["result"] = cpu_s(seen["pids"]), result
    return result

launch.GraphRun.poll = watched_poll
argv = ["--scenario", scenario, "--controller", controller, "--speed-kmh", speed, "--out", out]
exit_code = launch.main(argv + (["--single-process"] if single == "1" else []))
result = seen.get("result")
values = result.values if result is not None else {}
steps = int(values.get("steps", 0))
print()
print(json.dumps({"exit_code": exit_code, "state": result.state if result else "no_result",
                  "message": result.message if result else "the launcher ended before a step",
                  "rtf": float(values.get("real_time_factor", "nan")),
                  "cpu_ms_per_step": (1e3 * (seen["end_cpu"] - seen["first_cpu"]) / steps if steps
                                      else float("nan")),
                  "first_step_monotonic": seen.get("first_step")}))
"""


def run_once(tree: Path, scenario: str, controller: str, speed_kmh: float, out: Path,
             single_process: bool, via_launcher: bool = False) -> dict:
    """One run of ``tree``'s graph in a fresh process; its figures (``first_step_s`` from the
    process start; CLOCK_MONOTONIC is one clock for every process of the host)."""
    script = _ONE_LAUNCH if via_launcher else _ONE_RUN
    cmd = [str(tree / ".venv" / "bin" / "python"), "-c", script, scenario, controller,
           str(speed_kmh), str(out), "1" if single_process else "0"]
    started = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tree, check=False,
                          env=tree_environment(tree))
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"exit_code": proc.returncode or 1, "state": "crashed", "message": tail}
    figures = json.loads(lines[-1])
    first = figures.pop("first_step_monotonic")
    figures["first_step_s"] = float("nan") if first is None else first - started
    return figures


#: Set by the ROS wheels' bootstrap once this process's library path holds its venv's libraries.
_BOOTSTRAP_DONE = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"


def tree_environment(tree: Path) -> dict[str, str]:
    """The environment for ``tree``'s Python: for another checkout, without this venv's library
    path and bootstrap mark, so that its Python loads its own interface libraries (another
    checkout's messages may have other fields: with this tree's C type support, its messages
    would not convert)."""
    env = dict(os.environ)
    if tree.resolve() == THIS_TREE:
        return env
    own = str(THIS_TREE / ".venv")
    kept = [p for p in env.get("LD_LIBRARY_PATH", "").split(os.pathsep) if p and not p.startswith(own)]
    env["LD_LIBRARY_PATH"] = os.pathsep.join(kept)
    env.pop(_BOOTSTRAP_DONE, None)
    return env


def _tree_problem(tree: Path) -> str | None:
    if not (tree / ".venv" / "bin" / "python").is_file():
        return f"{tree} has no .venv/bin/python (run its scripts/setup first)"
    if not (tree / "src" / "fdwev_tools" / "launch.py").is_file():
        return f"{tree} is no checkout of this project (no src/fdwev_tools/launch.py)"
    return None


def _spread(values: list[float]) -> str:
    return f"{statistics.median(values):.2f} ({min(values):.2f}-{max(values):.2f})"


def add_run_arguments(parser: OneLineParser) -> None:
    """The graph benchmarks' common arguments: repeats, scenario, speed and controllers."""
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenario", default="park")
    parser.add_argument("--speed-kmh", type=float, default=30.0)
    parser.add_argument("--controllers", nargs="+", default=["cc", "mpc"], choices=["cc", "mpc"])


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="bench_graph", description=__doc__.splitlines()[0])
    add_run_arguments(parser)
    parser.add_argument("--graphs", nargs="+", default=list(GRAPHS), choices=list(GRAPHS))
    parser.add_argument("--baseline-tree", type=Path, default=None, metavar="DIR",
                        help="another checkout of the project (with its .venv) run alternately")
    parser.add_argument("--via-launcher", action="store_true",
                        help="each run as scripts/launch makes it: the launcher's main with its "
                        "argument checks (default: the launcher's GraphRun, as scripts/demo)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    trees = {"this": THIS_TREE}
    if args.baseline_tree is not None:
        if problem := _tree_problem(args.baseline_tree.resolve()):
            parser.error(f"--baseline-tree: {problem}")
        trees["baseline"] = args.baseline_tree.resolve()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    entry = "the launcher's main (scripts/launch)" if args.via_launcher else "GraphRun (scripts/demo)"
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs); runs through {entry}")
    rtf: dict[tuple[str, str, str], list[float]] = {}
    first: dict[tuple[str, str, str], list[float]] = {}
    cpu: dict[tuple[str, str, str], list[float]] = {}
    failures = 0
    with tempfile.TemporaryDirectory(prefix="bench_graph_") as tmp:
        for repeat in range(args.repeats):
            for controller in args.controllers:
                for graph in args.graphs:
                    # Alternate the order of the trees from repeat to repeat: neither always goes first.
                    order = list(trees) if repeat % 2 == 0 else list(reversed(trees))
                    for tree_name in order:
                        out = Path(tmp) / f"{tree_name}_{repeat}_{controller}_{graph}"
                        fig = run_once(trees[tree_name], args.scenario, controller, args.speed_kmh,
                                       out, GRAPHS[graph], args.via_launcher)
                        if fig["exit_code"] != 0:
                            failures += 1
                            print(f"  {tree_name} {controller} {graph}: {fig['state']}: {fig['message']}")
                            continue
                        key = (tree_name, controller, graph)
                        rtf.setdefault(key, []).append(fig["rtf"])
                        first.setdefault(key, []).append(fig["first_step_s"])
                        cpu.setdefault(key, []).append(fig["cpu_ms_per_step"])
                        print(f"  repeat {repeat + 1}: {tree_name:8s} {controller:4s} {graph:9s} "
                              f"{fig['rtf']:5.1f}x, first step {fig['first_step_s']:.2f} s, "
                              f"{fig['cpu_ms_per_step']:.2f} ms CPU per step", flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    print(f"\n{args.scenario} at {args.speed_kmh:g} km/h, {args.repeats} repeats; median (min-max):")
    print("| tree | controller | graph | real-time factor | target | first step [s] | target | "
          "CPU per step [ms] |")
    print("|---|---|---|---|---|---|---|---|")
    for (tree_name, controller, graph), values in rtf.items():
        target, first_target = TARGET_RTF[(controller, graph)], TARGET_FIRST_STEP_S[graph]
        first_values = first[(tree_name, controller, graph)]
        print(f"| {tree_name} | {controller} | {graph} | {_spread(values)} | "
              f"{'met' if statistics.median(values) >= target else 'missed'} (>= {target:g}) | "
              f"{_spread(first_values)} | "
              f"{'met' if statistics.median(first_values) <= first_target else 'missed'} "
              f"(<= {first_target:g}) | {_spread(cpu[(tree_name, controller, graph)])} |")
    for tree_name in trees:
        for controller in args.controllers:
            composed = rtf.get((tree_name, controller, "composed"))
            separate = rtf.get((tree_name, controller, "separate"))
            if composed and separate:
                print(f"{tree_name} {controller}: composed / separate = "
                      f"{statistics.median(composed) / statistics.median(separate):.2f}")
    if "baseline" in trees:
        for (tree_name, controller, graph), values in rtf.items():
            base = rtf.get(("baseline", controller, graph))
            if tree_name == "this" and base:
                ratio = statistics.median(values) / statistics.median(base)
                first_ratio = (statistics.median(first[("this", controller, graph)])
                               / statistics.median(first[("baseline", controller, graph)]))
                cpu_ratio = (statistics.median(cpu[("this", controller, graph)])
                             / statistics.median(cpu[("baseline", controller, graph)]))
                print(f"this / baseline {controller} {graph}: real-time factor x{ratio:.2f}, "
                      f"first step x{first_ratio:.2f}, CPU per step x{cpu_ratio:.2f}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
