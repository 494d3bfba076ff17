"""What a worker does with a batch: the paper's flight bit for bit when nothing is drawn, a failed row with the
reason for a flight that cannot fly (its batch flies on)."""

from __future__ import annotations

import dataclasses

import pytest

from sitl.offline.campaign.flights import STATUS_FAILED, STATUS_OK, fly_batch
from sitl.offline.campaign.spec import COUNTS, SpecError, spec_from_text
from sitl.offline.paper import Case, fly_case

PLAIN = """
[campaign]
duration_s = 6.0
draws = 1
[factors]
gait = "trot"
period_s = 2.0
decoupler = ["conventional", "modified"]
reference = "circle"
world = "realistic"
"""


def test_a_flight_without_draws_is_the_papers_case() -> None:
    spec = spec_from_text(PLAIN, "plain")
    rows = fly_batch(spec.plan(), spec.metrics, "test", spec.spec_hash)
    for row in rows:
        case = Case(
            gait="trot",
            scale=row["scale"],
            period_s=2.0,
            reference="circle",
            decoupler=row["decoupler"],
            law="exact",
            duration_s=6.0,
            world="realistic",
        )
        expected = fly_case(case)
        assert row["status"] == STATUS_OK and row["sup_error_m"] == expected.sup_error_m
        assert row["singular_events"] == expected.singular_events
        assert row["version"] == "test" and row["spec_hash"] == spec.spec_hash
        assert set(COUNTS) <= set(row) and row["ticks"] == 6000


def test_a_flight_that_cannot_fly_is_a_failed_row_and_the_batch_goes_on() -> None:
    spec = spec_from_text(PLAIN, "plain")
    good = spec.plan()[0]
    bad = dataclasses.replace(good, flight_id="bad", draw=dataclasses.replace(good.draw, wind_speed_m_s=-3.0))
    rows = fly_batch([bad, good], spec.metrics, "test", spec.spec_hash)
    assert [r["status"] for r in rows] == [STATUS_FAILED, STATUS_OK]
    assert "speed_m_s" in rows[0]["reason"] and "WorldError" in rows[0]["reason"]
    assert "sup_error_m" not in rows[0] and rows[0]["flight_id"] == "bad"


def test_the_start_phase_and_the_sensor_seed_reach_the_flight() -> None:
    text = PLAIN.replace('decoupler = ["conventional", "modified"]', 'decoupler = "modified"\nnav = "ekf"')
    spec = spec_from_text(text, "plain")
    flight = spec.plan()[0]
    base = fly_batch([flight], spec.metrics, "t", "h")[0]
    shifted = dataclasses.replace(flight, draw=dataclasses.replace(flight.draw, start_phase=0.5))
    reseeded = dataclasses.replace(flight, draw=dataclasses.replace(flight.draw, sensor_seed=99))
    assert fly_batch([shifted], spec.metrics, "t", "h")[0]["sup_error_m"] != base["sup_error_m"]
    again = fly_batch([reseeded], spec.metrics, "t", "h")[0]
    assert again["nav_position_rms_m"] != base["nav_position_rms_m"]
    assert again["sensor_seed"] == 99 and shifted.draw.values() == {"start_phase": 0.5}


def test_the_controller_and_disturbance_rejection_factors_reach_the_flight() -> None:
    """Each (controller, disturbance_rejection) cell flies the paper's case with the same factors, and the row says
    which; a spec that names the factors at their defaults hashes as one that does not (stored campaigns resume)."""
    text = PLAIN.replace('decoupler = ["conventional", "modified"]', 'decoupler = "modified"')
    crossed = text + 'controller = ["fl", "cascade"]\ndisturbance_rejection = ["off", "on"]\n'
    spec = spec_from_text(crossed, "crossed")
    rows = fly_batch(spec.plan(), spec.metrics, "test", spec.spec_hash)
    assert [(r["controller"], r["disturbance_rejection"]) for r in rows] == [  # the last factor varies fastest
        ("fl", "off"),
        ("cascade", "off"),
        ("fl", "on"),
        ("cascade", "on"),
    ]
    for row in rows:
        case = Case(
            gait="trot",
            scale=row["scale"],
            period_s=2.0,
            reference="circle",
            decoupler="modified",
            law="exact",
            duration_s=6.0,
            world="realistic",
            disturbance_rejection=row["disturbance_rejection"],
            controller=row["controller"],
        )
        assert row["status"] == STATUS_OK and row["sup_error_m"] == fly_case(case).sup_error_m
    assert len({r["sup_error_m"] for r in rows}) == 4
    defaults = text + 'controller = "fl"\ndisturbance_rejection = "off"\n'
    assert spec_from_text(defaults, "d").spec_hash == spec_from_text(text, "d").spec_hash
    with pytest.raises(SpecError, match="disturbance_rejection"):
        spec_from_text(text + 'disturbance_rejection = "maybe"\n', "bad")
