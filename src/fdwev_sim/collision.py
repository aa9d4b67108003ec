"""Contact monitoring: the vehicle's footprint against the scenario's circle obstacles (issue 3, item 6).

The geometry (body rectangle, exact signed rectangle-circle distance) is the project's one
footprint module, :mod:`fdwev_common.footprint`; this module applies it to every integration
step of the plant and keeps the run's minimum clearance and the obstacles touched.
"""

from __future__ import annotations

import math

import numpy as np

from fdwev_common.footprint import VehicleFootprint, rectangle_circle_distance
from fdwev_common.scenario import CircleObstacle


class CollisionMonitor:
    """Accumulates the minimum clearance and the obstacles touched over a run."""

    def __init__(self, footprint: VehicleFootprint, obstacles: tuple[CircleObstacle, ...]) -> None:
        self.footprint = footprint
        self.obstacles = obstacles
        self._xyr = np.array([[o.x_m, o.y_m, o.radius_m] for o in obstacles], dtype=float).reshape(-1, 3)
        #: Smallest signed clearance seen so far [m] (inf without obstacles; <= 0 on contact).
        self.min_clearance_m = math.inf
        #: Ids of the obstacles touched, in the order of first contact.
        self.contacted_ids: list[str] = []

    def clearances(self, poses: np.ndarray) -> np.ndarray:
        """Signed clearance of each pose (rows x, y, yaw) to each obstacle, shape (poses, obstacles)."""
        poses = np.atleast_2d(poses)
        return rectangle_circle_distance(
            poses[:, 0], poses[:, 1], poses[:, 2], self.footprint,
            self._xyr[:, 0], self._xyr[:, 1], self._xyr[:, 2],
        )

    def check(self, poses: np.ndarray) -> bool:
        """Check poses (rows x, y, yaw); returns True if any of them touches an obstacle."""
        if self._xyr.shape[0] == 0:
            return False
        clearance = self.clearances(poses)
        self.min_clearance_m = min(self.min_clearance_m, float(clearance.min()))
        touched = np.flatnonzero((clearance <= 0.0).any(axis=0))
        for index in touched:
            obstacle_id = self.obstacles[index].id
            if obstacle_id not in self.contacted_ids:
                self.contacted_ids.append(obstacle_id)
        return touched.size > 0

    @property
    def contacts(self) -> int:
        """Number of distinct obstacles touched so far."""
        return len(self.contacted_ids)
