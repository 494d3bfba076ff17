"""``tiltrotor-gaits`` as a user runs it: its output, files and exit codes, from ``main(argv)`` in this process
(:mod:`tests.cli`), and once as a real process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sitl.offline import gaits_cli
from tests.autopilot.test_gaits import WALK_TEXT
from tests.cli import run_main

FIELDS = {"singular_at_level", "margin_deg", "accepted_area_deg2", "min_scale", "hover_feasible"}


def _run(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return run_main(gaits_cli.main, *args, env=env)


@pytest.mark.subprocess
def test_the_command_exits_with_its_status_as_a_process() -> None:
    for args, code in ((("list",), 0), (("frobnicate",), 2)):
        done = subprocess.run(
            [sys.executable, "-m", "sitl.offline.gaits_cli", *args], capture_output=True, text=True, timeout=300
        )
        assert done.returncode == code, done.stderr
    assert "invalid choice" in done.stderr


def test_list_names_the_catalog() -> None:
    run = _run("list")
    assert run.returncode == 0, run.stderr
    for name in ("trot", "walk", "run", "transverse_gallop", "rotary_gallop", "fixed:A1,A2,A3,A4"):
        assert name in run.stdout


def test_analyze_json_maps_each_gait_to_its_fields() -> None:
    run = _run("analyze", "--scale", "1,2,3", "--margin", "85", "--json")
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    assert {"trot", "walk", "run", "transverse_gallop", "rotary_gallop"} <= set(report)
    for entry in report.values():
        assert set(entry) >= FIELDS and set(entry["scales"]) == {"1", "2", "3"}
        assert entry["scale"] == 1 and "min_scale_for_margin" in entry
    assert report["walk"]["singular_at_level"] is True and report["walk"]["min_scale"] == 2
    assert report["walk"]["scales"]["3"]["singular_at_level"] is False
    assert report["run"]["singular_at_level"] is False
    assert report["walk"]["min_scale_for_margin"] >= 3


def test_analyze_text_and_fixed_spec() -> None:
    run = _run("analyze", "fixed:0,0,0,0", "trot", "--scale", "2")
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert lines[0].split()[0] == "gait"
    fixed = next(line for line in lines if line.startswith("fixed:0,0,0,0"))
    assert "90.00" in fixed and "32,400" in fixed


def test_show_prints_a_cycle() -> None:
    run = _run("show", "walk", "--period", "2", "--scale", "3", "--samples", "8", "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["period_s"] == 2.0 and data["scale"] == 3 and len(data["tilt_deg"]) == 8
    assert max(abs(v) for row in data["tilt_deg"] for v in row) <= 10.0 + 1e-9
    text = _run("show", "trot", "--samples", "4")
    assert text.returncode == 0 and "α1 [deg]" in text.stdout and len(text.stdout.splitlines()) == 6


def test_plots_are_written(tmp_path: Path) -> None:
    curves = tmp_path / "walk_curves.png"
    gait = tmp_path / "walk_gait.png"
    assert _run("plot", "walk", "--scales", "1,3", "--samples", "40", "--out", str(curves)).returncode == 0
    assert _run("plot-gait", "fixed:5,0,-5,0", "--out", str(gait)).returncode == 0
    for path in (curves, gait):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_user_gait_directory(tmp_path: Path) -> None:
    (tmp_path / "my_walk.toml").write_text(WALK_TEXT)
    env = dict(os.environ, TILTROTOR_GAIT_PATH=str(tmp_path))
    run = _run("list", env=env)
    assert "my_walk" in run.stdout
    run = _run("--gait-dir", str(tmp_path), "analyze", "my_walk", "--json")
    assert run.returncode == 0, run.stderr
    assert "my_walk" in json.loads(run.stdout)


@pytest.mark.parametrize(
    "args, reason",
    [
        (("show", "gallop"), "unknown gait 'gallop'"),
        (("analyze", "walk", "--scale", "0"), "expected integers ≥ 1"),
        (("plot", "walk"), "the following arguments are required: --out"),
        (("show", "walk", "--period", "-2"), "expected a finite number > 0"),
        (("frobnicate",), "invalid choice"),
    ],
)
def test_bad_input_exits_2_with_a_reason(args: tuple[str, ...], reason: str) -> None:
    run = _run(*args)
    assert run.returncode == 2
    assert reason in run.stderr and len(run.stderr.strip().splitlines()[-1]) < 300


def test_malformed_file_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(WALK_TEXT.replace('leg = "LF"', "leg = 3"))
    run = _run("analyze", str(path))
    assert run.returncode == 2 and "rotors.1.leg must be one of" in run.stderr


def test_amplitude_override_changes_the_answer() -> None:
    # docs/reproduction.md: at 25° the walk is regular unscaled, at 30° it is not.
    low = json.loads(_run("analyze", "walk", "--amplitude", "25", "--json").stdout)["walk"]
    high = json.loads(_run("analyze", "walk", "--json").stdout)["walk"]
    assert low["singular_at_level"] is False and high["singular_at_level"] is True
    assert high["min_scale_hover_feasible"] == 3 and low["min_scale_hover_feasible"] == 3
    run = _run("analyze", "walk", "--amplitude", "95")
    assert run.returncode == 2 and "expected an amplitude in [0, 90)" in run.stderr
