"""The seed's experiment grid (Sections 5–6), flown in process and in parallel.

Grid: gaits walk, run, transverse gallop, rotary gallop and trot × periods 1, 2, 3 s × {conventional, modified}
decoupler × {rectilinear, circle} reference × {paper, exact} law, each gait at the scale the gait analysis requires
(``scale_policy="analysis"``: the smallest n that is regular at level and keeps a hover trim through the cycle) or at
the seed's scales (``"seed"``: 1/3 for walk and both gallops, 1 for run and trot). Metric: ``sup_error_m`` of
:mod:`autopilot.metrics` (max position error over the last half of each flight).
"""

from __future__ import annotations

import functools
import json
import multiprocessing
import os
import sys
import time
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

from tqdm import tqdm

from autopilot.controller import CONTROLLERS, ControlChoice
from autopilot.gains import control_spec
from autopilot.gaits import load_gait
from autopilot.singularity import flying_scale
from sitl.closed_loop import FlightConfig
from sitl.offline.claims import DIVERGED_M
from sitl.world import WorldProfile, load_world

PAPER_GAITS = ("walk", "run", "transverse_gallop", "rotary_gallop", "trot")
GAIT_AXIS_LABELS = {"walk": "W", "run": "R", "transverse_gallop": "TG", "rotary_gallop": "RG", "trot": "T"}
PAPER_PERIODS_S = (1.0, 2.0, 3.0)
PAPER_REFERENCES = ("rectilinear", "circle")
PAPER_DECOUPLERS = ("conventional", "modified")
PAPER_LAWS = ("paper", "exact")
SEED_SCALES = {"walk": 3, "run": 1, "transverse_gallop": 3, "rotary_gallop": 3, "trot": 1}
SCALE_POLICIES = ("analysis", "seed")


@dataclass(frozen=True)
class Case:
    """One flight of the grid."""

    gait: str
    scale: int
    period_s: float
    reference: str
    decoupler: str
    law: str
    duration_s: float
    world: str = "ideal"
    feedforward: str = "preview"
    plant_gyro: bool = True
    position_loop: str = "pd"
    nav: str = "truth"
    disturbance_rejection: str = "off"
    controller: str = "fl"

    @property
    def choice(self) -> ControlChoice:
        """The controller, law, decoupler and feed-forward it flies, typed (validated on building)."""
        return ControlChoice(
            controller=self.controller, law=self.law, decoupler=self.decoupler, feedforward=self.feedforward
        )


@dataclass(frozen=True)
class CaseResult:
    """The outcome of one :class:`Case` (errors in m; counts of autopilot ticks; see
    :class:`sitl.flight_results.FlightEffort` for the effort fields)."""

    case: Case
    sup_error_m: float
    rms_error_m: float
    singular_events: int
    clipped_events: int
    rotor_saturated_steps: int
    steps_per_s: float
    saturation_fraction: float = 0.0
    attitude_error_rms_rad: float = 0.0
    rotor_effort_rms_rad_s2: float = 0.0


def required_scale(gait_name: str, policy: str = "analysis") -> int:
    """The scale a gait is flown at: by the analysis (regular at level and a hover trim throughout), or the seed's."""
    if policy == "seed":
        return SEED_SCALES[gait_name]
    if policy != "analysis":
        raise ValueError(f"unknown scale policy {policy!r}; known: {', '.join(SCALE_POLICIES)}")
    return flying_scale(load_gait(gait_name))


