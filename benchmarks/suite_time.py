"""Wall time of the README's test command (``python -m pytest``), cold: each run with a new, empty
``NUMBA_CACHE_DIR``, optionally with both cores loaded by other processes (``--load 2``: two ``yes > /dev/null``, as
issue 35 measures), optionally for another checkout in the same run (``--baseline DIR``, e.g. a worktree of the
previous main: ``git worktree add /tmp/before <commit>``; it runs with ``PYTHONPATH=DIR`` from DIR, in this venv).

Prints, per run: the wall seconds, pytest's last line (passed, failed), what failed and the 25 slowest tests, and
with ``--timeline`` each xdist worker's tests, busy seconds and last end (:mod:`benchmarks.suite_timeline`); the
last lines are ``suite_s NAME RUN SECONDS PASSED FAILED``.

    python benchmarks/suite_time.py [--runs 1] [--load 0] [--baseline DIR] [--log-dir DIR] [--timeline]
                                    [-- PYTEST_ARGS...]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import suite_timeline  # its sibling (this file runs as a script); the plugin runs as benchmarks.suite_timeline

HERE = Path(__file__).resolve().parents[1]


def _run_suite(
    checkout: Path, extra: list[str], baseline: bool, log: Path | None, timeline: bool = False
) -> tuple[float, str, list[str], list[str], list[str]]:
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as stamps:
        # The venv's scripts (mavproxy.py) first on PATH, as an activated venv has them: without them the MAVProxy
        # tests skip, and the run measures a smaller suite.
        path = os.pathsep.join((str(Path(sys.executable).parent), os.environ.get("PATH", "")))
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PATH=path)
        if baseline:
            env["PYTHONPATH"] = str(checkout)
        args = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *extra]
        if timeline:
            env["SUITE_TIMELINE_DIR"] = stamps
            env["PYTHONPATH"] = os.pathsep.join(p for p in (str(HERE), env.get("PYTHONPATH", "")) if p)
            args += ["-p", "benchmarks.suite_timeline"]
        if baseline:
            args += ["--durations=25"]  # the checkout before issue 35 did not print them itself
        start = time.monotonic()
        done = subprocess.run(args, cwd=checkout, env=env, capture_output=True, text=True)
        wall_s = time.monotonic() - start
        workers = suite_timeline.summary(Path(stamps)) if timeline else []
    if log is not None:  # the whole output: what a failure said
        log.write_text(done.stdout + done.stderr)
    lines = done.stdout.splitlines()
    summary = next((line for line in reversed(lines) if re.search(r"\d+ (passed|failed)", line)), "(no summary)")
    slowest: list[str] = []
    if any("slowest" in line for line in lines):
        start_at = next(i for i, line in enumerate(lines) if "slowest" in line)
        slowest = [line for line in lines[start_at + 1 : start_at + 40] if re.match(r"\d+\.\d+s ", line)][:25]
    failures = [line for line in lines if line.startswith(("FAILED ", "ERROR "))]
    return wall_s, summary, slowest, failures, workers


def _count(summary: str, word: str) -> int:
    match = re.search(rf"(\d+) {word}", summary)
    return int(match.group(1)) if match else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=1, help="runs of each checkout (default 1)")
    parser.add_argument("--load", type=int, default=0, help="busy processes beside the suite (default 0)")
    parser.add_argument("--baseline", type=Path, help="another checkout, run the same way in the same run")
    parser.add_argument("--log-dir", type=Path, help="keep each run's whole output here (run-NAME-K.log)")
    parser.add_argument("--timeline", action="store_true", help="print each xdist worker's busy time and last end")
    parser.add_argument("pytest_args", nargs="*", help="more arguments for pytest (after --)")
    args = parser.parse_args(argv)
    checkouts = [("this checkout", HERE, False)]
    if args.baseline is not None:
        checkouts.insert(0, ("baseline", args.baseline.resolve(), True))
    load = [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL) for _ in range(args.load)]
    results = []
    try:
        for name, checkout, baseline in checkouts:
            for run in range(1, args.runs + 1):
                log = None
                if args.log_dir is not None:
                    args.log_dir.mkdir(parents=True, exist_ok=True)
                    log = args.log_dir / f"run-{name.replace(' ', '_')}-{run}.log"
                wall_s, summary, slowest, failures, workers = _run_suite(
                    checkout, args.pytest_args, baseline, log, args.timeline
                )
                print(f"== {name}, run {run}, load {args.load}: {wall_s:.0f} s; {summary.strip('= ')}", flush=True)
                for line in failures + slowest + workers:
                    print(f"   {line}")
                results.append((name, run, wall_s, _count(summary, "passed"), _count(summary, "failed")))
    finally:
        for busy in load:
            busy.kill()
            busy.wait()
    for name, run, wall_s, passed, failed in results:
        print(f"suite_s {name.replace(' ', '_')} {run} {wall_s:.0f} {passed} {failed}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
