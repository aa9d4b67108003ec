"""One sweep case: its files, its launcher command, its run in a fresh process, its result row.

A case runs ``fdwev_tools.launch`` in a process of its own (the graph composed in it by default,
one process per node by option) with a ROS domain id claimed on this host for as long as it
runs (:mod:`fdwev_tools.domain_claim`) and discovery on this host only: cases share nothing. Its
files are in ``OUT/cases/<case_id>/``: the scenario (with the case's mu), the plant's vehicle
file, the run's parameters, the log and the bag.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from fdwev_common.scenario import scenario_data, scenario_path
from fdwev_common.vehicle_params import load_vehicle_params, vehicle_file_values, vehicle_with_file_values
from fdwev_tools.domain_claim import claim_domain_id
from fdwev_tools.fork_server import die_with_parent
from fdwev_tools.launch import run_name
from fdwev_tools.sweep.spec import SweepCase

#: Beyond the launcher's own wall timeout, how long a case may take before it is killed as hung
#: (start-up: imports, JIT warm-up; the end: the recorder closing its bag) [s].
HUNG_GRACE_S = 60.0
#: How a case ended, beyond the sim's final run states.
HUNG, FAILED = "hung", "failed"
LAUNCH_LOG = "launch.log"
_LAUNCH_END = re.compile(r"^fdwev-launch: (\w+):")


def source_commit() -> str:
    """The project's git commit (short), "unknown" outside a checkout: each row says which code ran it."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True, cwd=Path(__file__).parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def case_dir(out: Path, case: SweepCase) -> Path:
    return out / "cases" / case.case_id


def bag_of(out: Path, case: SweepCase) -> Path:
    return case_dir(out, case) / run_name(case.controller, case.speed_kmh)


def write_case_files(case: SweepCase, folder: Path) -> tuple[Path, Path]:
    """The case's scenario file (its mu laid over the scenario's) and the plant's vehicle file."""
    folder.mkdir(parents=True, exist_ok=True)
    # The scenario's fields with its extends: chain resolved, so the copy stands on its own.
    scenario = scenario_data(scenario_path(case.scenario_name))
    if case.mu is not None:
        scenario["road_adhesion_mu"] = case.mu
    if case.random_park_seed is not None and isinstance(scenario.get("random_park"), dict):
        scenario["random_park"] = {**scenario["random_park"], "seed": case.random_park_seed}
    scenario_file = folder / "scenario.yaml"
    scenario_file.write_text(yaml.safe_dump(scenario, sort_keys=False), encoding="utf-8")
    plant = vehicle_with_file_values(load_vehicle_params(), case.plant_values, f"plant {case.plant}")
    nested: dict[str, dict[str, float]] = {}
    for key, value in vehicle_file_values(plant).items():
        section, _, name = key.partition(".")
        nested.setdefault(section, {})[name] = value
    vehicle_file = folder / "plant_vehicle.yaml"
    vehicle_file.write_text(yaml.safe_dump(nested, sort_keys=False), encoding="utf-8")
    return scenario_file, vehicle_file


def launch_arguments(
    case: SweepCase, folder: Path, parameter_overrides: dict[str, dict[str, Any]], wall_timeout_s: float,
) -> list[str]:
    """The ``scripts/launch`` arguments of the case (its files written into ``folder``)."""
    scenario_file, vehicle_file = write_case_files(case, folder)
    settings = {node: dict(values) for node, values in parameter_overrides.items()}
    # The chassis owns the steering mode; the tracker follows it (chassis/steering_mode).
    settings.setdefault("chassis", {})["steering_mode"] = case.steering_mode
    settings.setdefault("sim", {})["noise_seed"] = case.noise_seed
    argv = [
        "--scenario", str(scenario_file), "--controller", case.controller,
        "--speed-kmh", repr(float(case.speed_kmh)), "--out", str(folder),
        "--plant-vehicle", str(vehicle_file), "--wall-timeout-s", repr(float(wall_timeout_s)),
    ]
    for node, values in sorted(settings.items()):
        for name, value in sorted(values.items()):
            argv += ["--set", f"{node}.{name}:={json.dumps(value)}"]  # JSON values read as YAML
    return argv


