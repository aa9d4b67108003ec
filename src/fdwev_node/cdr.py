"""Decoding a message's CDR bytes from the message's own field layout, for raw subscriptions.

The lockstep's per-step inputs (WheelStates, PreviewState, SteeringCommand, WheelCommand) are
read from raw subscriptions: rclpy's decode builds the message in C and then converts every field
to Python (a numpy array per fixed-size array), which cost more than the reader's own work.
:class:`CdrDecoder` reads the layout of a message class once (its ``SLOT_TYPES``: the types
rosidl generated from the ``.msg`` file, nested messages included), merges the runs of
fixed-size fields whose CDR alignment is known in advance into one ``struct`` format each, and
decodes bytes into a :func:`collections.namedtuple` of the message's field names (nested
messages nested, fixed-size arrays as tuples of Python numbers, strings as ``str``): the same
values a reader gets from rclpy's message, read the same way (``msg.header.stamp.sec``).

Plain CDR only (XCDR1, little- or big-endian encapsulation, as ROS 2's rmw publishes): 8-byte
fields are 8-aligned relative to the end of the 4-byte encapsulation header. Supported fields:
numbers, booleans, octets, fixed-size arrays of them, unbounded strings and nested messages;
a message with other fields (sequences, bounded or wide strings) is refused when the decoder is
built, naming the field.
"""

from __future__ import annotations

import collections
import operator
import struct
from collections.abc import Callable
from typing import Any, TypeVar

from rosidl_parser import definition

from fdwev_node.topics import message_class

T = TypeVar("T")

#: The byte order of each plain-CDR encapsulation (the first two bytes: little-, big-endian).
_BYTE_ORDERS = {b"\x00\x01": "<", b"\x00\x00": ">"}
_ENCAPSULATION_BYTES = 4
#: ``struct`` codes of the basic types (CDR aligns each to its own size).
_BASIC_CODES = {
    "double": "d", "float": "f", "boolean": "?", "octet": "B",
    "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
    "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q",
}
_FIXED, _ALIGN, _STRING = 0, 1, 2


def _is_number_array(slot_type: Any) -> bool:
    return (isinstance(slot_type, definition.Array) and isinstance(slot_type.value_type, definition.BasicType)
            and slot_type.value_type.typename in _BASIC_CODES)


class _LayoutBuilder:
    """Flattens a message class into read operations and the field positions in the flat values.

    Tracks what is known of the read offset (``offset % modulus == residue``) so that padding is
    written into the struct format where it is known, and left to the read where a string before
    makes it depend on the bytes.
    """

    def __init__(self) -> None:
        self.operations: list[tuple[int, Any]] = []
        self.value_count = 0
        self._format = ""
        self._modulus, self._residue = 8, 0

    def message(self, cls: type, where: str) -> Callable[[tuple[Any, ...]], Any]:
        """The builder of ``cls`` from the flat values (after the fields' operations are added)."""
        names = list(cls.get_fields_and_field_types())
        getters = [self._field(slot_type, f"{where}.{name}")
                   for name, slot_type in zip(names, cls.SLOT_TYPES, strict=True)]
        record = collections.namedtuple(cls.__name__, names)  # type: ignore[misc]

        def build(values: tuple[Any, ...]) -> Any:
            return record(*[get(values) for get in getters])

        if cls.__module__.startswith("builtin_interfaces.") and cls.__name__ == "Time":
            return _valid_time(build, where)
        return build

    def _field(self, slot_type: Any, where: str) -> Callable[[tuple[Any, ...]], Any]:
        if isinstance(slot_type, definition.BasicType) and slot_type.typename in _BASIC_CODES:
            return operator.itemgetter(self._fixed(_BASIC_CODES[slot_type.typename], 1))
        if _is_number_array(slot_type):
            first = self._fixed(_BASIC_CODES[slot_type.value_type.typename], slot_type.size)
            return operator.itemgetter(slice(first, first + slot_type.size))
        if isinstance(slot_type, definition.UnboundedString):
            self._flush()
            self.operations.append((_STRING, None))
            self._modulus, self._residue = 1, 0  # the string's length moves what follows
            self.value_count += 1
            return operator.itemgetter(self.value_count - 1)
        if isinstance(slot_type, definition.NamespacedType):
            return self.message(message_class("/".join([*slot_type.namespaces, slot_type.name])), where)
        raise TypeError(f"{where}: a {type(slot_type).__name__} field is not decoded from CDR here")

    def _fixed(self, code: str, count: int) -> int:
        """Add ``count`` values of ``code``; the index of the first one in the flat values."""
        size = struct.calcsize(code)
        if self._modulus % size == 0:
            pad = -self._residue % size
            self._format += "x" * pad
        else:  # the offset's alignment depends on the bytes: align when reading
            self._flush()
            self.operations.append((_ALIGN, size))
            self._modulus, pad = size, 0
            self._residue = 0
        self._format += f"{count}{code}" if count > 1 else code
        self._residue = (self._residue + pad + count * size) % self._modulus
        self.value_count += count
        return self.value_count - count

    def _flush(self) -> None:
        if self._format:
            self.operations.append((_FIXED, self._format))
            self._format = ""

    def finish(self) -> list[tuple[int, Any]]:
        self._flush()
        return self.operations


