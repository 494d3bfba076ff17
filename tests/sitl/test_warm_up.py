"""Nothing compiles after the readiness line: the warm-up ``sitl-tiltrotor`` runs before printing it loads every
compiled function the vehicle can use (issue 27: on a cold cache one compiled after it, and the first seconds
reported "SITL lagging")."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


@pytest.mark.long
@pytest.mark.subprocess  # a fresh process warms up and flies
@pytest.mark.parametrize("nav", ["ekf", "truth"])
def test_nothing_compiles_after_the_warm_up(nav: str) -> None:
    """A fresh process warms a vehicle up, then flies GUIDED targets of each kind, a mission with a LOITER_TURNS,
    RTL, LAND and the cascade in a windy realistic world, with every telemetry message encoded
    (``tests/sitl/compile_probe.py``): no compiled function gains a signature after the warm-up."""
    done = subprocess.run(
        [sys.executable, "-m", "tests.sitl.compile_probe", nav], capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["flew_s"] > 60.0 and report["armed"]  # it did fly all of it
    assert report["grown"] == {}
