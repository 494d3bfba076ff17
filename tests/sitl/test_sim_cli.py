"""``tiltrotor-sim`` as a user runs it: its output and exit code, from ``main(argv)`` in this process
(:mod:`tests.cli`), and once as a real process (the installed entry point's exit status)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sitl.offline import sim_cli
from tests.cli import run_main


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return run_main(sim_cli.main, *args)


@pytest.mark.subprocess
def test_the_command_exits_with_its_status_as_a_process() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "sitl.offline.sim_cli", "openloop", "--duration", "nan"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2 and "expected a finite number > 0" in done.stderr
    done = subprocess.run(
        [sys.executable, "-m", "sitl.offline.sim_cli", "openloop", "--duration", "1", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0 and json.loads(done.stdout)["duration_s"] == 1.0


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
    for args, reason in [
        (("openloop", "--duration", "nan"), "expected a finite number > 0"),
        (("openloop", "--bogus"), "unrecognized arguments: --bogus"),
        (("openloop", "--method", "euler"), "invalid choice: 'euler'"),
        ((), "required: command"),
    ]:
        run = _run(*args)
        assert run.returncode == 2
        assert reason in run.stderr


def test_fly_json_has_the_documented_fields(tmp_path) -> None:
    csv = tmp_path / "log.csv"
    run = _run(
        "fly",
        "--gait",
        "walk",
        "--period",
        "2",
        "--reference",
        "circle",
        "--duration",
        "20",
        "--json",
        "--csv",
        str(csv),
    )
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    for key in ("sup_error_m", "rms_error_m", "singular_events", "steps_per_s"):
        assert key in result
    assert set(result["final"]) == {"position_m", "attitude_rpy_rad", "rotor_speed_rad_s", "tilt_rad"}
    assert result["scale"] == 3  # auto: the smallest regular scale with a hover trim
    assert result["sup_error_m"] < 0.01 and result["steps_per_s"] > 0.0  # how fast: benchmarks/closed_loop.py
    assert result["error_window_s"][0] == 10.0
    assert csv.read_text().startswith("time_s,")


def test_fly_on_the_ekf_reports_the_filters_consistency() -> None:
    """``--nav ekf --json``: estimation_error carries the RMS errors and the NEES (its mean and the share of samples
    inside the 95 % bounds of χ²(9)); on the truth the NEES is not defined (null)."""
    results = {}
    for nav in ("ekf", "truth"):
        run = _run("fly", "--gait", "walk", "--reference", "hover", "--duration", "20", "--nav", nav, "--json")
        assert run.returncode == 0, run.stderr
        results[nav] = json.loads(run.stdout)["estimation_error"]
    ekf = results["ekf"]
    assert set(ekf) == {"position_rms_m", "velocity_rms_m_s", "attitude_rms_rad", "nees_mean", "nees_inside_95"}
    assert 0.0 < ekf["position_rms_m"] < 1.0 and 1.0 < ekf["nees_mean"] < 30.0 and 0.5 < ekf["nees_inside_95"] <= 1.0
    assert results["truth"]["position_rms_m"] == 0.0
    assert results["truth"]["nees_mean"] is None and results["truth"]["nees_inside_95"] is None


def test_fly_conventional_is_worse_than_modified() -> None:
    sup = {}
    for decoupler in ("conventional", "modified"):
        run = _run(
            "fly",
            "--gait",
            "trot",
            "--reference",
            "rectilinear",
            "--duration",
            "20",
            "--decoupler",
            decoupler,
            "--law",
            "paper",
            "--json",
        )
        assert run.returncode == 0, run.stderr
        sup[decoupler] = json.loads(run.stdout)["sup_error_m"]
    assert sup["modified"] < 0.5 * sup["conventional"]


def test_fly_refuses_bad_input() -> None:
    for args, reason in [
        (("fly", "--gait", "gallop"), "unknown gait 'gallop'"),
        (("fly", "--decoupler", "magic"), "invalid choice: 'magic'"),
        (("fly", "--scale", "0"), "expected an integer ≥ 1"),
        (("fly", "--duration", "inf"), "expected a finite number > 0"),
    ]:
        run = _run(*args)
        assert run.returncode == 2 and reason in run.stderr, (args, run.stderr)


@pytest.mark.subprocess  # --workers 2: a pool of worker processes
def test_paper_grid_writes_tables_and_figures(tmp_path) -> None:
    out = tmp_path / "grid.json"
    run = _run("paper", "--duration", "4", "--workers", "2", "--json", str(out), "--figures", str(tmp_path))
    assert run.returncode == 0, run.stderr
    data = json.loads(out.read_text())
    assert len(data["cases"]) == 5 * 3 * 2 * 2 * 2
    scales = {c["gait"]: c["scale"] for c in data["cases"]}
    assert scales == {"walk": 3, "run": 3, "transverse_gallop": 4, "rotary_gallop": 4, "trot": 1}
    assert all(np.isfinite(c["sup_error_m"]) for c in data["cases"])
    markdown = out.with_suffix(".md").read_text()
    assert "| walk | 1/3 | 1 |" in markdown and "**circle, exact law**" in markdown
    for reference in ("circle", "rectilinear"):
        for law in ("paper", "exact"):
            assert (tmp_path / f"radar_{reference}_{law}.png").stat().st_size > 10_000
    assert "120/120" in run.stderr  # the progress bar (tqdm) reached the end
