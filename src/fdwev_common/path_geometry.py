"""The project's one path-geometry module: arc length, curvature, projection onto a path.

Planner, fuzzy preview, trackers and metrics all use :class:`ReferencePath`. Sign conventions are
REP-103 / Frenet: ``lateral_deviation_m`` is the vehicle's offset from the path, positive when the
vehicle is left of the path; ``heading_error_rad`` is vehicle yaw minus path yaw, wrapped to
(-pi, pi]. (The paper's Delta y and Delta phi are the negatives of these; see
:mod:`fdwev_common.lateral_model`.)
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from fdwev_common import float_ops

#: How far behind the last match a projection may look [m].
DEFAULT_SEARCH_BACK_M = 5.0
#: How far ahead of the last match a projection may look [m].
DEFAULT_SEARCH_AHEAD_M = 20.0


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle (or array) to (-pi, pi]."""
    if type(angle) is float:
        # Python's float % is numpy's remainder (fmod, then the divisor's sign): the same bits.
        return math.pi - (math.pi - angle) % (2.0 * math.pi)
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def _interp(x: float, j: int, xp: list[float], fp: list[float]) -> float:
    """np.interp(x, xp, fp) for one finite x in [xp[0], xp[-1]] whose bracket is j
    (xp[j] <= x < xp[j+1], or j the last index), with numpy's own arithmetic."""
    if j >= len(xp) - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    value = slope * (x - xp[j]) + fp[j]
    if value != value:  # as numpy: a NaN one way is tried the other way
        value = slope * (x - xp[j + 1]) + fp[j + 1]
        if value != value and fp[j] == fp[j + 1]:
            value = fp[j]
    return value


