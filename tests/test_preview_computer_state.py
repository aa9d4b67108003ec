"""The preview computer: deviations, y_L2, L_eff = T_p * V_ref with its floor, at the path's end."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdwev_common.path_geometry import ReferencePath
from fdwev_control.preview import PreviewComputer, PreviewConfig


def _straight(speed: float) -> ReferencePath:
    x = np.linspace(0.0, 200.0, 401)
    return ReferencePath(x, np.zeros_like(x), speed=np.full_like(x, speed), acceleration=np.full_like(x, 0.3))


def _circle(radius: float, speed: float) -> ReferencePath:
    theta = np.arange(0.0, 1.5 * math.pi, 0.2 / radius)
    return ReferencePath(
        radius * np.sin(theta),
        radius * (1.0 - np.cos(theta)),
        theta,
        np.full_like(theta, 1.0 / radius),
        np.full_like(theta, speed),
    )


def test_straight_offset_gives_deviation_and_preview_offset_of_opposite_sign() -> None:
    computer = PreviewComputer()
    info = computer.compute(_straight(10.0), 50.0, 0.3, 0.0, hint_arc_length_m=49.0)
    assert info.lateral_deviation_m == pytest.approx(0.3)
    assert info.preview_lateral_offset_m == pytest.approx(-0.3)  # the path is to the right
    assert info.arc_length_m == pytest.approx(50.0)
    assert info.preview_distance_m == pytest.approx(info.preview_time_s * 10.0)
    assert info.reference_speed_mps == pytest.approx(10.0)
    assert info.reference_acceleration_mps2 == pytest.approx(0.3)
    assert info.preview_time_s == pytest.approx(computer.fuzzy.preview_time_s(0.3, 0.0))


def test_preview_distance_has_a_floor_at_low_speed() -> None:
    info = PreviewComputer(PreviewConfig(min_preview_distance_m=4.0)).compute(_straight(0.5), 10.0, 0.0, 0.0)
    assert info.preview_time_s * 0.5 < 4.0
    assert info.preview_distance_m == pytest.approx(4.0)


def test_on_a_circle_y_l2_is_the_chord_offset_and_tp_is_short() -> None:
    radius = 12.0
    info = PreviewComputer().compute(
        _circle(radius, 6.0), radius * math.sin(0.5), radius * (1 - math.cos(0.5)), 0.5, hint_arc_length_m=6.0
    )
    assert info.lateral_deviation_m == pytest.approx(0.0, abs=1e-3)
    length = info.preview_distance_m
    expected = radius * (1.0 - math.cos(length / radius))
    assert info.preview_lateral_offset_m == pytest.approx(expected, rel=2e-3)
    assert info.curvature_at_preview_1pm == pytest.approx(1.0 / radius)
    assert info.preview_time_s < 1.2


def test_preview_point_runs_straight_on_past_the_end() -> None:
    path = _straight(10.0)
    info = PreviewComputer().compute(path, 199.0, 0.0, 0.05, hint_arc_length_m=198.0)
    ahead = info.preview_distance_m
    # Heading 0.05 rad left of the extended straight: the point L ahead lies to the right.
    assert info.preview_lateral_offset_m == pytest.approx(-math.sin(0.05) * ahead, rel=1e-6)
    assert info.curvature_at_preview_1pm == 0.0


def test_curvature_ahead_window_sees_a_bend_before_it_arrives() -> None:
    x = np.linspace(0.0, 100.0, 201)
    curvature = np.where(x > 30.0, 0.1, 0.0)
    path = ReferencePath(x, np.zeros_like(x), np.zeros_like(x), curvature, np.full_like(x, 10.0))
    assert path.max_abs_curvature(0.0, 25.0) == 0.0
    assert path.max_abs_curvature(15.0, 35.0) == pytest.approx(0.1)
    computer = PreviewComputer(PreviewConfig(curvature_lookahead_time_s=2.0))
    far = computer.compute(path, 5.0, 0.0, 0.0)
    near = computer.compute(path, 15.0, 0.0, 0.0, hint_arc_length_m=14.0)
    assert near.preview_time_s < far.preview_time_s - 0.5


def test_non_finite_pose_is_refused() -> None:
    with pytest.raises(ValueError, match="pose must be finite"):
        PreviewComputer().compute(_straight(5.0), float("nan"), 0.0, 0.0)
