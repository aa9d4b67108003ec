"""Constrained path optimiser after the paper's smoothing (this project's addition, not the paper's).

The paper's APF walk -> cubic spline -> piecewise quintic (section 5) keeps every ripple of the
potential field. The ``corridor_qp`` stage, modelled on Autoware's elastic-band path smoother
(a QP over the points' lateral offsets from the input path, inside per-point bounds), smooths
that path inside a clearance corridor:

1. The input path is sampled every ``point_spacing_m`` of arc length: points p_i, unit left
   normals n_i, curvature kappa_r,i (the points' own, their second difference along n_i, so the
   discrete model of step 3 is exact at d = 0 and a zigzag of the points cannot grow from
   round to round). The unknowns are the lateral offsets d_i; the new points are
   q_i = p_i + d_i n_i.
2. Corridor: for every point, the offsets whose pose (q_i, the input's heading) keeps the body
   rectangle ``required_footprint_clearance_m`` from every obstacle circle, the mass centre the
   vehicle circle radius from every obstacle surface (the paper's circle model) and the body
   inside the park, each plus ``corridor_margin_m``; evaluated on an offset grid, edges found by
   linear interpolation, and the feasible interval holding (or nearest to) d = 0 kept.
3. Curvature linearised about the input (Frenet offset curve, small d):
   kappa_i ~= kappa_r,i + kappa_r,i^2 d_i + (d_{i+1} - 2 d_i + d_{i-1}) / h^2.
   The objective (this project's, not the paper's) is
       J = sum h kappa_i^2 + lambda sum h log(1 + kappa_i^2 / eps^2)
           + w_rate sum h ((kappa_{i+1} - kappa_i) / h)^2 + w_d sum h d_i^2.
   The log term is the sparse one: quadratic below the curvature scale eps, only logarithmic
   above it, so a bend costs little more for being sharper and a straight stretch is cheapest
   at kappa = 0. The path is straight where the corridor allows and bends concentrate where
   obstacles ask, the rate term keeping them clothoid-like. (Squared curvature alone spreads a
   bend into a long arc; the integral of |kappa| is a bend's total turning, the same however
   it is spread, so neither prefers straight stretches.) Each round majorises the log term at
   the linearisation point, log(1 + u / eps^2) <= log(1 + u0 / eps^2) + (u - u0) / (eps^2 + u0)
   with u = kappa^2, so the rounds are a majorise-minimise descent of J and each is a QP with
   the weight 1 + lambda / (eps^2 + kappa_r,i^2) on kappa_i^2. The term is off by default
   (lambda = 0): its short bends excite the CC tracker more than long arcs do;
   ``scripts/bench_planner`` measures the path with it too. The QP minimises J subject to
   the corridor, |d_i| <= max_offset_radius_fraction / |kappa_r,i| (a trust region: the
   linearisation needs d small against the radius), |kappa_i| <= (1 - curvature_margin) /
   R_min, d_0 = 0, d_1 = h tan(psi_0 - psi_r,0), d_2 = 2 d_1 (the start pose: the car's position
   and heading psi_0, which the paper's quintic only approximates, if within
   ``max_start_heading_correction_rad`` of it, else the input's; the input's start curvature; if
   the QP fails at the car's heading, it is solved again at the input's)
   and d_N = 0 (the goal position; the paper's path leaves the goal heading free too). Solved
   with OSQP.
4. A quintic spline through the q_i with the car's start heading, the input's start curvature and natural
   conditions at the goal (third and fourth derivative zero). Steps 1-4 repeat ``iterations``
   times, each linearised about the last result (sequential QP; between rounds the spline's
   heading and curvature at the q_i are enough); the last round's spline is resampled at uniform
   arc length (:func:`fdwev_planning.smoothing.resample_curve`).
5. The result is checked exactly (:func:`fdwev_planning.clearance.path_clearance`, |kappa| <=
   1/R_min); a failed solve or check returns the reason, and the planner keeps the paper's path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import osqp
from scipy import sparse
from scipy.interpolate import make_interp_spline

from fdwev_common.param_schema import check_config, tunable
from fdwev_common.path_geometry import ReferencePath
from fdwev_planning.clearance import ClearanceReport, ClearanceRequirement
from fdwev_planning.smoothing import resample_curve

_ACCEPTED_STATUSES = ("solved",)


@dataclass(frozen=True)
class CorridorQpConfig:
    """Tunables of the corridor QP; the planner node declares them as ``corridor_qp.<field>``
    (``fdwev_planning.smoothing.CORRIDOR_QP``, the value of ``smoothing.optimizer`` that selects it)."""

    point_spacing_m: float = tunable(
        2.0, "arc-length spacing of the optimised points", "m", min=0.1, max=20.0
    )
    # The sparse term (0: off): straight where the corridor allows, bends where obstacles ask;
    # it needs more rounds (each a majorise-minimise step) and a larger rate weight.
    sparse_curvature_weight_1pm2: float = tunable(
        0.0, "weight of the sparse curvature term lambda (step 3 of the module docstring)", "1/m^2",
        min=0.0, max=1e3,
    )
    sparse_curvature_scale_1pm: float = tunable(
        0.002, "curvature scale epsilon of the sparse term: below it the term is quadratic, above "
        "it only logarithmic", "1/m", min=1e-6, max=1.0,
    )
    curvature_rate_weight_m2: float = tunable(
        25.0, "weight of the squared curvature rate relative to the squared curvature", "m^2",
        min=0.0, max=1e6,
    )
    offset_weight_1pm4: float = tunable(
        1e-6, "weight of the squared lateral offset relative to the squared curvature", "1/m^4",
        min=0.0, max=1e3,
    )
    max_offset_m: float = tunable(
        3.0, "largest lateral offset from the paper's path", "m", min=0.01, max=50.0
    )
    # The trust region of the linearised curvature.
    max_offset_radius_fraction: float = tunable(
        0.3, "largest lateral offset as a fraction of the local radius of curvature", min=0.01, max=0.9
    )
    corridor_resolution_m: float = tunable(
        0.25, "step of the offset grid the corridor is evaluated on", "m", min=0.005, max=5.0
    )
    # Covers the heading change and the sampling between points.
    corridor_margin_m: float = tunable(
        0.2, "added to every clearance the corridor keeps", "m", min=0.0, max=10.0
    )
    # The APF walk leaves the start towards the goal, not along the car. Up to this turn the first
    # two offsets (h tan, 2 h tan) stay below one point spacing, small for the linearised curvature.
    max_start_heading_correction_rad: float = tunable(
        0.35, "the path starts at the car's heading if the paper's path starts within this of it and "
        "the corridor takes it (else at the paper's)", "rad", min=0.0, max=1.0,
    )
    # A start turned onto the car's heading is kept unless its planned time (the speed profile's)
    # exceeds the paper's start heading's by more than this share (planner.plan_path).
    start_alignment_max_time_increase: float = tunable(
        0.2, "largest share of planned time a path may add by leaving the start at the car's heading",
        min=0.0, max=100.0,
    )
    curvature_margin: float = tunable(
        0.1, "the QP keeps |kappa| <= (1 - margin) / R_min", min=0.0, max=0.99
    )
    iterations: int = tunable(2, "sequential QP rounds, each linearised about the last result", min=1, max=20)
    solver_eps: float = tunable(1e-4, "OSQP absolute and relative tolerance", min=1e-10, max=1e-2)
    solver_max_iterations: int = tunable(20000, "OSQP iteration bound", min=1, max=1_000_000)

    def __post_init__(self) -> None:
        check_config(self)


@dataclass(frozen=True)
class OptimizedPath:
    """The optimiser's outcome: the path (None if it failed) and why it failed ('' if it did not)."""

    path: ReferencePath | None
    clearance: ClearanceReport | None
    reason: str
    iterations: int
    #: Largest |d_i| of the last round [m].
    max_offset_m: float = math.nan


