"""The report of a campaign: the seed's claims (docs/model.md §8) as paired comparisons over the draws.

Every cell flies the same draws (common random numbers), so two rows that differ in one factor and share the rest and
the draw index are a pair. Per claim:

- claim 1, the modified decoupler reduces the error: pairs (conventional, modified);
- claim 2, the error grows with the period: series over the periods, the longest against the shortest;
- claim 3, the walk is barely affected by the period, the run strongly: per series the period sensitivity
  max/min of the sup error over the periods, the run's against the walk's.

The inference has the draw as its unit (:mod:`sitl.offline.campaign.draw_statistics`: every cell flies the same
draws, so the pairs of one draw are correlated): per claim, the per-draw mean log ratio over the claim's cells, a
one-sided test over draws and the bootstrap interval of the median ratio over draws; per cell (gait × period for claim
1, gait × decoupler for claim 2, decoupler for claim 3), the same with a two-sided test, Holm-adjusted over the
family of cells, and a verdict ("holds", "reversed", "not shown"); and the campaign's intraclass correlation and
design effect. The pair-level figures (share of pairs where it holds, median ratio with a bootstrap over pairs, the
Wilcoxon p over pairs) stay as description only. Pairs where both flights diverged (sup error ≥ ``DIVERGED_M`` or
not finite) are counted apart, and failed flights are left out and counted. The generator is seeded from the spec
hash, so the report is reproducible. Written as ``report.md`` and PNG figures into the campaign folder.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr, wilcoxon

from sitl.offline.campaign.draw_statistics import (
    DrawTest,
    draw_test,
    holm,
    intraclass_correlation,
    per_draw_means,
    verdict,
)
from sitl.offline.campaign.flights import STATUS_OK
from sitl.offline.campaign.spec import FACTOR_COLUMNS, VARIABLES, gait_label
from sitl.offline.campaign.store import read_manifest, read_rows
from sitl.offline.claims import DIVERGED_M

REPORT = "report.md"
CONFIDENCE = 0.95
#: The grid's factor columns of a row (docs/campaigns.md); ``scale`` follows the gait.
_FLOOR_M = 1e-9  # log ratios of a zero error


@dataclass(frozen=True)
class Pair:
    """One paired comparison of a claim: its description ``group``, the ratio's numerator and denominator [m],
    whether both flights diverged, its ``draw`` and its ``cell`` ((name, value) pairs: the family it is tested in)."""

    group: str
    numerator: float
    denominator: float
    both_diverged: bool
    draw: int
    cell: tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class CellVerdict:
    """One cell of a claim tested over draws (two-sided), with its Holm-adjusted p-value and verdict."""

    cell: tuple[tuple[str, Any], ...]
    test: DrawTest
    p_holm: float
    verdict: str

    def as_json(self) -> dict[str, Any]:
        return {
            **dict(self.cell),
            "draws": self.test.draws,
            "median_ratio": self.test.median_ratio,
            "ci95": list(self.test.ci95),
            "effect_rank_biserial": self.test.effect,
            "p_value": self.test.p_value,
            "p_holm": self.p_holm,
            "method": self.test.method,
            "verdict": self.verdict,
        }


@dataclass(frozen=True)
class DrawInference:
    """A claim with the draw as the unit: the one-sided test of the per-draw mean log ratios over all its cells,
    the cells' verdicts, and the intraclass correlation and design effect of its log ratios."""

    test: DrawTest
    cells: tuple[CellVerdict, ...]
    icc: float
    design_effect: float


@dataclass(frozen=True)
class PairedComparison:
    """One claim tested on paired flights: ``ratio`` is the claim's (e.g. modified / conventional sup error) and the
    claim holds for a pair when the ratio is below 1 (``holds_below``) or above it."""

    claim: str
    statement: str
    pairs: int
    holds: int
    median_ratio: float
    ratio_ci_low: float
    ratio_ci_high: float
    wilcoxon_statistic: float
    p_value: float
    both_diverged: int
    breakdown: tuple[tuple[str, int, int, float], ...] = field(default=())  # (group, pairs, holds, median ratio)
    by_draw: DrawInference | None = None  # the inference (the pair-level figures above are description)

    @property
    def share(self) -> float:
        """Share of pairs where the claim holds."""
        return self.holds / self.pairs if self.pairs else math.nan


