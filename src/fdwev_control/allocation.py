"""Chassis allocation: four wheel angles and four wheel torques from one steering command.

The paper (section 5) feeds the tracker's target front wheel angle and speed into a hierarchical
chassis control of the full drive-by-wire vehicle, which "produces the ideal torque of four wheels
and four angles"; it gives no equations. This module is that layer:

**Steering** (:class:`SteeringAllocator`). Every mode is one *steering geometry*, two numbers:

* ``front_axle_tan``: tan of the bicycle-equivalent wheel angle at the front axle centre, and
* ``inverse_icr_offset_1pm``: 1 / y_c, the inverse of the lateral offset (in ``base_link``) of the
  instantaneous centre of rotation (ICR).

Together they fix the ICR at (x_c, y_c) = (l_f - front_axle_tan / k, 1 / k), k = inverse offset,
and every wheel i at (x_i, y_i) turns so that its axis passes through the ICR::

    tan(delta_i) = ((x_i - l_f) * k + front_axle_tan) / (1 - y_i * k)

(Ackermann: the inner wheel of an axle steers more than the outer one). With k = 0 the ICR is at
infinity and all wheels are parallel (crab). The modes choose the geometry from the commanded
front wheel angle delta_cmd (the tracker's bicycle-equivalent angle):

* ``front``: rear wheels at 0, ICR on the rear axle line: tan(delta_f) = tan(delta_cmd),
  k = tan(delta_cmd) / L. The paper's controllers assume this mode; it is the default.
* ``four_wheel``: the rear bicycle angle is delta_r = q(V_x) * delta_f (as tangents) with the
  speed-scheduled ratio q of :func:`fdwev_common.lateral_model.scheduled_rear_ratio`: rear
  counter-phase at low speed, in phase above about 61 km/h with this vehicle, clipped to
  ``[four_wheel_ratio_min, four_wheel_ratio_max]``. The front angle command keeps its meaning:
  tan(delta_f) - tan(delta_r) = tan(delta_cmd), so the ICR's lateral offset
  (k = tan(delta_cmd) / L) and, in the linear 2-DOF model, the steady-state yaw rate and path
  curvature are the same as in ``front`` mode (the model's steady state depends on
  delta_f - delta_r only: delta_f - delta_r = (L + K_us V^2) kappa); what changes is the body
  side-slip, which the ratio drives to zero at steady state, and the transient. This reading is
  for commands without a mode; the CC and the MPC command both axles (below) with the model of
  this mode (:class:`fdwev_common.lateral_model.AxleSteering`).
* ``crab``: all four wheels at delta_cmd, k = 0: the body translates at that angle without yaw.
  A low-speed manoeuvring mode; no yaw model tracks a path with it, so the tracker refuses the
  mode and the chassis refuses a command computed for another mode (below).

Commanded axle angles. A command that names the steering mode it was computed for
(``ChassisCommand.steering_mode``, the trackers' CC and MPC do) carries the front axle's angle
delta_f and the rear axle's delta_r itself (scheduled by the tracker's model of the mode, or its
MPC's own decision): the ICR follows both, ``front_axle_tan = tan(delta_f)``,
``k = (tan(delta_f) - tan(delta_r)) / L``. Such a command must name the chassis' own mode (else
it is refused with the reason: the tracker modelled another car; the chassis is the one source of
the mode and publishes it, the tracker follows it), or the previous mode during the handover of a
mode change (:meth:`ChassisAllocator.set_config`), and a rear angle is accepted in
``four_wheel`` mode only. A command without a mode (an older bag, a controller that knows no
modes) is read as above: delta_cmd, and the rear by the chassis' mode.

Limits keep the geometry: a wheel beyond the actuator's angle limit scales (front_axle_tan, k)
down together (same ICR line, larger radius); the per-wheel rate limit moves the geometry from the
last command towards the target only as far as the fastest wheel allows. So in every mode, during
transients and mode switches too, the four wheel axes meet in one point (or are parallel).

**Longitudinal** (:class:`SpeedController`, :func:`distribute_longitudinal_force`). A PI speed
loop in acceleration units with feed-forward of the reference acceleration (through the effective
mass m + 4 J_w / r^2) and of the resistances (aero drag 1/2 rho C_d A V_x |V_x|, rolling resistance
C_rr m g) gives the total longitudinal force. It is split over the wheels in proportion to their
normal loads, each wheel limited by its motor torque, its motor power at the measured wheel speed
and the friction circle left after its measured lateral force (sqrt((mu F_z)^2 - F_y^2)); a wheel
at its limit passes the rest to the others. The integrator integrates only while the output is not
limited in the direction of the error (conditional integration, anti-windup).

**Direct yaw moment** (optional, ``yaw_moment_enabled``, off by default): M_z = I_z * gain *
(kappa_cmd V_x - yaw rate), applied as a left/right differential force within each wheel's
remaining capacity, after the longitudinal force (which has priority). The tracker's command is a
curvature, so kappa_cmd V_x is the yaw rate it asks for (0 in ``crab`` mode).

All time steps come from the command stamps. No rclpy here; :mod:`fdwev_control.chassis_node`
is the ROS adapter.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from fdwev_common import float_ops
from fdwev_common.lateral_model import STEERING_MODES, LinearBicycle, scheduled_rear_ratio
from fdwev_common.param_schema import check_config, from_model, tunable
from fdwev_common.vehicle_params import GRAVITY_MPS2, VehicleParams

WHEEL_NAMES = ("FL", "FR", "RL", "RR")
#: Sign of each wheel's share of a positive (counter-clockwise) differential yaw force.
_YAW_SIDE_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])
#: Smallest allowed 1 - y_i k: keeps the ICR well outside every wheel.
_MIN_ICR_DENOMINATOR = 0.05
_RATE_BISECTION_STEPS = 40


@dataclass(frozen=True)
class ChassisConfig:
    """Tunables of the chassis allocation (node parameters).

    The paper gives no numbers for this layer except the adhesion mu = 0.85; the defaults are
    chosen for the project's plant (``config/vehicle.yaml``) and explained per field.
    Wheel-angle and rate limits, motor torque and power limits come from the vehicle file.
    """

    steering_mode: str = tunable(
        "front", "how the four wheels steer for one front wheel angle", choices=STEERING_MODES
    )
    # Zero-slip asks -l_r/l_f = -1.53 at standstill; -1 keeps the rear angle no larger than the front.
    four_wheel_ratio_min: float = tunable(
        -1.0, "four_wheel mode: most counter-phase rear/front angle ratio", min=-2.0, max=0.0
    )
    # Zero-slip tends to l_f C_f / (l_r C_r) = 0.74 at high speed.
    four_wheel_ratio_max: float = tunable(
        0.5, "four_wheel mode: most in-phase rear/front angle ratio", min=0.0, max=0.9
    )
    # With the 0.065 s sensing delay, the 0.02 s motor lag and the 0.02 s period it costs about
    # 17 deg of phase at the 3 rad/s crossover.
    speed_kp_1ps: float = tunable(
        3.0, "speed loop proportional gain, acceleration per speed error", "1/s", min=0.0, max=20.0
    )
    # Small, since the feed-forward carries the known forces and the integrator only removes model
    # error. Linear loop: real poles -0.18 and -2.82 1/s (no oscillation), zero -0.17 1/s.
    speed_ki_1ps2: float = tunable(0.5, "speed loop integral gain", "1/s^2", min=0.0, max=20.0)
    speed_integral_limit_mps2: float = tunable(
        1.5, "bound on the speed integrator's acceleration", "m/s^2", min=0.0, max=10.0
    )
    # The reference acceleration is added on top; keeps a speed step a comfortable ramp instead of
    # a wheel-slip event.
    max_feedback_acceleration_mps2: float = tunable(
        3.0, "bound on the speed feedback acceleration (P + I)", "m/s^2", min=0.1, max=15.0
    )
    rolling_resistance_fade_speed_mps: float = tunable(
        0.5, "speed below which the rolling-resistance feed-forward fades to zero", "m/s", min=0.01, max=5.0
    )
    friction_coefficient: float = from_model(
        "road_adhesion_mu", 0.85, "tyre-road adhesion mu of the friction circle (paper 0.85)",
        min=0.05, max=1.5,
    )
    yaw_moment_enabled: bool = tunable(
        False, "direct yaw moment from the yaw-rate error (differential torque)"
    )
    yaw_moment_gain_1ps: float = tunable(
        4.0, "direct yaw moment: I_z times this per yaw-rate error", "1/s", min=0.0, max=50.0
    )
    yaw_moment_limit_nm: float = tunable(
        2000.0, "bound on the direct yaw moment", "N m", min=0.0, max=20000.0
    )
    steering_timeout_s: float = tunable(
        0.1, "a steering command older than this (sim time, against the newest odometry) is stale", "s",
        min=0.001, max=10.0,
    )
    # A share of mu g, so the declared deceleration is within the adhesion on every road.
    fallback_adhesion_share: float = tunable(
        0.5, "minimum-risk stop: deceleration as a share of the adhesion limit mu g", "-",
        min=0.05, max=0.9,
    )
    recovery_window_s: float = tunable(
        1.0, "fresh commands within this time of a fallback's start take over while rolling; "
        "later ones only after the standstill", "s", min=0.0, max=60.0,
    )
    standstill_speed_mps: float = tunable(
        0.05, "speed below which a minimum-risk stop is at a standstill and the brakes hold", "m/s",
        min=0.001, max=1.0,
    )

    def __post_init__(self) -> None:
        check_config(self)
        if self.four_wheel_ratio_min > self.four_wheel_ratio_max:
            raise ValueError("ChassisConfig.four_wheel_ratio_min must not exceed four_wheel_ratio_max")


# ---------------------------------------------------------------------------------------------
# Steering
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SteeringGeometry:
    """One instantaneous centre of rotation (or parallel wheels), see the module docstring."""

    front_axle_tan: float = 0.0
    inverse_icr_offset_1pm: float = 0.0

    def scaled(self, factor: float) -> SteeringGeometry:
        """Same ICR line through the front axle centre, radius divided by ``factor``."""
        return SteeringGeometry(self.front_axle_tan * factor, self.inverse_icr_offset_1pm * factor)

    def toward(self, target: SteeringGeometry, fraction: float) -> SteeringGeometry:
        return SteeringGeometry(
            self.front_axle_tan + fraction * (target.front_axle_tan - self.front_axle_tan),
            self.inverse_icr_offset_1pm
            + fraction * (target.inverse_icr_offset_1pm - self.inverse_icr_offset_1pm),
        )


class SteeringAllocator:
    """Front wheel angle command -> four wheel angles through one ICR (module docstring)."""

    def __init__(self, vehicle: VehicleParams) -> None:
        positions = np.array(vehicle.wheel_positions_m(), dtype=float)
        self._lf = vehicle.chassis.cg_to_front_axle_m
        #: (x_i - l_f, y_i) of each wheel, as floats: numpy's per-call cost on four numbers is
        #: more than the arithmetic.
        self._dx_y = tuple(zip((positions[:, 0] - self._lf).tolist(), positions[:, 1].tolist(), strict=True))
        self._wheelbase = vehicle.wheelbase_m
        self._angle_limit = vehicle.steering_actuator.angle_limit_rad
        self._limit_tan = math.tan(self._angle_limit)
        self._rate_limit = vehicle.steering_actuator.rate_limit_radps
        self._bicycle = LinearBicycle.from_vehicle(vehicle)
        self.geometry = SteeringGeometry()
        self._has_command = False
        #: (geometry, its wheel_angles as floats): the last step's, the next step's start.
        self._held: tuple[SteeringGeometry, list[float]] | None = None

    def reset(self, geometry: SteeringGeometry | None = None) -> None:
        """Forget the last command (the next one is not rate-limited) or continue from ``geometry``."""
        self.geometry = geometry if geometry is not None else SteeringGeometry()
        self._has_command = geometry is not None

    def wheel_angles(self, geometry: SteeringGeometry) -> np.ndarray:
        """Angles FL, FR, RL, RR of the wheels whose axes pass through the geometry's ICR."""
        k = geometry.inverse_icr_offset_1pm
        front_tan = geometry.front_axle_tan
        numerator = [dx_i * k + front_tan for dx_i, _ in self._dx_y]
        # numpy's arctan2 (its vector loop), as ever: it may round otherwise than math.atan2.
        return np.arctan2(numerator, [1.0 - y_i * k for _, y_i in self._dx_y])

    def _held_angles(self) -> list[float]:
        """wheel_angles(self.geometry) as floats, computed once per geometry."""
        held = self._held
        if held is None or held[0] is not self.geometry:
            held = self._held = (self.geometry, self.wheel_angles(self.geometry).tolist())
        return held[1]

    def rear_ratio(self, mode: str, speed_mps: float, config: ChassisConfig) -> float:
        """tan(delta_r) / tan(delta_f) of the bicycle equivalent in ``mode``."""
        if mode == "front":
            return 0.0
        if mode == "crab":
            return 1.0
        if mode == "four_wheel":
            return scheduled_rear_ratio(
                self._bicycle, speed_mps, config.four_wheel_ratio_min, config.four_wheel_ratio_max
            )
        raise ValueError(f"steering mode must be one of {list(STEERING_MODES)}, got {mode!r}")

    def target_geometry(self, front_wheel_angle_rad: float, rear_ratio: float) -> SteeringGeometry:
        """Geometry with tan(delta_f) - tan(delta_r) = tan(delta_cmd) and delta_r = ratio delta_f.

        ``rear_ratio`` = 1 is crab (all wheels at delta_cmd, no rotation).
        """
        command_tan = math.tan(front_wheel_angle_rad)
        if rear_ratio >= 1.0:
            return SteeringGeometry(command_tan, 0.0)
        return SteeringGeometry(command_tan / (1.0 - rear_ratio), command_tan / self._wheelbase)

    def angle_limit_scale(self, geometry: SteeringGeometry) -> float:
        """Largest factor in [0, 1] that brings every wheel within the angle limit.

        tan(delta_i(s)) = s a_i / (1 - s b_i); |s a_i| <= T (1 - s b_i) <=> s (|a_i| + T b_i) <= T.
        """
        k = geometry.inverse_icr_offset_1pm
        front_tan = geometry.front_axle_tan
        limit_tan = self._limit_tan
        scale = 1.0
        for dx_i, y_i in self._dx_y:
            a_i, b_i = dx_i * k + front_tan, y_i * k
            growth = abs(a_i) + limit_tan * b_i
            if growth > 0.0:
                scale = min(scale, limit_tan / growth)
            if b_i > 0.0:
                scale = min(scale, (1.0 - _MIN_ICR_DENOMINATOR) / b_i)
        return scale

    def commanded_axles_geometry(
        self, front_wheel_angle_rad: float, rear_wheel_angle_rad: float
    ) -> SteeringGeometry:
        """Geometry through both commanded single-track axle angles (module docstring)."""
        front_tan = math.tan(front_wheel_angle_rad)
        return SteeringGeometry(front_tan, (front_tan - math.tan(rear_wheel_angle_rad)) / self._wheelbase)

    def step(
        self,
        front_wheel_angle_rad: float,
        speed_mps: float,
        dt_s: float | None,
        config: ChassisConfig,
        rear_wheel_angle_rad: float | None = None,
    ) -> tuple[np.ndarray, float, list[str]]:
        """Wheel angles for one command, the rear ratio used, and the limits that bound.

        ``dt_s`` is the time since the previous command (None: first command, no rate limit).
        With ``rear_wheel_angle_rad`` the two angles are the axles' own (commanded axle angles);
        without, the front angle is delta_cmd and the mode schedules the rear.
        """
        limits: list[str] = []
        if rear_wheel_angle_rad is not None:
            target = self.commanded_axles_geometry(front_wheel_angle_rad, rear_wheel_angle_rad)
            front_tan = target.front_axle_tan
            ratio = math.tan(rear_wheel_angle_rad) / front_tan if front_tan != 0.0 else 0.0
        else:
            # (The four_wheel ratio's clip is part of the schedule, not a binding limit.)
            ratio = self.rear_ratio(config.steering_mode, speed_mps, config)
            target = self.target_geometry(front_wheel_angle_rad, ratio)
        scale = self.angle_limit_scale(target)
        if scale < 1.0:
            target = target.scaled(scale)
            limits.append("wheel_angle_limit")
        angles = self.wheel_angles(target)
        if self._has_command and dt_s is not None:
            max_change_rad = self._rate_limit * dt_s
            if not self._within_rate(angles, max_change_rad):
                fraction = self._rate_limited_fraction(target, max_change_rad)
                target = self.geometry.toward(target, fraction)
                angles = self.wheel_angles(target)
                limits.append("steering_rate_limit")
        self.geometry = target
        self._held = (target, angles.tolist())
        self._has_command = True
        return angles, ratio, limits

    def _within_rate(self, angles: np.ndarray, max_change_rad: float) -> bool:
        """Whether every wheel moves at most ``max_change_rad`` from the current geometry's angle
        (NaN is not within, as numpy's max propagates it)."""
        largest = 0.0
        for angle, start in zip(angles.tolist(), self._held_angles(), strict=True):
            largest = float_ops.maximum(largest, abs(angle - start))
        return largest <= max_change_rad

    def _rate_limited_fraction(self, target: SteeringGeometry, max_change_rad: float) -> float:
        """Largest fraction of the way from the current to the target geometry within the rate.

        Each wheel's tan(angle) is a Moebius function of the fraction, so its angle moves
        monotonically and the feasible fractions form one interval [0, f*]: bisection finds f*.
        Called for a target beyond the rate (``step`` has checked the whole way).
        """
        low, high = 0.0, 1.0
        for _ in range(_RATE_BISECTION_STEPS):
            middle = 0.5 * (low + high)
            if self._within_rate(self.wheel_angles(self.geometry.toward(target, middle)), max_change_rad):
                low = middle
            else:
                high = middle
        return low


