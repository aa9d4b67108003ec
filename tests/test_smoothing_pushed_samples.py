"""pushed_samples: fit samples move off an obstacle the fitted curve cuts, and the refit clears it."""

from __future__ import annotations

import numpy as np

from fdwev_planning.smoothing import SmoothingConfig, fit_samples, pushed_samples, smooth_path


def _centre_gap(path, centre: np.ndarray, radius: float) -> float:
    return float(np.min(np.hypot(path.x_m - centre[0], path.y_m - centre[1])) - radius)


def test_pushing_moves_the_refitted_curve_out_to_the_clearance() -> None:
    config = SmoothingConfig()
    walk = np.c_[np.linspace(0.0, 80.0, 161), np.zeros(161)]
    centre, radius = np.array([[40.0, -2.0]]), np.array([1.5])
    smoothed = smooth_path(walk, config)
    assert _centre_gap(smoothed, centre[0], radius[0]) < 1.0
    for _ in range(6):
        samples = pushed_samples(smoothed, centre, radius, 3.5)
        if samples is None:
            break
        np.testing.assert_allclose(samples[[0, -1]], smoothed.fit_points_m[[0, -1]])  # start, goal fixed
        assert np.all(samples[:, 1] >= smoothed.fit_points_m[:, 1])  # moved away (upwards) only
        smoothed = fit_samples(samples, config)
    assert _centre_gap(smoothed, centre[0], radius[0]) >= 3.0
    np.testing.assert_allclose([smoothed.x_m[-1], smoothed.y_m[-1]], [80.0, 0.0], atol=1e-9)


def test_nothing_to_push_when_the_curve_is_clear_or_there_are_no_obstacles() -> None:
    smoothed = smooth_path(np.c_[np.linspace(0.0, 80.0, 161), np.zeros(161)], SmoothingConfig())
    assert pushed_samples(smoothed, np.array([[40.0, 10.0]]), np.array([1.5]), 3.5) is None
    assert pushed_samples(smoothed, np.zeros((0, 2)), np.zeros(0), 3.5) is None