@dataclass(frozen=True)
class CampaignReport:
    """Everything ``campaign report`` writes."""

    name: str
    spec_hash: str
    rows: int
    flights_total: int
    failed: int
    claims: tuple[PairedComparison, ...]
    rates: tuple[tuple[str, int, float, float, float], ...]  # (decoupler, flights, diverged, saturated, guard)
    medians: tuple[tuple[str, str, str, int, float], ...]  # (gait, world, decoupler, flights, median sup error [m])
    correlations: tuple[tuple[str, float], ...]  # (drawn variable, Spearman ρ with the sup error)
    diverged: tuple[str, ...]  # one line per diverged flight: its id, cell and draw
    markdown_path: Path
    figures: tuple[Path, ...]

    def as_json(self) -> dict[str, Any]:
        """The report as a JSON-ready object (claims with their share)."""
        data = asdict(self)
        data["markdown_path"] = str(self.markdown_path)
        data["figures"] = [str(p) for p in self.figures]
        data["claims"] = [claim_json(c) for c in self.claims]
        return data


def claim_json(c: PairedComparison) -> dict[str, Any]:
    """A claim for ``campaign report --json``: the draw-level keys first, the pair-level description under
    ``pairs_description``."""
    pairs = {k: v for k, v in asdict(c).items() if k not in ("by_draw", "claim", "statement")}
    out: dict[str, Any] = {"claim": c.claim, "statement": c.statement, "unit": "draw"}
    inference = c.by_draw
    if inference is not None:
        out |= {
            "draws": inference.test.draws,
            "median_ratio": inference.test.median_ratio,
            "ci95": list(inference.test.ci95),
            "effect_rank_biserial": inference.test.effect,
            "p_value": inference.test.p_value,
            "method": inference.test.method,
            "alternative": inference.test.alternative,
            "icc": inference.icc,
            "design_effect": inference.design_effect,
            "cells": [cell.as_json() for cell in inference.cells],
        }
    out["pairs_description"] = {**pairs, "share": c.share}
    return out


def is_diverged(error: float) -> bool:
    return not (math.isfinite(error) and error < DIVERGED_M)


def _key(row: dict[str, Any], leave_out: tuple[str, ...]) -> tuple:
    return tuple(row[c] for c in FACTOR_COLUMNS if c not in leave_out) + (row["draw"],)


def compare_pairs(
    claim: str,
    statement: str,
    pairs: list[Pair],
    holds_below: bool,
    rng: np.random.Generator,
    resamples: int,
) -> PairedComparison:
    """The claim over ``pairs`` (ratio numerator / denominator): the draw-level inference and the pair-level
    description."""
    kept = [p for p in pairs if not p.both_diverged]
    ratios = np.array([max(p.numerator, _FLOOR_M) / max(p.denominator, _FLOOR_M) for p in kept])
    if ratios.size == 0:
        return PairedComparison(
            claim=claim,
            statement=statement,
            pairs=0,
            holds=0,
            median_ratio=math.nan,
            ratio_ci_low=math.nan,
            ratio_ci_high=math.nan,
            wilcoxon_statistic=math.nan,
            p_value=math.nan,
            both_diverged=len(pairs) - len(kept),
        )
    ratios = np.where(np.isfinite(ratios), ratios, 1e12)  # one side diverged to infinity
    holds = ratios < 1.0 if holds_below else ratios > 1.0
    logs = np.log(ratios)
    if np.all(logs == 0.0):
        statistic, p_value = math.nan, 1.0
    else:
        test = wilcoxon(logs, alternative="less" if holds_below else "greater")
        statistic, p_value = float(test.statistic), float(test.pvalue)
    resampled = np.median(ratios[rng.integers(0, ratios.size, (resamples, ratios.size))], axis=1)
    low, high = np.quantile(resampled, [(1 - CONFIDENCE) / 2, (1 + CONFIDENCE) / 2])
    groups: dict[str, list[int]] = defaultdict(list)
    for i, pair in enumerate(kept):
        groups[pair.group].append(i)
    breakdown = tuple((g, len(ix), int(holds[ix].sum()), float(np.median(ratios[ix]))) for g, ix in groups.items())
    return PairedComparison(
        claim=claim,
        statement=statement,
        pairs=int(ratios.size),
        holds=int(holds.sum()),
        median_ratio=float(np.median(ratios)),
        ratio_ci_low=float(low),
        ratio_ci_high=float(high),
        wilcoxon_statistic=statistic,
        p_value=p_value,
        both_diverged=len(pairs) - len(kept),
        breakdown=breakdown,
        by_draw=_by_draw(kept, logs, holds_below, rng, resamples),
    )


