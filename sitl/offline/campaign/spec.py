"""Campaign specs: factors crossed as a grid, random variables drawn N times per cell (docs/campaigns.md).

A spec is a TOML file with the tables ``[campaign]`` (name, duration, draws, sampler, seed, metrics), ``[factors]``
(each a value or a list of values; the grid is their product) and ``[random.NAME]`` (one per random variable, with a
distribution). Every cell flies the same N draws (common random numbers), so two cells that differ in one factor are
a paired comparison. Unknown tables or keys and bad values raise :class:`SpecError` naming the key.

The plan (:meth:`CampaignSpec.plan`) depends on nothing but the spec and the files it names, so the same spec gives the
same flights, with the same ``flight_id``, on any machine and any number of workers.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import math
import tomllib
import zlib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any, get_type_hints

import numpy as np
from scipy.stats import norm, qmc

from autopilot.checks import number
from autopilot.controller import CONTROLLERS, ControlChoice
from autopilot.decoupler import DECOUPLERS, FEEDFORWARDS
from autopilot.feedback_linearization import LAWS
from autopilot.gains import DISTURBANCE_REJECTION, POSITION_LOOPS
from autopilot.gaits import Gait, GaitError, load_gait
from autopilot.references import REFERENCES
from autopilot.singularity import flying_scale
from sitl.flight_results import FlightOutcome
from sitl.loop_types import NAV_SOURCES
from sitl.offline.paper import SCALE_POLICIES, SEED_SCALES
from sitl.world import WorldProfile, load_world
from sitl.world.dryden import TURBULENCE_FROM_WIND
from sitl.world.profile import WorldError

SAMPLERS = ("lhs", "monte_carlo")
DISTRIBUTIONS = ("uniform", "normal", "seed")
#: Stored for every flight whatever the spec's ``metrics`` say (the report needs it).
REQUIRED_METRIC = "sup_error_m"
#: Metrics a spec may choose (fields of :class:`sitl.flight_results.FlightOutcome`); the counts are always stored.
_OUTCOME_TYPES = get_type_hints(FlightOutcome)
#: A row's metrics and counts: the float and the int fields of a flight's outcome, in its order.
METRICS = tuple(f.name for f in fields(FlightOutcome) if _OUTCOME_TYPES[f.name] is float)
COUNTS = tuple(f.name for f in fields(FlightOutcome) if _OUTCOME_TYPES[f.name] is int)
SPEC_SUFFIX = ".toml"


class SpecError(ValueError):
    """A campaign spec that cannot be flown; the message names the file and the key."""


# --- factors ----------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Cell:
    """One cell of the grid: a value of every factor (the gait's period [s] and scale n resolved)."""

    index: int
    gait: str
    period_s: float
    scale: int
    decoupler: str
    law: str
    feedforward: str
    reference: str
    world: str
    nav: str
    position_loop: str
    disturbance_rejection: str = "off"
    controller: str = "fl"

    @property
    def choice(self) -> ControlChoice:
        """The controller, law, decoupler and feed-forward it flies, typed (validated on building)."""
        return ControlChoice(
            controller=self.controller, law=self.law, decoupler=self.decoupler, feedforward=self.feedforward
        )


#: A row's factor columns: the fields of a cell, in its order.
FACTOR_COLUMNS = tuple(f.name for f in fields(Cell) if f.name != "index")


def gait_label(gait: str) -> str:
    """A gait factor as a reader knows it: a file by its stem (``designed_walk``), a catalog name as it is."""
    return Path(gait).stem if gait.endswith(".toml") else gait


#: Factor name → its default (``tiltrotor-sim fly``'s; ``period_s`` None: the gait's own period).
FACTOR_DEFAULTS: dict[str, Any] = {
    "gait": "walk",
    "period_s": None,
    "scale": "analysis",
    "decoupler": "modified",
    "law": "exact",
    "feedforward": "preview",
    "reference": "circle",
    "world": "ideal",
    "nav": "truth",
    "position_loop": "pd",
    "disturbance_rejection": "off",
    "controller": "fl",
}
#: Factors added after campaigns were stored: a spec that leaves them at their default hashes as it did before them
#: (so that its stored flights resume).
LATER_FACTORS = ("disturbance_rejection", "controller")
_FACTOR_CHOICES: dict[str, tuple[str, ...]] = {
    "decoupler": tuple(DECOUPLERS),
    "law": tuple(LAWS),
    "feedforward": tuple(FEEDFORWARDS),
    "reference": tuple(r for r in REFERENCES),
    "nav": NAV_SOURCES,
    "position_loop": tuple(POSITION_LOOPS),
    "disturbance_rejection": DISTURBANCE_REJECTION,
    "controller": tuple(CONTROLLERS),
}


# --- random variables -------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Variable:
    """A random variable the spec may draw: its unit, the range a draw must stay in, and whether it is a seed."""

    description: str
    low: float = -math.inf
    high: float = math.inf
    is_seed: bool = False


VARIABLES: dict[str, Variable] = {
    "wind_speed_m_s": Variable("mean wind speed [m/s] (replaces [wind] speed_m_s)", 0.0, 100.0),
    "wind_direction_deg": Variable("direction the mean wind blows from [deg], NED", -360.0, 360.0),
    "wind_vertical_m_s": Variable("vertical wind [m/s], up", -50.0, 50.0),
    "turbulence_sigma_m_s": Variable("Dryden σ_w [m/s] (replaces [wind] turbulence)", 0.0, 20.0),
    "turbulence_seed": Variable("Dryden turbulence seed", is_seed=True),
    "mismatch_mass": Variable("relative error of the autopilot's mass", -0.9, 9.0),
    "mismatch_inertia": Variable("relative error of the autopilot's inertia", -0.9, 9.0),
    "mismatch_thrust_coefficient": Variable("relative error of the autopilot's thrust coefficient", -0.9, 9.0),
    "mismatch_drag_torque_coefficient": Variable(
        "relative error of the autopilot's drag-torque coefficient", -0.9, 9.0
    ),
    "mismatch_arm_length": Variable("relative error of the autopilot's arm length", -0.9, 9.0),
    "cog_offset_x_m": Variable("centre-of-gravity offset, body x forward [m]", -0.1, 0.1),
    "cog_offset_y_m": Variable("centre-of-gravity offset, body y left [m]", -0.1, 0.1),
    "cog_offset_z_m": Variable("centre-of-gravity offset, body z up [m]", -0.1, 0.1),
    "sensor_seed": Variable("seed of the sensors' noise, biases and the filter's initial error", is_seed=True),
    "start_phase": Variable("the gait's phase at t = 0 [cycles]", 0.0, 1.0 - 1e-12),
}


@dataclass(frozen=True)
class Distribution:
    """``uniform`` on [low, high], ``normal`` (mean, std), or ``seed`` (an integer from the draw's own stream)."""

    kind: str
    low: float = 0.0
    high: float = 0.0
    mean: float = 0.0
    std: float = 0.0

    def value(self, unit: float) -> float:
        """The value at quantile ``unit`` ∈ (0, 1)."""
        if self.kind == "uniform":
            return self.low + unit * (self.high - self.low)
        return float(norm.ppf(unit, self.mean, self.std))


@dataclass(frozen=True)
class Draw:
    """One sample of the random variables (None: not drawn, the world's or the flight's own value stands)."""

    index: int
    wind_speed_m_s: float | None = None
    wind_direction_deg: float | None = None
    wind_vertical_m_s: float | None = None
    turbulence_sigma_m_s: float | None = None
    turbulence_seed: int | None = None
    mismatch_mass: float | None = None
    mismatch_inertia: float | None = None
    mismatch_thrust_coefficient: float | None = None
    mismatch_drag_torque_coefficient: float | None = None
    mismatch_arm_length: float | None = None
    cog_offset_x_m: float | None = None
    cog_offset_y_m: float | None = None
    cog_offset_z_m: float | None = None
    sensor_seed: int | None = None
    start_phase: float | None = None

    def world(self, base: WorldProfile) -> WorldProfile:
        """``base`` with the drawn wind and model errors in place."""
        wind = {
            key: value
            for key, value in (
                ("speed_m_s", self.wind_speed_m_s),
                ("direction_deg", self.wind_direction_deg),
                ("vertical_m_s", self.wind_vertical_m_s),
                ("turbulence", self.turbulence_sigma_m_s),
                ("seed", self.turbulence_seed),
            )
            if value is not None
        }
        world = base.with_wind(**wind) if wind else base
        mismatch = {
            key: getattr(self, f"mismatch_{key}")
            for key in ("mass", "inertia", "thrust_coefficient", "drag_torque_coefficient", "arm_length")
            if getattr(self, f"mismatch_{key}") is not None
        }
        offsets = (self.cog_offset_x_m, self.cog_offset_y_m, self.cog_offset_z_m)
        if any(v is not None for v in offsets):
            base_cog = world.mismatch.cog_offset_m
            mismatch["cog_offset_m"] = tuple(b if v is None else v for b, v in zip(base_cog, offsets))
        return replace(world, mismatch=replace(world.mismatch, **mismatch)) if mismatch else world

    def values(self) -> dict[str, float | int]:
        """The drawn variables by name (the row's draw columns)."""
        return {name: getattr(self, name) for name in VARIABLES if getattr(self, name) is not None}


# --- the plan ---------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlannedFlight:
    """One flight of a campaign: its cell, its draw, and what a worker needs to fly it without reading a file (the
    resolved gait and world)."""

    flight_id: str
    cell: Cell
    draw: Draw
    duration_s: float
    gait: Gait
    world: WorldProfile


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed campaign spec (see the module docstring)."""

    name: str
    description: str
    duration_s: float
    draws: int
    sampler: str
    seed: int
    metrics: tuple[str, ...]
    batch_flights: int  # 0: chosen by the runner
    factors: dict[str, tuple[Any, ...]]
    random: dict[str, Distribution]
    source: str = ""
    gaits: dict[str, Gait] = field(default_factory=dict, repr=False)
    worlds: dict[str, WorldProfile] = field(default_factory=dict, repr=False)
    analysis_scales: dict[str, int] = field(default_factory=dict, repr=False)  # gait → its scale by the analysis

    @functools.cached_property
    def spec_hash(self) -> str:
        """16 hex digits of SHA-256 over the parsed spec and the content of every gait and world it names."""
        canonical = {
            "campaign": [self.name, self.duration_s, self.draws, self.sampler, self.seed, list(self.metrics)],
            "factors": {
                k: list(v)
                for k, v in self.factors.items()
                if not (k in LATER_FACTORS and tuple(v) == (FACTOR_DEFAULTS[k],))
            },
            "random": {k: dataclasses.asdict(v) for k, v in self.random.items()},
            "gaits": {k: _content(dataclasses.asdict(g)) for k, g in self.gaits.items()},
            "worlds": {k: _content(dataclasses.asdict(w)) for k, w in self.worlds.items()},
        }
        text = json.dumps(canonical, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def flights_total(self) -> int:
        """Cells × draws."""
        return math.prod(len(v) for v in self.factors.values()) * self.draws

    def draw_samples(self) -> list[Draw]:
        """The N draws every cell flies (common random numbers): continuous variables from one Latin hypercube or
        Monte Carlo sample over their sorted names, seeds from a stream of their own per draw."""
        continuous = sorted(k for k, d in self.random.items() if d.kind != "seed")
        seeds = sorted(k for k, d in self.random.items() if d.kind == "seed")
        rng = np.random.default_rng([self.seed, 0])
        if not continuous:
            units = np.zeros((self.draws, 0))
        elif self.sampler == "lhs":
            units = qmc.LatinHypercube(d=len(continuous), rng=rng).random(self.draws)
        else:
            units = rng.random((self.draws, len(continuous)))
        draws = []
        for i in range(self.draws):
            values: dict[str, Any] = {
                name: self.random[name].value(float(units[i, j])) for j, name in enumerate(continuous)
            }
            for name in seeds:
                stream = np.random.SeedSequence([self.seed, zlib.crc32(name.encode()), i])
                values[name] = int(stream.generate_state(1, np.uint32)[0])
            draws.append(Draw(i, **values))
        return draws

    def cells(self) -> list[Cell]:
        """The grid, factors crossed in the order of :data:`FACTOR_DEFAULTS` (the last varies fastest)."""
        names = list(FACTOR_DEFAULTS)
        cells = []
        for index, values in enumerate(itertools.product(*(self.factors[n] for n in names))):
            chosen = dict(zip(names, values))
            gait = self.gaits[chosen["gait"]]
            period = gait.period_s if chosen["period_s"] is None else chosen["period_s"]
            cells.append(
                Cell(
                    index=index,
                    gait=chosen["gait"],
                    period_s=float(period),
                    scale=self._scale(chosen["scale"], chosen["gait"]),
                    decoupler=chosen["decoupler"],
                    law=chosen["law"],
                    feedforward=chosen["feedforward"],
                    reference=chosen["reference"],
                    world=chosen["world"],
                    nav=chosen["nav"],
                    position_loop=chosen["position_loop"],
                    disturbance_rejection=chosen["disturbance_rejection"],
                    controller=chosen["controller"],
                )
            )
        return cells

    def _scale(self, policy: str | int, gait: str) -> int:
        if policy == "analysis":
            return self.analysis_scales[gait]
        if policy == "seed":
            return SEED_SCALES.get(gait, 1)
        return int(policy)

    def plan(self) -> list[PlannedFlight]:
        """Every flight of the campaign, cell-major, each with its unique ``flight_id``."""
        draws = self.draw_samples()
        digest = self.spec_hash[:8]
        flights = []
        for cell in self.cells():
            gait = self.gaits[cell.gait].with_period(cell.period_s).with_scale(cell.scale)
            world = self.worlds[cell.world]
            for draw in draws:
                flights.append(
                    PlannedFlight(
                        f"{digest}-c{cell.index:05d}-d{draw.index:04d}", cell, draw, self.duration_s, gait, world
                    )
                )
        return flights


#: World fields added after campaigns were stored, at the values that mean "as before": left out of the hash when so,
#: so that a stored campaign keeps its hash and resumes (nested: table → field → value).
LATER_WORLD_FIELDS: dict[str, dict[str, Any]] = {
    "motor": {"rotor_inertia_kg_m2": 0.0},
    "wind": {"roughness_m": 0.03, "intensity": 0.0},
    "mismatch": {"motor_time_constant": -1.0},  # before it, no autopilot shaped its commands
}


def _content(data: dict[str, Any]) -> dict[str, Any]:
    out = {k: v for k, v in data.items() if k != "source"}
    for table, later in LATER_WORLD_FIELDS.items():
        if isinstance(out.get(table), dict):
            out[table] = {k: v for k, v in out[table].items() if not (k in later and v == later[k])}
    motor = out.get("motor")
    if isinstance(motor, dict) and motor.get("time_constant_s") == 0.0 and isinstance(out.get("mismatch"), dict):
        out["mismatch"].pop("motor_time_constant", None)  # no motor lag: nothing to shape, whatever it says
    return out


# --- parsing ----------------------------------------------------------------------------------------------------------


def _number(value: object, where: str, low: float = -math.inf, high: float = math.inf) -> float:
    return number(value, where, SpecError, low, high)


def _integer(value: object, where: str, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
        bound = f"an integer in [{low}, {high}]" if high is not None else f"an integer >= {low}"
        raise SpecError(f"{where} must be {bound}, got {value!r}")
    return value


def _unknown(data: dict[str, Any], known: tuple[str, ...] | list[str], where: str) -> None:
    for key in data:
        if key not in known:
            raise SpecError(f"{where}: unknown key {key!r}; known: {', '.join(known)}")


def _parse_campaign(data: object, source: str) -> dict[str, Any]:
    where = f"{source} [campaign]"
    if not isinstance(data, dict):
        raise SpecError(f"{source}: needs a [campaign] table with duration_s and draws")
    _unknown(data, ("name", "description", "duration_s", "draws", "sampler", "seed", "metrics", "batch_flights"), where)
    for key in ("duration_s", "draws"):
        if key not in data:
            raise SpecError(f"{where}: {key} is required")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise SpecError(f"{where}: {key} must be a string, got {data[key]!r}")
    sampler = data.get("sampler", "lhs")
    if sampler not in SAMPLERS:
        raise SpecError(f"{where}: sampler must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
    metrics = data.get("metrics", list(METRICS))
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise SpecError(f"{where}: metrics must be a list of names, got {metrics!r}")
    for metric in metrics:
        if metric not in METRICS:
            raise SpecError(f"{where}: metrics: unknown metric {metric!r}; known: {', '.join(METRICS)}")
    chosen = tuple(m for m in METRICS if m in metrics or m == REQUIRED_METRIC)
    return {
        "name": data.get("name", Path(source).stem),
        "description": data.get("description", ""),
        "duration_s": _number(data["duration_s"], f"{where}: duration_s", 0.01, 3600.0),
        "draws": _integer(data["draws"], f"{where}: draws", 1, 100_000),
        "sampler": sampler,
        "seed": _integer(data.get("seed", 0), f"{where}: seed", 0, 2**63 - 1),
        "metrics": chosen,
        "batch_flights": _integer(data.get("batch_flights", 0), f"{where}: batch_flights", 0, 10_000),
    }


def _parse_factors(
    data: object, source: str, base: Path
) -> tuple[dict[str, tuple[Any, ...]], dict[str, Gait], dict[str, WorldProfile]]:
    where = f"{source} [factors]"
    if not isinstance(data, dict):
        raise SpecError(f"{where} must be a table, got {data!r}")
    _unknown(data, list(FACTOR_DEFAULTS), where)
    factors: dict[str, tuple[Any, ...]] = {}
    gaits: dict[str, Gait] = {}
    worlds: dict[str, WorldProfile] = {}
    for name, default in FACTOR_DEFAULTS.items():
        raw = data.get(name, [default])
        values = raw if isinstance(raw, list) else [raw]
        key = f"{where}: {name}"
        if not values:
            raise SpecError(f"{key} must name at least one value")
        if len(set(map(str, values))) != len(values):
            raise SpecError(f"{key} lists a value twice: {values!r}")
        checked = []
        for value in values:
            if name == "gait":
                if not isinstance(value, str):
                    raise SpecError(f"{key} must be gait names or .toml files, got {value!r}")
                try:
                    gaits[value] = load_gait(_relative(value, base))
                except GaitError as error:
                    raise SpecError(f"{key}: {error}") from None
            elif name == "world":
                if not isinstance(value, str):
                    raise SpecError(f"{key} must be profile names or .toml files, got {value!r}")
                try:
                    worlds[value] = load_world(_relative(value, base))
                except WorldError as error:
                    raise SpecError(f"{key}: {error}") from None
            elif name == "period_s":
                value = None if value is None else _number(value, key, 0.05, 600.0)
            elif name == "scale":
                if value not in SCALE_POLICIES:
                    value = _integer(value, f"{key} (analysis, seed or an integer n)", 1, 100)
            elif value not in _FACTOR_CHOICES[name]:
                raise SpecError(f"{key}: unknown value {value!r}; known: {', '.join(_FACTOR_CHOICES[name])}")
            checked.append(value)
        factors[name] = tuple(checked)
    return factors, gaits, worlds


def _analysis_scales(factors: dict[str, tuple[Any, ...]], gaits: dict[str, Gait], source: str) -> dict[str, int]:
    """The scale the analysis gives each gait (once per gait: it takes ~0.1 s), when a cell asks for it."""
    if "analysis" not in factors["scale"]:
        return {}
    scales = {}
    for name, gait in gaits.items():
        try:
            scales[name] = flying_scale(gait)
        except ValueError as error:
            raise SpecError(
                f"{source} [factors]: scale analysis for gait {name!r}: {error}; give an integer scale"
            ) from None
    return scales


def _relative(value: str, base: Path) -> str:
    """A file named relative to the spec's folder; names of the catalog pass through."""
    if value.endswith(SPEC_SUFFIX) and not Path(value).is_absolute():
        return str(base / value)
    return value


def _parse_random(data: object, source: str) -> dict[str, Distribution]:
    if not isinstance(data, dict):
        raise SpecError(f"{source} [random] must be a table of variables, got {data!r}")
    random: dict[str, Distribution] = {}
    for name, body in data.items():
        where = f"{source} [random.{name}]"
        if name not in VARIABLES:
            raise SpecError(f"{source} [random]: unknown variable {name!r}; known: {', '.join(VARIABLES)}")
        if not isinstance(body, dict):
            raise SpecError(f"{where} must be a table with a distribution, got {body!r}")
        variable = VARIABLES[name]
        kind = body.get("distribution")
        if kind not in DISTRIBUTIONS:
            raise SpecError(f"{where}: distribution must be one of {', '.join(DISTRIBUTIONS)}, got {kind!r}")
        if variable.is_seed != (kind == "seed"):
            raise SpecError(
                f"{where}: distribution must be {'seed' if variable.is_seed else 'uniform or normal'} "
                f"for {name}, got {kind!r}"
            )
        keys = {"uniform": ("low", "high"), "normal": ("mean", "std"), "seed": ()}[kind]
        _unknown(body, ("distribution", *keys), where)
        for key in keys:
            if key not in body:
                raise SpecError(f"{where}: a {kind} distribution needs {key}")
        values = {key: _number(body[key], f"{where}: {key}") for key in keys}
        if kind == "uniform":
            if not values["low"] <= values["high"]:
                raise SpecError(f"{where}: low must not exceed high, got {values['low']} > {values['high']}")
            lo, hi = values["low"], values["high"]
        elif kind == "normal":
            if values["std"] <= 0.0:
                raise SpecError(f"{where}: std must be > 0, got {values['std']}")
            lo, hi = values["mean"] - 6.0 * values["std"], values["mean"] + 6.0 * values["std"]
        else:
            lo, hi = variable.low, variable.high
        if lo < variable.low or hi > variable.high:
            raise SpecError(
                f"{where}: draws must stay in [{variable.low:g}, {variable.high:g}] "
                f"({variable.description}); this distribution reaches [{lo:g}, {hi:g}]"
                + (" within 6 std" if kind == "normal" else "")
            )
        random[name] = Distribution(kind, **values)
    return random


#: The drawn variables that make the air move.
_WIND_VARIABLES = ("wind_speed_m_s", "wind_vertical_m_s", "turbulence_sigma_m_s")


def _check_drawn_wind_has_drag(
    random: dict[str, Distribution], factors: dict[str, tuple], worlds: dict[str, WorldProfile], source: str
) -> None:
    """A drawn wind in a world without drag would push nothing, and a turbulence drawn apart from the wind in a world
    that ties it to the wind would contradict it: both refused at load, naming the world."""
    drawn = [name for name in _WIND_VARIABLES if name in random]
    if not drawn:
        return
    for name in factors.get("world", (FACTOR_DEFAULTS["world"],)):
        world = worlds.get(name) or load_world(name)
        if "turbulence_sigma_m_s" in random and world.wind.turbulence == TURBULENCE_FROM_WIND:
            raise SpecError(
                f"{source} [random.turbulence_sigma_m_s]: world {name!r} ties its turbulence to the mean wind "
                f'(turbulence = "{TURBULENCE_FROM_WIND}"): draw the wind speed, and the turbulence follows it'
            )
        if not world.aero.drags:
            raise SpecError(
                f"{source} [random.{drawn[0]}]: world {name!r} has no drag ([aero] rotor_drag_coefficient and "
                "body_drag_area_m2 are 0), so a drawn wind would push nothing: fly a world with drag (realistic) "
                "or draw no wind"
            )


def parse_spec(data: dict[str, Any], source: str, base: Path = Path(".")) -> CampaignSpec:
    """A spec from parsed TOML ``data``; ``source`` names it in errors, ``base`` is the folder files are named from."""
    _unknown(data, ("campaign", "factors", "random"), source)
    campaign = _parse_campaign(data.get("campaign"), source)
    factors, gaits, worlds = _parse_factors(data.get("factors", {}), source, base)
    random = _parse_random(data.get("random", {}), source)
    _check_drawn_wind_has_drag(random, factors, worlds, source)
    return CampaignSpec(
        **campaign,
        factors=factors,
        random=random,
        source=source,
        gaits=gaits,
        worlds=worlds,
        analysis_scales=_analysis_scales(factors, gaits, source),
    )


def load_spec(path: Path | str) -> CampaignSpec:
    """A spec from a TOML file; errors name the file and the key."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise SpecError(f"{path}: cannot read campaign spec: {error.strerror}") from None
    return spec_from_text(text, str(path), path.parent)


def spec_from_text(text: str, source: str, base: Path = Path(".")) -> CampaignSpec:
    """A spec from TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SpecError(f"{source}: not valid TOML: {error}") from None
    return parse_spec(data, source, base)


def example_names() -> list[str]:
    """The shipped example specs."""
    folder = resources.files("sitl.offline.campaign") / "specs"
    return sorted(p.name[: -len(SPEC_SUFFIX)] for p in folder.iterdir() if p.name.endswith(SPEC_SUFFIX))


def example_text(name: str) -> str:
    """The text of a shipped example spec."""
    if name not in example_names():
        raise SpecError(f"unknown example {name!r}; shipped: {', '.join(example_names())}")
    return (resources.files("sitl.offline.campaign") / "specs" / f"{name}{SPEC_SUFFIX}").read_text(encoding="utf-8")
