"""The suite's own rule (tests/conftest.py): a test that starts a process says so with the ``subprocess`` marker or
a spawning fixture; unmarked, the start is refused and the test fails."""

from __future__ import annotations

import multiprocessing
import subprocess
import sys
from pathlib import Path

import pytest

import tests.conftest as suite


def test_an_unmarked_test_cannot_start_a_subprocess_or_a_process() -> None:
    with pytest.raises(RuntimeError, match="without the 'subprocess' marker"):
        subprocess.run([sys.executable, "-c", "pass"], check=False)
    with pytest.raises(RuntimeError, match="without the 'subprocess' marker"):
        multiprocessing.get_context("spawn").Process(target=print).start()
    assert len(suite._unmarked_starts) == 2  # what would fail this test's teardown
    suite._unmarked_starts.clear()  # (refused on purpose here)


@pytest.mark.subprocess
def test_a_marked_test_starts_one() -> None:
    assert subprocess.run([sys.executable, "-c", "pass"], check=False).returncode == 0


def test_a_spawning_fixture_marks_its_tests(request: pytest.FixtureRequest) -> None:
    assert {"sitl_process", "dask_cluster", "mavproxy_session"} <= suite.SPAWNING_FIXTURES
    assert request.node.get_closest_marker("subprocess") is None  # this one uses none


@pytest.mark.subprocess
def test_a_child_imports_the_tree_under_test_wherever_it_runs(tmp_path: Path) -> None:
    """From any directory, a child imports this tree (not an installed copy), so it tests what the suite tests and
    loads the kernels the warm-up compiled (numba caches by source path)."""
    tree = Path(__file__).resolve().parents[2]
    done = subprocess.run(
        [sys.executable, "-c", "import autopilot, sitl; print(autopilot.__file__); print(sitl.__file__)"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    )
    assert [Path(line).resolve().parents[1] for line in done.stdout.split()] == [tree, tree]