def _by_draw(
    kept: list[Pair], logs: np.ndarray, holds_below: bool, rng: np.random.Generator, resamples: int
) -> DrawInference:
    """The draw-level inference of a claim's kept pairs with log ratios ``logs``."""
    draws = np.array([p.draw for p in kept])
    overall = draw_test(per_draw_means(draws, logs), "less" if holds_below else "greater", rng, resamples)
    by_cell: dict[tuple, list[int]] = defaultdict(list)
    for i, pair in enumerate(kept):
        by_cell[pair.cell].append(i)
    cells = sorted(by_cell, key=lambda cell: tuple(str(v) for _, v in cell))
    tests = [draw_test(per_draw_means(draws[by_cell[c]], logs[by_cell[c]]), "two-sided", rng, resamples) for c in cells]
    adjusted = holm([t.p_value for t in tests])
    verdicts = tuple(
        CellVerdict(cell, test, p_adj, verdict(test, p_adj, holds_below))
        for cell, test, p_adj in zip(cells, tests, adjusted, strict=True)
    )
    cell_ids = np.array([cells.index(p.cell) for p in kept])
    icc, design_effect = intraclass_correlation(cell_ids, draws, logs)
    return DrawInference(overall, verdicts, icc, design_effect)


#: Our design choices and the worlds: when a campaign varies one, every cell is split by it (a verdict may differ).
SETTING_COLUMNS = ("world", "nav", "feedforward", "position_loop", "disturbance_rejection", "controller")


def _settings(rows: list[dict]) -> tuple[str, ...]:
    """The setting columns that vary in ``rows``."""
    return tuple(c for c in SETTING_COLUMNS if len({r[c] for r in rows}) > 1)


def _cell(row: dict, names: tuple[str, ...]) -> tuple[tuple[str, Any], ...]:
    return tuple((name, row[name]) for name in names)


def _claim1(rows: list[dict], rng: np.random.Generator, resamples: int) -> PairedComparison | None:
    by_key: dict[tuple, dict[str, float]] = defaultdict(dict)
    first: dict[tuple, dict] = {}
    worlds = len({(r["world"], r["nav"]) for r in rows}) > 1  # then a group is per world too: they do not mix
    cell_names = ("gait", "period_s", *_settings(rows))
    for row in rows:
        key = _key(row, ("decoupler",))
        by_key[key][row["decoupler"]] = row["sup_error_m"]
        first.setdefault(key, row)
    pairs = []
    for key, v in by_key.items():
        if "modified" not in v or "conventional" not in v:
            continue
        row = first[key]
        label = f"{gait_label(row['gait'])} T={row['period_s']:g} s" + (
            f", {row['world']}/{row['nav']}" if worlds else ""
        )
        both = is_diverged(v["modified"]) and is_diverged(v["conventional"])
        pairs.append(Pair(label, v["modified"], v["conventional"], both, row["draw"], _cell(row, cell_names)))
    if not pairs:
        return None
    return compare_pairs(
        "claim 1",
        "the modified decoupler reduces the sup error (ratio modified / conventional < 1)",
        pairs,
        True,
        rng,
        resamples,
    )


