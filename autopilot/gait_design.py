"""Gaits designed rather than shrunk: optimise a gait's shape for lateral force or singularity margin under the
constraints a vehicle imposes (docs/gaits.md "Designed gaits").

Design variables, per rotor: the amplitude [deg], the touchdown phase (rotor 1's is kept: only the offsets matter)
and the duty factor; optionally the waveform (one search per waveform, the best kept); the legs and signs are the
starting gait's. Constraints, always: regular at level,
the eq.-(14) hover trim with the rotors' signs through the cycle, and the servo limits (travel [rad], rate [rad/s] at
the gait's period); optionally a floor on the margin, the accepted area or the capacity. Objective: maximise the
lateral-force capacity or the margin (:mod:`autopilot.tradeoff`). Optimiser: ``scipy.optimize.differential_evolution``
with a penalty for infeasible shapes, seeded (``seed``), started from the starting gait at its flying scale.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import differential_evolution

from autopilot.gaits import WAVEFORMS, Gait
from autopilot.singularity import analyze_tilt, flying_scale
from autopilot.tradeoff import lateral_capacity
from autopilot.vehicle_parameters import SEED, VehicleParameters

OBJECTIVES = ("capacity", "margin")
#: Floors a design may require (``--constraint NAME>=VALUE``).
CONSTRAINTS = ("margin_deg", "accepted_area_deg2", "lateral_capacity_n")
_DUTY_RANGE = (0.2, 0.8)
_INFEASIBLE = 1.0e3


@dataclass(frozen=True)
class DesignSpec:
    """What to optimise (``objective``), the floors (``minimums``: name → value), the servo limits (travel [rad],
    rate [rad/s]) and the optimiser's settings (``seed``, ``maxiter``, ``popsize``; analysis ``samples`` and
    ``resolution_deg``)."""

    objective: str = "capacity"
    minimums: tuple[tuple[str, float], ...] = ()
    servo_travel_rad: float = math.radians(60.0)
    servo_rate_rad_s: float = math.inf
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
    peak_tilt_rad: float
    peak_rate_rad_s: float


@dataclass(frozen=True)
class DesignResult:
    """The designed gait (scale 1), its score by the analysis, the optimiser's evaluations and wall time [s]."""

    gait: Gait
    score: ShapeScore
    objective_value: float
    evaluations: int
    wall_s: float


def score_shape(gait: Gait, samples: int = 1000, resolution_deg: float = 0.25,
                params: VehicleParameters = SEED) -> ShapeScore:
    """The analysis of ``gait`` at its own scale: singularity, hover trim, capacity, peak tilt and rate."""
    cycle = gait.cycle(samples)
    analysis = analyze_tilt(cycle.tilt_rad, resolution_deg, params)
    capacity = lateral_capacity(cycle.tilt_rad, params)
    return ShapeScore(analysis.singular_at_level, analysis.hover_feasible, analysis.margin_deg,
                      analysis.accepted_area_deg2, capacity.mean_n, float(np.max(np.abs(cycle.tilt_rad))),
                      float(np.max(np.abs(cycle.tilt_rate_rad_s))))


def violations(score: ShapeScore, spec: DesignSpec) -> list[str]:
    """Every constraint ``score`` breaks, named (empty: feasible)."""
    broken = []
    if score.singular_at_level:
        broken.append("singular at level")
    if not score.hover_feasible:
        broken.append("no hover trim with the rotors' signs")
    if score.peak_tilt_rad > spec.servo_travel_rad + 1e-12:
        broken.append(f"tilt {score.peak_tilt_rad:.4f} rad beyond the servo travel {spec.servo_travel_rad:.4f} rad")
    if score.peak_rate_rad_s > spec.servo_rate_rad_s:
        broken.append(f"tilt rate {score.peak_rate_rad_s:.3f} rad/s beyond the servo rate {spec.servo_rate_rad_s:.3f}")
    for name, floor in spec.minimums:
        value = getattr(score, name)
        if not (math.isfinite(value) and value >= floor):
            broken.append(f"{name} {value:.4g} below {floor:g}")
    return broken


