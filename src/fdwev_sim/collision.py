"""Contact monitoring: the vehicle's footprint against the scenario's circle obstacles (issue 3, item 6).

The geometry (body rectangle, exact signed rectangle-circle distance) is the project's one
footprint module, :mod:`fdwev_common.footprint`; this module applies it to every integration
step of the plant and keeps the run's minimum clearance and the obstacles touched. A step
measures only the obstacles that could lower the minimum or be touched (:func:`obstacles_within`):
the others' clearances are larger than both, so the minimum and the contacts are those of every
obstacle, bit for bit, for the price of a distance per pose and obstacle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fdwev_common.footprint import VehicleFootprint, rectangle_circle_distance
from fdwev_common.scenario import CircleObstacle

#: Relative allowance for the rounding of the clearance and of its bound [-] (both are a few
#: dozen operations on coordinates, each rounded by 2**-53 of its size).
BOUND_ROUNDING = 1e-9


@njit(cache=True)
def obstacles_within(
    poses: np.ndarray, xyr: np.ndarray, reach_m: float, threshold_m: float
) -> tuple[np.ndarray, bool]:
    """The circles (rows x, y, radius of ``xyr``; their indices) a footprint at one of ``poses``
    (rows x, y, ...) may come within ``threshold_m`` (>= 0) of, and whether one of them may be
    touched; ``reach_m`` is the body's farthest point from the pose (the mass centre).

    The clearance is at least the circle's distance from the mass centre less ``reach_m`` and
    the radius (no body point is farther; a centre inside the body is at most ``reach_m`` less
    its distance from the boundary). A circle is kept if that bound, less a rounding allowance,
    is at most ``threshold_m`` for some pose (a pose that is not finite counts for none).
    """
    near = np.empty(xyr.shape[0], dtype=np.int64)
    count = 0
    may_touch = False
    for j in range(xyr.shape[0]):
        cx, cy, radius = xyr[j, 0], xyr[j, 1], xyr[j, 2]
        closest = math.inf
        for i in range(poses.shape[0]):
            px, py = poses[i, 0], poses[i, 1]
            allowance = BOUND_ROUNDING * (1.0 + abs(px) + abs(py) + abs(cx) + abs(cy) + radius + reach_m)
            bound = math.hypot(cx - px, cy - py) - reach_m - radius - allowance
            if bound < closest:  # never for NaN
                closest = bound
        if closest <= threshold_m:
            near[count] = j
            count += 1
            may_touch = may_touch or closest <= 0.0
    return near[:count], may_touch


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

    def clearances(self, poses: np.ndarray, columns: np.ndarray | None = None) -> np.ndarray:
        """Signed clearance of each pose (rows x, y, yaw) to each obstacle (or to those of
        ``columns``, indices), shape (poses, obstacles)."""
        poses = np.atleast_2d(poses)
        xyr = self._xyr if columns is None else self._xyr[columns]
        return rectangle_circle_distance(
            poses[:, 0], poses[:, 1], poses[:, 2], self.footprint, xyr[:, 0], xyr[:, 1], xyr[:, 2],
        )

    def check(self, poses: np.ndarray) -> bool:
        """Check poses (rows x, y, yaw); returns True if any of them touches an obstacle."""
        if self._xyr.shape[0] == 0:
            return False
        poses = np.atleast_2d(poses)
        if poses.ndim != 2 or poses.shape[1] < 3:
            raise ValueError(f"poses must be rows of x, y, yaw; got an array of shape {poses.shape}")
        threshold = max(self.min_clearance_m, 0.0)
        rows = np.ascontiguousarray(poses, dtype=float)  # the kernel's layout
        near, may_touch = obstacles_within(rows, self._xyr, self.footprint.reach_m, threshold)
        if near.size == 0:
            return False
        clearance = self.clearances(poses, near)
        self.min_clearance_m = min(self.min_clearance_m, float(clearance.min()))
        if not may_touch:
            return False
        touched = near[np.flatnonzero((clearance <= 0.0).any(axis=0))]
        for index in touched:
            obstacle_id = self.obstacles[index].id
            if obstacle_id not in self.contacted_ids:
                self.contacted_ids.append(obstacle_id)
        return touched.size > 0

    @property
    def contacts(self) -> int:
        """Number of distinct obstacles touched so far."""
        return len(self.contacted_ids)
