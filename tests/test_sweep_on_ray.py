"""Sweeps on local Ray: a 4-case sweep, a sweep killed mid-way and resumed, a case timed out.

Each test starts a local Ray instance (seconds of start-up) in a ``scripts/sweep`` process, on
the short scenario with the CC (the fastest cases).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fdwev_tools.sweep.case import HUNG, run_case
from fdwev_tools.sweep.runner import read_results
from fdwev_tools.sweep.spec import load_spec

pytestmark = [pytest.mark.ros, pytest.mark.ray]

FOUR_CASES = """
matrix:
  scenario: [short]
  controller: [cc]
  speed_kmh: [30.0]
  plant: [nominal, mismatch]
  noise_seed: [0, 1]
plants:
  mismatch: {vehicle.mass_kg: "+20%", vehicle.yaw_inertia_kgm2: "+20%", tyre.cornering_stiffness_factor: 12.0}
set: {sim.noise.position_std_m: 0.01}
wall_timeout_s: 120.0
keep_bags: 1
"""


def _sweep(spec: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "fdwev_tools.sweep", str(spec), "--out", str(out), "--num-cpus", "2", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
    )


def _spec(tmp_path: Path, text: str = FOUR_CASES) -> Path:
    file = tmp_path / "spec.yaml"
    file.write_text(text)
    return file


def test_four_case_sweep_on_local_ray_writes_every_row_and_the_report(tmp_path: Path) -> None:
    spec, out = _spec(tmp_path), tmp_path / "out"
    output, _ = _sweep(spec, out).communicate(timeout=600)
    rows = read_results(out)
    assert len(rows) == 4, output
    cases = {c.case_id: c for c in load_spec(spec).cases}
    for row in rows:
        assert row["status"] == "goal_reached", row
        assert row["parameters"] == cases[row["case_id"]].parameters()  # the full parameters
        assert row["metrics"]["collisions"] == 0 and row["metrics"]["max_abs_lateral_deviation_m"] > 0
        assert bool(row["metrics"]["model_mismatch"]) == (row["parameters"]["plant"] == "mismatch")
    # The noise seed is the sim's: the two seeds of one plant give different runs.
    by_plant: dict[str, set[float]] = {}
    for row in rows:
        deviation = row["metrics"]["max_abs_lateral_deviation_m"]
        by_plant.setdefault(row["parameters"]["plant"], set()).add(deviation)
    assert all(len(values) == 2 for values in by_plant.values())
    # Cases that ran at the same time held different domain ids.
    for a in rows:
        for b in rows:
            overlap = a["claimed_at_s"] < b["released_at_s"] and b["claimed_at_s"] < a["released_at_s"]
            if a is not b and overlap:
                assert a["domain_id"] != b["domain_id"]
    assert sum((out / row["bag"]).exists() for row in rows) == 1  # keep_bags: 1, the worst
    report = (out / "report.md").read_text()
    assert "| CC | 4 | 4 |" in report and (out / "figures" / "report" / "heatmaps.png").exists()


def test_sweep_killed_mid_way_resumes_without_duplicate_or_lost_row(tmp_path: Path) -> None:
    spec, out = _spec(tmp_path), tmp_path / "out"
    first = _sweep(spec, out)
    deadline = time.monotonic() + 300
    while not read_results(out) and time.monotonic() < deadline:
        time.sleep(0.5)
    os.killpg(first.pid, signal.SIGINT)  # Ctrl-C
    output, _ = first.communicate(timeout=120)
    assert first.returncode == 130, output
    before = (out / "results.jsonl").read_text().splitlines()
    assert 1 <= len(before) < 4, output
    output, _ = _sweep(spec, out).communicate(timeout=600)
    lines = (out / "results.jsonl").read_text().splitlines()
    assert lines[: len(before)] == before  # finished rows kept as they were
    ids = [json.loads(line)["case_id"] for line in lines]
    assert len(ids) == len(set(ids)) == 4, output
    assert f"{len(before)} case(s) already in the results, skipped" in output


def test_timed_out_case_is_reported_and_the_sweep_goes_on(tmp_path: Path) -> None:
    spec, out = _spec(tmp_path), tmp_path / "out"
    # Shorter than any case's start: a short-scenario case can end within a second of wall time.
    sweep = _sweep(spec, out, "--wall-timeout-s", "0.05")
    output, _ = sweep.communicate(timeout=600)
    rows = read_results(out)
    assert sweep.returncode == 1 and len(rows) == 4, output
    assert {row["status"] for row in rows} == {"wall_timeout"}, rows
    assert (out / "report.md").read_text().count("wall_timeout") >= 4


def test_hung_case_is_killed_and_recorded(tmp_path: Path) -> None:
    case = load_spec(_spec(tmp_path)).cases[0]
    started = time.monotonic()
    # No grace beyond a wall timeout shorter than the launcher's start: the case counts as hung.
    row = run_case(case, tmp_path, {}, 2.0, hung_grace_s=0.0)
    assert row["status"] == HUNG and row["exit_code"] is None
    assert time.monotonic() - started < 30.0
    assert "killed after 2 s" in row["message"]
