"""The designed gaits and their campaign (docs/reproduction.md "Designed gaits against the scaled seed gaits"):
the files come from their command, the seed gaits' rows are the paper grids' flights, and the reported numbers."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from autopilot.controller import ControlChoice
from autopilot.gait_design import holdable_push_n
from autopilot.gaits import load_gait
from autopilot.singularity import analyze_gait, flying_scale
from autopilot.tradeoff import lateral_capacity
from sitl.closed_loop import FlightConfig
from sitl.offline.campaign.report import build_report
from sitl.offline.campaign.spec import load_spec
from sitl.offline.campaign.store import read_manifest, read_rows

DOCS = Path(__file__).resolve().parents[2] / "docs"
DESIGNED = DOCS / "results" / "designed"
CAMPAIGN = DOCS / "results" / "campaigns" / "designed-vs-seed"
#: (capacity, steady push) [N] of each designed gait; the ``_bias`` ones were designed with ``--bias``.
CAPACITY_N = {
    "walk": (0.6384, 0.0195),
    "run": (0.6161, 0.0943),
    "trot": (0.6175, 0.0242),
    "transverse_gallop": (0.6289, 0.0357),
    "rotary_gallop": (0.5914, 0.0709),
    "walk_bias": (0.8390, 0.8382),
    "run_bias": (0.8888, 0.8881),
    "trot_bias": (0.7856, 0.7801),
    "transverse_gallop_bias": (0.8699, 0.8697),
    "rotary_gallop_bias": (0.9273, 0.9271),
}


@pytest.mark.parametrize("design", sorted(CAPACITY_N))
def test_each_designed_gait_keeps_its_constraints_and_reported_capacity(design: str) -> None:
    path = DESIGNED / f"designed_{design}.toml"
    gait = load_gait(str(path))
    provenance = tomllib.loads(path.read_text())["provenance"]
    biased = design.endswith("_bias")
    assert provenance["designed_from"] == design.removesuffix("_bias") and provenance["seed"] == 1
    assert provenance["bias_varied"] is biased and any(r.bias_deg != 0.0 for r in gait.rotors) is biased
    analysis = analyze_gait(gait)
    assert not analysis.singular_at_level and analysis.hover_feasible and analysis.margin_deg >= 80.0
    assert flying_scale(gait) == 1
    capacity = lateral_capacity(gait.cycle(1000).tilt_rad)
    assert (capacity.mean_n, capacity.net_n) == pytest.approx(CAPACITY_N[design], abs=5e-5)
    assert capacity.net_n <= holdable_push_n()


def test_the_seed_gaits_rows_are_the_paper_grids_flights() -> None:
    spec = load_spec(DOCS / "results" / "campaigns" / "specs" / "designed-vs-seed.toml")
    assert read_manifest(CAMPAIGN)["spec_hash"] == spec.spec_hash  # the designed files are the ones flown
    rows = read_rows(CAMPAIGN).to_pylist()
    assert len(rows) == 720 and {r["status"] for r in rows} == {"ok"}
    for world, grid in (("ideal", "paper_grid.json"), ("realistic", "world/grid_realistic_preview.json")):
        cases = json.loads((DOCS / "results" / grid).read_text())["cases"]
        paper = {(c["gait"], c["period_s"], c["decoupler"], c["law"], c["reference"]): c["sup_error_m"] for c in cases}
        mine = [r for r in rows if r["world"] == world and not r["gait"].endswith(".toml")]
        assert len(mine) == 120
        # The same flights: to 1e-9 (as the golden-grid test), since the ideal grid's golden file predates code
        # changes that reorder the compiled loop's float arithmetic (by up to ~1e-12 relative; the realistic grid,
        # flown with this code, is exact).
        for r in mine:
            expected = paper[(r["gait"], r["period_s"], r["decoupler"], r["law"], r["reference"])]
            assert r["sup_error_m"] == pytest.approx(expected, rel=1e-9, abs=0.0), r["flight_id"]


def test_the_reported_medians_and_claim_one() -> None:
    report, _ = build_report(CAMPAIGN)
    median = {(g, w, d): m for g, w, d, _, m in report.medians}
    assert median[("walk", "ideal", "modified")] == pytest.approx(0.00434, abs=5e-6)
    assert median[("designed_walk", "ideal", "modified")] == pytest.approx(0.006518, abs=5e-7)
    assert median[("designed_trot", "ideal", "modified")] == pytest.approx(0.006995, abs=5e-7)
    assert median[("trot", "ideal", "modified")] == pytest.approx(0.01412, abs=5e-6)
    biased = [m for (g, w, d), m in median.items() if g.endswith("_bias")]
    ideal_modified = [m for (g, w, d), m in median.items() if g.endswith("_bias") and w == "ideal" and d == "modified"]
    assert len(biased) == 20 and min(ideal_modified) >= 0.0090 and max(ideal_modified) <= 0.0142
    realistic = [m for (g, w, _), m in median.items() if g.endswith("_bias") and w == "realistic"]
    assert min(realistic) >= 0.637 and max(realistic) <= 1.537
    designed = [
        m
        for (g, w, d), m in median.items()
        if g.startswith("designed") and not g.endswith("_bias") and w == "realistic"
    ]
    assert min(designed) >= 1.081 and max(designed) <= 1.303
    assert median[("trot", "realistic", "modified")] == pytest.approx(2.3705, abs=5e-4)  # with its lost flights
    lost = sorted({line.split(",")[0].split(": ")[1] for line in report.diverged})
    assert lost == ["designed_run T=1 s", "designed_transverse_gallop T=1 s", "designed_walk T=1 s"] + [
        "trot T=1 s",
        "trot T=2 s",
    ]
    assert len(report.diverged) == 17

    def claim_one(biased: bool) -> tuple[int, int, list[float]]:
        rows = [
            (n, h, m)
            for g, n, h, m in report.claims[0].breakdown
            if g.startswith("designed")
            and g.endswith("realistic/truth")
            and (" " in g and g.split(" ")[0].endswith("_bias")) is biased
        ]
        return sum(n for n, _, _ in rows), sum(h for _, h, _ in rows), [m for *_, m in rows]

    pairs, holds, ratios = claim_one(False)
    assert (pairs, holds) == (58, 15) and max(ratios) <= 1.123
    pairs, holds, ratios = claim_one(True)
    assert (pairs, holds) == (60, 12) and min(ratios) >= 0.638 and max(ratios) <= 1.610


SEED_AT_FLYING_SCALE = {
    "walk": (3, 0.176, 85.9),
    "run": (3, 0.245, 85.9),
    "trot": (1, 0.953, 72.7),
    "transverse_gallop": (4, 0.122, 87.3),
    "rotary_gallop": (4, 0.041, 89.4),
}


@pytest.mark.parametrize("name", sorted(SEED_AT_FLYING_SCALE))
def test_the_seed_gaits_capacity_and_margin_at_their_flying_scale(name: str) -> None:
    n, capacity, margin = SEED_AT_FLYING_SCALE[name]
    gait = load_gait(name)
    assert flying_scale(gait) == n
    scaled = gait.with_scale(n)
    lateral = lateral_capacity(scaled.cycle(1000).tilt_rad)
    assert lateral.mean_n == pytest.approx(capacity, abs=5e-4)
    assert lateral.net_n < (1e-12 if name in ("run", "trot") else 0.0135)  # docs/gaits.md: the steady push
    assert analyze_gait(scaled).margin_deg == pytest.approx(margin, abs=0.05)


@pytest.mark.parametrize(
    "angles, flies", [("-27.405,17.273,40.79,-1.743", True), ("-31.32,19.74,46.617,-1.992", False)]
)
def test_the_steady_push_limit_is_where_flight_ends(angles: str, flies: bool) -> None:
    """docs/gaits.md: a constant tilt pushing 5.3 m/s² flies the circle, one pushing 6.7 m/s² diverges; the design's
    limit (6 m/s², the position loop's acceleration limit) lies between."""
    from sitl.closed_loop import fly

    gait = load_gait(f"fixed:{angles}")
    push_m_s2 = lateral_capacity(gait.cycle(4).tilt_rad).net_n / 0.429
    assert push_m_s2 == pytest.approx(5.3 if flies else 6.7, abs=0.05)
    for decoupler, sup_within_m in (("modified", 0.2), ("conventional", 2.0)):
        sup = fly(
            gait, "circle", FlightConfig(choice=ControlChoice(law="exact", decoupler=decoupler), duration_s=60.0)
        ).metrics.sup_error_m
        assert (sup < sup_within_m) if flies else not (sup < 10.0)


@pytest.mark.long
def test_with_a_bias_free_the_search_finds_a_constant_push_at_the_limit(tmp_path: Path) -> None:
    """docs/gaits.md "What a bias buys": from the untilted quadrotor, `--bias` finds a constant tilt that pushes
    2.49 N at a margin of 90°, held by the steady-push limit."""
    from sitl.offline.gaits_cli import main

    out = tmp_path / "fixed_best.toml"
    assert (
        main(
            [
                "design",
                "--from",
                "fixed:0,0,0,0",
                "--constraint",
                "margin_deg>=80",
                "--seed",
                "1",
                "--bias",
                "--flight-tolerance",
                "0.2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    gait = load_gait(str(out))
    capacity = lateral_capacity(gait.cycle(1000).tilt_rad)
    assert capacity.mean_n == pytest.approx(2.3430, abs=5e-4) and capacity.net_n == pytest.approx(capacity.mean_n)
    assert 0.9 * holdable_push_n() < capacity.net_n <= holdable_push_n()  # held by the push and the rotor headroom
    assert analyze_gait(gait).margin_deg == pytest.approx(89.95, abs=0.05)
    provenance = tomllib.loads(out.read_text())["provenance"]
    assert provenance["flight_sup_error_m"] == pytest.approx(0.160, abs=5e-4)  # beyond the default 0.05 m


@pytest.mark.long
def test_with_the_steady_push_capped_a_bias_buys_little(tmp_path: Path) -> None:
    """docs/gaits.md: from the walk, `--bias --constraint 'lateral_net_n<=0.05'` gives 0.636 N, 3 % above the
    bias-free design's 0.615 N (the same command without --bias)."""
    from sitl.offline.gaits_cli import main

    out = tmp_path / "capped.toml"
    assert (
        main(
            [
                "design",
                "--from",
                "walk",
                "--constraint",
                "margin_deg>=80",
                "--constraint",
                "lateral_net_n<=0.05",
                "--seed",
                "1",
                "--bias",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    capacity = lateral_capacity(load_gait(str(out)).cycle(1000).tilt_rad)
    assert capacity.mean_n == pytest.approx(0.6362, abs=5e-4) and capacity.net_n <= 0.05
    free = tmp_path / "free.toml"
    assert main(["design", "--from", "walk", "--constraint", "margin_deg>=80", "--seed", "1", "--out", str(free)]) == 0
    free_capacity = lateral_capacity(load_gait(str(free)).cycle(1000).tilt_rad).mean_n
    assert free_capacity == pytest.approx(0.6150, abs=5e-4) and capacity.mean_n / free_capacity < 1.04


def _claim_one_realistic(report, kind: str) -> tuple[int, int, float, float]:
    def of_kind(group: str) -> bool:
        gait = group.split(" ")[0]
        return {
            "seed": not gait.startswith("designed"),
            "bias": gait.endswith("_bias"),
            "designed": gait.startswith("designed") and not gait.endswith("_bias"),
        }[kind]

    rows = [(n, h, m) for g, n, h, m in report.claims[0].breakdown if g.endswith("realistic/truth") and of_kind(g)]
    ratios = [m for *_, m in rows]
    return sum(n for n, _, _ in rows), sum(h for _, h, _ in rows), min(ratios), max(ratios)


def test_the_designed_gaits_verdicts_under_the_causal_feedforward() -> None:
    """docs/reproduction.md: the same grid with our other feed-forward choice."""
    causal = CAMPAIGN.with_name("designed-vs-seed-causal")
    spec = load_spec(DOCS / "results" / "campaigns" / "specs" / "designed-vs-seed-causal.toml")
    assert read_manifest(causal)["spec_hash"] == spec.spec_hash
    report, _ = build_report(causal)
    pairs, holds, _, high = _claim_one_realistic(report, "designed")
    assert (pairs, holds) == (58, 15) and high <= 1.133
    assert _claim_one_realistic(report, "bias")[:2] == (60, 12)
    assert _claim_one_realistic(report, "seed")[:2] == (55, 42)
    median = {(g, w, d): m for g, w, d, _, m in report.medians}
    designed = [
        m
        for (g, w, d), m in median.items()
        if g.startswith("designed") and not g.endswith("_bias") and w == "ideal" and d == "modified"
    ]
    biased = [m for (g, w, d), m in median.items() if g.endswith("_bias") and w == "ideal" and d == "modified"]
    assert min(designed) >= 0.0294 and max(designed) <= 0.0374
    assert min(biased) >= 0.0097 and max(biased) <= 0.0191
