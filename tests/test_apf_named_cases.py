"""The paper's two failure cases of the textbook APF, and bad input, on the walk itself."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from fdwev_common.scenario import CircleObstacle
from fdwev_planning.apf import ApfConfig, ApfStatus, plan_apf
from fdwev_planning.planner import inflate

INFLATION = 3.3
BOUNDS = (3.3, 3.3, 96.7, 56.7)
IMPROVED = ApfConfig(escape_enabled=False)  # the paper's method alone, no escape
STANDARD = dataclasses.replace(IMPROVED, method="standard", repulsive_gain=20.0)


def _inflated(*obstacles: CircleObstacle):
    return inflate(tuple(obstacles), INFLATION)


def _assert_collision_free(points: np.ndarray, obstacles) -> None:
    for a, b in itertools.pairwise(points):
        assert np.min(obstacles.segment_clearance(a, b)) >= 0.0


def test_collinear_obstacle_traps_standard_apf_but_not_improved() -> None:
    obstacles = _inflated(CircleObstacle("block", 50.0, 30.0, 4.0))
    standard = plan_apf((6.0, 30.0), (94.0, 30.0), obstacles, BOUNDS, STANDARD)
    assert standard.status in (ApfStatus.OSCILLATION, ApfStatus.STAGNATION)
    assert standard.stalled_at_m is not None and standard.stalled_at_m[0] < 50.0
    assert "stopped at" in standard.reason
    improved = plan_apf((6.0, 30.0), (94.0, 30.0), obstacles, BOUNDS, IMPROVED)
    assert improved.reached, improved.reason
    np.testing.assert_allclose(improved.points_m[-1], [94.0, 30.0])
    _assert_collision_free(improved.points_m, obstacles)


@pytest.mark.parametrize("side", ["behind", "beside"])
def test_goal_near_obstacle_is_reached_by_improved_apf_only(side: str) -> None:
    radius, gap = 3.0, 1.0
    offset = radius + INFLATION + gap
    centre = (80.0 + offset, 30.0) if side == "behind" else (80.0, 30.0 + offset)
    obstacles = _inflated(CircleObstacle("near_goal", *centre, radius))
    standard = plan_apf((6.0, 30.0), (80.0, 30.0), obstacles, BOUNDS, STANDARD)
    assert not standard.reached
    assert math.dist(standard.points_m[-1], (80.0, 30.0)) > STANDARD.goal_tolerance_m
    improved = plan_apf((6.0, 30.0), (80.0, 30.0), obstacles, BOUNDS, IMPROVED)
    assert improved.reached, improved.reason
    _assert_collision_free(improved.points_m, obstacles)


def test_concave_trap_needs_the_escape() -> None:
    # A C of overlapping circles on the start-goal line, open towards the start.
    cluster = [
        CircleObstacle(f"c{k}", 50.0 + 7.0 * math.cos(a), 30.0 + 7.0 * math.sin(a), 2.5)
        for k, a in enumerate(np.linspace(-0.5 * math.pi, 0.5 * math.pi, 6))
    ]
    obstacles = _inflated(*cluster)
    plain = plan_apf((6.0, 30.0), (94.0, 31.0), obstacles, BOUNDS, IMPROVED)
    assert not plain.reached
    escaped = plan_apf((6.0, 30.0), (94.0, 31.0), obstacles, BOUNDS, ApfConfig())
    assert escaped.reached, escaped.reason
    assert escaped.escapes >= 1
    _assert_collision_free(escaped.points_m, obstacles)


def test_start_or_goal_inside_an_obstacle_fails_at_once_naming_it() -> None:
    obstacles = _inflated(CircleObstacle("kiosk", 20.0, 30.0, 2.0))
    start_in = plan_apf((21.0, 30.0), (90.0, 30.0), obstacles, BOUNDS, ApfConfig())
    assert start_in.status is ApfStatus.START_IN_OBSTACLE
    assert "kiosk" in start_in.reason and start_in.iterations == 0
    goal_in = plan_apf((6.0, 30.0), (20.0, 33.0), obstacles, BOUNDS, ApfConfig())
    assert goal_in.status is ApfStatus.GOAL_IN_OBSTACLE and "kiosk" in goal_in.reason


def test_no_obstacles_gives_the_straight_line() -> None:
    result = plan_apf((6.0, 10.0), (90.0, 50.0), _inflated(), BOUNDS, ApfConfig())
    assert result.reached
    direction = np.array([84.0, 40.0]) / math.hypot(84.0, 40.0)
    rel = result.points_m - np.array([6.0, 10.0])
    assert np.max(np.abs(rel[:, 0] * direction[1] - rel[:, 1] * direction[0])) < 1e-9


def test_enclosed_goal_fails_in_bounded_iterations() -> None:
    ring = [
        CircleObstacle(f"ring{k}", 70.0 + 9.0 * math.cos(a), 30.0 + 9.0 * math.sin(a), 2.0)
        for k, a in enumerate(np.linspace(0.0, 2.0 * math.pi, 12, endpoint=False))
    ]
    config = ApfConfig(max_iterations=1500)
    result = plan_apf((6.0, 30.0), (70.0, 30.0), _inflated(*ring), BOUNDS, config)
    assert not result.reached
    assert result.status in (ApfStatus.GOAL_ENCLOSED, ApfStatus.BLOCKED, ApfStatus.ITERATION_LIMIT)
    assert result.iterations <= config.max_iterations
    assert result.stalled_at_m is not None and result.reason


def test_start_outside_the_park_is_reported() -> None:
    result = plan_apf((1.0, 30.0), (90.0, 30.0), _inflated(), BOUNDS, ApfConfig())
    assert result.status is ApfStatus.OUTSIDE_BOUNDS and "start" in result.reason
