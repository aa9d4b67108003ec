"""Reading YAML configuration files into typed, validated dataclasses.

Every error names the file, the field and the reason, so a bad vehicle or scenario file fails at
start with a message a user can act on.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")
#: PyYAML's safe loader, libyaml's C implementation where PyYAML has it (every node reads the
#: scenario and vehicle files at its start; the pure-Python parser took a good part of it).
_SAFE_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class ConfigError(ValueError):
    """A configuration file is unreadable or a field in it is invalid."""

    def __init__(self, file: str | Path, field: str, reason: str) -> None:
        self.file = str(file)
        self.field = field
        self.reason = reason
        super().__init__(f"{self.file}: field '{field}': {reason}")


def read_yaml(file: str | Path) -> dict[str, Any]:
    """Load a YAML mapping; a missing file, a syntax error or a non-mapping raises ConfigError."""
    path = Path(file)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(path, "<file>", f"cannot be read ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(path, "<file>", f"is not UTF-8 text (byte {exc.object[exc.start]:#04x} at "
                          f"offset {exc.start})") from exc
    try:
        data = yaml.load(text, Loader=_SAFE_LOADER)
    except yaml.YAMLError as exc:
        raise ConfigError(path, "<file>", f"is not valid YAML ({exc})") from exc
    if not isinstance(data, dict):
        raise ConfigError(path, "<file>", "must hold a mapping at the top level")
    return data


def finite_float(value: Any, file: str | Path, field: str, *, positive: bool = False) -> float:
    """Convert a YAML scalar to a finite float (optionally > 0) or raise ConfigError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(file, field, f"must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ConfigError(file, field, f"must be finite, got {value!r}")
    if positive and number <= 0.0:
        raise ConfigError(file, field, f"must be positive, got {value!r}")
    return number


def dataclass_from_mapping(
    cls: type[T],
    mapping: Any,
    file: str | Path,
    section: str,
    *,
    positive: Callable[[str], bool] = lambda _name: False,
) -> T:
    """Build a dataclass of float fields from a mapping; unknown or missing keys are errors."""
    if not isinstance(mapping, Mapping):
        raise ConfigError(file, section, "must be a mapping")
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    unknown = set(mapping) - set(names)
    if unknown:
        raise ConfigError(file, f"{section}.{sorted(unknown)[0]}", "unknown field")
    values = {}
    for name in names:
        if name not in mapping:
            raise ConfigError(file, f"{section}.{name}", "is missing")
        values[name] = finite_float(mapping[name], file, f"{section}.{name}", positive=positive(name))
    return cls(**values)