@dataclass(frozen=True)
class _Samples:
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    curvature: np.ndarray


def _sample(
    s: np.ndarray, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, kappa: np.ndarray, spacing_m: float
) -> tuple[_Samples, float]:
    count = max(math.ceil(s[-1] / spacing_m), 4)
    at = np.linspace(0.0, s[-1], count + 1)
    samples = _Samples(
        np.interp(at, s, x), np.interp(at, s, y), np.interp(at, s, yaw), np.interp(at, s, kappa)
    )
    return samples, float(at[1] - at[0])


def corridor_bounds(
    samples: _Samples, requirement: ClearanceRequirement, config: CorridorQpConfig
) -> tuple[np.ndarray, np.ndarray] | str:
    """Per point, the lateral offset interval of step 2 of the module docstring, or why none."""
    grid = np.arange(
        -config.max_offset_m,
        config.max_offset_m + 0.5 * config.corridor_resolution_m,
        config.corridor_resolution_m,
    )
    normal_x, normal_y = -np.sin(samples.yaw), np.cos(samples.yaw)
    x = samples.x[:, None] + grid[None, :] * normal_x[:, None]
    y = samples.y[:, None] + grid[None, :] * normal_y[:, None]
    yaw = np.broadcast_to(samples.yaw[:, None], x.shape)
    slack = (
        requirement.margin_m(x.ravel(), y.ravel(), yaw.ravel()).reshape(x.shape) - config.corridor_margin_m
    )
    free = slack >= 0.0
    if not free.any(axis=1).all():
        i = int(np.flatnonzero(~free.any(axis=1))[0])
        return f"no offset within {config.max_offset_m:g} m keeps the clearance at point {i}"
    index = np.arange(len(grid))
    zero = int(np.argmin(np.abs(grid)))
    # Per point the free offset nearest to 0, then the run of free offsets around it.
    nearest = np.argmin(np.where(free, np.abs(index - zero), len(grid)), axis=1)
    rows = np.arange(len(free))
    blocked_below = ~free & (index[None, :] < nearest[:, None])
    blocked_above = ~free & (index[None, :] > nearest[:, None])
    first = np.where(blocked_below.any(axis=1), len(grid) - np.argmax(blocked_below[:, ::-1], axis=1), 0)
    last = np.where(blocked_above.any(axis=1), np.argmax(blocked_above, axis=1) - 1, len(grid) - 1)
    # Edges between grid points where the slack crosses zero (linear interpolation).
    step = config.corridor_resolution_m
    below = np.maximum(first - 1, 0)
    above = np.minimum(last + 1, len(grid) - 1)
    inner_lower, inner_upper = first > 0, last < len(grid) - 1
    drop_lower = np.where(inner_lower, slack[rows, first] - slack[rows, below], 1.0)
    drop_upper = np.where(inner_upper, slack[rows, last] - slack[rows, above], 1.0)
    lower = grid[first] - np.where(inner_lower, step * slack[rows, first] / drop_lower, 0.0)
    upper = grid[last] + np.where(inner_upper, step * slack[rows, last] / drop_upper, 0.0)
    return lower, upper


