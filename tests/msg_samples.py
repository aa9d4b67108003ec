"""Deterministic sample instances of every fdwev_msgs type, and a field-by-field comparison."""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any

import numpy as np

from fdwev_msgs_py.bag_types import fdwev_message_definitions

MESSAGE_TYPES = [name.rsplit("/", 1)[-1] for name in fdwev_message_definitions()]


def message_class(type_name: str, package: str = "fdwev_msgs") -> type:
    return getattr(importlib.import_module(f"{package}.msg"), type_name)


def _value_for(field_type: str, seed: int) -> Any:
    """A value of a rosidl field type (as in get_fields_and_field_types) derived from seed."""
    if field_type.startswith("sequence<"):
        inner = field_type[len("sequence<") : -1]
        return [_value_for(inner, seed + i) for i in range(3)]
    if "[" in field_type and field_type.endswith("]"):
        inner, size = field_type[:-1].split("[")
        values = [_value_for(inner, seed + i) for i in range(int(size))]
        return np.array(values) if inner in ("double", "float") else values
    if field_type in ("double", "float"):
        return 0.25 * seed + 0.125
    if field_type in ("int32", "int64", "uint8", "uint32", "int8", "int16", "uint16", "uint64"):
        return seed % 100
    if field_type == "boolean":
        return seed % 2 == 1
    if field_type == "string":
        return f"text-{seed}"
    package, name = field_type.split("/")
    return sample_message(message_class(name, package), seed)


def sample_message(cls: type, seed: int = 1) -> Any:
    msg = cls()
    for i, (name, field_type) in enumerate(cls.get_fields_and_field_types().items()):
        if field_type == "builtin_interfaces/Time":
            from builtin_interfaces.msg import Time

            setattr(msg, name, Time(sec=seed, nanosec=1000 * seed))
            continue
        setattr(msg, name, _value_for(field_type, seed + 7 * i))
    return msg


def as_plain(msg: Any) -> Any:
    """A message as nested dicts / lists of plain values (for equality checks)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: as_plain(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if dataclasses.is_dataclass(msg):  # a rosbags message
        return {
            f.name: as_plain(getattr(msg, f.name))
            for f in dataclasses.fields(msg)
            if f.name != "__msgtype__" and not f.name.isupper()  # skip type name and constants
        }
    if isinstance(msg, np.ndarray):
        return [as_plain(v) for v in msg.tolist()]
    if isinstance(msg, (list, tuple)):
        return [as_plain(v) for v in msg]
    if isinstance(msg, np.generic):
        return msg.item()
    return msg
