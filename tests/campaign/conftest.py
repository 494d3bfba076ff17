"""Real processes for the campaign tests: a ``dask scheduler``, ``dask worker`` processes and the
``tiltrotor-sim campaign run`` client, each on 127.0.0.1 with ports the system chose, waited for by their readiness
lines (read by a thread, so a chatty child never blocks on a full pipe)."""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from sitl.offline.campaign.spec import example_text


@dataclass
class Child:
    """A child process whose stderr (or stdout) lines arrive in a queue; everything read is kept in ``lines``."""

    process: subprocess.Popen
    lines: list[str] = field(default_factory=list)
    _queue: queue.Queue[str | None] = field(default_factory=queue.Queue)

    @classmethod
    def start(cls, command: list[str], stream: str = "stderr", **popen) -> Child:
        pipes = (
            {"stdout": subprocess.PIPE}
            if stream == "stdout"
            else {"stderr": subprocess.PIPE, "stdout": subprocess.PIPE}
        )
        process = subprocess.Popen(command, text=True, start_new_session=True, **pipes, **popen)
        child = cls(process)
        source = process.stdout if stream == "stdout" else process.stderr
        threading.Thread(target=child._read, args=(source,), daemon=True).start()
        return child

    def _read(self, source) -> None:
        for line in source:
            self._queue.put(line.rstrip("\n"))
        self._queue.put(None)

    def wait_for(self, fragment: str) -> str:
        """The next line containing ``fragment``, as long as the child lives (a cold compile or a loaded machine
        only makes it later); fails with what was read if the child ends first."""
        while True:
            line = self._queue.get()
            if line is None:
                self.process.wait()
                raise AssertionError(
                    f"exited ({self.process.returncode}) before {fragment!r}; read:\n" + "\n".join(self.lines)
                )
            self.lines.append(line)
            if fragment in line:
                return line

    def kill_group(self) -> None:
        """SIGKILL to the child and everything it started (a worker's nanny and its worker process)."""
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.process.wait()

    def stop(self) -> None:
        if self.process.poll() is None:
            self.kill_group()


@dataclass
class DaskCluster:
    """A scheduler and its workers, all real processes."""

    address: str
    scheduler: Child
    workers: list[Child]


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[DaskCluster]:
    """``dask scheduler`` on a free port of 127.0.0.1 and two ``dask worker`` processes (one thread each)."""
    scheduler = Child.start(
        [
            sys.executable,
            "-m",
            "dask",
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--dashboard-address",
            "127.0.0.1:0",
        ],
        cwd=tmp_path,
    )
    children = [scheduler]
    try:
        address = scheduler.wait_for("Scheduler at:").split("Scheduler at:")[1].strip()
        for i in range(2):
            worker = Child.start(
                [
                    sys.executable,
                    "-m",
                    "dask",
                    "worker",
                    address,
                    "--host",
                    "127.0.0.1",
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                    "--dashboard-address",
                    "127.0.0.1:0",
                    "--name",
                    f"w{i}",
                ],
                cwd=tmp_path,
            )
            children.append(worker)
        for worker in children[1:]:
            worker.wait_for("Registered to:")
        yield DaskCluster(address, scheduler, children[1:])
    finally:
        for child in reversed(children):
            child.stop()


def campaign_client(spec: Path, out: Path, *extra: str) -> Child:
    """``tiltrotor-sim campaign run SPEC --out OUT --progress lines --json ...``: stored-batch lines on stderr."""
    return Child.start(
        [
            sys.executable,
            "-m",
            "sitl.offline.sim_cli",
            "campaign",
            "run",
            str(spec),
            "--out",
            str(out),
            "--progress",
            "lines",
            "--json",
            *extra,
        ]
    )


def small_spec(folder: Path, **changes: object) -> Path:
    """The shipped ``small`` spec, with ``[campaign]`` keys changed (e.g. draws), written into ``folder``."""
    text = example_text("small")
    for key, value in changes.items():
        lines = [f"{key} = {value}" if line.split("=")[0].strip() == key else line for line in text.splitlines()]
        if not any(line.startswith(f"{key} =") for line in lines):
            lines.insert(lines.index("[campaign]") + 1, f"{key} = {value}")
        text = "\n".join(lines) + "\n"
    path = folder / "spec.toml"
    path.write_text(text)
    return path
