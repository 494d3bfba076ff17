"""Gaits as data: the tilt angles αᵢ(t) of the four rotors follow a cat's footfall pattern (seed Section 3.2).

A gait is read from a TOML file (the catalog ships in ``autopilot/gait_files/``; a user adds one by writing a file).
Per rotor it gives the leg it mimics, the touchdown phase and duty factor of that leg, a sign, an amplitude, a
swing waveform and a constant bias; for the whole gait a period T [s] and a scale n (α ← α/n, seed eq. 16).

The leg's fore–aft swing x(u) ∈ [−1, 1] is a function of its own phase u = (t/T − touchdown) mod 1: x = +1 at
touchdown (leg fully protracted), retraction through stance (u < duty factor) to x = −1 at lift-off, protraction
through swing back to +1. Then

    αᵢ(t) = (signᵢ · amplitudeᵢ · x(uᵢ) / max|x| + biasᵢ) / n

so ``amplitude_deg`` is the largest tilt of the unscaled, unbiased gait (``bias_deg`` defaults to 0; the catalog has
none) and |α| ≤ (amplitude + |bias|) / n. Waveforms (all periodic; α and α̇ continuous):

- ``retract_linear``: linear retraction through stance, cubic Hermite protraction through swing matching the stance
  slope at both ends (C¹; α̈ is piecewise linear, jumping at touchdown and lift-off);
- ``cosine``: half-cosine retraction and half-cosine protraction (C¹, α̇ = 0 at touchdown and lift-off);
- ``sine``: x = cos 2πu, duty factor unused (C^∞);
- ``constant``: x = 1 (fixed tilt; the ``fixed:A1,A2,A3,A4`` spec, angles in degrees).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

from autopilot.kernel import inner_stage
from autopilot.tilt import TiltSample

LEGS = ("LF", "LH", "RH", "RF")
WAVEFORMS: dict[str, int] = {"constant": 0, "retract_linear": 1, "cosine": 2, "sine": 3}
_WAVEFORM_CONSTANT, _WAVEFORM_RETRACT_LINEAR, _WAVEFORM_COSINE, _WAVEFORM_SINE = 0, 1, 2, 3
FIXED_PREFIX = "fixed:"
#: Every tilt the format holds stays below this [deg]: amplitude + |bias| < 90 per rotor, |A| < 90 for a fixed tilt.
TILT_LIMIT_DEG = 90.0
GAIT_FILE_SUFFIX = ".toml"


class GaitError(ValueError):
    """A gait name, spec or file that cannot be used; the message names the field or the file."""


@dataclass(frozen=True)
class RotorGait:
    """The pattern of one rotor: the leg it mimics and that leg's timing, and how the leg swing becomes tilt.

    ``touchdown_phase`` and ``duty_factor`` are fractions of the cycle; ``sign`` is +1 or −1; ``amplitude_deg`` is the
    largest swing of the unscaled gait [deg] about ``bias_deg``, a constant tilt [deg] added after the sign (both are
    scaled by 1/n). amplitude + |bias| < 90°.
    """

    leg: str
    touchdown_phase: float
    duty_factor: float
    sign: int
    amplitude_deg: float
    waveform: str
    bias_deg: float = 0.0

    @property
    def reach_deg(self) -> float:
        """amplitude + |bias| [deg]: the bound on |α| of the unscaled pattern (must stay below TILT_LIMIT_DEG)."""
        return self.amplitude_deg + abs(self.bias_deg)


class GaitTable(NamedTuple):
    """A gait in the form compiled code takes (see :func:`gait_tilt`). Arrays have one entry per rotor."""

    period_s: float
    touchdown_phase: np.ndarray
    duty_factor: np.ndarray
    gain_rad: np.ndarray  # sign · amplitude / (n · max|x|)
    waveform: np.ndarray  # int64 waveform ids
    swing_cubic: np.ndarray  # (4, 3): k, a, b of the Hermite swing x(v) = −1 + k v + a v² + b v³
    bias_rad: np.ndarray  # bias / n


def _hermite_swing(duty_factor: float) -> tuple[float, float, float]:
    """Coefficients (k, a, b) of x(v) = −1 + k v + a v² + b v³ on v ∈ [0, 1]: x(0) = −1, x(1) = 1, and slope
    x'(0) = x'(1) = k equal to the stance slope −2/β expressed in swing time."""
    k = -2.0 / duty_factor * (1.0 - duty_factor)
    b = 2.0 * k - 4.0
    a = 6.0 - 3.0 * k
    return k, a, b


def _waveform_peak(waveform: str, duty_factor: float) -> float:
    """max |x(u)| over the cycle (1 except for the Hermite swing, which overshoots for short duty factors).

    The swing's extremes are where x'(v) = k + 2a v + 3b v² = 0, solved in closed form (the design search builds a
    gait table per evaluation, and a companion-matrix root finder cost a fifth of its time)."""
    if waveform != "retract_linear":
        return 1.0
    k, a, b = _hermite_swing(duty_factor)
    if b == 0.0:
        stationary = [-k / (2.0 * a)] if a != 0.0 else []
    else:
        disc = 4.0 * a * a - 12.0 * b * k
        root = math.sqrt(disc) if disc >= 0.0 else math.nan
        stationary = [(-2.0 * a + root) / (6.0 * b), (-2.0 * a - root) / (6.0 * b)]
    peak = 1.0
    for v in stationary:
        if 0.0 < v < 1.0:  # False for NaN: no real stationary point
            peak = max(peak, abs(-1.0 + k * v + a * v**2 + b * v**3))
    return peak


@inner_stage
def _leg_swing(table: GaitTable, rotor: int, phase: float) -> tuple[float, float, float]:
    """x, dx/du, d²x/du² of one rotor's waveform at gait phase ``phase`` (cycles)."""
    waveform = table.waveform[rotor]
    if waveform == _WAVEFORM_CONSTANT:
        return 1.0, 0.0, 0.0
    u = phase - table.touchdown_phase[rotor]
    u -= math.floor(u)
    if waveform == _WAVEFORM_SINE:
        w = 2.0 * math.pi
        return math.cos(w * u), -w * math.sin(w * u), -w * w * math.cos(w * u)
    beta = table.duty_factor[rotor]
    if waveform == _WAVEFORM_COSINE:
        if u < beta:
            w = math.pi / beta
            return math.cos(w * u), -w * math.sin(w * u), -w * w * math.cos(w * u)
        w = math.pi / (1.0 - beta)
        v = u - beta
        return -math.cos(w * v), w * math.sin(w * v), w * w * math.cos(w * v)
    # retract_linear
    if u < beta:
        return 1.0 - 2.0 * u / beta, -2.0 / beta, 0.0
    span = 1.0 - beta
    v = (u - beta) / span
    k = table.swing_cubic[rotor, 0]
    a = table.swing_cubic[rotor, 1]
    b = table.swing_cubic[rotor, 2]
    x = -1.0 + v * (k + v * (a + v * b))
    dx = (k + v * (2.0 * a + 3.0 * b * v)) / span
    ddx = (2.0 * a + 6.0 * b * v) / (span * span)
    return x, dx, ddx