# ---------------------------------------------------------------------------------------------
# Longitudinal
# ---------------------------------------------------------------------------------------------
class SpeedController:
    """PI speed loop with acceleration and resistance feed-forward, conditional integration."""

    def __init__(self, vehicle: VehicleParams) -> None:
        c = vehicle.chassis
        self._mass = c.mass_kg
        #: Translating mass plus the four wheels' rotational inertia seen at the contact patch.
        self.effective_mass_kg = c.mass_kg + 4.0 * c.wheel_inertia_kgm2 / c.wheel_radius_m**2
        self._drag_factor = 0.5 * c.air_density_kgpm3 * c.drag_area_m2
        self._rolling_force = c.rolling_resistance_coeff * c.mass_kg * GRAVITY_MPS2
        self.integral_mps2 = 0.0
        self._pending_error_mps: float | None = None

    def reset(self) -> None:
        self.integral_mps2 = 0.0
        self._pending_error_mps = None

    def resistance_force_n(self, speed_mps: float, config: ChassisConfig) -> float:
        """Aero drag plus rolling resistance at ``speed_mps`` (signed like the speed)."""
        rolling_share = float_ops.clip(speed_mps / config.rolling_resistance_fade_speed_mps, -1.0, 1.0)
        return self._drag_factor * speed_mps * abs(speed_mps) + self._rolling_force * rolling_share

    def demand(
        self,
        target_speed_mps: float,
        target_acceleration_mps2: float,
        speed_mps: float,
        dt_s: float | None,
        config: ChassisConfig,
    ) -> tuple[float, float, float]:
        """Total longitudinal force demand, the speed error, and the sign of the feedback clip
        (+1 clipped at the upper bound, -1 at the lower, 0 not clipped).

        The integrator first takes the previous step's error over ``dt_s`` (forward Euler on the
        stamps) if the previous step allowed it (:meth:`allow_integration`).
        """
        if self._pending_error_mps is not None and dt_s is not None:
            self.integral_mps2 += config.speed_ki_1ps2 * self._pending_error_mps * dt_s
            bound = config.speed_integral_limit_mps2
            self.integral_mps2 = float_ops.clip(self.integral_mps2, -bound, bound)
        self._pending_error_mps = None
        error = target_speed_mps - speed_mps
        feedback = config.speed_kp_1ps * error + self.integral_mps2
        bound = config.max_feedback_acceleration_mps2
        clip_sign = (1.0 if feedback > 0.0 else -1.0) if abs(feedback) > bound else 0.0
        feedback = float_ops.clip(feedback, -bound, bound)
        force = (
            self.effective_mass_kg * (target_acceleration_mps2 + feedback)
            + self.resistance_force_n(speed_mps, config)
        )
        return force, error, clip_sign

    def allow_integration(self, error_mps: float) -> None:
        """Let the next step integrate ``error_mps`` (not called while the output is limited in
        the error's direction: conditional-integration anti-windup)."""
        self._pending_error_mps = error_mps


