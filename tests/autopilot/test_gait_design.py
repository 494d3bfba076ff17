"""Designed gaits: every constraint holds by the analysis functions (not the optimiser's word), and a seed
reproduces the file."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from autopilot.gait_design import DesignSpec, holdable_push_n, score_shape, violations
from autopilot.gaits import load_gait
from autopilot.singularity import analyze_gait
from autopilot.tradeoff import lateral_capacity
from sitl.offline.gaits_cli import main
from sitl.world import load_world


def _design(out: Path, *extra: str) -> int:
    return main(
        ["design", "--from", "walk", "--constraint", "margin_deg>=82", "--maxiter", "8", "--out", str(out), *extra]
    )


def test_a_designed_gait_meets_every_constraint_it_was_designed_under(tmp_path: Path) -> None:
    out = tmp_path / "designed.toml"
    assert _design(out, "--seed", "3") == 0
    gait = load_gait(str(out))  # what every tool reads: --gait PATH.toml
    analysis = analyze_gait(gait, samples=2000, resolution_deg=0.1)  # finer than the design's own check
    assert not analysis.singular_at_level and analysis.hover_feasible and analysis.margin_deg >= 82.0
    servo = load_world("realistic").servo
    cycle = gait.cycle(4000)
    assert np.max(np.abs(cycle.tilt_rad)) <= min(abs(servo.min_rad), servo.max_rad)
    assert np.max(np.abs(cycle.tilt_rate_rad_s)) <= servo.rate_limit_rad_s
    capacity = lateral_capacity(gait.cycle(1000).tilt_rad).mean_n
    provenance = tomllib.loads(out.read_text())["provenance"]
    assert provenance["seed"] == 3 and "margin_deg >= 82" in provenance["constraints"]
    assert capacity == pytest.approx(provenance["score_lateral_capacity_n"], rel=1e-12)
    scaled_walk = lateral_capacity(load_gait("walk").with_scale(3).cycle(1000).tilt_rad).mean_n
    assert capacity > scaled_walk  # the search starts from the walk at its flying scale and keeps the best


@pytest.mark.long
def test_the_same_seed_gives_the_same_file(tmp_path: Path) -> None:
    for name, seed in (("a", "5"), ("b", "5"), ("c", "6")):
        assert _design(tmp_path / f"{name}.toml", "--seed", seed) == 0
    assert (tmp_path / "a.toml").read_text().replace('name = "a"', "") == (tmp_path / "b.toml").read_text().replace(
        'name = "b"', ""
    )
    assert (tmp_path / "a.toml").read_text().split("[rotors.1]")[1] != (tmp_path / "c.toml").read_text().split(
        "[rotors.1]"
    )[1]


def test_bad_design_requests_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["design", "--constraint", "lift>=3", "--out", str(tmp_path / "x.toml")])
    assert "expected NAME>=VALUE or NAME<=VALUE" in capsys.readouterr().err
    assert main(["design", "--out", str(tmp_path / "x.txt"), "--maxiter", "1"]) == 2
    assert "must name a .toml gait file" in capsys.readouterr().err
    assert (
        main(["design", "--constraint", "margin_deg>=89.99", "--maxiter", "2", "--out", str(tmp_path / "y.toml")]) == 2
    )
    assert "no feasible design" in capsys.readouterr().err and not (tmp_path / "y.toml").exists()


def test_the_waveform_can_be_chosen_too(tmp_path: Path) -> None:
    out = tmp_path / "any_waveform.toml"
    assert _design(out, "--seed", "2", "--waveform", "all", "--maxiter", "4") == 0
    provenance = tomllib.loads(out.read_text())["provenance"]
    assert provenance["waveforms_searched"] == ["retract_linear", "cosine", "sine"]
    gait = load_gait(str(out))
    assert len({r.waveform for r in gait.rotors}) == 1
    analysis = analyze_gait(gait)
    assert not analysis.singular_at_level and analysis.hover_feasible and analysis.margin_deg >= 82.0
    assert main(["design", "--waveform", "square", "--maxiter", "1", "--out", str(tmp_path / "z.toml")]) == 2


def test_a_bias_can_be_designed_and_every_constraint_still_holds(tmp_path: Path) -> None:
    out = tmp_path / "biased.toml"
    assert _design(out, "--seed", "4", "--bias", "--constraint", "lateral_net_n<=0.3") == 0
    gait = load_gait(str(out))
    assert any(abs(r.bias_deg) > 0.5 for r in gait.rotors)
    assert tomllib.loads(out.read_text())["provenance"]["bias_varied"] is True
    analysis = analyze_gait(gait, samples=2000, resolution_deg=0.1)
    assert not analysis.singular_at_level and analysis.hover_feasible and analysis.margin_deg >= 82.0
    servo = load_world("realistic").servo
    cycle = gait.cycle(4000)
    assert np.max(np.abs(cycle.tilt_rad)) <= min(abs(servo.min_rad), servo.max_rad)  # bias included
    capacity = lateral_capacity(cycle.tilt_rad)
    assert capacity.net_n <= 0.3 and all(r.amplitude_deg + abs(r.bias_deg) < 90.0 for r in gait.rotors)


def test_a_steady_push_beyond_what_the_position_loop_holds_is_refused() -> None:
    assert holdable_push_n() == pytest.approx(0.429 * 6.0)  # m · a_max; g·tan(0.6 rad) = 6.7 m/s² is not the bound
    spec = DesignSpec()
    # fixed tilts that push 2.9 N (6.7 m/s²; this one diverges in flight) and 2.3 N (5.3 m/s²; flies)
    beyond = score_shape(load_gait("fixed:-31.32,19.74,46.617,-1.992"))
    within = score_shape(load_gait("fixed:-27.405,17.273,40.79,-1.743"))
    assert beyond.lateral_net_n > holdable_push_n() > within.lateral_net_n
    assert any("steady push" in v for v in violations(beyond, spec))
    assert not violations(within, spec)
    ceiling = DesignSpec(limits=(("lateral_net_n", "<=", 1.0),))
    assert violations(within, ceiling) == [f"lateral_net_n {within.lateral_net_n:.4g} above 1"]


def test_an_asymmetric_servo_travel_bounds_each_side() -> None:
    from autopilot.gait_design import design_gait

    spec = DesignSpec(
        limits=(("margin_deg", ">=", 80.0),), servo_min_rad=-0.15, servo_max_rad=0.9, vary_bias=True, seed=2, maxiter=6
    )
    gait = design_gait(load_gait("walk"), spec, "asymmetric").gait
    tilt = gait.cycle(4000).tilt_rad
    assert tilt.min() >= -0.15 and tilt.max() <= 0.9
    assert any(r.bias_deg > 0.0 for r in gait.rotors)  # the bias uses the room on the + side
    assert "-0.1500 … 0.9000 rad" in violations(score_shape(load_gait("fixed:-20,0,0,0")), spec)[0]


def test_the_default_design_is_flown_before_it_is_written_and_flies_the_circle(tmp_path: Path) -> None:
    """`design --from walk` without a constraint: the first design (capacity-maximal, a small margin) does not fly the
    circle, so the margin floor is raised until one does; the written gait's trim keeps its rotor speeds inside the
    limits with headroom, and flown again it gives the sup error its provenance records, with no rotor at a limit."""
    from autopilot.vehicle_parameters import SEED
    from sitl.offline.design_flight import FLIGHT_TOLERANCE_M, check_flight

    out = tmp_path / "flies.toml"
    assert main(["design", "--from", "walk", "--seed", "1", "--maxiter", "8", "--out", str(out)]) == 0
    provenance = tomllib.loads(out.read_text())["provenance"]
    assert provenance["designs_flown"] >= 2 and any("(to fly)" in c for c in provenance["constraints"])
    assert provenance["flight_saturated_ticks"] == 0 and provenance["flight_sup_error_m"] <= FLIGHT_TOLERANCE_M
    gait = load_gait(str(out))
    again = check_flight(gait)
    assert again.sup_error_m == provenance["flight_sup_error_m"] and again.saturated_ticks == 0
    score = score_shape(gait)
    headroom = 0.25 * SEED.hover_rotor_speed_rad_s()
    assert SEED.rotor_speed_min_rad_s + headroom <= score.lowest_trim_speed_rad_s
    assert score.highest_trim_speed_rad_s <= SEED.rotor_speed_max_rad_s - headroom


def test_a_trim_near_a_rotor_speed_limit_is_a_violation() -> None:
    """The capacity-maximal walk of issue 28 (a 2.4 N design at a 43° margin kept a rotor at a limit on 15 % of the
    ticks): a shape whose trim needs a rotor speed within the headroom of a limit is refused by name."""
    fair = score_shape(load_gait("fixed:-20,0,20,0"))
    assert not any("trim rotor speeds" in b for b in violations(fair, DesignSpec()))
    tight = DesignSpec(rotor_headroom=1.0)  # the limits less a whole hover speed: 391 … 439 rad/s
    broken = violations(fair, tight)
    assert any("trim rotor speeds" in b and "outside 391 … 439 rad/s" in b for b in broken), broken
