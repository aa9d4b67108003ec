"""Fuzzy preview time: monotone in curvature and deviation, bounded, equal to a reference Mamdani."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import skfuzzy as fuzz

from fdwev_control.fuzzy_preview import (
    CURVATURE_TERMS,
    DEVIATION_TERMS,
    PREVIEW_TERMS,
    FuzzyPreview,
    FuzzyPreviewConfig,
)

# Max-min centroid inference is monotone only up to small centroid shifts where two output terms
# trade places; 5 ms is far below anything that matters for a preview time.
MONOTONE_TOLERANCE_S = 0.005


def test_preview_time_falls_as_curvature_rises() -> None:
    fuzzy = FuzzyPreview()
    curvatures = np.linspace(0.0, 0.3, 601)
    for deviation in (0.0, 0.15, 0.3, 0.6, 1.5):
        tp = np.array([fuzzy.preview_time_s(deviation, k) for k in curvatures])
        assert np.all(np.diff(tp) <= MONOTONE_TOLERANCE_S), deviation
        assert tp[0] - tp[-1] > 0.3, "a tight curve must shorten the preview clearly"


def test_preview_time_falls_as_deviation_grows() -> None:
    fuzzy = FuzzyPreview()
    deviations = np.linspace(0.0, 2.0, 401)
    for curvature in (0.0, 0.03, 0.06, 0.1):
        tp = np.array([fuzzy.preview_time_s(d, curvature) for d in deviations])
        assert np.all(np.diff(tp) <= MONOTONE_TOLERANCE_S), curvature


def test_preview_time_stays_within_bounds_and_matches_the_paper_on_tight_curves() -> None:
    fuzzy = FuzzyPreview()
    low, high = fuzzy.bounds_s
    assert low == pytest.approx(0.4, abs=1e-6) and high == pytest.approx(1.3, abs=1e-6)
    rng = np.random.default_rng(7)
    for deviation, curvature in rng.uniform([0.0, 0.0], [5.0, 1.0], size=(500, 2)):
        assert low - 1e-9 <= fuzzy.preview_time_s(deviation, curvature) <= high + 1e-9
    # Short on tight curves (the paper's about 1 s, shortened: see the module docstring), long on
    # a straight with the vehicle on the path.
    assert fuzzy.preview_time_s(0.05, 0.1) == pytest.approx(0.6, abs=0.05)
    assert fuzzy.preview_time_s(0.0, 0.0) == pytest.approx(1.3, abs=1e-6)


def _reference_skfuzzy(config: FuzzyPreviewConfig, deviation: float, curvature: float) -> float:
    """The same Mamdani inference written with scikit-fuzzy's low-level functions."""
    fuzzy = FuzzyPreview(config)
    grid = fuzzy.output_grid_s
    dev_universe = np.linspace(0.0, config.deviation_large_m[3], 20001)
    curv_universe = np.linspace(0.0, config.curvature_tight_1pm[3], 20001)
    mu_dev = [
        fuzz.interp_membership(
            dev_universe, fuzz.trapmf(dev_universe, list(getattr(config, f"deviation_{t}_m"))), deviation
        )
        for t in DEVIATION_TERMS
    ]
    mu_curv = [
        fuzz.interp_membership(
            curv_universe, fuzz.trapmf(curv_universe, list(getattr(config, f"curvature_{t}_1pm"))), curvature
        )
        for t in CURVATURE_TERMS
    ]
    aggregated = np.zeros_like(grid)
    for i, row in enumerate(config.rules):
        for j, term in enumerate(row.split()):
            out = fuzz.trimf(grid, [getattr(config, f"preview_{term}_s")[k] for k in (0, 1, 3)])
            aggregated = np.fmax(aggregated, np.fmin(min(mu_dev[i], mu_curv[j]), out))
    return float(fuzz.defuzz(grid, aggregated, "centroid"))


@pytest.mark.parametrize(
    ("deviation", "curvature"),
    [(0.0, 0.0), (0.12, 0.013), (0.25, 0.04), (0.45, 0.07), (0.9, 0.095), (0.05, 0.2)],
)
def test_numpy_inference_equals_scikit_fuzzy(deviation: float, curvature: float) -> None:
    config = FuzzyPreviewConfig()
    assert FuzzyPreview(config).preview_time_s(deviation, curvature) == pytest.approx(
        _reference_skfuzzy(config, deviation, curvature), abs=2e-3
    )


def test_config_rejects_gaps_bad_shapes_and_unknown_rule_terms() -> None:
    with pytest.raises(ValueError, match="gap"):
        FuzzyPreviewConfig(deviation_medium_m=(0.35, 0.4, 0.4, 0.6))
    with pytest.raises(ValueError, match="a <= b <= c <= d"):
        FuzzyPreviewConfig(preview_short_s=(1.0, 0.8, 1.0, 1.3))
    with pytest.raises(ValueError, match="unknown preview term 'huge'"):
        FuzzyPreviewConfig(
            rules=("huge long medium short", "long medium short short", "medium medium short short")
        )
    with pytest.raises(ValueError, match="need 4 terms"):
        FuzzyPreviewConfig(
            rules=("long medium short", "long medium short short", "medium medium short short")
        )
    with pytest.raises(ValueError, match="must be finite"):
        FuzzyPreview().preview_time_s(float("nan"), 0.0)


def test_rule_table_changes_the_output() -> None:
    base = FuzzyPreviewConfig()
    all_short = dataclasses.replace(base, rules=("short short short short",) * 3)
    assert FuzzyPreview(all_short).preview_time_s(0.0, 0.0) == pytest.approx(0.6, abs=0.01)
    assert len(PREVIEW_TERMS) == 5
