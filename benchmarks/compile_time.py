"""Cold and warm start of every entry program: seconds in all and seconds per compiled entry point.

Each program runs in a subprocess with a fresh, empty ``NUMBA_CACHE_DIR`` (cold), then again with that cache filled
(warm). Per compiled function, numba's own event API (``numba:compile``, see ``compile_probe.py``) gives the time spent
compiling it, without the callees it compiled on the way (self) and with them (total). Programs:

- ``sitl-tiltrotor`` to its readiness line, on the EKF (its default) and on ``--nav truth`` (then SIGTERM);
- ``tiltrotor-sim fly --duration 1 --json``;
- ``tiltrotor-sim paper --help`` (import time);
- with ``--readme``: the README's first command without the install,
  ``gcs-fly circle --spawn-sitl --speedup 20 --period 2 --rrd flight.rrd`` (its compile is in the child vehicle).

``--baseline DIR`` runs the same programs from another checkout (``PYTHONPATH=DIR``) in the same run, e.g. a worktree
of the previous main: ``git worktree add /tmp/before <commit>``. The last lines are ``cold_start_s NAME N``.

    python benchmarks/compile_time.py [--readme] [--baseline DIR] [--programs TEXT] [--top 12]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

PROBE = str(Path(__file__).with_name("compile_probe.py"))
READY = "sitl-tiltrotor ready"


@dataclass(frozen=True)
class Program:
    name: str
    argv: tuple[str, ...]  # MODULE:FUNCTION then its arguments, run under the probe
    ready_line: str | None = None  # wait for this on stdout, then SIGTERM


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _programs() -> list[Program]:
    vehicle = ("sitl.mavlink.cli:main", "--local-port", "0", "--tcp", "0", "--log-level", "warning")
    return [
        Program("sitl-tiltrotor (ekf) ready", (*vehicle, "--nav", "ekf"), READY),
        Program("sitl-tiltrotor (truth) ready", (*vehicle, "--nav", "truth"), READY),
        Program("tiltrotor-sim fly --duration 1", ("sitl.offline.sim_cli:main", "fly", "--duration", "1", "--json")),
        Program("tiltrotor-sim paper --help", ("sitl.offline.sim_cli:main", "paper", "--help")),
    ]


@dataclass(frozen=True)
class Run:
    wall_s: float
    compiled: dict[str, tuple[float, float]]  # name -> (self s, total s), summed over signatures


def _self_times(records: list[dict]) -> dict[str, tuple[float, float]]:
    stack: list[list] = []  # [name, start, children seconds]
    out: dict[str, tuple[float, float]] = {}
    for record in records:
        if record["status"] == "start":
            stack.append([record["name"], record["t"], 0.0])
            continue
        name, start, children = stack.pop()
        total = record["t"] - start
        if stack:
            stack[-1][2] += total
        own, whole = out.get(name, (0.0, 0.0))
        out[name] = (own + total - children, whole + total)
    return out


def _run(program: Program, cache: str, pythonpath: str | None) -> Run:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, COMPILE_EVENTS_JSON=os.path.join(cache, "events.json"))
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    argv = [sys.executable, PROBE, *program.argv]
    if program.ready_line:
        argv[3:3] = ["--udp", str(_free_udp_port())]
    start = time.perf_counter()
    child = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=pythonpath or None
    )
    if program.ready_line:
        for line in child.stdout:
            if line.startswith(program.ready_line):
                break
        wall = time.perf_counter() - start
        child.terminate()
        child.communicate()
    else:
        child.communicate()
        wall = time.perf_counter() - start
    if child.returncode not in (0, -15):
        raise SystemExit(f"{program.name}: exit code {child.returncode}")
    events = Path(env["COMPILE_EVENTS_JSON"])
    compiled = _self_times(json.loads(events.read_text())) if events.exists() else {}
    events.unlink(missing_ok=True)
    return Run(wall, compiled)


def _readme_seconds(cache: str, pythonpath: str | None) -> tuple[float, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    with tempfile.TemporaryDirectory() as work:
        argv = [
            sys.executable,
            "-m",
            "gcs_scripts.fly",
            "circle",
            "--spawn-sitl",
            "--speedup",
            "20",
            "--period",
            "2",
            "--rrd",
            os.path.join(work, "flight.rrd"),
            "--connect",
            f"udpin:127.0.0.1:{_free_udp_port()}",
        ]
        start = time.perf_counter()
        fly = subprocess.Popen(
            argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            cwd=pythonpath or work,
            start_new_session=True,
        )
        _, stderr = fly.communicate()
        wall = time.perf_counter() - start
        try:  # a vehicle left compiling by a gcs-fly that gave up (today's main) would slow what is measured next
            os.killpg(fly.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        done = subprocess.CompletedProcess(argv, fly.returncode, "", stderr)
        if done.returncode != 0:  # today's main fails here on a cold cache: that is a result too
            last = done.stderr.strip().splitlines()[-1:] or [""]
            return wall, f"FAILED, exit code {done.returncode}: {last[0][:160]}"
        return wall, "flew the circle" if (Path(work) / "flight.rrd").is_file() else "no recording"


def _measure(label: str, pythonpath: str | None, readme: bool, top: int, only: str) -> dict[str, float]:
    print(f"== {label}")
    cold_figures: dict[str, float] = {}
    for program in _programs():
        if only not in program.name:
            continue
        with tempfile.TemporaryDirectory() as cache:
            cold = _run(program, cache, pythonpath)
            warm = _run(program, cache, pythonpath)
        cold_figures[program.name] = cold.wall_s
        compile_s = sum(own for own, _ in cold.compiled.values())
        print(
            f"{program.name:34s} cold {cold.wall_s:6.1f} s (compiling {compile_s:5.1f} s, "
            f"{len(cold.compiled)} functions)   warm {warm.wall_s:5.1f} s (compiling "
            f"{sum(own for own, _ in warm.compiled.values()):.1f} s)"
        )
        ranked = sorted(cold.compiled.items(), key=lambda item: -item[1][0])
        for name, (own, whole) in ranked[:top]:
            print(f"    {own:6.2f} s self {whole:7.2f} s total  {name}")
    if readme:
        with tempfile.TemporaryDirectory() as cache:
            cold, cold_outcome = _readme_seconds(cache, pythonpath)
            warm, warm_outcome = _readme_seconds(cache, pythonpath)
        cold_figures["README first command"] = cold
        print(
            f"{'README first command (gcs-fly)':34s} cold {cold:6.1f} s ({cold_outcome})   warm {warm:5.1f} s "
            f"({warm_outcome})"
        )
    return cold_figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--readme", action="store_true", help="also the README's first command (without the install)")
    parser.add_argument("--baseline", type=Path, help="another checkout to measure the same way, in the same run")
    parser.add_argument("--top", type=int, default=12, help="compiled functions listed per program (by self time)")
    parser.add_argument(
        "--programs",
        default="",
        metavar="TEXT",
        help="only the programs whose name contains TEXT (today's main takes minutes for each)",
    )
    args = parser.parse_args()
    figures = {}
    if args.baseline is not None:
        baseline = _measure(
            f"baseline {args.baseline}", str(args.baseline.resolve()), args.readme, args.top, args.programs
        )
        figures.update({f"baseline {name}": value for name, value in baseline.items()})
    figures.update(_measure("this checkout", None, args.readme, args.top, args.programs))
    for name, value in figures.items():
        print(f"cold_start_s {name.replace(' ', '_')} {value:.1f}")


if __name__ == "__main__":
    main()