def _series(rows: list[dict], leave_out: tuple[str, ...]) -> dict[tuple, tuple[dict, dict[float, float]]]:
    """Rows grouped by every factor but ``leave_out`` (and the draw): a row of the group and its errors by period."""
    series: dict[tuple, tuple[dict, dict[float, float]]] = {}
    for row in rows:
        _, by_period = series.setdefault(_key(row, leave_out), (row, {}))
        by_period[row["period_s"]] = row["sup_error_m"]
    return series


def _claim2(
    rows: list[dict], periods: list[float], rng: np.random.Generator, resamples: int
) -> PairedComparison | None:
    if len(periods) < 2:
        return None
    pairs = []
    cell_names = ("gait", "decoupler", *_settings(rows))
    for row, by_period in _series(rows, ("period_s",)).values():
        if len(by_period) == len(periods):
            longest, shortest = by_period[periods[-1]], by_period[periods[0]]
            pairs.append(
                Pair(
                    f"{gait_label(row['gait'])}, {row['decoupler']}",
                    longest,
                    shortest,
                    is_diverged(longest) and is_diverged(shortest),
                    row["draw"],
                    _cell(row, cell_names),
                )
            )
    if not pairs:
        return None
    return compare_pairs(
        "claim 2",
        f"the error grows with the period (ratio sup error at T = {periods[-1]:g} s / at T = {periods[0]:g} s > 1)",
        pairs,
        False,
        rng,
        resamples,
    )


def _claim3(
    rows: list[dict], periods: list[float], rng: np.random.Generator, resamples: int
) -> PairedComparison | None:
    if len(periods) < 2 or not {"walk", "run"} <= {row["gait"] for row in rows}:
        return None
    sensitivity: dict[tuple, dict[str, float]] = defaultdict(dict)
    first: dict[tuple, dict] = {}
    cell_names = ("decoupler", *_settings(rows))
    for row, by_period in _series([r for r in rows if r["gait"] in ("walk", "run")], ("period_s",)).values():
        if len(by_period) != len(periods):
            continue
        errors = np.array(list(by_period.values()))
        value = math.inf if np.any(~np.isfinite(errors)) else float(errors.max() / max(errors.min(), _FLOOR_M))
        rest = _key(row, ("gait", "scale", "period_s"))
        sensitivity[rest][row["gait"]] = value
        first.setdefault(rest, row)
    pairs = [
        Pair(first[rest]["decoupler"], v["run"], v["walk"], False, first[rest]["draw"], _cell(first[rest], cell_names))
        for rest, v in sensitivity.items()
        if len(v) == 2
    ]
    if not pairs:
        return None
    return compare_pairs(
        "claim 3",
        "the run is more sensitive to the period than the walk (ratio run / walk of max/min "
        "sup error over the periods > 1)",
        pairs,
        False,
        rng,
        resamples,
    )


def _rates(rows: list[dict]) -> tuple[tuple[str, int, float, float, float], ...]:
    out = []
    for decoupler in sorted({r["decoupler"] for r in rows}):
        subset = [r for r in rows if r["decoupler"] == decoupler]
        diverged = sum(is_diverged(r["sup_error_m"]) for r in subset) / len(subset)
        saturated = sum(r["rotor_saturated_steps"] > 0 for r in subset) / len(subset)
        guard = float(np.mean([r["singular_events"] / max(r["ticks"], 1) for r in subset]))
        out.append((decoupler, len(subset), diverged, saturated, guard))
    return tuple(out)


def _medians(rows: list[dict]) -> tuple[tuple[str, str, str, int, float], ...]:
    """The median sup error per gait, world and decoupler, in the order the rows' cells come."""
    groups: dict[tuple[str, str, str], list[float]] = {}
    for row in sorted(rows, key=lambda r: r["cell"]):
        groups.setdefault((row["gait"], row["world"], row["decoupler"]), []).append(row["sup_error_m"])
    return tuple((gait_label(g), w, d, len(v), float(np.median(v))) for (g, w, d), v in groups.items())


