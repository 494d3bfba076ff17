"""The campaigns docs/reproduction.md reports ("Over random worlds"): their stored rows belong to the shipped specs,
fly again bit for bit, fly the same draws, and give the report's numbers: the claims with the draw as the unit, per
cell with Holm's verdicts, and the FL law against the baseline controller."""

from __future__ import annotations

from pathlib import Path

import pytest

from sitl.offline.campaign.compare import compare_campaigns
from sitl.offline.campaign.flights import fly_batch
from sitl.offline.campaign.report import build_report
from sitl.offline.campaign.spec import example_text, load_spec, spec_from_text
from sitl.offline.campaign.store import read_manifest, read_rows

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results" / "campaigns"
PREVIEW = RESULTS / "seed-claims-realistic"
CAUSAL = RESULTS / "seed-claims-realistic-causal"
PREVIEW_ON = RESULTS / "seed-claims-realistic-rejection"
CAUSAL_ON = RESULTS / "seed-claims-realistic-causal-rejection"
CASCADE = RESULTS / "seed-claims-realistic-cascade"
FL_CAMPAIGNS = {"preview": PREVIEW, "causal": CAUSAL, "preview, rejection": PREVIEW_ON, "causal, rejection": CAUSAL_ON}
GAITS = ("walk", "run", "transverse_gallop", "rotary_gallop", "trot")


def _spec(folder: Path):
    if folder == PREVIEW:
        return spec_from_text(example_text("seed-claims-realistic"), "seed-claims-realistic")
    return load_spec(RESULTS / "specs" / f"{folder.name}.toml")


@pytest.mark.parametrize("folder", [*FL_CAMPAIGNS.values(), CASCADE], ids=[*FL_CAMPAIGNS, "cascade"])
def test_the_stored_rows_are_the_shipped_specs_on_the_same_draws(folder: Path) -> None:
    spec = _spec(folder)
    assert read_manifest(folder)["spec_hash"] == spec.spec_hash
    rows = read_rows(folder).to_pylist()
    assert {r["flight_id"] for r in rows} == {f.flight_id for f in spec.plan()}
    assert {r["status"] for r in rows} == {"ok"}
    assert spec.draw_samples() == _spec(PREVIEW).draw_samples()  # common random numbers across the campaigns


@pytest.mark.long
def test_stored_flights_fly_again_bit_for_bit() -> None:
    """Flown again, a stored flight is the same bit for bit on one machine. Across machines the libm's last bits
    differ (glibc picks its exp, sin, atan2 ... by CPU), and a realistic-world flight of 120 s carries that to about
    1e-4 of its metrics; a flight that diverged diverges again, elsewhere."""
    spec = _spec(PREVIEW)
    rows = {r["flight_id"]: r for r in read_rows(PREVIEW).to_pylist()}
    plan = {f.flight_id: f for f in spec.plan()}
    lost = "972de175-c00096-d0000"  # the trot at T = 1 s, rectilinear, paper law, conventional: lost
    for flight_id in (next(iter(plan)), lost, "972de175-c00087-d0029"):
        again = fly_batch([plan[flight_id]], spec.metrics, "test", spec.spec_hash)[0]
        twice = fly_batch([plan[flight_id]], spec.metrics, "test", spec.spec_hash)[0]
        stored = rows[flight_id]
        for metric in spec.metrics:
            if metric == "steps_per_s":
                continue
            assert again[metric] == twice[metric], (flight_id, metric)
            if flight_id != lost:
                assert again[metric] == pytest.approx(stored[metric], rel=1e-3, abs=1e-9), (flight_id, metric)
        if flight_id == lost:
            assert again["sup_error_m"] > 100.0 and stored["sup_error_m"] > 100.0


def test_the_conventional_flights_do_not_depend_on_the_feedforward() -> None:
    columns = ["cell", "draw", "sup_error_m", "rms_error_m", "singular_events", "rotor_saturated_steps"]

    def conventional(folder: Path) -> list[dict]:
        table = read_rows(folder).select(["decoupler", *columns]).to_pylist()
        return [{k: r[k] for k in columns} for r in table if r["decoupler"] == "conventional"]

    assert conventional(CAUSAL) == conventional(PREVIEW)
    assert conventional(CAUSAL_ON) == conventional(PREVIEW_ON)


