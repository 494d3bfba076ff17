"""``tiltrotor-sim`` as a user runs it: a real process, its output and exit code."""

from __future__ import annotations

import json
import subprocess
import sys


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gcs_scripts.sim_cli", *args], capture_output=True, text=True, timeout=300)


def test_openloop_demo_holds_hover_for_ten_seconds() -> None:
    run = _run("openloop", "--json")
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["duration_s"] == 10.0
    assert result["drift_m"] < 1e-6
    assert abs(result["hover_rotor_speed_rad_s"] - 361.4) < 0.05
    assert result["final"]["rotor_speed_rad_s"][0] < 0 < result["final"]["rotor_speed_rad_s"][1]


def test_openloop_text_output() -> None:
    run = _run("openloop", "--duration", "2", "--method", "rk4", "--params", "authors_simulink")
    assert run.returncode == 0, run.stderr
    assert "drift from start" in run.stdout and "authors_simulink" in run.stdout


def test_bad_flags_exit_non_zero_with_a_reason() -> None:
    for args, reason in [(("openloop", "--duration", "nan"), "expected a finite number > 0"),
                         (("openloop", "--bogus"), "unrecognized arguments: --bogus"),
                         (("openloop", "--method", "euler"), "invalid choice: 'euler'"),
                         ((), "required: command")]:
        run = _run(*args)
        assert run.returncode == 2
        assert reason in run.stderr
