"""One check for every number read from outside (a world profile, a campaign spec, a parameter file): a real number,
finite unless infinity is allowed, within its bounds; else the caller's error type naming the field and the value."""

from __future__ import annotations

import math


def number(
    value: object,
    name: str,
    error: type[Exception] = ValueError,
    low: float = -math.inf,
    high: float = math.inf,
    allow_inf: bool = False,
) -> float:
    """``value`` as a float, or ``error`` saying what ``name`` must be and what it was (a bool is not a number)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{name} must be a number, got {value!r}")
    x = float(value)
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise error(f"{name} must be a finite number, got {value!r}")
    if not low <= x <= high:
        raise error(f"{name} must be in [{low:g}, {high:g}], got {value!r}")
    return x
