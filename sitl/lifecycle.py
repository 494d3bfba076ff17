"""How the commands start, wait for and stop processes: signals with a deadline, and children that report.

:class:`SignalDeadline` turns SIGINT and SIGTERM into a graceful stop (a callback in the main thread) and guarantees
the process is gone ``deadline_s`` after the first signal even when the main thread cannot run Python: numba
compiling a function is one long call into LLVM, and a Python signal handler runs only between bytecodes. A watcher
thread reads the signal from the interpreter's wakeup file descriptor (written by the C-level handler at once), kills
the registered children and ends the process with ``os._exit`` if the graceful stop has not finished by then.

:class:`ChildProcess` is a child the command started: it dies with its parent (Linux ``PR_SET_PDEATHSIG``), its
stderr is forwarded line by line and its last lines kept (to say why it died), and its readiness line is waited for
as long as it lives, with a progress line at least every ``progress_every_s`` (no blind waits).
"""

from __future__ import annotations

import collections
import ctypes
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable
from typing import TextIO

_PR_SET_PDEATHSIG = 1
EXIT_SIGNALLED: dict[int, int] = {signal.SIGINT: 130, signal.SIGTERM: 143}  # 128 + N, the shell's convention


def _die_with_parent() -> None:  # in the child, between fork and exec
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # not Linux: the parent's own stop still ends it
        pass


