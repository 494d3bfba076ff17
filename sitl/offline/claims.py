"""The seed's claims as numbers, from one or more grid result files of ``tiltrotor-sim paper --json``.

Per grid: claim 1 (the modified decoupler reduces the error: how often, by how much, pairs where both decouplers
diverged counted apart), claim 2 (the error grows with the period: series growing monotonically over T = 1, 2, 3 s),
claim 3 (period sensitivity max/min over T of the walk and the run), and two statements the report makes about the
grid: how close the rectilinear and circle errors are, and whether the reduction is larger where the conventional error
is (Spearman rank correlation). ``tiltrotor-sim claims FILE.json ...`` prints them side by side.
"""

from __future__ import annotations

import json
import math
import statistics
from dataclasses import asdict, dataclass
from pathlib import Path

from scipy.stats import spearmanr

#: A flight whose sup error exceeds this [m] has diverged (the grid's references stay within 2 m of the origin).
DIVERGED_M = 10.0
PERIODS_S = (1.0, 2.0, 3.0)


@dataclass(frozen=True)
class ClaimSummary:
    """The claims of one grid (see the module docstring); ratios are modified / conventional sup error."""

    source: str
    world: str
    feedforward: str
    position_loop: str
    nav: str
    flights: int
    claim1_cases: int
    claim1_holds: int
    claim1_both_diverged: int
    claim1_ratio_min: float
    claim1_ratio_median: float
    claim1_ratio_max: float
    claim1_worst: str
    claim1_worst_saturation: float
    claim1_worst_guard_fraction: float
    claim2_conventional_grows: int
    claim2_modified_grows: int
    claim2_series: int
    claim3_walk_sensitivity: float
    claim3_run_sensitivity: float
    rectilinear_within_2pct: int
    rectilinear_pairs: int
    rectilinear_worst_difference: float
    reduction_rank_correlation_min: float
    reduction_rank_correlation_max: float
    median_conventional_m: float
    median_modified_m: float
    exact_gain_modified_median: float
    disturbance_rejection: str = "off"
    controller: str = "fl"
    #: (gait, median sup error [m] of its modified-decoupler flights: both laws, references and periods), grid order
    median_modified_by_gait: tuple[tuple[str, float], ...] = ()


