"""The report cannot drift from the code: the ideal grid against its golden file, the world grids spot-checked, and
the numbers docs/reproduction.md quotes pinned to the files they come from."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from autopilot.controller import ControlChoice
from sitl.closed_loop import FlightConfig
from sitl.offline.claims import load_grid, summarize
from sitl.offline.paper import Case, fly_case, paper_cases, run_grid

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
WORLD_GRIDS = sorted((RESULTS / "world").glob("**/*.json"))
CASE_FIELDS = {f.name for f in dataclasses.fields(Case)}


def _case(row: dict) -> Case:
    return Case(**{k: v for k, v in row.items() if k in CASE_FIELDS})


@pytest.mark.long
def test_the_ideal_grid_matches_its_golden_file_and_verdicts() -> None:
    golden = load_grid(RESULTS / "paper_grid.json")
    cases = paper_cases()
    assert [_case(row) for row in golden] == cases
    results = run_grid(cases, workers=1)
    for row, result in zip(golden, results):
        assert result.sup_error_m == pytest.approx(row["sup_error_m"], rel=1e-9), row
        assert (
            result.rotor_saturated_steps == row["rotor_saturated_steps"]
            and result.singular_events == row["singular_events"]
        )
    flown = [
        {
            **dataclasses.asdict(r.case),
            "sup_error_m": r.sup_error_m,
            "rotor_saturated_steps": r.rotor_saturated_steps,
            "singular_events": r.singular_events,
        }
        for r in results
    ]
    expected, got = summarize(golden), summarize(flown)
    for field in (
        "claim1_holds",
        "claim1_cases",
        "claim2_conventional_grows",
        "claim2_modified_grows",
        "rectilinear_within_2pct",
        "claim1_worst",
    ):
        assert getattr(got, field) == getattr(expected, field), field


@pytest.mark.parametrize("path", WORLD_GRIDS, ids=lambda p: str(p.relative_to(RESULTS)))
def test_each_world_grid_file_is_what_the_code_flies(path: Path) -> None:
    rows = load_grid(path)
    assert len(rows) == 120
    # 1e-9 on one machine; an EKF grid flown on another CPU differs by ~1e-4 (the libm's last bits, carried by the
    # filter over a 120 s flight: measured on this project's 2-core machine of 2026-12-17, main and this change alike).
    tolerance = 1e-3 if "ekf" in path.name else 1e-9
    for row in (rows[0], rows[77]):  # a paper-law and an exact-law case
        result = fly_case(_case(row))
        assert result.sup_error_m == pytest.approx(row["sup_error_m"], rel=tolerance), (path.name, row)


def _summary(name: str):
    return summarize(load_grid(RESULTS / name), name)


def test_the_disturbance_rejection_and_baseline_numbers_the_report_quotes() -> None:
    """docs/reproduction.md, "Disturbance rejection and the baseline controller": the grids with rejection on and
    with the cascade."""
    on = {
        name: _summary(f"world/rejection/grid_{name}_on.json")
        for name in ("ideal_preview", "ideal_causal", "realistic_preview", "realistic_causal")
    }
    assert [(s.controller, s.disturbance_rejection) for s in on.values()] == [("fl", "on")] * 4
    assert [s.claim1_holds for s in on.values()] == [60, 60, 48, 45]
    assert [(s.claim1_cases, s.claim1_both_diverged) for s in on.values()] == [(60, 0), (60, 0), (56, 4), (56, 4)]
    assert [round(s.claim1_ratio_median, 3) for s in on.values()] == [0.033, 0.214, 0.885, 0.952]
    assert [f"{s.median_conventional_m:.3g} / {s.median_modified_m:.3g}" for s in on.values()] == [
        "0.0588 / 0.00114",
        "0.0588 / 0.0117",
        "0.0894 / 0.0793",
        "0.0894 / 0.0844",
    ]

    def by_gait(name: str) -> dict[str, float]:
        return {g: float(f"{v:.3g}") for g, v in _summary(name).median_modified_by_gait}

    assert by_gait("paper_grid.json") == {
        "rotary_gallop": 0.000438,
        "run": 0.00495,
        "transverse_gallop": 0.00148,
        "trot": 0.0141,
        "walk": 0.00434,
    }
    assert by_gait("world/rejection/grid_ideal_cascade_off.json") == {
        "rotary_gallop": 0.0251,
        "run": 0.173,
        "transverse_gallop": 0.098,
        "trot": 0.913,
        "walk": 0.138,
    }
    assert by_gait("world/rejection/grid_ideal_cascade_on.json") == {
        "rotary_gallop": 0.0318,
        "run": 0.201,
        "transverse_gallop": 0.108,
        "trot": 0.843,
        "walk": 0.189,
    }
    assert by_gait("world/rejection/grid_realistic_preview_on.json") == {
        "rotary_gallop": 0.0538,
        "run": 0.0842,
        "transverse_gallop": 0.076,
        "trot": 0.282,
        "walk": 0.0739,
    }
    assert by_gait("world/rejection/grid_realistic_cascade_off.json") == {
        "rotary_gallop": 0.994,
        "run": 1.23,
        "transverse_gallop": 1.06,
        "trot": 28.6,
        "walk": 1.16,
    }
    assert by_gait("world/rejection/grid_realistic_cascade_on.json") == {
        "rotary_gallop": 0.0792,
        "run": 0.199,
        "transverse_gallop": 0.116,
        "trot": 2.23,
        "walk": 0.157,
    }
    assert by_gait("world/grid_realistic_preview.json") == {
        "rotary_gallop": 1.08,
        "run": 1.16,
        "transverse_gallop": 1.1,
        "trot": 2.37,
        "walk": 1.13,
    }
    # Only the trot is lost in the realistic world, by every controller: at T = 1 s always, at 2 s by some
    lost = {
        name: sorted(
            {(row["gait"], row["period_s"]) for row in load_grid(RESULTS / name) if not row["sup_error_m"] < 10.0}
        )
        for name in (
            "world/grid_realistic_preview.json",
            "world/grid_realistic_preview_pid.json",
            "world/rejection/grid_realistic_preview_on.json",
            "world/rejection/grid_realistic_cascade_off.json",
            "world/rejection/grid_realistic_cascade_on.json",
            "world/effects/grid_rotor_inertia.json",
        )
    }
    assert list(lost.values()) == [
        [("trot", 1.0), ("trot", 2.0)],
        [("trot", 1.0), ("trot", 2.0)],
        [("trot", 1.0)],
        [("trot", 1.0), ("trot", 2.0)],
        [("trot", 1.0)],
        [("trot", 1.0), ("trot", 2.0)],
    ]


def test_the_numbers_the_report_quotes() -> None:
    ideal = _summary("paper_grid.json")
    assert (ideal.claim1_holds, ideal.claim1_cases) == (60, 60)
    assert (round(ideal.claim1_ratio_min, 4), round(ideal.claim1_ratio_max, 2)) == (0.0028, 0.54)
    assert ideal.claim1_worst == "walk T=1 s, circle, paper law"
    assert (round(ideal.claim1_worst_saturation, 3), round(ideal.claim1_worst_guard_fraction, 3)) == (0.155, 0.137)
    assert (ideal.rectilinear_within_2pct, round(ideal.rectilinear_worst_difference, 2)) == (38, 0.43)
    assert (round(ideal.reduction_rank_correlation_min, 2), round(ideal.reduction_rank_correlation_max, 2)) == (
        0.03,
        0.45,
    )
    assert round(ideal.exact_gain_modified_median, 1) == 9.0
    seed = _summary("paper_grid_seed_scales.json")
    assert (seed.claim1_holds, seed.claim1_cases, seed.claim1_both_diverged) == (46, 48, 12)

    table = {  # column of the "Beyond the ideal world" table: (holds, median ratio, claim 2 conv/mod, gain)
        "world/grid_ideal_causal.json": (58, 0.19, 20, 10, 1.25),
        "world/grid_realistic_preview.json": (53, 0.98, 13, 10, 1.0),
        "world/grid_realistic_causal.json": (42, 0.99, 13, 8, 1.0),
        "world/grid_realistic_preview_pid.json": (54, 0.85, 16, 16, 1.03),
        "world/grid_realistic_causal_pid.json": (54, 0.86, 16, 16, 1.02),
        "world/grid_realistic_preview_ekf.json": (46, 0.99, 2, 1, 1.01),
        "world/grid_realistic_preview_pid_ekf.json": (50, 0.96, 6, 0, 1.0),
    }
    for name, (holds, ratio, conv, mod, gain) in table.items():
        s = _summary(name)
        assert (
            s.claim1_holds,
            round(s.claim1_ratio_median, 2),
            s.claim2_conventional_grows,
            s.claim2_modified_grows,
            round(s.exact_gain_modified_median, 2),
        ) == (holds, ratio, conv, mod, gain), name
    causal = _summary("world/grid_ideal_causal.json")
    assert causal.claim1_worst == "walk T=1 s, rectilinear, paper law" and round(causal.claim1_ratio_max, 2) == 3.25
    medians = {
        name: (round(_summary(name).median_conventional_m, 2), round(_summary(name).median_modified_m, 2))
        for name in (
            "world/grid_realistic_preview.json",
            "world/grid_realistic_preview_ekf.json",
            "world/grid_realistic_preview_pid.json",
            "world/grid_realistic_preview_pid_ekf.json",
        )
    }
    assert list(medians.values()) == [(1.18, 1.17), (1.08, 1.08), (0.14, 0.11), (0.57, 0.54)]
    ekf_pd = _summary("world/grid_realistic_preview_ekf.json")
    ekf_pid_summary = _summary("world/grid_realistic_preview_pid_ekf.json")
    assert (round(ekf_pd.claim3_walk_sensitivity, 2), round(ekf_pd.claim3_run_sensitivity, 2)) == (1.07, 1.08)
    assert (round(ekf_pid_summary.claim3_walk_sensitivity, 2), round(ekf_pid_summary.claim3_run_sensitivity, 2)) == (
        1.11,
        1.06,
    )
    assert (ekf_pid_summary.claim1_cases, ekf_pid_summary.claim1_both_diverged) == (54, 6)
    pid = _summary("world/grid_realistic_preview_pid.json")
    assert (round(pid.claim3_walk_sensitivity, 2), round(pid.claim3_run_sensitivity, 2)) == (1.53, 1.48)
    effects = {
        "servo": (58, 0.073),
        "motor": (58, 0.054),
        "air": (60, 0.94),
        "turbulence": (60, 0.95),
        "mismatch": (48, 0.985),
        "rotor_inertia": (56, 0.66),
    }
    for name, (holds, ratio) in effects.items():
        s = _summary(f"world/effects/grid_{name}.json")
        assert (s.claim1_holds, round(s.claim1_ratio_median, 3 if ratio < 0.1 or name == "mismatch" else 2)) == (
            holds,
            ratio,
        ), name


def test_the_trot_at_one_second_is_lost_to_the_rotors_inertia() -> None:
    """The trot (unscaled) at T = 1 s on the circle, exact law, realistic world, truth: lost with either decoupler;
    flown within about a metre (the breeze's offset, as every gait) when the same world's rotors have no inertia
    (docs/reproduction.md, "Beyond the ideal world"). The servos turn each spinning rotor's axis at up to 3.9 rad/s,
    a torque I_r ϖ α̇ of up to 0.056 N·m per rotor that the law does not model."""
    from autopilot.gaits import load_gait
    from sitl.closed_loop import fly
    from sitl.world import load_world

    realistic = load_world("realistic")
    massless = dataclasses.replace(realistic, motor=dataclasses.replace(realistic.motor, rotor_inertia_kg_m2=0.0))
    gait = load_gait("trot").with_period(1.0)
    assert float(np.abs(gait.cycle(2000).tilt_rate_rad_s).max()) == pytest.approx(3.85, abs=0.01)

    def sup(world, decoupler: str) -> float:
        return fly(
            gait,
            "circle",
            FlightConfig(
                choice=ControlChoice(law="exact", decoupler=decoupler), world=world, duration_s=120.0, log_rate_hz=10.0
            ),
        ).metrics.sup_error_m

    for decoupler in ("conventional", "modified"):
        assert not sup(realistic, decoupler) < 100.0
        assert sup(massless, decoupler) < 1.1