def _curvature_map(kappa_r: np.ndarray, h: float) -> np.ndarray:
    """A of kappa ~= kappa_r + A d at the interior points (step 3 of the module docstring)."""
    m = len(kappa_r)
    rows = np.arange(m)
    a = np.zeros((m, m + 2))
    a[rows, rows] = a[rows, rows + 2] = 1.0 / h**2
    a[rows, rows + 1] = -2.0 / h**2 + kappa_r**2
    return a


def _solve_offsets(
    samples: _Samples,
    h: float,
    lower: np.ndarray,
    upper: np.ndarray,
    kappa_max: float,
    start_slope: float,
    config: CorridorQpConfig,
) -> np.ndarray | str:
    n = len(samples.x)
    # The points' own curvature (step 1 of the module docstring).
    normal_x, normal_y = -np.sin(samples.yaw[1:-1]), np.cos(samples.yaw[1:-1])
    kappa_r = (np.diff(samples.x, 2) * normal_x + np.diff(samples.y, 2) * normal_y) / h**2
    a_kappa = _curvature_map(kappa_r, h)
    m = n - 2
    # Dense: the matrices are small, and scipy's sparse algebra costs more than the solve.
    rate = np.diff(np.identity(m), axis=0) / h
    # Objective h |kappa|^2 + w_rate h |D kappa|^2 + w_d h |d|^2 with kappa = kappa_r + A d, the
    # sparse term majorised at the linearisation point (step 3 of the module docstring).
    sparse_weight = config.sparse_curvature_weight_1pm2 / (config.sparse_curvature_scale_1pm**2 + kappa_r**2)
    weight = h * (np.diag(1.0 + sparse_weight) + config.curvature_rate_weight_m2 * (rate.T @ rate))
    p = a_kappa.T @ weight @ a_kappa + config.offset_weight_1pm4 * h * np.identity(n)
    q = a_kappa.T @ (weight @ kappa_r)
    # Trust region: the linearisation holds for offsets small against the radius of curvature.
    reach = config.max_offset_radius_fraction / np.maximum(np.abs(samples.curvature), 1e-9)
    lower, upper = np.maximum(lower, -reach), np.minimum(upper, reach)
    # The start: d_0 = 0, d_1 = h slope, d_2 = 2 h slope (the car's heading, the input's
    # curvature); the goal position stays the input's.
    if not (lower[1] <= h * start_slope <= upper[1] and lower[2] <= 2.0 * h * start_slope <= upper[2]):
        return "the corridor excludes the start pose"
    fixed = np.array([0.0, h * start_slope, 2.0 * h * start_slope])
    lower[:3], upper[:3] = fixed, fixed
    lower[-1] = upper[-1] = 0.0
    if np.any(lower > upper):
        return "the corridor excludes the goal"
    kappa_lower, kappa_upper = -kappa_max - kappa_r, kappa_max - kappa_r
    constraints = sparse.csc_matrix(np.vstack([np.identity(n), a_kappa]))
    solver = osqp.OSQP(algebra="builtin")  # the default probes absent backends per call
    solver.setup(
        sparse.csc_matrix(np.triu(2.0 * p)),
        2.0 * q,
        constraints,
        np.concatenate([lower, kappa_lower]),
        np.concatenate([upper, kappa_upper]),
        eps_abs=config.solver_eps,
        eps_rel=config.solver_eps,
        max_iter=config.solver_max_iterations,
        polish=True,
        verbose=False,
    )
    result = solver.solve(raise_error=False)
    status = str(result.info.status)
    if status not in _ACCEPTED_STATUSES or result.x is None or not np.all(np.isfinite(result.x)):
        return f"OSQP: {status}"
    return np.clip(np.asarray(result.x, dtype=float), lower, upper)


