"""MPC in closed loop with the linear 2-DOF model (no ROS): arc and S-curve at 30 and 50 km/h
stay within the paper's deviation bounds (MPC: within 0.3 m at 30 km/h, about 0.5 m at 50)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdwev_common.path_geometry import ReferencePath
from fdwev_common.vehicle_params import GRAVITY_MPS2, load_vehicle_params
from fdwev_control.linear_closed_loop import simulate
from fdwev_control.mpc_controller import MpcConfig, MpcTracker

VEHICLE = load_vehicle_params()
MU = 0.85
#: The planner's curve speed limit V = 0.65 sqrt(g mu / rho), solved for the tightest curvature
#: it allows at a given speed: the sharpest bend the MPC meets at that speed.
CURVE_SPEED_FACTOR = 0.65


def max_curvature(speed_mps: float) -> float:
    return CURVE_SPEED_FACTOR**2 * GRAVITY_MPS2 * MU / speed_mps**2


def path_from_curvature(curvature: np.ndarray, step_m: float) -> ReferencePath:
    yaw = np.concatenate(([0.0], np.cumsum(curvature[:-1] * step_m)))
    x = np.concatenate(([0.0], np.cumsum(np.cos(yaw[:-1]) * step_m)))
    y = np.concatenate(([0.0], np.cumsum(np.sin(yaw[:-1]) * step_m)))
    return ReferencePath(x, y, yaw, curvature)


def arc_path(kappa: float, step_m: float = 0.25) -> ReferencePath:
    """Straight 20 m, then a constant-curvature arc of 90 deg (curvature step), straight 25 m."""
    arc_length = 0.5 * math.pi / kappa
    s = np.arange(0.0, 20.0 + arc_length + 25.0, step_m)
    return path_from_curvature(np.where((s >= 20.0) & (s < 20.0 + arc_length), kappa, 0.0), step_m)


def s_curve_path(kappa: float, step_m: float = 0.25) -> ReferencePath:
    """Straight 20 m, then one full sine period of curvature (left bend, right bend), 60 m long."""
    s = np.arange(0.0, 20.0 + 60.0 + 25.0, step_m)
    inside = (s >= 20.0) & (s < 80.0)
    curvature = np.where(inside, kappa * np.sin(2.0 * math.pi * (s - 20.0) / 60.0), 0.0)
    return path_from_curvature(curvature, step_m)


class Recorder:
    """Passes calls to the MPC and keeps its outputs."""

    name = "mpc"

    def __init__(self, tracker: MpcTracker) -> None:
        self.tracker = tracker
        self.outputs = []

    def reset(self, angle: float) -> None:
        self.tracker.reset(angle)

    def step(self, inp):
        out = self.tracker.step(inp)
        self.outputs.append(out)
        return out


@pytest.mark.parametrize(("speed_kmh", "bound_m"), [(30.0, 0.3), (50.0, 0.5)])
@pytest.mark.parametrize("shape", ["arc", "s_curve"])
def test_deviation_within_paper_bound(shape, speed_kmh, bound_m):
    speed = speed_kmh / 3.6
    kappa = max_curvature(speed)
    path = arc_path(kappa) if shape == "arc" else s_curve_path(kappa)
    config = MpcConfig()
    recorder = Recorder(MpcTracker(VEHICLE, config))
    result = simulate(recorder, path, VEHICLE, speed, duration_s=path.length_m / speed)
    assert result.arc_length_m[-1] > path.length_m - 5.0  # drove the whole path
    deviation = np.max(np.abs(result.lateral_deviation_m))
    assert deviation <= bound_m, f"{shape} at {speed_kmh} km/h: max |deviation| {deviation:.3f} m"
    assert not any(out.fallback_used for out in recorder.outputs)
    angles = result.front_wheel_angle_rad
    assert np.all(np.isfinite(angles))
    assert np.max(np.abs(angles)) <= config.max_front_wheel_angle_rad + 1e-9
    # The rate bound (0.47 deg per 0.05 s) holds in real time at the 0.02 s control period.
    per_tick = config.max_front_wheel_angle_change_rad * (0.02 / config.sample_time_s)
    assert np.max(np.abs(np.diff(angles))) <= per_tick + 1e-9
    # And the car really turned: the steady arc needs about L * kappa of front wheel angle.
    assert np.max(np.abs(angles)) > 0.8 * VEHICLE.wheelbase_m * kappa
