"""The hot paths' float operations give numpy's bits (fdwev_common.float_ops), and a path point
sampled on floats is the point numpy's interpolation gives: rewriting a node's arithmetic off
numpy must not change a run's numbers."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from fdwev_common import float_ops
from fdwev_common.path_geometry import ReferencePath, wrap_angle

SPECIAL = [-0.0, 0.0, 1.0, -1.0, 2.5, math.inf, -math.inf, math.nan, 1e-300, -1e300]
NUMBER_BOUNDS = [b for b in SPECIAL if not math.isnan(b)]


def bits(value: float) -> bytes:
    return struct.pack("<d", float(value))


@pytest.mark.parametrize("a", SPECIAL)
def test_maximum_and_minimum_are_numpys_with_signed_zeros_and_nan(a: float) -> None:
    values = np.full(4, a)  # an array, as the code replaced ran numpy's vector loop
    for b in SPECIAL:
        assert bits(float_ops.maximum(a, b)) == bits(np.maximum(values, b)[0]), b
        assert bits(float_ops.minimum(a, b)) == bits(np.minimum(values, b)[0]), b


@pytest.mark.parametrize("value", SPECIAL)
def test_clip_is_numpys_for_number_bounds(value: float) -> None:
    for low in NUMBER_BOUNDS:
        for high in NUMBER_BOUNDS:
            expected = np.clip(np.asarray(value), low, high)
            assert bits(float_ops.clip(value, low, high)) == bits(expected), (low, high)


@pytest.mark.parametrize("count", range(8))
def test_total_adds_like_numpys_sum_of_a_short_array(count: int) -> None:
    rng = np.random.default_rng(count)
    for _ in range(2000):
        values = rng.normal(0.0, 1.0, count) * 10.0 ** rng.integers(-8, 8, count)
        assert bits(float_ops.total(values.tolist())) == bits(np.sum(values))
    assert bits(float_ops.total([-0.0, -0.0])) == bits(np.sum(np.array([-0.0, -0.0])))


def test_wrap_angle_of_a_float_is_the_array_formulas() -> None:
    rng = np.random.default_rng(7)
    angles = [*rng.uniform(-50.0, 50.0, 20000).tolist(), math.pi, -math.pi, 0.0, -0.0, 3 * math.pi, math.nan]
    for angle in angles:
        array_result = np.pi - np.mod(np.pi - np.asarray([angle]), 2.0 * np.pi)
        assert bits(wrap_angle(angle)) == bits(array_result[0])


def test_a_path_point_is_numpys_interpolation_at_every_arc_length() -> None:
    rng = np.random.default_rng(11)
    for _ in range(10):
        n = int(rng.integers(2, 300))
        x = np.cumsum(rng.uniform(0.01, 1.0, n))
        y = np.cumsum(rng.normal(0.0, 0.5, n))
        path = ReferencePath(x, y, yaw=np.cumsum(rng.normal(0.0, 2.0, n)), curvature=rng.normal(0.0, 0.1, n),
                             speed=rng.uniform(0.0, 15.0, n), acceleration=rng.normal(0.0, 1.0, n))
        queries = [*rng.uniform(-5.0, path.length_m + 5.0, 500).tolist(), *path.s.tolist(), -0.0,
                   path.length_m, float(np.nextafter(path.s[1], 0.0)), math.nan]
        for arc in queries:
            expected = path.sample(arc)
            point = path.point_at(arc)
            got = (point.arc_length_m, point.x_m, point.y_m, point.curvature_1pm, point.speed_mps,
                   point.acceleration_mps2)
            want = tuple(float(expected[k]) for k in ("s", "x", "y", "curvature", "speed", "acceleration"))
            assert [bits(v) for v in got] == [bits(v) for v in want], arc
            assert bits(point.yaw_rad) == bits(wrap_angle(np.asarray(expected["yaw"])))
