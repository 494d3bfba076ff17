"""How much the seed's classification depends on our reconstruction (docs/reproduction.md, "How much the
classification owes to our reconstruction")."""

from __future__ import annotations

import pytest

from autopilot.controller import ControlChoice
from autopilot.singularity import flying_scale
from sitl.closed_loop import FlightConfig, fly
from sitl.offline.reconstruction import Variant, _base, build, classify, ours, sweep

#: A reconstruction under which the run flies unscaled, as the seed's does (one of the sweep's 56).
RUN_UNSCALED = Variant(("LF", "LH", "RF", "RH"), (-1, -1, -1, -1), 0.0, "retract_linear", 30.0)


def test_ours_reproduces_the_classification_but_shrinks_the_run() -> None:
    result = classify(ours())
    assert result.reproduces and not result.run_flies_unscaled


@pytest.mark.long
def test_the_sweep_counts() -> None:
    result = sweep()
    assert (result.total, result.reproducing, result.run_unscaled) == (17280, 184, 56)
    assert result.by_choice["waveform"]["sine"] == (5760, 0)
    assert result.by_choice["amplitude_deg"]["20"] == (3456, 0) and result.by_choice["amplitude_deg"]["30"][1] == 104
    assert sum(1 for _, hits in result.by_choice["mapping"].values() if hits) == 24
    assert sum(1 for _, hits in result.by_choice["signs"].values() if hits) == 8
    assert RUN_UNSCALED in result.flying


def test_a_run_that_flies_unscaled() -> None:
    run = build(_base("run"), RUN_UNSCALED).with_period(1.0)
    assert flying_scale(run) == 1
    flight = fly(run, "circle", FlightConfig(choice=ControlChoice(law="exact", decoupler="modified"), duration_s=120.0))
    assert flight.metrics.sup_error_m < 0.004 and flight.rotor_saturated_steps == 0
