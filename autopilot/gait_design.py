"""Gaits designed rather than shrunk: optimise a gait's shape for lateral force or singularity margin under the
constraints a vehicle imposes (docs/gaits.md "Designed gaits").

Design variables, per rotor: the amplitude [deg], the touchdown phase (rotor 1's is kept: only the offsets matter)
and the duty factor; optionally the constant bias [deg] (``DesignSpec.vary_bias``) and the waveform (one search per
waveform, the best kept); the legs and signs are the starting gait's. Constraints, always: regular at level,
the eq.-(14) hover trim with the rotors' signs through the cycle, the trim's rotor speeds inside the rotor-speed limits
with headroom for control (``DesignSpec.rotor_headroom``: a share of the hover speed kept free at each end), the
servo limits (travel [rad], rate [rad/s] at the gait's period), and a steady push the position loop can lean against
(:func:`holdable_push_n`); optionally a
floor or a ceiling on the margin, the accepted area, the capacity or the steady push. Objective: maximise the
lateral-force capacity or the margin (:mod:`autopilot.tradeoff`). Optimiser: ``scipy.optimize.differential_evolution``
with a penalty for infeasible shapes, seeded (``seed``), started from the starting gait at its flying scale.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import differential_evolution

from autopilot.gains import SEED_CONTROL, ControlSpec
from autopilot.gaits import TILT_LIMIT_DEG, WAVEFORMS, Gait, four_rotors
from autopilot.layout import Layout
from autopilot.singularity import analyze_tilt, flying_scale, trim_rows
from autopilot.tradeoff import lateral_capacity
from autopilot.vehicle_parameters import SEED, VehicleParameters

OBJECTIVES = ("capacity", "margin")
#: What a design may bound from below or above (``--constraint NAME>=VALUE`` / ``NAME<=VALUE``).
CONSTRAINTS = ("margin_deg", "accepted_area_deg2", "lateral_capacity_n", "lateral_net_n")
LIMIT_OPS = (">=", "<=")
_DUTY_RANGE = (0.2, 0.8)
_INFEASIBLE = 1.0e3


def holdable_push_n(params: VehicleParameters = SEED, control: ControlSpec = SEED_CONTROL) -> float:
    """The largest steady horizontal push [N] the position loop can cancel: mass times the smaller of its
    acceleration limit and g·tan(its tilt limit). A gait whose cycle-mean lateral force exceeds it drifts away (a
    constant tilt pushing 6.7 m/s² diverged, 5.3 m/s² flew; docs/gaits.md "Designed gaits")."""
    accel = min(control.max_horizontal_accel_m_s2, params.gravity_m_s2 * math.tan(control.max_tilt_rad))
    return params.mass_kg * accel


@dataclass(frozen=True)
class DesignSpec:
    """What to optimise (``objective``), the bounds (``limits``: (name, ">=" or "<=", value)), the servo limits
    (travel ``servo_min_rad`` … ``servo_max_rad`` [rad], rate [rad/s]), the largest steady lateral push [N]
    (``max_push_n``), the rotor-speed headroom (``rotor_headroom``, a share of the hover speed), whether the per-rotor
    bias is a variable (``vary_bias``; else the starting gait's is kept) and the optimiser's settings (``seed``,
    ``maxiter``, ``popsize``; analysis ``samples`` and ``resolution_deg``)."""

    objective: str = "capacity"
    limits: tuple[tuple[str, str, float], ...] = ()
    servo_min_rad: float = -math.radians(60.0)
    servo_max_rad: float = math.radians(60.0)
    servo_rate_rad_s: float = math.inf
    max_push_n: float = holdable_push_n()
    vary_bias: bool = False
    rotor_headroom: float = 0.25  # of the hover speed, kept between the trim's rotor speeds and each speed limit
    seed: int = 0
    maxiter: int = 60
    popsize: int = 12
    samples: int = 400
    resolution_deg: float = 0.25


@dataclass(frozen=True)
class ShapeScore:
    """What the analysis says of one shape (the numbers the constraints and the objective read)."""

    singular_at_level: bool
    hover_feasible: bool
    margin_deg: float
    accepted_area_deg2: float
    lateral_capacity_n: float
    lateral_net_n: float
    lowest_tilt_rad: float
    highest_tilt_rad: float
    peak_rate_rad_s: float
    lowest_trim_speed_rad_s: float  # |ϖ| of the hover trim over the cycle (NaN where it does not exist)
    highest_trim_speed_rad_s: float


@dataclass(frozen=True)
class DesignResult:
    """The designed gait (scale 1), its score by the analysis, the optimiser's evaluations and wall time [s]."""

    gait: Gait
    score: ShapeScore
    objective_value: float
    evaluations: int
    wall_s: float


def score_shape(
    gait: Gait, samples: int = 1000, resolution_deg: float = 0.25, params: VehicleParameters = SEED
) -> ShapeScore:
    """The analysis of ``gait`` at its own scale: singularity, hover trim, capacity, peak tilt and rate."""
    cycle = gait.cycle(samples)
    w = trim_rows(cycle.tilt_rad, params)
    analysis = analyze_tilt(cycle.tilt_rad, resolution_deg, params, hover_trim=w)
    capacity = lateral_capacity(cycle.tilt_rad, params, hover_trim=w)
    speeds = np.sqrt(np.abs(w))  # wᵢ = ϖᵢ|ϖᵢ|
    finite = np.all(np.isfinite(speeds))
    return ShapeScore(
        singular_at_level=analysis.singular_at_level,
        hover_feasible=analysis.hover_feasible,
        margin_deg=analysis.margin_deg,
        accepted_area_deg2=analysis.accepted_area_deg2,
        lateral_capacity_n=capacity.mean_n,
        lateral_net_n=capacity.net_n,
        lowest_tilt_rad=float(np.min(cycle.tilt_rad)),
        highest_tilt_rad=float(np.max(cycle.tilt_rad)),
        peak_rate_rad_s=float(np.max(np.abs(cycle.tilt_rate_rad_s))),
        lowest_trim_speed_rad_s=float(np.min(speeds)) if finite else math.nan,
        highest_trim_speed_rad_s=float(np.max(speeds)) if finite else math.nan,
    )


def violations(score: ShapeScore, spec: DesignSpec, params: VehicleParameters = SEED) -> list[str]:
    """Every constraint ``score`` breaks, named (empty: feasible)."""
    broken = []
    if score.singular_at_level:
        broken.append("singular at level")
    if not score.hover_feasible:
        broken.append("no hover trim with the rotors' signs")
    headroom = spec.rotor_headroom * params.hover_rotor_speed_rad_s()
    low, high = params.rotor_speed_min_rad_s + headroom, params.rotor_speed_max_rad_s - headroom
    if not (low <= score.lowest_trim_speed_rad_s and score.highest_trim_speed_rad_s <= high):
        broken.append(
            f"trim rotor speeds {score.lowest_trim_speed_rad_s:.0f} … {score.highest_trim_speed_rad_s:.0f} rad/s "
            f"outside {low:.0f} … {high:.0f} rad/s (the speed limits less {spec.rotor_headroom:.0%} of the hover "
            "speed for control)"
        )
    if score.lowest_tilt_rad < spec.servo_min_rad - 1e-12 or score.highest_tilt_rad > spec.servo_max_rad + 1e-12:
        broken.append(
            f"tilt {score.lowest_tilt_rad:.4f} … {score.highest_tilt_rad:.4f} rad beyond the servo travel "
            f"{spec.servo_min_rad:.4f} … {spec.servo_max_rad:.4f} rad"
        )
    if score.peak_rate_rad_s > spec.servo_rate_rad_s:
        broken.append(f"tilt rate {score.peak_rate_rad_s:.3f} rad/s beyond the servo rate {spec.servo_rate_rad_s:.3f}")
    if not score.lateral_net_n <= spec.max_push_n:
        broken.append(
            f"steady push {score.lateral_net_n:.4g} N beyond the {spec.max_push_n:.4g} N the position loop can hold"
        )
    for name, op, bound in spec.limits:
        value = getattr(score, name)
        if not (math.isfinite(value) and (value >= bound if op == ">=" else value <= bound)):
            broken.append(f"{name} {value:.4g} {'below' if op == '>=' else 'above'} {bound:g}")
    return broken


# The design vector: amplitudes [deg], phase offsets of rotors 2–4 from rotor 1 [cycles], duty factors, and (with
# vary_bias) biases [deg].
_DESIGN = Layout("gait design vector", amplitudes=4, offsets=3, duties=4, biases=4)
_AMPLITUDES, _OFFSETS, _DUTIES, _BIASES = (b.slice for b in _DESIGN.blocks)


def _shape(base: Gait, x: np.ndarray) -> Gait:
    amplitudes, offsets, duties = x[_AMPLITUDES], x[_OFFSETS], x[_DUTIES]
    biases = x[_BIASES] if x.size > _BIASES.start else [r.bias_deg for r in base.rotors]
    phases = [base.rotors[0].touchdown_phase] + [(base.rotors[0].touchdown_phase + o) % 1.0 for o in offsets]
    rotors = four_rotors(
        replace(r, amplitude_deg=float(a), touchdown_phase=float(p) % 1.0, duty_factor=float(d), bias_deg=float(c))
        for r, a, p, d, c in zip(base.rotors, amplitudes, phases, duties, biases)
    )
    return replace(base, rotors=rotors, scale=1)


def _start(base: Gait, vary_bias: bool) -> np.ndarray:
    """The starting gait at its flying scale, as design variables (amplitudes and biases shrunk by 1/n)."""
    try:
        n = flying_scale(base)
    except ValueError:
        n = 10
    first = base.rotors[0].touchdown_phase
    offsets = [(r.touchdown_phase - first) % 1.0 for r in base.rotors[1:]]
    duties = [min(max(r.duty_factor, _DUTY_RANGE[0]), _DUTY_RANGE[1]) for r in base.rotors]
    biases = [r.bias_deg / n for r in base.rotors] if vary_bias else []
    return np.array([r.amplitude_deg / n for r in base.rotors] + offsets + duties + biases)


def _writable(gait: Gait) -> bool:
    """Whether the gait file format accepts the shape (amplitude + |bias| < 90° per rotor)."""
    return all(r.reach_deg < TILT_LIMIT_DEG for r in gait.rotors)


def design_gait(
    base: Gait, spec: DesignSpec, name: str, params: VehicleParameters = SEED, waveforms: tuple[str, ...] = ()
) -> DesignResult:
    """Optimise ``base``'s shape under ``spec``; with ``waveforms``, once per waveform (every rotor's) and the best
    feasible result is kept. The result is checked by :func:`score_shape` at 1000 samples; ``ValueError`` names what
    it breaks when no feasible shape was found."""
    if not waveforms:
        return _design_one(base, spec, name, params)
    results, errors = [], []
    for waveform in waveforms:
        if waveform not in WAVEFORMS or waveform == "constant":
            raise ValueError(
                f"unknown waveform {waveform!r}; known: {', '.join(w for w in WAVEFORMS if w != 'constant')}"
            )
        shaped = replace(base, rotors=four_rotors(replace(r, waveform=waveform) for r in base.rotors))
        try:
            results.append(_design_one(shaped, spec, name, params))
        except ValueError as error:
            errors.append(str(error))
    if not results:
        raise ValueError("; ".join(errors))
    best = max(results, key=lambda r: r.objective_value)
    return replace(best, evaluations=sum(r.evaluations for r in results), wall_s=sum(r.wall_s for r in results))


def _design_one(base: Gait, spec: DesignSpec, name: str, params: VehicleParameters) -> DesignResult:
    if spec.objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {spec.objective!r}; known: {', '.join(OBJECTIVES)}")
    for constraint, op, _ in spec.limits:
        if constraint not in CONSTRAINTS or op not in LIMIT_OPS:
            raise ValueError(
                f"unknown constraint {constraint!r} {op!r}; known: {', '.join(CONSTRAINTS)} with "
                f"{' or '.join(LIMIT_OPS)}"
            )
    low_deg, high_deg = max(-89.0, math.degrees(spec.servo_min_rad)), min(89.0, math.degrees(spec.servo_max_rad))
    swing = (0.0, min(-low_deg, high_deg))  # a swing spans ± its amplitude
    bounds = [swing] * 4 + [(0.0, 1.0)] * 3 + [_DUTY_RANGE] * 4 + [(low_deg, high_deg)] * (4 * spec.vary_bias)
    evaluations = 0

    # The search samples the cycle coarser than the final check: it aims a little inside each bound.
    def inside(name: str, op: str, v: float) -> tuple[str, str, float]:
        step = 0.2 if name == "margin_deg" else 0.01 * abs(v)
        return name, op, v + step if op == ">=" else v - step

    searching = replace(spec, limits=tuple(inside(*limit) for limit in spec.limits), max_push_n=0.99 * spec.max_push_n)

    def cost(x: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        shape = _shape(base, x)
        if not _writable(shape):
            return 2.0 * _INFEASIBLE
        score = score_shape(shape, spec.samples, spec.resolution_deg, params)
        broken = violations(score, searching, params)
        if broken:
            return _INFEASIBLE + len(broken)
        value = score.lateral_capacity_n if spec.objective == "capacity" else score.margin_deg
        return -value

    start = time.perf_counter()
    x0 = np.clip(_start(base, spec.vary_bias), [b[0] for b in bounds], [b[1] for b in bounds])
    result = differential_evolution(
        cost,
        bounds,
        seed=spec.seed,
        maxiter=spec.maxiter,
        popsize=spec.popsize,
        polish=False,
        x0=x0,
        tol=1e-8,
        updating="immediate",
    )
    gait = replace(
        _shape(base, result.x), name=name, description=f"designed from {base.name}: maximise {spec.objective}"
    )
    score = score_shape(gait, 1000, 0.25, params)
    broken = violations(score, spec, params) + ([] if _writable(gait) else ["amplitude + |bias| reaches 90 deg"])
    if broken:
        raise ValueError(f"no feasible design found from {base.name!r} (seed {spec.seed}): {'; '.join(broken)}")
    value = score.lateral_capacity_n if spec.objective == "capacity" else score.margin_deg
    return DesignResult(gait, score, value, evaluations, time.perf_counter() - start)


def gait_toml(gait: Gait, provenance: dict[str, object]) -> str:
    """The text of a gait file for ``gait`` (every rotor spelled out) with a ``[provenance]`` table."""

    def value(v: object) -> str:
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(e) for e in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    lines = [
        f"name = {value(gait.name)}",
        f"description = {value(gait.description)}",
        f"period_s = {value(float(gait.period_s))}",
        f"scale = {gait.scale}",
        "",
        "[provenance]",
    ]
    lines += [f"{k} = {value(v)}" for k, v in provenance.items()]
    for i, rotor in enumerate(gait.rotors, start=1):
        lines += [
            "",
            f"[rotors.{i}]",
            f"leg = {value(rotor.leg)}",
            f"touchdown_phase = {rotor.touchdown_phase!r}",
            f"duty_factor = {rotor.duty_factor!r}",
            f"sign = {rotor.sign}",
            f"amplitude_deg = {rotor.amplitude_deg!r}",
            f"waveform = {value(rotor.waveform)}",
        ]
        if rotor.bias_deg != 0.0:
            lines.append(f"bias_deg = {rotor.bias_deg!r}")
    return "\n".join(lines) + "\n"
