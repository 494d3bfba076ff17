"""World profiles: what surrounds the vehicle, one description for every tool (docs/model.md §11, docs/world.md).

A profile is a TOML file with the tables ``[servo]``, ``[motor]``, ``[aero]``, ``[wind]`` (with ``[[wind.gust]]``),
``[mismatch]``, ``[[failure]]`` and ``[sensors]``; every table and key is optional and defaults to the ideal world of
the seed.
Built-in profiles ship in ``sitl/world/profiles/`` (``ideal``, ``realistic``); a user passes a file path instead.
Unknown tables or keys and bad values raise :class:`WorldError` naming the file, the table and the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from autopilot.checks import number
from sitl.world.dryden import (
    MIN_CONVECTION_SPEED_M_S,
    TURBULENCE_FROM_WIND,
    TURBULENCE_LEVELS_W20_M_S,
    sigma_w_over_sigma_u,
    wind_at_20_ft,
)

PROFILE_SUFFIX = ".toml"
FAILURE_KINDS = ("rotor_efficiency", "servo_stuck", "payload")


class WorldError(ValueError):
    """A world profile (name, file, table or key) that cannot be used; the message names what was wrong."""


@dataclass(frozen=True)
class Servo:
    """Tilt servos: first-order lag τ [s] (0: the tilt follows the gait exactly), rate limit [rad/s], travel [rad]."""

    time_constant_s: float = 0.0
    rate_limit_rad_s: float = math.inf
    min_rad: float = -math.inf
    max_rad: float = math.inf


@dataclass(frozen=True)
class Motor:
    """Rotors: lag τ [s] from the ESC's commanded speed (0: ϖ̇ = U), the largest |ϖ̇| [rad/s²], and each rotor's
    moment of inertia about its spin axis I_r [kg·m²] (0: massless rotors, the seed's)."""

    time_constant_s: float = 0.0
    max_accel_rad_s2: float = math.inf
    rotor_inertia_kg_m2: float = 0.0


@dataclass(frozen=True)
class Aero:
    """Drag from the air-relative velocity: rotor drag k_d [N/((rad/s)(m/s))], body C_D·A [m²], air density
    [kg/m³]."""

    rotor_drag_coefficient: float = 0.0
    body_drag_area_m2: float = 0.0
    air_density_kg_m3: float = 1.225

    @property
    def drags(self) -> bool:
        """Whether the air acts on the vehicle at all (a wind without drag pushes nothing)."""
        return self.rotor_drag_coefficient != 0.0 or self.body_drag_area_m2 != 0.0


@dataclass(frozen=True)
class Gust:
    """A discrete 1 − cos gust: from ``start_s`` for ``duration_s`` [s], peak ``speed_m_s`` from ``direction_deg``
    (NED, the direction it blows from) and peak ``vertical_m_s`` (up)."""

    start_s: float
    duration_s: float
    speed_m_s: float = 0.0
    direction_deg: float = 0.0
    vertical_m_s: float = 0.0


@dataclass(frozen=True)
class Wind:
    """Mean wind ``speed_m_s`` from ``direction_deg`` (NED, as ArduPilot's SIM_WIND_DIR), ``vertical_m_s`` (up), at
    ``height_m``; Dryden ``turbulence`` ("none"; "from_wind": tied to the mean wind by MIL-HDBK-1797's low-altitude
    rule, from the surface ``roughness_m`` z₀ or, when > 0, a turbulence ``intensity`` σ_u/U; "light", "moderate",
    "severe": the handbook's named W₂₀, whatever the mean wind; or σ_w [m/s]) with seed ``seed``; ``gusts``."""

    speed_m_s: float = 0.0
    direction_deg: float = 0.0
    vertical_m_s: float = 0.0
    turbulence: str | float = "none"
    height_m: float = 10.0
    seed: int = 0
    gusts: tuple[Gust, ...] = ()
    roughness_m: float = 0.03  # z₀ of open, flat terrain with grass (the "from_wind" rule)
    intensity: float = 0.0  # σ_u / U at height_m (the "from_wind" rule; 0: from roughness_m)

    def turbulence_sigma_w_m_s(self) -> float:
        """σ_w [m/s]: "from_wind": 0.1 W₂₀ with W₂₀ = U ln(20 ft/z₀)/ln(h/z₀) (the mean wind U at h carried to 20 ft
        by a log profile), or σ_u = intensity·U and σ_w = σ_u (0.177 + 0.000823 h[ft])^0.4; a named level: 0.1 W₂₀
        of MIL-HDBK-1797; a number: itself; "none": 0."""
        if self.turbulence == TURBULENCE_FROM_WIND:
            if self.intensity > 0.0:
                return self.intensity * self.speed_m_s * sigma_w_over_sigma_u(self.height_m)
            return 0.1 * wind_at_20_ft(self.speed_m_s, self.height_m, self.roughness_m)
        if isinstance(self.turbulence, str):
            return 0.0 if self.turbulence == "none" else 0.1 * TURBULENCE_LEVELS_W20_M_S[self.turbulence]
        return float(self.turbulence)

    def convection_speed_m_s(self) -> float:
        """The speed [m/s] the frozen turbulence is carried past a hovering vehicle at: the mean wind (Taylor's
        hypothesis); with a turbulence not tied to it, at least ``MIN_CONVECTION_SPEED_M_S``."""
        if self.turbulence == TURBULENCE_FROM_WIND:
            return self.speed_m_s
        return max(self.speed_m_s, MIN_CONVECTION_SPEED_M_S)

    @property
    def blows(self) -> bool:
        """Whether any air moves: a mean wind, turbulence or a gust."""
        return (
            self.speed_m_s > 0.0
            or self.vertical_m_s != 0.0
            or self.turbulence_sigma_w_m_s() > 0.0
            or any(g.speed_m_s > 0.0 or g.vertical_m_s != 0.0 for g in self.gusts)
        )


@dataclass(frozen=True)
class Mismatch:
    """Relative errors of the autopilot's model against the plant (autopilot value = plant value · (1 + error)),
    and the plant's centre-of-gravity offset [m] (body FLU) that the autopilot does not know."""

    mass: float = 0.0
    inertia: float = 0.0
    thrust_coefficient: float = 0.0
    drag_torque_coefficient: float = 0.0
    arm_length: float = 0.0
    cog_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: The motor lag the autopilot shapes its commands for, τ̂ = τ_m (1 + error): −1 leaves them unshaped
    #: (autopilot.motor_lag; the world's ``[motor] time_constant_s`` is τ_m).
    motor_time_constant: float = 0.0


@dataclass(frozen=True)
class Failure:
    """An event at ``time_s`` [s]: ``rotor_efficiency`` (``rotor`` 1–4 keeps ``factor`` of its thrust and torque),
    ``servo_stuck`` (``rotor``'s tilt holds ``angle_rad``), ``payload`` (``mass_kg`` added at the centre of
    gravity; negative drops it)."""

    time_s: float
    kind: str
    rotor: int = 0
    factor: float = 1.0
    angle_rad: float = 0.0
    mass_kg: float = 0.0


@dataclass(frozen=True)
class Sensors:
    """The simulated sensors' models (docs/estimation.md; SI units, densities per √Hz, rates in Hz); read by
    :func:`sitl.sensors.sensor_config` when the autopilot flies on the EKF. Defaults: a hobby flight controller and
    GPS; the field is Tokyo's (the default home)."""

    gyro_noise: float = 3e-3
    accel_noise: float = 3e-2
    gyro_bias_walk: float = 1e-4
    accel_bias_walk: float = 1e-3
    gps_rate_hz: float = 10.0
    gps_lag_s: float = 0.2
    gps_markov_sigma_m: float = 0.4
    gps_markov_time_s: float = 60.0
    gps_position_noise_m: float = 0.3
    gps_velocity_noise_m_s: float = 0.1
    gps_outage_start_s: float = math.inf
    gps_outage_end_s: float = math.inf
    baro_rate_hz: float = 50.0
    baro_noise_m: float = 0.3
    baro_drift_m_sqrt_s: float = 0.01
    mag_rate_hz: float = 50.0
    declination_deg: float = -7.5
    inclination_deg: float = 49.5
    field_gauss: float = 0.46
    mag_noise_gauss: float = 0.005
    esc_noise_rad_s: float = 2.0
    esc_quantum_rad_s: float = 1.0
    vibration_accel_m_s2: float = 0.0  # SIM_ACC1_RND: motor vibration at full throttle
    vibration_gyro_deg_s: float = 0.0  # SIM_GYR1_RND
    gps_glitch_start_s: float = math.inf
    gps_glitch_end_s: float = math.inf
    gps_glitch_north_m: float = 0.0
    gps_glitch_east_m: float = 0.0
    gps_glitch_up_m: float = 0.0
    gps_satellites: int = 10  # SIM_GPS1_NUMSATS
    mag_offset_x_mgauss: float = 0.0  # SIM_MAG1_OFS_X/Y/Z: hard iron, body FRD
    mag_offset_y_mgauss: float = 0.0
    mag_offset_z_mgauss: float = 0.0
    encoder_noise_rad: float = 0.002  # tilt-servo position feedback
    encoder_quantum_rad: float = 0.0015339807878856412  # 12 bits over a turn


_SENSOR_CHECKS: dict[str, dict[str, Any]] = {
    "gyro_noise": {"low": 0.0, "high": 1.0},
    "accel_noise": {"low": 0.0, "high": 10.0},
    "gyro_bias_walk": {"low": 0.0, "high": 1.0},
    "accel_bias_walk": {"low": 0.0, "high": 1.0},
    "gps_rate_hz": {"low": 1.0, "high": 50.0},
    "gps_lag_s": {"low": 0.0, "high": 0.5},
    "gps_markov_sigma_m": {"low": 0.0, "high": 100.0},
    "gps_markov_time_s": {"low": 0.1, "high": 1e6},
    "gps_position_noise_m": {"low": 0.0, "high": 100.0},
    "gps_velocity_noise_m_s": {"low": 0.0, "high": 10.0},
    "gps_outage_start_s": {"low": 0.0, "allow_inf": True},
    "gps_outage_end_s": {"low": 0.0, "allow_inf": True},
    "baro_rate_hz": {"low": 1.0, "high": 1000.0},
    "baro_noise_m": {"low": 0.0, "high": 100.0},
    "baro_drift_m_sqrt_s": {"low": 0.0, "high": 10.0},
    "mag_rate_hz": {"low": 1.0, "high": 1000.0},
    "declination_deg": {"low": -180.0, "high": 180.0},
    "inclination_deg": {"low": -89.0, "high": 89.0},
    "field_gauss": {"low": 0.01, "high": 2.0},
    "mag_noise_gauss": {"low": 0.0, "high": 1.0},
    "esc_noise_rad_s": {"low": 0.0, "high": 1000.0},
    "esc_quantum_rad_s": {"low": 0.0, "high": 100.0},
    "vibration_accel_m_s2": {"low": 0.0, "high": 100.0},
    "vibration_gyro_deg_s": {"low": 0.0, "high": 1000.0},
    "gps_glitch_start_s": {"low": 0.0, "allow_inf": True},
    "gps_glitch_end_s": {"low": 0.0, "allow_inf": True},
    "gps_glitch_north_m": {"low": -1e5, "high": 1e5},
    "gps_glitch_east_m": {"low": -1e5, "high": 1e5},
    "gps_glitch_up_m": {"low": -1e5, "high": 1e5},
    "gps_satellites": {"low": 0, "high": 50},
    "mag_offset_x_mgauss": {"low": -2000.0, "high": 2000.0},
    "mag_offset_y_mgauss": {"low": -2000.0, "high": 2000.0},
    "mag_offset_z_mgauss": {"low": -2000.0, "high": 2000.0},
    "encoder_noise_rad": {"low": 0.0, "high": 0.5},
    "encoder_quantum_rad": {"low": 0.0, "high": 0.5},
}


@dataclass(frozen=True)
class WorldProfile:
    """A world: ``name``, ``description`` and its parts (see the module docstring)."""

    name: str = "ideal"
    description: str = "the seed's world: exact servos and motors, no air, the autopilot's model is the plant"
    servo: Servo = field(default_factory=Servo)
    motor: Motor = field(default_factory=Motor)
    aero: Aero = field(default_factory=Aero)
    wind: Wind = field(default_factory=Wind)
    mismatch: Mismatch = field(default_factory=Mismatch)
    failures: tuple[Failure, ...] = ()
    sensors: Sensors = field(default_factory=Sensors)
    source: str = ""

    @property
    def is_ideal(self) -> bool:
        """True when nothing differs from the seed's world."""
        return replace(self, name="", description="", source="") == replace(WorldProfile(), name="", description="")

    def with_wind(self, **changes: Any) -> WorldProfile:
        """The same world with some wind fields replaced (values checked as a file's would be)."""
        wind = replace(self.wind, **changes)
        _check_wind(wind, self.source or self.name)
        _check_wind_has_drag(wind, self.aero, self.source or self.name)
        return replace(self, wind=wind)


def _number(
    value: object, where: str, key: str, low: float = -math.inf, high: float = math.inf, allow_inf: bool = False
) -> float:
    return number(value, f"{where}: {key}", WorldError, low, high, allow_inf)


def _table(cls: type, data: object, where: str, checks: dict[str, dict[str, Any]]) -> Any:
    if not isinstance(data, dict):
        raise WorldError(f"{where} must be a table, got {data!r}")
    known = {f.name for f in fields(cls)}
    values: dict[str, Any] = {}
    for key, value in data.items():
        if key not in known or key not in checks:
            allowed = ", ".join(k for k in checks)
            raise WorldError(f"{where}: unknown key {key!r}; known: {allowed}")
        values[key] = _number(value, where, key, **checks[key]) if checks[key] is not None else value
    return cls(**values)


#: The drag that `realistic` gives, which the refusal of a wind without drag names.
_REALISTIC_DRAG = "rotor_drag_coefficient = 1.0e-4 and body_drag_area_m2 = 0.008"


def _check_wind_has_drag(wind: Wind, aero: Aero, source: str) -> None:
    """A wind with no drag pushes nothing (the vehicle feels the air only through drag): refused, saying how to fix."""
    if wind.blows and not aero.drags:
        raise WorldError(
            f"{source} [wind]: a wind without drag pushes nothing: the vehicle feels the air only through [aero] "
            f"rotor_drag_coefficient and body_drag_area_m2, which are 0 here; add them (the realistic profile has "
            f"{_REALISTIC_DRAG}) or remove the wind"
        )


def _check_wind(wind: Wind, source: str) -> None:
    where = f"{source} [wind]"
    _number(wind.speed_m_s, where, "speed_m_s", 0.0, 100.0)
    _number(wind.direction_deg, where, "direction_deg", -360.0, 360.0)
    _number(wind.vertical_m_s, where, "vertical_m_s", -50.0, 50.0)
    _number(wind.height_m, where, "height_m", 0.0, 10000.0)
    if isinstance(wind.turbulence, str):
        if wind.turbulence not in ("none", TURBULENCE_FROM_WIND, *TURBULENCE_LEVELS_W20_M_S):
            raise WorldError(
                f"{where}: turbulence must be none, {TURBULENCE_FROM_WIND}, light, moderate, severe or σ_w in m/s, "
                f"got {wind.turbulence!r}"
            )
    else:
        _number(wind.turbulence, where, "turbulence", 0.0, 20.0)
    _number(wind.roughness_m, where, "roughness_m", 1e-4, 2.0)
    _number(wind.intensity, where, "intensity", 0.0, 1.0)
    if wind.turbulence == TURBULENCE_FROM_WIND and wind.height_m <= wind.roughness_m:
        raise WorldError(f"{where}: height_m must be above roughness_m for the log profile, got {wind.height_m}")
    if isinstance(wind.seed, bool) or not isinstance(wind.seed, int) or wind.seed < 0:
        raise WorldError(f"{where}: seed must be an integer >= 0, got {wind.seed!r}")


def _wind(data: object, source: str) -> Wind:
    where = f"{source} [wind]"
    if not isinstance(data, dict):
        raise WorldError(f"{where} must be a table, got {data!r}")
    data = dict(data)
    gusts_data = data.pop("gust", [])
    if not isinstance(gusts_data, list):
        raise WorldError(f"{source} [[wind.gust]] must be an array of tables, got {gusts_data!r}")
    known = ("speed_m_s", "direction_deg", "vertical_m_s", "turbulence", "height_m", "seed", "roughness_m", "intensity")
    for key in data:
        if key not in known:
            raise WorldError(f"{where}: unknown key {key!r}; known: {', '.join(known)}, gust")
    turbulence = data.get("turbulence", "none")
    if not isinstance(turbulence, str):
        turbulence = _number(turbulence, where, "turbulence", 0.0, 20.0)
    numbers = {
        key: _number(data[key], where, key)
        for key in ("speed_m_s", "direction_deg", "vertical_m_s", "height_m", "roughness_m", "intensity")
        if key in data
    }
    wind = Wind(**{**data, **numbers, "turbulence": turbulence})
    gusts = []
    checks: dict[str, dict[str, Any]] = {
        "start_s": {"low": 0.0},
        "duration_s": {"low": 1e-3},
        "speed_m_s": {"low": 0.0, "high": 100.0},
        "direction_deg": {"low": -360.0, "high": 360.0},
        "vertical_m_s": {"low": -50.0, "high": 50.0},
    }
    for i, gust in enumerate(gusts_data):
        gust_where = f"{source} [[wind.gust]] #{i + 1}"
        if not isinstance(gust, dict) or "start_s" not in gust or "duration_s" not in gust:
            raise WorldError(f"{gust_where}: needs start_s and duration_s, got {gust!r}")
        gusts.append(_table(Gust, gust, gust_where, checks))
    wind = replace(wind, gusts=tuple(gusts))
    _check_wind(wind, source)
    return wind


def _mismatch(data: object, source: str) -> Mismatch:
    where = f"{source} [mismatch]"
    if not isinstance(data, dict):
        raise WorldError(f"{where} must be a table, got {data!r}")
    data = dict(data)
    cog = data.pop("cog_offset_m", (0.0, 0.0, 0.0))
    if not isinstance(cog, (list, tuple)) or len(cog) != 3:
        raise WorldError(f"{where}: cog_offset_m must be [x, y, z] in metres, got {cog!r}")
    cog_m = tuple(_number(c, where, "cog_offset_m", -0.1, 0.1) for c in cog)
    relative = {"low": -0.9, "high": 9.0}
    mismatch = _table(
        Mismatch,
        data,
        where,
        {k: relative for k in ("mass", "inertia", "thrust_coefficient", "drag_torque_coefficient", "arm_length")}
        | {"motor_time_constant": {"low": -1.0, "high": 9.0}},
    )
    return replace(mismatch, cog_offset_m=cog_m)


def _failures(data: object, source: str) -> tuple[Failure, ...]:
    if not isinstance(data, list):
        raise WorldError(f"{source} [[failure]] must be an array of tables, got {data!r}")
    events = []
    for i, item in enumerate(data):
        where = f"{source} [[failure]] #{i + 1}"
        if not isinstance(item, dict):
            raise WorldError(f"{where} must be a table, got {item!r}")
        kind = item.get("kind")
        if kind not in FAILURE_KINDS:
            raise WorldError(f"{where}: kind must be one of {', '.join(FAILURE_KINDS)}, got {kind!r}")
        keys = {
            "rotor_efficiency": ("rotor", "factor"),
            "servo_stuck": ("rotor", "angle_rad"),
            "payload": ("mass_kg",),
        }[kind]
        checks: dict[str, dict[str, Any] | None] = {"time_s": {"low": 0.0}, "kind": None}
        limits: dict[str, dict[str, Any]] = {
            "rotor": {"low": 1, "high": 4},
            "factor": {"low": 0.0, "high": 1.0},
            "angle_rad": {"low": -math.pi / 2, "high": math.pi / 2},
            "mass_kg": {"low": -10.0, "high": 10.0},
        }
        checks.update({k: limits[k] for k in keys})
        for key in ("time_s", *keys):
            if key not in item:
                raise WorldError(f"{where}: a {kind} failure needs {key}")
        event = _table(Failure, item, where, checks)  # type: ignore[arg-type]
        if "rotor" in keys:
            if float(event.rotor) != int(event.rotor):
                raise WorldError(f"{where}: rotor must be 1, 2, 3 or 4, got {item['rotor']!r}")
            event = replace(event, rotor=int(event.rotor))
        events.append(event)
    return tuple(sorted(events, key=lambda e: e.time_s))


def profile_from_dict(data: dict[str, Any], source: str) -> WorldProfile:
    """Build a profile from parsed TOML ``data``; ``source`` names the file in errors."""
    known = ("name", "description", "servo", "motor", "aero", "wind", "mismatch", "failure", "sensors")
    for key in data:
        if key not in known:
            raise WorldError(f"{source}: unknown table or key {key!r}; known: {', '.join(known)}")
    servo = _table(
        Servo,
        data.get("servo", {}),
        f"{source} [servo]",
        {
            "time_constant_s": {"low": 0.0, "high": 10.0},
            "rate_limit_rad_s": {"low": 1e-3, "allow_inf": True},
            "min_rad": {"low": -math.pi, "high": math.pi, "allow_inf": True},
            "max_rad": {"low": -math.pi, "high": math.pi, "allow_inf": True},
        },
    )
    if servo.min_rad >= servo.max_rad:
        raise WorldError(f"{source} [servo]: min_rad must be below max_rad, got {servo.min_rad} >= {servo.max_rad}")
    if servo.time_constant_s == 0.0 and math.isfinite(servo.rate_limit_rad_s):
        raise WorldError(
            f"{source} [servo]: rate_limit_rad_s needs time_constant_s > 0 (a servo without lag follows "
            "the gait exactly)"
        )
    motor = _table(
        Motor,
        data.get("motor", {}),
        f"{source} [motor]",
        {
            "time_constant_s": {"low": 0.0, "high": 10.0},
            "max_accel_rad_s2": {"low": 1.0, "allow_inf": True},
            "rotor_inertia_kg_m2": {"low": 0.0, "high": 1.0},
        },
    )
    if motor.rotor_inertia_kg_m2 > 0.0 and servo.time_constant_s == 0.0:
        raise WorldError(
            f"{source} [motor]: rotor_inertia_kg_m2 needs [servo] time_constant_s > 0 (the tilt-rate torque "
            "I_r ϖ α̇ is computed from the servo's state; an exact servo has none)"
        )
    aero = _table(
        Aero,
        data.get("aero", {}),
        f"{source} [aero]",
        {
            "rotor_drag_coefficient": {"low": 0.0, "high": 1.0},
            "body_drag_area_m2": {"low": 0.0, "high": 10.0},
            "air_density_kg_m3": {"low": 0.01, "high": 5.0},
        },
    )
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise WorldError(f"{source}: {key} must be a string, got {data[key]!r}")
    wind = _wind(data.get("wind", {}), source)
    _check_wind_has_drag(wind, aero, source)
    return WorldProfile(
        name=data.get("name", Path(source).stem),
        description=data.get("description", ""),
        servo=servo,
        motor=motor,
        aero=aero,
        wind=wind,
        mismatch=_mismatch(data.get("mismatch", {}), source),
        failures=_failures(data.get("failure", []), source),
        sensors=_table(Sensors, data.get("sensors", {}), f"{source} [sensors]", _SENSOR_CHECKS),
        source=source,
    )


def builtin_profiles() -> list[str]:
    """Names of the shipped profiles."""
    folder = resources.files("sitl.world") / "profiles"
    return sorted(p.name[: -len(PROFILE_SUFFIX)] for p in folder.iterdir() if p.name.endswith(PROFILE_SUFFIX))


def load_world(name_or_path: str | Path) -> WorldProfile:
    """A built-in profile by name, or a TOML file by path (anything ending in .toml or naming an existing file)."""
    text_name = str(name_or_path)
    path = Path(text_name)
    if text_name.endswith(PROFILE_SUFFIX) or path.is_file():
        if not path.is_file():
            raise WorldError(f"world file {text_name} does not exist")
        source = text_name
        raw = path.read_bytes()
    else:
        if text_name not in builtin_profiles():
            raise WorldError(f"unknown world {text_name!r}; built-in: {', '.join(builtin_profiles())}, or a .toml file")
        source = f"world {text_name}"
        raw = (resources.files("sitl.world") / "profiles" / f"{text_name}{PROFILE_SUFFIX}").read_bytes()
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise WorldError(f"{source}: not valid TOML: {error}") from None
    return profile_from_dict(data, source)


IDEAL = WorldProfile()
