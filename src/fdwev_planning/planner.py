"""The planning pipeline of paper section 3: improved APF -> spline + quintic smoothing -> speed.

``plan(scenario, vehicle, config)`` returns a :class:`PlanResult` with the reference path
(``fdwev_common.path_geometry.ReferencePath`` carrying yaw, curvature, speed and acceleration)
or a failure reason, and diagnostics: APF iterations and escapes, timings, clearances, curvature.

Obstacle inflation: the paper models the vehicle as the circle around its mass centre that covers
the body (``VehicleParams.circle_radius_m``, 2.80 m for ``config/vehicle.yaml``) and inflates
every obstacle circle by it, plus ``safety_margin_m``. Laterally the body is only 0.9 m wide on
each side, so a path that keeps the circle model's clearance keeps about 1.9 m + margin between
the car's side and an obstacle: room for the 0.3-0.6 m tracking deviations the paper reports at
30-50 km/h. The price, gaps narrower than 2 x (2.8 m + margin) between obstacles are closed, is
acceptable in a park of a few obstacles on a large lot like ``config/scenarios/park.yaml``, so
the paper's model is kept; a smaller ``vehicle_radius_m`` can be set explicitly, and the
footprint check below still guarantees the real body clears every obstacle by
``required_footprint_clearance_m``.

Smoothing retries (section 5's spline + quintic per 10 points, see ``_smooth_clear``): the fit
spacing that gives the park a trackable path (4 m) cuts the corners of tight bends round small
obstacles, and a narrower one follows the walk's own tight bends. So the configured spacing is
tried first (the park and short scenarios are accepted there, unchanged), then wider spacings,
then narrower ones; at each, a fit that is drivable but too close has its fit samples pushed away
from the obstacle and is refitted; and if the walk itself cannot be smoothed, its dead-end
excursions (from the boundary-following escape) are cut and everything is tried again.

After the smoothing (this project's addition, not the paper's): with ``smoothing.optimizer:
corridor_qp`` (the default) the smoothed path goes through the corridor QP of
:mod:`fdwev_planning.path_optimizer` (curvature and its rate minimised inside the clearance the
checks below require); if it fails, the smoothed path is kept and ``optimizer_result`` says why.
The speed profile and the checks are then computed on the one path returned. ``none`` keeps the
paper's path exactly.

Reference-path scenarios (``path:`` in the scenario, :func:`plan_reference`): the APF is skipped
and the scenario's path is smoothed like the walk (spline + quintic per 10 points; the configured
fit spacing and the narrower ones, no pushing; the acceptable fit closest to the reference wins),
accepted when drivable, within
``reference_path_tolerance_m`` of the reference and clear of every obstacle by
``reference_path_clearance_m`` (the manoeuvre's own cones stand closer than
``required_footprint_clearance_m``; the circle model does not apply), then speed-profiled. The
corridor QP does not run on it: the path is the manoeuvre's definition (a circle of 40 m, the
lane centres of a cone track), and the QP, which trades offset for less curvature inside the
clearance corridor, would change the manoeuvre.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from fdwev_common.footprint import VehicleFootprint
from fdwev_common.param_schema import check_config, tunable
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.scenario import CircleObstacle, Pose2D, Scenario
from fdwev_common.vehicle_params import VehicleParams
from fdwev_planning.apf import ApfConfig, ApfResult, InflatedObstacles, plan_apf, remove_detours
from fdwev_planning.clearance import ClearanceReport, ClearanceRequirement, path_clearance
from fdwev_planning.path_optimizer import CorridorQpConfig, OptimizedPath, optimize_path
from fdwev_planning.smoothing import (
    SmoothedPath,
    SmoothingConfig,
    fit_samples,
    pushed_samples,
    spline_samples,
)
from fdwev_planning.speed_profile import SpeedProfile, SpeedProfileConfig, plan_speed_profile


@dataclass(frozen=True)
class PlannerConfig:
    apf: ApfConfig = field(default_factory=ApfConfig)
    smoothing: SmoothingConfig = field(default_factory=SmoothingConfig)
    speed: SpeedProfileConfig = field(default_factory=SpeedProfileConfig)
    # Tunables of the corridor QP after the smoothing (``smoothing.optimizer``).
    corridor_qp: CorridorQpConfig = field(default_factory=CorridorQpConfig)
    safety_margin_m: float = tunable(
        0.5, "added to the vehicle radius when inflating obstacles", "m", min=0.0, max=50.0
    )
    vehicle_radius_m: float = tunable(
        0.0, "vehicle circle radius for inflation; 0: from the vehicle file (paper's model)", "m",
        min=0.0, max=50.0,
    )
    min_turn_radius_m: float = tunable(
        0.0, "R_min; 0: wheelbase / tan(steering angle limit)", "m", min=0.0, max=1000.0
    )
    required_footprint_clearance_m: float = tunable(
        0.5, "least body-to-obstacle gap of an accepted path", "m", min=0.0, max=50.0
    )
    fit_spacing_growth: float = tunable(
        1.4, "fit-spacing factor per smoothing retry (wider, then narrower)", min=1.01, max=10.0
    )
    # Spacing bounds on the wrong side of smoothing.fit_spacing_m just mean no retries that way
    # (fit_spacings), so any smoothing.fit_spacing_m in its own range stays valid.
    max_fit_spacing_m: float = tunable(6.0, "largest fit spacing tried", "m", min=0.05, max=50.0)
    min_fit_spacing_m: float = tunable(
        1.4, "smallest fit spacing tried after the wider ones", "m", min=0.05, max=20.0
    )
    clearance_push_iterations: int = tunable(
        6, "rounds of pushing fit samples off obstacles per spacing (0: off)", min=0, max=100
    )
    clearance_push_margin_m: float = tunable(
        0.2, "fit samples are pushed this far beyond the inflated circles (the APF's clearance)", "m",
        min=0.0, max=10.0,
    )
    # Dead-end excursions of the walk are cut before smoothing again when the walk itself cannot
    # be smoothed.
    detour_ratio: float = tunable(
        1.5, "walk detours longer than ratio x chord are cut before a retry (0: off; else > 1)",
        min=0.0, max=100.0,
    )
    reference_path_tolerance_m: float = tunable(
        0.15, "largest distance of a reference-path scenario's smoothed path from its reference", "m",
        min=0.001, max=10.0,
    )
    reference_path_clearance_m: float = tunable(
        0.1, "least body-to-obstacle gap of a reference-path scenario's smoothed path", "m",
        min=0.0, max=50.0,
    )

    def __post_init__(self) -> None:
        check_config(self)
        if not (self.detour_ratio == 0.0 or self.detour_ratio > 1.0):
            raise ValueError(f"PlannerConfig.detour_ratio must be 0 (off) or > 1, got {self.detour_ratio}")


@dataclass(frozen=True)
class PlanDiagnostics:
    apf_status: str
    apf_iterations: int
    apf_escapes: int
    apf_ms: float
    smoothing_ms: float
    speed_ms: float
    clearance_ms: float
    total_ms: float
    inflation_m: float
    path_length_m: float = 0.0
    max_abs_curvature_1pm: float = 0.0
    min_footprint_clearance_m: float = math.nan
    min_centre_clearance_m: float = math.nan
    min_boundary_clearance_m: float = math.nan
    min_speed_limit_mps: float = math.nan
    start_heading_error_rad: float = 0.0
    #: Fit spacing of the accepted smoothing and how many fits were made in all.
    fit_spacing_m: float = math.nan
    smoothing_attempts: int = 0
    #: Rounds of sample pushing in the accepted smoothing; whether walk detours were cut first.
    clearance_pushes: int = 0
    detours_removed: bool = False
    #: The stage after the smoothing (``smoothing.optimizer``), what became of it ("off",
    #: "optimized", "fallback to the paper's path: <why>", or "skipped: reference path"), its time
    #: and largest offset (of a reference-path scenario: the smoothed path's from the reference).
    optimizer: str = "none"
    optimizer_result: str = "off"
    optimizer_ms: float = 0.0
    optimizer_max_offset_m: float = math.nan

    @property
    def optimizer_fell_back(self) -> bool:
        return self.optimizer_result.startswith("fallback")

    def as_dict(self) -> dict[str, float | int | str]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class PlanResult:
    success: bool
    #: Empty on success; otherwise what failed and where.
    reason: str
    path: ReferencePath | None
    #: None for a reference-path scenario (the APF is skipped).
    apf: ApfResult | None
    diagnostics: PlanDiagnostics
    speed: SpeedProfile | None = None
    clearance: ClearanceReport | None = None


def inflation_radius_m(vehicle: VehicleParams, config: PlannerConfig) -> float:
    radius = config.vehicle_radius_m if config.vehicle_radius_m > 0.0 else vehicle.circle_radius_m
    return radius + config.safety_margin_m


def min_turn_radius_m(vehicle: VehicleParams, config: PlannerConfig) -> float:
    if config.min_turn_radius_m > 0.0:
        return config.min_turn_radius_m
    return vehicle.wheelbase_m / math.tan(vehicle.steering_actuator.angle_limit_rad)


def clearance_requirement(
    obstacles: tuple[CircleObstacle, ...],
    bounds_m: tuple[float, float, float, float],
    vehicle: VehicleParams,
    config: PlannerConfig,
) -> ClearanceRequirement:
    """What an accepted path keeps: body clearance, the vehicle circle radius, the park, R_min."""
    return ClearanceRequirement(
        obstacles, bounds_m, VehicleFootprint.from_vehicle(vehicle), config.required_footprint_clearance_m,
        inflation_radius_m(vehicle, config) - config.safety_margin_m, min_turn_radius_m(vehicle, config),
    )


def inflate(obstacles: tuple[CircleObstacle, ...], inflation_m: float) -> InflatedObstacles:
    if not obstacles:
        return InflatedObstacles.empty()
    return InflatedObstacles(
        centres_m=np.array([[o.x_m, o.y_m] for o in obstacles], dtype=float),
        radii_m=np.array([o.radius_m + inflation_m for o in obstacles], dtype=float),
        ids=tuple(o.id for o in obstacles),
    )


def fit_spacings(config: PlannerConfig) -> list[float]:
    """The fit spacings tried in order: the configured one, wider ones, then narrower ones."""
    growth = config.fit_spacing_growth
    spacings = [config.smoothing.fit_spacing_m]
    while spacings[-1] * growth <= config.max_fit_spacing_m + 1e-9:
        spacings.append(spacings[-1] * growth)
    narrower = config.smoothing.fit_spacing_m / growth
    while narrower >= config.min_fit_spacing_m - 1e-9:
        spacings.append(narrower)
        narrower /= growth
    return spacings


@dataclass(frozen=True)
class _Smoothing:
    smoothed: SmoothedPath
    clearance: ClearanceReport
    spacing_m: float
    attempts: int
    pushes: int
    detours_removed: bool


def _smooth_clear(
    walk_m: np.ndarray,
    obstacles: tuple[CircleObstacle, ...],
    inflated: InflatedObstacles,
    bounds_m: tuple[float, float, float, float],
    footprint: VehicleFootprint,
    r_min: float,
    vehicle_radius: float,
    inflation: float,
    config: PlannerConfig,
) -> _Smoothing:
    """Section 5's smoothing of the walk, retried until drivable (|kappa| <= 1/R_min) and clear.

    With the configured fit spacing first (the paper's spline + quintic per 10 points), then wider
    spacings (they cut the walk's tight bends more: lower curvature), then narrower ones (they
    follow it closer: more clearance around small obstacles). At every spacing a fit that is
    drivable but too close to an obstacle has its fit samples pushed outwards and is refitted
    (:func:`fdwev_planning.smoothing.pushed_samples`, up to ``clearance_push_iterations`` rounds).
    If no spacing works on the walk, its dead-end excursions are cut
    (:func:`fdwev_planning.apf.remove_detours`) and the spacings are tried again on the result.
    Returns the first acceptable smoothing, else the first one made (configured spacing, walk as is).
    """
    centres = np.array([[o.x_m, o.y_m] for o in obstacles], dtype=float).reshape(-1, 2)
    radii = np.array([o.radius_m for o in obstacles], dtype=float)
    push_to = max(inflation, vehicle_radius + config.required_footprint_clearance_m)
    push_to += config.clearance_push_margin_m
    first: _Smoothing | None = None
    attempts = 0
    variants: list[tuple[np.ndarray, bool]] = [(walk_m, False)]
    if config.detour_ratio > 0.0:
        variants.append((np.empty((0, 2)), True))  # computed only if the walk as is fails
    for points, detours_removed in variants:
        if detours_removed:
            points = remove_detours(walk_m, inflated, config.detour_ratio, config.apf.step_m)
            if len(points) == len(walk_m) and np.array_equal(points, walk_m):
                break
        for spacing in fit_spacings(config):
            smoothing = dataclasses.replace(config.smoothing, fit_spacing_m=spacing)
            samples = spline_samples(points, spacing, smoothing.window_points)
            for push in range(config.clearance_push_iterations + 1):
                attempts += 1
                smoothed = fit_samples(samples, smoothing)
                geometric = ReferencePath(
                    smoothed.x_m, smoothed.y_m, smoothed.yaw_rad, smoothed.curvature_1pm
                )
                clearance = path_clearance(geometric, obstacles, footprint, bounds_m)
                result = _Smoothing(smoothed, clearance, spacing, attempts, push, detours_removed)
                first = first or result
                drivable = float(np.max(np.abs(smoothed.curvature_1pm))) <= 1.0 / r_min
                clear = (
                    clearance.min_footprint_clearance_m >= config.required_footprint_clearance_m
                    and clearance.min_centre_clearance_m >= vehicle_radius
                    and clearance.min_boundary_clearance_m >= 0.0
                )
                if drivable and clear:
                    return result
                pushed = pushed_samples(smoothed, centres, radii, push_to)
                if pushed is None or (push > 0 and not drivable):
                    break  # nothing to push, or pushing out only tightened the bend
                samples = pushed
    assert first is not None
    return dataclasses.replace(first, attempts=attempts)


def planned_time_s(arc_length_m: np.ndarray, speed_mps: np.ndarray) -> float:
    """Time to drive a speed profile [s] (trapezoidal in 1/V; the stop at the goal counts as its
    last step's mean speed)."""
    ds = np.diff(arc_length_m)
    mean = 0.5 * (speed_mps[1:] + speed_mps[:-1])
    return float(np.sum(ds / np.maximum(mean, 1e-3)))


def plan_path(
    start: Pose2D,
    goal: Pose2D,
    obstacles: tuple[CircleObstacle, ...],
    bounds_m: tuple[float, float, float, float],
    road_adhesion_mu: float,
    set_speed_mps: float,
    initial_speed_mps: float,
    vehicle: VehicleParams,
    config: PlannerConfig,
) -> PlanResult:
    """Run APF, smoothing, speed profile and clearance check; never raises on bad geometry."""
    t0 = time.perf_counter()
    inflation = inflation_radius_m(vehicle, config)
    x_min, y_min, x_max, y_max = bounds_m
    walk_bounds = (x_min + inflation, y_min + inflation, x_max - inflation, y_max - inflation)
    inflated = inflate(obstacles, inflation)
    apf = plan_apf((start.x_m, start.y_m), (goal.x_m, goal.y_m), inflated, walk_bounds, config.apf)
    t1 = time.perf_counter()

    def failed(reason: str, t_smooth: float = t1, t_speed: float = t1, **extra: float) -> PlanResult:
        now = time.perf_counter()
        diag = PlanDiagnostics(
            apf.status.value, apf.iterations, apf.escapes, 1e3 * (t1 - t0), 1e3 * (t_smooth - t1),
            1e3 * (t_speed - t_smooth), 1e3 * (now - t_speed), 1e3 * (now - t0), inflation, **extra,
        )
        return PlanResult(False, reason, None, apf, diag)

    if not apf.reached:
        return failed(f"APF ({config.apf.method}): {apf.status.value}: {apf.reason}")
    r_min = min_turn_radius_m(vehicle, config)
    footprint = VehicleFootprint.from_vehicle(vehicle)
    vehicle_radius = inflation - config.safety_margin_m
    smoothing = _smooth_clear(apf.points_m, obstacles, inflated, bounds_m, footprint, r_min, vehicle_radius,
                              inflation, config)
    smoothed, clearance = smoothing.smoothed, smoothing.clearance
    geometry = (smoothed.x_m, smoothed.y_m, smoothed.yaw_rad, smoothed.curvature_1pm)
    arc_length = smoothed.arc_length_m
    t_optimizer = time.perf_counter()
    optimizer_result, max_offset = "off", math.nan

    def profile(arc: np.ndarray, curvature: np.ndarray) -> SpeedProfile:
        return plan_speed_profile(arc, curvature, set_speed_mps, initial_speed_mps, road_adhesion_mu,
                                  vehicle.wheelbase_m, r_min, config.speed)

    def driving_time_s(p: ReferencePath) -> float:
        return planned_time_s(p.s, profile(p.s, p.curvature).speed_mps)

    if config.smoothing.optimizer != "none":
        requirement = clearance_requirement(obstacles, bounds_m, vehicle, config)

        def optimize(start_yaw_rad: float | None) -> OptimizedPath:
            return optimize_path(ReferencePath(*geometry), requirement, config.smoothing.resample_step_m,
                                 config.corridor_qp, start_yaw_rad=start_yaw_rad)

        optimized = optimize(start.yaw_rad)
        turned = optimized.path is not None and abs(
            math.remainder(optimized.path.yaw[0] - geometry[2][0], 2.0 * math.pi)) > 1e-6
        if turned:
            # Turning onto the car's heading at once can ask for a bend the car may take only far
            # slower than it drives: then the paper's start heading, if that plan is much quicker.
            unaligned = optimize(None)
            slower = 1.0 + config.corridor_qp.start_alignment_max_time_increase
            if unaligned.path is not None and driving_time_s(optimized.path) > slower * driving_time_s(
                    unaligned.path):
                optimized = unaligned
        max_offset = optimized.max_offset_m
        if optimized.path is None:
            optimizer_result = f"fallback to the paper's path: {optimized.reason}"
        else:
            optimizer_result, clearance = "optimized", optimized.clearance
            p = optimized.path
            geometry, arc_length = (p.x, p.y, p.yaw, p.curvature), p.s
    t2 = time.perf_counter()
    speed = profile(arc_length, geometry[3])
    t3 = time.perf_counter()
    path = ReferencePath(*geometry, speed.speed_mps, speed.acceleration_mps2)
    t4 = time.perf_counter()
    max_curvature = float(np.max(np.abs(path.curvature)))
    diag = PlanDiagnostics(
        apf_status=apf.status.value,
        apf_iterations=apf.iterations,
        apf_escapes=apf.escapes,
        apf_ms=1e3 * (t1 - t0),
        smoothing_ms=1e3 * (t_optimizer - t1),
        speed_ms=1e3 * (t3 - t2),
        clearance_ms=1e3 * (t4 - t3),
        fit_spacing_m=smoothing.spacing_m,
        smoothing_attempts=smoothing.attempts,
        clearance_pushes=smoothing.pushes,
        detours_removed=smoothing.detours_removed,
        optimizer=config.smoothing.optimizer,
        optimizer_result=optimizer_result,
        optimizer_ms=1e3 * (t2 - t_optimizer),
        optimizer_max_offset_m=max_offset,
        total_ms=1e3 * (t4 - t0),
        inflation_m=inflation,
        path_length_m=path.length_m,
        max_abs_curvature_1pm=max_curvature,
        min_footprint_clearance_m=clearance.min_footprint_clearance_m,
        min_centre_clearance_m=clearance.min_centre_clearance_m,
        min_boundary_clearance_m=clearance.min_boundary_clearance_m,
        min_speed_limit_mps=float(np.min(speed.point_limit_mps)),
        start_heading_error_rad=float(math.remainder(path.yaw[0] - start.yaw_rad, 2.0 * math.pi)),
    )
    reason = rejection(path, speed, clearance, r_min, config.required_footprint_clearance_m, vehicle_radius)
    return PlanResult(not reason, reason, path, apf, diag, speed, clearance)


def rejection(
    path: ReferencePath,
    speed: SpeedProfile,
    clearance: ClearanceReport,
    r_min: float,
    required_clearance_m: float,
    vehicle_radius_m: float | None,
) -> str:
    """Why a speed-profiled path is refused ('' if it is accepted): curvature above 1/R_min, the body
    closer than ``required_clearance_m`` to an obstacle, the mass centre closer than the vehicle
    circle radius (None: not checked), the body outside the park."""
    if len(speed.infeasible_points):
        i = int(speed.infeasible_points[0])
        return (
            f"smoothed path curvature {abs(path.curvature[i]):.3f} 1/m at s={path.s[i]:.1f} m exceeds "
            f"1/R_min = {1.0 / r_min:.3f} 1/m (not drivable at any speed)"
        )
    if clearance.min_footprint_clearance_m < required_clearance_m:
        return (
            f"smoothed path brings the body within {clearance.min_footprint_clearance_m:.2f} m of obstacle "
            f"'{clearance.footprint_obstacle_id}' at s={clearance.footprint_arc_length_m:.1f} m "
            f"(required {required_clearance_m:.2f} m)"
        )
    if vehicle_radius_m is not None and clearance.min_centre_clearance_m < vehicle_radius_m:
        return (
            f"smoothed path comes within {clearance.min_centre_clearance_m:.2f} m of an obstacle surface, "
            f"less than the vehicle circle radius {vehicle_radius_m:.2f} m"
        )
    if clearance.min_boundary_clearance_m < 0.0:
        return f"smoothed path takes the body {-clearance.min_boundary_clearance_m:.2f} m outside the park"
    return ""


def reference_offset_m(path: SmoothedPath, reference_m: np.ndarray) -> float:
    """Largest distance of a smoothed path's points from a reference polyline [m] (to the nearer of
    the two segments at each point's nearest vertex)."""
    points = np.column_stack([path.x_m, path.y_m])
    nearest = cKDTree(reference_m).query(points)[1]
    best = np.full(len(points), np.inf)
    for a_index in (np.maximum(nearest - 1, 0), np.minimum(nearest, len(reference_m) - 2)):
        a, b = reference_m[a_index], reference_m[a_index + 1]
        along = np.einsum("ij,ij->i", points - a, b - a) / np.einsum("ij,ij->i", b - a, b - a)
        along = np.clip(along, 0.0, 1.0)
        best = np.minimum(best, np.hypot(*(points - a - along[:, None] * (b - a)).T))
    return float(np.max(best))


def plan_reference(
    reference_m: np.ndarray,
    start: Pose2D,
    obstacles: tuple[CircleObstacle, ...],
    bounds_m: tuple[float, float, float, float],
    road_adhesion_mu: float,
    set_speed_mps: float,
    initial_speed_mps: float,
    vehicle: VehicleParams,
    config: PlannerConfig,
) -> PlanResult:
    """A reference-path scenario (module docstring): smoothing of the given path from the point
    nearest ``start`` on, speed profile and checks; the APF and the corridor QP are skipped."""
    t0 = time.perf_counter()
    nearest = int(np.argmin(np.hypot(reference_m[:, 0] - start.x_m, reference_m[:, 1] - start.y_m)))
    points = reference_m[min(nearest, len(reference_m) - 2):]
    r_min = min_turn_radius_m(vehicle, config)
    footprint = VehicleFootprint.from_vehicle(vehicle)
    # Every spacing up to the configured one; the acceptable fit closest to the reference wins
    # (the path is the manoeuvre), else the closest fit, refused below with its reason.
    candidates: list[tuple[bool, float, SmoothedPath, ClearanceReport, float]] = []
    for spacing in [s for s in fit_spacings(config) if s <= config.smoothing.fit_spacing_m]:
        smoothing = dataclasses.replace(config.smoothing, fit_spacing_m=spacing)
        smoothed = fit_samples(spline_samples(points, spacing, smoothing.window_points), smoothing)
        geometric = ReferencePath(smoothed.x_m, smoothed.y_m, smoothed.yaw_rad, smoothed.curvature_1pm)
        clearance = path_clearance(geometric, obstacles, footprint, bounds_m)
        offset = reference_offset_m(smoothed, points)
        acceptable = (float(np.max(np.abs(smoothed.curvature_1pm))) <= 1.0 / r_min
                      and clearance.min_footprint_clearance_m >= config.reference_path_clearance_m
                      and offset <= config.reference_path_tolerance_m)
        candidates.append((acceptable, offset, smoothed, clearance, spacing))
    attempts = len(candidates)
    _, offset, smoothed, clearance, spacing = min(candidates, key=lambda c: (not c[0], c[1]))
    t1 = time.perf_counter()
    speed = plan_speed_profile(
        smoothed.arc_length_m, smoothed.curvature_1pm, set_speed_mps, initial_speed_mps,
        road_adhesion_mu, vehicle.wheelbase_m, r_min, config.speed,
    )
    path = ReferencePath(smoothed.x_m, smoothed.y_m, smoothed.yaw_rad, smoothed.curvature_1pm,
                         speed.speed_mps, speed.acceleration_mps2)
    t2 = time.perf_counter()
    diag = PlanDiagnostics(
        apf_status="skipped: reference path", apf_iterations=0, apf_escapes=0, apf_ms=0.0,
        smoothing_ms=1e3 * (t1 - t0), speed_ms=1e3 * (t2 - t1), clearance_ms=0.0, total_ms=1e3 * (t2 - t0),
        inflation_m=0.0, path_length_m=path.length_m,
        max_abs_curvature_1pm=float(np.max(np.abs(path.curvature))),
        min_footprint_clearance_m=clearance.min_footprint_clearance_m,
        min_centre_clearance_m=clearance.min_centre_clearance_m,
        min_boundary_clearance_m=clearance.min_boundary_clearance_m,
        min_speed_limit_mps=float(np.min(speed.point_limit_mps)),
        start_heading_error_rad=float(math.remainder(path.yaw[0] - start.yaw_rad, 2.0 * math.pi)),
        fit_spacing_m=spacing, smoothing_attempts=attempts, optimizer=config.smoothing.optimizer,
        optimizer_result="skipped: reference path", optimizer_max_offset_m=offset,
    )
    reason = rejection(path, speed, clearance, r_min, config.reference_path_clearance_m, None)
    if not reason and offset > config.reference_path_tolerance_m:
        reason = (f"smoothed path leaves the reference by {offset:.2f} m (tolerance "
                  f"{config.reference_path_tolerance_m:.2f} m)")
    return PlanResult(not reason, reason, path, None, diag, speed, clearance)


def plan(
    scenario: Scenario,
    vehicle: VehicleParams,
    config: PlannerConfig | None = None,
    *,
    set_speed_kmh: float | None = None,
    goal: Pose2D | None = None,
    obstacles: tuple[CircleObstacle, ...] | None = None,
    start: Pose2D | None = None,
    initial_speed_mps: float | None = None,
) -> PlanResult:
    """Plan a scenario; keyword arguments override its set speed, goal, obstacles or start.

    A reference-path scenario is planned along its path (:func:`plan_reference`, from the point
    nearest ``start``) unless a ``goal`` is given: then the APF plans to it, as in any scenario.
    """
    speed_kmh = scenario.set_speed_kmh if set_speed_kmh is None else set_speed_kmh
    config = PlannerConfig() if config is None else config
    if scenario.has_reference_path and goal is None:
        return plan_reference(
            np.array(scenario.reference_path_m), scenario.start if start is None else start,
            scenario.obstacles if obstacles is None else obstacles, scenario.bounds_m,
            scenario.road_adhesion_mu, speed_kmh / 3.6,
            scenario.initial_speed_mps if initial_speed_mps is None else initial_speed_mps, vehicle, config,
        )
    return plan_path(
        start=scenario.start if start is None else start,
        goal=scenario.goal if goal is None else goal,
        obstacles=scenario.obstacles if obstacles is None else obstacles,
        bounds_m=scenario.bounds_m,
        road_adhesion_mu=scenario.road_adhesion_mu,
        set_speed_mps=speed_kmh / 3.6,
        initial_speed_mps=scenario.initial_speed_mps if initial_speed_mps is None else initial_speed_mps,
        vehicle=vehicle,
        config=config,
    )
