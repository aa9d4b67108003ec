"""The raw readers' decoder built from a message's own field layout (fdwev_node.cdr.CdrDecoder)
gives exactly the values rclpy's deserialize_message gives, for random values and strings of every
length (a string's length moves the alignment of what follows), in either byte order; bytes that
are no plain-CDR message of the class are refused with ValueError, never another exception."""

from __future__ import annotations

import random
import string
from typing import Any

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from fdwev_msgs.msg import PreviewState, SteeringCommand, WheelCommand, WheelStates
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu
from tf2_msgs.msg import TFMessage

from fdwev_msgs_py.bag_types import fdwev_typestore
from fdwev_node.cdr import CdrDecoder, decode_or_report

#: The lockstep's raw-read inputs, and two standard messages with nested fields and long arrays.
CLASSES = [WheelStates, PreviewState, SteeringCommand, WheelCommand, Odometry, Imu]
_INT_RANGES = {"int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1), "uint8": (0, 255)}


def _random_text(rng: random.Random) -> str:
    return "".join(rng.choice(string.ascii_letters + "_/é") for _ in range(rng.randrange(0, 12)))


def random_message(cls: type, rng: random.Random) -> Any:
    """A ``cls`` with every field random (nested messages too)."""
    msg = cls()
    if cls is Time:  # a valid time (the decoder refuses others: test below)
        return Time(sec=rng.randrange(0, 2**31), nanosec=rng.randrange(0, 1_000_000_000))
    for name, kind in msg.get_fields_and_field_types().items():
        if kind in ("double", "float"):
            value = rng.uniform(-1e6, 1e6)
            setattr(msg, name, value if kind == "double" else float(np.float32(value)))
        elif kind in _INT_RANGES:
            setattr(msg, name, rng.randint(*_INT_RANGES[kind]))
        elif kind == "string":
            setattr(msg, name, _random_text(rng))
        elif kind.startswith("double["):
            setattr(msg, name, np.array([rng.uniform(-1e6, 1e6) for _ in getattr(msg, name)]))
        elif "/" in kind:
            setattr(msg, name, random_message(type(getattr(msg, name)), rng))
        else:
            raise AssertionError(f"{cls.__name__}.{name}: no random value for {kind}")
    return msg


def assert_same(decoded: Any, expected: Any, where: str) -> None:
    """Every field of rclpy's message ``expected`` equals the decoded one (arrays element-wise,
    as Python numbers of the same value)."""
    for name in expected.get_fields_and_field_types():
        ours, theirs = getattr(decoded, name), getattr(expected, name)
        if hasattr(theirs, "get_fields_and_field_types"):
            assert_same(ours, theirs, f"{where}.{name}")
        elif isinstance(theirs, np.ndarray):
            assert isinstance(ours, tuple) and ours == tuple(theirs.tolist()), f"{where}.{name}"
        else:
            assert type(ours) is type(theirs) and ours == theirs, f"{where}.{name}: {ours!r} != {theirs!r}"


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_decode_equals_rclpy_deserialize_for_random_values(cls: type) -> None:
    rng = random.Random(cls.__name__)
    decoder = CdrDecoder(cls)
    for _ in range(200):
        data = serialize_message(random_message(cls, rng))
        assert_same(decoder.decode(data), deserialize_message(data, cls), cls.__name__)


@pytest.mark.parametrize("cls", [WheelStates, SteeringCommand], ids=lambda c: c.__name__)
def test_big_endian_cdr_decodes_like_little_endian(cls: type) -> None:
    rng = random.Random(1)
    typestore, name = fdwev_typestore(), f"fdwev_msgs/msg/{cls.__name__}"
    decoder = CdrDecoder(cls)
    for _ in range(20):
        little = serialize_message(random_message(cls, rng))
        big = typestore.serialize_cdr(typestore.deserialize_cdr(little, name), name, little_endian=False)
        assert big[:2] == b"\x00\x00"
        assert decoder.decode(big) == decoder.decode(little)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_bytes_cut_short_anywhere_are_refused_with_a_reason(cls: type) -> None:
    decoder = CdrDecoder(cls)
    data = serialize_message(random_message(cls, random.Random(2)))
    for length in range(len(data)):
        with pytest.raises(ValueError, match=r"no plain CDR|too short|no NUL-terminated"):
            decoder.decode(data[:length])


@pytest.mark.parametrize("garbage", [b"\x00\x07\x00\x00" + bytes(300), b"\x00\x03\x00\x00" + bytes(300), b""],
                         ids=["xcdr2", "parameter_list", "empty"])
def test_another_encapsulation_is_refused(garbage: bytes) -> None:
    with pytest.raises(ValueError, match="no plain CDR"):
        CdrDecoder(WheelCommand).decode(garbage)


def test_a_string_without_its_nul_or_not_utf8_is_refused() -> None:
    decoder = CdrDecoder(SteeringCommand)
    msg = SteeringCommand()
    msg.header.frame_id = "base_link"
    data = bytearray(serialize_message(msg))
    frame_end = 4 + 12 + len("base_link")  # encapsulation, stamp, length, the text, then the NUL
    assert data[frame_end] == 0
    data[frame_end] = ord("x")
    with pytest.raises(ValueError, match="no NUL-terminated"):
        decoder.decode(bytes(data))
    data[frame_end], data[frame_end - 1] = 0, 0xFF
    with pytest.raises(ValueError, match="utf-8"):
        decoder.decode(bytes(data))


@pytest.mark.parametrize(("sec", "nanosec"), [(-1, 0), (3, 1_000_000_000), (3, 2**32 - 1)])
def test_a_stamp_no_time_can_be_is_refused(sec: int, nanosec: int) -> None:
    """A stamp before 1970, or with a second's nanoseconds or more (it would alias another step's
    stamp), is refused like any undecodable bytes."""
    msg = WheelCommand()
    msg.header.stamp = Time(sec=sec, nanosec=nanosec)
    with pytest.raises(ValueError, match="no valid time"):
        CdrDecoder(WheelCommand).decode(serialize_message(msg))


def test_a_message_with_a_field_it_cannot_decode_is_refused_when_built() -> None:
    with pytest.raises(TypeError, match=r"TFMessage\.transforms: a UnboundedSequence field"):
        CdrDecoder(TFMessage)


class _Logger:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def error(self, line: str, throttle_duration_sec: float) -> None:
        self.lines.append(line)


class _Node:
    def __init__(self) -> None:
        self.logger = _Logger()

    def get_logger(self) -> _Logger:
        return self.logger


def test_decode_or_report_returns_the_reason_and_logs_it_instead_of_raising() -> None:
    node = _Node()
    decode = CdrDecoder(WheelStates).decode
    decoded, reason = decode_or_report(node, decode, b"\x00\x01\x00\x00\x01", "wheel states")
    assert decoded is None
    assert reason.startswith("undecodable wheel states: ") and "too short" in reason
    assert node.logger.lines == [reason]
    good = serialize_message(WheelStates())
    decoded, reason = decode_or_report(node, decode, good, "wheel states")
    assert decoded is not None and reason == ""
