"""The publishers' CDR templates (fdwev_node.cdr.CdrTemplate) give the bytes rclpy's
serialize_message gives for the same message, byte for byte outside the alignment padding (which
rclpy leaves as its buffer held it; the template's is zero, as rosbags writes it), for random
values of every field the graph's publishers write per step."""

from __future__ import annotations

import random
from typing import Any

import numpy as np
import pytest
from fdwev_msgs.msg import PreviewState, WheelCommand, WheelStates
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

from fdwev_control.tracker_node import STEERING_COMMAND_FIELDS, steering_command_template
from fdwev_msgs_py.bag_types import fdwev_typestore
from fdwev_node.cdr import MAX_TEMPLATES, CdrTemplate, CdrTemplates

STAMP = ["header.stamp.sec", "header.stamp.nanosec"]


def _tf() -> TFMessage:
    msg = TFMessage()
    for child in ("base_link", "wheel_fl", "wheel_rear_right"):  # lengths that move the alignment
        msg.transforms.append(_transform(child))
    return msg


def _transform(child: str) -> TransformStamped:
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = "odom", child
    t.transform.translation.z = 0.25
    return t


def _odometry() -> Odometry:
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
    msg.pose.covariance = np.arange(36, dtype=float)
    return msg


#: (template message, the fields written per publish).
CASES = {
    "Clock": (Clock(), ["clock.sec", "clock.nanosec"]),
    "Odometry": (_odometry(), [*STAMP, "pose.pose.position.x", "pose.pose.orientation.w",
                               "twist.twist.angular.z"]),
    "Imu": (Imu(header=_odometry().header), [*STAMP, "orientation.z", "linear_acceleration.y"]),
    "WheelStates": (WheelStates(), [*STAMP, "steering_angle_rad", "lateral_force_n"]),
    "WheelCommand": (WheelCommand(), [*STAMP, "steering_angle_rad", "torque_nm"]),
    "TFMessage": (_tf(), [f"transforms[{i}].{f}" for i in range(3)
                          for f in (*STAMP, "transform.translation.x", "transform.rotation.w")]),
    # The tracker's templates, one per controller name and mode: every string length moves the
    # alignment of the doubles after it.
    **{f"SteeringCommand-{name or 'none'}-{mode or 'none'}": (steering_command_template(name, mode),
                                                              STEERING_COMMAND_FIELDS)
       for name in ("", "cc", "mpc", "plugin7", "a_longer_name") for mode in ("", "front", "four_wheel")},
    **{f"PreviewState-{frame or 'none'}": (PreviewState(header=Header(frame_id=frame)),
                                           [*STAMP, "lateral_deviation_m", "preview_time_s"])
       for frame in ("", "map", "odom_x")},
}
_INT_RANGES = {"I": (0, 2**32 - 1), "i": (-2**31, 2**31 - 1)}


def _set(msg: Any, dotted: str, value: Any) -> None:
    *path, last = dotted.replace("[", ".").replace("]", "").split(".")
    for part in path:
        msg = msg[int(part)] if part.isdigit() else getattr(msg, part)
    setattr(msg, last, value)


def _random_values(msg: Any, fields: list[str], rng: random.Random) -> tuple[list[Any], list[Any]]:
    """(the values per field, the same spread as encode takes them)."""
    per_field, spread = [], []
    for name in fields:
        current = msg
        for part in name.replace("[", ".").replace("]", "").split("."):
            current = current[int(part)] if part.isdigit() else getattr(current, part)
        if isinstance(current, np.ndarray):
            value = [rng.uniform(-1e6, 1e6) for _ in current]
            per_field.append(np.array(value))
            spread += value
        elif isinstance(current, int):
            value = rng.randint(*_INT_RANGES["I" if "nanosec" in name else "i"])
            per_field.append(value)
            spread.append(value)
        else:
            value = rng.uniform(-1e6, 1e6)
            per_field.append(value)
            spread.append(value)
    return per_field, spread


@pytest.mark.parametrize("case", list(CASES))
def test_template_bytes_equal_serialize_message_outside_the_padding(case: str) -> None:
    template_msg, fields = CASES[case]
    template = CdrTemplate(template_msg, fields)
    rng = random.Random(case)
    typestore = fdwev_typestore()  # Jazzy's types and fdwev_msgs
    typename = f"{type(template_msg).__module__.split('.')[0]}/msg/{type(template_msg).__name__}"
    for _ in range(50):
        msg = deserialize_message(serialize_message(template_msg), type(template_msg))
        per_field, spread = _random_values(msg, fields, rng)
        for name, value in zip(fields, per_field, strict=True):
            _set(msg, name, value)
        ours, rclpy_bytes = template.encode(*spread), serialize_message(msg)
        assert deserialize_message(ours, type(msg)) == msg
        # rosbags writes zero padding: every byte equal.
        assert ours == typestore.serialize_cdr(typestore.deserialize_cdr(rclpy_bytes, typename), typename)
        assert len(ours) == len(rclpy_bytes)
        differing = [i for i, (a, b) in enumerate(zip(ours, rclpy_bytes, strict=True)) if a != b]
        assert all(ours[i] == 0 for i in differing)  # padding only


def test_a_field_the_template_does_not_have_or_a_wrong_value_count_is_refused() -> None:
    with pytest.raises(KeyError, match=r"has no number field header\.stamp\.secs"):
        CdrTemplate(Clock(), ["header.stamp.secs"])
    with pytest.raises(ValueError, match="1 values for the template's 2"):
        CdrTemplate(Clock(), ["clock.sec", "clock.nanosec"]).encode(1)


def test_templates_made_from_outside_strings_stay_few_and_still_encode_right() -> None:
    """A frame id from a foreign trajectory per plan must not grow the preview's cache for ever."""
    templates = CdrTemplates(lambda frame: PreviewState(header=Header(frame_id=frame)),
                             [*STAMP, "lateral_deviation_m"])
    for k in range(3 * MAX_TEMPLATES):
        data = templates.encode((f"frame{k}",), 7, 11, 0.25)
        msg = deserialize_message(data, PreviewState)
        assert (msg.header.frame_id, msg.header.stamp.sec, msg.lateral_deviation_m) == (f"frame{k}", 7, 0.25)
    assert len(templates._templates) <= MAX_TEMPLATES