def cumulative_arc_length(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Arc length at each point of a polyline, starting at 0."""
    steps = np.hypot(np.diff(x), np.diff(y))
    return np.concatenate(([0.0], np.cumsum(steps)))


def polyline_heading_and_curvature(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading and signed curvature of a densely sampled polyline by central differences in s."""
    s = cumulative_arc_length(x, y)
    dx = np.gradient(x, s)
    dy = np.gradient(y, s)
    ddx = np.gradient(dx, s)
    ddy = np.gradient(dy, s)
    heading = np.unwrap(np.arctan2(dy, dx))
    curvature = (dx * ddy - dy * ddx) / np.maximum((dx**2 + dy**2) ** 1.5, 1e-12)
    return heading, curvature


@dataclass(frozen=True)
class PathPoint:
    """The path's state at one arc length."""

    arc_length_m: float
    x_m: float
    y_m: float
    yaw_rad: float
    curvature_1pm: float
    speed_mps: float
    acceleration_mps2: float


@dataclass(frozen=True)
class Projection:
    """A pose projected onto the path (the foot point of the perpendicular)."""

    arc_length_m: float
    lateral_deviation_m: float
    heading_error_rad: float
    curvature_1pm: float
    segment_index: int
    #: True when the foot point is clamped to the path's first or last point.
    beyond_end: bool


class ReferencePath:
    """A reference trajectory sampled along its arc length.

    ``x``, ``y`` are required; yaw and curvature are computed from the polyline when absent
    (the planner passes its analytic values); speed and acceleration default to zero.
    """

    def __init__(
        self,
        x: np.ndarray,
        y: np.ndarray,
        yaw: np.ndarray | None = None,
        curvature: np.ndarray | None = None,
        speed: np.ndarray | None = None,
        acceleration: np.ndarray | None = None,
    ) -> None:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.ndim != 1 or x.shape != y.shape:
            raise ValueError("path x and y must be 1-D arrays of the same length")
        if x.size < 2:
            raise ValueError(f"a path needs at least 2 points, got {x.size}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError("path coordinates must be finite")
        s = cumulative_arc_length(x, y)
        if np.any(np.diff(s) <= 0.0):
            raise ValueError("path has repeated consecutive points (zero-length segment)")
        if yaw is None or curvature is None:
            yaw_fd, curv_fd = polyline_heading_and_curvature(x, y)
            yaw = yaw_fd if yaw is None else yaw
            curvature = curv_fd if curvature is None else curvature
        n = x.size
        self.s = s
        self.x = x
        self.y = y
        self.yaw = np.unwrap(np.asarray(yaw, dtype=float))
        self.curvature = np.asarray(curvature, dtype=float)
        self.speed = np.zeros(n) if speed is None else np.asarray(speed, dtype=float)
        self.acceleration = np.zeros(n) if acceleration is None else np.asarray(acceleration, dtype=float)
        for name in ("yaw", "curvature", "speed", "acceleration"):
            arr = getattr(self, name)
            if arr.shape != (n,):
                raise ValueError(f"path {name} must have {n} values, got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"path {name} must be finite")
        self._seg_dx = np.diff(x)
        self._seg_dy = np.diff(y)
        self._seg_len2 = self._seg_dx**2 + self._seg_dy**2
        # Python copies for sampling one arc length: numpy's per-call cost on scalars is most of
        # a step's preview otherwise. The arrays are the path's; it is not changed after this.
        self._lists = {name: getattr(self, name).tolist()
                       for name in ("s", "x", "y", "yaw", "curvature", "speed", "acceleration")}
        self._abs_curvature = np.abs(self.curvature).tolist()

    @property
    def length_m(self) -> float:
        return float(self.s[-1])

    def __len__(self) -> int:
        return int(self.s.size)

    # -- sampling ---------------------------------------------------------------------------------
    def sample(self, arc_length_m: float | np.ndarray) -> dict[str, np.ndarray]:
        """Linearly interpolated path values at arc lengths (clamped to the path's ends)."""
        s = np.clip(np.asarray(arc_length_m, dtype=float), 0.0, self.length_m)
        return {
            "x": np.interp(s, self.s, self.x),
            "y": np.interp(s, self.s, self.y),
            "yaw": np.interp(s, self.s, self.yaw),
            "curvature": np.interp(s, self.s, self.curvature),
            "speed": np.interp(s, self.s, self.speed),
            "acceleration": np.interp(s, self.s, self.acceleration),
            "s": s,
        }

    def point_at(self, arc_length_m: float) -> PathPoint:
        """The path's state at one arc length (clamped to the ends); the numbers of
        :meth:`sample` at that arc length."""
        s, j = self._bracket(arc_length_m)
        if s != s:
            return PathPoint(s, s, s, s, s, s, s)
        v = self._lists
        xp = v["s"]
        return PathPoint(
            s, _interp(s, j, xp, v["x"]), _interp(s, j, xp, v["y"]),
            wrap_angle(_interp(s, j, xp, v["yaw"])), _interp(s, j, xp, v["curvature"]),
            _interp(s, j, xp, v["speed"]), _interp(s, j, xp, v["acceleration"]),
        )

    def curvature_at(self, arc_length_m: float) -> float:
        """The path's curvature at one arc length (clamped to the ends), as :meth:`point_at`."""
        s, j = self._bracket(arc_length_m)
        return s if s != s else _interp(s, j, self._lists["s"], self._lists["curvature"])

    def max_abs_curvature(self, start_m: float, end_m: float) -> float:
        """Largest |curvature| over arc lengths [start_m, end_m] (clamped to the path): the
        interpolated ends and the path's points between them."""
        arc = self._lists["s"]
        start = min(max(start_m, 0.0), arc[-1])
        end = min(max(end_m, start), arc[-1])
        # NaN propagates as from numpy's max (a NaN end makes the end curvature NaN, whatever
        # lies between).
        ends = float_ops.maximum(abs(self.curvature_at(start)), abs(self.curvature_at(end)))
        inner = self._abs_curvature[bisect.bisect_right(arc, start):bisect.bisect_left(arc, end)]
        return max(ends, max(inner) if inner else 0.0)

    def _bracket(self, arc_length_m: float) -> tuple[float, int]:
        """The arc length clamped to the path and its segment for :func:`_interp`."""
        s = float_ops.clip(float(arc_length_m), 0.0, self.length_m)
        return s, bisect.bisect_right(self._lists["s"], s) - 1

    # -- projection -------------------------------------------------------------------------------
    def project(
        self,
        x: float,
        y: float,
        yaw: float,
        hint_arc_length_m: float | None = None,
        search_back_m: float = DEFAULT_SEARCH_BACK_M,
        search_ahead_m: float = DEFAULT_SEARCH_AHEAD_M,
    ) -> Projection:
        """Project a pose onto the path.

        With ``hint_arc_length_m`` (the last match) only segments within
        [hint - search_back, hint + search_ahead] are searched, so a path that comes back near
        itself cannot capture the projection; without a hint the whole path is searched.
        """
        if hint_arc_length_m is None:
            lo, hi = 0, self.s.size - 1
        else:
            # bisect on the list: np.searchsorted's indices (a NaN hint, too, gives the same window).
            arc = self._lists["s"]
            lo = bisect.bisect_right(arc, hint_arc_length_m - search_back_m) - 1
            hi = bisect.bisect_left(arc, hint_arc_length_m + search_ahead_m) + 1
            lo = max(lo, 0)
            hi = min(max(hi, lo + 1), self.s.size - 1)
        px = x - self.x[lo:hi]
        py = y - self.y[lo:hi]
        dx = self._seg_dx[lo:hi]
        dy = self._seg_dy[lo:hi]
        t = ((px * dx + py * dy) / self._seg_len2[lo:hi]).clip(0.0, 1.0)
        dist2 = (px - t * dx) ** 2 + (py - t * dy) ** 2
        k = int(dist2.argmin())
        i = lo + k
        frac = float(t[k])
        seg_len = math.sqrt(self._seg_len2[i])
        v = self._lists
        s = v["s"][i] + frac * seg_len
        # Signed offset: cross product of the segment direction with the vector to the pose.
        cross = (dx[k] * py[k] - dy[k] * px[k]) / seg_len
        beyond = (i == 0 and frac <= 0.0) or (i == self.s.size - 2 and frac >= 1.0)
        if beyond:
            # Past an end: the offset perpendicular to the end tangent, not the distance.
            end = 0 if i == 0 and frac <= 0.0 else self.s.size - 1
            heading = self.yaw[end]
            ex, ey = x - self.x[end], y - self.y[end]
            cross = -math.sin(heading) * ex + math.cos(heading) * ey
        # Python floats (the same operations as on numpy's): wrap_angle of a float is cheaper.
        yaws, curvatures = v["yaw"], v["curvature"]
        path_yaw = yaws[i] + frac * (yaws[i + 1] - yaws[i])
        curvature = curvatures[i] + frac * (curvatures[i + 1] - curvatures[i])
        return Projection(
            arc_length_m=s,
            lateral_deviation_m=float(cross),
            heading_error_rad=float(wrap_angle(yaw - path_yaw)),
            curvature_1pm=float(curvature),
            segment_index=i,
            beyond_end=bool(beyond),
        )

    def point_in_body_frame(
        self, arc_length_m: float, x: float, y: float, yaw: float, *, extrapolate: bool = False
    ) -> tuple[float, float]:
        """The path point at ``arc_length_m`` in the vehicle frame at pose (x, y, yaw).

        Its y component at s + L_eff is the preview deviation y_L2 of the paper (section 2),
        with REP-103 sign (positive when the path ahead lies to the vehicle's left). With
        ``extrapolate`` an arc length beyond an end continues along that end's tangent (see
        :meth:`position_at`) instead of being clamped.
        """
        px, py = self.position_at(arc_length_m) if extrapolate else self._clamped_position(arc_length_m)
        ex, ey = px - x, py - y
        c, s = math.cos(yaw), math.sin(yaw)
        return c * ex + s * ey, -s * ex + c * ey

    def _clamped_position(self, arc_length_m: float) -> tuple[float, float]:
        s, j = self._bracket(arc_length_m)
        if s != s:
            return s, s
        v = self._lists
        return _interp(s, j, v["s"], v["x"]), _interp(s, j, v["s"], v["y"])

    def position_at(self, arc_length_m: float) -> tuple[float, float]:
        """Position at an arc length; beyond an end, straight on along the end's tangent.

        A preview point L_eff ahead thus stays L_eff ahead when the vehicle nears the path's end,
        instead of sliding back onto the last point (which would shorten the real preview distance
        under a controller that still divides by L_eff).
        """
        if 0.0 <= arc_length_m <= self.length_m:
            return self._clamped_position(arc_length_m)
        end = 0 if arc_length_m < 0.0 else self.s.size - 1
        beyond = arc_length_m - self.s[end]
        heading = self.yaw[end]
        return (
            float(self.x[end] + beyond * math.cos(heading)),
            float(self.y[end] + beyond * math.sin(heading)),
        )

    def distance_to_polyline(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Euclidean distance of each query point to the whole polyline (global, not hinted)."""
        px = np.asarray(px, dtype=float)[:, None]
        py = np.asarray(py, dtype=float)[:, None]
        rx = px - self.x[None, :-1]
        ry = py - self.y[None, :-1]
        t = np.clip((rx * self._seg_dx + ry * self._seg_dy) / self._seg_len2, 0.0, 1.0)
        d2 = (rx - t * self._seg_dx) ** 2 + (ry - t * self._seg_dy) ** 2
        return np.sqrt(d2.min(axis=1))
