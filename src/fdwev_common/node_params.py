"""Declaring ROS parameters with descriptors, ranges and validation (node side only).

Each node lists its tunables as :class:`ParamSpec` rows. :func:`declare_parameters` declares them
with a description and a range, and installs one callback that rejects out-of-range values,
unknown choices and non-finite numbers with a reason (``SetParametersResult.reason``), so that
``fdwev param set`` (or ``ros2 param set``) tells the user why instead of clamping silently.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

ParamValue = bool | int | float | str | list[float] | list[str]


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: name, default, description and its valid range or choices."""

    name: str
    default: ParamValue
    description: str
    min_value: float | None = None
    max_value: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False
    #: Extra validation: returns a reason string when the value is invalid, else None.
    check: Callable[[Any], str | None] | None = None

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += f" (one of: {', '.join(self.choices)})"
        desc = ParameterDescriptor(description=text, read_only=self.read_only)
        if self.min_value is not None or self.max_value is not None:
            lo = -math.inf if self.min_value is None else self.min_value
            hi = math.inf if self.max_value is None else self.max_value
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
        return desc

    def validate(self, value: Any) -> str | None:
        """The reason ``value`` is not acceptable, or None."""
        numbers = value if isinstance(value, (list, tuple)) else [value]
        for number in numbers:
            if isinstance(number, float) and not math.isfinite(number):
                return f"{self.name} must be finite, got {number}"
            if isinstance(number, (int, float)) and not isinstance(number, bool):
                if self.min_value is not None and number < self.min_value:
                    return f"{self.name} must be >= {self.min_value}, got {number}"
                if self.max_value is not None and number > self.max_value:
                    return f"{self.name} must be <= {self.max_value}, got {number}"
        if self.choices is not None and value not in self.choices:
            return f"{self.name} must be one of {list(self.choices)}, got {value!r}"
        if self.check is not None:
            return self.check(value)
        return None


def spec_from_field(
    config_cls: type,
    field: str,
    description: str,
    min_value: float | None = None,
    max_value: float | None = None,
    *,
    name: str | None = None,
    **kwargs: Any,
) -> ParamSpec:
    """A ParamSpec whose default is the default of a core's config dataclass field.

    The paper's value lives once, in the core; the node only adds description and range.
    """
    for f in dataclasses.fields(config_cls):
        if f.name == field:
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
            return ParamSpec(name or field, default, description, min_value, max_value, **kwargs)
    raise KeyError(f"{config_cls.__name__} has no field {field!r}")


class ParameterSet:
    """The declared parameters of one node, with validation and change notification."""

    def __init__(
        self,
        node: Node,
        specs: Iterable[ParamSpec],
        on_change: Callable[[dict[str, Any]], str | None] | None = None,
    ) -> None:
        """Declare every spec on ``node``; raise ValueError naming the parameter if an override
        given at start (``-p`` or a params file) is invalid.

        ``on_change`` receives the accepted new values after a successful set (only the changed
        ones) and may veto them by returning a reason.
        """
        self._node = node
        self._specs = {spec.name: spec for spec in specs}
        self._on_change = on_change
        self.values: dict[str, Any] = {}
        for spec in self._specs.values():
            value = node.declare_parameter(spec.name, spec.default, spec.descriptor()).value
            reason = spec.validate(value)
            if reason is not None:
                raise ValueError(f"node '{node.get_name()}': parameter {reason}")
            self.values[spec.name] = value
        node.add_on_set_parameters_callback(self._on_set)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def _on_set(self, params: Sequence[Parameter]) -> SetParametersResult:
        changes: dict[str, Any] = {}
        for param in params:
            spec = self._specs.get(param.name)
            if spec is None:
                continue  # e.g. use_sim_time: rclpy's own
            reason = spec.validate(param.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
            changes[param.name] = param.value
        if changes and self._on_change is not None:
            reason = self._on_change(changes)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        self.values.update(changes)
        return SetParametersResult(successful=True)
