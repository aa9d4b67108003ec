"""The odometry readers' raw decode (fdwev_node.odometry.OdometrySample.from_cdr) gives exactly
the fields rclpy's full decode gives, whatever the frame ids (their lengths place the doubles
after them) and the byte order; bytes that are no Odometry are refused with a reason."""

from __future__ import annotations

import math

import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

from fdwev_node.odometry import OdometrySample, planar_odometry


def _odometry(frame_id: str, child_frame_id: str, x: float = 1.5) -> Odometry:
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = frame_id, child_frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 340_000_001
    p = msg.pose.pose
    p.position.x, p.position.y, p.position.z = x, -2.25, 9.0
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = 0.01, -0.02, 0.3, 0.95
    msg.pose.covariance[0] = 7.0  # a covariance between the pose and the twist must be skipped
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z = 8.125, 0.5, 4.0
    t.angular.x, t.angular.y, t.angular.z = 3.0, 2.0, -0.75
    return msg


@pytest.mark.parametrize("frame_id, child_frame_id", [
    ("", ""), ("odom", "base_link"), ("a", "bc"), ("abc", "abcdefg"), ("map_frame_1", "x"),
])
def test_raw_decode_equals_the_full_decode_for_any_frame_ids(frame_id: str, child_frame_id: str) -> None:
    msg = _odometry(frame_id, child_frame_id)
    decoded = OdometrySample.from_cdr(serialize_message(msg))
    assert decoded == OdometrySample.from_msg(msg)
    assert decoded.stamp_ns == 12_340_000_001
    assert (decoded.x_m, decoded.vx_mps, decoded.yaw_rate_radps) == (1.5, 8.125, -0.75)


def test_big_endian_cdr_decodes_like_little_endian() -> None:
    little = serialize_message(_odometry("odom", "base_link"))
    body = little[4:]
    # The same message in big-endian CDR: every field swapped where it sits (alignment is the same).
    swapped = bytearray(body)
    offsets = [(0, 4), (4, 4), (8, 4)]
    child_at = 12 + int.from_bytes(body[8:12], "little")
    child_at += -child_at % 4
    offsets.append((child_at, 4))
    doubles_at = child_at + 4 + int.from_bytes(body[child_at:child_at + 4], "little")
    doubles_at += -doubles_at % 8
    offsets += [(doubles_at + 8 * i, 8) for i in range(7 + 36 + 6 + 36)]
    for at, size in offsets:
        swapped[at:at + size] = body[at:at + size][::-1]
    big = b"\x00\x00\x00\x00" + bytes(swapped)
    assert OdometrySample.from_cdr(big) == OdometrySample.from_cdr(little)


def test_non_finite_fields_are_named_by_the_planar_odometry() -> None:
    sample = OdometrySample.from_cdr(serialize_message(_odometry("odom", "base_link", x=math.nan)))
    with pytest.raises(ValueError, match=r"odometry has non-finite pose\.position\.x"):
        planar_odometry(sample)


@pytest.mark.parametrize("data, reason", [
    (b"", "no plain CDR"),
    (b"\x00\x07\x00\x00" + bytes(40), "encapsulation 0x0007 is no plain CDR"),
    (b"\x00\x01\x00\x00" + bytes(6), "a 10-byte message is no nav_msgs/Odometry"),
    (serialize_message(_odometry("odom", "base_link"))[:100], "too short for the nav_msgs/Odometry"),
    (b"\x00\x01\x00\x00\xff\xff\xff\xff" + bytes(600), "no valid time"),
], ids=["empty", "xcdr2", "ten_bytes", "cut_short", "negative_stamp"])  # rclpy's padding bytes vary
def test_bytes_that_are_no_odometry_are_refused_with_a_reason(data: bytes, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        OdometrySample.from_cdr(data)
