"""The designed gaits and their campaign (docs/reproduction.md "Designed gaits against the scaled seed gaits"):
the files come from their command, the seed gaits' rows are the paper grids' flights, and the reported numbers."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from autopilot.gaits import load_gait
from autopilot.singularity import analyze_gait, flying_scale
from autopilot.tradeoff import lateral_capacity
from sitl.offline.campaign.report import build_report
from sitl.offline.campaign.spec import load_spec
from sitl.offline.campaign.store import read_manifest, read_rows

DOCS = Path(__file__).resolve().parents[2] / "docs"
DESIGNED = DOCS / "results" / "designed"
CAMPAIGN = DOCS / "results" / "campaigns" / "designed-vs-seed"
CAPACITY_N = {"walk": 0.619, "run": 0.612, "trot": 0.598, "transverse_gallop": 0.6805, "rotary_gallop": 0.657}


@pytest.mark.parametrize("base", sorted(CAPACITY_N))
def test_each_designed_gait_keeps_its_constraints_and_reported_capacity(base: str) -> None:
    path = DESIGNED / f"designed_{base}.toml"
    gait = load_gait(str(path))
    provenance = tomllib.loads(path.read_text())["provenance"]
    assert provenance["designed_from"] == base and provenance["seed"] == 1
    analysis = analyze_gait(gait)
    assert not analysis.singular_at_level and analysis.hover_feasible and analysis.margin_deg >= 80.0
    assert flying_scale(gait) == 1
    assert lateral_capacity(gait.cycle(1000).tilt_rad).mean_n == pytest.approx(CAPACITY_N[base], abs=5e-4)


def test_the_seed_gaits_rows_are_the_paper_grids_flights() -> None:
    spec = load_spec(DOCS / "results" / "campaigns" / "specs" / "designed-vs-seed.toml")
    assert read_manifest(CAMPAIGN)["spec_hash"] == spec.spec_hash  # the designed files are the ones flown
    rows = read_rows(CAMPAIGN).to_pylist()
    assert len(rows) == 480 and {r["status"] for r in rows} == {"ok"}
    for world, grid in (("ideal", "paper_grid.json"), ("realistic", "world/grid_realistic_preview.json")):
        cases = json.loads((DOCS / "results" / grid).read_text())["cases"]
        paper = {(c["gait"], c["period_s"], c["decoupler"], c["law"], c["reference"]): c["sup_error_m"] for c in cases}
        mine = [r for r in rows if r["world"] == world and not r["gait"].endswith(".toml")]
        assert len(mine) == 120
        assert all(r["sup_error_m"] == paper[(r["gait"], r["period_s"], r["decoupler"], r["law"], r["reference"])]
                   for r in mine)


def test_the_reported_medians_and_claim_one() -> None:
    report, _ = build_report(CAMPAIGN)
    median = {(g, w, d): m for g, w, d, _, m in report.medians}
    assert median[("walk", "ideal", "modified")] == pytest.approx(0.00434, abs=5e-6)
    assert median[("designed_walk", "ideal", "modified")] == pytest.approx(0.0107, abs=5e-5)
    assert median[("designed_trot", "ideal", "modified")] == pytest.approx(0.00465, abs=5e-6)
    assert median[("trot", "ideal", "modified")] == pytest.approx(0.0141, abs=5e-5)
    designed = [(g, n, h, m) for g, n, h, m in report.claims[0].breakdown if g.startswith("designed")
                and g.endswith("realistic/truth")]
    assert sum(n for _, n, _, _ in designed) == sum(h for _, _, h, _ in designed) == 60
    assert 0.87 <= min(m for *_, m in designed) and max(m for *_, m in designed) <= 0.985


SEED_AT_FLYING_SCALE = {"walk": (3, 0.176, 85.9), "run": (3, 0.245, 85.9), "trot": (1, 0.953, 72.7),
                        "transverse_gallop": (4, 0.122, 87.3), "rotary_gallop": (4, 0.041, 89.4)}


@pytest.mark.parametrize("name", sorted(SEED_AT_FLYING_SCALE))
def test_the_seed_gaits_capacity_and_margin_at_their_flying_scale(name: str) -> None:
    n, capacity, margin = SEED_AT_FLYING_SCALE[name]
    gait = load_gait(name)
    assert flying_scale(gait) == n
    scaled = gait.with_scale(n)
    assert lateral_capacity(scaled.cycle(1000).tilt_rad).mean_n == pytest.approx(capacity, abs=5e-4)
    assert analyze_gait(scaled).margin_deg == pytest.approx(margin, abs=0.05)
