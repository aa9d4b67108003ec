"""The plant clips a wheel command to the actuator limits exactly as np.clip does."""

from __future__ import annotations

import math

import numpy as np

from fdwev_sim.plant import clip_to_limit


def test_clip_and_flags_equal_numpy_clip_bit_for_bit() -> None:
    rng = np.random.default_rng(11)
    limit = 0.61
    special = np.array([0.0, -0.0, limit, -limit, math.nextafter(limit, 1.0), 1e300, -1e300, 5e-324])
    for values in [special[i : i + 4] for i in range(5)] + [rng.normal(0.0, 0.6, 4) for _ in range(200)]:
        clipped, flags = np.empty(4), np.empty(4, dtype=bool)
        assert clip_to_limit(values, limit, clipped, flags)
        expected = np.clip(values, -limit, limit)
        assert clipped.tobytes() == expected.tobytes()
        assert flags.tolist() == (expected != values).tolist()


def test_a_zero_limit_keeps_the_sign_of_a_zero_as_numpy_clip_does() -> None:
    values = np.array([-0.0, 0.0, -0.3, 0.3])
    clipped, flags = np.empty(4), np.empty(4, dtype=bool)
    assert clip_to_limit(values, 0.0, clipped, flags)
    assert clipped.tobytes() == np.clip(values, -0.0, 0.0).tobytes()
    assert flags.tolist() == [False, False, True, True]


def test_a_value_that_is_not_finite_is_refused() -> None:
    for bad in (math.nan, math.inf, -math.inf):
        values = np.array([0.1, bad, 0.2, 0.3])
        assert not clip_to_limit(values, 0.6, np.empty(4), np.empty(4, dtype=bool))
