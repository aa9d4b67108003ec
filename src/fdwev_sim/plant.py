"""Nonlinear planar model of a four-wheel-steered, four-wheel-driven EV (stands in for CarSim).

States (20): the planar chassis ``X, Y, yaw`` (``map``), ``v_x, v_y, yaw rate`` (``base_link``,
REP-103), two load-transfer accelerations, and per wheel (order FL, FR, RL, RR) the spin speed,
the actual steering angle and the delivered motor torque state.

Physics per wheel (one compiled pass over the four wheels per derivative evaluation):

* Magic Formula tyre with combined slip and load sensitivity (:mod:`fdwev_sim.tyre`).
* Quasi-static longitudinal and lateral load transfer ``dFz = m a h / L`` and ``m a h / t``. The
  accelerations that set it pass through a first-order lag (``load_transfer_lag_s``): it breaks
  the algebraic loop loads -> forces -> accelerations -> loads, and stands in for pitch/roll
  dynamics; in steady state the transfer is exactly quasi-static. Lateral transfer is split
  between the axles by ``front_lateral_transfer_share`` (default: the static front axle share).
* Aerodynamic drag ``1/2 rho C_d A v_x |v_x|`` and rolling resistance ``c_rr F_z r`` as a moment
  at each wheel.
* Steering actuator: the command is clipped to the angle limit, then followed by a first-order
  lag whose rate is clipped to the rate limit.
* Motor: the command is clipped to the torque limit, then followed by a first-order lag; the
  delivered torque is further limited by the power limit ``|T| <= P / |omega|``.

Low speed. The slip ratio ``(omega r - v_x) / max(|v_x|, v_floor)`` and the lateral slip
``tan(alpha) = -v_y / max(|v_x|, v_floor,lat)`` never divide by ~0. The wheel-spin mode has the stiffness
``r^2 K_kappa / (J v)``; the floor is raised (``effective_slip_speed_floors``) to the speed at which
the explicit RK4 step stays stable, so the plant is well-behaved at any speed. Below the floor the
tyre acts as a linear damper on the slip speed, which is what makes braking to a stop settle
without oscillation. A negative (braking) torque fades out linearly below
``standstill_wheel_speed_radps``: it brakes a rolling wheel and holds a stopped one, but never
drives the vehicle backwards. Reverse driving is not modelled.

Integration: fixed-step RK4 at ``integration_rate_hz`` (>= 500 Hz), independent of the control
period; commands are held over a call to :meth:`FourWheelPlant.step`. The derivative and the RK4
loop are compiled with numba (``scripts/bench_plant`` prints the plain-Python figure too).

This is the sim node's default plant (``plant:=fdwev``), one :class:`fdwev_sim.plant_interface.VehiclePlant`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from fdwev_common import float_ops
from fdwev_common.param_schema import check_config, from_model, tunable
from fdwev_common.scenario import Pose2D
from fdwev_common.vehicle_params import GRAVITY_MPS2, VehicleParams, tyre_cornering_stiffness_npr
from fdwev_sim.plant_interface import (
    N_WHEELS,
    PlantConditions,
    PlantPlugin,
    VehiclePlant,
    VehicleSample,
    WheelCommandValues,
    integration_steps,
)
from fdwev_sim.tyre import combined_slip_forces, pack_tyre_coefficients, peak_force

# -- state layout -----------------------------------------------------------------------------------
X, Y, YAW, VX, VY, YAW_RATE, AX_LAGGED, AY_LAGGED = range(8)
OMEGA_0, STEER_0, TORQUE_0 = 8, 12, 16
OMEGA = slice(OMEGA_0, OMEGA_0 + 4)
STEER = slice(STEER_0, STEER_0 + 4)
TORQUE = slice(TORQUE_0, TORQUE_0 + 4)
N_STATES = 20

# -- rows of the per-wheel quantities computed in each derivative evaluation ----------------------------
(
    Q_LOAD, Q_SLIP_RATIO, Q_TAN_SLIP_ANGLE, Q_FX, Q_FY, Q_FX_BODY, Q_FY_BODY, Q_DELIVERED,
    Q_ROLLING_MOMENT,
) = range(9)
N_WHEEL_ROWS = 9

# -- packed parameter vector (numba takes arrays, not dataclasses) -----------------------------------
(
    P_MASS, P_IZ, P_CG_HEIGHT, P_WHEEL_RADIUS, P_WHEEL_INERTIA, P_DRAG, P_ROLLING,
    P_WHEELBASE, P_TRACK, P_LF, P_LR, P_STEER_RATE, P_STEER_TAU, P_TORQUE_LIMIT, P_POWER_LIMIT,
    P_MOTOR_TAU, P_FLOOR_LONG, P_FLOOR_LAT, P_STANDSTILL_OMEGA, P_LOAD_LAG, P_GRAVITY,
) = range(21)
N_PARAMS = 21

# -- per-wheel constant rows: position, static load, load-transfer coefficients -----------------------
W_X, W_Y, W_STATIC_LOAD, W_LONG_TRANSFER, W_LAT_TRANSFER = range(5)

#: |lambda dt| kept below this for the stiffest linear mode (RK4 is stable up to about 2.78).
RK4_STABILITY_MARGIN = 2.5


@dataclass(frozen=True)
class PlantConfig:
    """Numerical and modelling settings of the plant that are not vehicle data."""

    integration_rate_hz: float = tunable(
        1000.0, "internal fixed-step RK4 rate of the plant, independent of the control period", "Hz",
        min=500.0, max=20000.0,
    )
    road_adhesion_mu: float = from_model(
        "road_adhesion_mu", 0.85, "road adhesion coefficient mu (the paper's 0.85)", min=0.05, max=1.5
    )
    load_transfer_lag_s: float = tunable(
        0.05, "lag of the accelerations that set the load transfer (stands in for pitch/roll)", "s",
        min=0.001, max=1.0,
    )
    #: Share of the lateral load transfer taken by the front axle; None: static front axle share.
    front_lateral_transfer_share: float | None = None
    # Both slip-speed floors are raised further for stability (effective_slip_speed_floors).
    min_longitudinal_slip_speed_mps: float = tunable(
        1.0, "lower bound of the slip-ratio denominator", "m/s", min=0.01, max=10.0
    )
    min_lateral_slip_speed_mps: float = tunable(
        0.5, "lower bound of the slip-angle denominator", "m/s", min=0.01, max=10.0
    )
    standstill_wheel_speed_radps: float = tunable(
        1.0, "wheel speed below which braking torque and rolling resistance fade out", "rad/s",
        min=0.01, max=10.0,
    )

    def __post_init__(self) -> None:
        check_config(self)
        share = self.front_lateral_transfer_share
        if share is not None and not (0.0 <= share <= 1.0):
            raise ValueError(f"PlantConfig.front_lateral_transfer_share must be within [0, 1], got {share}")


@dataclass
class CommandLimits:
    """Which wheels' last command was clipped (the plant clips, it does not reject)."""

    steering_clipped: np.ndarray = field(default_factory=lambda: np.zeros(N_WHEELS, dtype=bool))
    torque_clipped: np.ndarray = field(default_factory=lambda: np.zeros(N_WHEELS, dtype=bool))