def _verdicts(report, claim: int) -> dict[tuple, str]:
    return {tuple(v for _, v in c.cell): c.verdict for c in report.claims[claim].by_draw.cells}


def _by_gait(verdicts: dict[tuple, str], gait: str) -> tuple[str, ...]:
    return tuple(v for key, v in sorted(verdicts.items()) if key[0] == gait)


H, N, R = "holds", "not shown", "reversed"
#: Per campaign: claim 1's verdicts per gait at T = 1, 2, 3 s; claim 2's per gait (conventional, modified);
#: claim 3's (conventional, modified); and (median ratio, p) over draws for each claim.
EXPECTED = {
    "preview": {
        1: {"walk": (H, H, H), "run": (H, H, H), "transverse_gallop": (H, H, H), "rotary_gallop": (N, N, N)}
        | {"trot": (N, H, H)},
        2: {g: (H, H) for g in GAITS[:4]} | {"trot": (R, R)},
        3: (H, N),
        "overall": ((0.904, 9.3e-10), (0.246, 1.0), (1.013, 0.0033)),
        "icc": (0.050, 3.79),
    },
    "causal": {
        1: {"walk": (N, H, H), "run": (H, H, H), "transverse_gallop": (N, H, H), "rotary_gallop": (N, N, N)}
        | {"trot": (N, H, H)},
        2: {g: (H, H) for g in GAITS[:4]} | {"trot": (R, R)},
        3: (H, N),
        "overall": ((0.936, 9.3e-10), (0.235, 1.0), (1.012, 0.0057)),
        "icc": (0.051, 3.79),
    },
    "preview, rejection": {
        1: {"walk": (H, H, H), "run": (H, H, H), "transverse_gallop": (H, N, H), "rotary_gallop": (N, H, H)}
        | {"trot": (H, H, H)},
        2: {g: (N, N) for g in GAITS[:4]} | {"rotary_gallop": (H, N), "trot": (R, R)},
        3: (N, N),
        "overall": ((0.672, 9.3e-10), (0.308, 1.0), (1.001, 0.29)),
        "icc": (0.029, 2.64),
    },
    "causal, rejection": {
        1: {"walk": (H, H, H), "run": (H, H, H), "transverse_gallop": (H, N, H), "rotary_gallop": (N, H, N)}
        | {"trot": (H, H, H)},
        2: {g: (N, N) for g in GAITS[:4]} | {"rotary_gallop": (H, N), "trot": (R, R)},
        3: (N, N),
        "overall": ((0.956, 9.3e-10), (0.207, 1.0), (1.001, 0.28)),
        "icc": (0.033, 2.82),
    },
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_the_claims_with_the_draw_as_the_unit_give_the_reproduction_numbers(name: str) -> None:
    """docs/reproduction.md, "Over random worlds": the verdicts per cell (two-sided over the 30 draws, Holm over the
    family) and each claim over draws."""
    expected = EXPECTED[name]
    report, _ = build_report(FL_CAMPAIGNS[name])
    one, two, three = (_verdicts(report, k) for k in range(3))
    assert {g: _by_gait(one, g) for g in GAITS} == expected[1]
    assert {g: _by_gait(two, g) for g in GAITS} == expected[2]
    assert tuple(three.values()) == expected[3]
    for claim, (median, p) in zip(report.claims, expected["overall"], strict=True):
        test = claim.by_draw.test
        assert test.draws == 30
        assert test.median_ratio == pytest.approx(median, abs=5e-4), claim.claim
        assert test.p_value == pytest.approx(p, rel=0.05, abs=1e-12), claim.claim
    icc, design_effect = expected["icc"]
    assert report.claims[0].by_draw.icc == pytest.approx(icc, abs=5e-4)
    assert report.claims[0].by_draw.design_effect == pytest.approx(design_effect, abs=5e-3)


@pytest.mark.parametrize("name", ["preview, rejection", "causal, rejection"])
def test_the_fl_law_against_the_baseline_cascade(name: str) -> None:
    """docs/reproduction.md, "The FL law against the baseline controller": the modified decoupler with disturbance
    rejection against the cascade with its integrals, on the same draws."""
    comparison = compare_campaigns(FL_CAMPAIGNS[name], CASCADE)
    verdicts = _verdicts_of(comparison)
    trot_one = {"preview, rejection": N, "causal, rejection": R}[name]
    assert verdicts == {(g, t): H for g in GAITS for t in (1.0, 2.0, 3.0)} | {("trot", 1.0): trot_one}
    test = comparison.by_draw.test
    median, p = {"preview, rejection": (0.807, 0.030), "causal, rejection": (0.978, 0.48)}[name]
    assert test.median_ratio == pytest.approx(median, abs=5e-4) and test.p_value == pytest.approx(p, abs=5e-3)
    ratios = {key: c.test.median_ratio for key, c in _cells_of(comparison).items()}
    assert ratios[("trot", 2.0)] == pytest.approx(
        {"preview, rejection": 0.377, "causal, rejection": 0.389}[name], abs=5e-4
    )
    assert max(v for (g, _), v in ratios.items() if g != "trot") < 0.972


def test_the_cascade_loses_the_trot_at_one_second_less_often() -> None:
    lost = [r for r in read_rows(CASCADE).to_pylist() if not r["sup_error_m"] < 10.0]
    assert {(r["gait"], r["period_s"]) for r in lost} == {("trot", 1.0)} and len(lost) == 25


def _cells_of(comparison) -> dict[tuple, object]:
    return {tuple(v for _, v in c.cell): c for c in comparison.by_draw.cells}


def _verdicts_of(comparison) -> dict[tuple, str]:
    return {key: c.verdict for key, c in _cells_of(comparison).items()}


def test_the_lost_flights_are_the_trots_and_what_sets_the_error() -> None:
    """docs/reproduction.md, "Further numbers": the lost flights per campaign, (T, decoupler) → count of 120, and
    the Spearman ρ of the sup error with the drawn variables."""

    def lost(folder: Path) -> dict[tuple, int]:
        out: dict[tuple, int] = {}
        for r in read_rows(folder).to_pylist():
            if not r["sup_error_m"] < 10.0:
                assert r["gait"] == "trot"
                key = (r["period_s"], r["decoupler"])
                out[key] = out.get(key, 0) + 1
        return out

    c, m = "conventional", "modified"
    assert lost(PREVIEW) == {(1.0, c): 120, (1.0, m): 99, (2.0, c): 29, (2.0, m): 2}
    assert sum(lost(CAUSAL).values()) == 272 and lost(CAUSAL)[(1.0, m)] == 118
    assert lost(PREVIEW_ON) == {(1.0, c): 120, (1.0, m): 67, (2.0, c): 21, (2.0, m): 10, (3.0, c): 15, (3.0, m): 8}
    assert lost(CAUSAL_ON)[(1.0, m)] == 100
    report, _ = build_report(PREVIEW)
    rho = {k: round(v, 2) for k, v in report.correlations}
    assert (rho["wind_speed_m_s"], rho["wind_direction_deg"], rho["mismatch_inertia"]) == (0.41, 0.23, -0.22)
    rates = {decoupler: (saturated, guard) for decoupler, _, _, saturated, guard in report.rates}
    assert rates["conventional"][0] == rates["modified"][0] == 0.0
    assert (round(rates["conventional"][1], 3), round(rates["modified"][1], 3)) == (0.041, 0.033)
    rejection, _ = build_report(PREVIEW_ON)
    rho = {k: round(v, 2) for k, v in rejection.correlations}
    assert (rho["wind_speed_m_s"], rho["mismatch_thrust_coefficient"], rho["mismatch_mass"]) == (0.12, 0.30, -0.23)
