"""Fuzzy preview time (paper, section 4): Mamdani inference of T_p from deviation and curvature.

The paper's driver model chooses a preview time T_p with a fuzzy controller from "the various
deviations and curvature inputs" and reports T_p of mostly about 1 s on the tight curves at
50 km/h (section 5, Fig. 8a); it gives neither membership functions nor rules. This module is
our design of them. The preview distance is then ``L_eff = T_p * V_ref``
(:mod:`fdwev_control.preview`).

Design
------
Inputs (both absolute values, so the controller is symmetric left/right):

* ``|lateral deviation|`` [m], terms *small* / *medium* / *large*. 0.2 m is the paper's
  LocalOffsetLimit (section 4.1), where CC stops integrating; *small* ends there and *large*
  starts at 0.6 m, about the paper's worst CC deviation at 50 km/h.
* ``|curvature ahead|`` [1/m] (the largest path curvature over a short window ahead of the
  vehicle), terms *straight* / *gentle* / *medium* / *tight*. The paper's park has curvature near
  0.1 1/m; *tight* is full from 0.07 1/m (R = 14 m) and *straight* ends at 0.015 1/m (R = 67 m).
  The CC law's steady-state offset on a bend grows with L_eff^2 (G_out < 1 asks for only part of
  the chord curvature), which is why T_p is already short on medium curves.

Output ``T_p`` [s], five triangular terms *very_short* (peak 0.4 s) ... *very_long* (peak 1.3 s).
Centroid defuzzification of a Mamdani output lies between the centroids of the outermost terms,
so with these defaults T_p is always within [0.4, 1.3] s: about 0.6 s on tight curves, down to
0.4 s when a tight curve meets a large deviation, up to 1.3 s on a straight with the vehicle on
the path (a longer preview smooths the steering where nothing needs to happen).

Why shorter than the paper's "mostly about 1 s" on tight curves: with the CC law
(kappa = 2 y_L2 / L_eff^2) the preview asks for the chord's curvature, so the vehicle cuts each
bend by roughly L_eff^2 * |delta kappa| / 8, so on the park's bends longer terms left the CC
further off the path than these do (the deviation with these defaults: ``docs/RESULTS.md``; the
earlier term sets: docs/PAPER_MAP.md, deviation 8). The speed plan slows the vehicle for the
bends, so the preview distance there comes close to the floor of
:class:`fdwev_control.preview.PreviewConfig`.

Rules (rows: deviation term; columns: curvature term, straight -> tight)::

    small    very_long  long    medium  short
    medium   long       medium  short   short
    large    medium     medium  short   very_short

T_p falls monotonically as curvature rises (the preview must not cut a tight corner: with the
CC law kappa = 2 y_L2 / L_eff^2 a long preview across a bend asks for the chord's curvature, not
the bend's) and as the deviation grows (a shorter preview returns the vehicle to the path more
firmly). Speed is not an input: its effect enters through ``L_eff = T_p * V_ref`` and the
distance floor of :class:`fdwev_control.preview.PreviewConfig`.

Inference: AND = min, implication = min (clipping), aggregation = max, centroid over a uniform
grid of the output universe (``output_resolution_s``).

Implementation choice (``scripts/bench_fuzzy`` prints the timings and the agreement): the
same inference written with scikit-fuzzy's low-level functions (``trapmf``, ``interp_membership``,
``defuzz``) gives the same preview time but is much slower, beyond the preview node's 0.2 ms
budget at the tail, because it rebuilds every membership array per call; scikit-fuzzy's
``ControlSystemSimulation`` cannot run here (it needs networkx, not installed). The numpy version
is short enough to read in one screen, so it is the one used; scikit-fuzzy remains the reference
the tests and the benchmark check the numbers against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from fdwev_common.param_schema import check_config, tunable

Trapezoid = tuple[float, float, float, float]

#: Names of the terms, in the order of the rule table's rows / columns.
DEVIATION_TERMS = ("small", "medium", "large")
CURVATURE_TERMS = ("straight", "gentle", "medium", "tight")
PREVIEW_TERMS = ("very_short", "short", "medium", "long", "very_long")


@dataclass(frozen=True)
class FuzzyPreviewConfig:
    """Membership functions, rule table and resolution of the fuzzy preview.

    Every membership function is a trapezoid ``(a, b, c, d)``: 0 below a, rising to 1 at b, 1 up
    to c, falling to 0 at d; a triangle has b == c. Inputs are clipped to [0, last term's d], so
    the last input term is a right shoulder (c == d) and the first a left shoulder (a == b == 0).
    """

    deviation_small_m: Trapezoid = tunable(
        (0.0, 0.0, 0.1, 0.3), "|lateral deviation| term 'small', trapezoid a,b,c,d", "m", min=0.0, max=10.0
    )
    deviation_medium_m: Trapezoid = tunable(
        (0.1, 0.3, 0.3, 0.6), "|lateral deviation| term 'medium', trapezoid a,b,c,d", "m", min=0.0, max=10.0
    )
    deviation_large_m: Trapezoid = tunable(
        (0.3, 0.6, 2.0, 2.0), "|lateral deviation| term 'large' (right shoulder), a,b,c,d", "m",
        min=0.0, max=10.0,
    )
    curvature_straight_1pm: Trapezoid = tunable(
        (0.0, 0.0, 0.005, 0.015), "|curvature ahead| term 'straight', trapezoid a,b,c,d", "1/m",
        min=0.0, max=2.0,
    )
    curvature_gentle_1pm: Trapezoid = tunable(
        (0.005, 0.02, 0.02, 0.04), "|curvature ahead| term 'gentle', trapezoid a,b,c,d", "1/m",
        min=0.0, max=2.0,
    )
    curvature_medium_1pm: Trapezoid = tunable(
        (0.02, 0.04, 0.04, 0.07), "|curvature ahead| term 'medium', trapezoid a,b,c,d", "1/m",
        min=0.0, max=2.0,
    )
    curvature_tight_1pm: Trapezoid = tunable(
        (0.04, 0.07, 0.5, 0.5), "|curvature ahead| term 'tight' (right shoulder), a,b,c,d", "1/m",
        min=0.0, max=2.0,
    )
    preview_very_short_s: Trapezoid = tunable(
        (0.2, 0.4, 0.4, 0.6), "preview time term 'very_short', trapezoid a,b,c,d", "s", min=0.0, max=10.0
    )
    preview_short_s: Trapezoid = tunable(
        (0.4, 0.6, 0.6, 0.8), "preview time term 'short', trapezoid a,b,c,d", "s", min=0.0, max=10.0
    )
    preview_medium_s: Trapezoid = tunable(
        (0.7, 0.9, 0.9, 1.1), "preview time term 'medium', trapezoid a,b,c,d", "s", min=0.0, max=10.0
    )
    preview_long_s: Trapezoid = tunable(
        (0.9, 1.1, 1.1, 1.3), "preview time term 'long', trapezoid a,b,c,d", "s", min=0.0, max=10.0
    )
    preview_very_long_s: Trapezoid = tunable(
        (1.1, 1.3, 1.3, 1.5), "preview time term 'very_long', trapezoid a,b,c,d", "s", min=0.0, max=10.0
    )
    rules: tuple[str, ...] = tunable(
        ("very_long long medium short", "long medium short short", "medium medium short very_short"),
        "rule table: one row per deviation term (small, medium, large), each naming the preview term "
        "for curvature straight, gentle, medium, tight, separated by spaces",
    )
    output_resolution_s: float = tunable(
        0.005, "grid step of the preview-time universe for the centroid", "s", min=1e-4, max=0.1
    )

    def __post_init__(self) -> None:
        check_config(self)
        for f in fields(self):
            if f.name.startswith(("deviation_", "curvature_", "preview_")):
                _check_trapezoid(f.name, getattr(self, f.name))
        for name, terms in (("deviation", DEVIATION_TERMS), ("curvature", CURVATURE_TERMS)):
            mfs = [getattr(self, f"{name}_{t}_{'m' if name == 'deviation' else '1pm'}") for t in terms]
            if mfs[0][0] != 0.0 or mfs[0][1] != 0.0:
                raise ValueError(f"{name}_{terms[0]}: must be a left shoulder starting at 0 (a == b == 0)")
            if mfs[-1][2] != mfs[-1][3]:
                raise ValueError(f"{name}_{terms[-1]}: must be a right shoulder (c == d)")
            grid = np.linspace(0.0, mfs[-1][3], 2001)
            cover = np.max([trapezoid_membership(grid, mf) for mf in mfs], axis=0)
            if np.any(cover <= 0.0):
                gap = float(grid[np.argmax(cover <= 0.0)])
                raise ValueError(f"{name} terms leave a gap at {gap:g}: no term is active there")
        if len(self.rules) != len(DEVIATION_TERMS):
            raise ValueError(
                f"rules: need {len(DEVIATION_TERMS)} rows {DEVIATION_TERMS}, got {len(self.rules)}"
            )
        for row, text in zip(DEVIATION_TERMS, self.rules, strict=True):
            words = text.split()
            if len(words) != len(CURVATURE_TERMS):
                raise ValueError(
                    f"rules row '{row}': need {len(CURVATURE_TERMS)} terms {CURVATURE_TERMS}, got {text!r}"
                )
            unknown = [w for w in words if w not in PREVIEW_TERMS]
            if unknown:
                raise ValueError(
                    f"rules row '{row}': unknown preview term {unknown[0]!r}, use {PREVIEW_TERMS}"
                )

    def rule_indices(self) -> np.ndarray:
        """The rule table as indices into PREVIEW_TERMS, shape (deviation terms, curvature terms)."""
        return np.array([[PREVIEW_TERMS.index(w) for w in row.split()] for row in self.rules])


def _check_trapezoid(name: str, mf: Trapezoid) -> None:
    """Shape of one membership function (finiteness and range: the field's declaration)."""
    if len(mf) != 4:
        raise ValueError(f"{name}: a membership function needs 4 numbers (a, b, c, d), got {mf}")
    a, b, c, d = mf
    if not (a <= b <= c <= d) or a == d:
        raise ValueError(f"{name}: need a <= b <= c <= d and a < d, got {tuple(mf)}")



def trapezoid_membership(x: float | np.ndarray, mf: Trapezoid) -> np.ndarray:
    """Membership of x in the trapezoid (a, b, c, d); shoulders (a == b or c == d) are exact."""
    a, b, c, d = mf
    x = np.asarray(x, dtype=float)
    rising = np.ones_like(x) if b <= a else (x - a) / (b - a)
    falling = np.ones_like(x) if d <= c else (d - x) / (d - c)
    mu = np.clip(np.minimum(rising, falling), 0.0, 1.0)
    # Shoulders: full membership on the flat side even at the breakpoint itself.
    return np.where((x >= b) & (x <= c), 1.0, mu)


class FuzzyPreview:
    """Mamdani inference of the preview time T_p (numpy; see the module docstring)."""

    def __init__(self, config: FuzzyPreviewConfig | None = None) -> None:
        self.config = config or FuzzyPreviewConfig()
        cfg = self.config
        self._deviation_mfs = [getattr(cfg, f"deviation_{t}_m") for t in DEVIATION_TERMS]
        self._curvature_mfs = [getattr(cfg, f"curvature_{t}_1pm") for t in CURVATURE_TERMS]
        output_mfs = [getattr(cfg, f"preview_{t}_s") for t in PREVIEW_TERMS]
        self._deviation_max = self._deviation_mfs[-1][3]
        self._curvature_max = self._curvature_mfs[-1][3]
        lo = min(mf[0] for mf in output_mfs)
        hi = max(mf[3] for mf in output_mfs)
        n = math.ceil((hi - lo) / cfg.output_resolution_s) + 1
        self.output_grid_s = np.linspace(lo, hi, n)
        #: Membership of every grid point in every output term, shape (terms, grid).
        self._output_membership = np.stack(
            [trapezoid_membership(self.output_grid_s, mf) for mf in output_mfs]
        )
        #: (deviation term, curvature term, output term) of every rule.
        self._rules = [(i, j, int(term)) for (i, j), term in np.ndenumerate(cfg.rule_indices())]
        self._n_terms = len(PREVIEW_TERMS)

    @property
    def bounds_s(self) -> tuple[float, float]:
        """Smallest and largest T_p the inference can return: the centroids of the output terms."""
        grid, mu = self.output_grid_s, self._output_membership
        centroids = (mu * grid).sum(axis=1) / mu.sum(axis=1)
        return float(centroids.min()), float(centroids.max())

    def term_strengths(self, abs_deviation_m: float, abs_curvature_1pm: float) -> list[float]:
        """The clip level of every output term: the largest firing strength (AND = min) of the
        rules that name it, 0 for a term no rule fires; in the order of PREVIEW_TERMS."""
        mu_dev, mu_curv = self._input_memberships(abs_deviation_m, abs_curvature_1pm)
        strengths = [0.0] * self._n_terms
        # Python floats: the memberships are finite and never -0.0, so min and max are numpy's.
        for i, j, term in self._rules:
            strength = min(mu_dev[i], mu_curv[j])
            if strength > strengths[term]:
                strengths[term] = strength
        return strengths

    def _input_memberships(
        self, abs_deviation_m: float, abs_curvature_1pm: float
    ) -> tuple[list[float], list[float]]:
        """Membership of the (clipped) inputs in every deviation and curvature term."""
        dev = min(abs(abs_deviation_m), self._deviation_max)
        curv = min(abs(abs_curvature_1pm), self._curvature_max)
        return ([_scalar_trapezoid(dev, mf) for mf in self._deviation_mfs],
                [_scalar_trapezoid(curv, mf) for mf in self._curvature_mfs])

    def preview_time_s(self, abs_deviation_m: float, abs_curvature_1pm: float) -> float:
        """T_p for one sample: clip-and-max aggregation, centroid defuzzification."""
        if not (math.isfinite(abs_deviation_m) and math.isfinite(abs_curvature_1pm)):
            raise ValueError(
                f"fuzzy preview inputs must be finite, got deviation {abs_deviation_m}, "
                f"curvature {abs_curvature_1pm}"
            )
        clip_levels = np.array(self.term_strengths(abs_deviation_m, abs_curvature_1pm))
        aggregated = np.maximum.reduce(np.minimum(self._output_membership, clip_levels[:, None]), axis=0)
        area = aggregated.sum()
        # The config guarantees every input activates some rule, so area > 0.
        return float(aggregated.dot(self.output_grid_s) / area)


def _scalar_trapezoid(x: float, mf: Trapezoid) -> float:
    """trapezoid_membership for one float, without array overhead (the inputs' hot path)."""
    a, b, c, d = mf
    if b <= x <= c:
        return 1.0
    if a < x < b:
        return (x - a) / (b - a)
    if c < x < d:
        return (d - x) / (d - c)
    return 0.0
