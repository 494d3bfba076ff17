"""Gaits as data: the catalog's waveforms, their derivatives, and the gait-file format."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from autopilot.gaits import WAVEFORMS, GaitError, catalog_names, load_gait, parse_gait
from autopilot.tilt import TiltSchedule

CATALOG = catalog_names()

WALK_TEXT = """
name = "my_walk"
period_s = 2.0
[defaults]
duty_factor = 0.65
amplitude_deg = 20.0
waveform = "cosine"
[rotors.1]
leg = "LF"
touchdown_phase = 0.24
sign = 1
[rotors.2]
leg = "LH"
touchdown_phase = 0.0
sign = 1
[rotors.3]
leg = "RH"
touchdown_phase = 0.45
sign = -1
[rotors.4]
leg = "RF"
touchdown_phase = 0.62
sign = -1
"""


def _all_variants():
    for name in CATALOG:
        for waveform in WAVEFORMS:
            if waveform == "constant":
                continue
            text = load_gait(name)
            rotors = tuple(r.__class__(**{**r.__dict__, "waveform": waveform}) for r in text.rotors)
            yield name, waveform, text.__class__(**{**text.__dict__, "rotors": rotors})


def test_catalog_has_the_papers_gaits() -> None:
    assert {"trot", "walk", "run", "transverse_gallop", "rotary_gallop"} <= set(CATALOG)
    assert {"pace", "bound"} <= set(CATALOG)


@pytest.mark.parametrize(
    "name, waveform, gait", list(_all_variants()), ids=lambda v: str(v) if isinstance(v, str) else ""
)
def test_rate_and_acceleration_match_finite_differences(name: str, waveform: str, gait) -> None:
    gait = gait.with_period(1.7)
    times = np.linspace(0.01313, 3.38717, 997)  # no sample within h of a touchdown or lift-off
    h = 1e-6
    now, plus, minus = gait.series(times), gait.series(times + h), gait.series(times - h)
    rate_fd = (plus.tilt_rad - minus.tilt_rad) / (2 * h)
    scale = np.max(np.abs(now.tilt_rate_rad_s))
    np.testing.assert_allclose(now.tilt_rate_rad_s, rate_fd, atol=1e-6 * scale)
    # α̈ where the waveform is smooth: away from touchdown and lift-off (where it may jump).
    accel_fd = (plus.tilt_rate_rad_s - minus.tilt_rate_rad_s) / (2 * h)
    smooth = np.abs(accel_fd - now.tilt_accel_rad_s2) < 1e-3 * max(1.0, np.max(np.abs(now.tilt_accel_rad_s2)))
    assert np.mean(smooth) > 0.98


@pytest.mark.parametrize("name", CATALOG)
@pytest.mark.parametrize("period", [1.0, 2.0, 3.0])
def test_periodic_and_continuous(name: str, period: float) -> None:
    gait = load_gait(name).with_period(period)
    times = np.linspace(0.0, period, 20001)
    cycle = gait.series(times)
    later = gait.series(times + 3 * period)
    np.testing.assert_allclose(cycle.tilt_rad, later.tilt_rad, atol=1e-12)
    np.testing.assert_allclose(cycle.tilt_rate_rad_s, later.tilt_rate_rad_s, atol=1e-9)
    np.testing.assert_allclose(cycle.tilt_rad[0], cycle.tilt_rad[-1], atol=1e-12)  # closes on itself
    dt = times[1] - times[0]
    # α is continuous (steps bounded by max|α̇|·dt) and α̇ is continuous (steps bounded by max|α̈|·dt).
    max_rate = np.max(np.abs(cycle.tilt_rate_rad_s))
    max_accel = np.max(np.abs(cycle.tilt_accel_rad_s2))
    assert np.max(np.abs(np.diff(cycle.tilt_rad, axis=0))) <= 1.001 * max_rate * dt
    assert np.max(np.abs(np.diff(cycle.tilt_rate_rad_s, axis=0))) <= 1.001 * max_accel * dt


@pytest.mark.parametrize("name", CATALOG)
def test_amplitude_is_the_peak_tilt_and_scaling_divides_it(name: str) -> None:
    gait = load_gait(name)
    for n in (1, 2, 3):
        peak = np.max(np.abs(gait.with_scale(n).cycle(20000).tilt_rad), axis=0)
        expected = np.radians([r.amplitude_deg for r in gait.rotors]) / n
        np.testing.assert_allclose(peak, expected, rtol=1e-4)


@pytest.mark.parametrize("name", CATALOG)
def test_start_phase_shifts_the_cycle(name: str) -> None:
    gait = load_gait(name).with_period(2.0)
    times = np.linspace(0.0, 4.0, 37)
    for phase in (0.0, 0.25, 0.7):
        shifted = gait.with_start_phase(phase)
        np.testing.assert_allclose(
            shifted.series(times).tilt_rad, gait.series(times + phase * 2.0).tilt_rad, atol=1e-12
        )
        assert all(0.0 <= r.touchdown_phase < 1.0 for r in shifted.rotors)
    for bad in (1.0, -0.1, float("nan"), True):
        with pytest.raises(GaitError, match="start phase"):
            gait.with_start_phase(bad)


def test_touchdown_is_full_protraction() -> None:
    gait = load_gait("walk").with_period(2.0)
    for i, rotor in enumerate(gait.rotors):
        sample = gait.sample(rotor.touchdown_phase * gait.period_s)
        if rotor.waveform == "cosine":
            assert sample.tilt_rad[i] == pytest.approx(rotor.sign * math.radians(rotor.amplitude_deg))
        # retract_linear: at touchdown x = +1 (peak slightly beyond, from the swing's overshoot)
        assert np.sign(sample.tilt_rad[i]) == rotor.sign


def test_trot_couples_the_diagonal_rotor_pairs() -> None:
    series = load_gait("trot").cycle(500)
    np.testing.assert_allclose(series.tilt_rad[:, 0], -series.tilt_rad[:, 2], atol=1e-12)  # LF with RH
    np.testing.assert_allclose(series.tilt_rad[:, 1], -series.tilt_rad[:, 3], atol=1e-12)  # LH with RF


def test_fixed_spec() -> None:
    gait = load_gait("fixed:10,-5,0,2.5")
    sample = gait.sample(123.4)
    np.testing.assert_allclose(sample.tilt_rad, np.radians([10.0, -5.0, 0.0, 2.5]))
    assert np.all(sample.tilt_rate_rad_s == 0.0)
    np.testing.assert_allclose(gait.with_scale(2).sample(0.0).tilt_rad, np.radians([5.0, -2.5, 0.0, 1.25]))
    assert np.all(load_gait("fixed:0,0,0,0").cycle(10).tilt_rad == 0.0)
    for bad in ("fixed:1,2,3", "fixed:a,b,c,d", "fixed:0,0,0,95", "fixed:nan,0,0,0"):
        with pytest.raises(GaitError, match="four angles in degrees"):
            load_gait(bad)


def test_a_gait_is_a_tilt_schedule() -> None:
    from autopilot.vehicle_parameters import SEED
    from sitl.physics import FREE_FLIGHT
    from sitl.plant import Plant, VehicleState

    gait = load_gait("walk").with_scale(3)
    assert isinstance(gait, TiltSchedule)
    vehicle = Plant(SEED, FREE_FLIGHT, VehicleState.hover(SEED))
    for _ in range(50):
        vehicle.step(np.zeros(4), gait)
    assert np.linalg.norm(vehicle.state.velocity_m_s) > 0.0  # the tilted thrust moved it


def test_user_gait_file(tmp_path: Path) -> None:
    path = tmp_path / "my_walk.toml"
    path.write_text(WALK_TEXT)
    gait = load_gait(str(path))
    assert gait.name == "my_walk" and gait.period_s == 2.0 and gait.rotors[2].sign == -1
    assert gait.rotors[0].waveform == "cosine" and gait.rotors[3].amplitude_deg == 20.0
    assert "my_walk" in catalog_names([tmp_path])
    assert load_gait("my_walk", [tmp_path]).rotors == gait.rotors


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t.replace('leg = "LH"', 'leg = "XX"'), r"rotors\.2\.leg must be one of LF, LH, RH, RF"),
        (lambda t: t.replace("touchdown_phase = 0.45", "touchdown_phase = 1.5"), r"rotors\.3\.touchdown_phase"),
        (lambda t: t.replace("duty_factor = 0.65", "duty_factor = 0"), r"rotors\.1\.duty_factor"),
        (lambda t: t.replace('waveform = "cosine"', 'waveform = "square"'), r"rotors\.1\.waveform must be one of"),
        (lambda t: t.replace("sign = -1", "sign = 2", 1), r"rotors\.3\.sign must be 1 or -1"),
        (lambda t: t.replace("amplitude_deg = 20.0", 'amplitude_deg = "big"'), r"rotors\.1\.amplitude_deg"),
        (
            lambda t: t.replace("sign = -1", "sign = -1\nbias_deg = 70.0", 1),
            r"rotors\.3\.bias_deg must be a number with amplitude_deg \+ \|bias_deg\| < 90, got 70\.0",
        ),
        (lambda t: t.replace("sign = -1", "sign = -1\nbias_deg = nan", 1), r"rotors\.3\.bias_deg"),
        (lambda t: t.replace("sign = -1", "sign = -1\nbias_deg = true", 1), r"rotors\.3\.bias_deg"),
        (lambda t: t.replace("period_s = 2.0", "period_s = -1"), r"period_s must be a finite number > 0"),
        (lambda t: t.replace("period_s = 2.0", "scale = 0"), r"scale must be an integer ≥ 1"),
        (lambda t: t.replace("[rotors.4]", "[rotors.5]"), r"rotors must have exactly the tables \[rotors\.1\]"),
        (lambda t: t.replace("sign = 1\n[rotors.2]", "sgn = 1\n[rotors.2]"), r"rotors\.1: unknown field 'sgn'"),
        (lambda t: t.replace("[defaults]\nduty_factor = 0.65\n", "[defaults]\n"), r"rotors\.1\.duty_factor is missing"),
        (lambda t: t + "\nperiod = 3\n", r"unknown field 'period'"),
        (lambda t: t.replace('name = "my_walk"', 'name = "my walk"'), r"name must be a non-empty string"),
        (lambda t: t.replace("[defaults]", "[defaults"), r"not valid TOML"),
    ],
)
def test_malformed_gait_files_are_rejected_naming_the_field(edit, message: str, tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text(edit(WALK_TEXT))
    with pytest.raises(GaitError, match=message) as error:
        load_gait(str(path))
    assert str(path) in str(error.value)


def test_unknown_gait_and_missing_file() -> None:
    with pytest.raises(GaitError, match=r"unknown gait 'gallop'; known: .*walk.*fixed:A1,A2,A3,A4"):
        load_gait("gallop")
    with pytest.raises(GaitError, match="cannot read gait file"):
        load_gait("/nonexistent/dir/x.toml")


def test_parse_gait_and_period_scale_checks() -> None:
    gait = parse_gait(WALK_TEXT, "inline")
    with pytest.raises(GaitError, match="period_s must be a finite number > 0"):
        gait.with_period(float("nan"))
    with pytest.raises(GaitError, match="scale must be an integer ≥ 1"):
        gait.with_scale(0)
    assert gait.with_scale(3).label == "my_walk T=2s n=3"


def test_a_bias_adds_a_constant_tilt_scaled_with_the_gait() -> None:
    plain = parse_gait(WALK_TEXT, "inline")
    biased = parse_gait(
        WALK_TEXT.replace("[defaults]", "[defaults]\nbias_deg = -12.5").replace(
            "sign = -1\n[rotors.4]", "sign = -1\nbias_deg = 30.0\n[rotors.4]"
        ),
        "inline",
    )
    assert [r.bias_deg for r in plain.rotors] == [0.0] * 4
    assert [r.bias_deg for r in biased.rotors] == [-12.5, -12.5, 30.0, -12.5]
    for n in (1, 3):
        a, b = plain.with_scale(n).cycle(200), biased.with_scale(n).cycle(200)
        shift = np.radians([-12.5, -12.5, 30.0, -12.5]) / n
        assert np.allclose(b.tilt_rad - a.tilt_rad, shift, atol=1e-15, rtol=0.0)
        assert np.array_equal(b.tilt_rate_rad_s, a.tilt_rate_rad_s)
        assert np.array_equal(b.tilt_accel_rad_s2, a.tilt_accel_rad_s2)
    with pytest.raises(GaitError, match=r"amplitude_deg must be in \[0, 60\)"):
        biased.with_amplitude(65.0)  # 65 + |30| would reach 90°