@njit(cache=True, error_model="numpy")
def gait_tilt(table: GaitTable, time_s: float, tilt: np.ndarray, tilt_rate: np.ndarray, tilt_accel: np.ndarray) -> None:
    """α [rad], α̇ [rad/s], α̈ [rad/s²] of the four rotors at ``time_s``, written into the three (4,) arrays."""
    phase = time_s / table.period_s
    inv_t = 1.0 / table.period_s
    for i in range(4):
        x, dx, ddx = _leg_swing(table, i, phase)
        g = table.gain_rad[i]
        tilt[i] = g * x + table.bias_rad[i]
        tilt_rate[i] = g * dx * inv_t
        tilt_accel[i] = g * ddx * inv_t * inv_t


@njit(cache=True, error_model="numpy")
def gait_tilt_series(
    table: GaitTable, times_s: np.ndarray, tilt: np.ndarray, tilt_rate: np.ndarray, tilt_accel: np.ndarray
) -> None:
    """:func:`gait_tilt` at each of ``times_s`` (n,), into (n, 4) arrays."""
    for k in range(times_s.shape[0]):
        gait_tilt(table, times_s[k], tilt[k], tilt_rate[k], tilt_accel[k])


@dataclass(frozen=True)
class GaitSeries:
    """α [rad], α̇ [rad/s], α̈ [rad/s²] of rotors 1..4 at ``time_s`` [s]; arrays (n, 4)."""

    time_s: np.ndarray
    tilt_rad: np.ndarray
    tilt_rate_rad_s: np.ndarray
    tilt_accel_rad_s2: np.ndarray


