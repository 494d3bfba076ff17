"""The campaign docs/reproduction.md reports ("Over random worlds"): its stored rows belong to the shipped spec, fly
again bit for bit, and give the report's numbers."""

from __future__ import annotations

from pathlib import Path

import pytest

from sitl.offline.campaign.flights import fly_batch
from sitl.offline.campaign.report import build_report
from sitl.offline.campaign.spec import example_text, load_spec, spec_from_text
from sitl.offline.campaign.store import read_manifest, read_rows

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results" / "campaigns"
PREVIEW = RESULTS / "seed-claims-realistic"
CAUSAL = RESULTS / "seed-claims-realistic-causal"


def test_the_stored_rows_are_the_shipped_specs_and_fly_again() -> None:
    """Flown again, a stored flight is the same bit for bit on one machine. Across machines the libm's last bits
    differ (glibc picks its exp, sin, atan2 ... by CPU), and a realistic-world flight of 60 s carries that to about
    1e-4 of its metrics (measured between the machine that flew the campaign and this project's 2-core machine of
    2026-12-17); a flight that diverged diverges again, elsewhere."""
    spec = spec_from_text(example_text("seed-claims-realistic"), "seed-claims-realistic")
    assert read_manifest(PREVIEW)["spec_hash"] == spec.spec_hash
    rows = {r["flight_id"]: r for r in read_rows(PREVIEW).to_pylist()}
    plan = {f.flight_id: f for f in spec.plan()}
    assert rows.keys() == plan.keys() and {r["status"] for r in rows.values()} == {"ok"}
    diverged = "876250fa-c00010-d0002"  # the walk at T = 2 s on the rectilinear reference, exact law: lost here
    for flight_id in (next(iter(plan)), diverged, "876250fa-c00087-d0029"):
        again = fly_batch([plan[flight_id]], spec.metrics, "test", spec.spec_hash)[0]
        twice = fly_batch([plan[flight_id]], spec.metrics, "test", spec.spec_hash)[0]
        stored = rows[flight_id]
        for metric in spec.metrics:
            if metric == "steps_per_s":
                continue
            assert again[metric] == twice[metric], (flight_id, metric)
            if flight_id == diverged:
                continue
            assert again[metric] == pytest.approx(stored[metric], rel=1e-3, abs=1e-9), (flight_id, metric)
        if flight_id == diverged:
            assert again["sup_error_m"] > 100.0 and stored["sup_error_m"] > 100.0
        else:
            assert again["singular_events"] == pytest.approx(stored["singular_events"], rel=1e-3)


def test_the_preview_campaign_gives_the_reproduction_numbers() -> None:
    report, _ = build_report(PREVIEW)
    one, two, three = report.claims
    assert (one.pairs, one.holds, one.both_diverged) == (1799, 1319, 1)
    assert one.median_ratio == pytest.approx(0.990, abs=5e-4) and one.p_value < 1e-115
    assert (one.ratio_ci_low, one.ratio_ci_high) == pytest.approx((0.989, 0.992), abs=5e-4)
    breakdown = {group: median for group, _, _, median in one.breakdown}
    assert [round(breakdown[f"trot T={t} s"], 3) for t in (1, 2, 3)] == [0.939, 0.820, 0.711]
    assert (two.pairs, two.holds) == (1200, 905) and two.median_ratio == pytest.approx(1.029, abs=5e-4)
    assert (three.pairs, three.holds) == (240, 48) and three.median_ratio == pytest.approx(0.955, abs=5e-4)
    assert three.p_value > 0.99  # not supported
    assert len(report.diverged) == 2 and all("exact law" in line for line in report.diverged)
    rho = dict(report.correlations)
    assert rho["wind_speed_m_s"] == pytest.approx(0.513, abs=5e-4)
    assert rho["wind_direction_deg"] == pytest.approx(0.261, abs=5e-4)
    assert rho["mismatch_mass"] == pytest.approx(-0.225, abs=5e-4)


def test_the_causal_campaign_flies_the_same_draws() -> None:
    spec = load_spec(RESULTS / "specs" / "seed-claims-realistic-causal.toml")
    assert read_manifest(CAUSAL)["spec_hash"] == spec.spec_hash
    preview = spec_from_text(example_text("seed-claims-realistic"), "p")
    assert spec.draw_samples() == preview.draw_samples()
    assert read_rows(CAUSAL).num_rows == 3600


