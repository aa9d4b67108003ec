"""Run metrics computed from a recorded run alone (paper, section 5: the figures' quantities).

Lateral deviation is recomputed from the recorded odometry against the recorded trajectory with
the project's one path-geometry module, so the figure does not depend on what a controller
believed. With sensing noise off (the default) odometry is the plant's true state at its stamp.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fdwev_common.model_mismatch import format_model_mismatch, parse_model_mismatch
from fdwev_common.path_geometry import Projection
from fdwev_common.run_outcome import run_outcome
from fdwev_common.vehicle_params import DEFAULT_VEHICLE_FILE, load_vehicle_params
from fdwev_tools.run_data import RunData

#: Samples slower than this are left out of the side-slip (atan2 of small numbers) [m/s].
SIDE_SLIP_MIN_SPEED_MPS = 1.0
#: The nodes whose models may assume otherwise than the plant (their ``model_mismatch``).
MODEL_NODES = ("tracker", "chassis")


@dataclass(frozen=True)
class RunMetrics:
    controller: str
    speed_kmh: float
    reached_goal: bool
    #: The run's outcome (fdwev_common.run_outcome.run_outcome): the sim's final state, or
    #: ``goal_reached_degraded`` when the goal was reached with a fault counted.
    run_state: str
    collisions: int
    max_abs_lateral_deviation_m: float
    rms_lateral_deviation_m: float
    max_abs_lateral_accel_mps2: float
    planned_max_lateral_accel_mps2: float
    max_abs_steering_wheel_angle_deg: float
    max_abs_steering_wheel_rate_degps: float
    rms_speed_error_mps: float
    min_clearance_m: float
    sim_time_s: float
    time_to_goal_s: float | None
    controller_tick_p50_ms: float
    controller_tick_p99_ms: float
    controller_fallbacks: int
    #: Steps the sim advanced on a held command because the step's own came too late (0 in a
    #: lockstep run with ``lockstep_on_timeout`` wait: the run did not depend on timing).
    command_timeouts: int
    #: The chassis' minimum-risk stops: episodes, their total and longest duration (sim time).
    chassis_fallback_episodes: int = 0
    chassis_fallback_total_s: float = 0.0
    chassis_fallback_longest_s: float = 0.0
    #: Steering commands the chassis rejected (non-finite, another steering mode, undecodable).
    chassis_rejected_commands: int = 0
    #: Odometry messages the chassis could not decode (a foreign publisher's) and dropped.
    chassis_rejected_odometry: int = 0
    #: Wheel states the chassis could not decode (a foreign publisher's) and dropped.
    chassis_rejected_wheel_states: int = 0
    #: Steps the tracker refused to command (valid inputs it cannot track from, e.g. the car too
    #: far off the trajectory), answered by the chassis' minimum-risk stop.
    chassis_tracker_refusals: int = 0
    #: Steps the chassis' watchdog answered because the steering was stale.
    chassis_stale_steps: int = 0
    #: Wheel commands the sim rejected (non-finite, beyond an actuator limit, undecodable).
    sim_rejected_commands: int = 0
    #: Trajectories the tracker rejected (kept driving the last valid one).
    rejected_trajectories: int = 0
    #: Odometry or preview messages the tracker could not decode (a foreign publisher's) and dropped.
    tracker_rejected_inputs: int = 0
    wall_time_s: float | None = None
    real_time_factor: float | None = None
    #: The run's active model-mismatch overrides (:func:`model_mismatch`); empty: every model
    #: assumed the plant's own quantities.
    model_mismatch: list[str] = field(default_factory=list)
    #: The goal the run ended at (or drove to): ``scenario``, or ``outside`` (a goal sent on
    #: planning/goal), and its pose [x m, y m, yaw rad] (None: a bag without them).
    goal_source: str = "unknown"
    goal_pose: list[float] | None = None
    #: Sim time of the largest |lateral deviation| [s] (a start transient shows as a small value).
    max_abs_lateral_deviation_time_s: float = math.nan
    #: Largest |front wheel angle| the tracker commanded [deg] (against its bound: saturation).
    max_abs_front_wheel_angle_deg: float = math.nan

    def as_dict(self) -> dict:
        return asdict(self)


def path_projections(run: RunData) -> tuple[np.ndarray, list[Projection]]:
    """(indices into the odometry series, projections onto the path) of every odometry sample
    while on the path. Samples whose projection lies beyond the path's end (stopped at the
    goal) are left out."""
    if run.trajectory is None or run.odom_t.size == 0:
        return np.zeros(0, dtype=int), []
    path = run.trajectory
    indices, projections = [], []
    hint = None
    for i, (x, y, yaw) in enumerate(zip(run.x_m, run.y_m, run.yaw_rad, strict=True)):
        proj = path.project(float(x), float(y), float(yaw), hint)
        hint = proj.arc_length_m
        if proj.beyond_end:
            continue
        indices.append(i)
        projections.append(proj)
    return np.array(indices, dtype=int), projections


def lateral_deviation_series(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """(stamps, signed lateral deviation) of every odometry sample while on the path."""
    indices, projections = path_projections(run)
    return run.odom_t[indices], np.array([p.lateral_deviation_m for p in projections])


def side_slip_rad(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """(stamps, body side-slip atan2(v_y, v_x)) of the odometry samples faster than
    SIDE_SLIP_MIN_SPEED_MPS."""
    moving = run.vx_mps > SIDE_SLIP_MIN_SPEED_MPS
    return run.odom_t[moving], np.arctan2(run.vy_mps[moving], run.vx_mps[moving])


def _max_abs(values: np.ndarray) -> float:
    return float(np.max(np.abs(values))) if values.size else math.nan


def run_params_file(bag: Path) -> Path:
    """The run's parameter file the launcher writes beside its bag (``<bag>.params.yaml``)."""
    return bag.with_name(f"{bag.name}.params.yaml")


