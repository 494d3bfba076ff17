"""Statistics with the draw as the unit (sitl.offline.campaign.draw_statistics) and the report's use of them, on
numbers whose answer is known: exact p-values for n draws, Holm's adjustment, verdicts naming the one cell with an
effect, the design effect of correlated cells."""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import wilcoxon

from sitl.offline.campaign.draw_statistics import (
    SIGN_TEST_BELOW,
    draw_test,
    holm,
    intraclass_correlation,
    per_draw_means,
    rank_biserial,
    signed_rank_permutation_p,
)
from sitl.offline.campaign.report import build_report
from tests.campaign.test_report import _campaign
from tests.examples import examples


def test_per_draw_means_average_each_draws_entries() -> None:
    draws = np.array([2, 0, 2, 1, 0])
    np.testing.assert_allclose(per_draw_means(draws, np.array([1.0, -2.0, 3.0, 5.0, 0.0])), [-1.0, 5.0, 2.0])


@pytest.mark.parametrize("n", [12, 30])
def test_an_effect_in_every_draw_has_the_exact_signed_rank_p_for_n_draws(n: int) -> None:
    """Every draw's mean log ratio below 0 (and no ties): the exact one-sided signed-rank p is 2⁻ⁿ, the smallest n
    draws can give, however many pairs each draw holds; the median ratio is exp(median), the effect r = −1."""
    values = -np.linspace(0.01, 0.3, n)
    test = draw_test(values, "less", np.random.default_rng(0))
    assert test.method == "Wilcoxon signed-rank" and test.draws == n
    assert test.p_value == pytest.approx(0.5**n, rel=1e-9)
    assert test.median_ratio == pytest.approx(math.exp(np.median(values)))
    assert test.effect == -1.0 and test.ci95[0] <= test.median_ratio <= test.ci95[1] < 1.0
    assert draw_test(values, "two-sided", np.random.default_rng(0)).p_value == pytest.approx(2 * 0.5**n)


@settings(max_examples=examples(60), deadline=None)
@given(
    values=st.lists(st.sampled_from([-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0]), min_size=1, max_size=8),
    alternative=st.sampled_from(["less", "greater", "two-sided"]),
)
def test_the_permutation_p_with_ties_and_zeros_is_scipys_exactly(values: list[float], alternative: str) -> None:
    """With ties or zeros and few draws, scipy's wilcoxon takes the exact permutation null one flip at a time (2 s a
    test at 12 draws); ours is the same p-value, bit for bit, at once."""
    array = np.array(values)
    if not np.any(array):
        assert signed_rank_permutation_p(array, alternative) == 1.0
        return
    assert signed_rank_permutation_p(array, alternative) == float(wilcoxon(array, alternative=alternative).pvalue)


def test_few_draws_use_the_exact_sign_test() -> None:
    values = np.array([-0.2, -0.1, -0.3, -0.05, 0.02, -0.4])
    assert values.size < SIGN_TEST_BELOW
    test = draw_test(values, "less", np.random.default_rng(0))
    assert test.method == "exact sign test"
    assert test.p_value == pytest.approx(7 / 64)  # P(at least 5 of 6 below 0) = (6 + 1) / 2⁶


def test_holm_adjusts_in_the_given_order_and_keeps_nan_out_of_the_family() -> None:
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    adjusted = holm([0.02, math.nan, 0.5])
    assert adjusted[0] == pytest.approx(0.04) and math.isnan(adjusted[1]) and adjusted[2] == pytest.approx(0.5)


@settings(max_examples=examples(200), deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20))
def test_holm_never_lowers_a_p_value_and_keeps_their_order(p_values: list[float]) -> None:
    adjusted = holm(p_values)
    assert all(a >= p - 1e-15 and a <= 1.0 for a, p in zip(adjusted, p_values, strict=True))
    order = np.argsort(p_values, kind="mergesort")
    assert all(np.diff(np.asarray(adjusted)[order]) >= -1e-15)


def test_rank_biserial_is_plus_one_all_positive_and_zero_when_balanced() -> None:
    assert rank_biserial(np.array([0.1, 0.2, 0.3])) == 1.0
    assert rank_biserial(np.array([0.1, -0.1, 0.2, -0.2])) == 0.0