def paper_cases(
    duration_s: float = 120.0,
    policy: str = "analysis",
    gaits: Iterable[str] = PAPER_GAITS,
    world: str = "ideal",
    feedforward: str = "preview",
    plant_gyro: bool = True,
    position_loop: str = "pd",
    nav: str = "truth",
    disturbance_rejection: str = "off",
    controller: str = "fl",
) -> list[Case]:
    """Every case of the grid, in a fixed order, in ``world`` (a profile name or file) with ``feedforward``, the
    ``position_loop`` (:data:`autopilot.gains.POSITION_LOOPS`), ``disturbance_rejection`` (off, on) and the
    ``controller`` (fl, cascade)."""
    load_world(world)  # refuse a bad profile before any flight
    control_spec(position_loop, disturbance_rejection)  # refuse unknown names before any flight
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; known: {', '.join(CONTROLLERS)}")
    scales = {g: required_scale(g, policy) for g in gaits}
    return [
        Case(
            gait=g,
            scale=scales[g],
            period_s=period,
            reference=reference,
            decoupler=decoupler,
            law=law,
            duration_s=duration_s,
            world=world,
            feedforward=feedforward,
            plant_gyro=plant_gyro,
            position_loop=position_loop,
            nav=nav,
            disturbance_rejection=disturbance_rejection,
            controller=controller,
        )
        for law in PAPER_LAWS
        for reference in PAPER_REFERENCES
        for g in scales
        for period in PAPER_PERIODS_S
        for decoupler in PAPER_DECOUPLERS
    ]


def fly_case(case: Case) -> CaseResult:
    """Fly one case in this process (the seed's airborne start, free flight)."""
    from sitl.closed_loop import fly

    gait = load_gait(case.gait).with_scale(case.scale).with_period(case.period_s)
    flight = fly(
        gait,
        case.reference,
        FlightConfig(
            choice=case.choice,
            world=_world(case.world),
            nav=case.nav,
            duration_s=case.duration_s,
            spec=control_spec(case.position_loop, case.disturbance_rejection),
            log_rate_hz=100.0,
            gyroscopic=case.plant_gyro,
        ),
    )
    effort = flight.effort()
    return CaseResult(
        case=case,
        sup_error_m=flight.metrics.sup_error_m,
        rms_error_m=flight.metrics.rms_error_m,
        singular_events=flight.singular_events,
        clipped_events=flight.clipped_events,
        rotor_saturated_steps=flight.rotor_saturated_steps,
        steps_per_s=flight.steps_per_s,
        saturation_fraction=effort.saturation_fraction,
        attitude_error_rms_rad=effort.attitude_error_rms_rad,
        rotor_effort_rms_rad_s2=effort.rotor_effort_rms_rad_s2,
    )


@functools.lru_cache(maxsize=8)
def _world(name_or_path: str) -> WorldProfile:
    return load_world(name_or_path)


def warm_up() -> None:
    """Compile the closed loop or load it from numba's cache (one short flight) in this process."""
    fly_case(Case("trot", 1, 1.0, "circle", "modified", "exact", 0.01))


def run_grid(cases: list[Case], workers: int, show_progress: bool = False) -> list[CaseResult]:
    """Fly ``cases`` on ``workers`` processes (forked after the compiled code is loaded); results in case order.
    ``show_progress``: a progress bar on stderr (tqdm)."""
    warm_up()
    bar = tqdm(total=len(cases), unit=" flights", disable=not show_progress, file=sys.stderr)
    try:
        if workers <= 1:
            results = []
            for case in cases:
                results.append(fly_case(case))
                bar.update()
            return results
        context = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        by_index: dict[int, CaseResult] = {}
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(fly_case, case): i for i, case in enumerate(cases)}
            for future in as_completed(futures):
                by_index[futures[future]] = future.result()
                bar.update()
        return [by_index[i] for i in range(len(cases))]
    finally:
        bar.close()


def results_json(results: list[CaseResult], wall_s: float, policy: str) -> dict[str, object]:
    """The grid as one JSON-ready object."""
    return {
        "metric": "sup_error_m: max of |P - P_ref| over the last half of each flight (docs/reproduction.md)",
        "scale_policy": policy,
        "wall_s": wall_s,
        "cases": [{**asdict(r.case), **{k: v for k, v in asdict(r).items() if k != "case"}} for r in results],
    }


