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

        return build

    def _field(self, slot_type: Any, where: str) -> Callable[[tuple[Any, ...]], Any]:
        if isinstance(slot_type, definition.BasicType) and slot_type.typename in _BASIC_CODES:
            return operator.itemgetter(self._fixed(_BASIC_CODES[slot_type.typename], 1))
        if (isinstance(slot_type, definition.Array) and isinstance(slot_type.value_type, definition.BasicType)
                and slot_type.value_type.typename in _BASIC_CODES):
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
        class (another encapsulation, cut short, a string without its terminating NUL or not UTF-8)."""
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