def wheel_force_limits_n(
    vehicle: VehicleParams,
    friction_coefficient: float,
    normal_load_n: np.ndarray,
    lateral_force_n: np.ndarray,
    angular_speed_radps: np.ndarray,
) -> tuple[np.ndarray, list[str]]:
    """Largest |longitudinal force| of each wheel and, per wheel, the limit that sets it.

    min(motor torque / r, motor power / (|omega| r), sqrt((mu F_z)^2 - F_y^2)).
    """
    limits, names = _wheel_force_limits(
        vehicle, friction_coefficient, normal_load_n, lateral_force_n, angular_speed_radps
    )
    return np.array(limits), names


def _wheel_force_limits(
    vehicle: VehicleParams,
    friction_coefficient: float,
    normal_load_n: Iterable[float],
    lateral_force_n: Iterable[float],
    angular_speed_radps: Iterable[float],
) -> tuple[list[float], list[str]]:
    """:func:`wheel_force_limits_n` as lists (the allocator's step works on floats)."""
    radius = vehicle.chassis.wheel_radius_m
    motor = vehicle.drive_motor
    torque_force = motor.torque_limit_nm / radius
    limits: list[float] = []
    names: list[str] = []
    for load, lateral, omega in zip(normal_load_n, lateral_force_n, angular_speed_radps, strict=True):
        # A wheel speed so small that the product is 0 has no power limit either (as numpy's inf).
        speed_at_contact = abs(float(omega)) * radius
        power_force = motor.power_limit_w / speed_at_contact if speed_at_contact > 0.0 else math.inf
        grip = friction_coefficient * float_ops.maximum(float(load), 0.0)
        friction_force = math.sqrt(float_ops.maximum(grip * grip - float(lateral) * float(lateral), 0.0))
        limit, name = _first_minimum(
            ((torque_force, "motor_torque_limit"), (power_force, "motor_power_limit"),
             (friction_force, "friction_limit"))
        )
        limits.append(limit)
        names.append(name)
    return limits, names


