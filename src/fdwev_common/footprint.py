"""The vehicle's rectangular footprint and its exact distance to circular obstacles.

One place for the rectangle-vs-circle distance: the planner reports the clearance of its smoothed
path with it, the plant detects contacts with it. Poses are the mass centre (``base_link``) in the
map frame; the body rectangle extends ``front_m`` ahead of and ``rear_m`` behind the mass centre
and ``half_width_m`` to each side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fdwev_common.vehicle_params import VehicleParams


@dataclass(frozen=True)
class VehicleFootprint:
    """Body rectangle relative to the mass centre [m]."""

    front_m: float
    rear_m: float
    half_width_m: float

    @property
    def reach_m(self) -> float:
        """The body's farthest point from the mass centre [m] (a corner)."""
        return math.hypot(max(self.front_m, self.rear_m), self.half_width_m)

    @classmethod
    def from_vehicle(cls, vehicle: VehicleParams) -> VehicleFootprint:
        c = vehicle.chassis
        front = c.cg_to_front_axle_m + c.front_overhang_m
        return cls(front_m=front, rear_m=c.body_length_m - front, half_width_m=0.5 * c.body_width_m)


def rectangle_circle_distance(
    x_m: np.ndarray | float,
    y_m: np.ndarray | float,
    yaw_rad: np.ndarray | float,
    footprint: VehicleFootprint,
    circle_x_m: np.ndarray | float,
    circle_y_m: np.ndarray | float,
    circle_radius_m: np.ndarray | float,
) -> np.ndarray:
    """Signed distance between the footprint at each pose and each circle, shape (poses, circles).

    Positive: the gap between body and circle; negative: the penetration depth (the exact signed
    distance of the circle centre to the rectangle, minus the radius). Exact, no sampling.
    """
    px = np.atleast_1d(np.asarray(x_m, dtype=float))[:, None]
    py = np.atleast_1d(np.asarray(y_m, dtype=float))[:, None]
    yaw = np.atleast_1d(np.asarray(yaw_rad, dtype=float))[:, None]
    cx = np.atleast_1d(np.asarray(circle_x_m, dtype=float))[None, :]
    cy = np.atleast_1d(np.asarray(circle_y_m, dtype=float))[None, :]
    radius = np.atleast_1d(np.asarray(circle_radius_m, dtype=float))[None, :]
    cos_yaw, sin_yaw = np.cos(yaw), np.sin(yaw)
    dx, dy = cx - px, cy - py
    # Circle centre in the body frame, relative to the rectangle's own centre.
    half_length = 0.5 * (footprint.front_m + footprint.rear_m)
    centre_offset = 0.5 * (footprint.front_m - footprint.rear_m)
    local_x = cos_yaw * dx + sin_yaw * dy - centre_offset
    local_y = -sin_yaw * dx + cos_yaw * dy
    qx = np.abs(local_x) - half_length
    qy = np.abs(local_y) - footprint.half_width_m
    outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    inside = np.minimum(np.maximum(qx, qy), 0.0)
    return outside + inside - radius
