"""Documented ranges of a core's tunables, and the one check of a config against them.

Every core with tunables has a frozen config dataclass (defaults from the paper) and a
``PARAM_DOCS`` table ``{field: (description, min, max)}``. The node declares its parameters from
the table (``fdwev_common.node_support.config_specs``); the core checks a config against it
here, so a bad value is refused with the same range whether it comes from ROS or from code.
"""

from __future__ import annotations

import math
from typing import Any

#: ``{field: (description, min or None, max or None)}``; (None, None): not a number (no range).
ParamDocs = dict[str, tuple[str, float | None, float | None]]


def check_within_docs(config: Any, docs: ParamDocs, owner: str) -> None:
    """Raise ValueError naming ``owner.field`` for the first value outside its documented range.

    Fields documented with a range must be finite real numbers (not bools); fields documented
    without one (strings, flags, tables) are checked by their owner.
    """
    for name, (_text, low, high) in docs.items():
        if low is None and high is None:
            continue
        value = getattr(config, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{owner}.{name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{owner}.{name} must be finite, got {value}")
        if (low is not None and value < low) or (high is not None and value > high):
            lo = "-inf" if low is None else low
            hi = "inf" if high is None else high
            raise ValueError(f"{owner}.{name} must be within [{lo}, {hi}], got {value}")