#: One entry per rotor, in rotor order.
FourRotors = tuple[RotorGait, RotorGait, RotorGait, RotorGait]


def four_rotors(rotors: Iterable[RotorGait]) -> FourRotors:
    """``rotors`` as a gait's four (ValueError if there are not exactly four)."""
    first, second, third, fourth = rotors
    return first, second, third, fourth


@dataclass(frozen=True)
class Gait:
    """A tilt gait: four :class:`RotorGait`, a period [s] and a scale n ≥ 1. Implements ``TiltSchedule``."""

    name: str
    description: str
    period_s: float
    scale: int
    rotors: FourRotors
    source: str = ""

    def with_period(self, period_s: float) -> Gait:
        """The same gait with another period [s] (finite, > 0)."""
        _check_positive("period_s", period_s, self.source or self.name)
        return replace(self, period_s=float(period_s))

    def with_scale(self, scale: int) -> Gait:
        """The same gait scaled by 1/n (seed eq. 16); n is an integer ≥ 1."""
        return replace(self, scale=_check_scale(scale, self.source or self.name))

    def with_amplitude(self, amplitude_deg: float) -> Gait:
        """The same gait with every rotor's amplitude set to ``amplitude_deg`` [deg] (amplitude + |bias| < 90)."""
        top = TILT_LIMIT_DEG - max(abs(r.bias_deg) for r in self.rotors)
        if not (math.isfinite(amplitude_deg) and 0.0 <= amplitude_deg < top):
            raise GaitError(f"{self.source or self.name}: amplitude_deg must be in [0, {top:g}), got {amplitude_deg!r}")
        return replace(self, rotors=four_rotors(replace(r, amplitude_deg=float(amplitude_deg)) for r in self.rotors))

    def with_start_phase(self, phase_cycles: float) -> Gait:
        """The same gait started ``phase_cycles`` (in [0, 1)) into its cycle: α_new(t) = α(t + phase · T)."""
        if isinstance(phase_cycles, bool) or not (isinstance(phase_cycles, (int, float)) and 0.0 <= phase_cycles < 1.0):
            raise GaitError(f"{self.source or self.name}: start phase must be a number in [0, 1), got {phase_cycles!r}")
        shifted = four_rotors(
            replace(r, touchdown_phase=((r.touchdown_phase - phase_cycles) % 1.0) % 1.0)  # -0.0 % 1 is 1
            for r in self.rotors
        )
        return replace(self, rotors=shifted)

    @property
    def label(self) -> str:
        """Name with period and scale, e.g. ``walk T=2s n=3``."""
        return f"{self.name} T={self.period_s:g}s n={self.scale}"

    def table(self) -> GaitTable:
        """The compiled form of this gait."""
        gain = np.array(
            [
                r.sign * math.radians(r.amplitude_deg) / (self.scale * _waveform_peak(r.waveform, r.duty_factor))
                for r in self.rotors
            ]
        )
        return GaitTable(
            float(self.period_s),
            np.array([r.touchdown_phase for r in self.rotors]),
            np.array([r.duty_factor for r in self.rotors]),
            gain,
            np.array([WAVEFORMS[r.waveform] for r in self.rotors], dtype=np.int64),
            np.array([_hermite_swing(r.duty_factor) for r in self.rotors]),
            np.array([math.radians(r.bias_deg) / self.scale for r in self.rotors]),
        )

    def sample(self, time_s: float) -> TiltSample:
        """α [rad] and α̇ [rad/s] at ``time_s`` [s]."""
        tilt, rate, accel = np.empty(4), np.empty(4), np.empty(4)
        gait_tilt(self.table(), float(time_s), tilt, rate, accel)
        return TiltSample(tilt, rate)

    def series(self, times_s: np.ndarray) -> GaitSeries:
        """α, α̇, α̈ at each of ``times_s`` [s]."""
        times = np.ascontiguousarray(times_s, dtype=np.float64).reshape(-1)
        tilt, rate, accel = (np.empty((times.size, 4)) for _ in range(3))
        gait_tilt_series(self.table(), times, tilt, rate, accel)
        return GaitSeries(times, tilt, rate, accel)

    def cycle(self, samples: int = 1000) -> GaitSeries:
        """One period sampled at ``samples`` evenly spaced times in [0, T)."""
        return self.series(np.arange(samples) * (self.period_s / samples))