def _shape(base: Gait, x: np.ndarray) -> Gait:
    amplitudes, offsets, duties = x[0:4], x[4:7], x[7:11]
    phases = [base.rotors[0].touchdown_phase] + [(base.rotors[0].touchdown_phase + o) % 1.0 for o in offsets]
    rotors = tuple(replace(r, amplitude_deg=float(a), touchdown_phase=float(p) % 1.0, duty_factor=float(d))
                   for r, a, p, d in zip(base.rotors, amplitudes, phases, duties))
    return replace(base, rotors=rotors, scale=1)


def _start(base: Gait) -> np.ndarray:
    """The starting gait at its flying scale, as design variables (amplitudes shrunk by 1/n)."""
    try:
        n = flying_scale(base)
    except ValueError:
        n = 10
    first = base.rotors[0].touchdown_phase
    offsets = [(r.touchdown_phase - first) % 1.0 for r in base.rotors[1:]]
    duties = [min(max(r.duty_factor, _DUTY_RANGE[0]), _DUTY_RANGE[1]) for r in base.rotors]
    return np.array([r.amplitude_deg / n for r in base.rotors] + offsets + duties)


def design_gait(base: Gait, spec: DesignSpec, name: str, params: VehicleParameters = SEED,
                waveforms: tuple[str, ...] = ()) -> DesignResult:
    """Optimise ``base``'s shape under ``spec``; with ``waveforms``, once per waveform (every rotor's) and the best
    feasible result is kept. The result is checked by :func:`score_shape` at 1000 samples; ``ValueError`` names what
    it breaks when no feasible shape was found."""
    if not waveforms:
        return _design_one(base, spec, name, params)
    results, errors = [], []
    for waveform in waveforms:
        if waveform not in WAVEFORMS or waveform == "constant":
            raise ValueError(f"unknown waveform {waveform!r}; known: {', '.join(w for w in WAVEFORMS if w != 'constant')}")
        shaped = replace(base, rotors=tuple(replace(r, waveform=waveform) for r in base.rotors))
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
    for constraint, _ in spec.minimums:
        if constraint not in CONSTRAINTS:
            raise ValueError(f"unknown constraint {constraint!r}; known: {', '.join(CONSTRAINTS)}")
    top_deg = min(89.0, math.degrees(spec.servo_travel_rad))
    bounds = [(0.0, top_deg)] * 4 + [(0.0, 1.0)] * 3 + [_DUTY_RANGE] * 4
    evaluations = 0

    # The search samples the cycle coarser than the final check: it aims a little above each floor.
    searching = replace(spec, minimums=tuple((n, v + (0.2 if n == "margin_deg" else 0.01 * abs(v)))
                                             for n, v in spec.minimums))

    def cost(x: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        score = score_shape(_shape(base, x), spec.samples, spec.resolution_deg, params)
        broken = violations(score, searching)
        if broken:
            return _INFEASIBLE + len(broken)
        value = score.lateral_capacity_n if spec.objective == "capacity" else score.margin_deg
        return -value

    start = time.perf_counter()
    x0 = np.clip(_start(base), [b[0] for b in bounds], [b[1] for b in bounds])
    result = differential_evolution(cost, bounds, seed=spec.seed, maxiter=spec.maxiter, popsize=spec.popsize,
                                    polish=False, x0=x0, tol=1e-8, updating="immediate")
    gait = replace(_shape(base, result.x), name=name,
                   description=f"designed from {base.name}: maximise {spec.objective}")
    score = score_shape(gait, 1000, 0.25, params)
    broken = violations(score, spec)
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

    lines = [f"name = {value(gait.name)}", f"description = {value(gait.description)}",
             f"period_s = {value(float(gait.period_s))}", f"scale = {gait.scale}", "", "[provenance]"]
    lines += [f"{k} = {value(v)}" for k, v in provenance.items()]
    for i, rotor in enumerate(gait.rotors, start=1):
        lines += ["", f"[rotors.{i}]", f"leg = {value(rotor.leg)}", f"touchdown_phase = {rotor.touchdown_phase!r}",
                  f"duty_factor = {rotor.duty_factor!r}", f"sign = {rotor.sign}",
                  f"amplitude_deg = {rotor.amplitude_deg!r}", f"waveform = {value(rotor.waveform)}"]
    return "\n".join(lines) + "\n"