def _spline_path(
    samples: _Samples, offsets: np.ndarray, start_yaw: float, step_m: float | None
) -> tuple[np.ndarray, ...]:
    """Step 4: the quintic spline through the q_i, resampled at ``step_m`` (None: at the q_i).

    Returns x, y, yaw, curvature and arc length (at the q_i: their chord lengths, enough for
    the next round's sampling).
    """
    points = np.column_stack(
        [samples.x - offsets * np.sin(samples.yaw), samples.y + offsets * np.cos(samples.yaw)]
    )
    chord = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))))
    tangent = np.array([math.cos(start_yaw), math.sin(start_yaw)])
    normal = np.array([-tangent[1], tangent[0]])
    start = [(1, tangent), (2, samples.curvature[0] * normal)]
    goal = [(3, np.zeros(2)), (4, np.zeros(2))]  # the quintic's natural end: heading and curvature free
    spline = make_interp_spline(chord, points, k=5, bc_type=(start, goal))
    if step_m is not None:
        return resample_curve(lambda sigma, k: spline(sigma, nu=k), float(chord[-1]), step_m)
    first, second = spline(chord, nu=1), spline(chord, nu=2)
    yaw = np.unwrap(np.arctan2(first[:, 1], first[:, 0]))
    speed = np.hypot(first[:, 0], first[:, 1])
    curvature = (first[:, 0] * second[:, 1] - first[:, 1] * second[:, 0]) / np.maximum(speed**3, 1e-12)
    return points[:, 0], points[:, 1], yaw, curvature, chord


def optimize_path(
    path: ReferencePath,
    requirement: ClearanceRequirement,
    output_step_m: float,
    config: CorridorQpConfig,
    start_yaw_rad: float | None = None,
) -> OptimizedPath:
    """The corridor QP of the module docstring on ``path`` (x, y, yaw, curvature, s).

    ``start_yaw_rad`` is the car's heading at the start (None: the input path's); it is kept only
    within ``max_start_heading_correction_rad`` of the input's start heading, and only if the QP
    is solved with it (else the input's start heading is kept).
    """
    correction = 0.0 if start_yaw_rad is None else math.remainder(start_yaw_rad - path.yaw[0], 2.0 * math.pi)
    if abs(correction) > config.max_start_heading_correction_rad:
        correction = 0.0  # a real turn at the start, beyond what an offset of the input can make
    result = _optimize_from(path, requirement, output_step_m, config, float(path.yaw[0]) + correction)
    if result.path is None and correction != 0.0:
        # The car's heading asks for more than the corridor gives: the input's start heading.
        return _optimize_from(path, requirement, output_step_m, config, float(path.yaw[0]))
    return result


def _optimize_from(
    path: ReferencePath,
    requirement: ClearanceRequirement,
    output_step_m: float,
    config: CorridorQpConfig,
    start_yaw: float,
) -> OptimizedPath:
    """Steps 1-5 of the module docstring, the path leaving the start at ``start_yaw``."""
    x, y, yaw, kappa, s = path.x, path.y, path.yaw, path.curvature, path.s
    kappa_max = (1.0 - config.curvature_margin) / requirement.min_turn_radius_m
    largest = math.nan
    for iteration in range(1, config.iterations + 1):
        samples, h = _sample(s, x, y, yaw, kappa, config.point_spacing_m)
        corridor = corridor_bounds(samples, requirement, config)
        if isinstance(corridor, str):
            return OptimizedPath(None, None, f"round {iteration}: {corridor}", iteration)
        slope = math.tan(start_yaw - samples.yaw[0])
        offsets = _solve_offsets(samples, h, *corridor, kappa_max, slope, config)
        if isinstance(offsets, str):
            return OptimizedPath(None, None, f"round {iteration}: {offsets}", iteration)
        largest = float(np.max(np.abs(offsets)))
        last = iteration == config.iterations
        x, y, yaw, kappa, s = _spline_path(samples, offsets, start_yaw, output_step_m if last else None)
    result = ReferencePath(x, y, yaw, kappa)
    clearance, violation = requirement.check(result)
    if violation:
        return OptimizedPath(
            None, clearance, f"optimised path fails the check: {violation}", config.iterations, largest
        )
    return OptimizedPath(result, clearance, "", config.iterations, largest)