def test_correlated_cells_give_a_design_effect_above_one_and_independent_ones_about_one() -> None:
    """k = 20 cells per draw, 40 draws: a shared per-draw effect (σ_b = 0.1) over noise (σ_w = 0.2) has ICC
    σ_b²/(σ_b² + σ_w²) = 0.2, a design effect 1 + 19·0.2 = 4.8; without it the ICC is about 0."""
    rng = np.random.default_rng(11)
    cells, draws = np.meshgrid(np.arange(20), np.arange(40))
    cell_effect = 0.5 * np.arange(20)[cells]  # fixed cell effects, taken out first
    shared = rng.normal(0.0, 0.1, 40)[draws]
    correlated = cell_effect + shared + rng.normal(0.0, 0.2, cells.shape)
    icc, design = intraclass_correlation(cells.ravel(), draws.ravel(), correlated.ravel())
    assert 0.12 < icc < 0.3 and 3.0 < design < 6.7
    independent = cell_effect + rng.normal(0.0, 0.2, cells.shape)
    icc0, design0 = intraclass_correlation(cells.ravel(), draws.ravel(), independent.ravel())
    assert abs(icc0) < 0.05 and abs(design0 - 1.0) < 1.0


def _one_cell_effect(flight) -> float:
    """Only the run at T = 2 s: modified = 0.7 × conventional; elsewhere the two differ by noise alone."""
    rng = np.random.default_rng(zlib.crc32(f"{flight.draw.index} {flight.cell.gait} {flight.cell.period_s}".encode()))
    base = 0.01 * float(rng.lognormal(0.0, 0.2))
    cell = flight.cell
    if cell.decoupler == "modified":
        noise = np.random.default_rng(flight.draw.index * 7919 + int(cell.period_s * 10) + len(cell.gait))
        base *= 0.7 if (cell.gait, cell.period_s) == ("run", 2.0) else float(noise.lognormal(0.0, 0.05))
    return base


def test_the_report_with_one_cell_of_effect_names_that_cell_alone(tmp_path) -> None:
    """12 draws × 6 cells (walk, run × T = 1, 2, 3 s): the Holm verdicts of claim 1 are "holds" for the run at 2 s
    and "not shown" for the five others, each cell tested on its 12 draws; the JSON keys are the issue's."""
    report, _ = build_report(_campaign(tmp_path, _one_cell_effect))
    one = next(c for c in report.claims if c.claim == "claim 1")
    cells = {(c["gait"], c["period_s"]): c for c in report.as_json()["claims"][0]["cells"]}
    assert set(cells) == {(g, t) for g in ("walk", "run") for t in (1.0, 2.0, 3.0)}
    assert {k: c["verdict"] for k, c in cells.items() if c["verdict"] != "not shown"} == {("run", 2.0): "holds"}
    assert cells[("run", 2.0)]["median_ratio"] == pytest.approx(0.7) and cells[("run", 2.0)]["draws"] == 12
    assert cells[("run", 2.0)]["p_holm"] == pytest.approx(min(1.0, 6 * 2 * 0.5**12))  # the smallest of six
    claim = report.as_json()["claims"][0]
    assert claim["unit"] == "draw" and claim["draws"] == 12 and len(claim["ci95"]) == 2
    assert {"median_ratio", "p_value", "cells", "icc", "design_effect", "pairs_description"} <= set(claim)
    assert one.pairs == 72 and one.by_draw.test.draws == 12  # 72 pairs, but 12 units


def test_the_report_with_an_effect_in_every_draw_gives_the_exact_p_for_its_draws(tmp_path) -> None:
    """The planted halving of test_report: one-sided p over the 12 draws is 2⁻¹², not the 72 pairs' 1e-13."""
    from tests.campaign.test_report import _planted

    report, _ = build_report(_campaign(tmp_path, _planted))
    one = report.as_json()["claims"][0]
    assert one["p_value"] == pytest.approx(0.5**12) and one["median_ratio"] == pytest.approx(0.5)
    assert one["pairs_description"]["p_value"] < 1e-10
    assert all(c["verdict"] == "holds" for c in one["cells"])
