"""The collision check measures only the obstacles that may lower the minimum clearance or be
touched: its minimum, contacts and their order are those of measuring every obstacle, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdwev_common.footprint import VehicleFootprint, rectangle_circle_distance
from fdwev_common.scenario import CircleObstacle
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_sim.collision import CollisionMonitor, obstacles_within

FOOTPRINT = VehicleFootprint.from_vehicle(load_vehicle_params())


class EveryObstacle:
    """The check as it was before obstacles were skipped: every clearance of every step."""

    def __init__(self, obstacles: tuple[CircleObstacle, ...]) -> None:
        self.obstacles = obstacles
        self.min_clearance_m = math.inf
        self.contacted_ids: list[str] = []

    def check(self, poses: np.ndarray) -> bool:
        o = self.obstacles
        clearance = rectangle_circle_distance(
            poses[:, 0], poses[:, 1], poses[:, 2], FOOTPRINT,
            np.array([c.x_m for c in o]), np.array([c.y_m for c in o]), np.array([c.radius_m for c in o]),
        )
        self.min_clearance_m = min(self.min_clearance_m, float(clearance.min()))
        touched = np.flatnonzero((clearance <= 0.0).any(axis=0))
        for index in touched:
            if o[index].id not in self.contacted_ids:
                self.contacted_ids.append(o[index].id)
        return touched.size > 0


def _drive(rng: np.random.Generator, steps: int, rows: int) -> list[np.ndarray]:
    """Poses of a wandering drive through the obstacle field, ``rows`` per step."""
    x, y, yaw, out = 0.0, 0.0, 0.3, []
    for _ in range(steps):
        poses = np.empty((rows, 3))
        for i in range(rows):
            yaw += rng.normal(0.0, 0.02)
            x += 0.3 * math.cos(yaw)
            y += 0.3 * math.sin(yaw)
            poses[i] = x, y, yaw
        out.append(poses)
    return out


def test_minimum_and_contacts_equal_those_of_every_obstacle() -> None:
    rng = np.random.default_rng(7)
    contacts = 0
    for trial in range(30):
        obstacles = tuple(
            CircleObstacle(f"o{i}", float(rng.uniform(-5.0, 60.0)), float(rng.uniform(-30.0, 30.0)),
                           float(rng.uniform(0.2, 4.0)))
            for i in range(int(rng.integers(1, 12)))
        )
        monitor, reference = CollisionMonitor(FOOTPRINT, obstacles), EveryObstacle(obstacles)
        for poses in _drive(rng, 40, 20):
            if trial % 5 == 0 and rng.random() < 0.1:
                poses[int(rng.integers(poses.shape[0]))] = math.nan  # a diverged row counts for nothing
            assert monitor.check(poses) == reference.check(poses)
            assert monitor.min_clearance_m == reference.min_clearance_m
            assert monitor.contacted_ids == reference.contacted_ids
        contacts += monitor.contacts
    assert contacts > 0  # the drives touch obstacles too


def test_a_single_pose_and_a_pose_inside_an_obstacle() -> None:
    obstacles = (CircleObstacle("around", 0.5, 0.0, 0.3), CircleObstacle("far", 100.0, 0.0, 1.0))
    monitor, reference = CollisionMonitor(FOOTPRINT, obstacles), EveryObstacle(obstacles)
    pose = np.array([0.0, 0.0, 0.0])
    assert monitor.check(pose) and reference.check(pose[None, :])
    assert monitor.min_clearance_m == reference.min_clearance_m and monitor.contacted_ids == ["around"]


def test_bound_keeps_every_circle_within_the_threshold() -> None:
    rng = np.random.default_rng(3)
    reach = FOOTPRINT.reach_m
    poses = np.column_stack([rng.uniform(-10, 10, 50), rng.uniform(-10, 10, 50), rng.uniform(-4, 4, 50)])
    xyr = np.column_stack([rng.uniform(-15, 15, 40), rng.uniform(-15, 15, 40), rng.uniform(0.1, 3, 40)])
    clearance = rectangle_circle_distance(poses[:, 0], poses[:, 1], poses[:, 2], FOOTPRINT,
                                          xyr[:, 0], xyr[:, 1], xyr[:, 2])
    left_out = 0
    for threshold in (0.0, 0.5, 2.0, 5.0):
        for i in range(poses.shape[0]):
            near, may_touch = obstacles_within(poses[i : i + 1], xyr, reach, threshold)
            assert set(np.flatnonzero(clearance[i] <= threshold)) <= set(near.tolist())
            assert may_touch or not (clearance[i] <= 0.0).any()
            left_out += xyr.shape[0] - near.size
    assert left_out > 0
    near, may_touch = obstacles_within(np.full((2, 3), math.nan), xyr, reach, 1e6)
    assert near.size == 0 and not may_touch


def test_poses_that_are_not_rows_of_x_y_yaw_are_refused_naming_their_shape() -> None:
    monitor = CollisionMonitor(FOOTPRINT, (CircleObstacle("a", 30.0, 0.0, 1.0),))
    for bad in (np.zeros((3, 1)), np.zeros((3, 2)), np.zeros((2, 3, 3))):
        with pytest.raises(ValueError, match=r"rows of x, y, yaw; got an array of shape"):
            monitor.check(bad)
