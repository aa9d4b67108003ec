"""numpy's element-wise operations on Python floats, bit for bit.

The lockstep nodes' hot paths work on a handful of numbers per step, where numpy's per-call cost
is most of the work; these give the same bits as the numpy calls they replace (NaN and signed
zeros included), so a run's numbers do not change with the rewrite.
"""

from __future__ import annotations

from collections.abc import Iterable


def clip(value: float, low: float, high: float) -> float:
    """``np.clip(value, low, high)`` with bounds that are numbers: a NaN value passes, -0.0
    stays -0.0 at a 0.0 bound."""
    value = low if value < low else value
    return high if value > high else value


def maximum(a: float, b: float) -> float:
    """``np.maximum(a, b)``: ``b`` on a tie (so maximum(-0.0, 0.0) is 0.0); NaN propagates."""
    return a if a > b or a != a else b


def minimum(a: float, b: float) -> float:
    """``np.minimum(a, b)``: ``b`` on a tie; NaN propagates."""
    return a if a < b or a != a else b


def total(values: Iterable[float]) -> float:
    """``np.sum`` of a short (fewer than 8) float array: added in order from 0.0. (Python's own
    ``sum`` adds with compensation from 3.12 on, which gives other bits.)"""
    result = 0.0
    for value in values:
        result += value
    return result