def load_grid(path: Path) -> list[dict]:
    """The case rows of a grid file; a file that is not one raises ``ValueError`` naming it."""
    try:
        data = json.loads(path.read_text())
        return list(data["cases"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ValueError(f"{path}: not a grid result of tiltrotor-sim paper --json ({error})") from None


def summarize(rows: list[dict], source: str = "") -> ClaimSummary:
    """The claim numbers of one grid's rows."""
    index = {(r["law"], r["reference"], r["gait"], r["period_s"], r["decoupler"]): r for r in rows}
    pairs = sorted({k[:4] for k in index})
    ratios, holds, diverged, worst = [], 0, 0, (0.0, "")
    for key in pairs:
        conv, mod = index[key + ("conventional",)], index[key + ("modified",)]
        c, m = conv["sup_error_m"], mod["sup_error_m"]
        if not (c < DIVERGED_M or m < DIVERGED_M) or not (math.isfinite(c) or math.isfinite(m)):
            diverged += 1
            continue
        ratios.append(m / c)
        holds += m < c
        if m / c > worst[0]:
            worst = (m / c, key)
    worst_row = index[worst[1] + ("modified",)] if worst[1] else {}
    ticks = 1000.0 * worst_row.get("duration_s", 1.0)
    series = sorted({(k[0], k[1], k[2]) for k in pairs})

    def grows(decoupler: str) -> int:
        return sum(
            all(
                index[(law, ref, g, a, decoupler)]["sup_error_m"] <= index[(law, ref, g, b, decoupler)]["sup_error_m"]
                for a, b in zip(PERIODS_S, PERIODS_S[1:])
            )
            for law, ref, g in series
        )

    def sensitivity(gait: str) -> float:
        values = []
        for law, ref, g in series:
            if g != gait:
                continue
            for dec in ("conventional", "modified"):
                errors = [index[(law, ref, g, t, dec)]["sup_error_m"] for t in PERIODS_S]
                values.append(max(errors) / min(errors))
        return statistics.median(values) if values else math.nan

    differences = [
        abs(index[(law, "rectilinear", g, t, d)]["sup_error_m"] - r["sup_error_m"]) / r["sup_error_m"]
        for (law, ref, g, t, d), r in index.items()
        if ref == "circle"
    ]
    correlations = []
    for law in sorted({k[0] for k in pairs}):
        for ref in sorted({k[1] for k in pairs}):
            keys = [k for k in pairs if k[0] == law and k[1] == ref]
            conv = [index[k + ("conventional",)]["sup_error_m"] for k in keys]
            reduction = [
                1.0 - index[k + ("modified",)]["sup_error_m"] / index[k + ("conventional",)]["sup_error_m"]
                for k in keys
            ]
            # A controller without a decoupler (the cascade) reduces nothing: no correlation to speak of.
            constant = len(set(reduction)) <= 1
            correlations.append(math.nan if constant else float(spearmanr(conv, reduction).statistic))
    gains = [
        index[("paper",) + k[1:] + ("modified",)]["sup_error_m"] / index[k + ("modified",)]["sup_error_m"]
        for k in pairs
        if k[0] == "exact" and ("paper",) + k[1:] + ("modified",) in index
    ]
    first = rows[0]
    return ClaimSummary(
        source=source,
        world=first.get("world", "ideal"),
        feedforward=first.get("feedforward", "preview"),
        position_loop=first.get("position_loop", "pd"),
        nav=first.get("nav", "truth"),
        flights=len(rows),
        claim1_cases=len(ratios),
        claim1_holds=holds,
        claim1_both_diverged=diverged,
        claim1_ratio_min=min(ratios),
        claim1_ratio_median=statistics.median(ratios),
        claim1_ratio_max=max(ratios),
        claim1_worst=f"{worst[1][2]} T={worst[1][3]:g} s, {worst[1][1]}, {worst[1][0]} law" if worst[1] else "",
        claim1_worst_saturation=worst_row.get("rotor_saturated_steps", 0) / ticks,
        claim1_worst_guard_fraction=worst_row.get("singular_events", 0) / ticks,
        claim2_conventional_grows=grows("conventional"),
        claim2_modified_grows=grows("modified"),
        claim2_series=len(series),
        claim3_walk_sensitivity=sensitivity("walk"),
        claim3_run_sensitivity=sensitivity("run"),
        rectilinear_within_2pct=sum(d < 0.02 for d in differences),
        rectilinear_pairs=len(differences),
        rectilinear_worst_difference=max(differences),
        reduction_rank_correlation_min=min(correlations),
        reduction_rank_correlation_max=max(correlations),
        median_conventional_m=statistics.median(index[k + ("conventional",)]["sup_error_m"] for k in pairs),
        median_modified_m=statistics.median(index[k + ("modified",)]["sup_error_m"] for k in pairs),
        exact_gain_modified_median=statistics.median(gains) if gains else math.nan,
        disturbance_rejection=first.get("disturbance_rejection", "off"),
        controller=first.get("controller", "fl"),
        median_modified_by_gait=tuple(
            (gait, statistics.median(index[k + ("modified",)]["sup_error_m"] for k in pairs if k[2] == gait))
            for gait in dict.fromkeys(k[2] for k in pairs)
        ),
    )


_ROWS = (
    (
        "world / feed-forward / position loop / nav",
        lambda s: f"{s.world} / {s.feedforward} / {s.position_loop} / {s.nav}",
    ),
    ("controller / disturbance rejection", lambda s: f"{s.controller} / {s.disturbance_rejection}"),
    (
        "claim 1: modified < conventional",
        lambda s: (
            f"{s.claim1_holds} of {s.claim1_cases}"
            + (f" (+{s.claim1_both_diverged} both diverged)" if s.claim1_both_diverged else "")
        ),
    ),
    (
        "claim 1: modified / conventional (min, median, max)",
        lambda s: f"{s.claim1_ratio_min:.3g}, {s.claim1_ratio_median:.3g}, {s.claim1_ratio_max:.3g}",
    ),
    (
        "claim 1: worst case",
        lambda s: (
            f"{s.claim1_worst} (rotor at a limit {s.claim1_worst_saturation:.1%}, "
            f"guard {s.claim1_worst_guard_fraction:.1%} of ticks)"
        ),
    ),
    (
        "claim 2: grows with T (conventional / modified)",
        lambda s: f"{s.claim2_conventional_grows} / {s.claim2_modified_grows} of {s.claim2_series}",
    ),
    (
        "claim 3: period sensitivity walk vs run (median max/min)",
        lambda s: f"{s.claim3_walk_sensitivity:.2f} vs {s.claim3_run_sensitivity:.2f}",
    ),
    (
        "rectilinear within 2 % of circle",
        lambda s: f"{s.rectilinear_within_2pct} of {s.rectilinear_pairs} (worst {s.rectilinear_worst_difference:.0%})",
    ),
    (
        "rank correlation: conventional error vs reduction",
        lambda s: f"{s.reduction_rank_correlation_min:.2f} to {s.reduction_rank_correlation_max:.2f}",
    ),
    (
        "median sup error conventional / modified [m]",
        lambda s: f"{s.median_conventional_m:.3g} / {s.median_modified_m:.3g}",
    ),
    (
        "exact law's gain with the modified decoupler (median paper / exact)",
        lambda s: f"{s.exact_gain_modified_median:.2f}×",
    ),
)


def claims_table(summaries: list[ClaimSummary]) -> str:
    """The summaries side by side, one column per grid, as Markdown."""
    lines = ["| | " + " | ".join(Path(s.source).stem for s in summaries) + " |", "|---|" + "---|" * len(summaries)]
    for label, cell in _ROWS:
        lines.append(f"| {label} | " + " | ".join(cell(s) for s in summaries) + " |")
    gaits = list(dict.fromkeys(g for s in summaries for g, _ in s.median_modified_by_gait))
    for gait in gaits:
        cells = [dict(s.median_modified_by_gait).get(gait) for s in summaries]
        lines.append(
            f"| median sup error, modified, {gait} [m] | "
            + " | ".join("–" if c is None else f"{c:.3g}" for c in cells)
            + " |"
        )
    return "\n".join(lines) + "\n"


def claims_json(summaries: list[ClaimSummary]) -> list[dict]:
    """The summaries as JSON-ready objects."""
    return [asdict(s) for s in summaries]
