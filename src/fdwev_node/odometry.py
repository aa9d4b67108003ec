"""The planar pose and body twist of a nav_msgs/Odometry, with a check for non-finite fields.

The graph's odometry readers (preview, tracker, chassis, the planner on a replan) subscribe to
``vehicle/odom`` raw and decode only the fields they read from the CDR bytes
(:meth:`OdometrySample.from_cdr`): rclpy's decode of the whole message into Python objects (two
36-element covariances, a dozen nested messages) was the costliest step of a lockstep callback.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from typing import Any

from nav_msgs.msg import Odometry

from fdwev_common.scenario import Pose2D
from fdwev_node.cdr import cdr_body, decode_or_report


@dataclasses.dataclass(frozen=True)
class OdometrySample:
    """The fields of a nav_msgs/Odometry the graph's nodes read, as published (unchecked):
    the header stamp, the planar part of the pose (in the odometry's frame) and of the twist (in
    base_link)."""

    stamp_ns: int
    x_m: float
    y_m: float
    #: The orientation quaternion (x, y, z, w).
    orientation: tuple[float, float, float, float]
    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float

    @classmethod
    def from_msg(cls, msg: Odometry) -> OdometrySample:
        p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        return cls(int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec),
                   p.x, p.y, (q.x, q.y, q.z, q.w), t.linear.x, t.linear.y, t.angular.z)

    @classmethod
    def from_cdr(cls, data: bytes) -> OdometrySample:
        """Decode the serialised message (as a raw subscription gets it): the header stamp, the
        two frame-id strings (their lengths place what follows), then the pose, its covariance
        (36 doubles, skipped) and the twist. ValueError for bytes that are no Odometry."""
        order, body = cdr_body(data)
        if len(body) < 16:
            raise ValueError(f"a {len(data)}-byte message is no nav_msgs/Odometry")
        try:
            sec, nanosec, frame_len = struct.unpack_from(order + "iII", body, 0)
            offset = 12 + frame_len  # header.frame_id: length (with its NUL), bytes
            offset += -offset % 4
            (child_len,) = struct.unpack_from(order + "I", body, offset)
            offset += 4 + child_len  # child_frame_id
            offset += -offset % 8  # doubles are 8-aligned
            x, y, _z, qx, qy, qz, qw = struct.unpack_from(order + "7d", body, offset)
            offset += (7 + 36) * 8  # pose.pose, pose.covariance
            vx, vy, _vz, _wx, _wy, wz = struct.unpack_from(order + "6d", body, offset)
        except struct.error:
            raise ValueError(f"a {len(data)}-byte message is too short for the nav_msgs/Odometry its "
                             "string lengths describe") from None
        if sec < 0 or nanosec >= 1_000_000_000:
            raise ValueError(f"odometry stamp {sec} s {nanosec} ns is no valid time")
        return cls(sec * 1_000_000_000 + nanosec, x, y, (qx, qy, qz, qw), vx, vy, wz)


@dataclasses.dataclass(frozen=True)
class PlanarOdometry:
    """The pose in the odometry's frame and the twist in base_link."""

    pose: Pose2D
    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float


def quaternion_yaw(q: Any) -> float:
    """The rotation about z of a geometry_msgs/Quaternion (its yaw, for a planar pose)."""
    return _yaw(q.x, q.y, q.z, q.w)


def _yaw(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


#: The Odometry fields :func:`planar_odometry` reads, in its order.
_PLANAR_FIELDS = (
    "pose.position.x", "pose.position.y", "pose.orientation.x", "pose.orientation.y",
    "pose.orientation.z", "pose.orientation.w", "twist.linear.x", "twist.linear.y", "twist.angular.z",
)


def planar_odometry(odom: OdometrySample) -> PlanarOdometry:
    """Pose in the map frame and twist in base_link; raises ValueError naming non-finite fields."""
    qx, qy, qz, qw = odom.orientation
    raw = (odom.x_m, odom.y_m, qx, qy, qz, qw, odom.vx_mps, odom.vy_mps, odom.yaw_rate_radps)
    if not all(map(math.isfinite, raw)):  # names only for a bad sample: this runs every step
        bad = [name for name, value in zip(_PLANAR_FIELDS, raw, strict=True) if not math.isfinite(value)]
        raise ValueError("odometry has non-finite " + ", ".join(bad))
    return PlanarOdometry(Pose2D(odom.x_m, odom.y_m, _yaw(qx, qy, qz, qw)), odom.vx_mps, odom.vy_mps,
                          odom.yaw_rate_radps)


def decode_odometry(node: Any, data: bytes) -> tuple[OdometrySample | None, str]:
    """A raw odometry subscription's bytes as a sample, or (None, why) for bytes that are no
    plain-CDR nav_msgs/Odometry (:func:`fdwev_node.cdr.decode_or_report`)."""
    return decode_or_report(node, OdometrySample.from_cdr, data, "odometry")