class ChildProcess:
    """A child process (``argv``) with pipes: stdout is scanned for a line starting with ``ready_prefix``, stderr is
    forwarded to ``forward`` (our stderr by default) and its last ``keep_lines`` lines are kept."""

    def __init__(
        self,
        argv: list[str],
        ready_prefix: str,
        env: dict[str, str] | None = None,
        forward: TextIO | None = None,
        keep_lines: int = 20,
    ) -> None:
        self.argv = argv
        self.ready_prefix = ready_prefix
        self.ready_line: str | None = None
        self.ready_after_s = math.nan  # wall time from the start to the readiness line [s]
        self._started = time.monotonic()
        self._ready = threading.Event()
        self._last: collections.deque[str] = collections.deque(maxlen=keep_lines)
        self._forward = forward if forward is not None else sys.stderr
        self.process = subprocess.Popen(
            argv,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            bufsize=1,
            env=env,
            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
        )
        self._readers = [
            threading.Thread(target=self._read_stdout, daemon=True),
            threading.Thread(target=self._read_stderr, daemon=True),
        ]
        for reader in self._readers:
            reader.start()

    @property
    def pid(self) -> int:
        return self.process.pid

    def _read_stdout(self) -> None:
        assert self.process.stdout is not None  # started with stdout=PIPE
        for line in self.process.stdout:  # drained to the end, so the child never blocks on a full pipe
            if self.ready_line is None and line.startswith(self.ready_prefix):
                self.ready_line = line.rstrip("\n")
                self.ready_after_s = time.monotonic() - self._started
                self._ready.set()

    def _read_stderr(self) -> None:
        assert self.process.stderr is not None  # started with stderr=PIPE
        for line in self.process.stderr:
            self._last.append(line.rstrip("\n"))
            try:
                self._forward.write(line)
                self._forward.flush()
            except (OSError, ValueError):  # our stderr closed: keep draining the child's
                pass

    def last_stderr(self) -> list[str]:
        """The child's last stderr lines (all of them once it has exited and its pipe is drained)."""
        if self.process.poll() is not None:
            self._readers[1].join(timeout=1.0)
        return list(self._last)

    def wait_ready(
        self,
        what: str,
        progress: Callable[[str], None],
        progress_every_s: float = 10.0,
        stopped: Callable[[], bool] = lambda: False,
    ) -> bool:
        """Wait for the readiness line as long as the child lives. Every ``progress_every_s`` of waiting,
        ``progress`` is told what is awaited and for how long. True once ready; False when the child exited first
        or ``stopped()`` became true."""
        start = time.monotonic()
        next_report = progress_every_s
        while not self._ready.wait(timeout=0.2):
            if self.process.poll() is not None:
                self._readers[0].join(timeout=1.0)
                return self._ready.is_set()
            if stopped():
                return False
            elapsed = time.monotonic() - start
            if elapsed >= next_report:
                progress(f"waiting for {what} (pid {self.pid}): {elapsed:.0f} s")
                next_report += progress_every_s
        return True

    def stop(self, timeout_s: float = 3.0) -> int:
        """SIGTERM, then SIGKILL after ``timeout_s``; returns the exit code (negative: the signal)."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        for reader in self._readers:
            reader.join(timeout=1.0)
        return self.process.returncode

    def kill(self) -> None:
        """SIGKILL now (the watchdog's last resort)."""
        if self.process.poll() is None:
            self.process.kill()


class SignalDeadline:
    """SIGINT/SIGTERM → ``on_signal(signum)`` in the main thread, and the process gone ``deadline_s`` after the first
    signal whatever the main thread is doing (see the module docstring). ``exit_code(signum)`` is the code of a
    forced exit (default 128 + N). Use as a context manager around the command's work; ``signum`` is the first
    signal received (None if none)."""

    def __init__(
        self,
        on_signal: Callable[[int], None],
        deadline_s: float = 4.0,
        children: Iterable[ChildProcess] = (),
        exit_code: Callable[[int], int] = lambda signum: EXIT_SIGNALLED.get(signum, 1),
    ) -> None:
        self.on_signal = on_signal
        self.deadline_s = deadline_s
        self.children: list[ChildProcess] = list(children)
        self.exit_code = exit_code
        self.signum: int | None = None
        self._read_fd, self._write_fd = os.pipe()
        os.set_blocking(self._write_fd, False)
        self._previous: dict[int, object] = {}
        self._previous_fd = -1
        self._done = threading.Event()

    def __enter__(self) -> SignalDeadline:
        for signum in (signal.SIGINT, signal.SIGTERM):
            self._previous[signum] = signal.signal(signum, self._handle)
        self._previous_fd = signal.set_wakeup_fd(self._write_fd, warn_on_full_buffer=False)
        self._watcher = threading.Thread(target=self._watch, daemon=True, name="signal-deadline")
        self._watcher.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        signal.set_wakeup_fd(self._previous_fd)
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)  # type: ignore[arg-type]
        try:
            os.write(self._write_fd, b"\0")  # wakes the watcher, which then ends
        except OSError:
            pass
        self._watcher.join(timeout=1.0)
        os.close(self._write_fd)
        os.close(self._read_fd)

    def _handle(self, signum: int, _frame: object) -> None:
        if self.signum is None:
            self.signum = signum
        self.on_signal(signum)

    def _watch(self) -> None:
        data = os.read(self._read_fd, 1)  # the C-level handler writes the signal number here at once
        if self._done.is_set() or data in (b"", b"\0") or self._done.wait(self.deadline_s):
            return
        signum = data[0]
        for child in self.children:  # the graceful stop did not finish in time
            child.kill()
        kill_descendants()
        os._exit(self.exit_code(signum))


def announce_first_compile(message: str, stream: TextIO | None = None) -> None:
    """Print ``message`` on ``stream`` (stderr) when numba starts its first compile in this process, and never again:
    on a warm start (everything loads from the cache) nothing is printed."""
    from numba.core import event

    out = stream if stream is not None else sys.stderr

    class _FirstCompile(event.Listener):
        said = False

        def on_start(self, _event: event.Event) -> None:
            if not self.said:
                self.said = True
                print(message, file=out, flush=True)

        def on_end(self, _event: event.Event) -> None:
            pass

    event.register("numba:compile", _FirstCompile())


def descendants(pid: int | None = None) -> list[int]:
    """Every live process descended from ``pid`` (default: this one), from /proc (empty where there is none)."""
    parents: dict[int, list[int]] = {}
    try:
        entries = os.listdir("/proc")
    except FileNotFoundError:
        return []
    for entry in entries:
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as stat:
                ppid = int(stat.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        parents.setdefault(ppid, []).append(int(entry))
    found, todo = [], [os.getpid() if pid is None else pid]
    while todo:
        for child in parents.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def kill_descendants() -> None:
    """SIGKILL to every process this one started, and theirs (a local Dask cluster's nannies and workers)."""
    for pid in descendants():
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
