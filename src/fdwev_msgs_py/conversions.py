"""Conversions between fdwev_msgs / ROS messages and numpy arrays or core types."""

from __future__ import annotations

from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from fdwev_msgs.msg import ReferenceTrajectory, TrajectoryPoint, WheelCommand, WheelStates

from fdwev_common.path_geometry import ReferencePath

#: Wheel order of every 4-element array in the project's messages.
WHEEL_ORDER = ("FL", "FR", "RL", "RR")

_NS_PER_S = 1_000_000_000


def steering_command_rear(msg: Any) -> tuple[float, str]:
    """(rear_wheel_angle_rad, steering_mode) of a SteeringCommand. A message decoded from a bag
    recorded before these fields existed (:func:`fdwev_msgs_py.bag_types.typestore_for_bag`) has
    neither and gives (0.0, ""): a command without a mode, the front angle the equivalent one and
    the rear steered by the chassis' own mode, which is what the chassis did with it then."""
    return float(getattr(msg, "rear_wheel_angle_rad", 0.0)), str(getattr(msg, "steering_mode", ""))


def steering_command_refusal(msg: Any) -> str:
    """The tracker's reason for refusing to command a SteeringCommand's step; "" for a command
    (also for a message decoded from a bag recorded before the field existed)."""
    return str(getattr(msg, "refusal", ""))


def stamp_to_ns(stamp: Time) -> int:
    """A header stamp as integer nanoseconds (exact, for matching stamps across nodes)."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds (>= 0) as a header stamp."""
    if ns < 0:
        raise ValueError(f"a ROS stamp cannot be negative, got {ns} ns")
    return Time(sec=ns // _NS_PER_S, nanosec=ns % _NS_PER_S)


def stamp_to_s(stamp: Time) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def trajectory_to_msg(path: ReferencePath, stamp: Time, frame_id: str = "map") -> ReferenceTrajectory:
    """A ReferencePath as fdwev_msgs/ReferenceTrajectory."""
    msg = ReferenceTrajectory()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.points = [
        TrajectoryPoint(
            arc_length_m=float(s), x_m=float(x), y_m=float(y), yaw_rad=float(yaw),
            curvature_1pm=float(k), speed_mps=float(v), acceleration_mps2=float(a),
        )
        for s, x, y, yaw, k, v, a in zip(
            path.s, path.x, path.y, path.yaw, path.curvature, path.speed, path.acceleration,
            strict=True,
        )
    ]
    return msg


def trajectory_arrays(msg: ReferenceTrajectory) -> dict[str, np.ndarray]:
    """The columns of a ReferenceTrajectory as arrays (keys as ReferencePath's attributes)."""
    pts = msg.points
    return {
        "s": np.array([p.arc_length_m for p in pts], dtype=float),
        "x": np.array([p.x_m for p in pts], dtype=float),
        "y": np.array([p.y_m for p in pts], dtype=float),
        "yaw": np.array([p.yaw_rad for p in pts], dtype=float),
        "curvature": np.array([p.curvature_1pm for p in pts], dtype=float),
        "speed": np.array([p.speed_mps for p in pts], dtype=float),
        "acceleration": np.array([p.acceleration_mps2 for p in pts], dtype=float),
    }


def trajectory_from_msg(msg: ReferenceTrajectory) -> ReferencePath:
    """A ReferenceTrajectory as a ReferencePath; raises ValueError on an unusable trajectory
    (fewer than 2 points, non-finite values, repeated points)."""
    cols = trajectory_arrays(msg)
    return ReferencePath(
        cols["x"], cols["y"], yaw=cols["yaw"], curvature=cols["curvature"],
        speed=cols["speed"], acceleration=cols["acceleration"],
    )


def wheel_command_to_msg(steering_angle_rad: np.ndarray, torque_nm: np.ndarray, stamp: Time) -> WheelCommand:
    msg = WheelCommand()
    msg.header.stamp = stamp
    msg.header.frame_id = "base_link"
    msg.steering_angle_rad = np.asarray(steering_angle_rad, dtype=float).reshape(4)
    msg.torque_nm = np.asarray(torque_nm, dtype=float).reshape(4)
    return msg


def wheel_command_arrays(msg: Any) -> tuple[np.ndarray, np.ndarray]:
    """(steering angles, torques), each a float array of 4 in WHEEL_ORDER, of a WheelCommand (a
    message or a decoded one with the same fields)."""
    return np.array(msg.steering_angle_rad, dtype=float), np.array(msg.torque_nm, dtype=float)


WHEEL_STATE_FIELDS = (
    "steering_angle_rad",
    "angular_speed_radps",
    "torque_nm",
    "longitudinal_slip",
    "slip_angle_rad",
    "normal_load_n",
    "longitudinal_force_n",
    "lateral_force_n",
)


def wheel_states_arrays(msg: WheelStates) -> dict[str, np.ndarray]:
    return {name: np.array(getattr(msg, name), dtype=float) for name in WHEEL_STATE_FIELDS}
