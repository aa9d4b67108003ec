"""Projection at the path's start and end, and on a path that comes back near itself (hinted)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdwev_common.path_geometry import ReferencePath


def _straight() -> ReferencePath:
    x = np.linspace(0.0, 50.0, 101)
    return ReferencePath(x, np.zeros_like(x))


def test_projection_before_the_start_is_clamped_with_perpendicular_offset() -> None:
    proj = _straight().project(-3.0, 0.7, 0.1)
    assert proj.beyond_end
    assert proj.arc_length_m == 0.0
    assert proj.lateral_deviation_m == pytest.approx(0.7)
    assert proj.heading_error_rad == pytest.approx(0.1)


def test_projection_past_the_end_is_clamped_with_perpendicular_offset() -> None:
    path = _straight()
    proj = path.project(55.0, -0.4, 0.0, hint_arc_length_m=49.0)
    assert proj.beyond_end
    assert proj.arc_length_m == pytest.approx(path.length_m)
    assert proj.lateral_deviation_m == pytest.approx(-0.4)


def test_projection_inside_is_not_flagged_and_is_signed_per_rep103() -> None:
    proj = _straight().project(20.25, -1.5, 0.0)
    assert not proj.beyond_end
    assert proj.arc_length_m == pytest.approx(20.25)
    assert proj.lateral_deviation_m == pytest.approx(-1.5)  # right of the path: negative


def _hairpin() -> ReferencePath:
    """Out along y = 0, a half circle of radius 2 m, back along y = 4 m (two legs 4 m apart)."""
    out_x = np.arange(0.0, 30.0, 0.25)
    theta = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 50)[1:-1]
    back_x = out_x[::-1]
    x = np.concatenate((out_x, 30.0 + 2.0 * np.cos(theta), back_x))
    y = np.concatenate((np.zeros_like(out_x), 2.0 + 2.0 * np.sin(theta), np.full_like(back_x, 4.0)))
    return ReferencePath(x, y)


def test_hint_keeps_the_projection_on_the_leg_being_driven() -> None:
    path = _hairpin()
    # 2.5 m left of the outbound leg: globally nearer to the return leg (1.5 m away).
    unhinted = path.project(10.0, 2.5, 0.0)
    assert unhinted.arc_length_m > 40.0, "without a hint the return leg captures the projection"
    hinted = path.project(10.0, 2.5, 0.0, hint_arc_length_m=9.5)
    assert hinted.arc_length_m == pytest.approx(10.0, abs=1e-6)
    assert hinted.lateral_deviation_m == pytest.approx(2.5)
    # And on the way back, driving the other direction, the hint keeps the return leg.
    back_s = float(path.s[-1] - 20.0)
    on_return = path.project(20.0, 1.6, math.pi, hint_arc_length_m=back_s)
    assert on_return.arc_length_m == pytest.approx(back_s, abs=0.5)
    assert on_return.lateral_deviation_m == pytest.approx(2.4, abs=1e-6)  # left of the westbound leg


def test_position_at_extends_along_the_end_tangents() -> None:
    path = _straight()
    assert path.position_at(55.0) == pytest.approx((55.0, 0.0))
    assert path.position_at(-2.0) == pytest.approx((-2.0, 0.0))
    assert path.position_at(10.0) == pytest.approx((10.0, 0.0))
    # Clamped by default, extrapolated on request.
    assert path.point_in_body_frame(60.0, 45.0, 1.0, 0.0) == pytest.approx((5.0, -1.0))
    assert path.point_in_body_frame(60.0, 45.0, 1.0, 0.0, extrapolate=True) == pytest.approx((15.0, -1.0))
