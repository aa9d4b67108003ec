"""The seam between the sim node and a vehicle model: what a plant is, what it reports, how it
is registered (the plant counterpart of :mod:`fdwev_control.tracking`).

The sim node (:class:`fdwev_sim.runner.SimulationRunner`) owns everything around the vehicle
model: the lockstep protocol, command validation, the sensing delay line, measurement noise,
collision checks, the run state and the diagnostics. A plant only integrates its equations and
reports the vehicle's true state, so a new vehicle model is one class, not a node.

Frames and units (REP-103, SI): ``map`` is the fixed world frame; ``base_link`` has its origin
at the **mass centre**, x forward, y left, z up; poses are of the mass centre in ``map``, the
twist is in ``base_link``. The body footprint (:mod:`fdwev_common.footprint`) and the wheel
positions (:meth:`VehicleParams.wheel_positions_m`) are relative to the mass centre too. Wheel
arrays have four entries in the order FL, FR, RL, RR (:data:`WHEEL_NAMES`).

To add a plant, implement :class:`VehiclePlant` and register a :class:`PlantPlugin` for it as a
Python entry point of group ``fdwev.plants`` (:data:`PLANT_GROUP`) in your own package; the sim
node's ``plant`` parameter can then name it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from fdwev_common.scenario import Pose2D, Scenario
from fdwev_common.vehicle_params import VehicleParams

N_WHEELS = 4
WHEEL_NAMES = ("FL", "FR", "RL", "RR")
#: Entry-point group under which packages register vehicle plants for the sim node.
PLANT_GROUP = "fdwev.plants"


def integration_steps(duration_s: float, integration_step_s: float) -> int:
    """Number of integration steps in ``duration_s``; it must be a positive whole multiple."""
    steps = round(duration_s / integration_step_s)
    if steps < 1 or abs(steps * integration_step_s - duration_s) > 1e-9 * max(1.0, duration_s):
        raise ValueError(
            f"duration {duration_s} s is not a positive whole multiple of the plant's integration "
            f"step {integration_step_s} s"
        )
    return steps


@dataclass(frozen=True)
class WheelCommandValues:
    """One wheel command: the road-wheel steering angles [rad, positive left] and the motor
    torques [N m, positive driving forward], per wheel (FL, FR, RL, RR)."""

    steering_angle_rad: np.ndarray
    torque_nm: np.ndarray


@dataclass(frozen=True)
class VehicleSample:
    """The vehicle at one instant: what a plant reports of one of its states (true values) and,
    delayed and with noise, what the sensors publish (Odometry, Imu, WheelStates).

    Every field is required: the chassis allocation distributes the torque by the wheels'
    normal loads and bounds it by the friction left beside their lateral tyre forces, so a plant
    must report both.
    """

    #: Mass centre (``base_link`` origin) in ``map`` [m], and the yaw of ``base_link`` [rad].
    x_m: float
    y_m: float
    yaw_rad: float
    #: Velocity of the mass centre in ``base_link`` [m/s], yaw rate [rad/s].
    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float
    #: Body-frame acceleration of the mass centre, a_x = dv_x/dt - r v_y, a_y = dv_y/dt + r v_x
    #: [m/s^2] (what a level accelerometer there reads, without gravity).
    longitudinal_acceleration_mps2: float
    lateral_acceleration_mps2: float
    #: Per wheel: actual road-wheel steering angle [rad], spin speed [rad/s], motor torque after
    #: its lag and limits [N m], slip ratio [-], slip angle [rad] (positive: force to the left).
    steering_angle_rad: np.ndarray
    angular_speed_radps: np.ndarray
    torque_nm: np.ndarray
    longitudinal_slip: np.ndarray
    slip_angle_rad: np.ndarray
    #: Per wheel: normal load [N] and tyre forces in the wheel frame [N].
    normal_load_n: np.ndarray
    longitudinal_force_n: np.ndarray
    lateral_force_n: np.ndarray


#: The scalar fields of :class:`VehicleSample`, in its order.
SCALAR_FIELDS = (
    "x_m", "y_m", "yaw_rad", "vx_mps", "vy_mps", "yaw_rate_radps",
    "longitudinal_acceleration_mps2", "lateral_acceleration_mps2",
)
#: The per-wheel fields of :class:`VehicleSample` (the arrays of fdwev_msgs/WheelStates).
WHEEL_FIELDS = (
    "steering_angle_rad", "angular_speed_radps", "torque_nm", "longitudinal_slip", "slip_angle_rad",
    "normal_load_n", "longitudinal_force_n", "lateral_force_n",
)


@dataclass(frozen=True)
class PlantConditions:
    """What a run gives a plant besides the vehicle data: where it starts and the road."""

    start: Pose2D
    #: Forward speed at the start, wheels rolling [m/s].
    initial_speed_mps: float
    #: Road adhesion coefficient mu of the scenario.
    road_adhesion_mu: float

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> PlantConditions:
        return cls(scenario.start, scenario.initial_speed_mps, scenario.road_adhesion_mu)


class VehiclePlant(Protocol):
    """A vehicle model the sim node drives, one control period at a time.

    The state is a 1-D float array whose layout is the plant's own; the sim node never reads
    it, it stores rows of it (the sensing delay line) and hands them back to :meth:`sample` and
    :meth:`poses`. So a state row must hold everything :meth:`sample` needs (actuator states
    included): the delayed row then gives the delayed measurement exactly.
    """

    @property
    def integration_step_s(self) -> float:
        """Time between the rows :meth:`step` returns [s]; the control period and the sensing
        delay must be whole multiples of it."""

    @property
    def state(self) -> np.ndarray:
        """A copy of the current state vector."""

    def step(self, command: WheelCommandValues, duration_s: float) -> np.ndarray:
        """Hold ``command`` for ``duration_s`` and integrate; returns the state after every
        integration step, one row each (``round(duration_s / integration_step_s)`` rows).

        The sim node passes only finite commands within the vehicle file's angle and torque
        limits; what the actuators make of them (lags, rate and power limits) is the plant's.
        """

    def poses(self, states: np.ndarray) -> np.ndarray:
        """``(n, 3)``: x, y [m] and yaw [rad] of the mass centre in ``map`` for each of the
        ``n`` state rows (the collision check runs at every integration step)."""

    def sample(self, state: np.ndarray | None = None) -> VehicleSample:
        """The true values of a state row (default: the current state)."""


@dataclass(frozen=True)
class PlantPlugin:
    """A vehicle plant for the sim node: the project's plant and the single-track plant are two,
    another package adds its own as an entry point whose name becomes a value of the sim node's
    ``plant`` parameter::

        [project.entry-points."fdwev.plants"]
        point_mass = "my_package.point_mass:PLUGIN"   # PLUGIN = PlantPlugin(...)

    ``build(vehicle, conditions, config)`` makes the plant (a ValueError names a bad input).
    With a ``config_class`` (a frozen dataclass whose fields are declared with
    :func:`fdwev_common.param_schema.tunable`), ``config`` is built from the ``<name>.<field>``
    parameters the sim declares from those declarations; without one, ``config`` is None.
    """

    build: Callable[[VehicleParams, PlantConditions, Any], VehiclePlant]
    config_class: type | None = None