def case_metrics(case: SweepCase, bag: Path, wall_time_s: float | None) -> dict[str, Any]:
    """The run metrics of a case from its bag alone (:mod:`fdwev_tools.metrics`)."""
    from fdwev_tools.metrics import compute_metrics, load_run_params
    from fdwev_tools.run_data import load_run

    metrics = compute_metrics(load_run(bag), case.speed_kmh, wall_time_s=wall_time_s,
                              run_params=load_run_params(bag))
    return metrics.as_dict()


def _stop(proc: subprocess.Popen) -> None:
    """SIGINT to the launcher's process group (it stops its graph within 2 s), then SIGKILL."""
    for sig, wait_s in ((signal.SIGINT, 5.0), (signal.SIGKILL, 5.0)):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=wait_s)
            return


def run_case(
    case: SweepCase,
    out: Path,
    parameter_overrides: dict[str, dict[str, Any]],
    wall_timeout_s: float,
    *,
    separate_processes: bool = False,
    hung_grace_s: float = HUNG_GRACE_S,
) -> dict[str, Any]:
    """Run one case to its end in a fresh process; its result row (never raises for the case's
    own failure: a failed or hung case is a row with that status)."""
    folder = case_dir(out, case)
    if folder.exists():  # left by a run in flight when the sweep stopped
        import shutil

        shutil.rmtree(folder)
    row: dict[str, Any] = {"case_id": case.case_id, "label": case.label, "parameters": case.parameters(),
                           "host": socket.gethostname(), "commit": source_commit()}
    argv = launch_arguments(case, folder, parameter_overrides, wall_timeout_s)
    if not separate_processes:
        argv.append("--single-process")
    started = time.monotonic()
    with claim_domain_id() as claim:
        row["claimed_at_s"] = time.time()  # the claim's span: cases that overlap hold different ids
        env = {**os.environ, "ROS_DOMAIN_ID": str(claim.domain_id),
               "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "MPLBACKEND": "Agg"}
        with open(folder / LAUNCH_LOG, "wb") as log:
            proc = subprocess.Popen(
                [sys.executable, "-m", "fdwev_tools.launch", *argv], stdout=log, stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL, env=env, start_new_session=True,
                # A worker that dies (a Ctrl-C of the sweep, a lost node) takes its case along.
                preexec_fn=functools.partial(die_with_parent, os.getpid()),
            )
            try:
                code: int | None = proc.wait(timeout=wall_timeout_s + hung_grace_s)
            except subprocess.TimeoutExpired:
                code = None
            finally:  # also on Ctrl-C or a lost worker: no launcher left behind
                if proc.poll() is None:
                    _stop(proc)
        row.update(domain_id=claim.domain_id, released_at_s=time.time())
    wall_time_s = time.monotonic() - started
    row.update(exit_code=code, case_wall_time_s=wall_time_s)
    lines = (folder / LAUNCH_LOG).read_text(errors="replace").replace("\r", "\n").splitlines()
    # The launcher's last line names how the run ended (its wall timeout among them).
    ending = next((line.strip() for line in reversed(lines) if _LAUNCH_END.match(line.strip())), "")
    message = ending or next((line for line in reversed(lines) if line.strip()), "")[-300:]
    bag = bag_of(out, case)
    ended = _LAUNCH_END.match(ending)
    if code is None:
        row.update(status=HUNG, message=f"killed after {wall_timeout_s + hung_grace_s:.0f} s wall time")
    elif code not in (0, 1) or ended is None:
        row.update(status=FAILED, message=f"launcher exit {code}: {message}")
    else:
        row.update(status=ended.group(1), message=message)
    if code in (0, 1) and bag.exists():
        try:
            row["metrics"] = case_metrics(case, bag, wall_time_s)
        except Exception as exc:  # a bag cut short: the case failed, the sweep goes on
            row.update(status=FAILED, message=f"bag unreadable: {exc}")
    if bag.exists():
        row["bag"] = str(bag.relative_to(out))
    return row
