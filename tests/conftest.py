"""Shared fixtures and the suite's own rules.

- ``rng`` and ``params``: a seeded generator (no global random state) and each named parameter set.
- Hypothesis profiles (``HYPOTHESIS_PROFILE``: ``ci`` by default, ``dev``): :mod:`tests.examples`.
- The ``subprocess`` marker: a test that starts a process (a vehicle, a client, an interpreter, a Dask worker) says
  so, by the marker or by a fixture that starts one (:data:`SPAWNING_FIXTURES`); one that does not fails.
- One compile: with xdist, the controller warms the numba cache (:mod:`tests.warm_cache`) before the workers start;
  every child process imports this tree (``PYTHONPATH``), so none compiles a second, installed copy, and reads the
  tree's bytecode, written once (``PYTHONDONTWRITEBYTECODE`` is dropped for the suite's processes).
"""

from __future__ import annotations

import multiprocessing.process
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from autopilot.vehicle_parameters import AUTHORS_SIMULINK, SEED, VehicleParameters
from tests.examples import PROFILE

settings.load_profile(PROFILE)

# Every process the suite starts imports the tree under test, as the tests themselves do (pytest puts the rootdir
# first on sys.path). After the README's non-editable `pip install '.[test]'` a second copy lives in site-packages:
# children importing it would test that copy, not this tree, and compile every kernel again for its paths (numba
# caches by source path), several at once, after the one compile of the warm-up.
_TREE = str(Path(__file__).resolve().parents[1])
if _TREE not in os.environ.get("PYTHONPATH", "").split(os.pathsep):
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (_TREE, os.environ.get("PYTHONPATH", "")) if p)

# Every process the suite starts reads its bytecode from the tree's __pycache__ (gitignored), written once, as Python
# does by default, even where PYTHONDONTWRITEBYTECODE is set (this project's machines set it): else each of the ~100
# processes (xdist workers, vehicles, CLIs, Dask workers, MAVProxy) compiles the tree's 23 k lines again, and each
# worker's collection rewrites every test module again (7.1 s against 3.7 s per worker on the 2-core machine).
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
sys.dont_write_bytecode = False

#: Fixtures that start a process; a test using one is marked ``subprocess`` at collection.
SPAWNING_FIXTURES = frozenset({"sitl_process", "dask_cluster", "mavproxy_session"})


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, fresh for every test."""
    return np.random.default_rng(20261214)


@pytest.fixture(params=["seed", "authors_simulink"])
def params(request: pytest.FixtureRequest) -> VehicleParameters:
    """Each named parameter set in turn."""
    return {"seed": SEED, "authors_simulink": AUTHORS_SIMULINK}[request.param]


# --- the subprocess tier ---------------------------------------------------------------------------------------------


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Marks a test that uses a spawning fixture ``subprocess``; puts the ``long`` tests first (stable order), so that
    each worker starts its long tests beside the others' and no long test is the last to finish."""
    for item in items:
        if SPAWNING_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.subprocess)
    items.sort(key=lambda item: item.get_closest_marker("long") is None)


_POPEN_INIT = subprocess.Popen.__init__
_PROCESS_START = multiprocessing.process.BaseProcess.start
_unmarked_starts: list[str] = []


def _refuse(what: str) -> None:
    _unmarked_starts.append(what)
    raise RuntimeError(f"this test starts {what} without the 'subprocess' marker (tests/conftest.py)")


def _guarded_popen(self, args, *rest, **kwargs):  # type: ignore[no-untyped-def]
    _refuse(f"a subprocess {args!r}")


def _guarded_start(self):  # type: ignore[no-untyped-def]
    _refuse(f"a process {self!r}")


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    """Setup, call and teardown of a test not marked ``subprocess`` run with process creation refused; a start that
    was refused fails the test's teardown even where the code under test swallowed the error."""
    guarded = item.get_closest_marker("subprocess") is None
    if guarded:
        subprocess.Popen.__init__ = _guarded_popen  # type: ignore[method-assign]
        multiprocessing.process.BaseProcess.start = _guarded_start  # type: ignore[method-assign]
    try:
        return (yield)
    finally:
        subprocess.Popen.__init__ = _POPEN_INIT  # type: ignore[method-assign]
        multiprocessing.process.BaseProcess.start = _PROCESS_START  # type: ignore[method-assign]


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item: pytest.Item) -> None:
    if _unmarked_starts:
        starts = list(_unmarked_starts)
        _unmarked_starts.clear()
        pytest.fail(f"{item.nodeid} started {'; '.join(starts)} without the 'subprocess' marker")


#: A test whose call takes this long [s] on the 2-core machine carries the ``long`` marker.
LONG_S = 10.0
_unmarked_long: list[tuple[float, str]] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.when == "call" and report.duration >= LONG_S and "long" not in report.keywords:
        _unmarked_long.append((report.duration, report.nodeid))


def pytest_terminal_summary(terminalreporter) -> None:  # type: ignore[no-untyped-def]
    """Names the tests that took ``LONG_S`` or more without the ``long`` marker (a load on the machine can cause
    it; a test that is long on a quiet machine should be marked)."""
    for duration_s, nodeid in sorted(_unmarked_long, reverse=True):
        terminalreporter.write_line(f"long but not marked long ({duration_s:.1f} s): {nodeid}")


# --- how many workers -------------------------------------------------------------------------------------------------


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``-n auto``: two workers per core. The subprocess tier waits on processes that fly or serve in wall time
    (vehicles paced at their speedup, MAVProxy, Dask workers) with its core idle; a second worker per core runs
    other tests in those waits (docs/architecture.md, "The test tiers")."""
    return 2 * len(os.sched_getaffinity(0))


# --- one compile -----------------------------------------------------------------------------------------------------


def pytest_sessionstart(session: pytest.Session) -> None:
    """In the xdist controller, before its workers start: warm the numba cache once (skipped with
    ``TILTROTOR_WARM_CACHE=0``)."""
    config = session.config
    if hasattr(config, "workerinput") or (getattr(config.option, "numprocesses", None) or 0) < 2:
        return
    if os.environ.get("TILTROTOR_WARM_CACHE", "1") == "0":
        return
    start = time.monotonic()
    # One process per core, each its own kernels (the vehicle on the truth with the offline tools, the vehicle on
    # its EKF). They share the tick's stages: each compiles one half of the tick first (tests/warm_cache.py) and
    # finds the other's in the cache (both together, empty cache, 2-core machine, 2026-12-22: 35.4-36.2 s, against
    # 38.8-42.7 s when both compiled every shared stage, and 66 s for one process doing all).
    warming = [
        subprocess.Popen(
            [sys.executable, "-m", "tests.warm_cache", *parts],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for parts in (("truth", "offline"), ("ekf",))
    ]
    outcomes = [(warm, *warm.communicate()) for warm in warming]
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    lines = [out.strip().splitlines()[-1] if out.strip() else err[-2000:] for _, out, err in outcomes]
    if reporter is not None:
        reporter.write_line(
            f"numba cache warmed before the workers ({time.monotonic() - start:.1f} s): {'; '.join(lines)}"
        )
    for warm, _, err in outcomes:
        if warm.returncode != 0:
            raise pytest.UsageError(f"tests.warm_cache failed:\n{err[-3000:]}")
