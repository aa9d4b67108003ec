"""Collision monitoring: footprint clearance, contacts and the run's minimum clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdwev_common.footprint import VehicleFootprint
from fdwev_common.scenario import CircleObstacle
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_sim.collision import CollisionMonitor

VEHICLE = load_vehicle_params()
FOOTPRINT = VehicleFootprint.from_vehicle(VEHICLE)


def test_clearance_to_obstacles_ahead_beside_and_behind() -> None:
    front = FOOTPRINT.front_m
    obstacles = (
        CircleObstacle("ahead", front + 3.0, 0.0, 1.0),
        CircleObstacle("left", 0.0, FOOTPRINT.half_width_m + 2.5, 0.5),
        CircleObstacle("behind", -FOOTPRINT.rear_m - 1.0, 0.0, 0.25),
    )
    monitor = CollisionMonitor(FOOTPRINT, obstacles)
    clearance = monitor.clearances(np.array([0.0, 0.0, 0.0]))
    np.testing.assert_allclose(clearance[0], [2.0, 2.0, 0.75], atol=1e-12)
    # Rotating the vehicle by 90 degrees swaps what is ahead and what is to the side.
    turned = monitor.clearances(np.array([0.0, 0.0, math.pi / 2]))[0]
    assert turned[1] == pytest.approx(FOOTPRINT.half_width_m + 2.5 - 0.5 - FOOTPRINT.front_m)


def test_monitor_reports_contacts_and_minimum_clearance_over_poses() -> None:
    obstacle = CircleObstacle("cone", 10.0, 0.0, 0.5)
    monitor = CollisionMonitor(FOOTPRINT, (obstacle,))
    approach = np.column_stack([np.linspace(0.0, 5.0, 51), np.zeros(51), np.zeros(51)])
    assert not monitor.check(approach)
    assert monitor.min_clearance_m == pytest.approx(10.0 - 0.5 - 5.0 - FOOTPRINT.front_m)
    assert monitor.contacts == 0
    closer = approach + np.array([5.0, 0.0, 0.0])
    assert monitor.check(closer)
    assert monitor.contacts == 1 and monitor.contacted_ids == ["cone"]
    assert monitor.min_clearance_m < 0.0


def test_corner_grazing_is_measured_to_the_corner() -> None:
    corner_x, corner_y = FOOTPRINT.front_m, FOOTPRINT.half_width_m
    obstacle = CircleObstacle("post", corner_x + 0.3, corner_y + 0.4, 0.2)
    monitor = CollisionMonitor(FOOTPRINT, (obstacle,))
    assert monitor.clearances(np.zeros(3))[0, 0] == pytest.approx(0.5 - 0.2)


def test_no_obstacles_means_infinite_clearance_and_no_contact() -> None:
    monitor = CollisionMonitor(FOOTPRINT, ())
    assert not monitor.check(np.zeros((3, 3)))
    assert monitor.min_clearance_m == math.inf and monitor.contacts == 0
