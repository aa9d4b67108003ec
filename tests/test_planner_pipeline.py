"""The whole planning pipeline on the park and short scenarios, and bad scenarios.

The park's figures are of the paper's path (``smoothing.optimizer: none``); the optimised one has
its own tests (``test_path_optimizer_corridor_qp.py``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fdwev_common.scenario import CircleObstacle, Pose2D, load_scenario
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_planning.planner import PlannerConfig, plan

VEHICLE = load_vehicle_params()
PAPER_PATH = dataclasses.replace(
    PlannerConfig(), smoothing=dataclasses.replace(PlannerConfig().smoothing, optimizer="none")
)


@pytest.fixture(scope="module")
def park_plan():
    return plan(load_scenario("park"), VEHICLE, PAPER_PATH)


def test_park_path_is_drivable_with_clearance_and_considerable_curvature(park_plan) -> None:
    result = park_plan
    assert result.success, result.reason
    path, d = result.path, result.diagnostics
    scenario = load_scenario("park")
    np.testing.assert_allclose([path.x[0], path.y[0]], [scenario.start.x_m, scenario.start.y_m], atol=1e-9)
    np.testing.assert_allclose([path.x[-1], path.y[-1]], [scenario.goal.x_m, scenario.goal.y_m], atol=1e-9)
    # Peak curvature near the paper's 0.1 1/m, well inside 1/R_min.
    assert 0.075 <= d.max_abs_curvature_1pm <= 0.12
    # The circle model holds: the mass centre keeps at least the vehicle radius from every obstacle.
    assert d.min_centre_clearance_m >= VEHICLE.circle_radius_m
    assert d.min_footprint_clearance_m >= 2.0 and d.min_boundary_clearance_m > 0.0
    assert abs(d.start_heading_error_rad) < 0.05
    assert len(scenario.obstacles) >= 8
    b = scenario.bounds_m
    assert 100.0 <= b[2] - b[0] <= 120.0 and 60.0 <= b[3] - b[1] <= 70.0


def test_park_speed_profile_follows_the_curves(park_plan) -> None:
    path, speed = park_plan.path, park_plan.speed
    assert np.all(path.speed[:-1] > 0.0) and path.speed[-1] == 0.0
    assert np.max(path.speed) <= 30.0 / 3.6 + 1e-9
    assert np.all(path.speed <= speed.curve_limit_mps + 1e-9)
    tightest = int(np.argmax(np.abs(path.curvature)))
    assert 3.6 * path.speed[tightest] < 25.0
    # Front-wheel rate L |dkappa/ds| V within the budget (the MPC's 0.47 deg per step) everywhere.
    rate = VEHICLE.wheelbase_m * np.abs(np.gradient(path.curvature, path.s)) * path.speed
    assert np.all(path.speed <= speed.front_wheel_rate_limit_mps + 1e-9)
    assert np.max(rate) <= PlannerConfig().speed.max_front_wheel_rate_radps * 1.01  # path.s: chord lengths
    np.testing.assert_allclose(path.acceleration, speed.acceleration_mps2)


def test_set_speed_override_to_50_kmh_brakes_to_the_same_curve_speed(park_plan) -> None:
    fast = plan(load_scenario("park"), VEHICLE, PAPER_PATH, set_speed_kmh=50.0)
    assert fast.success
    # The straight first leg lets the car reach 50 km/h, and it brakes before the bends.
    assert 3.6 * np.max(fast.path.speed) > 49.9
    tightest = int(np.argmax(np.abs(fast.path.curvature)))
    assert fast.path.speed[tightest] == pytest.approx(park_plan.path.speed[tightest], abs=0.05)
    assert np.min(fast.path.acceleration) >= -PlannerConfig().speed.max_deceleration_mps2 - 1e-9


def test_short_scenario_plans() -> None:
    result = plan(load_scenario("short"), VEHICLE)
    assert result.success, result.reason
    assert 40.0 <= result.path.length_m <= 60.0
    assert 2 <= len(load_scenario("short").obstacles) <= 3
    assert result.diagnostics.min_centre_clearance_m >= VEHICLE.circle_radius_m


def test_bad_scenarios_fail_with_a_reason_naming_the_problem() -> None:
    park = load_scenario("park")
    kiosk = park.obstacles[0]
    start_in = plan(park, VEHICLE, start=Pose2D(kiosk.x_m + 1.0, kiosk.y_m, 0.0))
    assert not start_in.success and start_in.path is None
    assert "start" in start_in.reason and kiosk.id in start_in.reason
    goal_in = plan(park, VEHICLE, goal=Pose2D(kiosk.x_m, kiosk.y_m + 2.0, 0.0))
    assert not goal_in.success and "goal" in goal_in.reason and kiosk.id in goal_in.reason
    ring = tuple(
        CircleObstacle(f"ring{k}", 70.0 + 9.0 * math.cos(a), 30.0 + 9.0 * math.sin(a), 2.0)
        for k, a in enumerate(np.linspace(0.0, 2.0 * math.pi, 12, endpoint=False))
    )
    enclosed = plan(park, VEHICLE, goal=Pose2D(70.0, 30.0, 0.0), obstacles=ring)
    assert not enclosed.success and "APF" in enclosed.reason
    assert enclosed.diagnostics.apf_iterations <= PlannerConfig().apf.max_iterations


def test_no_obstacles_gives_a_straight_drivable_path() -> None:
    result = plan(load_scenario("park"), VEHICLE, PAPER_PATH, obstacles=())
    assert result.success, result.reason
    assert np.max(np.abs(result.path.curvature)) < 1e-6
    assert math.isinf(result.diagnostics.min_footprint_clearance_m)


def test_a_required_clearance_the_path_cannot_keep_is_reported() -> None:
    config = dataclasses.replace(PlannerConfig(), required_footprint_clearance_m=10.0)
    result = plan(load_scenario("park"), VEHICLE, config)
    assert not result.success and "required 10.00 m" in result.reason
    assert result.path is not None  # the path is still returned for inspection


def test_invalid_config_is_rejected() -> None:
    with pytest.raises(ValueError, match="fit_spacing_growth"):
        plan(load_scenario("short"), VEHICLE, dataclasses.replace(PlannerConfig(), fit_spacing_growth=1.0))


def test_a_replan_far_off_the_cars_heading_keeps_the_papers_start_rather_than_nearly_stopping() -> None:
    """Turning a 6 m/s car 19 deg at once would plan it down to walking pace (planned time up by
    more than ``start_alignment_max_time_increase``): the path keeps the paper's start heading."""
    from fdwev_planning.planner import planned_time_s

    vehicle = load_vehicle_params()
    short = load_scenario("short")
    first = plan(short, vehicle).path
    i = int(np.searchsorted(first.s, 20.0))
    start = Pose2D(first.x[i], first.y[i], first.yaw[i])
    goal = Pose2D(52.0, 10.0, 0.0)

    def replan(config: PlannerConfig):
        return plan(short, vehicle, config, start=start, goal=goal, initial_speed_mps=6.0)

    config = PlannerConfig()
    kept = replan(config)
    always = replan(dataclasses.replace(config, corridor_qp=dataclasses.replace(
        config.corridor_qp, start_alignment_max_time_increase=100.0)))
    assert kept.success and always.success
    assert abs(always.diagnostics.start_heading_error_rad) < 1e-6  # aligned: at the car's heading
    assert abs(kept.diagnostics.start_heading_error_rad) > math.radians(10.0)  # the paper's start
    assert kept.path.speed[0] == pytest.approx(6.0)
    slow = planned_time_s(always.path.s, always.path.speed)
    quick = planned_time_s(kept.path.s, kept.path.speed)
    assert slow > (1.0 + config.corridor_qp.start_alignment_max_time_increase) * quick
