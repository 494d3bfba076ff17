"""What this vehicle puts where in standard MAVLink messages, beyond what the standard says: the one place the
vehicle's telemetry and the ground-station scripts (``gcs_scripts``) both read.

- ACTUATOR_OUTPUT_STATUS.actuator (32 floats): the signed rotor speeds ϖ₁..ϖ₄ [rad/s], then the tilts α₁..α₄ [rad]
  (seed frame), the rest 0 (``ACTUATOR``).
- STATUSTEXT severity: the autopilot's :class:`autopilot.events.Severity` as MAV_SEVERITY (``MAV_SEVERITY``).
- NAMED_VALUE_FLOAT: ``DET_A`` (signed determinant of the row-scaled decoupling matrix, 1 at the nominal hover),
  ``GAIT_PHASE`` (t/T mod 1), ``SPEEDUP`` (achieved sim seconds per wall second).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot.events import Severity
from autopilot.layout import Layout

ACTUATOR = Layout("ACTUATOR_OUTPUT_STATUS.actuator", rotor_speed=4, tilt=4)
ACTUATOR_COUNT = 32  # the message's array length

NAMED_DET = "DET_A"
NAMED_GAIT_PHASE = "GAIT_PHASE"
NAMED_SPEEDUP = "SPEEDUP"

M = mavlink2
MAV_SEVERITY: dict[Severity, int] = {
    Severity.CRITICAL: M.MAV_SEVERITY_CRITICAL,
    Severity.ERROR: M.MAV_SEVERITY_ERROR,
    Severity.WARNING: M.MAV_SEVERITY_WARNING,
    Severity.NOTICE: M.MAV_SEVERITY_NOTICE,
    Severity.INFO: M.MAV_SEVERITY_INFO,
}