# =====================================================================================================
# compiled core
# =====================================================================================================


@njit(cache=True)
def _wheel_quantities(
    state: np.ndarray, mu: float, p: np.ndarray, wheels: np.ndarray, tyre: np.ndarray, q: np.ndarray
) -> None:
    """Fill ``q`` (N_WHEEL_ROWS x N_WHEELS) with the rows Q_* (loads, slips, tyre forces in wheel
    and body frame, torques) of the four wheels.

    One compiled pass over the wheels (a loop, not numpy array expressions: inside numba each
    array expression allocates a temporary, which made the derivative slower; for the same
    reason the caller owns ``q``).
    """
    # Quasi-static load transfer from the lagged body accelerations.
    longitudinal = p[P_MASS] * state[AX_LAGGED] * p[P_CG_HEIGHT] / p[P_WHEELBASE]
    lateral = p[P_MASS] * state[AY_LAGGED] * p[P_CG_HEIGHT] / p[P_TRACK]
    radius = p[P_WHEEL_RADIUS]
    for i in range(N_WHEELS):
        transfer = longitudinal * wheels[W_LONG_TRANSFER, i] + lateral * wheels[W_LAT_TRANSFER, i]
        load = max(wheels[W_STATIC_LOAD, i] + transfer, 0.0)
        # Wheel-centre velocity in the body frame, then in the wheel frame.
        vx_body = state[VX] - state[YAW_RATE] * wheels[W_Y, i]
        vy_body = state[VY] + state[YAW_RATE] * wheels[W_X, i]
        cos_s = math.cos(state[STEER_0 + i])
        sin_s = math.sin(state[STEER_0 + i])
        vx_wheel = vx_body * cos_s + vy_body * sin_s
        vy_wheel = -vx_body * sin_s + vy_body * cos_s
        speed = abs(vx_wheel)
        omega = state[OMEGA_0 + i]
        slip_ratio = (omega * radius - vx_wheel) / max(speed, p[P_FLOOR_LONG])
        tan_slip_angle = -vy_wheel / max(speed, p[P_FLOOR_LAT])
        fx, fy = combined_slip_forces(load, slip_ratio, tan_slip_angle, mu, tyre)

        # Motor: power limit on the lagged torque; braking fades out at standstill (never reverses).
        available = min(p[P_TORQUE_LIMIT], p[P_POWER_LIMIT] / max(abs(omega), 1e-6))
        delivered = min(max(state[TORQUE_0 + i], -available), available)
        rolling_direction = min(max(omega / p[P_STANDSTILL_OMEGA], -1.0), 1.0)
        if delivered < 0.0:
            delivered *= max(rolling_direction, 0.0)

        q[Q_LOAD, i] = load
        q[Q_SLIP_RATIO, i] = slip_ratio
        q[Q_TAN_SLIP_ANGLE, i] = tan_slip_angle
        q[Q_FX, i] = fx
        q[Q_FY, i] = fy
        q[Q_FX_BODY, i] = fx * cos_s - fy * sin_s
        q[Q_FY_BODY, i] = fx * sin_s + fy * cos_s
        q[Q_DELIVERED, i] = delivered
        q[Q_ROLLING_MOMENT, i] = p[P_ROLLING] * radius * load * rolling_direction