def _first_minimum(candidates: tuple[tuple[float, str], ...]) -> tuple[float, str]:
    """The smallest (value, name) as numpy's min and argmin pick it: the first NaN if there is
    one, else the first of equal values."""
    best = candidates[0]
    for candidate in candidates:
        if candidate[0] != candidate[0]:
            return candidate
        if candidate[0] < best[0]:
            best = candidate
    return best


def distribute_longitudinal_force(
    total_force_n: float,
    wheel_angles_rad: np.ndarray,
    normal_load_n: np.ndarray,
    force_limit_n: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel longitudinal forces F_i (along each wheel) with sum F_i cos(delta_i) = demand.

    F_i is proportional to the normal load F_z,i; a wheel that would exceed its limit is held at
    it and the rest of the demand goes to the others in proportion to their loads (at most four
    passes). Returns the forces and a mask of the wheels at their limit. If all wheels are at
    their limit the sum falls short of the demand.
    """
    forces, saturated = _distribute_longitudinal_force(
        total_force_n, _cosines(wheel_angles_rad), normal_load_n, force_limit_n
    )
    return np.array(forces, dtype=float), np.array(saturated, dtype=bool)


def _cosines(wheel_angles_rad: np.ndarray) -> list[float]:
    # numpy's cos, not math.cos: its vector loop may round otherwise on another CPU (AVX-512).
    return np.cos(np.asarray(wheel_angles_rad, dtype=float)).tolist()


def _distribute_longitudinal_force(
    total_force_n: float,
    cosines: list[float],
    normal_load_n: Iterable[float],
    force_limit_n: Iterable[float],
) -> tuple[list[float], list[bool]]:
    """:func:`distribute_longitudinal_force` on floats, from the wheel angles' cosines."""
    direction = 1.0 if total_force_n >= 0.0 else -1.0
    need = abs(total_force_n)
    loads = [float_ops.maximum(float(load), 0.0) for load in normal_load_n]
    limits = [float(limit) for limit in force_limit_n]
    if not len(cosines) == len(loads) == len(limits):
        raise ValueError(f"{len(cosines)} wheel angles, {len(loads)} loads and {len(limits)} force "
                         "limits: one of each per wheel")
    wheels = range(len(limits))
    magnitude = [0.0] * len(limits)
    saturated = [limit <= 0.0 for limit in limits]
    for _ in range(5):
        free = [i for i in wheels if not saturated[i]]
        remaining = need - float_ops.total(magnitude[i] * cosines[i] for i in wheels if saturated[i])
        capacity = float_ops.total(loads[i] * cosines[i] for i in free)
        if not free or capacity <= 0.0:
            break
        share = max(remaining, 0.0) / capacity
        for i in free:
            magnitude[i] = share * loads[i]
        over = [i for i in free if magnitude[i] > limits[i]]
        if not over:
            break
        for i in over:
            magnitude[i] = limits[i]
            saturated[i] = True
    forces = [direction * float_ops.minimum(m, float_ops.maximum(limit, 0.0))
              for m, limit in zip(magnitude, limits, strict=True)]
    return forces, saturated


# ---------------------------------------------------------------------------------------------
# The allocator
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ChassisCommand:
    """The tracker's SteeringCommand content for one stamp."""

    stamp_s: float
    front_wheel_angle_rad: float
    curvature_1pm: float
    target_speed_mps: float
    target_acceleration_mps2: float
    #: The rear axle's single-track angle the tracker commands (used with ``steering_mode``).
    rear_wheel_angle_rad: float = 0.0
    #: The steering mode the command was computed for; "" = not said (module docstring).
    steering_mode: str = ""


def command_mode_mismatch(command: ChassisCommand, chassis_mode: str, handover_from: str = "") -> str:
    """Why the chassis in ``chassis_mode`` cannot follow ``command``; "" if it can. During a mode
    handover a command of the previous mode ``handover_from`` is followed too."""
    mode = command.steering_mode
    if mode and mode not in (chassis_mode, handover_from):
        return (
            f"steering command computed for steering mode '{mode}', the chassis is in "
            f"'{chassis_mode}' (published on chassis/steering_mode, which the tracker follows)"
        )
    if command.rear_wheel_angle_rad != 0.0 and mode != "four_wheel":
        return (
            f"steering command asks a rear wheel angle of {command.rear_wheel_angle_rad:.5f} rad, "
            f"which only steering mode 'four_wheel' steers (command mode '{mode}', chassis "
            f"'{chassis_mode}')"
        )
    return ""


@dataclass(frozen=True)
class ChassisMeasurement:
    """Odometry and WheelStates of the command's stamp (arrays indexed FL, FR, RL, RR)."""

    speed_mps: float
    yaw_rate_radps: float
    normal_load_n: tuple[float, float, float, float]
    lateral_force_n: tuple[float, float, float, float]
    angular_speed_radps: tuple[float, float, float, float]


@dataclass(frozen=True)
class ChassisOutput:
    """One WheelCommand and what shaped it."""

    stamp_s: float
    steering_angle_rad: tuple[float, float, float, float]
    torque_nm: tuple[float, float, float, float]
    demanded_force_n: float = 0.0
    #: sum F_i cos(delta_i) of the distributed forces (without the yaw-moment pair).
    achieved_force_n: float = 0.0
    yaw_moment_nm: float = 0.0
    rear_ratio: float = 0.0
    speed_error_mps: float = 0.0
    #: Names of the limits that bound this command, e.g. ``friction_limit:FL``.
    active_limits: tuple[str, ...] = ()
    #: Empty for a normal command; else why the minimum-risk stop (:meth:`ChassisAllocator.fallback`)
    #: answered instead.
    fallback_reason: str = ""


@dataclass(frozen=True)
class FallbackRecord:
    """The fallback episodes so far: count, total and longest duration (sim time, the episode
    under way included)."""

    episodes: int = 0
    total_s: float = 0.0
    longest_s: float = 0.0
    active: bool = False


_COMMAND_FIELDS = tuple(f.name for f in dataclasses.fields(ChassisCommand))
_MEASUREMENT_FIELDS = tuple(f.name for f in dataclasses.fields(ChassisMeasurement))


def invalid_fields(command: ChassisCommand, measurement: ChassisMeasurement | None = None) -> list[str]:
    """Names of the non-finite (or wrongly sized) fields of a command and a measurement."""
    bad = [
        name for name in _COMMAND_FIELDS
        if isinstance(value := getattr(command, name), float) and not math.isfinite(value)
    ]
    if measurement is not None:
        for name in _MEASUREMENT_FIELDS:
            value = getattr(measurement, name)
            if not isinstance(value, (tuple, list, np.ndarray)):
                if not math.isfinite(value):
                    bad.append(f"measurement.{name}")
            elif len(value) != 4:
                bad.append(f"measurement.{name} (size {len(value)}, expected 4)")
            elif not all(map(math.isfinite, value)):
                bad.append(f"measurement.{name}")
    return bad


class ChassisAllocator:
    """Steering, speed loop and torque distribution for one command at a time (stamps rising),
    and the minimum-risk stop (:meth:`fallback`) when there is no valid command."""

    def __init__(self, vehicle: VehicleParams, config: ChassisConfig | None = None) -> None:
        self.vehicle = vehicle
        self.config = config or ChassisConfig()
        self.steering = SteeringAllocator(vehicle)
        self.speed = SpeedController(vehicle)
        positions = np.array(vehicle.wheel_positions_m(), dtype=float)
        self._x = positions[:, 0]
        self._y = positions[:, 1]
        self._last_stamp_s: float | None = None
        self._last_output: ChassisOutput | None = None
        self._last_command: ChassisCommand | None = None
        self._last_measurement: ChassisMeasurement | None = None
        #: (start stamp, speed at the start) of the fallback episode under way.
        self._episode: tuple[float, float] | None = None
        self._record = FallbackRecord()
        #: (previous mode, stamp of the last command before the change) while a handover is open.
        self._handover: tuple[str, float] | None = None

    @property
    def last_output(self) -> ChassisOutput | None:
        return self._last_output

    @property
    def in_fallback(self) -> bool:
        return self._episode is not None

    @property
    def fallback_deceleration_mps2(self) -> float:
        """The minimum-risk stop's deceleration: the declared share of mu g."""
        return self.config.fallback_adhesion_share * self.config.friction_coefficient * GRAVITY_MPS2

    def fallback_record(self) -> FallbackRecord:
        """Episodes so far; the one under way counts up to the last answered stamp."""
        record = self._record
        if self._episode is None or self._last_stamp_s is None:
            return record
        duration = self._last_stamp_s - self._episode[0]
        return FallbackRecord(
            record.episodes + 1, record.total_s + duration, max(record.longest_s, duration), True
        )

    def set_config(self, config: ChassisConfig) -> None:
        """New tunables, keeping the state (a mode switch moves the wheels at the rate limit).

        A change of ``steering_mode`` opens a handover, so that the switch is bumpless: commands
        computed for the previous mode (in flight while the tracker takes the new one) are still
        followed, until the first command of the new mode and for at most ``steering_timeout_s``
        of command time; after that one is refused like any command of another mode.
        """
        if config.steering_mode != self.config.steering_mode and self._last_stamp_s is not None:
            self._handover = (self.config.steering_mode, self._last_stamp_s)
        self.config = config

    @property
    def handover_from(self) -> str:
        """The previous steering mode while a handover is open, else ""."""
        return self._handover[0] if self._handover is not None else ""

    def _close_handover(self, command: ChassisCommand) -> None:
        if self._handover is None:
            return
        previous, since_s = self._handover
        timed_out = command.stamp_s - since_s > self.config.steering_timeout_s
        if timed_out or command.steering_mode != previous:
            self._handover = None

    def reset(self) -> None:
        self.steering.reset()
        self.speed.reset()
        self._last_stamp_s = None
        self._last_output = None
        self._last_command = None
        self._last_measurement = None
        self._episode = None
        self._record = FallbackRecord()
        self._handover = None

    def _time_step(self, stamp_s: float) -> float | None:
        if self._last_stamp_s is None:
            return None
        dt = stamp_s - self._last_stamp_s
        if dt <= 0.0:
            raise ValueError(
                f"chassis allocation: stamp {stamp_s:.9f} s is not after the previous "
                f"{self._last_stamp_s:.9f} s (answer repeated stamps with the last output)"
            )
        # An integrator step never spans more than the staleness window.
        return min(dt, self.config.steering_timeout_s)

    def step(self, command: ChassisCommand, measurement: ChassisMeasurement) -> ChassisOutput:
        """Wheel angles and torques for one command; a command the chassis cannot follow gives
        :meth:`fallback`, and so does a valid one that comes back after the recovery window
        while the vehicle still rolls (module docstring)."""
        bad = invalid_fields(command, measurement)
        if bad:
            return self.fallback(command.stamp_s, "non-finite input: " + ", ".join(bad))
        if max(measurement.normal_load_n) <= 0.0:
            # No wheel carries load: the plant does not report them, and the torque would be 0.
            return self.fallback(
                command.stamp_s,
                "wheel states carry no normal load (all four <= 0 N): the plant must report each "
                "wheel's normal load and tyre forces (fdwev_sim.plant_interface.VehicleSample)",
            )
        self._close_handover(command)
        mismatch = command_mode_mismatch(command, self.config.steering_mode, self.handover_from)
        if mismatch:
            return self.fallback(command.stamp_s, mismatch, measurement)
        if self._episode is not None:
            elapsed = command.stamp_s - self._episode[0]
            standing = abs(measurement.speed_mps) <= self.config.standstill_speed_mps
            if elapsed > self.config.recovery_window_s and not standing:
                return self.fallback(
                    command.stamp_s,
                    f"commands back {elapsed:.3f} s after the fallback began (recovery_window_s "
                    f"{self.config.recovery_window_s}): stopping before they take over",
                    measurement,
                )
            self._end_episode(command.stamp_s)
            # The old integral no longer describes the vehicle; the steering moves at its rate limit.
            self.speed.reset()
        self._last_command = command
        output = self._allocate(command, measurement)
        return output

    def _allocate(
        self, command: ChassisCommand, measurement: ChassisMeasurement, fallback_reason: str = ""
    ) -> ChassisOutput:
        cfg = self.config
        dt = self._time_step(command.stamp_s)
        angles, ratio, limits = self.steering.step(
            command.front_wheel_angle_rad, measurement.speed_mps, dt, cfg,
            command.rear_wheel_angle_rad if command.steering_mode else None,
        )
        if fallback_reason:
            limits.insert(0, "fallback")
        force, error, feedback_clip_sign = self.speed.demand(
            command.target_speed_mps, command.target_acceleration_mps2, measurement.speed_mps, dt, cfg
        )
        loads = measurement.normal_load_n
        capacity, capacity_names = _wheel_force_limits(
            self.vehicle,
            cfg.friction_coefficient,
            loads,
            measurement.lateral_force_n,
            measurement.angular_speed_radps,
        )
        cosines = _cosines(angles)
        forces, saturated = _distribute_longitudinal_force(force, cosines, loads, capacity)
        achieved = float_ops.total(f * c for f, c in zip(forces, cosines, strict=True))
        for i, at_limit in enumerate(saturated):
            if at_limit:
                limits.append(f"{capacity_names[i]}:{WHEEL_NAMES[i]}")
        unmet = abs(force - achieved) > 1e-6 * max(1.0, abs(force))
        if unmet:
            limits.append("longitudinal_force_unmet")
        if feedback_clip_sign:
            limits.append("speed_feedback_limit")
        # Conditional integration: do not integrate further into a limit.
        winding_up = error * feedback_clip_sign > 0.0 or (unmet and error * (force - achieved) > 0.0)
        if not winding_up:
            self.speed.allow_integration(error)

        yaw_moment = 0.0
        if cfg.yaw_moment_enabled and not fallback_reason:
            with_pair, yaw_moment, yaw_limited = self._add_yaw_moment(
                np.array(forces), angles, np.array(capacity), command, measurement
            )
            forces = with_pair.tolist()
            if yaw_limited:
                limits.append("yaw_moment_limit")

        radius = self.vehicle.chassis.wheel_radius_m
        output = ChassisOutput(
            stamp_s=command.stamp_s,
            steering_angle_rad=_four(angles.tolist()),
            torque_nm=_four([f * radius for f in forces]),
            demanded_force_n=force,
            achieved_force_n=achieved,
            yaw_moment_nm=yaw_moment,
            rear_ratio=ratio,
            speed_error_mps=error,
            active_limits=tuple(limits),
            fallback_reason=fallback_reason,
        )
        self._last_stamp_s = command.stamp_s
        self._last_output = output
        self._last_measurement = measurement
        return output

    def _add_yaw_moment(
        self,
        forces: np.ndarray,
        angles: np.ndarray,
        capacity: np.ndarray,
        command: ChassisCommand,
        measurement: ChassisMeasurement,
    ) -> tuple[np.ndarray, float, bool]:
        """Left/right differential force for M_z = I_z gain (kappa V_x - r), within capacity."""
        cfg = self.config
        reference_yaw_rate = (
            0.0 if cfg.steering_mode == "crab" else command.curvature_1pm * measurement.speed_mps
        )
        iz = self.vehicle.chassis.yaw_inertia_kgm2
        wanted = iz * cfg.yaw_moment_gain_1ps * (reference_yaw_rate - measurement.yaw_rate_radps)
        moment = float_ops.clip(wanted, -cfg.yaw_moment_limit_nm, cfg.yaw_moment_limit_nm)
        # Yaw moment of a unit force along wheel i about the mass centre: x_i sin(d) - y_i cos(d).
        arm = float(np.sum(_YAW_SIDE_SIGN * (self._x * np.sin(angles) - self._y * np.cos(angles))))
        pair_force = moment / arm
        # Each wheel must stay within +-capacity: bound the differential force accordingly.
        low, high = -math.inf, math.inf
        for sign, force_i, cap_i in zip(_YAW_SIDE_SIGN, forces, capacity, strict=True):
            a, b = (-cap_i - force_i) / sign, (cap_i - force_i) / sign
            low, high = max(low, min(a, b)), min(high, max(a, b))
        limited_pair = float(float_ops.clip(pair_force, low, high)) if low <= high else 0.0
        limited = abs(limited_pair - pair_force) > 1e-9 or moment != wanted
        return forces + _YAW_SIDE_SIGN * limited_pair, limited_pair * arm, limited

    def fallback(
        self, stamp_s: float, reason: str, measurement: ChassisMeasurement | None = None
    ) -> ChassisOutput:
        """The minimum-risk stop for a bad, stale or unfollowable command.

        The steering holds the last valid command's geometry (the chassis has no path of its own,
        and the tracker, which has one, is what fell silent; before any valid command, the
        start's straight wheels), and the speed loop follows a ramp
        from the speed at the episode's start down to zero at :attr:`fallback_deceleration_mps2`
        (a share of mu g: within the adhesion). At a standstill every wheel is braked with the
        torque of that deceleration, which the plant holds without reversing. ``measurement``:
        the one of ``stamp_s`` (None: the last one used).
        """
        usable = measurement is not None and not invalid_fields(_NO_COMMAND, measurement)
        measurement = measurement if usable else self._last_measurement
        if measurement is None or not math.isfinite(stamp_s):
            return self._without_history(stamp_s, reason)
        # Before any valid command the wheels hold the start's straight geometry.
        held = self._last_command if self._last_command is not None else _NO_COMMAND
        if self._episode is None:
            self._episode = (stamp_s, max(measurement.speed_mps, 0.0))
            self.speed.reset()
        start_s, start_speed = self._episode
        deceleration = self.fallback_deceleration_mps2
        ramp_speed = max(start_speed - deceleration * (stamp_s - start_s), 0.0)
        if ramp_speed == 0.0 and abs(measurement.speed_mps) <= self.config.standstill_speed_mps:
            return self._standstill_hold(stamp_s, reason, deceleration)
        braking = dataclasses.replace(
            held,
            stamp_s=stamp_s,
            target_speed_mps=ramp_speed,
            target_acceleration_mps2=-deceleration if ramp_speed > 0.0 else 0.0,
        )
        return self._allocate(braking, measurement, reason)

    def _standstill_hold(self, stamp_s: float, reason: str, deceleration: float) -> ChassisOutput:
        previous = self._last_output
        assert previous is not None
        brake_nm = min(
            self.speed.effective_mass_kg * deceleration * self.vehicle.chassis.wheel_radius_m / 4.0,
            self.vehicle.drive_motor.torque_limit_nm,
        )
        output = dataclasses.replace(
            previous,
            stamp_s=stamp_s,
            torque_nm=(-brake_nm,) * 4,
            demanded_force_n=0.0,
            achieved_force_n=0.0,
            yaw_moment_nm=0.0,
            speed_error_mps=0.0,
            active_limits=("fallback", "standstill_hold"),
            fallback_reason=reason,
        )
        self._last_stamp_s = stamp_s
        self._last_output = output
        return output

    def _without_history(self, stamp_s: float, reason: str) -> ChassisOutput:
        """No measurement yet (nothing to brake from): straight wheels, no torque."""
        output = ChassisOutput(
            stamp_s=stamp_s,
            steering_angle_rad=(0.0, 0.0, 0.0, 0.0),
            torque_nm=(0.0, 0.0, 0.0, 0.0),
            active_limits=("fallback",),
            fallback_reason=reason,
        )
        if self._episode is None and math.isfinite(stamp_s):
            self._episode = (stamp_s, 0.0)
        if math.isfinite(stamp_s):
            self._last_stamp_s = stamp_s
        self._last_output = output
        return output

    def _end_episode(self, stamp_s: float) -> None:
        assert self._episode is not None
        duration = stamp_s - self._episode[0]
        r = self._record
        self._record = FallbackRecord(r.episodes + 1, r.total_s + duration, max(r.longest_s, duration))
        self._episode = None


#: A finite command, to check a measurement's fields alone.
_NO_COMMAND = ChassisCommand(0.0, 0.0, 0.0, 0.0, 0.0)


def _four(values: list[float]) -> tuple[float, float, float, float]:
    return (values[0], values[1], values[2], values[3])
