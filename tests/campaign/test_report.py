"""The campaign report on rows whose answer is known: paired statistics, divergence counted apart, figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.offline.campaign.report import build_report, write_report
from sitl.offline.campaign.spec import spec_from_text
from sitl.offline.campaign.store import CampaignStore
from tests.campaign.test_store import _ok_row

SPEC = """
[campaign]
duration_s = 10.0
draws = 12
seed = 3
[factors]
gait = ["walk", "run"]
period_s = [1.0, 2.0, 3.0]
decoupler = ["conventional", "modified"]
world = "realistic"  # a drawn wind needs a world with drag
[random.wind_speed_m_s]
distribution = "uniform"
low = 0.0
high = 4.0
"""


def _campaign(tmp_path, error):
    """A stored campaign whose sup error is ``error(flight)`` for every planned flight."""
    spec = spec_from_text(SPEC, "synthetic")
    store = CampaignStore.open(tmp_path / "out", spec, SPEC, "v", resume=False)
    rows = []
    for flight in spec.plan():
        row = _ok_row(flight, spec, error(flight))
        row["rotor_saturated_steps"] = 5 if flight.cell.decoupler == "modified" and flight.draw.index < 3 else 0
        rows.append(row)
    store.append(rows)
    return tmp_path / "out"


def _planted(flight) -> float:
    """Modified = 0.5 x conventional; the error grows with T; the walk's does not depend on T, the run's does."""
    cell = flight.cell
    base = 0.01 * (1.0 + flight.draw.index) * (1.0 if cell.gait == "walk" else cell.period_s**2)
    base *= 1.0 + 1e-3 * cell.period_s  # the walk grows too, barely
    return base * (0.5 if cell.decoupler == "modified" else 1.0)


def test_planted_effects_are_found(tmp_path) -> None:
    report, _ = build_report(_campaign(tmp_path, _planted))
    claims = {c.claim: c for c in report.claims}
    one = claims["claim 1"]
    assert (one.pairs, one.holds) == (72, 72) and one.median_ratio == pytest.approx(0.5)
    assert one.ratio_ci_low == pytest.approx(0.5) and one.ratio_ci_high == pytest.approx(0.5)
    assert one.p_value < 1e-10
    two = claims["claim 2"]
    assert two.holds == two.pairs == 48 and two.p_value < 1e-6
    three = claims["claim 3"]
    assert three.holds == three.pairs == 24 and three.median_ratio == pytest.approx(9.0)
    rates = {r[0]: r for r in report.rates}
    assert rates["modified"][3] == pytest.approx(3 * 6 / 72) and rates["conventional"][3] == 0.0


def test_no_effect_gives_no_verdict_and_divergence_is_counted_apart(tmp_path) -> None:
    rng = np.random.default_rng(5)
    noise = {}

    def error(flight) -> float:
        if flight.cell.gait == "run" and flight.cell.period_s == 3.0:
            return math.inf  # both decouplers diverge
        return noise.setdefault(flight.flight_id, float(rng.lognormal(0.0, 0.3)))

    report, _ = build_report(_campaign(tmp_path, error))
    one = {c.claim: c for c in report.claims}["claim 1"]
    assert one.both_diverged == 12 and one.pairs == 60
    assert one.p_value > 0.01 and one.ratio_ci_low < 1.0 < one.ratio_ci_high
    assert {r[0]: r[2] for r in report.rates} == {
        "conventional": pytest.approx(12 / 72),
        "modified": pytest.approx(12 / 72),
    }


def test_the_report_is_written_with_its_figures_and_reproduces(tmp_path) -> None:
    out = _campaign(tmp_path, _planted)
    report = write_report(out, resamples=300)
    text = report.markdown_path.read_text()
    assert "| claim 1 |" in text and "72 (100%)" in text
    assert {p.name for p in report.figures} == {"errors_by_gait_period.png", "error_vs_wind.png"}
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in report.figures)
    assert write_report(out, resamples=300).claims == report.claims  # the bootstrap is seeded from the spec hash


def test_the_pandas_recipe_of_the_docs_gives_the_reports_medians(tmp_path) -> None:
    import pandas as pd

    out = _campaign(tmp_path, _planted)
    rows = pd.read_parquet(out / "flights")  # docs/campaigns.md "Results"
    ok = rows[rows.status == "ok"]
    paired = ok.pivot_table(index=["gait", "period_s", "draw"], columns="decoupler", values="sup_error_m")
    medians = (paired.modified / paired.conventional).groupby(level=["gait", "period_s"]).median()
    report, _ = build_report(out)
    breakdown = {group: median for group, _, _, median in report.claims[0].breakdown}
    for (gait, period), median in medians.items():
        assert breakdown[f"{gait} T={period:g} s"] == pytest.approx(median)
