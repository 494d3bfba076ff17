"""The report cannot drift from the code: the ideal grid against its golden file, the world grids spot-checked, and
the numbers docs/reproduction.md quotes pinned to the files they come from."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from sitl.offline.claims import load_grid, summarize
from sitl.offline.paper import Case, fly_case, paper_cases, run_grid

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
WORLD_GRIDS = sorted((RESULTS / "world").glob("**/*.json"))
CASE_FIELDS = {f.name for f in dataclasses.fields(Case)}


def _case(row: dict) -> Case:
    return Case(**{k: v for k, v in row.items() if k in CASE_FIELDS})


def test_the_ideal_grid_matches_its_golden_file_and_verdicts() -> None:
    golden = load_grid(RESULTS / "paper_grid.json")
    cases = paper_cases()
    assert [_case(row) for row in golden] == cases
    results = run_grid(cases, workers=1)
    for row, result in zip(golden, results):
        assert result.sup_error_m == pytest.approx(row["sup_error_m"], rel=1e-9), row
        assert result.rotor_saturated_steps == row["rotor_saturated_steps"] and \
            result.singular_events == row["singular_events"]
    flown = [{**dataclasses.asdict(r.case), "sup_error_m": r.sup_error_m,
              "rotor_saturated_steps": r.rotor_saturated_steps, "singular_events": r.singular_events}
             for r in results]
    expected, got = summarize(golden), summarize(flown)
    for field in ("claim1_holds", "claim1_cases", "claim2_conventional_grows", "claim2_modified_grows",
                  "rectilinear_within_2pct", "claim1_worst"):
        assert getattr(got, field) == getattr(expected, field), field


@pytest.mark.parametrize("path", WORLD_GRIDS, ids=lambda p: str(p.relative_to(RESULTS)))
def test_each_world_grid_file_is_what_the_code_flies(path: Path) -> None:
    rows = load_grid(path)
    assert len(rows) == 120
    for row in (rows[0], rows[77]):  # a paper-law and an exact-law case
        result = fly_case(_case(row))
        assert result.sup_error_m == pytest.approx(row["sup_error_m"], rel=1e-9), (path.name, row)


def _summary(name: str):
    return summarize(load_grid(RESULTS / name), name)


def test_the_numbers_the_report_quotes() -> None:
    ideal = _summary("paper_grid.json")
    assert (ideal.claim1_holds, ideal.claim1_cases) == (60, 60)
    assert (round(ideal.claim1_ratio_min, 4), round(ideal.claim1_ratio_max, 2)) == (0.0028, 0.54)
    assert ideal.claim1_worst == "walk T=1 s, circle, paper law"
    assert (round(ideal.claim1_worst_saturation, 3), round(ideal.claim1_worst_guard_fraction, 3)) == (0.155, 0.137)
    assert (ideal.rectilinear_within_2pct, round(ideal.rectilinear_worst_difference, 2)) == (38, 0.43)
    assert (round(ideal.reduction_rank_correlation_min, 2), round(ideal.reduction_rank_correlation_max, 2)) == \
        (0.03, 0.45)
    assert round(ideal.exact_gain_modified_median, 1) == 9.0
    seed = _summary("paper_grid_seed_scales.json")
    assert (seed.claim1_holds, seed.claim1_cases, seed.claim1_both_diverged) == (46, 48, 12)

    table = {  # column of the "Beyond the ideal world" table: (holds, median ratio, claim 2 conv/mod, gain)
        "world/grid_ideal_causal.json": (58, 0.19, 20, 10, 1.25),
        "world/grid_realistic_preview.json": (53, 0.99, 19, 13, 0.99),
        "world/grid_realistic_causal.json": (56, 0.99, 19, 14, 0.99),
        "world/grid_realistic_preview_pid.json": (52, 0.90, 20, 20, 1.02),
        "world/grid_realistic_causal_pid.json": (59, 0.91, 20, 16, 1.04),
        "world/grid_realistic_preview_ekf.json": (50, 0.98, 17, 16, 1.0),
        "world/grid_realistic_preview_pid_ekf.json": (54, 0.97, 14, 15, 1.01),
    }
    for name, (holds, ratio, conv, mod, gain) in table.items():
        s = _summary(name)
        assert (s.claim1_holds, round(s.claim1_ratio_median, 2), s.claim2_conventional_grows,
                s.claim2_modified_grows, round(s.exact_gain_modified_median, 2)) == (holds, ratio, conv, mod, gain), name
    causal = _summary("world/grid_ideal_causal.json")
    assert causal.claim1_worst == "walk T=1 s, rectilinear, paper law" and round(causal.claim1_ratio_max, 2) == 3.25
    ekf_pid = {(r["gait"], r["period_s"], r["reference"], r["decoupler"], r["law"]): r["sup_error_m"]
               for r in load_grid(RESULTS / "world/grid_realistic_preview_pid_ekf.json")}
    assert [k for k, v in ekf_pid.items() if v > 10.0] == [("walk", 3.0, "rectilinear", "conventional", "exact")]
    assert round(ekf_pid[("walk", 3.0, "rectilinear", "conventional", "exact")]) == 579
    pid = _summary("world/grid_realistic_preview_pid.json")
    assert (round(pid.claim3_walk_sensitivity, 2), round(pid.claim3_run_sensitivity, 2)) == (3.76, 1.25)
    effects = {"servo": (58, 0.073), "motor": (60, 0.074), "air": (60, 0.94), "turbulence": (60, 0.97),
               "mismatch": (48, 0.985)}
    for name, (holds, ratio) in effects.items():
        s = _summary(f"world/effects/grid_{name}.json")
        assert (s.claim1_holds, round(s.claim1_ratio_median, 3 if ratio < 0.1 or name == "mismatch" else 2)) == \
            (holds, ratio), name
