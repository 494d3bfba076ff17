"""The autopilot's parameter table as a ground station sees it: names, types, ranges, defaults, and what they build.

Every tunable of the flight stack that is exposed over MAVLink lives here once. :func:`build_configuration` turns a
set of values into the objects the autopilot runs on (gait, :class:`ControlSpec`, :class:`VehicleParameters`).
Units are SI (rad, rad/s, m, m/s, s) unless the description says otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from autopilot.battery import BatterySettings
from autopilot.controller import CONTROLLERS, ControlChoice
from autopilot.decoupler import DECOUPLERS, FEEDFORWARDS, Decoupler, Feedforward
from autopilot.estimator import CORRECTIONS
from autopilot.feedback_linearization import LAWS, Law
from autopilot.fence import FenceSettings, FenceType
from autopilot.gains import (
    ALTITUDE_INTEGRAL_POLE_RAD_S,
    ATTITUDE_INTEGRAL_POLE_RAD_S,
    PID_POSITION_POLES_RAD_S,
    SEED_CONTROL,
    ControlSpec,
)
from autopilot.gaits import Gait, load_gait
from autopilot.mission import WaypointSettings
from autopilot.modes import AutoOptions, FailsafeOptions, GcsFailsafe, ModeSettings
from autopilot.navigation_health import GATES, HealthGates
from autopilot.rc_input import CHANNEL_COUNT, DEFAULT_DEAD_ZONES_US, ChannelSettings, RcSettings
from autopilot.vehicle_parameters import SEED, VehicleParameters

#: GAIT_TYPE values, in order. 7 is the untilted quadrotor (fixed:0,0,0,0).
GAIT_TYPES = ("trot", "walk", "run", "transverse_gallop", "rotary_gallop", "pace", "bound", "fixed:0,0,0,0")


@dataclass(frozen=True)
class ParameterDefinition:
    """One parameter: ``integer`` ones are sent as MAV_PARAM_TYPE_INT32, the others as REAL32."""

    name: str
    default: float
    minimum: float
    maximum: float
    integer: bool
    description: str
    #: Changing it while the vehicle is armed is refused (it rebuilds the controller).
    locked_when_armed: bool = False
    #: A PARAM_SET is refused ("Param write denied"), as ArduPilot refuses its read-only parameters: it describes
    #: the simulated vehicle and cannot be changed here (docs/sitl.md says why for each).
    read_only: bool = False


_SPEC = SEED_CONTROL
#: Copter's dead zones on the default stick channels [µs] (roll, pitch, throttle, yaw: RCn_DZ's defaults there).
_DEFAULT_DZ = {n + 1: dz for n, dz in enumerate(DEFAULT_DEAD_ZONES_US.values())}
_CONTROLLER_NAMES = {i: n for n, i in CONTROLLERS.items()}
DEFINITIONS: tuple[ParameterDefinition, ...] = (
    ParameterDefinition(
        "GAIT_TYPE",
        1,
        0,
        len(GAIT_TYPES) - 1,
        True,
        "gait: " + ", ".join(f"{i} {g}" for i, g in enumerate(GAIT_TYPES)),
        True,
    ),
    ParameterDefinition("GAIT_PERIOD", 1.0, 0.2, 10.0, False, "gait period T [s]", True),
    ParameterDefinition(
        "GAIT_SCALE", 0, 0, 100, True, "gait scale n (α ← α/n); 0: the smallest regular n with a hover trim", True
    ),
    ParameterDefinition(
        "DECOUPLER",
        DECOUPLERS["modified"],
        0,
        len(DECOUPLERS) - 1,
        True,
        "attitude-position decoupler: " + ", ".join(f"{i} {n}" for n, i in DECOUPLERS.items()),
        True,
    ),
    ParameterDefinition(
        "FF_TYPE",
        FEEDFORWARDS["preview"],
        0,
        len(FEEDFORWARDS) - 1,
        True,
        "the modified decoupler's gait feed-forward: "
        + ", ".join(f"{i} {n}" for n, i in FEEDFORWARDS.items())
        + " (through the world's servo model; docs/control.md)",
        True,
    ),
    ParameterDefinition(
        "FL_LAW",
        LAWS["exact"],
        0,
        len(LAWS) - 1,
        True,
        "feedback linearization law: " + ", ".join(f"{i} {n}" for n, i in LAWS.items()),
        True,
    ),
    ParameterDefinition(
        "CTRL_TYPE",
        CONTROLLERS["fl"],
        0,
        len(CONTROLLERS) - 1,
        True,
        "controller: " + ", ".join(f"{i} {n}" for n, i in CONTROLLERS.items()) + " (the baseline, docs/control.md)",
        True,
    ),
    ParameterDefinition(
        "DIST_REJ",
        1,
        0,
        1,
        True,
        "disturbance rejection: 1 integrals on every output channel and the horizontal position (ATT_POLE_I, "
        "ALT_POLE_I, POS_POLE_I), 0 the seed's law without them",
        True,
    ),
    ParameterDefinition(
        "ATT_POLE_I",
        ATTITUDE_INTEGRAL_POLE_RAD_S,
        -200.0,
        -0.1,
        False,
        "attitude integral pole [rad/s] (DIST_REJ 1)",
        True,
    ),
    ParameterDefinition(
        "ALT_POLE_I",
        ALTITUDE_INTEGRAL_POLE_RAD_S,
        -200.0,
        -0.1,
        False,
        "altitude integral pole [rad/s] (DIST_REJ 1)",
        True,
    ),
    ParameterDefinition(
        "POS_POLE_I",
        PID_POSITION_POLES_RAD_S[0],
        -50.0,
        -0.05,
        False,
        "horizontal position integral pole [rad/s] (DIST_REJ 1)",
        True,
    ),
    *(
        ParameterDefinition(
            f"ATT_POLE{i + 1}",
            _SPEC.attitude_poles_rad_s[i],
            -200.0,
            -0.1,
            False,
            f"attitude closed-loop pole {i + 1} [rad/s]",
            True,
        )
        for i in range(3)
    ),
    *(
        ParameterDefinition(
            f"ALT_POLE{i + 1}",
            _SPEC.altitude_poles_rad_s[i],
            -200.0,
            -0.1,
            False,
            f"altitude closed-loop pole {i + 1} [rad/s]",
            True,
        )
        for i in range(3)
    ),
    *(
        ParameterDefinition(
            f"POS_POLE{i + 1}",
            _SPEC.position_poles_rad_s[i],
            -50.0,
            -0.05,
            False,
            f"horizontal position closed-loop pole {i + 1} [rad/s] (PD)",
            True,
        )
        for i in range(2)
    ),
    ParameterDefinition(
        "CMD_FILT_BW",
        _SPEC.command_filter_bandwidth_rad_s,
        1.0,
        500.0,
        False,
        "desired-attitude command filter bandwidth [rad/s]",
        True,
    ),
    ParameterDefinition("MAX_TILT", _SPEC.max_tilt_rad, 0.05, 1.2, False, "largest desired roll or pitch [rad]", True),
    ParameterDefinition(
        "MAX_ACC_XY",
        _SPEC.max_horizontal_accel_m_s2,
        0.1,
        20.0,
        False,
        "largest desired horizontal acceleration [m/s²]",
        True,
    ),
    ParameterDefinition(
        "ROT_ACC_MAX",
        _SPEC.max_rotor_accel_rad_s2,
        100.0,
        1e6,
        False,
        "largest commanded rotor angular acceleration [rad/s²]",
        True,
    ),
    ParameterDefinition(
        "SING_THRESH",
        _SPEC.singular_threshold,
        1e-6,
        0.5,
        False,
        "scaled |det A| below which the law damps its inverse",
        True,
    ),
    ParameterDefinition(
        "ROT_SPD_MIN",
        SEED.rotor_speed_min_rad_s,
        5.0,
        300.0,
        False,
        "smallest rotor speed magnitude [rad/s] (disarmed rotors turn at it)",
        True,
    ),
    ParameterDefinition(
        "ROT_SPD_MAX", SEED.rotor_speed_max_rad_s, 400.0, 2000.0, False, "largest rotor speed magnitude [rad/s]", True
    ),
    ParameterDefinition(
        "IDLE_SPEED", 150.0, 10.0, 340.0, False, "rotor speed magnitude when armed on the ground [rad/s]"
    ),
    ParameterDefinition("LAND_SPEED", 50, 30, 200, True, "final descent speed in LAND, AUTO and RTL [cm/s]"),
    ParameterDefinition(
        "WPNAV_SPEED", 1000, 20, 2000, False, "AUTO, RTL and GUIDED (the envelope): horizontal speed limit [cm/s]"
    ),
    ParameterDefinition("WPNAV_RADIUS", 200, 5, 1000, False, "AUTO: a waypoint is reached within this distance [cm]"),
    ParameterDefinition(
        "WPNAV_ACCEL",
        250,
        50,
        500,
        False,
        "AUTO, RTL: peak acceleration along a leg; GUIDED: the envelope's horizontal limit [cm/s²]",
    ),
    ParameterDefinition("WPNAV_ACCEL_Z", 100, 20, 500, False, "GUIDED: the envelope's vertical acceleration [cm/s²]"),
    ParameterDefinition("WPNAV_SPEED_UP", 250, 10, 1000, False, "AUTO, RTL, GUIDED: climb speed [cm/s]"),
    ParameterDefinition("WPNAV_SPEED_DN", 150, 10, 500, False, "AUTO, RTL, GUIDED: descent speed [cm/s]"),
    ParameterDefinition(
        "ANGLE_MAX",
        3000,
        1000,
        8000,
        True,
        "lean limit [cdeg]: the envelope's acceleration and the position loop's ≤ g tan ANGLE_MAX; taken in flight",
    ),
    ParameterDefinition("RTL_ALT", 1500, 200, 300000, True, "RTL: climb to this altitude above home first [cm]"),
    ParameterDefinition("RTL_SPEED", 0, 0, 2000, True, "RTL: speed home [cm/s] (0: WPNAV_SPEED)"),
    ParameterDefinition("RTL_LOIT_TIME", 5000, 0, 60000, True, "RTL: hold above home this long [ms]"),
    ParameterDefinition("TKOFF_ALT_MAX", 100.0, 0.5, 1000.0, False, "highest accepted takeoff altitude [m]"),
    ParameterDefinition("FENCE_ENABLE", 0, 0, 1, True, "geofence: 1 enabled (DO_FENCE_ENABLE sets it too)"),
    ParameterDefinition(
        "FENCE_TYPE",
        7,
        0,
        7,
        True,
        "geofence bits: 1 max altitude, 2 circle about home, 4 polygons and circles uploaded as FENCE items",
    ),
    ParameterDefinition(
        "FENCE_ACTION",
        1,
        0,
        5,
        True,
        "on a breach: 0 report only, 1 RTL (or LAND), 2 LAND, 3 and 5 RTL (no SmartRTL here), 4 BRAKE",
    ),
    ParameterDefinition("FENCE_ALT_MAX", 100.0, 10.0, 1000.0, False, "geofence: highest altitude above home [m]"),
    ParameterDefinition("FENCE_RADIUS", 300.0, 30.0, 10000.0, False, "geofence: circle about home [m]"),
    ParameterDefinition("FENCE_MARGIN", 2.0, 1.0, 10.0, False, "geofence: a breach clears this far back inside [m]"),
    ParameterDefinition("BATT_CAPACITY", 3300, 0, 100000, True, "battery capacity [mAh] (remaining %)"),
    ParameterDefinition(
        "BATT_LOW_VOLT", 10.5, 0.0, 100.0, False, "battery low below this for BATT_LOW_TIMER [V] (0: off)"
    ),
    ParameterDefinition("BATT_CRT_VOLT", 0.0, 0.0, 100.0, False, "battery critical below this [V] (0: off)"),
    ParameterDefinition("BATT_LOW_MAH", 0.0, 0.0, 100000.0, False, "battery low with this much left [mAh] (0: off)"),
    ParameterDefinition(
        "BATT_CRT_MAH", 0.0, 0.0, 100000.0, False, "battery critical with this much left [mAh] (0: off)"
    ),
    ParameterDefinition("BATT_LOW_TIMER", 10, 0, 120, True, "seconds below a voltage threshold before it counts"),
    ParameterDefinition(
        "BATT_FS_LOW_ACT",
        0,
        0,
        7,
        True,
        "battery low: 0 none, 1 LAND, 2 RTL, 3 and 4 RTL (no SmartRTL here), 5 LAND (never a terminate), "
        "6 AUTO_RTL (the mission's DO_LAND_START) or RTL, 7 BRAKE",
    ),
    ParameterDefinition("BATT_FS_CRT_ACT", 0, 0, 7, True, "battery critical: as BATT_FS_LOW_ACT"),
    ParameterDefinition(
        "FS_GCS_ENABLE",
        0,
        0,
        7,
        True,
        "ground-station link-loss failsafe (ArduPilot's values): "
        "0 off, 1 RTL, 2 RTL, 3 RTL (no SmartRTL), 4 LAND (no SmartRTL), 5 LAND, 6 AUTO_RTL (the mission's "
        "DO_LAND_START) or RTL, 7 BRAKE",
    ),
    ParameterDefinition(
        "FS_CRASH_CHECK",
        1,
        0,
        1,
        True,
        "crash check: disarm after 2 s with an attitude error above 30°, or at an impact",
    ),
    ParameterDefinition(
        "MIS_RESTART",
        0,
        0,
        1,
        True,
        "AUTO entered again: 0 resumes the mission at the item it left, 1 restarts it from the first (ArduPilot's)",
    ),
    ParameterDefinition(
        "AUTO_OPTIONS",
        0,
        0,
        255,
        True,
        "AUTO (bitmask, ArduPilot's): 1 allows arming in AUTO, 2 then starts the mission at once (no throttle here)",
    ),
    ParameterDefinition(
        "FS_OPTIONS",
        int(FailsafeOptions.GCS_CONTINUE_IF_PILOT_CONTROL),
        0,
        63,
        True,
        "failsafe options (bitmask, ArduPilot Copter's): 2 a GCS failsafe in AUTO continues the mission, 8 a GCS or "
        "battery failsafe while landing lets it land, 16 a GCS failsafe in LOITER or BRAKE continues (the default); "
        "1, 4 (RC) and 32 (gripper) are stored only: no receiver, no gripper",
    ),
    ParameterDefinition(
        "AVOID_ENABLE",
        0,
        0,
        7,
        True,
        "object avoidance (bitmask, ArduPilot's: 1 fence, 2 proximity, 4 beacon): not built here, so only 0 is what "
        "the vehicle flies (ArduPilot's default 3; docs/sitl.md)",
    ),
    ParameterDefinition("FS_EKF_ACTION", 1, 0, 1, True, "EKF failsafe: 0 off (report only), 1 LAND (ArduPilot's)"),
    ParameterDefinition(
        "FS_EKF_THRESH",
        0.8,
        0.6,
        1.0,
        False,
        "EKF failsafe: the filter's variance ratio above which it acts (ArduPilot's default 0.8)",
    ),
    *(
        ParameterDefinition(
            correction.gate_parameter,
            round(100 * correction.gate_sigma),
            100,
            1000,
            True,
            f"navigation filter: the {correction.what} innovation gate [% of its σ] (ArduPilot's EKF3 name, unit and "
            "default)",
        )
        for correction in CORRECTIONS
    ),
    ParameterDefinition(
        "NAV_GATE_POS_H",
        GATES.position_horizontal_m,
        0.1,
        100.0,
        False,
        "navigation health: horizontal position 1σ [m] at which the filter counts as unaligned (pre-arm) and loses its "
        "absolute position (EKF_STATUS_REPORT); its ratio is what FS_EKF_THRESH compares",
    ),
    ParameterDefinition(
        "NAV_GATE_POS_V",
        GATES.position_vertical_m,
        0.1,
        100.0,
        False,
        "navigation health: vertical position 1σ [m], as NAV_GATE_POS_H",
    ),
    ParameterDefinition(
        "NAV_GATE_VEL",
        GATES.velocity_m_s,
        0.05,
        20.0,
        False,
        "navigation health: horizontal velocity 1σ [m/s] beyond which the velocity is not valid",
    ),
    ParameterDefinition(
        "NAV_GATE_ATT",
        GATES.attitude_rad,
        0.01,
        1.0,
        False,
        "navigation health: attitude 1σ [rad] beyond which the attitude (and the AHRS) is not valid",
    ),
    ParameterDefinition(
        "NAV_GPS_TIMEOUT",
        GATES.gps_timeout_s,
        0.1,
        10.0,
        False,
        "navigation health: no GPS fix for this long [s] (at least 2.5 receiver intervals) loses the fix",
    ),
    ParameterDefinition(
        "FS_GCS_TIMEOUT",
        5.0,
        0.5,
        120.0,
        False,
        "no heartbeat from SYSID_MYGCS for this long [wall-clock s] -> failsafe",
    ),
    ParameterDefinition(
        "GUID_TIMEOUT",
        3.0,
        0.1,
        5.0,
        False,
        "GUIDED: a velocity or acceleration target not renewed for this long [sim s] stops and holds",
    ),
    ParameterDefinition(
        "DISARM_DELAY",
        10,
        0,
        120,
        True,
        "armed on the ground without taking off for this long [s] -> disarm (0: never)",
    ),
    ParameterDefinition("SYSID_MYGCS", 255, 1, 255, True, "system id of the ground station whose heartbeat counts"),
    # ArduPilot Copter's standard parameters that ground stations read (names, units and defaults ArduPilot's)
    ParameterDefinition(
        "SYSID_THISMAV", 1, 1, 255, True, "this vehicle's MAVLink system id; a change takes effect at the next start"
    ),
    ParameterDefinition(
        "ARMING_CHECK",
        1,
        0,
        1048575,
        True,
        "pre-arm checks (bitmask): 1 all, 8 GPS lock (here: the EKF aligned); 0 skips them (not the mandatory ones)",
    ),
    ParameterDefinition(
        "LAND_ALT_LOW", 1000, 100, 10000, True, "NAV_LAND, RTL: LAND_SPEED below this [cm], above it WPNAV_SPEED_DN"
    ),
    ParameterDefinition("CIRCLE_RADIUS", 1000, 0, 200000, False, "NAV_LOITER_TURNS with no radius: this one [cm]"),
    ParameterDefinition(
        "CIRCLE_RATE", 20, -90, 90, False, "NAV_LOITER_TURNS: the turn rate [deg/s] (its size; the item's sign turns)"
    ),
    ParameterDefinition("FORMAT_VERSION", 120, 0, 65535, True, "parameter storage format (Copter's)", read_only=True),
    ParameterDefinition("FRAME_CLASS", 1, 0, 20, True, "1 Quad: four rotors, each tilting", read_only=True),
    ParameterDefinition("FRAME_TYPE", 0, 0, 20, True, "0 Plus: rotors on the body x and y axes", read_only=True),
    ParameterDefinition(
        "BATT_MONITOR", 4, 0, 30, True, "4 analog voltage and current: the simulated pack", read_only=True
    ),
    ParameterDefinition(
        "WP_YAW_BEHAVIOR",
        0,
        0,
        3,
        True,
        "yaw in AUTO, RTL and GUIDED gotos: 0 keep it (CONDITION_YAW, ROI turn it; this vehicle's default), 1 face the "
        "next waypoint, 2 the same except on the way home (ArduPilot's default), 3 along the course",
    ),
    ParameterDefinition("RTL_ALT_FINAL", 0, 0, 1000, True, "0: RTL lands at home [cm]", read_only=True),
    ParameterDefinition(
        "MIS_TOTAL",
        1,
        0,
        32766,
        True,
        "the mission's items, home included (AP_Mission's; the protocol sets it)",
        read_only=True,
    ),
    ParameterDefinition(
        "STAT_BOOTCNT",
        0,
        0,
        32767,
        True,
        "boots of this vehicle: each start and each reboot (MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN) counts one; kept in the "
        "--params file (AP_Stats')",
        read_only=True,
    ),
    ParameterDefinition(
        "RALLY_TOTAL", 0, 0, 10, True, "the rally points stored (AP_Rally's; the protocol sets it)", read_only=True
    ),
    ParameterDefinition(
        "RALLY_INCL_HOME", 1, 0, 1, True, "RTL: 1 home counts as a rally point (chosen when it is the nearest)"
    ),
    ParameterDefinition(
        "RALLY_LIMIT_KM",
        0.3,
        0.0,
        100.0,
        False,
        "RTL: a rally point farther than this [km] loses to a nearer home (0: the nearest rally point always)",
    ),
    ParameterDefinition(
        "FS_THR_ENABLE", 0, 0, 7, True, "radio failsafe off: not built yet (the sticks' modes first)", read_only=True
    ),
    *(
        ParameterDefinition(
            f"RCMAP_{axis}", number, 1, CHANNEL_COUNT, True, f"the RC channel of the {axis.lower()} stick (ArduPilot's)"
        )
        for number, axis in enumerate(("ROLL", "PITCH", "THROTTLE", "YAW"), start=1)
    ),
    *(
        definition
        for n in range(1, CHANNEL_COUNT + 1)
        for definition in (
            ParameterDefinition(f"RC{n}_MIN", 1100, 800, 2200, True, f"RC channel {n}: its lowest PWM [µs]"),
            ParameterDefinition(f"RC{n}_MAX", 1900, 800, 2200, True, f"RC channel {n}: its highest PWM [µs]"),
            ParameterDefinition(f"RC{n}_TRIM", 1500, 800, 2200, True, f"RC channel {n}: its centre PWM [µs]"),
            ParameterDefinition(
                f"RC{n}_DZ", _DEFAULT_DZ.get(n, 0), 0, 200, True, f"RC channel {n}: dead zone about the trim [µs]"
            ),
            ParameterDefinition(f"RC{n}_REVERSED", 0, 0, 1, True, f"RC channel {n}: 1 reversed"),
        )
    ),
    ParameterDefinition(
        "RC_OVERRIDE_TIME",
        3.0,
        -1.0,
        120.0,
        False,
        "RC_CHANNELS_OVERRIDE and MANUAL_CONTROL hold a channel this long [wall s] (0: not taken, -1: never expire)",
    ),
    ParameterDefinition(
        "FENCE_AUTOENABLE", 0, 0, 3, True, "0: the fence is enabled by FENCE_ENABLE alone", read_only=True
    ),
)
BY_NAME: dict[str, ParameterDefinition] = {d.name: d for d in DEFINITIONS}


class ParameterError(ValueError):
    """An unknown parameter name, or a value outside its range or of the wrong type."""


def default_values(definitions: tuple[ParameterDefinition, ...] = DEFINITIONS) -> dict[str, float]:
    """Every parameter of ``definitions`` at its default."""
    return {d.name: float(d.default) for d in definitions}


def _definition(name: str, value: float, table: dict[str, ParameterDefinition] | None) -> ParameterDefinition:
    """The definition of ``name`` once ``value`` is known to be a finite number, integral for an integer parameter
    (else :class:`ParameterError` naming the reason)."""
    definition = (BY_NAME if table is None else table).get(name)
    if definition is None:
        raise ParameterError(f"unknown parameter {name!r}")
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    if definition.integer and float(value) != round(float(value)):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    return definition


def settable_value(name: str, value: float, table: dict[str, ParameterDefinition] | None = None) -> float:
    """The value a PARAM_SET (or a ``--params`` line) gives the vehicle to fly: known name, finite and integral for
    integer parameters (else :class:`ParameterError`); a value outside the range is constrained into it, as ArduPilot's
    code constrains what it reads (ArduPilot stores and echoes what was sent, and so does the parameter store)."""
    definition = _definition(name, value, table)
    return float(min(max(value, definition.minimum), definition.maximum))


def check_value(name: str, value: float, table: dict[str, ParameterDefinition] | None = None) -> float:
    """The value, validated against ``table`` (default: the autopilot's): known name, finite, in range, integral for
    integer parameters."""
    definition = _definition(name, value, table)
    if not definition.minimum <= value <= definition.maximum:
        raise ParameterError(f"{name} must be in [{definition.minimum:g}, {definition.maximum:g}], got {value:g}")
    return float(value)


def horizontal_accel_limit(values: Mapping[str, float], gravity_m_s2: float) -> float:
    """The position loop's bound on the horizontal acceleration it asks for [m/s²]: MAX_ACC_XY, and ANGLE_MAX's
    g tan θ_max (ArduPilot's lean limit bounds it too)."""
    return min(values["MAX_ACC_XY"], gravity_m_s2 * math.tan(math.radians(values["ANGLE_MAX"] / 100.0)))


@dataclass(frozen=True)
class Configuration:
    """What the parameter values build: the gait (scaled), the law, decoupler, controller and feed-forward names, the
    control spec and the vehicle parameters."""

    gait: Gait
    law: str
    decoupler: str
    spec: ControlSpec
    params: VehicleParameters
    controller: str = "fl"
    feedforward: str = "preview"

    @property
    def choice(self) -> ControlChoice:
        """The control law these values fly (names checked)."""
        return ControlChoice(self.controller, self.law, self.decoupler, self.feedforward)


def build_configuration(values: dict[str, float]) -> Configuration:
    """Build the autopilot's configuration from parameter values (raises :class:`ParameterError` if inconsistent)."""
    from autopilot.singularity import flying_scale

    v = {**default_values(), **values}
    params = SEED._replace(rotor_speed_min_rad_s=v["ROT_SPD_MIN"], rotor_speed_max_rad_s=v["ROT_SPD_MAX"])
    gait = load_gait(GAIT_TYPES[int(v["GAIT_TYPE"])]).with_period(v["GAIT_PERIOD"])
    scale = int(v["GAIT_SCALE"])
    if scale == 0:
        try:
            scale = flying_scale(gait, params)
        except ValueError as error:
            raise ParameterError(str(error)) from None
    rejection = bool(v["DIST_REJ"])
    spec = ControlSpec(
        attitude_poles_rad_s=(v["ATT_POLE1"], v["ATT_POLE2"], v["ATT_POLE3"])
        + ((v["ATT_POLE_I"],) if rejection else ()),
        altitude_poles_rad_s=(v["ALT_POLE1"], v["ALT_POLE2"], v["ALT_POLE3"])
        + ((v["ALT_POLE_I"],) if rejection else ()),
        position_poles_rad_s=((v["POS_POLE_I"],) if rejection else ()) + (v["POS_POLE1"], v["POS_POLE2"]),
        command_filter_bandwidth_rad_s=v["CMD_FILT_BW"],
        max_tilt_rad=v["MAX_TILT"],
        max_horizontal_accel_m_s2=horizontal_accel_limit(v, params.gravity_m_s2),
        max_rotor_accel_rad_s2=v["ROT_ACC_MAX"],
        singular_threshold=v["SING_THRESH"],
        singular_damping=SEED_CONTROL.singular_damping,
    )
    if v["IDLE_SPEED"] <= v["ROT_SPD_MIN"]:
        raise ParameterError("IDLE_SPEED must be above ROT_SPD_MIN")
    return Configuration(
        gait=gait.with_scale(scale),
        law=Law(int(v["FL_LAW"])).name.lower(),
        decoupler=Decoupler(int(v["DECOUPLER"])).name.lower(),
        spec=spec,
        params=params,
        controller=_CONTROLLER_NAMES[int(v["CTRL_TYPE"])],
        feedforward=Feedforward(int(v["FF_TYPE"])).name.lower(),
    )


def navigation_gates(v: Mapping[str, float]) -> HealthGates:
    """The navigation health's thresholds and the filter's innovation gates [σ] from parameter values (EK3_*_I_GATE
    in percent of σ, ArduPilot's unit; NAV_* in SI)."""
    return HealthGates(
        position_horizontal_m=v["NAV_GATE_POS_H"],
        position_vertical_m=v["NAV_GATE_POS_V"],
        velocity_m_s=v["NAV_GATE_VEL"],
        attitude_rad=v["NAV_GATE_ATT"],
        aligned_gps_fusions=GATES.aligned_gps_fusions,
        gps_timeout_s=v["NAV_GPS_TIMEOUT"],
        gps_missed_fixes=GATES.gps_missed_fixes,
        innovation_gate_sigma=tuple(v[c.gate_parameter] / 100.0 for c in CORRECTIONS),  # type: ignore[arg-type]
    )


def rc_settings(v: Mapping[str, float]) -> RcSettings:
    """The RC input's settings (:mod:`autopilot.rc_input`) from RCn_*, RCMAP_*, RC_OVERRIDE_TIME and SIM_RC_FAIL (0
    when the values have none: the autopilot's table alone)."""
    channels = tuple(
        ChannelSettings(
            min_us=v[f"RC{n}_MIN"],
            max_us=v[f"RC{n}_MAX"],
            trim_us=v[f"RC{n}_TRIM"],
            dead_zone_us=v[f"RC{n}_DZ"],
            reversed=bool(v[f"RC{n}_REVERSED"]),
        )
        for n in range(1, CHANNEL_COUNT + 1)
    )
    return RcSettings(
        channels=channels,
        roll=int(v["RCMAP_ROLL"]),
        pitch=int(v["RCMAP_PITCH"]),
        throttle=int(v["RCMAP_THROTTLE"]),
        yaw=int(v["RCMAP_YAW"]),
        override_time_s=v["RC_OVERRIDE_TIME"],
        failure=int(v.get("SIM_RC_FAIL", 0)),
    )


def configure_modes(v: Mapping[str, float], gravity_m_s2: float) -> ModeSettings:
    """The mode machine's settings from parameter values in ArduPilot's units (cm, cm/s, cdeg, ms on the wire; SI
    inside): waypoints, failsafes (GCS, EKF, battery, crash), the envelope's limits, the fence, takeoff."""
    waypoints = WaypointSettings(
        speed_m_s=v["WPNAV_SPEED"] / 100.0,
        accel_m_s2=v["WPNAV_ACCEL"] / 100.0,
        radius_m=v["WPNAV_RADIUS"] / 100.0,
        speed_up_m_s=v["WPNAV_SPEED_UP"] / 100.0,
        speed_down_m_s=v["WPNAV_SPEED_DN"] / 100.0,
        land_speed_m_s=v["LAND_SPEED"] / 100.0,
        rtl_altitude_m=v["RTL_ALT"] / 100.0,
        rtl_speed_m_s=v["RTL_SPEED"] / 100.0,
        rtl_loiter_s=v["RTL_LOIT_TIME"] / 1000.0,
        circle_radius_m=max(v["CIRCLE_RADIUS"] / 100.0, 0.1),
        circle_rate_rad_s=max(math.radians(abs(v["CIRCLE_RATE"])), math.radians(1.0)),
        land_alt_low_m=v["LAND_ALT_LOW"] / 100.0,
        yaw_behavior=int(v["WP_YAW_BEHAVIOR"]),
    )
    battery = BatterySettings(
        capacity_mah=v["BATT_CAPACITY"],
        low_voltage_v=v["BATT_LOW_VOLT"],
        critical_voltage_v=v["BATT_CRT_VOLT"],
        low_mah=v["BATT_LOW_MAH"],
        critical_mah=v["BATT_CRT_MAH"],
        low_timer_s=v["BATT_LOW_TIMER"],
        low_action=int(v["BATT_FS_LOW_ACT"]),
        critical_action=int(v["BATT_FS_CRT_ACT"]),
    )
    fence = FenceSettings(
        enabled=bool(v["FENCE_ENABLE"]),
        types=FenceType(int(v["FENCE_TYPE"])),
        action=int(v["FENCE_ACTION"]),
        alt_max_m=v["FENCE_ALT_MAX"],
        radius_m=v["FENCE_RADIUS"],
        margin_m=v["FENCE_MARGIN"],
    )
    return ModeSettings(
        disarm_delay_s=v["DISARM_DELAY"],
        gcs_failsafe=GcsFailsafe(int(v["FS_GCS_ENABLE"])),
        gcs_timeout_s=v["FS_GCS_TIMEOUT"],
        target_timeout_s=v["GUID_TIMEOUT"],
        takeoff_alt_max_m=v["TKOFF_ALT_MAX"],
        ekf_failsafe=bool(v["FS_EKF_ACTION"]),
        ekf_threshold=v["FS_EKF_THRESH"],
        crash_check=bool(v["FS_CRASH_CHECK"]),
        mission_restart=bool(v["MIS_RESTART"]),
        auto_options=AutoOptions(
            int(v["AUTO_OPTIONS"]) & (AutoOptions.ALLOW_ARMING | AutoOptions.ALLOW_TAKEOFF_WITHOUT_THROTTLE)
        ),
        failsafe_options=FailsafeOptions(int(v["FS_OPTIONS"])),
        rally_include_home=bool(v["RALLY_INCL_HOME"]),
        rally_limit_m=v["RALLY_LIMIT_KM"] * 1000.0,
        waypoints=waypoints,
        fence=fence,
        battery=battery,
        angle_max_rad=math.radians(v["ANGLE_MAX"] / 100.0),
        accel_z_m_s2=v["WPNAV_ACCEL_Z"] / 100.0,
        gravity_m_s2=gravity_m_s2,
    )
