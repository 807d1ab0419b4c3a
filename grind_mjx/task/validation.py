"""Checks of config values that raise ValueError naming the field and the allowed values.

Every config's `validate()` is built from these, so each kind of value is checked, and its
error worded, in one place.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Sequence, Tuple


def finite(name: str, value: Any) -> None:
    """A real number (not a bool), finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def positive(name: str, value: Any) -> None:
    """A finite number > 0."""
    finite(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


def non_negative(name: str, value: Any) -> None:
    """A finite number >= 0."""
    finite(name, value)
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")


def integer_in(name: str, value: Any, low: int, high: int, unit: str = "") -> None:
    """An int (not a bool) in [low, high]; `unit` follows the interval in the message."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in [{low}, {high}]{unit}, got {value!r}")


def positive_integer(name: str, value: Any) -> None:
    """An int (not a bool) >= 1."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


def boolean(name: str, value: Any) -> None:
    """True or False."""
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be true or false, got {value!r}")


def pair_range(name: str, value: Any, positive_bounds: bool) -> None:
    """A pair (low, high) of finite numbers with low <= high; both > 0 if `positive_bounds`."""
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}")
    low, high = value
    (positive if positive_bounds else finite)(f"{name}[0]", low)
    (positive if positive_bounds else finite)(f"{name}[1]", high)
    if low > high:
        raise ValueError(f"{name} must have low <= high, got {value!r}")


def one_of(name: str, value: Any, allowed: Tuple[str, ...]) -> None:
    """`value` is one of `allowed`."""
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")


def part_weights(name: str, weights: Sequence[Any], parts: Sequence[str]) -> None:
    """One finite weight >= 0 per part, not all zero (the share of each part's episodes)."""
    ok = len(weights) == len(parts) and all(
        not isinstance(w, bool) and isinstance(w, numbers.Real) and math.isfinite(w) and w >= 0
        for w in weights) and sum(weights) > 0
    if not ok:
        raise ValueError(f"{name} must be {len(parts)} finite numbers >= 0, not all zero, one "
                         f"per part {list(parts)}; got {list(weights)}")