def results_markdown(results: list[CaseResult]) -> str:
    """One Markdown table per law and reference: rows gait × period, columns both decouplers and the reduction."""
    index = {(r.case.law, r.case.reference, r.case.gait, r.case.period_s, r.case.decoupler): r for r in results}
    laws = sorted({r.case.law for r in results}, key=PAPER_LAWS.index)
    references = sorted({r.case.reference for r in results}, key=PAPER_REFERENCES.index)
    gaits = [g for g in PAPER_GAITS if any(r.case.gait == g for r in results)]
    periods = sorted({r.case.period_s for r in results})
    lines: list[str] = []
    for law in laws:
        for reference in references:
            lines += [
                f"**{reference}, {law} law** (sup error [m], last half of each flight; per decoupler "
                "conventional / modified: saturation = share of ticks with a rotor at a speed limit, guard = "
                "ticks of the damped inverse, att = RMS attitude error [mrad], U = RMS rotor effort [rad/s²])",
                "",
                "| gait | scale | T [s] | conventional | modified | modified / conventional | saturation | "
                "guard | att | U |",
                "|---|---|---|---|---|---|---|---|---|---|",
            ]
            for gait in gaits:
                for period in periods:
                    conv = index.get((law, reference, gait, period, "conventional"))
                    mod = index.get((law, reference, gait, period, "modified"))
                    if conv is None or mod is None:
                        continue
                    ratio = mod.sup_error_m / conv.sup_error_m if conv.sup_error_m > 0 else float("nan")
                    lines.append(
                        f"| {gait} | 1/{conv.case.scale} | {period:g} | {conv.sup_error_m:.4g} | "
                        f"{mod.sup_error_m:.4g} | {ratio:.3f} | {conv.saturation_fraction:.1%} / "
                        f"{mod.saturation_fraction:.1%} | {conv.singular_events} / {mod.singular_events} | "
                        f"{1e3 * conv.attitude_error_rms_rad:.3g} / {1e3 * mod.attitude_error_rms_rad:.3g} | "
                        f"{conv.rotor_effort_rms_rad_s2:.0f} / {mod.rotor_effort_rms_rad_s2:.0f} |"
                    )
            lines.append("")
    return "\n".join(lines)


