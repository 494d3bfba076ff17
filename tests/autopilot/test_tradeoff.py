"""The scaling trade-off: lateral-force capacity at the hover trim against the singularity margin (docs/gaits.md)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.airframe import trim
from autopilot.gaits import catalog_names, load_gait
from autopilot.tradeoff import DEFAULT_SCALES, lateral_capacity, pareto_front, tradeoff
from autopilot.vehicle_parameters import SEED
from sitl.offline.gaits_cli import main

CATALOG = catalog_names()


def test_the_untilted_quadrotor_has_no_lateral_capacity() -> None:
    for point in tradeoff(load_gait("fixed:0,0,0,0"), DEFAULT_SCALES, samples=50):
        assert point.hover_feasible and not point.singular_at_level
        assert point.lateral_capacity_n == point.lateral_peak_n == 0.0


def test_capacity_is_the_lateral_force_of_the_hover_trim() -> None:
    tilt = np.radians([[10.0, 10.0, -10.0, -10.0]])
    capacity = lateral_capacity(tilt, SEED)
    expected = float(np.hypot(*trim(tilt[0], SEED).lateral_force_n))
    assert capacity.mean_n == pytest.approx(expected, rel=1e-12) and capacity.worst_n == capacity.peak_n
    assert capacity.net_n == pytest.approx(expected, rel=1e-12)  # a constant tilt's push is all steady
    reversing = np.radians([[12.0, -5.0, 20.0, 3.0]])  # its trim needs a rotor to reverse: no capacity
    assert trim(reversing[0], SEED).reverses_rotor and np.isnan(lateral_capacity(reversing, SEED).mean_n)


@pytest.mark.parametrize("name", CATALOG)
def test_shrinking_a_gait_lowers_its_capacity_and_raises_its_margin(name: str) -> None:
    points = tradeoff(load_gait(name), DEFAULT_SCALES)
    margins = [p.margin_deg for p in points]
    assert all(a >= b for a, b in zip(margins, margins[1:]))  # s ↑: margin never grows
    flying = [p for p in points if p.hover_feasible and not p.singular_at_level]
    assert flying and flying[0].scale == DEFAULT_SCALES[0]
    capacities = [p.lateral_capacity_n for p in flying]
    assert all(a < b for a, b in zip(capacities, capacities[1:]))  # s ↑: capacity grows, strictly
    assert capacities[1] / capacities[0] == pytest.approx(2.0, rel=0.02)  # small tilts: F_lat ∝ s


def test_the_pareto_front_is_exactly_the_undominated_points() -> None:
    points = [p for name in CATALOG for p in tradeoff(load_gait(name), DEFAULT_SCALES, samples=200)]
    front = pareto_front(points)
    usable = [p for p in points if p.hover_feasible and not p.singular_at_level]

    def dominates(q, p) -> bool:
        return (
            q.margin_deg >= p.margin_deg
            and q.lateral_capacity_n >= p.lateral_capacity_n
            and (q.margin_deg > p.margin_deg or q.lateral_capacity_n > p.lateral_capacity_n)
        )

    assert front and all(not any(dominates(q, p) for q in usable) for p in front)
    assert all(any(dominates(q, p) for q in front) for p in usable if p not in front)
    assert {p.gait for p in front} >= {"trot"}  # the largest capacity with a hover trim


def test_the_tradeoff_command(capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    import json

    assert main(["tradeoff", "walk", "--scales", "0.1,0.33,1", "--json", "--plot", str(tmp_path / "t.png")]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["scale"] for r in rows] == [0.1, 0.33, 1.0]
    for key in ("scale", "margin_deg", "accepted_area_deg2", "hover_feasible", "lateral_capacity_n"):
        assert all(key in r for r in rows)
    assert rows[2]["lateral_capacity_n"] is None and not rows[2]["hover_feasible"]  # the unscaled walk: no trim
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"
    for bad in ("0", "1.5", "x", ""):
        with pytest.raises(SystemExit):
            main(["tradeoff", "walk", "--scales", bad])
        assert "scales in (0, 1]" in capsys.readouterr().err


def test_the_catalogs_front_as_docs_gaits_md_reports_it() -> None:
    from collections import Counter

    points = [p for name in CATALOG for p in tradeoff(load_gait(name), DEFAULT_SCALES)]
    front = pareto_front(points)
    assert len(front) == 43
    assert Counter(p.gait for p in front) == {
        "trot": 18,
        "run": 9,
        "rotary_gallop": 6,
        "bound": 5,
        "pace": 2,
        "transverse_gallop": 2,
        "walk": 1,
    }
    top = front[-1]
    assert top.gait == "trot" and top.scale == 1.0 and top.lateral_capacity_n == pytest.approx(0.953, abs=5e-4)


def test_the_steady_push_is_the_cycle_mean_force_and_a_bias_adds_to_it() -> None:
    trot = load_gait("trot")
    symmetric = lateral_capacity(trot.cycle(1000).tilt_rad)
    assert symmetric.net_n < 1e-12 < symmetric.mean_n  # the trot's push averages out over the cycle

    def biased(biases_deg: tuple[float, ...]):
        rotors = tuple(type(r)(**{**r.__dict__, "bias_deg": b}) for r, b in zip(trot.rotors, biases_deg))
        return lateral_capacity(type(trot)(**{**trot.__dict__, "rotors": rotors}).cycle(1000).tilt_rad)

    pushing = biased((8.0, 0.0, -8.0, 0.0))  # opposite rotors tilted opposite ways about their arms: one push
    assert 0.29 < pushing.net_n < 0.30 and pushing.net_n < pushing.mean_n
    assert biased((8.0, 0.0, 8.0, 0.0)).net_n < 1e-12  # the same way: their pushes cancel (a yaw torque)
