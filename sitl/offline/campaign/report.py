"""The report of a campaign: the seed's claims (docs/model.md §8) as paired comparisons over the draws.

Every cell flies the same draws (common random numbers), so two rows that differ in one factor and share the rest and
the draw index are a pair. Per claim:

- claim 1, the modified decoupler reduces the error: pairs (conventional, modified);
- claim 2, the error grows with the period: series over the periods, the longest against the shortest;
- claim 3, the walk is barely affected by the period, the run strongly: per series the period sensitivity
  max/min of the sup error over the periods, the run's against the walk's.

For each: the share of pairs where it holds, the median ratio with a percentile-bootstrap confidence interval
(resampling pairs; the generator is seeded from the spec hash, so the report is reproducible) and a one-sided
Wilcoxon signed-rank test (scipy.stats.wilcoxon) on the log ratios. Pairs where both flights diverged (sup error ≥
``DIVERGED_M`` or not finite) are counted apart, and failed flights are left out and counted. Written as
``report.md`` and PNG figures into the campaign folder.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr, wilcoxon

from sitl.offline.campaign.flights import STATUS_OK
from sitl.offline.campaign.spec import FACTOR_COLUMNS, VARIABLES, gait_label
from sitl.offline.campaign.store import read_manifest, read_rows
from sitl.offline.claims import DIVERGED_M

REPORT = "report.md"
CONFIDENCE = 0.95
#: The grid's factor columns of a row (docs/campaigns.md); ``scale`` follows the gait.
_FLOOR_M = 1e-9  # log ratios of a zero error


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
        data["claims"] = [{**asdict(c), "share": c.share} for c in self.claims]
        return data


def _diverged(error: float) -> bool:
    return not (math.isfinite(error) and error < DIVERGED_M)


def _key(row: dict[str, Any], leave_out: tuple[str, ...]) -> tuple:
    return tuple(row[c] for c in FACTOR_COLUMNS if c not in leave_out) + (row["draw"],)


def _compare(
    claim: str,
    statement: str,
    pairs: list[tuple[str, float, float, bool]],
    holds_below: bool,
    rng: np.random.Generator,
    resamples: int,
) -> PairedComparison:
    """``pairs``: (group, numerator, denominator, both diverged); the ratio is numerator / denominator."""
    kept = [(g, a, b) for g, a, b, both in pairs if not both]
    ratios = np.array([max(a, _FLOOR_M) / max(b, _FLOOR_M) for _, a, b in kept])
    if ratios.size == 0:
        return PairedComparison(
            claim, statement, 0, 0, math.nan, math.nan, math.nan, math.nan, math.nan, len(pairs) - len(kept)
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
    for i, (group, _, _) in enumerate(kept):
        groups[group].append(i)
    breakdown = tuple((g, len(ix), int(holds[ix].sum()), float(np.median(ratios[ix]))) for g, ix in groups.items())
    return PairedComparison(
        claim,
        statement,
        int(ratios.size),
        int(holds.sum()),
        float(np.median(ratios)),
        float(low),
        float(high),
        statistic,
        p_value,
        len(pairs) - len(kept),
        breakdown,
    )


def _claim1(rows: list[dict], rng: np.random.Generator, resamples: int) -> PairedComparison | None:
    by_key: dict[tuple, dict[str, float]] = defaultdict(dict)
    labels: dict[tuple, str] = {}
    worlds = len({(r["world"], r["nav"]) for r in rows}) > 1  # then a group is per world too: they do not mix
    for row in rows:
        key = _key(row, ("decoupler",))
        by_key[key][row["decoupler"]] = row["sup_error_m"]
        labels[key] = f"{gait_label(row['gait'])} T={row['period_s']:g} s" + (
            f", {row['world']}/{row['nav']}" if worlds else ""
        )
    pairs = [
        (labels[k], v["modified"], v["conventional"], _diverged(v["modified"]) and _diverged(v["conventional"]))
        for k, v in by_key.items()
        if "modified" in v and "conventional" in v
    ]
    if not pairs:
        return None
    return _compare(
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
    for row, by_period in _series(rows, ("period_s",)).values():
        if len(by_period) == len(periods):
            longest, shortest = by_period[periods[-1]], by_period[periods[0]]
            pairs.append(
                (
                    f"{gait_label(row['gait'])}, {row['decoupler']}",
                    longest,
                    shortest,
                    _diverged(longest) and _diverged(shortest),
                )
            )
    if not pairs:
        return None
    return _compare(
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
    groups: dict[tuple, str] = {}
    for row, by_period in _series([r for r in rows if r["gait"] in ("walk", "run")], ("period_s",)).values():
        if len(by_period) != len(periods):
            continue
        errors = np.array(list(by_period.values()))
        value = math.inf if np.any(~np.isfinite(errors)) else float(errors.max() / max(errors.min(), _FLOOR_M))
        rest = _key(row, ("gait", "scale", "period_s"))
        sensitivity[rest][row["gait"]] = value
        groups[rest] = row["decoupler"]
    pairs = [(groups[rest], v["run"], v["walk"], False) for rest, v in sensitivity.items() if len(v) == 2]
    if not pairs:
        return None
    return _compare(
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
        diverged = sum(_diverged(r["sup_error_m"]) for r in subset) / len(subset)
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
        if _diverged(r["sup_error_m"]):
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
        manifest.get("name", root.name),
        manifest["spec_hash"],
        len(all_rows),
        int(manifest.get("flights_total", len(all_rows))),
        len(all_rows) - len(rows),
        claims,
        _rates(rows) if rows else (),
        _medians(rows),
        _correlations(rows),
        _diverged_flights(rows),
        root / REPORT,
        (),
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


def report_markdown(report: CampaignReport) -> str:
    """The report as Markdown (figures linked by file name, beside it)."""
    lines = [
        f"# Campaign {report.name}",
        "",
        f"Spec hash {report.spec_hash}; {report.rows} of {report.flights_total} flights stored, {report.failed} "
        f"failed (left out). Diverged: sup error ≥ {DIVERGED_M:g} m or not finite. Ratios: median over pairs "
        f"with a {CONFIDENCE:.0%} bootstrap interval; p: one-sided Wilcoxon signed-rank on the log ratios.",
        "",
        "| claim | statement | pairs | holds | median ratio | 95 % CI | Wilcoxon p | both diverged |",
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
