"""Sensing: the measurement is the plant state T_delay earlier; noise is seeded and off by default."""

from __future__ import annotations

import numpy as np
import pytest

from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_sim.plant import VX, YAW_RATE, FourWheelPlant, X
from fdwev_sim.plant_interface import SCALAR_FIELDS, WheelCommandValues
from fdwev_sim.sensing import SensorModel, SensorNoiseConfig

VEHICLE = load_vehicle_params()


def run(delay_s: float, noise: SensorNoiseConfig | None = None, steps: int = 30):
    plant = FourWheelPlant(VEHICLE, initial_speed_mps=10.0)
    sensors = SensorModel(plant, delay_s, noise)
    states, samples = [plant.state], [sensors.measure()]
    for k in range(steps):
        steer = np.full(4, 0.05 if k >= 5 else 0.0)
        history = plant.step(WheelCommandValues(steer, np.full(4, 200.0)), 0.02)
        sensors.record(history)
        states.append(plant.state)
        samples.append(sensors.measure())
    return np.array(states), samples


def test_measurement_is_the_state_sensing_delay_earlier() -> None:
    _, samples = run(0.065)
    steps_per_period = 20
    delay_steps = 65
    plant = FourWheelPlant(VEHICLE, initial_speed_mps=10.0)
    # Rebuild the 1 kHz trajectory to read the exact delayed state.
    fine = [plant.state]
    for k in range(30):
        steer = np.full(4, 0.05 if k >= 5 else 0.0)
        fine.extend(plant.step(WheelCommandValues(steer, np.full(4, 200.0)), 0.02))
    fine = np.array(fine)
    for k in range(len(samples)):
        index = max(k * steps_per_period - delay_steps, 0)
        assert samples[k].x_m == fine[index, X]
        assert samples[k].vx_mps == fine[index, VX]
        assert samples[k].yaw_rate_radps == fine[index, YAW_RATE]
    # Without delay the sample is the current state.
    states0, samples0 = run(0.0)
    assert [s.x_m for s in samples0] == list(states0[:, X])


def test_noise_is_off_by_default_and_seeded_when_on() -> None:
    _, clean = run(0.065, steps=10)
    noisy_config = SensorNoiseConfig(position_std_m=0.05, yaw_rate_std_radps=0.01, seed=7)
    _, noisy_a = run(0.065, noisy_config, steps=10)
    _, noisy_b = run(0.065, noisy_config, steps=10)
    _, noisy_c = run(0.065, SensorNoiseConfig(position_std_m=0.05, yaw_rate_std_radps=0.01, seed=8), steps=10)
    xa = np.array([s.x_m for s in noisy_a])
    xb = np.array([s.x_m for s in noisy_b])
    xc = np.array([s.x_m for s in noisy_c])
    x_clean = np.array([s.x_m for s in clean])
    assert np.array_equal(xa, xb)  # same seed, same numbers
    assert not np.array_equal(xa, xc)
    assert 0.0 < np.std(xa - x_clean) < 0.15
    assert [s.vx_mps for s in noisy_a] == [s.vx_mps for s in clean]  # no velocity noise asked for


def test_delay_must_be_a_whole_number_of_integration_steps() -> None:
    plant = FourWheelPlant(VEHICLE)
    with pytest.raises(ValueError, match="whole multiple"):
        SensorModel(plant, 0.0655)
    with pytest.raises(ValueError, match="position_std_m"):
        SensorModel(plant, 0.065, SensorNoiseConfig(position_std_m=-1.0))


class _NumpyScalarPlant(FourWheelPlant):
    """A plugin-like plant whose sample's numbers are numpy scalars and whose wheel arrays it keeps."""

    def sample(self, state: np.ndarray):
        import dataclasses

        out = super().sample(state)
        numbers = {name: np.float64(getattr(out, name)) for name in SCALAR_FIELDS}
        return dataclasses.replace(out, **numbers)


def test_without_noise_the_measurement_reports_python_floats_and_its_own_wheel_arrays_for_any_plant() -> None:
    plant = _NumpyScalarPlant(VEHICLE, initial_speed_mps=10.0)
    sensors = SensorModel(plant, 0.0)
    reference = SensorModel(FourWheelPlant(VEHICLE, initial_speed_mps=10.0), 0.0).measure()
    sample = sensors.measure()
    for name in SCALAR_FIELDS:
        assert type(getattr(sample, name)) is float, name
        assert getattr(sample, name) == getattr(reference, name), name
    assert sample.steering_angle_rad.tobytes() == reference.steering_angle_rad.tobytes()
    assert type(reference.x_m) is float  # the built-in plant's sample passes as it is
