"""A sweep's cases on Ray: local by default, a running cluster with ``address``.

Each case is one Ray task (one CPU) that runs the case in a fresh process
(:func:`fdwev_tools.sweep.case.run_case`). The driver alone writes ``OUT/results.jsonl``: one
line per case as it finishes, flushed and synced, so a Ctrl-C, a crash or a lost worker costs
only the cases in flight; a rerun of the same spec skips every case that has a row (a line cut
short by a crash is ignored and its case runs again; a case whose worker was lost gets no row,
so it runs again too). After the sweep the worst ``keep_bags``
cases keep their bags and get a six-panel figure; the others' bags are removed.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fdwev_tools.sweep.case import run_case, source_commit
from fdwev_tools.sweep.spec import SweepCase, SweepSpec

RESULTS_FILE = "results.jsonl"
#: Statuses of a case that reached its goal.
GOAL = "goal_reached"
#: A case the planner refused: no controller ran.
PLANNING_FAILED = "planning_failed"


def results_path(out: Path) -> Path:
    return out / RESULTS_FILE


def read_results(out: Path) -> list[dict[str, Any]]:
    """The rows of ``OUT/results.jsonl``, one per case (a line cut short is left out)."""
    path = results_path(out)
    if not path.exists():
        return []
    rows: dict[str, dict[str, Any]] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and "case_id" in row:
            rows.setdefault(row["case_id"], row)
    return list(rows.values())


class ResultsFile:
    """Appends one row per line; each line on disk (synced) before the next case is taken."""

    def __init__(self, out: Path) -> None:
        self.path = results_path(out)
        if self.path.exists() and self.path.stat().st_size:
            with open(self.path, "rb") as f:  # a line cut short by a crash: end it first
                f.seek(-1, os.SEEK_END)
                if f.read(1) != b"\n":
                    with open(self.path, "a", encoding="utf-8") as g:
                        g.write("\n")

    def append(self, row: dict[str, Any]) -> None:
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(json.dumps(row, sort_keys=True) + "\n")
            f.flush()
            os.fsync(f.fileno())


class Progress:
    """done / failed / ETA: tqdm on a terminal, a plain line per case otherwise."""

    def __init__(self, total: int, skipped: int, stream: Any = None) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.started = time.monotonic()
        self.stream = stream or sys.stderr
        self.bar = None
        if getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self.bar = tqdm(total=total, file=self.stream, unit="case", dynamic_ncols=True)
        if skipped:
            print(f"sweep: {skipped} case(s) already in the results, skipped", file=self.stream)

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failed += int(row["status"] != GOAL)
        text = f"done {self.done}/{self.total}, not at goal {self.failed}"
        if self.bar is not None:
            self.bar.set_postfix_str(f"not at goal {self.failed}")
            self.bar.update(1)
            return
        elapsed = time.monotonic() - self.started
        eta = elapsed / self.done * (self.total - self.done)
        line = f"sweep: {text}, ETA {eta:.0f} s ({row['label']}: {row['status']})"
        print(line, file=self.stream, flush=True)

    def lost(self) -> None:
        self.total -= 1
        if self.bar is not None:
            self.bar.total = self.total
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@dataclass(frozen=True)
class SweepOptions:
    address: str | None = None
    num_cpus: int | None = None
    separate_processes: bool = False
    keep_all_bags: bool = False
    wall_timeout_s: float | None = None


def default_num_cpus() -> int:
    return os.cpu_count() or 1


def pending_cases(spec: SweepSpec, out: Path) -> list[SweepCase]:
    done = {row["case_id"] for row in read_results(out)}
    return [case for case in spec.cases if case.case_id not in done]


def _ray_run(
    cases: list[SweepCase], out: Path, spec: SweepSpec, options: SweepOptions,
    on_row: Callable[[dict], None], on_lost: Callable[[SweepCase], None],
) -> None:
    import ray

    if options.address is not None:
        ray.init(address=options.address, log_to_driver=False)
    else:
        ray.init(num_cpus=options.num_cpus or default_num_cpus(), include_dashboard=False,
                 log_to_driver=False)
    try:
        # One CPU per case: a case is one process at a time (the composed graph).
        remote = ray.remote(num_cpus=1, max_retries=0)(run_case)
        wall_timeout_s = options.wall_timeout_s or spec.wall_timeout_s
        in_flight = {
            remote.remote(case, out.resolve(), spec.parameter_overrides, wall_timeout_s,
                          separate_processes=options.separate_processes): case
            for case in cases
        }
        while in_flight:
            ready, _ = ray.wait(list(in_flight), num_returns=1)
            case = in_flight.pop(ready[0])
            try:
                row = ray.get(ready[0])
            except ray.exceptions.RayTaskError as exc:  # the case's own code raised: a failed case
                row = {"case_id": case.case_id, "label": case.label, "parameters": case.parameters(),
                       "status": "failed", "message": str(exc).strip().splitlines()[-1][:300]}
            except ray.exceptions.RayError as exc:  # a lost worker or node: no row, a rerun runs it again
                print(f"sweep: {case.label}: not finished ({type(exc).__name__}); a rerun runs it",
                      file=sys.stderr)
                on_lost(case)
                continue
            on_row(row)
    finally:
        ray.shutdown()


def run_sweep(
    spec: SweepSpec, out: Path, options: SweepOptions = SweepOptions(), stream: Any = None,
) -> list[dict[str, Any]]:
    """Run the spec's cases that have no row yet; every row of the sweep."""
    out.mkdir(parents=True, exist_ok=True)
    cases = pending_cases(spec, out)
    results = ResultsFile(out)
    progress = Progress(len(cases), len(spec.cases) - len(cases), stream)
    commit = source_commit()
    older = {row.get("commit", "unknown") for row in rows_of_spec(spec, out)} - {commit}
    if older:
        # Resuming keeps finished rows whatever code made them: say so, never rerun them silently.
        print(f"sweep: rows of other code ({', '.join(sorted(older))}) kept beside this one's ({commit}); "
              "a fresh --out runs every case again", file=progress.stream)

    def on_row(row: dict[str, Any]) -> None:
        results.append(row)
        progress.update(row)

    try:
        if cases:
            _ray_run(cases, out, spec, options, on_row, lambda _case: progress.lost())
    finally:
        progress.close()
    rows = rows_of_spec(spec, out)
    keep_worst_bags(rows, out, None if options.keep_all_bags else spec.keep_bags)
    return rows


