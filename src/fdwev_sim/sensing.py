"""What the sensors report: the plant state delayed by T_delay, with optional seeded noise.

The paper's tracking loops see the vehicle 0.065 s late (T_delay, section 4.1); here the delay is
in the measurement path, so every controller sees it. The delay line stores the plant state at
the integration rate, so any delay that is a whole number of integration steps is exact. It works
for any :class:`fdwev_sim.plant_interface.VehiclePlant`: it stores the plant's state rows and
asks the plant for the sample of the delayed one.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from dataclasses import dataclass

import numpy as np

from fdwev_common.param_schema import check_config, tunable
from fdwev_sim.plant_interface import N_WHEELS, SCALAR_FIELDS, VehiclePlant, VehicleSample


@dataclass(frozen=True)
class SensorNoiseConfig:
    """Standard deviations of white Gaussian measurement noise (all 0: off) and the seed."""

    position_std_m: float = tunable(0.0, "std dev of the measured x, y", "m", min=0.0, max=10.0)
    yaw_std_rad: float = tunable(0.0, "std dev of the measured yaw", "rad", min=0.0, max=1.0)
    velocity_std_mps: float = tunable(0.0, "std dev of the measured v_x, v_y", "m/s", min=0.0, max=10.0)
    yaw_rate_std_radps: float = tunable(0.0, "std dev of the measured yaw rate", "rad/s", min=0.0, max=1.0)
    acceleration_std_mps2: float = tunable(
        0.0, "std dev of the measured a_x, a_y", "m/s^2", min=0.0, max=10.0
    )
    wheel_speed_std_radps: float = tunable(
        0.0, "std dev of the measured wheel spin speeds", "rad/s", min=0.0, max=10.0
    )
    steering_angle_std_rad: float = tunable(
        0.0, "std dev of the measured wheel steering angles", "rad", min=0.0, max=0.1
    )
    #: Set from the sim node's ``noise_seed`` parameter.
    seed: int = 0

    def __post_init__(self) -> None:
        check_config(self)


def delay_steps(delay_s: float, integration_step_s: float) -> int:
    """Whole number of integration steps in the delay; raise if it is not a whole multiple."""
    if not math.isfinite(delay_s) or delay_s < 0.0:
        raise ValueError(f"sensing_delay_s must be finite and >= 0, got {delay_s}")
    steps = round(delay_s / integration_step_s)
    if abs(steps * integration_step_s - delay_s) > 1e-9:
        raise ValueError(
            f"sensing_delay_s {delay_s} is not a whole multiple of the integration step "
            f"{integration_step_s} s; choose the delay or integration_rate_hz to match"
        )
    return steps


class StateDelayLine:
    """Ring buffer of plant states at the integration rate; reads the state ``steps`` ago.

    Before the run has lasted the delay, the initial state is reported (the vehicle stood there).
    """

    def __init__(self, steps: int, initial_state: np.ndarray) -> None:
        self.steps = steps
        self._buffer = np.tile(np.asarray(initial_state, dtype=float), (steps + 1, 1))
        self._newest = steps  # index of the newest row

    def push(self, history: np.ndarray) -> None:
        """Append the states of consecutive integration steps (rows, oldest first)."""
        size = self.steps + 1
        rows = history[-size:]
        n = rows.shape[0]
        start = (self._newest + 1) % size
        # At most two slices: up to the buffer's end, then from its start.
        first = min(n, size - start)
        self._buffer[start : start + first] = rows[:first]
        self._buffer[: n - first] = rows[first:]
        self._newest = (start + n - 1) % size

    def delayed(self) -> np.ndarray:
        """The state ``steps`` integration steps before the newest one."""
        return self._buffer[(self._newest + 1) % (self.steps + 1)].copy()


#: The scalar fields of a VehicleSample, as the sensor reports them (noise in this order).
_SAMPLE_SCALARS = operator.attrgetter(*SCALAR_FIELDS)


class SensorModel:
    """Delayed, optionally noisy measurements of a :class:`VehiclePlant`."""

    def __init__(self, plant: VehiclePlant, delay_s: float, noise: SensorNoiseConfig | None = None) -> None:
        self.plant = plant
        self.noise = noise or SensorNoiseConfig()
        initial_state = plant.state
        self.state_size = initial_state.size
        self.delay = StateDelayLine(delay_steps(delay_s, plant.integration_step_s), initial_state)
        self._rng = np.random.default_rng(self.noise.seed)
        n = self.noise
        w = N_WHEELS
        # One standard deviation per drawn number, in a fixed order (determinism).
        self._std = np.concatenate(
            [
                [n.position_std_m, n.position_std_m, n.yaw_std_rad, n.velocity_std_mps, n.velocity_std_mps],
                [n.yaw_rate_std_radps, n.acceleration_std_mps2, n.acceleration_std_mps2],
                np.full(w, n.wheel_speed_std_radps),
                np.full(w, n.steering_angle_std_rad),
            ]
        )
        self.noise_enabled = bool(np.any(self._std > 0.0))

    @property
    def delay_s(self) -> float:
        return self.delay.steps * self.plant.integration_step_s

    def record(self, history: np.ndarray) -> None:
        """Feed the states returned by :meth:`VehiclePlant.step`."""
        if history.ndim != 2 or history.shape[1] != self.state_size:
            raise ValueError(
                f"the plant's step returned rows of shape {history.shape[1:]}, expected its "
                f"{self.state_size}-element state"
            )
        self.delay.push(history)

    def measure(self) -> VehicleSample:
        """The sample a sensor reports now: the plant's sample of the delayed state, plus noise."""
        out = self.plant.sample(self.delay.delayed())
        scalars = _SAMPLE_SCALARS(out)
        if not self.noise_enabled and all(type(value) is float for value in scalars):
            yaw = math.remainder(out.yaw_rad, 2.0 * math.pi)
            # Within (-pi, pi] the remainder is the yaw itself (zero's sign kept): the sample as it is.
            return out if yaw == out.yaw_rad else dataclasses.replace(out, yaw_rad=yaw)
        # With noise, or a plant whose numbers are not Python floats (a plugin's numpy scalars):
        # every field a float or a fresh array, as the sensor reports it.
        omega = out.angular_speed_radps.copy()
        steer = out.steering_angle_rad.copy()
        values = np.array(scalars)
        if self.noise_enabled:
            noise = self._rng.standard_normal(self._std.size) * self._std
            values += noise[:8]
            omega += noise[8:12]
            steer += noise[12:16]
        return dataclasses.replace(
            out,
            x_m=float(values[0]),
            y_m=float(values[1]),
            yaw_rad=float(math.remainder(values[2], 2.0 * math.pi)),
            vx_mps=float(values[3]),
            vy_mps=float(values[4]),
            yaw_rate_radps=float(values[5]),
            longitudinal_acceleration_mps2=float(values[6]),
            lateral_acceleration_mps2=float(values[7]),
            steering_angle_rad=steer,
            angular_speed_radps=omega,
        )
