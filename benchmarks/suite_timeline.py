"""A pytest plugin that writes when each test starts and ends, per xdist worker, for ``benchmarks/suite_time.py
--timeline`` (``-p benchmarks.suite_timeline``): one file per worker in ``$SUITE_TIMELINE_DIR``, lines
``S|F <unix time s> <nodeid>``. :func:`summary` reads them back: per worker its tests, busy seconds and when its last
test ended, from the first test's start."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import TextIO

_out: TextIO | None = None


def _file() -> TextIO | None:
    global _out
    directory = os.environ.get("SUITE_TIMELINE_DIR")
    if _out is None and directory:
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        _out = open(Path(directory) / f"{worker}.txt", "a", buffering=1)  # noqa: SIM115 (open for the session)
    return _out


def pytest_runtest_logstart(nodeid: str, location: object) -> None:
    out = _file()
    if out is not None:
        out.write(f"S {time.time():.3f} {nodeid}\n")


def pytest_runtest_logfinish(nodeid: str, location: object) -> None:
    out = _file()
    if out is not None:
        out.write(f"F {time.time():.3f} {nodeid}\n")


def summary(directory: Path) -> list[str]:
    """Lines ``worker: N tests, busy B s, last end E s`` (times from the first test's start), then the span."""
    spans: dict[str, list[tuple[float, float]]] = {}
    for path in sorted(directory.glob("*.txt")):
        starts: dict[str, float] = {}
        for line in path.read_text().splitlines():
            kind, stamp, nodeid = line.split(" ", 2)
            if kind == "S":
                starts[nodeid] = float(stamp)
            elif nodeid in starts:
                spans.setdefault(path.stem, []).append((starts.pop(nodeid), float(stamp)))
    if len(spans) > 1:
        spans.pop("main", None)  # the xdist controller sees every worker's reports again
    if not spans:
        return ["(no timeline)"]
    first = min(start for runs in spans.values() for start, _ in runs)
    last = max(end for runs in spans.values() for _, end in runs)
    lines = [
        f"{worker}: {len(runs)} tests, busy {sum(end - start for start, end in runs):.1f} s, "
        f"last end {max(end for _, end in runs) - first:.1f} s"
        for worker, runs in sorted(spans.items())
    ]
    return [*lines, f"first start to last end: {last - first:.1f} s"]