def _correlations(rows: list[dict]) -> tuple[tuple[str, float], ...]:
    """Spearman's ρ between each drawn continuous variable and the sup error, over every usable flight."""
    if len(rows) < 3:
        return ()
    errors = [r["sup_error_m"] for r in rows]
    out = []
    for name in drawn_variables(rows):
        values = [r[name] for r in rows]
        if not VARIABLES[name].is_seed and len(set(values)) > 1:
            out.append((name, float(spearmanr(values, errors).statistic)))
    return tuple(out)


def _diverged_flights(rows: list[dict]) -> tuple[str, ...]:
    lines = []
    for r in rows:
        if is_diverged(r["sup_error_m"]):
            draws = ", ".join(f"{v} {r[v]:.4g}" for v in drawn_variables([r]) if not VARIABLES[v].is_seed)
            lines.append(
                f"{r['flight_id']}: {gait_label(r['gait'])} T={r['period_s']:g} s, {r['reference']}, {r['law']} law, "
                f"{r['decoupler']}, {r['world']}/{r['nav']}: sup {r['sup_error_m']:.4g} m ({draws})"
            )
    return tuple(lines)


def build_report(root: Path, resamples: int = 2000) -> tuple[CampaignReport, list[dict]]:
    """The claims and rates of the campaign in ``root`` (no files written) and its usable rows."""
    manifest = read_manifest(root)
    table = read_rows(root)
    all_rows = table.to_pylist()
    rows = [r for r in all_rows if r["status"] == STATUS_OK]
    rng = np.random.default_rng(int(manifest["spec_hash"], 16))
    periods = sorted({r["period_s"] for r in rows})
    claims = tuple(
        c
        for c in (
            _claim1(rows, rng, resamples),
            _claim2(rows, periods, rng, resamples),
            _claim3(rows, periods, rng, resamples),
        )
        if c is not None
    )
    report = CampaignReport(
        name=manifest.get("name", root.name),
        spec_hash=manifest["spec_hash"],
        rows=len(all_rows),
        flights_total=int(manifest.get("flights_total", len(all_rows))),
        failed=len(all_rows) - len(rows),
        claims=claims,
        rates=_rates(rows) if rows else (),
        medians=_medians(rows),
        correlations=_correlations(rows),
        diverged=_diverged_flights(rows),
        markdown_path=root / REPORT,
        figures=(),
    )
    return report, rows


def write_report(root: Path, resamples: int = 2000) -> CampaignReport:
    """Build the report of ``root`` and write ``report.md`` and its figures there."""
    from sitl.offline.campaign.figures import campaign_figures

    report, rows = build_report(root, resamples)
    figures = tuple(campaign_figures(rows, root))
    report = CampaignReport(
        **{**asdict(report), "claims": report.claims, "figures": figures, "markdown_path": root / REPORT}
    )
    (root / REPORT).write_text(report_markdown(report), encoding="utf-8")
    return report


def _fmt_p(p: float) -> str:
    return "–" if math.isnan(p) else f"{p:.2g}"