def _valid_time(build: Callable[[tuple[Any, ...]], Any], where: str) -> Callable[[tuple[Any, ...]], Any]:
    """``build`` of a builtin_interfaces/Time that refuses a time no stamp can be (before 1970, or
    nanoseconds of a second or more, which would alias another step's stamp)."""

    def build_time(values: tuple[Any, ...]) -> Any:
        time = build(values)
        if time.sec < 0 or time.nanosec >= 1_000_000_000:
            raise ValueError(f"{where} {time.sec} s {time.nanosec} ns is no valid time")
        return time

    return build_time


class CdrDecoder:
    """Decodes the CDR bytes of one message class (see the module docstring)."""

    def __init__(self, cls: type) -> None:
        builder = _LayoutBuilder()
        self._build = builder.message(cls, cls.__name__)
        operations = builder.finish()
        self._name = cls.__name__
        self._operations = {
            order: [(kind, struct.Struct(order + arg) if kind == _FIXED else arg) for kind, arg in operations]
            for order in _BYTE_ORDERS.values()
        }
        self._length = {order: struct.Struct(order + "I") for order in _BYTE_ORDERS.values()}

    def decode(self, data: bytes) -> Any:
        """The message in ``data``; ValueError for bytes that are not a plain-CDR message of this
        class (another encapsulation, cut short, a string without its terminating NUL or not UTF-8,
        a time before 1970 or with a second's nanoseconds or more)."""
        order, body = cdr_body(data)
        operations, length = self._operations[order], self._length[order]
        values: list[Any] = []
        offset = 0
        try:
            for op, arg in operations:
                if op == _FIXED:
                    values += arg.unpack_from(body, offset)
                    offset += arg.size
                elif op == _ALIGN:
                    offset += -offset % arg
                else:
                    offset += -offset % 4
                    (size,) = length.unpack_from(body, offset)
                    offset += 4
                    end = offset + size
                    if size == 0 or end > len(body) or body[end - 1] != 0:
                        raise ValueError(f"a {len(data)}-byte message has no NUL-terminated string of "
                                         f"{size} bytes at {offset} (no {self._name})")
                    values.append(str(body[offset:end - 1], "utf-8"))
                    offset = end
        except struct.error:
            raise ValueError(f"a {len(data)}-byte message is too short for the {self._name} its "
                             "field layout describes") from None
        return self._build(tuple(values))


class CdrTemplate:
    """A message's CDR bytes (plain little-endian CDR, as rclpy serialises) with the values of
    some of its fields written in per publish: a publisher of bytes skips rclpy's conversion of
    the whole message from Python.

    Built from a message whose other fields (frames, covariances, constants) stay as they are, and
    the dotted names of the fields that change (``header.stamp.sec``, ``transforms[2].transform.
    rotation.z``; numbers or fixed-size arrays of numbers; strings and sequence lengths are fixed by
    the template). :meth:`encode` takes their values in that order, each array spread into its
    elements, and gives the bytes ``serialize_message`` gives for the message with those values
    (alignment padding zeroed; rclpy's is whatever its buffer held).
    """

    def __init__(self, msg: Any, fields: list[str]) -> None:
        from rclpy.serialization import serialize_message

        places: dict[str, tuple[int, str]] = {}
        covered: list[tuple[int, int]] = []
        end = _place_fields(msg, "", 0, places, covered)
        data = bytearray(serialize_message(msg))
        if bytes(data[:2]) != b"\x00\x01" or end != len(data) - _ENCAPSULATION_BYTES:
            raise TypeError(f"{type(msg).__name__}: rclpy's CDR bytes do not follow the field layout")
        self._template = bytearray(len(data))  # padding zero: rclpy leaves it undefined
        self._template[:_ENCAPSULATION_BYTES] = data[:_ENCAPSULATION_BYTES]
        for start, stop in covered:
            at = slice(_ENCAPSULATION_BYTES + start, _ENCAPSULATION_BYTES + stop)
            self._template[at] = data[at]
        missing = [name for name in fields if name not in places]
        if missing:
            raise KeyError(f"{type(msg).__name__} has no number field {', '.join(missing)}")
        # Adjacent fields in the given order are written by one struct each.
        groups: list[tuple[int, str]] = []
        for name in fields:
            offset, code = places[name]
            if groups and groups[-1][0] + struct.calcsize("<" + groups[-1][1]) == offset:
                groups[-1] = (groups[-1][0], groups[-1][1] + code)
            else:
                groups.append((offset, code))
        # One struct code per value (an array's code repeated), so a group takes len(code) values.
        self._writes = [(struct.Struct("<" + code), _ENCAPSULATION_BYTES + offset, len(code))
                        for offset, code in groups]
        self._value_count = sum(count for _, _, count in self._writes)
        self._buffer = bytearray(self._template)

    def encode(self, *values: Any) -> bytes:
        """The message's bytes with ``values`` (the fields' values in their order, arrays spread)."""
        if len(values) != self._value_count:
            raise ValueError(f"{len(values)} values for the template's {self._value_count}")
        buffer, at = self._buffer, 0
        for writer, offset, count in self._writes:
            writer.pack_into(buffer, offset, *values[at:at + count])
            at += count
        return bytes(buffer)


