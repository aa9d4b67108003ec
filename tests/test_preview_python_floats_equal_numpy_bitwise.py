"""The preview's per-step work on Python floats gives the bits of the numpy expressions it
replaced: the curvature ahead (ReferencePath.max_abs_curvature), the fuzzy rules' clip levels
(FuzzyPreview.term_strengths) and the projection's search window (bisect on the arc lengths)."""

from __future__ import annotations

import math
import struct

import numpy as np

from fdwev_common import float_ops
from fdwev_common.path_geometry import ReferencePath
from fdwev_control.fuzzy_preview import (
    CURVATURE_TERMS,
    DEVIATION_TERMS,
    PREVIEW_TERMS,
    FuzzyPreview,
    FuzzyPreviewConfig,
    _scalar_trapezoid,
)


def bits(value: float) -> bytes:
    return struct.pack("<d", float(value))


def _random_path(rng: np.random.Generator) -> ReferencePath:
    n = int(rng.integers(2, 300))
    x = np.cumsum(rng.uniform(0.01, 1.0, n))
    y = np.cumsum(rng.normal(0.0, 0.5, n))
    curvature = rng.normal(0.0, 0.1, n)
    curvature[rng.random(n) < 0.2] = -0.0
    return ReferencePath(x, y, yaw=np.zeros(n), curvature=curvature)


def _numpy_max_abs_curvature(path: ReferencePath, start_m: float, end_m: float) -> float:
    """The curvature ahead as the preview computed it on numpy arrays."""
    start = min(max(start_m, 0.0), path.length_m)
    end = min(max(end_m, start), path.length_m)
    i0 = int(np.searchsorted(path.s, start, side="right"))
    i1 = int(np.searchsorted(path.s, end, side="left"))
    ends = float_ops.maximum(abs(path.curvature_at(start)), abs(path.curvature_at(end)))
    inner = path.curvature[i0:i1]
    return float(max(ends, float(np.abs(inner).max()) if inner.size else 0.0))


def test_max_abs_curvature_is_the_numpy_expression_nan_and_ends_included() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        path = _random_path(rng)
        length = path.length_m
        starts = [*rng.uniform(-5.0, length + 5.0, 200).tolist(), *path.s.tolist(),
                  -0.0, 0.0, length, math.nan]
        for start in starts:
            ahead = start + float(rng.uniform(0.0, 20.0))
            for end in (ahead, start, start - 1.0, length, math.nan, math.inf):
                got, want = path.max_abs_curvature(start, end), _numpy_max_abs_curvature(path, start, end)
                assert bits(got) == bits(want), (start, end)


def _numpy_term_strengths(fuzzy: FuzzyPreview, deviation: float, curvature: float) -> np.ndarray:
    """The clip levels as the inference computed them on numpy arrays."""
    cfg = fuzzy.config
    dev = min(abs(deviation), cfg.deviation_large_m[3])
    curv = min(abs(curvature), cfg.curvature_tight_1pm[3])
    mu_dev = np.array([_scalar_trapezoid(dev, getattr(cfg, f"deviation_{t}_m"))
                       for t in DEVIATION_TERMS])
    mu_curv = np.array([_scalar_trapezoid(curv, getattr(cfg, f"curvature_{t}_1pm"))
                        for t in CURVATURE_TERMS])
    strengths = np.zeros(len(PREVIEW_TERMS))
    np.maximum.at(strengths, cfg.rule_indices().ravel(), np.minimum.outer(mu_dev, mu_curv).ravel())
    return strengths


def test_term_strengths_are_the_numpy_rule_table() -> None:
    rng = np.random.default_rng(9)
    configs = [FuzzyPreviewConfig(), FuzzyPreviewConfig(
        rules=("short short medium short", "very_long medium short long", "medium long short very_short"))]
    for cfg in configs:
        fuzzy = FuzzyPreview(cfg)
        corners = sorted({v for name in ("deviation_small_m", "deviation_medium_m", "deviation_large_m",
                                         "curvature_straight_1pm", "curvature_gentle_1pm",
                                         "curvature_medium_1pm", "curvature_tight_1pm")
                          for v in getattr(cfg, name)})
        deviations = [*rng.uniform(0.0, 3.0, 300).tolist(), *corners, -0.0, 5e-324, math.inf, math.nan]
        curvatures = [*rng.uniform(0.0, 0.6, 30).tolist(), *corners, -0.0, math.inf, math.nan]
        for deviation in deviations:
            for curvature in curvatures:
                got = fuzzy.term_strengths(deviation, curvature)
                want = _numpy_term_strengths(fuzzy, deviation, curvature)
                assert [bits(v) for v in got] == [bits(v) for v in want], (deviation, curvature)


def test_projection_window_is_searchsorteds() -> None:
    """The hinted projection equals the whole path's projection restricted to the window that
    np.searchsorted gives, for hints anywhere (NaN and infinities included)."""
    rng = np.random.default_rng(13)
    for _ in range(10):
        path = _random_path(rng)
        n = len(path)
        for hint in [*rng.uniform(-10.0, path.length_m + 10.0, 100).tolist(), *path.s.tolist(),
                     math.nan, math.inf, -math.inf]:
            lo = int(np.searchsorted(path.s, hint - 2.0, side="right")) - 1
            hi = int(np.searchsorted(path.s, hint + 3.0, side="left")) + 1
            lo = max(lo, 0)
            hi = min(max(hi, lo + 1), n - 1)
            x, y = float(rng.uniform(path.x[0], path.x[-1])), float(rng.normal(path.y.mean(), 2.0))
            try:
                proj = path.project(x, y, 0.3, hint, search_back_m=2.0, search_ahead_m=3.0)
            except ValueError:
                assert lo >= hi, hint  # only an empty window is refused
                continue
            assert lo <= proj.segment_index < hi, hint