# --- reading gait files -----------------------------------------------------------------------------------------------


def _check_positive(field: str, value: object, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise GaitError(f"{source}: {field} must be a finite number > 0, got {value!r}")
    return float(value)


def _check_scale(value: object, source: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise GaitError(f"{source}: scale must be an integer ≥ 1, got {value!r}")
    return value


def _rotor_from_table(entry: object, defaults: dict[str, object], where: str) -> RotorGait:
    if not isinstance(entry, dict):
        raise GaitError(f"{where} must be a table")
    required = {"leg", "touchdown_phase", "duty_factor", "sign", "amplitude_deg", "waveform"}
    known = required | {"bias_deg"}
    unknown = sorted(set(entry) - known)
    if unknown:
        raise GaitError(f"{where}: unknown field {unknown[0]!r} (fields: {', '.join(sorted(known))})")
    merged = {"bias_deg": 0.0, **defaults, **entry}
    for field in sorted(required):
        if field not in merged:
            raise GaitError(f"{where}.{field} is missing")
    leg = merged["leg"]
    if leg not in LEGS:
        raise GaitError(f"{where}.leg must be one of {', '.join(LEGS)}, got {leg!r}")
    waveform = merged["waveform"]
    if waveform not in WAVEFORMS:
        raise GaitError(f"{where}.waveform must be one of {', '.join(WAVEFORMS)}, got {waveform!r}")
    phase = merged["touchdown_phase"]
    if isinstance(phase, bool) or not isinstance(phase, (int, float)) or not (0.0 <= phase < 1.0):
        raise GaitError(f"{where}.touchdown_phase must be a number in [0, 1), got {phase!r}")
    duty = merged["duty_factor"]
    if isinstance(duty, bool) or not isinstance(duty, (int, float)) or not (0.0 < duty < 1.0):
        raise GaitError(f"{where}.duty_factor must be a number in (0, 1), got {duty!r}")
    sign = merged["sign"]
    if sign not in (1, -1) or isinstance(sign, bool):
        raise GaitError(f"{where}.sign must be 1 or -1, got {sign!r}")
    amplitude = merged["amplitude_deg"]
    if isinstance(amplitude, bool) or not isinstance(amplitude, (int, float)) or not (0.0 <= amplitude < 90.0):
        raise GaitError(f"{where}.amplitude_deg must be a number in [0, 90), got {amplitude!r}")
    bias = merged["bias_deg"]
    rotor = RotorGait(
        leg,
        float(phase),
        float(duty),
        int(sign),
        float(amplitude),
        waveform,
        float(bias) if isinstance(bias, (int, float)) and not isinstance(bias, bool) else math.nan,
    )
    if not rotor.reach_deg < TILT_LIMIT_DEG:
        raise GaitError(f"{where}.bias_deg must be a number with amplitude_deg + |bias_deg| < 90, got {bias!r}")
    return rotor


def parse_gait(text: str, source: str = "<text>", name: str | None = None) -> Gait:
    """A :class:`Gait` from the text of a gait file; any malformed field raises :class:`GaitError` naming it."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise GaitError(f"{source}: not valid TOML: {error}") from None
    known = {"name", "description", "period_s", "scale", "defaults", "rotors", "provenance"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise GaitError(f"{source}: unknown field {unknown[0]!r} (fields: {', '.join(sorted(known))})")
    gait_name = data.get("name", name)
    if not isinstance(gait_name, str) or not gait_name or any(c in gait_name for c in " :/,"):
        raise GaitError(f"{source}: name must be a non-empty string without spaces, ':', '/' or ',', got {gait_name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise GaitError(f"{source}: description must be a string")
    period = _check_positive("period_s", data.get("period_s", 1.0), source)
    scale = _check_scale(data.get("scale", 1), source)
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        raise GaitError(f"{source}: defaults must be a table")
    if not isinstance(data.get("provenance", {}), dict):  # how a designed gait was made; read by people, not tools
        raise GaitError(f"{source}: provenance must be a table")
    rotors = data.get("rotors")
    if not isinstance(rotors, dict) or sorted(rotors) != ["1", "2", "3", "4"]:
        found = sorted(rotors) if isinstance(rotors, dict) else rotors
        raise GaitError(f"{source}: rotors must have exactly the tables [rotors.1] .. [rotors.4], got {found!r}")
    parsed = tuple(_rotor_from_table(rotors[str(i)], defaults, f"{source}: rotors.{i}") for i in range(1, 5))
    return Gait(gait_name, description, period, scale, parsed, source)  # type: ignore[arg-type]


def _catalog_files(extra_dirs: Iterable[Path | str] = ()) -> dict[str, Path | resources.abc.Traversable]:
    files: dict[str, Path | resources.abc.Traversable] = {}
    for entry in sorted(resources.files("autopilot").joinpath("gait_files").iterdir(), key=lambda e: e.name):
        if entry.name.endswith(GAIT_FILE_SUFFIX):
            files[entry.name[: -len(GAIT_FILE_SUFFIX)]] = entry
    for directory in extra_dirs:
        for path in sorted(Path(directory).glob(f"*{GAIT_FILE_SUFFIX}")):
            files[path.stem] = path
    return files


def catalog_names(extra_dirs: Iterable[Path | str] = ()) -> list[str]:
    """Names of the shipped gaits plus those in ``extra_dirs`` (a file ``NAME.toml`` defines gait ``NAME``)."""
    return list(_catalog_files(extra_dirs))


def fixed_gait(spec: str) -> Gait:
    """The gait of a ``fixed:A1,A2,A3,A4`` spec: constant tilt, angles in degrees."""
    body = spec[len(FIXED_PREFIX) :]
    parts = body.split(",")
    try:
        angles = [float(p) for p in parts]
    except ValueError:
        angles = []
    if len(angles) != 4 or not all(math.isfinite(a) and abs(a) < 90.0 for a in angles):
        raise GaitError(f"{spec!r}: a fixed tilt is 'fixed:A1,A2,A3,A4' with four angles in degrees, |A| < 90")
    rotors = tuple(RotorGait(leg, 0.0, 0.5, 1 if a >= 0 else -1, abs(a), "constant") for leg, a in zip(LEGS, angles))
    return Gait(f"fixed:{','.join(f'{a:g}' for a in angles)}", "constant tilt", 1.0, 1, rotors, spec)  # type: ignore[arg-type]


def load_gait(spec: str, extra_dirs: Iterable[Path | str] = ()) -> Gait:
    """A gait by catalog name, ``fixed:A1,A2,A3,A4`` spec, or path to a ``.toml`` gait file.

    An unknown name raises :class:`GaitError` listing the known ones.
    """
    if spec.startswith(FIXED_PREFIX):
        return fixed_gait(spec)
    if spec.endswith(GAIT_FILE_SUFFIX):
        path = Path(spec)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as error:
            raise GaitError(f"{spec}: cannot read gait file: {error.strerror}") from None
        return parse_gait(text, str(path), name=path.stem)
    files = _catalog_files(extra_dirs)
    if spec not in files:
        raise GaitError(
            f"unknown gait {spec!r}; known: {', '.join(files)}, or fixed:A1,A2,A3,A4, or a path to a "
            f"{GAIT_FILE_SUFFIX} file"
        )
    entry = files[spec]
    return parse_gait(entry.read_text(encoding="utf-8"), f"{spec}{GAIT_FILE_SUFFIX}", name=spec)