def rows_of_spec(spec: SweepSpec, out: Path) -> list[dict[str, Any]]:
    """The rows of the spec's cases, in the spec's order."""
    by_id = {row["case_id"]: row for row in read_results(out)}
    return [by_id[case.case_id] for case in spec.cases if case.case_id in by_id]


def max_deviation(row: dict[str, Any]) -> float:
    """A case's max lateral deviation; a case without metrics ranks worst."""
    value = (row.get("metrics") or {}).get("max_abs_lateral_deviation_m")
    return math.inf if value is None or not math.isfinite(value) else float(value)


def worst_rows(rows: Iterable[dict[str, Any]], n: int | None) -> list[dict[str, Any]]:
    """Rows by badness: not at the goal first, then by max lateral deviation; cases the planner
    refused come last (no controller drove them: their bags hold no run)."""
    ranked = sorted(rows, key=lambda r: (r["status"] == PLANNING_FAILED, r["status"] == GOAL,
                                         -max_deviation(r)))
    return ranked if n is None else ranked[:n]


def figure_path(out: Path, case_id: str) -> Path:
    return out / "cases" / case_id / "six_panels.png"


def keep_worst_bags(rows: list[dict[str, Any]], out: Path, n: int | None) -> None:
    """The worst ``n`` cases (every case: None) keep their bags and get a six-panel figure."""
    keep = {row["case_id"] for row in worst_rows(rows, n)}
    for row in rows:
        bag = out / row["bag"] if row.get("bag") else None
        if bag is None or not bag.exists():
            continue
        if row["case_id"] not in keep:
            shutil.rmtree(bag)
            continue
        figure = figure_path(out, row["case_id"])
        if row.get("metrics") and not figure.exists():
            _plot(bag, row, figure)


def _plot(bag: Path, row: dict[str, Any], figure: Path) -> None:
    from fdwev_tools.metrics import RunMetrics
    from fdwev_tools.report import plot_run
    from fdwev_tools.run_data import load_run

    try:
        plot_run(load_run(bag), RunMetrics(**row["metrics"]), figure)
    except Exception as exc:  # a damaged bag: the row says so, the other figures are made
        print(f"sweep: no figure for {row['label']}: {exc}", file=sys.stderr)

