"""COMMAND_LONG and COMMAND_INT converted once into a typed command, as ArduPilot's ``handle_command_int_packet``
converts both into one form: four float parameters, the raw x, y, z (params 5–7), and for the commands that take a
place, a :class:`Location` in one unit and one altitude reference whatever frame carried it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

M = mavlink2
#: Commands whose params 5, 6, 7 are a location.
LOCATION_COMMANDS = frozenset({M.MAV_CMD_DO_REPOSITION, M.MAV_CMD_DO_SET_HOME})
RELATIVE_FRAMES = frozenset({M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})


@dataclass(frozen=True)
class Datum:
    """What a wire altitude is measured from: the local origin's altitude above mean sea level [m] (where the vehicle
    started: the seed frame's Z = 0) and home's height above that origin [m] (0 until a DO_SET_HOME moves home up or
    down). GLOBAL frames are above mean sea level; RELATIVE_ALT frames above home, as ArduPilot's."""

    origin_alt_m: float
    home_up_m: float = 0.0

    def up_m(self, alt_m: float, frame: int) -> float:
        """``alt_m`` in ``frame`` as a height above the local origin [m] (the seed frame's Z)."""
        return alt_m + self.home_up_m if frame in RELATIVE_FRAMES else alt_m - self.origin_alt_m


@dataclass(frozen=True)
class Location:
    """Latitude, longitude [deg] and altitude above the local origin [m] (the seed frame's Z; home's height until a
    DO_SET_HOME moves home); any of them may be what a client put there (NaN too)."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    @property
    def finite(self) -> bool:
        return math.isfinite(self.lat_deg) and math.isfinite(self.lon_deg) and math.isfinite(self.alt_m)

    @property
    def valid(self) -> bool:
        """Finite, latitude within ±90°, longitude within ±180° (ArduPilot's check_latlng)."""
        return self.finite and -90.0 <= self.lat_deg <= 90.0 and -180.0 <= self.lon_deg <= 180.0

    @property
    def unset(self) -> bool:
        """Latitude and longitude both 0: no location given (DO_SET_HOME then means "here")."""
        return self.lat_deg == 0.0 and self.lon_deg == 0.0

    @classmethod
    def from_int(cls, lat_e7: float, lon_e7: float, alt_m: float, frame: int, datum: Datum) -> Location:
        """From degE7 and an altitude in ``frame`` (GLOBAL: above mean sea level; RELATIVE_ALT: above home)."""
        return cls(lat_e7 * 1e-7, lon_e7 * 1e-7, datum.up_m(alt_m, frame))


@dataclass(frozen=True)
class CommandRequest:
    """One MAV_CMD: ``command``, param1..param4, the raw params 5–7 (``x``, ``y``, ``z``; COMMAND_INT's x, y as
    floats), the COMMAND_INT ``frame`` (None for COMMAND_LONG) and, for :data:`LOCATION_COMMANDS`, ``location``."""

    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    frame: int | None = None
    location: Location | None = None

    @classmethod
    def from_command_long(cls, m: mavlink2.MAVLink_command_long_message, datum: Datum) -> CommandRequest:
        """COMMAND_LONG: a location in degrees with an altitude above mean sea level (ArduPilot's reading of
        DO_SET_HOME)."""
        location = None
        if m.command in LOCATION_COMMANDS:
            location = Location(m.param5, m.param6, datum.up_m(m.param7, M.MAV_FRAME_GLOBAL))
        return cls(m.command, m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7, None, location)

    @classmethod
    def from_command_int(cls, m: mavlink2.MAVLink_command_int_message, datum: Datum) -> CommandRequest:
        """COMMAND_INT: degE7 and the altitude in its frame."""
        location = None
        if m.command in LOCATION_COMMANDS:
            location = Location.from_int(float(m.x), float(m.y), m.z, m.frame, datum)
        return cls(m.command, m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z, m.frame, location)


def integer(param: float) -> int:
    """A command parameter that carries an integer (a mode, a message id, flags): NaN, ±inf or a value beyond
    int32 is -1, which no handler accepts (a float parameter can hold anything a client puts in it)."""
    return int(param) if math.isfinite(param) and abs(param) < 2**31 else -1
