"""Clearance of a planned path: the vehicle footprint at every path pose against every obstacle.

Two figures are reported: the footprint clearance (the body rectangle at the path's position and
heading against the real, not inflated, obstacle circles; this is what a perfectly tracking car
would keep) and the mass-centre clearance (path point to obstacle surface; the paper's circle
model needs it >= the vehicle's circle radius). The park boundary is checked with the footprint's
corners.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdwev_common.footprint import VehicleFootprint, rectangle_circle_distance
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.scenario import CircleObstacle


@dataclass(frozen=True)
class ClearanceReport:
    #: Smallest gap between the body rectangle and any obstacle along the path [m] (inf if none).
    min_footprint_clearance_m: float
    #: Arc length and obstacle id of that smallest gap.
    footprint_arc_length_m: float
    footprint_obstacle_id: str
    #: Smallest distance of the path (mass centre) to any obstacle surface [m].
    min_centre_clearance_m: float
    #: Smallest distance of a footprint corner to the park boundary (negative: outside) [m].
    min_boundary_clearance_m: float
    #: Per path point, the smallest footprint clearance over all obstacles.
    footprint_clearance_m: np.ndarray


def path_clearance(
    path: ReferencePath,
    obstacles: tuple[CircleObstacle, ...],
    footprint: VehicleFootprint,
    bounds_m: tuple[float, float, float, float],
) -> ClearanceReport:
    """Clearance of ``path`` (its x, y, yaw) against every obstacle and the park boundary."""
    corners_body = np.array(
        [
            [footprint.front_m, footprint.half_width_m],
            [footprint.front_m, -footprint.half_width_m],
            [-footprint.rear_m, footprint.half_width_m],
            [-footprint.rear_m, -footprint.half_width_m],
        ]
    )
    cos_yaw, sin_yaw = np.cos(path.yaw), np.sin(path.yaw)
    bx, by = corners_body[None, :, 0], corners_body[None, :, 1]
    corner_x = path.x[:, None] + cos_yaw[:, None] * bx - sin_yaw[:, None] * by
    corner_y = path.y[:, None] + sin_yaw[:, None] * bx + cos_yaw[:, None] * by
    x_min, y_min, x_max, y_max = bounds_m
    boundary = float(
        np.min(np.minimum.reduce([corner_x - x_min, x_max - corner_x, corner_y - y_min, y_max - corner_y]))
    )
    if not obstacles:
        return ClearanceReport(np.inf, 0.0, "", np.inf, boundary, np.full(len(path), np.inf))
    cx = np.array([o.x_m for o in obstacles])
    cy = np.array([o.y_m for o in obstacles])
    radius = np.array([o.radius_m for o in obstacles])
    gaps = rectangle_circle_distance(path.x, path.y, path.yaw, footprint, cx, cy, radius)
    per_point = gaps.min(axis=1)
    i = int(np.argmin(per_point))
    j = int(np.argmin(gaps[i]))
    centre = np.hypot(path.x[:, None] - cx[None, :], path.y[:, None] - cy[None, :]) - radius[None, :]
    return ClearanceReport(
        min_footprint_clearance_m=float(per_point[i]),
        footprint_arc_length_m=float(path.s[i]),
        footprint_obstacle_id=obstacles[j].id,
        min_centre_clearance_m=float(centre.min()),
        min_boundary_clearance_m=boundary,
        footprint_clearance_m=per_point,
    )