def load_run_params(bag: Path) -> dict[str, Any] | None:
    """The run's parameters ``{node: {name: value}}``, or None without a readable file; a section
    of a namespaced graph (``/car1/tracker``) counts as its node's (``tracker``)."""
    try:
        data = yaml.safe_load(run_params_file(bag).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError):
        return None
    if not isinstance(data, dict):
        return None
    return {(node if node == "/**" else str(node).rsplit("/", 1)[-1]):
            (section or {}).get("ros__parameters", {})
            for node, section in data.items() if isinstance(section, dict)}


def _vehicle_of(params: Mapping[str, Any], node: str) -> Any:
    """The node's vehicle (or its file's path, if it cannot be read)."""
    file = Path(params.get(node, {}).get("vehicle_file") or DEFAULT_VEHICLE_FILE)
    try:
        return load_vehicle_params(file)
    except ValueError:
        return file.resolve()


def model_mismatch(params: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The active model-mismatch overrides of a run's parameters, one line each: a node's
    ``model_mismatch`` entries, and a plant vehicle (the sim's ``vehicle_file``) that is not the
    one a model node assumes."""
    lines = []
    plant_file = params.get("sim", {}).get("vehicle_file") or str(DEFAULT_VEHICLE_FILE)
    plant = _vehicle_of(params, "sim")
    for node in MODEL_NODES:
        if node not in params:
            continue
        text = str(params[node].get("model_mismatch", ""))
        try:
            overrides = parse_model_mismatch(text)
        except ValueError:
            overrides = {}
            lines.append(f"{node}: model_mismatch {text!r} (unreadable)")
        if overrides:
            lines.append(f"{node}: {format_model_mismatch(overrides)}")
        if _vehicle_of(params, node) != plant:
            model_file = params[node].get("vehicle_file") or str(DEFAULT_VEHICLE_FILE)
            lines.append(f"{node}: vehicle_file {model_file} (plant: {plant_file})")
    return lines


def compute_metrics(
    run: RunData,
    speed_kmh: float,
    wall_time_s: float | None = None,
    run_params: Mapping[str, Mapping[str, Any]] | None = None,
) -> RunMetrics:
    """The report's metrics for one run; ``run_params`` (:func:`load_run_params`) gives the
    model-mismatch overrides."""
    deviation_t, deviation = lateral_deviation_series(run)
    status = run.sim_status
    run_state = status.get("run_state", "unknown")
    chassis = run.chassis_status
    # The sim's status comes every diagnostics period of wall time: a recording cut short (a
    # killed recorder) may end with odometry steps after its last status. The run lasted to them.
    last_step_s = float(run.odom_t[-1]) if run.odom_t.size else math.nan
    sim_time = float(np.fmax(float(status.get("sim_time_s", math.nan)), last_step_s))
    swa = run.steering_wheel_angle_rad
    if swa.size >= 2:
        rate = np.diff(swa) / np.maximum(np.diff(run.steering_t), 1e-9)
    else:
        rate = np.zeros(0)
    # Speed error against the reference at the same stamps (the tracker's target speed).
    if run.steering_t.size and run.odom_t.size:
        actual = np.interp(run.steering_t, run.odom_t, run.vx_mps)
        speed_error = actual - run.target_speed_mps
        rms_speed_error = float(np.sqrt(np.mean(speed_error**2)))
    else:
        rms_speed_error = math.nan
    planned_lat = math.nan
    if run.trajectory is not None:
        planned_lat = float(np.max(np.abs(run.trajectory.curvature) * run.trajectory.speed**2))
    ticks = run.solve_time_ms
    rtf = status.get("real_time_factor")
    return RunMetrics(
        controller=run.controllers[-1] if run.controllers else "unknown",
        speed_kmh=speed_kmh,
        reached_goal=run_state == "goal_reached",
        run_state=run_outcome(run_state, run.faults),
        collisions=int(float(status.get("contacts", "0"))),
        max_abs_lateral_deviation_m=_max_abs(deviation),
        max_abs_lateral_deviation_time_s=(float(deviation_t[np.argmax(np.abs(deviation))])
                                          if deviation.size else math.nan),
        max_abs_front_wheel_angle_deg=math.degrees(_max_abs(run.front_wheel_angle_rad)),
        rms_lateral_deviation_m=float(np.sqrt(np.mean(deviation**2))) if deviation.size else math.nan,
        max_abs_lateral_accel_mps2=_max_abs(run.lateral_accel_mps2),
        planned_max_lateral_accel_mps2=planned_lat,
        max_abs_steering_wheel_angle_deg=math.degrees(_max_abs(swa)),
        max_abs_steering_wheel_rate_degps=math.degrees(_max_abs(rate)),
        rms_speed_error_mps=rms_speed_error,
        min_clearance_m=float(status.get("min_clearance_m", math.nan)),
        sim_time_s=sim_time,
        time_to_goal_s=sim_time if run_state == "goal_reached" else None,
        controller_tick_p50_ms=float(np.percentile(ticks, 50)) if ticks.size else math.nan,
        controller_tick_p99_ms=float(np.percentile(ticks, 99)) if ticks.size else math.nan,
        controller_fallbacks=run.fallbacks,
        command_timeouts=int(status.get("command_timeouts", "0")),
        chassis_fallback_episodes=run.faults.get("chassis.fallback_episodes", 0),
        chassis_fallback_total_s=float(chassis.get("fallback_total_s", "0")),
        chassis_fallback_longest_s=float(chassis.get("fallback_longest_s", "0")),
        chassis_rejected_commands=run.faults.get("chassis.rejected_commands", 0),
        chassis_rejected_odometry=run.faults.get("chassis.rejected_odometry", 0),
        chassis_rejected_wheel_states=run.faults.get("chassis.rejected_wheel_states", 0),
        chassis_tracker_refusals=run.faults.get("chassis.tracker_refusals", 0),
        chassis_stale_steps=run.faults.get("chassis.stale_steps", 0),
        sim_rejected_commands=run.faults.get("sim.rejected_commands", 0),
        rejected_trajectories=run.faults.get("tracker.rejected_trajectories", 0),
        tracker_rejected_inputs=run.faults.get("tracker.rejected_inputs", 0),
        wall_time_s=wall_time_s,
        real_time_factor=float(rtf) if rtf is not None else None,
        model_mismatch=model_mismatch(run_params) if run_params is not None else [],
        goal_source=status.get("goal_source", "unknown"),
        goal_pose=_goal_pose(status),
    )


def _goal_pose(status: Mapping[str, str]) -> list[float] | None:
    try:
        return [float(status[f"goal_{name}"]) for name in ("x_m", "y_m", "yaw_rad")]
    except (KeyError, ValueError):
        return None
