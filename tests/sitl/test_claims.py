"""The report cannot drift from the code: the ideal grid against its golden file, the world grids spot-checked, and
the numbers docs/reproduction.md quotes pinned to the files they come from."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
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
    assert [s.claim1_holds for s in on.values()] == [60, 60, 53, 56]
    assert [round(s.claim1_ratio_median, 3) for s in on.values()] == [0.033, 0.214, 0.94, 0.893]
    assert [f"{s.median_conventional_m:.3g} / {s.median_modified_m:.3g}" for s in on.values()] == [
        "0.0588 / 0.00114",
        "0.0588 / 0.0117",
        "0.159 / 0.136",
        "0.159 / 0.138",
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
        "rotary_gallop": 0.139,
        "run": 0.119,
        "transverse_gallop": 0.132,
        "trot": 0.137,
        "walk": 0.176,
    }
    assert by_gait("world/rejection/grid_realistic_cascade_off.json") == {
        "rotary_gallop": 1.16,
        "run": 1.2,
        "transverse_gallop": 1.2,
        "trot": 1.86,
        "walk": 1.21,
    }
    assert by_gait("world/rejection/grid_realistic_cascade_on.json") == {
        "rotary_gallop": 0.154,
        "run": 0.233,
        "transverse_gallop": 0.146,
        "trot": 1.37,
        "walk": 0.529,
    }
    assert by_gait("world/grid_realistic_preview.json") == {
        "rotary_gallop": 1.28,
        "run": 1.28,
        "transverse_gallop": 1.28,
        "trot": 1.26,
        "walk": 1.31,
    }
    lost = {
        r: [
            (row["gait"], row["period_s"], row["reference"], round(row["sup_error_m"]))
            for row in load_grid(RESULTS / f"world/rejection/grid_realistic_cascade_{r}.json")
            if row["sup_error_m"] > 10.0
        ]
        for r in ("off", "on")
    }
    assert lost == {"off": [("walk", 3.0, "rectilinear", 598)] * 4, "on": [("walk", 3.0, "rectilinear", 106)] * 4}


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
        "world/grid_realistic_preview.json": (53, 0.99, 19, 13, 0.99),
        "world/grid_realistic_causal.json": (56, 0.99, 19, 14, 0.99),
        "world/grid_realistic_preview_pid.json": (52, 0.90, 20, 20, 1.02),
        "world/grid_realistic_causal_pid.json": (59, 0.91, 20, 16, 1.04),
        "world/grid_realistic_preview_ekf.json": (44, 0.99, 13, 8, 0.99),
        "world/grid_realistic_preview_pid_ekf.json": (52, 0.96, 15, 8, 1.01),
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
    ekf_pid = {
        (r["gait"], r["period_s"], r["reference"], r["decoupler"], r["law"]): r["sup_error_m"]
        for r in load_grid(RESULTS / "world/grid_realistic_preview_pid_ekf.json")
    }
    lost = [k for k, v in ekf_pid.items() if v > 10.0]
    assert lost == [("walk", 3.0, "rectilinear", decoupler, "exact") for decoupler in ("conventional", "modified")]
    assert [round(ekf_pid[k]) for k in lost] == [1702, 1706]
    medians = {
        name: (round(_summary(name).median_conventional_m, 2), round(_summary(name).median_modified_m, 2))
        for name in (
            "world/grid_realistic_preview.json",
            "world/grid_realistic_preview_ekf.json",
            "world/grid_realistic_preview_pid.json",
            "world/grid_realistic_preview_pid_ekf.json",
        )
    }
    assert list(medians.values()) == [(1.37, 1.26), (1.1, 1.08), (0.2, 0.17), (0.59, 0.55)]
    ekf_pd = _summary("world/grid_realistic_preview_ekf.json")
    ekf_pid_summary = _summary("world/grid_realistic_preview_pid_ekf.json")
    assert (round(ekf_pd.claim3_walk_sensitivity, 2), round(ekf_pd.claim3_run_sensitivity, 2)) == (1.21, 1.05)
    assert (round(ekf_pid_summary.claim3_walk_sensitivity, 2), round(ekf_pid_summary.claim3_run_sensitivity, 2)) == (
        2.0,
        1.11,
    )
    assert (ekf_pid_summary.claim1_cases, ekf_pid_summary.claim1_both_diverged) == (59, 1)
    # the lost case's family has the largest attitude errors on the truth
    by_attitude = sorted(
        load_grid(RESULTS / "world/grid_realistic_preview_pid.json"), key=lambda r: -r["attitude_error_rms_rad"]
    )
    top = by_attitude[:10]
    assert sum(r["gait"] == "walk" and r["reference"] == "rectilinear" for r in top) == 9
    assert (round(top[-1]["attitude_error_rms_rad"], 2), round(top[0]["attitude_error_rms_rad"], 2)) == (0.29, 0.34)
    assert round(float(np.median([r["attitude_error_rms_rad"] for r in by_attitude])), 2) == 0.20
    case = {
        r["decoupler"]: round(r["attitude_error_rms_rad"], 2)
        for r in by_attitude
        if (r["gait"], r["period_s"], r["reference"], r["law"]) == ("walk", 3.0, "rectilinear", "exact")
    }
    assert case == {"conventional": 0.29, "modified": 0.30}
    pid = _summary("world/grid_realistic_preview_pid.json")
    assert (round(pid.claim3_walk_sensitivity, 2), round(pid.claim3_run_sensitivity, 2)) == (3.76, 1.25)
    effects = {
        "servo": (58, 0.073),
        "motor": (60, 0.074),
        "air": (60, 0.94),
        "turbulence": (60, 0.97),
        "mismatch": (48, 0.985),
    }
    for name, (holds, ratio) in effects.items():
        s = _summary(f"world/effects/grid_{name}.json")
        assert (s.claim1_holds, round(s.claim1_ratio_median, 3 if ratio < 0.1 or name == "mismatch" else 2)) == (
            holds,
            ratio,
        ), name


def test_the_flight_lost_on_the_ekf_is_lost_to_navigation_noise_at_the_realistic_worlds_margin() -> None:
    """The walk (T = 3 s, 1/3) on the rectilinear reference, exact law, PID loop, realistic world, on the EKF: lost
    with the default sensors; flown as on the truth when the same filter is fed noise-free sensors; flown in the ideal
    world with the default sensors (docs/reproduction.md, "On the navigation filter")."""
    from autopilot.gains import POSITION_LOOPS
    from autopilot.gaits import load_gait
    from sitl.closed_loop import fly, matched_estimator
    from sitl.sensors import sensor_config
    from sitl.world import IDEAL, load_world

    realistic = load_world("realistic")
    gait = load_gait("walk").with_scale(3).with_period(3.0)
    default = sensor_config(1e-3, realistic.sensors)
    quiet = sensor_config(
        1e-3,
        realistic.sensors,
        gyro_noise=0.0,
        accel_noise=0.0,
        gyro_bias_walk=0.0,
        accel_bias_walk=0.0,
        gps_markov_sigma_m=0.0,
        gps_position_noise_m=0.0,
        gps_velocity_noise_m_s=0.0,
        baro_noise_m=0.0,
        baro_drift_m_sqrt_s=0.0,
        mag_noise_gauss=0.0,
        encoder_noise_rad=0.0,
        encoder_quantum_rad=0.0,
        esc_noise_rad_s=0.0,
        esc_quantum_rad_s=0.0,
    )

    def sup(world, nav: str, sensors=None) -> float:
        return fly(
            gait,
            "rectilinear",
            "exact",
            "conventional",
            120.0,
            spec=POSITION_LOOPS["pid"],
            log_rate_hz=10.0,
            world=world,
            nav=nav,
            sensors=sensors,
            estimator=matched_estimator(default),
        ).metrics.sup_error_m

    truth = sup(realistic, "truth")
    assert round(truth, 2) == 0.89
    assert sup(realistic, "ekf", default) > 100.0
    # Flown, not lost; 16 % above the truth: the filter's initial position error, which it cannot tell from a GPS
    # error, leaves with the GPS error state's 60 s correlation time.
    assert round(sup(realistic, "ekf", quiet), 2) == 1.04
    assert sup(IDEAL, "ekf", sensor_config(1e-3, IDEAL.sensors)) < 2.0
