"""Statistics with the draw as the unit (pure functions of arrays; docs/campaigns.md, "Statistics").

Every cell of a campaign flies the same draws (common random numbers), so the flights of one draw are correlated
across cells and the flight pairs are not independent observations: the draw is. A claim's comparison gives one log
ratio per (cell, draw); a test over draws uses, per draw, the mean of its log ratios over the cells in question
(:func:`per_draw_means`), so n is the number of draws, not of pairs.

- Test (:func:`draw_test`): the Wilcoxon signed-rank test of the per-draw means against 0 (scipy's exact null
  distribution when n ≤ 50 and nothing is tied or zero; with ties or zeros and n ≤ 13, the exact permutation null of
  all 2ⁿ sign flips, as scipy's ``wilcoxon`` takes it, computed here at once: :func:`signed_rank_permutation_p`), or,
  below ``SIGN_TEST_BELOW`` draws, the exact sign test (binomial, p = ½ per draw), whose smallest p is 2⁻ⁿ
  one-sided.
- Effect size (:func:`draw_test`): the median over draws of the per-draw ratio exp(mean log ratio), with a percentile
  bootstrap interval resampling draws, and the matched-pairs rank-biserial correlation r = (W₊ − W₋)/(W₊ + W₋),
  in [−1, 1].
- Family of cells (:func:`holm`): Holm's step-down adjustment of the cells' p-values (family-wise error at α).
- Clustering (:func:`intraclass_correlation`): the one-way ICC(1) of the log ratios with the draw as the group, after
  each cell's own mean is taken out (a cell is a fixed effect: gait and period change the ratio on purpose), and the
  design effect 1 + (k − 1)·ICC for k cells per draw: how many times the pooled pair count overstates the
  information.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import binomtest, wilcoxon

#: Below this many draws the exact sign test is used instead of the signed-rank test.
SIGN_TEST_BELOW = 10
CONFIDENCE = 0.95
ALPHA = 0.05


@dataclass(frozen=True)
class DrawTest:
    """A test over draws: ``draws`` per-draw values (mean log ratios), the median ratio exp(median) with its
    bootstrap ``ci95`` over draws, the rank-biserial ``effect`` and the p-value of ``method`` for ``alternative``
    ("less": the ratio below 1; "greater"; "two-sided")."""

    draws: int
    median_ratio: float
    ci95: tuple[float, float]
    effect: float
    p_value: float
    method: str
    alternative: str


def per_draw_means(draw_ids: np.ndarray, log_ratios: np.ndarray) -> np.ndarray:
    """The mean log ratio of each draw (in the order of the sorted draw ids) over its entries."""
    draw_ids = np.asarray(draw_ids)
    log_ratios = np.asarray(log_ratios, dtype=np.float64)
    unique, inverse = np.unique(draw_ids, return_inverse=True)
    sums = np.bincount(inverse, weights=log_ratios, minlength=unique.size)
    counts = np.bincount(inverse, minlength=unique.size)
    return sums / counts


def rank_biserial(values: np.ndarray) -> float:
    """The matched-pairs rank-biserial correlation of ``values`` against 0: (W₊ − W₋)/(W₊ + W₋), zeros dropped;
    NaN when every value is 0."""
    values = np.asarray(values, dtype=np.float64)
    values = values[values != 0.0]
    if values.size == 0:
        return math.nan
    ranks = _average_ranks(np.abs(values))
    positive, negative = ranks[values > 0].sum(), ranks[values < 0].sum()
    return float((positive - negative) / (positive + negative))


def _average_ranks(values: np.ndarray) -> np.ndarray:
    order = np.argsort(values, kind="mergesort")
    ranks = np.empty(values.size)
    ranks[order] = np.arange(1, values.size + 1)
    for value in np.unique(values):  # ties share the mean rank
        tied = values == value
        if tied.sum() > 1:
            ranks[tied] = ranks[tied].mean()
    return ranks


#: Up to this many draws, ties or zeros make scipy's ``wilcoxon`` take the exact permutation null (2ⁿ sign flips).
PERMUTATION_UP_TO = 13


def signed_rank_permutation_p(values: np.ndarray, alternative: str) -> float:
    """The signed-rank test's p-value from its exact permutation null: W₊ (the sum of the average ranks of |x| over
    the positive values, zeros dropped) under all 2ⁿ sign flips, compared within 100 ε relative, as scipy's
    ``wilcoxon`` (``method="auto"``, n ≤ 13 with ties or zeros) computes it by ``permutation_test`` one flip at a
    time; here the flips are one matrix product (2¹³ × 13 at most)."""
    values = np.asarray(values, dtype=np.float64)
    nonzero = values[values != 0.0]
    if nonzero.size == 0:
        return 1.0
    ranks = _average_ranks(np.abs(nonzero))
    observed = float(ranks[nonzero > 0].sum())
    flips = (np.arange(2**nonzero.size)[:, None] >> np.arange(nonzero.size)) & 1
    null = flips @ ranks
    tolerance = abs(np.finfo(np.float64).eps * 100 * observed)
    less = float(np.mean(null <= observed + tolerance))
    greater = float(np.mean(null >= observed - tolerance))
    return {"less": less, "greater": greater, "two-sided": min(1.0, 2.0 * min(less, greater))}[alternative]


def draw_test(per_draw: np.ndarray, alternative: str, rng: np.random.Generator, resamples: int = 2000) -> DrawTest:
    """Test the per-draw mean log ratios ``per_draw`` against 0 (see the module docstring); the bootstrap draws its
    resamples from ``rng``."""
    values = np.asarray(per_draw, dtype=np.float64)
    values = values[np.isfinite(values)]
    n = values.size
    if n == 0:
        return DrawTest(0, math.nan, (math.nan, math.nan), math.nan, math.nan, "none", alternative)
    median = float(np.exp(np.median(values)))
    medians = np.median(values[rng.integers(0, n, (resamples, n))], axis=1)
    low, high = np.exp(np.quantile(medians, [(1 - CONFIDENCE) / 2, (1 + CONFIDENCE) / 2]))
    nonzero = values[values != 0.0]
    if nonzero.size == 0:
        p_value, method = 1.0, "none (every draw 0)"
    elif n < SIGN_TEST_BELOW:
        below = int((nonzero < 0).sum())
        test_alternative = {"less": "greater", "greater": "less", "two-sided": "two-sided"}[alternative]
        p_value = float(binomtest(below, nonzero.size, 0.5, alternative=test_alternative).pvalue)
        method = "exact sign test"
    else:
        tied = np.unique(np.abs(nonzero)).size < nonzero.size or nonzero.size < n
        if tied and n <= PERMUTATION_UP_TO:
            p_value = signed_rank_permutation_p(values, alternative)
        else:
            p_value = float(wilcoxon(values, alternative=alternative).pvalue)
        method = "Wilcoxon signed-rank"
    return DrawTest(n, median, (float(low), float(high)), rank_biserial(values), p_value, method, alternative)


def holm(p_values: list[float]) -> list[float]:
    """Holm's adjusted p-values, in the given order (NaN stays NaN and is not counted in the family)."""
    p = np.asarray(p_values, dtype=np.float64)
    finite = np.flatnonzero(np.isfinite(p))
    adjusted = np.full(p.size, math.nan)
    m = finite.size
    running = 0.0
    for rank, index in enumerate(finite[np.argsort(p[finite], kind="mergesort")]):
        running = max(running, min(1.0, (m - rank) * p[index]))
        adjusted[index] = running
    return adjusted.tolist()


