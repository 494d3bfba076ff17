"""The parameter protocol (ArduPilot's GCS_Param): PARAM_REQUEST_LIST / READ / SET → PARAM_VALUE, and the
``--params`` file (MAVProxy's "NAME VALUE" lines).

:class:`ParameterStore` is pure (no socket): it holds the values, checks a change against the table of
:mod:`autopilot.parameter_table`, and encodes PARAM_VALUE with C-cast encoding (integers sent as their value converted
to float, type INT32). Whether a change is allowed while armed, and what it rebuilds, is the process's business.
"""

from __future__ import annotations

import os
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot.parameter_table import DEFINITIONS as AUTOPILOT_DEFINITIONS
from autopilot.parameter_table import ParameterError, check_value, default_values, settable_value
from sitl.world.sim_parameters import SIM_DEFINITIONS

M = mavlink2
#: The vehicle's parameter table: the autopilot's, then the simulator's SIM_* (as one ArduPilot SITL table).
DEFINITIONS = AUTOPILOT_DEFINITIONS + SIM_DEFINITIONS
BY_NAME = {d.name: d for d in DEFINITIONS}
INDEX: dict[str, int] = {d.name: i for i, d in enumerate(DEFINITIONS)}


#: Read-only to a ground station, kept in the ``--params`` file by the vehicle itself (AP_Stats' boot count).
KEPT_READ_ONLY = frozenset({"STAT_BOOTCNT"})


def vehicle_defaults() -> dict[str, float]:
    """Every parameter of the vehicle at its table default."""
    return default_values(DEFINITIONS)


def check_vehicle_value(name: str, value: float) -> float:
    """A value checked against the vehicle's table, range included (a ``--param`` flag); raises
    :class:`ParameterError` naming the reason."""
    if name in BY_NAME and BY_NAME[name].read_only:
        raise ParameterError(f"{name} is read-only (it describes the simulated vehicle)")
    return check_value(name, value, BY_NAME)


def settable_vehicle_value(name: str, value: float) -> float:
    """What the vehicle flies for a PARAM_SET or a ``--params`` line of ``value``: constrained into the range
    (:func:`autopilot.parameter_table.settable_value`); raises :class:`ParameterError` for an unknown or read-only
    name ("Param write denied", ArduPilot's words), a value that is not finite, or a fraction for an integer."""
    if name in BY_NAME and BY_NAME[name].read_only:
        raise ParameterError(f"Param write denied ({name}): read-only")
    return settable_value(name, value, BY_NAME)


def stored_value(name: str, value: float) -> float:
    """What the vehicle flies for a value its ``--params`` file keeps: as a PARAM_SET's
    (:func:`settable_vehicle_value`), and a value the vehicle keeps itself (:data:`KEPT_READ_ONLY`) checked in its
    range."""
    return check_value(name, value, BY_NAME) if name in KEPT_READ_ONLY else settable_vehicle_value(name, value)


def param_name(raw: bytes | str) -> str:
    """The name in a param_id field (NUL-padded to 16 bytes)."""
    text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else str(raw)
    return text.split("\x00", 1)[0].strip()


def load_params_file(path: Path) -> dict[str, float]:
    """Values from a "NAME VALUE" file (``#`` comments; commas allowed), as they were set (a value outside its range
    is kept: the vehicle flies it constrained, :func:`settable_vehicle_value`); read-only parameters (a MAVProxy
    ``param save`` lists them) are skipped. A missing file gives {}; a bad line raises ``ValueError`` naming the file
    and line, a bad name or value :class:`ParameterError`."""
    values: dict[str, float] = {}
    if not path.exists():
        return values
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.replace(",", " ").split()
        if len(parts) != 2:
            raise ValueError(f"{path}:{number}: expected 'NAME VALUE'")
        if parts[0] in BY_NAME and BY_NAME[parts[0]].read_only and parts[0] not in KEPT_READ_ONLY:
            continue
        try:
            value = float(parts[1])
            stored_value(parts[0], value)
            values[parts[0]] = value
        except ValueError as error:
            raise ValueError(f"{path}:{number}: {error}") from None
    return values


class ParameterStore:
    """The vehicle's parameter values; what a ground station has set (``stored``: the ``path`` file's values at start,
    then every accepted change) is saved to ``path`` (when given), as ArduPilot keeps set parameters in its storage.
    Values that came from a ``--world`` profile or the table's defaults are not saved, so a file does not freeze
    them."""

    def __init__(
        self, values: dict[str, float], path: Path | None = None, stored: dict[str, float] | None = None
    ) -> None:
        self.values = dict(values)
        self.path = path
        self.stored = dict(stored or {})

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def param_value(self, index: int) -> mavlink2.MAVLink_param_value_message:
        """PARAM_VALUE of parameter ``index``: the value as it was set (ArduPilot's answer, also for a value outside
        the range, which the vehicle flies constrained)."""
        definition = DEFINITIONS[index]
        kind = M.MAV_PARAM_TYPE_INT32 if definition.integer else M.MAV_PARAM_TYPE_REAL32
        value = self.stored.get(definition.name, self.values[definition.name])
        return M.MAVLink_param_value_message(definition.name.encode(), float(value), kind, len(DEFINITIONS), index)

    def index_of(self, name: str, index: int = -1) -> int | None:
        """The table index of a PARAM_REQUEST_READ (by index when ≥ 0, else by name); None when unknown."""
        if index < 0:
            index = INDEX.get(name, -1)
        return index if 0 <= index < len(DEFINITIONS) else None

    def candidate(self, name: str, value: float) -> tuple[dict[str, float], float]:
        """The values with ``name`` at what the vehicle flies for ``value`` (constrained into its range), and that
        value; raises :class:`ParameterError` naming the reason it cannot be set at all."""
        if name not in BY_NAME:
            raise ParameterError(f"unknown parameter {name!r}")
        used = settable_vehicle_value(name, value)
        return {**self.values, name: used}, used

    def count_boot(self) -> None:
        """One more boot in STAT_BOOTCNT (up to its maximum), kept in the file; a file that cannot be written leaves
        the count in force here (the flight does not depend on it)."""
        count = min(self.stored.get("STAT_BOOTCNT", self.values["STAT_BOOTCNT"]) + 1, BY_NAME["STAT_BOOTCNT"].maximum)
        try:
            self.commit({**self.values, "STAT_BOOTCNT": count}, "STAT_BOOTCNT")
        except OSError:
            self.values["STAT_BOOTCNT"] = self.stored["STAT_BOOTCNT"] = count

    def commit(self, values: dict[str, float], name: str, sent: float | None = None) -> None:
        """Take ``values``, in which a ground station set ``name`` (to ``sent``, when it differs from the value
        flown), and save what has been set (atomically and durably: write, flush to the disk, rename), in the
        table's order."""
        self.values = dict(values)
        self.stored[name] = self.values[name] if sent is None else float(sent)
        if self.path is None:
            return
        lines = [f"{d.name} {self.stored[d.name]:.9g}\n" for d in DEFINITIONS if d.name in self.stored]
        temporary = self.path.with_suffix(self.path.suffix + ".tmp")
        with open(temporary, "w", encoding="utf-8") as file:
            file.write("".join(lines))
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, self.path)
