"""remove_detours: dead-end excursions of the walk become chords; ordinary avoidance arcs stay."""

from __future__ import annotations

import itertools
import math

import numpy as np

from fdwev_common.scenario import CircleObstacle
from fdwev_planning.apf import remove_detours
from fdwev_planning.planner import inflate


def _line(a: tuple[float, float], b: tuple[float, float], step: float = 0.5) -> np.ndarray:
    n = max(1, math.ceil(math.dist(a, b) / step))
    return np.array(a)[None, :] + np.linspace(0.0, 1.0, n + 1)[:, None] * (np.subtract(b, a))[None, :]


def test_a_dead_end_excursion_becomes_a_collision_free_chord() -> None:
    obstacles = inflate((CircleObstacle("wall", 30.0, 40.0, 2.0),), 3.3)
    # Along y = 20, then a 15 m excursion up towards the wall and back, then on to the goal.
    walk = np.vstack([_line((5.0, 20.0), (20.0, 20.0)), _line((20.0, 20.0), (20.0, 35.0))[1:],
                      _line((20.0, 35.0), (20.5, 20.5))[1:], _line((20.5, 20.5), (60.0, 20.0))[1:]])
    cut = remove_detours(walk, obstacles, 1.5, 0.5)
    np.testing.assert_allclose(cut[0], walk[0])
    np.testing.assert_allclose(cut[-1], walk[-1])
    assert np.max(cut[:, 1]) < 21.0  # the excursion is gone
    assert np.max(np.hypot(*np.diff(cut, axis=0).T)) <= 0.5 + 1e-9
    for a, b in itertools.pairwise(cut):
        assert np.min(obstacles.segment_clearance(a, b)) >= 0.0


def test_an_avoidance_arc_round_an_obstacle_is_kept() -> None:
    obstacles = inflate((CircleObstacle("kiosk", 30.0, 20.0, 3.0),), 3.3)
    angles = np.linspace(math.pi, 0.0, 60)
    arc = np.c_[30.0 + 7.0 * np.cos(angles), 20.0 + 7.0 * np.sin(angles)]
    walk = np.vstack([_line((5.0, 20.0), (23.0, 20.0)), arc[1:], _line((37.0, 20.0), (60.0, 20.0))[1:]])
    np.testing.assert_array_equal(remove_detours(walk, obstacles, 1.5, 0.5), walk)


def test_without_obstacles_only_real_detours_are_cut() -> None:
    straight = _line((0.0, 0.0), (30.0, 0.0))
    np.testing.assert_array_equal(remove_detours(straight, inflate((), 3.3), 1.5, 0.5), straight)