def verdict(test: DrawTest, p_adjusted: float, holds_below: bool) -> str:
    """ "holds" when the adjusted two-sided p is below ALPHA and the median ratio is on the claim's side of 1,
    "reversed" when it is below ALPHA on the other side, else "not shown"."""
    if not (math.isfinite(p_adjusted) and p_adjusted < ALPHA):
        return "not shown"
    on_claim_side = test.median_ratio < 1.0 if holds_below else test.median_ratio > 1.0
    return "holds" if on_claim_side else "reversed"


def intraclass_correlation(cell_ids: np.ndarray, draw_ids: np.ndarray, log_ratios: np.ndarray) -> tuple[float, float]:
    """(ICC, design effect) of ``log_ratios`` grouped by draw, each cell's mean taken out first (module
    docstring); (NaN, NaN) with fewer than two draws or cells. The design effect uses the mean cells per draw."""
    cells = np.asarray(cell_ids)
    draws = np.asarray(draw_ids)
    y = np.asarray(log_ratios, dtype=np.float64)
    keep = np.isfinite(y)
    cells, draws, y = cells[keep], draws[keep], y[keep]
    _, cell_index = np.unique(cells, return_inverse=True)
    draw_values, draw_index = np.unique(draws, return_inverse=True)
    if draw_values.size < 2 or cell_index.max(initial=0) < 1:
        return math.nan, math.nan
    cell_means = np.bincount(cell_index, weights=y) / np.bincount(cell_index)
    residual = y - cell_means[cell_index]
    groups = draw_values.size
    sizes = np.bincount(draw_index, minlength=groups).astype(np.float64)
    means = np.bincount(draw_index, weights=residual, minlength=groups) / sizes
    grand = residual.mean()
    n = residual.size
    between = float(np.sum(sizes * (means - grand) ** 2)) / (groups - 1)
    within = float(np.sum((residual - means[draw_index]) ** 2)) / (n - groups)
    k = (n - np.sum(sizes**2) / n) / (groups - 1)  # the group size of an unbalanced design
    if between + (k - 1) * within <= 0.0:
        return math.nan, math.nan
    icc = (between - within) / (between + (k - 1) * within)
    return float(icc), float(1.0 + (n / groups - 1.0) * icc)