@njit(cache=True)
def _body_accelerations(state: np.ndarray, q: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """a_x, a_y (body frame, from the force sums incl. aerodynamic drag)."""
    drag = p[P_DRAG] * state[VX] * abs(state[VX])
    ax = (q[Q_FX_BODY].sum() - drag) / p[P_MASS]
    ay = q[Q_FY_BODY].sum() / p[P_MASS]
    return ax, ay


@njit(cache=True)
def _derivative(
    state: np.ndarray,
    steer_cmd: np.ndarray,
    torque_cmd: np.ndarray,
    mu: float,
    p: np.ndarray,
    wheels: np.ndarray,
    tyre: np.ndarray,
    q: np.ndarray,
    d: np.ndarray,
) -> None:
    """Fill ``d`` with d state / dt (the equations of the module docstring); ``q`` is scratch
    for the wheel quantities."""
    _wheel_quantities(state, mu, p, wheels, tyre, q)
    ax, ay = _body_accelerations(state, q, p)
    vx = state[VX]
    vy = state[VY]
    yaw_rate = state[YAW_RATE]
    cos_yaw = math.cos(state[YAW])
    sin_yaw = math.sin(state[YAW])

    d[X] = vx * cos_yaw - vy * sin_yaw
    d[Y] = vx * sin_yaw + vy * cos_yaw
    d[YAW] = yaw_rate
    d[VX] = ax + yaw_rate * vy
    d[VY] = ay - yaw_rate * vx
    yaw_moment = 0.0
    rate = p[P_STEER_RATE]
    for i in range(N_WHEELS):
        yaw_moment += wheels[W_X, i] * q[Q_FY_BODY, i] - wheels[W_Y, i] * q[Q_FX_BODY, i]
        d[OMEGA_0 + i] = (
            q[Q_DELIVERED, i] - p[P_WHEEL_RADIUS] * q[Q_FX, i] - q[Q_ROLLING_MOMENT, i]
        ) / p[P_WHEEL_INERTIA]
        d[STEER_0 + i] = min(max((steer_cmd[i] - state[STEER_0 + i]) / p[P_STEER_TAU], -rate), rate)
        d[TORQUE_0 + i] = (torque_cmd[i] - state[TORQUE_0 + i]) / p[P_MOTOR_TAU]
    d[YAW_RATE] = yaw_moment / p[P_IZ]
    d[AX_LAGGED] = (ax - state[AX_LAGGED]) / p[P_LOAD_LAG]
    d[AY_LAGGED] = (ay - state[AY_LAGGED]) / p[P_LOAD_LAG]


@njit(cache=True)
def _integrate_rk4(
    state: np.ndarray,
    steer_cmd: np.ndarray,
    torque_cmd: np.ndarray,
    mu: float,
    p: np.ndarray,
    wheels: np.ndarray,
    tyre: np.ndarray,
    dt: float,
    history: np.ndarray,
) -> np.ndarray:
    """Advance ``history.shape[0]`` RK4 steps; row i of ``history`` receives the state after step i.

    The stages and slopes live in buffers allocated once per call (array expressions would
    allocate a temporary for each); each element is computed as ``x + h k`` and
    ``x + dt/6 (k1 + 2 k2 + 2 k3 + k4)``, in that order.
    """
    x = state.copy()
    q = np.empty((N_WHEEL_ROWS, N_WHEELS))
    buffers = np.empty((5, N_STATES))
    k1, k2, k3, k4, stage = buffers[0], buffers[1], buffers[2], buffers[3], buffers[4]
    for i in range(history.shape[0]):
        _derivative(x, steer_cmd, torque_cmd, mu, p, wheels, tyre, q, k1)
        _rk4_stage(x, 0.5 * dt, k1, stage)
        _derivative(stage, steer_cmd, torque_cmd, mu, p, wheels, tyre, q, k2)
        _rk4_stage(x, 0.5 * dt, k2, stage)
        _derivative(stage, steer_cmd, torque_cmd, mu, p, wheels, tyre, q, k3)
        _rk4_stage(x, dt, k3, stage)
        _derivative(stage, steer_cmd, torque_cmd, mu, p, wheels, tyre, q, k4)
        for j in range(N_STATES):
            x[j] = x[j] + (dt / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        history[i, :] = x
    return x


#: np.clip of one number (fdwev_common.float_ops.clip), compiled for the plant's kernels.
_clip = njit(cache=True)(float_ops.clip)


@njit(cache=True)
def clip_to_limit(values: np.ndarray, limit: float, clipped: np.ndarray, flags: np.ndarray) -> bool:
    """``clipped = np.clip(values, -limit, limit)`` and ``flags = clipped != values``; False,
    the outputs incomplete, if a value is not finite."""
    for i in range(values.size):
        value = values[i]
        if not math.isfinite(value):
            return False
        bounded = _clip(value, -limit, limit)
        clipped[i] = bounded
        flags[i] = bounded != value
    return True


@njit(cache=True)
def _rk4_stage(x: np.ndarray, h: float, k: np.ndarray, stage: np.ndarray) -> None:
    """stage = x + h k, element by element."""
    for j in range(x.size):
        stage[j] = x[j] + h * k[j]


# =====================================================================================================
# Python interface
# =====================================================================================================


def effective_slip_speed_floors(vehicle: VehicleParams, config: PlantConfig) -> tuple[float, float, float]:
    """Slip-ratio floor, slip-angle floor [m/s] and standstill wheel speed [rad/s] actually used.

    Each is the configured value or, if larger, the value at which the stiffest linearised mode it
    controls satisfies |lambda| dt <= RK4_STABILITY_MARGIN. The stiffest load is taken as half the
    vehicle's weight on one tyre (conservative).
    """
    c = vehicle.chassis
    dt = 1.0 / config.integration_rate_hz
    heavy_load = 0.5 * c.mass_kg * GRAVITY_MPS2
    tyre = pack_tyre_coefficients(vehicle.tyre)
    peak = peak_force(heavy_load, config.road_adhesion_mu, tyre)
    slip_stiffness = (
        vehicle.tyre.longitudinal_stiffness_factor * vehicle.tyre.longitudinal_shape_factor * peak
    )
    # Relative slip speed mode of wheel against a quarter of the car: K (r^2/J + 1/(m/4)) / v.
    wheel_mode_x_speed = slip_stiffness * (c.wheel_radius_m**2 / c.wheel_inertia_kgm2 + 4.0 / c.mass_kg)
    longitudinal = max(config.min_longitudinal_slip_speed_mps, wheel_mode_x_speed * dt / RK4_STABILITY_MARGIN)
    cornering = 4.0 * tyre_cornering_stiffness_npr(vehicle.tyre, heavy_load)
    lever = max(c.cg_to_front_axle_m, c.cg_to_rear_axle_m)
    lateral_mode_x_speed = cornering * (1.0 / c.mass_kg + lever**2 / c.yaw_inertia_kgm2)
    lateral = max(config.min_lateral_slip_speed_mps, lateral_mode_x_speed * dt / RK4_STABILITY_MARGIN)
    brake_mode = vehicle.drive_motor.torque_limit_nm / c.wheel_inertia_kgm2
    standstill = max(config.standstill_wheel_speed_radps, brake_mode * dt / RK4_STABILITY_MARGIN)
    return longitudinal, lateral, standstill


def pack_plant_parameters(vehicle: VehicleParams, config: PlantConfig) -> np.ndarray:
    """The parameter vector of the compiled derivative."""
    c = vehicle.chassis
    floor_long, floor_lat, standstill = effective_slip_speed_floors(vehicle, config)
    p = np.empty(N_PARAMS)
    p[P_MASS] = c.mass_kg
    p[P_IZ] = c.yaw_inertia_kgm2
    p[P_CG_HEIGHT] = c.cg_height_m
    p[P_WHEEL_RADIUS] = c.wheel_radius_m
    p[P_WHEEL_INERTIA] = c.wheel_inertia_kgm2
    p[P_DRAG] = 0.5 * c.air_density_kgpm3 * c.drag_area_m2
    p[P_ROLLING] = c.rolling_resistance_coeff
    p[P_WHEELBASE] = vehicle.wheelbase_m
    p[P_TRACK] = c.track_width_m
    p[P_LF] = c.cg_to_front_axle_m
    p[P_LR] = c.cg_to_rear_axle_m
    p[P_STEER_RATE] = vehicle.steering_actuator.rate_limit_radps
    p[P_STEER_TAU] = vehicle.steering_actuator.time_constant_s
    p[P_TORQUE_LIMIT] = vehicle.drive_motor.torque_limit_nm
    p[P_POWER_LIMIT] = vehicle.drive_motor.power_limit_w
    p[P_MOTOR_TAU] = vehicle.drive_motor.time_constant_s
    p[P_FLOOR_LONG] = floor_long
    p[P_FLOOR_LAT] = floor_lat
    p[P_STANDSTILL_OMEGA] = standstill
    p[P_LOAD_LAG] = config.load_transfer_lag_s
    p[P_GRAVITY] = GRAVITY_MPS2
    return p


def wheel_constants(vehicle: VehicleParams, config: PlantConfig) -> np.ndarray:
    """Rows W_*: wheel position, static load, and the load change per unit of the longitudinal
    (``m a_x h / L``) and lateral (``m a_y h / t``) transfer; columns FL, FR, RL, RR."""
    c = vehicle.chassis
    share = config.front_lateral_transfer_share
    if share is None:
        share = c.cg_to_rear_axle_m / vehicle.wheelbase_m
    front_static, rear_static = vehicle.static_axle_loads_n()
    wheels = np.empty((5, N_WHEELS))
    wheels[W_X] = [xy[0] for xy in vehicle.wheel_positions_m()]
    wheels[W_Y] = [xy[1] for xy in vehicle.wheel_positions_m()]
    wheels[W_STATIC_LOAD] = 0.5 * np.array([front_static, front_static, rear_static, rear_static])
    # Accelerating (a_x > 0) loads the rear axle; turning left (a_y > 0) loads the right wheels.
    wheels[W_LONG_TRANSFER] = [-0.5, -0.5, 0.5, 0.5]
    wheels[W_LAT_TRANSFER] = [-share, share, -(1.0 - share), 1.0 - share]
    return wheels


class FourWheelPlant:
    """The 4WIS/4WID vehicle: hold wheel commands, integrate, report the state and its sample
    (a :class:`fdwev_sim.plant_interface.VehiclePlant`)."""

    def __init__(
        self,
        vehicle: VehicleParams,
        config: PlantConfig | None = None,
        start: Pose2D | None = None,
        initial_speed_mps: float = 0.0,
    ) -> None:
        self.vehicle = vehicle
        self.config = config or PlantConfig()
        if not math.isfinite(initial_speed_mps) or initial_speed_mps < 0.0:
            raise ValueError(
                f"initial_speed_mps must be finite and >= 0 (no reverse), got {initial_speed_mps}"
            )
        self.mu = float(self.config.road_adhesion_mu)
        self._step_s = 1.0 / self.config.integration_rate_hz
        self._params = pack_plant_parameters(vehicle, self.config)
        self._tyre = pack_tyre_coefficients(vehicle.tyre)
        self._wheels = self.wheel_table(vehicle, self.config)
        self.steering_limit_rad = vehicle.steering_actuator.angle_limit_rad
        self.torque_limit_nm = vehicle.drive_motor.torque_limit_nm
        self.last_limits = CommandLimits()
        self.steps = 0

        pose = start or Pose2D(0.0, 0.0, 0.0)
        state = np.zeros(N_STATES)
        state[X], state[Y], state[YAW] = pose.x_m, pose.y_m, pose.yaw_rad
        state[VX] = initial_speed_mps
        state[OMEGA] = initial_speed_mps / vehicle.chassis.wheel_radius_m
        self._state = state

    def wheel_table(self, vehicle: VehicleParams, config: PlantConfig) -> np.ndarray:
        """Rows W_* of the wheels (:func:`wheel_constants`; the single-track plant moves them)."""
        return wheel_constants(vehicle, config)

    # -- state ------------------------------------------------------------------------------------
    @property
    def integration_step_s(self) -> float:
        return self._step_s

    @property
    def state(self) -> np.ndarray:
        """A copy of the 20-element state vector (layout: module constants)."""
        return self._state.copy()

    @property
    def time_s(self) -> float:
        return self.steps * self._step_s

    @property
    def slip_speed_floors(self) -> tuple[float, float, float]:
        """The floors actually used (see :func:`effective_slip_speed_floors`)."""
        return (
            float(self._params[P_FLOOR_LONG]),
            float(self._params[P_FLOOR_LAT]),
            float(self._params[P_STANDSTILL_OMEGA]),
        )

    # -- stepping -----------------------------------------------------------------------------------
    def step(self, command: WheelCommandValues, duration_s: float) -> np.ndarray:
        """Hold the command for ``duration_s`` and integrate; returns the states after every step.

        Commands beyond the actuators' angle and torque limits are clipped to them (recorded in
        :attr:`last_limits`); the caller rejects non-finite values before this.
        """
        steer = np.asarray(command.steering_angle_rad, dtype=float).reshape(N_WHEELS)
        torque = np.asarray(command.torque_nm, dtype=float).reshape(N_WHEELS)
        steer_clipped, torque_clipped = np.empty(N_WHEELS), np.empty(N_WHEELS)
        limits = CommandLimits(np.empty(N_WHEELS, dtype=bool), np.empty(N_WHEELS, dtype=bool))
        if not (
            clip_to_limit(steer, self.steering_limit_rad, steer_clipped, limits.steering_clipped)
            and clip_to_limit(torque, self.torque_limit_nm, torque_clipped, limits.torque_clipped)
        ):
            raise ValueError("wheel commands must be finite")
        self.last_limits = limits
        steps = integration_steps(duration_s, self._step_s)
        history = np.empty((steps, N_STATES))
        self._state = _integrate_rk4(
            self._state, steer_clipped, torque_clipped, self.mu, self._params, self._wheels,
            self._tyre, self._step_s, history,
        )
        self.steps += steps
        return history

    # -- what it reports ------------------------------------------------------------------------------
    def poses(self, states: np.ndarray) -> np.ndarray:
        return states[:, [X, Y, YAW]]

    def sample(self, state: np.ndarray | None = None) -> VehicleSample:
        """Pose, twist, accelerations and per-wheel tyre quantities of ``state`` (default: now)."""
        x = self._state if state is None else np.ascontiguousarray(state, dtype=float)
        q = np.empty((N_WHEEL_ROWS, N_WHEELS))
        _wheel_quantities(x, self.mu, self._params, self._wheels, self._tyre, q)
        ax, ay = _body_accelerations(x, q, self._params)
        x_m, y_m, yaw, vx, vy, yaw_rate = x[: YAW_RATE + 1].tolist()
        # The per-wheel quantities are rows of this call's own q (views); the state's are copies.
        return VehicleSample(
            x_m=x_m,
            y_m=y_m,
            yaw_rad=yaw,
            vx_mps=vx,
            vy_mps=vy,
            yaw_rate_radps=yaw_rate,
            longitudinal_acceleration_mps2=ax,
            lateral_acceleration_mps2=ay,
            steering_angle_rad=x[STEER].copy(),
            angular_speed_radps=x[OMEGA].copy(),
            torque_nm=q[Q_DELIVERED],
            longitudinal_slip=q[Q_SLIP_RATIO],
            slip_angle_rad=np.arctan(q[Q_TAN_SLIP_ANGLE]),
            normal_load_n=q[Q_LOAD],
            longitudinal_force_n=q[Q_FX],
            lateral_force_n=q[Q_FY],
        )


def run_builder(
    plant_class: Callable[[VehicleParams, PlantConfig, Pose2D, float], VehiclePlant],
) -> Callable[[VehicleParams, PlantConditions, PlantConfig | None], VehiclePlant]:
    """The PlantPlugin build of a built-in plant class ``(vehicle, config, start, initial speed)``:
    the run's ``config`` with the scenario's road adhesion."""

    def build(
        vehicle: VehicleParams, conditions: PlantConditions, config: PlantConfig | None
    ) -> VehiclePlant:
        mu = conditions.road_adhesion_mu
        run_config = dataclasses.replace(config or PlantConfig(), road_adhesion_mu=mu)
        return plant_class(vehicle, run_config, conditions.start, conditions.initial_speed_mps)

    return build


#: The project's plant as the sim node's ``plant:=fdwev``; its settings are the sim's top-level
#: PlantConfig parameters (shared with the other built-in plant).
PLUGIN = PlantPlugin(run_builder(FourWheelPlant), PlantConfig)
