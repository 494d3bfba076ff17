"""Every value a message carries, inside its field's wire range: what makes a packing error impossible.

pymavlink packs with :mod:`struct`, which raises for an integer outside its C type or a finite float beyond float32.
A vehicle that flies somewhere absurd must still report it, so :func:`clamped` saturates each field to its type
(NaN in an integer field becomes 0, as "unknown"; NaN and ±inf stay in float fields, where MAVLink uses NaN as
"not given"). The link calls it only when a first pack fails, so the common case costs nothing.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

#: C type → (lowest, highest) value on the wire.
INTEGER_RANGES: dict[str, tuple[int, int]] = {
    "int8_t": (-(2**7), 2**7 - 1),
    "uint8_t": (0, 2**8 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}
FLOAT32_MAX = 3.4028234663852886e38
_INT64_LOW, _INT64_HIGH = INTEGER_RANGES["int64_t"]


def wire_int(value: float) -> int:
    """``value`` rounded to an integer for an integer field: NaN is 0 and anything beyond ±2⁶³ saturates there (the
    field's own range is applied by :func:`clamped`), so that an encoder never raises on what it is given."""
    number = float(value)
    if math.isnan(number):
        return 0
    if not -9.2e18 < number < 9.2e18:
        return _INT64_HIGH if number > 0.0 else _INT64_LOW
    return round(number)


def clamp_value(value: Any, field_type: str) -> Any:
    """``value`` saturated to ``field_type`` (a MAVLink C type); chars and unknown types unchanged."""
    if field_type in INTEGER_RANGES:
        low, high = INTEGER_RANGES[field_type]
        number = float(value)
        if math.isnan(number):
            return 0
        return int(min(max(number, low), high)) if math.isinf(number) else min(max(int(value), low), high)
    if field_type == "float":
        number = float(value)
        return number if not math.isfinite(number) else min(max(number, -FLOAT32_MAX), FLOAT32_MAX)
    return value


def clamped(message: mavlink2.MAVLink_message) -> mavlink2.MAVLink_message:
    """``message`` with every field inside its wire range (in place; returned for chaining)."""
    lengths = dict(zip(message.ordered_fieldnames, message.array_lengths))  # array_lengths are in wire order
    for name, field_type in zip(message.fieldnames, message.fieldtypes):
        length = lengths[name]
        value = getattr(message, name)
        if field_type == "char":
            continue
        if length:
            setattr(message, name, [clamp_value(x, field_type) for x in value])
        else:
            setattr(message, name, clamp_value(value, field_type))
    return message