def claims_markdown(results: list[CaseResult]) -> str:
    """The seed's claims (docs/model.md §8) checked against the grid, case by case, as Markdown."""
    index = {
        (r.case.law, r.case.reference, r.case.gait, r.case.period_s, r.case.decoupler): r.sup_error_m for r in results
    }
    laws = [law for law in PAPER_LAWS if any(r.case.law == law for r in results)]
    references = [ref for ref in PAPER_REFERENCES if any(r.case.reference == ref for r in results)]
    gaits = [g for g in PAPER_GAITS if any(r.case.gait == g for r in results)]
    periods = sorted({r.case.period_s for r in results})
    lines = ["**Claim 1: the modified decoupler reduces the error for every gait and period.**", ""]
    exceptions, total, diverged = [], 0, []
    for law in laws:
        for ref in references:
            for g in gaits:
                for t in periods:
                    conv, mod = index[(law, ref, g, t, "conventional")], index[(law, ref, g, t, "modified")]
                    if not (conv < DIVERGED_M or mod < DIVERGED_M):
                        diverged.append(f"{g} T={t:g} s, {ref}, {law} law")
                        continue
                    total += 1
                    if not mod < conv:
                        exceptions.append(f"{g} T={t:g} s, {ref}, {law} law ({mod:.4g} ≥ {conv:.4g} m)")
    lines.append(
        f"Holds in {total - len(exceptions)} of {total} (gait, period, reference, law) cases"
        + (
            f" where at least one decoupler flew ({len(diverged)} where both diverged, sup error > "
            f"{DIVERGED_M:g} m, left out: {'; '.join(diverged)})"
            if diverged
            else ""
        )
        + "."
        + (" Exceptions: " + "; ".join(exceptions) + "." if exceptions else "")
    )
    lines += [
        "",
        "**Claim 2: the longer the period, the larger the error.** Cases whose sup error grows "
        "monotonically with T (1 → 2 → 3 s):",
        "",
        "| law | decoupler | reference | grows with T | does not |",
        "|---|---|---|---|---|",
    ]
    for law in laws:
        for dec in PAPER_DECOUPLERS:
            for ref in references:
                grows = [
                    g
                    for g in gaits
                    if all(
                        index[(law, ref, g, a, dec)] <= index[(law, ref, g, b, dec)]
                        for a, b in zip(periods, periods[1:])
                    )
                ]
                rest = [g for g in gaits if g not in grows]
                lines.append(f"| {law} | {dec} | {ref} | {', '.join(grows) or '–'} | {', '.join(rest) or '–'} |")
    lines += [
        "",
        "**Claim 3: the walk is barely affected by the period, the run strongly.** Period sensitivity = "
        "max / min of the sup error over T = 1, 2, 3 s:",
        "",
        "| law | decoupler | reference | " + " | ".join(gaits) + " |",
        "|---|---|---|" + "---|" * len(gaits),
    ]
    for law in laws:
        for dec in PAPER_DECOUPLERS:
            for ref in references:
                cells = []
                for g in gaits:
                    values = [index[(law, ref, g, t, dec)] for t in periods]
                    cells.append(f"{max(values) / min(values):.2f}")
                lines.append(f"| {law} | {dec} | {ref} | " + " | ".join(cells) + " |")
    if "paper" in laws and "exact" in laws:
        lines += [
            "",
            "**The exact law against the paper law**: sup error of the paper law divided by that of the "
            "exact law, per case:",
            "",
            "| decoupler | reference | min | median | max |",
            "|---|---|---|---|---|",
        ]
        for dec in PAPER_DECOUPLERS:
            for ref in references:
                ratios = sorted(
                    index[("paper", ref, g, t, dec)] / index[("exact", ref, g, t, dec)] for g in gaits for t in periods
                )
                lines.append(f"| {dec} | {ref} | {ratios[0]:.2f} | {ratios[len(ratios) // 2]:.2f} | {ratios[-1]:.2f} |")
    return "\n".join(lines) + "\n"


def write_outputs(
    results: list[CaseResult], wall_s: float, policy: str, json_path: Path | None, figures_dir: Path | None
) -> list[Path]:
    """Write the JSON, the Markdown table (beside the JSON, or in the figures directory) and the radar charts."""
    written: list[Path] = []
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(results_json(results, wall_s, policy), indent=1))
        markdown = json_path.with_suffix(".md")
        markdown.write_text(results_markdown(results) + "\n" + claims_markdown(results))
        written += [json_path, markdown]
    if figures_dir is not None:
        from sitl.offline.analysis_figures import plot_radar

        figures_dir.mkdir(parents=True, exist_ok=True)
        for law in sorted({r.case.law for r in results}):
            for reference in sorted({r.case.reference for r in results}):
                subset = [r for r in results if r.case.law == law and r.case.reference == reference]
                written.append(
                    plot_radar(
                        subset,
                        figures_dir / f"radar_{reference}_{law}.png",
                        f"{reference} reference, {law} law: sup error [m]",
                        PAPER_GAITS,
                        GAIT_AXIS_LABELS,
                    )
                )
        if json_path is None:
            markdown = figures_dir / "paper_grid.md"
            markdown.write_text(results_markdown(results) + "\n" + claims_markdown(results))
            written.append(markdown)
    return written


def default_workers() -> int:
    """One worker per available core."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def timed_grid(cases: list[Case], workers: int, show_progress: bool = True) -> tuple[list[CaseResult], float]:
    """:func:`run_grid` with its wall time [s]."""
    start = time.perf_counter()
    results = run_grid(cases, workers, show_progress)
    return results, time.perf_counter() - start
