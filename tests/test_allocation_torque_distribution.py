"""Longitudinal allocation: load-proportional split, motor and friction limits, yaw moment."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdwev_common.vehicle_params import GRAVITY_MPS2, load_vehicle_params
from fdwev_control.allocation import (
    ChassisAllocator,
    ChassisCommand,
    ChassisConfig,
    ChassisMeasurement,
    distribute_longitudinal_force,
    wheel_force_limits_n,
)

VEHICLE = load_vehicle_params()
RADIUS = VEHICLE.chassis.wheel_radius_m
TORQUE_LIMIT = VEHICLE.drive_motor.torque_limit_nm
POWER_LIMIT = VEHICLE.drive_motor.power_limit_w
MU = ChassisConfig().friction_coefficient
FRONT, REAR = (load / 2.0 for load in VEHICLE.static_axle_loads_n())
STATIC_LOADS = (FRONT, FRONT, REAR, REAR)


def measurement(
    speed: float = 10.0,
    loads: tuple[float, ...] = STATIC_LOADS,
    lateral: tuple[float, ...] = (0.0,) * 4,
    yaw_rate: float = 0.0,
) -> ChassisMeasurement:
    omega = speed / RADIUS
    return ChassisMeasurement(speed, yaw_rate, tuple(loads), tuple(lateral), (omega,) * 4)  # type: ignore[arg-type]


def test_forces_sum_to_the_demand_in_proportion_to_load_when_no_limit_binds() -> None:
    angles = np.array([0.12, 0.10, -0.05, -0.04])
    loads = np.array([5200.0, 4300.0, 3400.0, 2900.0])
    forces, saturated = distribute_longitudinal_force(3000.0, angles, loads, np.full(4, 1e5))
    assert not saturated.any()
    assert np.sum(forces * np.cos(angles)) == pytest.approx(3000.0, rel=1e-12)
    np.testing.assert_allclose(forces / loads, forces[0] / loads[0], rtol=1e-12)


def test_a_wheel_at_its_limit_passes_the_rest_to_the_others() -> None:
    angles = np.zeros(4)
    loads = np.array(STATIC_LOADS)
    limits = np.array([300.0, 1e5, 1e5, 1e5])  # e.g. FL on ice
    forces, saturated = distribute_longitudinal_force(-6000.0, angles, loads, limits)
    assert saturated.tolist() == [True, False, False, False]
    assert forces[0] == pytest.approx(-300.0)
    assert np.sum(forces) == pytest.approx(-6000.0, rel=1e-12)
    np.testing.assert_allclose(forces[1:] / loads[1:], forces[1] / loads[1], rtol=1e-12)


def test_allocator_meets_a_moderate_demand_exactly() -> None:
    allocator = ChassisAllocator(VEHICLE)
    out = allocator.step(ChassisCommand(0.0, 0.05, 0.02, 10.5, 0.8), measurement(10.0))
    torques = np.array(out.torque_nm)
    angles = np.array(out.steering_angle_rad)
    assert out.active_limits == ()
    assert np.sum(torques / RADIUS * np.cos(angles)) == pytest.approx(out.demanded_force_n, rel=1e-9)
    # P term + reference acceleration through the effective mass + resistances.
    chassis = VEHICLE.chassis
    m_eff = chassis.mass_kg + 4.0 * chassis.wheel_inertia_kgm2 / RADIUS**2
    resist = 0.5 * chassis.air_density_kgpm3 * chassis.drag_area_m2 * 100.0 + (
        chassis.rolling_resistance_coeff * chassis.mass_kg * GRAVITY_MPS2
    )
    expected = m_eff * (0.8 + ChassisConfig().speed_kp_1ps * 0.5) + resist
    assert out.demanded_force_n == pytest.approx(expected, rel=1e-12)


def test_at_the_reference_speed_the_wheels_carry_only_the_resistances() -> None:
    allocator = ChassisAllocator(VEHICLE)
    out = allocator.step(ChassisCommand(0.0, 0.0, 0.0, 10.0, 0.0), measurement(10.0))
    resist = allocator.speed.resistance_force_n(10.0, allocator.config)
    assert sum(out.torque_nm) / RADIUS == pytest.approx(resist, rel=1e-12)
    assert resist > 0.0


def test_torque_power_and_friction_limits_are_never_exceeded() -> None:
    rng = np.random.default_rng(11)
    for yaw_moment_enabled in (False, True):
        allocator = ChassisAllocator(VEHICLE, ChassisConfig(yaw_moment_enabled=yaw_moment_enabled))
        for k in range(400):
            speed = float(rng.uniform(0.0, 40.0))
            loads = tuple(rng.uniform(0.0, 9000.0, 4))
            lateral = tuple(rng.uniform(-1.0, 1.0, 4) * MU * np.array(loads) * 1.1)
            omega = tuple(speed / RADIUS * rng.uniform(0.8, 1.2, 4))
            meas = ChassisMeasurement(speed, float(rng.uniform(-1, 1)), loads, lateral, omega)
            command = ChassisCommand(
                0.02 * k, float(rng.uniform(-0.4, 0.4)), float(rng.uniform(-0.2, 0.2)),
                float(rng.uniform(0.0, 40.0)), float(rng.uniform(-8.0, 8.0)),
            )
            out = allocator.step(command, meas)
            torque = np.abs(out.torque_nm)
            force = torque / RADIUS
            assert np.all(torque <= TORQUE_LIMIT * (1 + 1e-12))
            assert np.all(torque * np.abs(omega) <= POWER_LIMIT * (1 + 1e-12))
            grip, side = MU * np.array(loads), np.array(lateral)
            assert np.all(force**2 + side**2 <= np.maximum(grip**2, side**2) + 1e-6)
            assert np.all(force[np.abs(side) >= grip] <= 1e-9)  # no grip left: no force


def test_limits_that_bind_are_named_per_wheel() -> None:
    limits, names = wheel_force_limits_n(
        VEHICLE, MU, np.array([4000.0, 4000.0, 4000.0, 4000.0]),
        np.array([0.0, 3300.0, 0.0, 0.0]), np.array([1.0, 1.0, 100.0, 1.0]),
    )
    assert names == ["motor_torque_limit", "friction_limit", "motor_power_limit", "motor_torque_limit"]
    assert limits[1] == pytest.approx(math.sqrt((MU * 4000.0) ** 2 - 3300.0**2))
    allocator = ChassisAllocator(VEHICLE)
    out = allocator.step(ChassisCommand(0.0, 0.0, 0.0, 30.0, 6.0), measurement(5.0, lateral=(0, 3000, 0, 0)))
    assert "friction_limit:FR" in out.active_limits
    assert "longitudinal_force_unmet" in out.active_limits


def test_integrator_does_not_wind_up_while_the_force_is_limited() -> None:
    allocator = ChassisAllocator(VEHICLE)
    icy = measurement(5.0, loads=(300.0,) * 4)  # almost no grip: every demand is unmet
    for k in range(500):
        allocator.step(ChassisCommand(0.02 * k, 0.0, 0.0, 5.5, 0.0), icy)
    assert allocator.speed.integral_mps2 == 0.0
    free = ChassisAllocator(VEHICLE)
    for k in range(1000):
        free.step(ChassisCommand(0.02 * k, 0.0, 0.0, 5.3, 0.0), measurement(5.0))
    assert free.speed.integral_mps2 == pytest.approx(ChassisConfig().speed_integral_limit_mps2)


def test_integrator_steps_come_from_the_stamps() -> None:
    config = ChassisConfig()
    allocator = ChassisAllocator(VEHICLE, config)
    allocator.step(ChassisCommand(0.0, 0.0, 0.0, 10.5, 0.0), measurement(10.0))
    allocator.step(ChassisCommand(0.05, 0.0, 0.0, 10.5, 0.0), measurement(10.0))
    assert allocator.speed.integral_mps2 == pytest.approx(config.speed_ki_1ps2 * 0.5 * 0.05, rel=1e-12)
    with pytest.raises(ValueError, match="not after"):
        allocator.step(ChassisCommand(0.05, 0.0, 0.0, 10.5, 0.0), measurement(10.0))


def test_direct_yaw_moment_is_off_by_default_and_turns_the_car_when_on() -> None:
    command = ChassisCommand(0.0, 0.05, 0.02, 10.0, 0.0)
    understeering = measurement(10.0, yaw_rate=0.1)  # asked: 0.02 * 10 = 0.2 rad/s
    off = ChassisAllocator(VEHICLE).step(command, understeering)
    assert off.yaw_moment_nm == 0.0
    assert off.torque_nm[0] == pytest.approx(off.torque_nm[1], rel=1e-12)
    on = ChassisAllocator(VEHICLE, ChassisConfig(yaw_moment_enabled=True)).step(command, understeering)
    expected = min(VEHICLE.chassis.yaw_inertia_kgm2 * ChassisConfig().yaw_moment_gain_1ps * 0.1, 2000.0)
    assert on.yaw_moment_nm == pytest.approx(expected, rel=1e-9)
    assert on.torque_nm[1] > on.torque_nm[0] and on.torque_nm[3] > on.torque_nm[2]  # right wheels push
    # The moment of the wheel forces about the mass centre equals the reported one (plus the
    # load-proportional part's own small moment from the Ackermann angles).
    positions = np.array(VEHICLE.wheel_positions_m())
    angles = np.array(on.steering_angle_rad)

    def moment(torques: tuple[float, ...]) -> float:
        f = np.array(torques) / RADIUS
        return float(np.sum(positions[:, 0] * f * np.sin(angles) - positions[:, 1] * f * np.cos(angles)))

    assert moment(on.torque_nm) - moment(off.torque_nm) == pytest.approx(on.yaw_moment_nm, rel=1e-9)


def test_a_wheel_speed_too_small_for_a_power_limit_leaves_the_torque_limit() -> None:
    # 5e-324 rad/s times the radius rounds to 0: no power limit, not a division by zero.
    limits, names = wheel_force_limits_n(VEHICLE, MU, np.array(STATIC_LOADS), np.zeros(4),
                                         np.array([5e-324, 0.0, 1e-300, 0.0]))
    assert np.all(np.isfinite(limits))
    assert "motor_power_limit" not in names


def test_a_friction_limit_that_is_not_a_number_is_named_not_skipped() -> None:
    # Loads and lateral forces whose squares overflow: the limit is NaN, as numpy's min gives it.
    limits, names = wheel_force_limits_n(VEHICLE, MU, np.full(4, 1e160), np.full(4, 1e160), np.zeros(4))
    assert np.all(np.isnan(limits)) and names == ["friction_limit"] * 4


def test_the_distribution_refuses_inputs_of_different_wheel_counts() -> None:
    with pytest.raises(ValueError, match="one of each per wheel"):
        distribute_longitudinal_force(1000.0, np.zeros(4), np.array(STATIC_LOADS), np.full(3, 1e4))