def test_the_causal_campaign_gives_the_reproduction_numbers_and_the_same_conventional_flights() -> None:
    report, _ = build_report(CAUSAL)
    one, two, three = report.claims
    assert (one.pairs, one.holds, one.both_diverged) == (1799, 1276, 1)
    assert one.median_ratio == pytest.approx(0.991, abs=5e-4) and one.p_value < 1e-90
    assert (one.ratio_ci_low, one.ratio_ci_high) == pytest.approx((0.990, 0.992), abs=5e-4)
    walk = {group: (pairs, holds, median) for group, pairs, holds, median in one.breakdown}
    assert walk["walk T=1 s"][1] == 51 and walk["walk T=1 s"][2] == pytest.approx(1.018, abs=5e-4)
    assert [walk[f"walk T={t} s"][1] for t in (2, 3)] == [73, 65]
    assert (two.holds, three.holds) == (914, 44)
    assert two.median_ratio == pytest.approx(1.031, abs=5e-4) and three.median_ratio == pytest.approx(0.944, abs=5e-4)
    assert len(report.diverged) == 2 and all("walk T=2 s, rectilinear, exact law" in line for line in report.diverged)
    columns = ["cell", "draw", "sup_error_m", "rms_error_m", "singular_events", "rotor_saturated_steps"]

    def conventional(folder: Path) -> list[dict]:
        table = read_rows(folder).select(["decoupler", *columns]).to_pylist()
        return [{k: r[k] for k in columns} for r in table if r["decoupler"] == "conventional"]

    assert conventional(CAUSAL) == conventional(PREVIEW)  # no feed-forward in it: the same flights


def _cells(report, claim: int) -> dict[tuple, object]:
    return {tuple(v for _, v in c.cell): c for c in report.claims[claim].by_draw.cells}


@pytest.mark.parametrize("folder", [PREVIEW, CAUSAL], ids=["preview", "causal"])
def test_the_claims_with_the_draw_as_the_unit_give_the_reproduction_numbers(folder: Path) -> None:
    """docs/reproduction.md, "With the draw as the unit": every draw favours the modified decoupler (p = 2⁻³⁰), yet
    the walk and the rotary gallop show no effect per cell after Holm; claim 2 holds in every cell; claim 3 is
    reversed for both decouplers."""
    report, _ = build_report(folder)
    one, two, three = (c.by_draw for c in report.claims)
    assert one.test.draws == 30 and one.test.p_value == pytest.approx(0.5**30) and one.test.effect == -1.0
    assert one.test.median_ratio == pytest.approx(0.958, abs=5e-4)
    assert one.icc == pytest.approx({PREVIEW: 0.159, CAUSAL: 0.119}[folder], abs=5e-4)
    assert one.design_effect == pytest.approx({PREVIEW: 10.39, CAUSAL: 8.02}[folder], abs=5e-3)
    cells = _cells(report, 0)
    held = {key for key, cell in cells.items() if cell.verdict == "holds"}
    assert held == {("trot", 1.0), ("trot", 2.0), ("trot", 3.0), ("run", 2.0), ("run", 3.0)} | {
        ("transverse_gallop", 2.0),
        ("transverse_gallop", 3.0),
    }
    assert all(cells[("walk", t)].verdict == "not shown" for t in (1.0, 2.0, 3.0))
    walk = [round(cells[("walk", t)].test.median_ratio, 3) for t in (1.0, 2.0, 3.0)]
    assert walk == {PREVIEW: [0.992, 0.995, 0.991], CAUSAL: [1.012, 0.992, 1.001]}[folder]
    trot = [round(cells[("trot", t)].test.median_ratio, 3) for t in (1.0, 2.0, 3.0)]
    assert trot == {PREVIEW: [0.934, 0.818, 0.707], CAUSAL: [0.94, 0.821, 0.729]}[folder]
    assert all(cell.verdict == "holds" for cell in two.cells) and two.test.p_value < 1e-8
    assert max(cell.p_holm for cell in two.cells) == pytest.approx({PREVIEW: 0.0145, CAUSAL: 0.0071}[folder], abs=5e-4)
    assert [cell.verdict for cell in three.cells] == ["reversed", "reversed"] and three.test.p_value > 0.99
    if folder == PREVIEW:
        assert min(cells[("rotary_gallop", t)].p_holm for t in (1.0, 2.0, 3.0)) == pytest.approx(0.231, abs=5e-4)
        assert [round(cells[(g, 1.0)].p_holm, 2) for g in ("run", "transverse_gallop")] == [0.17, 0.10]
        assert [round(cell.test.median_ratio, 3) for cell in three.cells] == [0.960, 0.943]
        assert [cell.p_holm for cell in three.cells] == pytest.approx([3.45e-5, 2.61e-8], rel=5e-3)