def claims_markdown(claims: tuple[PairedComparison, ...]) -> list[str]:
    """The claims' tests over draws and their per-cell verdicts, as Markdown lines."""
    lines = [
        "**The claims, with the draw as the unit** (every cell flies the same draws: per draw, the mean log ratio "
        f"over the claim's cells; the median ratio over draws with a {CONFIDENCE:.0%} bootstrap interval over draws; "
        "p one-sided over draws: Wilcoxon signed-rank, or the exact sign test for fewer than 10 draws; r the "
        "rank-biserial effect; ICC and design effect of the log ratios, the draw as the group):",
        "",
        "| claim | statement | draws | median ratio | 95 % CI | r | p | ICC | design effect |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in claims:
        if c.by_draw is None:
            continue
        t = c.by_draw.test
        lines.append(
            f"| {c.claim} | {c.statement} | {t.draws} | {t.median_ratio:.3f} | {t.ci95[0]:.3f}–{t.ci95[1]:.3f} | "
            f"{t.effect:+.2f} | {_fmt_p(t.p_value)} | {c.by_draw.icc:.3f} | {c.by_draw.design_effect:.2f} |"
        )
    for c in claims:
        if c.by_draw is None or not c.by_draw.cells:
            continue
        names = [name for name, _ in c.by_draw.cells[0].cell]
        lines += [
            "",
            f"**{c.claim} per cell** (two-sided test over draws, Holm-adjusted over the {len(c.by_draw.cells)} "
            "cells; verdict at 5 %):",
            "",
            "| " + " | ".join(names) + " | draws | median ratio | 95 % CI | r | p | p Holm | verdict |",
            "|" + "---|" * (len(names) + 7),
        ]
        for cell in c.by_draw.cells:
            t = cell.test
            values = [
                gait_label(v) if n == "gait" else f"{v:g}" if isinstance(v, float) else str(v) for n, v in cell.cell
            ]
            lines.append(
                "| " + " | ".join(values) + f" | {t.draws} | {t.median_ratio:.3f} | {t.ci95[0]:.3f}–{t.ci95[1]:.3f} | "
                f"{t.effect:+.2f} | {_fmt_p(t.p_value)} | {_fmt_p(cell.p_holm)} | {cell.verdict} |"
            )
    return lines


def report_markdown(report: CampaignReport) -> str:
    """The report as Markdown (figures linked by file name, beside it)."""
    lines = [
        f"# Campaign {report.name}",
        "",
        f"Spec hash {report.spec_hash}; {report.rows} of {report.flights_total} flights stored, {report.failed} "
        f"failed (left out). Diverged: sup error ≥ {DIVERGED_M:g} m or not finite.",
        "",
        *claims_markdown(report.claims),
    ]
    lines += [
        "",
        "**Pair-level description** (the flight pairs are not independent: these figures describe, they do not "
        f"test; the median ratio over pairs with a {CONFIDENCE:.0%} bootstrap over pairs and the Wilcoxon p over "
        "pairs as the earlier reports gave them):",
        "",
        "| claim | statement | pairs | holds | median ratio | 95 % CI | Wilcoxon p over pairs | both diverged |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in report.claims:
        lines.append(
            f"| {c.claim} | {c.statement} | {c.pairs} | {c.holds} ({c.share:.0%}) | {c.median_ratio:.3f} | "
            f"{c.ratio_ci_low:.3f}–{c.ratio_ci_high:.3f} | {_fmt_p(c.p_value)} | {c.both_diverged} |"
        )
    for c in report.claims:
        lines += ["", f"**{c.claim}** by group:", "", "| group | pairs | holds | median ratio |", "|---|---|---|---|"]
        lines += [f"| {g} | {n} | {h} ({h / n:.0%}) | {m:.3f} |" for g, n, h, m in c.breakdown]
    lines += [
        "",
        "**Divergence, saturation and guard** per decoupler (share of flights that diverged, share with a "
        "rotor at a speed limit at least once, mean share of ticks on the damped inverse):",
        "",
        "| decoupler | flights | diverged | saturated | guard |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {d} | {n} | {dv:.1%} | {s:.1%} | {g:.2%} |" for d, n, dv, s, g in report.rates]
    if report.medians:
        lines += [
            "",
            "**Median sup error** per gait, world and decoupler [m] (over every period, reference, law and draw):",
            "",
            "| gait | world | decoupler | flights | median sup error [m] |",
            "|---|---|---|---|---|",
        ]
        lines += [f"| {g} | {w} | {d} | {n} | {m:.4g} |" for g, w, d, n, m in report.medians]
    if report.diverged:
        lines += ["", f"**Diverged flights** ({len(report.diverged)}):", ""] + [f"- {d}" for d in report.diverged]
    if report.correlations:
        lines += [
            "",
            "**Rank correlation** (Spearman ρ) of the sup error with each drawn variable, all flights:",
            "",
            "| variable | ρ |",
            "|---|---|",
        ] + [f"| {v} | {rho:+.3f} |" for v, rho in report.correlations]
    if report.figures:
        lines += [""] + [f"![{p.stem}]({p.name})" for p in report.figures]
    return "\n".join(lines) + "\n"


def drawn_variables(rows: list[dict]) -> list[str]:
    """The random variables present in ``rows`` (in :data:`VARIABLES` order)."""
    return [v for v in VARIABLES if rows and v in rows[0] and rows[0][v] is not None]
