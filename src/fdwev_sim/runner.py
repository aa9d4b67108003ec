"""The simulation without ROS: plant + sensing delay + collision + run state + lockstep stepping.

The plant is any :class:`fdwev_sim.plant_interface.VehiclePlant` (default: the project's
:class:`fdwev_sim.plant.FourWheelPlant`); everything around it is here, once for every plant.
The sim node only adapts this class to topics. One step of the lockstep protocol
(``docs/ARCHITECTURE.md``): the runner offers the measurement stamped ``stamp_ns``; the answer is
a wheel command carrying the same stamp; :meth:`SimulationRunner.offer_command` validates it,
holds it (or the last valid one) for one control period, advances the plant, checks the
footprint against the obstacles at every integration step, and updates the run state.
Wall-clock matters (re-send, timeouts, pacing) stay in the node.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from fdwev_common.footprint import VehicleFootprint
from fdwev_common.param_schema import check_config, from_model, tunable
from fdwev_common.run_outcome import RunState
from fdwev_common.scenario import Pose2D, Scenario
from fdwev_common.vehicle_params import VehicleParams
from fdwev_sim import plant as four_wheel
from fdwev_sim.collision import CollisionMonitor
from fdwev_sim.plant import PlantConfig
from fdwev_sim.plant_interface import (
    N_WHEELS,
    WHEEL_NAMES,
    PlantConditions,
    VehiclePlant,
    VehicleSample,
    WheelCommandValues,
    integration_steps,
)
from fdwev_sim.sensing import SensorModel, SensorNoiseConfig

NS_PER_S = 1_000_000_000
#: Commands may exceed the actuator limits by this relative amount (float round-off) [-].
LIMIT_TOLERANCE = 1e-9


class CommandOutcome(str, Enum):
    ADVANCED = "advanced"  # valid command of the current stamp: applied, plant advanced
    REJECTED = "rejected"  # current stamp but invalid values: last valid command held, advanced
    STALE = "stale"  # stamp is not the current step's (duplicate or late): ignored
    FINISHED = "finished"  # the run is over: ignored


@dataclass(frozen=True)
class SimConfig:
    """Settings of a run that are not vehicle or scenario data (the node's parameters)."""

    control_period_s: float = tunable(
        0.02, "control period of the graph (one sim step)", "s", min=0.001, max=1.0
    )
    sensing_delay_s: float = from_model(
        "sensing.delay_s", 0.065, "sensing delay T_delay (paper, section 4.1)", "s", min=0.0, max=1.0
    )
    #: Settings of the built-in plants (the scenario's road adhesion replaces road_adhesion_mu).
    plant: PlantConfig = field(default_factory=PlantConfig)
    noise: SensorNoiseConfig = field(default_factory=SensorNoiseConfig)

    def __post_init__(self) -> None:
        check_config(self)


def check_wheel_command(
    steering_angle_rad: np.ndarray, torque_nm: np.ndarray, steering_limit_rad: float, torque_limit_nm: float
) -> str | None:
    """The reason a wheel command is invalid (naming the field and wheel), or None."""
    for name, values, limit, unit in (
        ("steering_angle_rad", steering_angle_rad, steering_limit_rad, "rad (steering angle limit)"),
        ("torque_nm", torque_nm, torque_limit_nm, "N m (motor torque limit)"),
    ):
        if len(values) != N_WHEELS:
            return f"{name} has {len(values)} entries, expected {N_WHEELS}"
        for i, value in enumerate(values.tolist()):  # Python floats: cheaper to test than numpy's
            if not math.isfinite(value):
                return f"{name}[{i}] ({WHEEL_NAMES[i]}) is {value}"
            if abs(value) > limit * (1.0 + LIMIT_TOLERANCE):
                return f"{name}[{i}] ({WHEEL_NAMES[i]}) = {value} is outside +-{limit} {unit}"
    return None


class SimulationRunner:
    """One scenario run of a plant, stepped one control period at a time.

    ``plant``: built for this scenario's start and road (:class:`PlantConditions`); default the
    project's plant with ``config.plant``.
    """

    def __init__(
        self,
        vehicle: VehicleParams,
        scenario: Scenario,
        config: SimConfig | None = None,
        plant: VehiclePlant | None = None,
    ) -> None:
        self.config = config or SimConfig()
        self.vehicle = vehicle
        self.scenario = scenario
        if plant is None:
            conditions = PlantConditions.from_scenario(scenario)
            plant = four_wheel.PLUGIN.build(vehicle, conditions, self.config.plant)
        self.plant = plant
        self.steering_limit_rad = vehicle.steering_actuator.angle_limit_rad
        self.torque_limit_nm = vehicle.drive_motor.torque_limit_nm
        self.period_steps = integration_steps(self.config.control_period_s, plant.integration_step_s)
        self.period_ns = round(self.config.control_period_s * NS_PER_S)
        self.sensors = SensorModel(self.plant, self.config.sensing_delay_s, self.config.noise)
        self.collisions = CollisionMonitor(VehicleFootprint.from_vehicle(vehicle), scenario.obstacles)
        self.step_index = 0
        self.command_timeouts = 0
        self.rejected_commands = 0
        self.last_rejection: str | None = None
        self.held = WheelCommandValues(np.zeros(N_WHEELS), np.zeros(N_WHEELS))
        self.run_state = RunState.WAITING
        #: The goal the run ends at (the scenario's until :meth:`drive_to`).
        self.goal: Pose2D = scenario.goal
        self._measurement: VehicleSample | None = None
        if self.collisions.check(self.plant.poses(self.plant.state[None, :])):
            self.run_state = RunState.COLLISION

    # -- the current step -------------------------------------------------------------------------
    @property
    def stamp_ns(self) -> int:
        """Stamp of the current step: k * control period, in integer nanoseconds (exact matching)."""
        return self.step_index * self.period_ns

    @property
    def sim_time_s(self) -> float:
        return self.stamp_ns / NS_PER_S

    def measurement(self) -> VehicleSample:
        """The sensor sample of the current step (computed once per step: re-sends are identical)."""
        if self._measurement is None:
            self._measurement = self.sensors.measure()
        return self._measurement

    # -- lockstep ----------------------------------------------------------------------------------
    def offer_command(
        self, stamp_ns: int, steering_angle_rad: np.ndarray, torque_nm: np.ndarray
    ) -> CommandOutcome:
        """Apply the wheel command answering the current step, if its stamp matches."""
        if self.run_state.finished:
            return CommandOutcome.FINISHED
        if stamp_ns != self.stamp_ns:
            return CommandOutcome.STALE
        reason = self.hold_command(steering_angle_rad, torque_nm)
        self._advance()
        return CommandOutcome.ADVANCED if reason is None else CommandOutcome.REJECTED

    def advance_on_timeout(self) -> None:
        """The command of the current step did not come in time: count it, hold the last one."""
        if self.run_state.finished:
            return
        self.command_timeouts += 1
        self._advance()

    def hold_command(self, steering_angle_rad: np.ndarray, torque_nm: np.ndarray) -> str | None:
        """Hold a command without advancing (realtime mode); returns the reason if rejected."""
        steer = np.asarray(steering_angle_rad, dtype=float).ravel()
        torque = np.asarray(torque_nm, dtype=float).ravel()
        reason = check_wheel_command(steer, torque, self.steering_limit_rad, self.torque_limit_nm)
        if reason is None:
            self.held = WheelCommandValues(steer.copy(), torque.copy())
        else:
            self.reject_command(reason)
        return reason

    def reject_command(self, reason: str) -> None:
        """Count a wheel command refused before it was held (invalid values, undecodable bytes)."""
        self.rejected_commands += 1
        self.last_rejection = reason

    def advance_held(self, command_timed_out: bool = False) -> None:
        """Advance one period with the held command (realtime mode: the wall clock paces)."""
        if self.run_state.finished:
            return
        if command_timed_out:
            self.command_timeouts += 1
        self._advance()

    def drive_to(self, goal: Pose2D) -> None:
        """End the run at ``goal`` (within the scenario's tolerance) instead: the goal the
        planner's current plan drives to (graph_contract.ACTIVE_GOAL)."""
        self.goal = goal

    @property
    def goal_source(self) -> str:
        """``scenario`` while the goal is the scenario's position, else ``outside`` (planning/goal)."""
        scenario_goal = self.scenario.goal
        same = (self.goal.x_m, self.goal.y_m) == (scenario_goal.x_m, scenario_goal.y_m)
        return "scenario" if same else "outside"

    def _advance(self) -> None:
        if self.run_state is RunState.WAITING:
            self.run_state = RunState.RUNNING
        history = self.plant.step(self.held, self.config.control_period_s)
        if history.ndim != 2 or history.shape[0] != self.period_steps:
            raise ValueError(
                f"the plant's step over {self.config.control_period_s} s returned {history.shape[:1]} "
                f"rows, expected one per integration step ({self.period_steps})"
            )
        self.sensors.record(history)
        self.step_index += 1
        self._measurement = None
        poses = self.plant.poses(history)
        touched = self.collisions.check(poses)
        if touched:
            self.run_state = RunState.COLLISION
        elif self._distance_to_goal_m(poses[-1]) <= self.scenario.goal_tolerance_m:
            self.run_state = RunState.GOAL_REACHED
        elif self.sim_time_s >= self.scenario.time_limit_s - 1e-12:
            self.run_state = RunState.TIMEOUT

    # -- reporting -----------------------------------------------------------------------------------
    def diagnostic_values(self) -> dict[str, str]:
        """Key-values of the sim's run status (graph_contract.SIM_RUN_STATUS; the node adds the
        real-time factor)."""
        pose = self.plant.poses(self.plant.state[None, :])[0]
        return {
            "run_state": self.run_state.value,
            "sim_time_s": f"{self.sim_time_s:.3f}",
            "steps": str(self.step_index),
            "command_timeouts": str(self.command_timeouts),
            "rejected_commands": str(self.rejected_commands),
            "min_clearance_m": f"{self.collisions.min_clearance_m:.3f}",
            "contacts": str(self.collisions.contacts),
            "contact_obstacles": ",".join(self.collisions.contacted_ids),
            "distance_to_goal_m": f"{self._distance_to_goal_m(pose):.3f}",
            "goal_source": self.goal_source,
            "goal_x_m": repr(self.goal.x_m),
            "goal_y_m": repr(self.goal.y_m),
            "goal_yaw_rad": repr(self.goal.yaw_rad),
            "scenario": self.scenario.name,
        }

    def _distance_to_goal_m(self, pose: np.ndarray) -> float:
        goal = self.goal
        return math.hypot(pose[0] - goal.x_m, pose[1] - goal.y_m)
