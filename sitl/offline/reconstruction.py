"""How much the seed's classification depends on our reconstruction of its gaits (docs/gaits.md, "The catalog and
why"): every combination of the choices the seed does not give, checked against what the seed reports.

Choices swept: the leg → rotor mapping (all 24), the signs (all 16), the duty factor (each gait's, ±0.1), the
waveform (retract_linear, cosine, sine) and the amplitude (20°–40°). The seed's classification (Sections 3–4): walk,
transverse gallop and rotary gallop singular at level unscaled and regular at 1/3; run and trot regular unscaled. A
variant "flies the run unscaled" when, besides, the run keeps the eq.-(14) hover trim with the rotors' signs at scale 1
(our flying-scale rule, docs/control.md).
"""

from __future__ import annotations

import functools
import itertools
from collections import defaultdict
from dataclasses import dataclass, replace

from autopilot.gaits import LEGS, WAVEFORMS, Gait, load_gait
from autopilot.singularity import hover_trim_feasible, level_singular

SEED_SINGULAR = ("walk", "transverse_gallop", "rotary_gallop")  # singular unscaled, regular at 1/3
SEED_REGULAR = ("run", "trot")  # regular unscaled
AMPLITUDES_DEG = (20.0, 25.0, 30.0, 35.0, 40.0)
DUTY_SHIFTS = (-0.1, 0.0, 0.1)
SWEPT_WAVEFORMS = tuple(w for w in WAVEFORMS if w != "constant")
OURS = {
    "mapping": LEGS,
    "signs": (1, 1, -1, -1),
    "duty_shift": 0.0,
    "waveform": "retract_linear",
    "amplitude_deg": 30.0,
}


@dataclass(frozen=True)
class Variant:
    """One reconstruction: rotor i mimics leg ``mapping[i]`` with sign ``signs[i]``; every gait's duty factor shifted
    by ``duty_shift``; one ``waveform`` and ``amplitude_deg`` for all rotors."""

    mapping: tuple[str, str, str, str]
    signs: tuple[int, int, int, int]
    duty_shift: float
    waveform: str
    amplitude_deg: float


@dataclass(frozen=True)
class VariantResult:
    """What a variant gives: the seed's classification reproduced, and the run flying unscaled."""

    variant: Variant
    reproduces: bool
    run_flies_unscaled: bool


def build(base: Gait, variant: Variant) -> Gait:
    """``base`` (a catalog gait: its legs' timing) rebuilt under ``variant``."""
    by_leg = {r.leg: r for r in base.rotors}
    rotors = tuple(
        replace(
            by_leg[leg],
            leg=leg,
            sign=sign,
            waveform=variant.waveform,
            amplitude_deg=variant.amplitude_deg,
            duty_factor=min(0.95, max(0.05, by_leg[leg].duty_factor + variant.duty_shift)),
        )
        for leg, sign in zip(variant.mapping, variant.signs)
    )
    return replace(base, rotors=rotors, scale=1)


@functools.cache
def _base(name: str) -> Gait:
    return load_gait(name)


def classify(variant: Variant, samples: int = 200) -> VariantResult:
    """Check ``variant`` against the seed's classification (cheap tests first: most variants fail early)."""
    reproduces = True
    for name in SEED_REGULAR:
        if level_singular(build(_base(name), variant), samples):
            reproduces = False
            break
    if reproduces:
        for name in SEED_SINGULAR:
            gait = build(_base(name), variant)
            if not level_singular(gait, samples) or level_singular(gait.with_scale(3), samples):
                reproduces = False
                break
    flies = reproduces and hover_trim_feasible(build(_base("run"), variant), samples)
    return VariantResult(variant, reproduces, flies)


def variants() -> list[Variant]:
    """Every combination of the swept choices (24 × 16 × 3 × 3 × 5 = 17,280)."""
    return [
        Variant(mapping, signs, shift, waveform, amplitude)
        for mapping in itertools.permutations(LEGS)
        for signs in itertools.product((1, -1), repeat=4)
        for shift in DUTY_SHIFTS
        for waveform in SWEPT_WAVEFORMS
        for amplitude in AMPLITUDES_DEG
    ]


def ours() -> Variant:
    """The catalog's own choices."""
    return Variant(
        tuple(OURS["mapping"]),
        tuple(OURS["signs"]),
        OURS["duty_shift"],
        OURS["waveform"],  # type: ignore
        OURS["amplitude_deg"],
    )  # type: ignore[arg-type]


@dataclass(frozen=True)
class Sweep:
    """The sweep's answer: variants in all, reproducing the seed, also flying the run unscaled; per choice and value
    (``by_choice[choice][value]``: (variants, reproducing)); the variants flying the run unscaled; ours."""

    total: int
    reproducing: int
    run_unscaled: int
    by_choice: dict[str, dict[str, tuple[int, int]]]
    flying: tuple[Variant, ...]
    ours: VariantResult


def sweep(samples: int = 200) -> Sweep:
    """Classify every variant (about 15 s on one core)."""
    results = [classify(v, samples) for v in variants()]
    by_choice: dict[str, dict[str, list[int]]] = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    for r in results:
        v = r.variant
        for choice, value in (
            ("mapping", ",".join(v.mapping)),
            ("signs", ",".join(f"{s:+d}" for s in v.signs)),
            ("duty_shift", f"{v.duty_shift:+g}"),
            ("waveform", v.waveform),
            ("amplitude_deg", f"{v.amplitude_deg:g}"),
        ):
            cell = by_choice[choice][value]
            cell[0] += 1
            cell[1] += r.reproduces
    return Sweep(
        len(results),
        sum(r.reproduces for r in results),
        sum(r.run_flies_unscaled for r in results),
        {c: {k: (n, h) for k, (n, h) in values.items()} for c, values in by_choice.items()},
        tuple(r.variant for r in results if r.run_flies_unscaled),
        classify(ours(), samples),
    )