#: Templates one CdrTemplates keeps (the oldest goes first); a graph uses a handful.
MAX_TEMPLATES = 16


class CdrTemplates:
    """The :class:`CdrTemplate` of one message for each value of its string fields (a frame id, a
    controller's name), built on first use: ``template_message(*strings)`` makes the message with
    those strings (its other constant fields set), ``fields`` are written per publish."""

    def __init__(self, template_message: Callable[..., Any], fields: list[str]) -> None:
        self._make = template_message
        self._fields = fields
        self._templates: dict[tuple[str, ...], CdrTemplate] = {}

    def encode(self, strings: tuple[str, ...], *values: Any) -> bytes:
        template = self._templates.get(strings)
        if template is None:
            if len(self._templates) >= MAX_TEMPLATES:
                # Strings from outside (a trajectory's frame id) must not grow the cache for ever.
                del self._templates[next(iter(self._templates))]
            template = self._templates[strings] = CdrTemplate(self._make(*strings), self._fields)
        return template.encode(*values)


def _place_fields(msg: Any, prefix: str, offset: int, places: dict[str, tuple[int, str]],
                  covered: list[tuple[int, int]]) -> int:
    """Walk ``msg``'s fields in CDR order from ``offset`` (of the body): each number field's
    (offset, struct code) into ``places`` by dotted name, every byte range that holds data into
    ``covered``; the offset after the message."""
    for name, slot_type in zip(msg.get_fields_and_field_types(), type(msg).SLOT_TYPES, strict=True):
        value, where = getattr(msg, name), f"{prefix}{name}"
        if isinstance(slot_type, definition.BasicType) and slot_type.typename in _BASIC_CODES:
            offset = _place_numbers(where, _BASIC_CODES[slot_type.typename], 1, offset, places, covered)
        elif _is_number_array(slot_type):
            code = _BASIC_CODES[slot_type.value_type.typename]
            offset = _place_numbers(where, code, slot_type.size, offset, places, covered)
        elif isinstance(slot_type, definition.UnboundedString):
            offset += -offset % 4
            size = 4 + len(value.encode("utf-8")) + 1
            covered.append((offset, offset + size))
            offset += size
        elif isinstance(slot_type, definition.NamespacedType):
            offset = _place_fields(value, f"{where}.", offset, places, covered)
        elif isinstance(slot_type, definition.AbstractSequence) and isinstance(
                slot_type.value_type, definition.NamespacedType):
            offset += -offset % 4
            covered.append((offset, offset + 4))
            offset += 4
            for index, element in enumerate(value):
                offset = _place_fields(element, f"{where}[{index}].", offset, places, covered)
        else:
            raise TypeError(f"{where}: a {type(slot_type).__name__} field is not encoded here")
    return offset


def _place_numbers(where: str, code: str, count: int, offset: int, places: dict[str, tuple[int, str]],
                   covered: list[tuple[int, int]]) -> int:
    size = struct.calcsize(code)
    offset += -offset % size
    places[where] = (offset, code * count)
    covered.append((offset, offset + size * count))
    return offset + size * count


def cdr_body(data: bytes) -> tuple[str, memoryview]:
    """The ``struct`` byte order of plain-CDR bytes and the body after the encapsulation header;
    ValueError for another encapsulation (XCDR2, a parameter list) or none."""
    order = _BYTE_ORDERS.get(bytes(data[:2]))
    if order is None or len(data) < _ENCAPSULATION_BYTES:
        raise ValueError(f"encapsulation 0x{bytes(data[:2]).hex()} is no plain CDR (only plain little- "
                         "or big-endian CDR is read)")
    return order, memoryview(data)[_ENCAPSULATION_BYTES:]


def decode_or_report(node: Any, decode: Callable[[bytes], T], data: bytes, what: str) -> tuple[T | None, str]:
    """``decode(data)``, or (None, why) for bytes it refuses with ValueError (logged at most once a
    second per node). The caller counts it as bad input and drops it: one such message from a
    foreign publisher never stops a node."""
    try:
        return decode(data), ""
    except ValueError as exc:
        reason = f"undecodable {what}: {exc}"
        node.get_logger().error(reason, throttle_duration_sec=1.0)
        return None, reason
