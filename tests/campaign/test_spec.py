"""Campaign specs: the shipped examples, the draws (common random numbers, Latin hypercube), refusals naming the key."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sitl.offline.campaign.spec import (
    VARIABLES,
    SpecError,
    example_names,
    example_text,
    load_spec,
    spec_from_text,
)

SMALL = example_text("small")


def test_the_shipped_examples_parse() -> None:
    assert example_names() == ["seed-claims-realistic", "small"]
    small = spec_from_text(SMALL, "small")
    assert small.flights_total == 32 and len(small.plan()) == 32
    claims = spec_from_text(example_text("seed-claims-realistic"), "seed-claims-realistic")
    assert len(claims.cells()) == 120 and claims.draws >= 20  # the floor
    assert {c.scale for c in claims.cells() if c.gait == "walk"} == {3}
    with pytest.raises(SpecError, match="unknown example 'big'"):
        example_text("big")


def test_every_cell_flies_the_same_draws() -> None:
    plan = spec_from_text(SMALL, "small").plan()
    by_draw: dict[int, set] = {}
    for flight in plan:
        by_draw.setdefault(flight.draw.index, set()).add(flight.draw)
    assert len(by_draw) == 4 and all(len(draws) == 1 for draws in by_draw.values())
    assert len({f.flight_id for f in plan}) == len(plan)


def test_latin_hypercube_puts_one_draw_in_each_stratum() -> None:
    text = SMALL.replace("draws = 4", "draws = 50")
    draws = spec_from_text(text, "s").draw_samples()
    for name, low, high in (("wind_speed_m_s", 0.0, 5.0), ("wind_direction_deg", 0.0, 360.0)):
        strata = sorted(int((getattr(d, name) - low) / (high - low) * 50) for d in draws)
        assert strata == list(range(50))
    monte_carlo = spec_from_text(text.replace('sampler = "lhs"', 'sampler = "monte_carlo"'), "s").draw_samples()
    strata = {int(d.wind_speed_m_s / 5.0 * 50) for d in monte_carlo}
    assert len(strata) < 50  # plain Monte Carlo leaves strata empty (≈ 64 % filled for n = 50)


def test_draws_are_reproducible_and_follow_the_seed_not_the_file_order() -> None:
    first = spec_from_text(SMALL, "s").draw_samples()
    assert first == spec_from_text(SMALL, "s").draw_samples()
    head, _, tail = SMALL.partition("[random.wind_speed_m_s]")
    block, _, rest = tail.partition("[random.wind_direction_deg]")
    reordered = head + "[random.wind_direction_deg]" + rest + "\n[random.wind_speed_m_s]" + block
    assert spec_from_text(reordered, "s").draw_samples() == first
    other = spec_from_text(SMALL.replace("seed = 7", "seed = 8"), "s").draw_samples()
    assert other[0].wind_speed_m_s != first[0].wind_speed_m_s and other[0].sensor_seed != first[0].sensor_seed


def test_a_draw_changes_the_world_and_the_gait_phase() -> None:
    spec = spec_from_text(SMALL, "s")
    flight = spec.plan()[0]
    world = flight.draw.world(flight.world)
    assert world.wind.speed_m_s == flight.draw.wind_speed_m_s
    assert world.wind.seed == flight.draw.turbulence_seed
    assert world.mismatch.mass == flight.draw.mismatch_mass
    assert world.mismatch.inertia == flight.world.mismatch.inertia  # not drawn: the profile's value stands
    assert world.servo == flight.world.servo


def test_the_hash_follows_the_content_of_a_world_file(tmp_path: Path) -> None:
    world = tmp_path / "breezy.toml"
    drag = "[aero]\nrotor_drag_coefficient = 1e-4\n"
    world.write_text(drag + "[wind]\nspeed_m_s = 2.0\n")
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SMALL.replace('world = "realistic"', 'world = "breezy.toml"'))
    first = load_spec(spec_path).spec_hash
    world.write_text(drag + "[wind]\nspeed_m_s = 3.0\n")
    assert load_spec(spec_path).spec_hash != first


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t + "\n[extra]\n", "unknown key 'extra'"),
        (lambda t: t.replace("draws = 4", "draws = 0"), r"\[campaign\]: draws must be an integer in \[1, 100000\]"),
        (lambda t: t.replace("draws = 4\n", ""), r"\[campaign\]: draws is required"),
        (lambda t: t.replace("duration_s = 20.0", "duration_s = nan"), "duration_s must be a finite number"),
        (lambda t: t.replace('sampler = "lhs"', 'sampler = "sobol"'), "sampler must be one of lhs, monte_carlo"),
        (lambda t: t.replace('"rms_error_m"', '"rmse"'), "metrics: unknown metric 'rmse'"),
        (lambda t: t.replace("[factors]", "[factors]\ngaits = ['walk']"), r"\[factors\]: unknown key 'gaits'"),
        (
            lambda t: t.replace('"conventional", "modified"', '"conventional", "fancy"'),
            r"\[factors\]: decoupler: unknown value 'fancy'",
        ),
        (
            lambda t: t.replace('gait = ["walk", "run"]', 'gait = ["walk", "moonwalk"]'),
            r"\[factors\]: gait: .*moonwalk",
        ),
        (lambda t: t.replace('world = "realistic"', 'world = "mars"'), r"\[factors\]: world: unknown world 'mars'"),
        (lambda t: t.replace("period_s = [1.0, 2.0]", "period_s = [1.0, 1.0]"), "period_s lists a value twice"),
        (lambda t: t.replace("period_s = [1.0, 2.0]", "period_s = [-1.0]"), r"period_s must be in \[0.05, 600\]"),
        (
            lambda t: t.replace("[random.start_phase]", "[random.gait_phase]"),
            r"\[random\]: unknown variable 'gait_phase'",
        ),
        (
            lambda t: t.replace('distribution = "uniform"\nlow = 0.0\nhigh = 5.0', 'distribution = "seed"'),
            r"\[random.wind_speed_m_s\]: distribution must be uniform or normal",
        ),
        (lambda t: t.replace("low = 0.0\nhigh = 5.0", "low = 5.0\nhigh = 0.0"), "low must not exceed high"),
        (
            lambda t: t.replace("high = 5.0", "high = 500.0"),
            r"\[random.wind_speed_m_s\]: draws must stay in \[0, 100\]",
        ),
        (lambda t: t.replace("std = 0.03", "std = 0.3"), r"\[random.mismatch_mass\]: draws must stay .* within 6 std"),
        (lambda t: t.replace("std = 0.03", "sigma = 0.03"), r"\[random.mismatch_mass\]: unknown key 'sigma'"),
        (lambda t: t.replace("[campaign]", "[campaign"), "not valid TOML"),
    ],
)
def test_bad_specs_are_refused_naming_the_key(edit, message: str) -> None:
    with pytest.raises(SpecError, match=message):
        spec_from_text(edit(SMALL), "spec.toml")


def test_every_variable_has_a_range_or_is_a_seed() -> None:
    for name, variable in VARIABLES.items():
        assert variable.is_seed or (math.isfinite(variable.low) and math.isfinite(variable.high)), name
    assert np.all([v.low < v.high for v in VARIABLES.values() if not v.is_seed])


def test_a_wind_drawn_in_a_world_without_drag_is_refused_at_load() -> None:
    """A drawn wind in the ideal world (no drag) would push nothing: the spec is refused, naming the world."""
    text = SMALL.replace('world = "realistic"', 'world = "ideal"')
    with pytest.raises(SpecError, match=r"world 'ideal' has no drag .* a drawn wind would push nothing"):
        spec_from_text(text, "s")


def test_in_a_world_that_ties_turbulence_to_the_wind_a_drawn_wind_draws_the_turbulence(tmp_path: Path) -> None:
    """A "from_wind" world: each draw's wind speed sets its turbulence by the low-altitude rule (σ_w = 0.1 W₂₀);
    drawing the turbulence apart as well is refused."""
    world = tmp_path / "tied.toml"
    world.write_text('[aero]\nrotor_drag_coefficient = 1e-4\n[wind]\nturbulence = "from_wind"\nheight_m = 10.0\n')
    text = SMALL.replace('world = "realistic"', 'world = "tied.toml"')
    (tmp_path / "spec.toml").write_text(text)
    spec = load_spec(tmp_path / "spec.toml")
    speeds, sigmas = [], []
    for flight in spec.plan()[: spec.draws]:
        drawn = flight.draw.world(flight.world).wind
        speeds.append(drawn.speed_m_s)
        sigmas.append(drawn.turbulence_sigma_w_m_s())
    w20 = np.array(speeds) * math.log(6.096 / 0.03) / math.log(10.0 / 0.03)
    np.testing.assert_allclose(sigmas, 0.1 * w20, rtol=1e-12)
    assert len(set(speeds)) == len(speeds) > 1
    both = text + '\n[random.turbulence_sigma_m_s]\ndistribution = "uniform"\nlow = 0.0\nhigh = 1.0\n'
    (tmp_path / "both.toml").write_text(both)
    with pytest.raises(SpecError, match=r"ties its turbulence to the mean wind"):
        load_spec(tmp_path / "both.toml")
