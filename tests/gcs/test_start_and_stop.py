"""Starting and stopping processes: gcs-fly waits for a spawned vehicle as long as it lives and says so, reports a
vehicle that died, and ends itself and its vehicle within 5 s of SIGINT/SIGTERM at any moment; the vehicle honours
SIGTERM while it compiles."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from sitl.mavlink.cli import COMPILING, READY

pytestmark = pytest.mark.subprocess  # gcs-fly and vehicle processes, signalled

HERE = Path(__file__).parent
STOP_WITHIN_S = 5.0


def _gcs_fly(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "gcs_scripts.fly", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _read_until(process: subprocess.Popen, fragment: str, seen: list[str]) -> str:
    """Lines of the child's stderr up to the first containing ``fragment`` (as long as the child lives)."""
    for line in process.stderr:
        seen.append(line)
        if fragment in line:
            return line
    raise AssertionError(f"exited ({process.wait()}) before {fragment!r}:\n" + "".join(seen))


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state == "Z"  # exited, waiting for a parent to reap it


@pytest.mark.long
def test_a_vehicle_ready_later_than_the_timeout_is_waited_for_and_flies() -> None:
    # The stand-in is ready after 11 s: past --timeout 1 and past one progress line (every 10 s).
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "gcs_scripts.fly",
            "hover",
            "--connect",
            "udpin:127.0.0.1:0",
            "--spawn-sitl",
            "--sitl-command",
            f"{sys.executable} {HERE / 'late_vehicle.py'} 11",
            "--speedup",
            "20",
            "--duration",
            "4",
            "--timeout",
            "1",
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert "gcs-fly: waiting for the vehicle process's readiness line" in run.stderr
    ready_after = float(re.search(r"vehicle process ready after ([0-9.]+) s", run.stderr).group(1))
    assert ready_after >= 11.0
    assert "sup_error_m" in run.stdout


def test_a_vehicle_that_dies_before_its_readiness_line_ends_gcs_fly_with_its_stderr() -> None:
    dying = f"{sys.executable} -c \"import sys; print('no such world: mars', file=sys.stderr); sys.exit(3)\""
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "gcs_scripts.fly",
            "hover",
            "--connect",
            "udpin:127.0.0.1:0",
            "--spawn-sitl",
            "--sitl-command",
            dying,
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 1
    assert "the vehicle process exited with code 3 before it was ready" in run.stderr
    assert "no such world: mars" in run.stderr
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_while_the_vehicle_compiles_ends_gcs_fly_and_the_vehicle(tmp_path: Path, signum: int) -> None:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty-cache"))  # a first run: the vehicle compiles
    process = _gcs_fly(
        "circle", "--connect", "udpin:127.0.0.1:0", "--spawn-sitl", "--rrd", str(tmp_path / "f.rrd"), env=env
    )
    seen: list[str] = []
    pid = int(re.search(r"pid (\d+)", _read_until(process, "started the vehicle process", seen)).group(1))
    _read_until(process, COMPILING, seen)  # forwarded from the vehicle's stderr: it is compiling now
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=STOP_WITHIN_S)
    assert process.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[signum]
    assert f"interrupted by {signal.Signals(signum).name}" in stderr
    assert "Traceback" not in "".join(seen) + stderr
    assert _gone(pid)


def test_the_vehicle_honours_sigterm_while_it_compiles(tmp_path: Path) -> None:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty-cache"))
    vehicle = subprocess.Popen(
        [sys.executable, "-m", "sitl.mavlink", "--udp", "9", "--local-port", "0", "--tcp", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    seen: list[str] = []
    _read_until(vehicle, COMPILING, seen)
    vehicle.terminate()
    stdout, stderr = vehicle.communicate(timeout=STOP_WITHIN_S)
    assert vehicle.returncode in (0, 143)  # 0: stopped between two compiles; 143: in one, after the 4 s deadline
    assert READY not in stdout
    assert "Traceback" not in "".join(seen) + stderr
