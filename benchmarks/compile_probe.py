"""Run a console entry point with numba's compile events recorded: ``python compile_probe.py MODULE:FUNCTION ARGS...``.

Used by ``benchmarks/compile_time.py``. Every ``numba:compile`` event (numba's event API: one per function and
signature compiled, nested when a caller compiles its callees) is recorded with its start and end, and written as JSON
to the file named by ``$COMPILE_EVENTS_JSON`` when the program exits (also on SIGTERM, which the programs measured turn
into a clean exit).
"""

from __future__ import annotations

import atexit
import importlib
import json
import os
import sys
import time

from numba.core import event

_records: list[dict] = []


class _Recorder(event.Listener):
    def on_start(self, ev: event.Event) -> None:
        self._append(ev, "start")

    def on_end(self, ev: event.Event) -> None:
        self._append(ev, "end")

    @staticmethod
    def _append(ev: event.Event, status: str) -> None:
        function = ev.data["dispatcher"].py_func
        _records.append(
            {"t": time.perf_counter(), "status": status, "name": f"{function.__module__}.{function.__qualname__}"}
        )


def _dump() -> None:
    path = os.environ.get("COMPILE_EVENTS_JSON")
    if path:
        with open(path, "w", encoding="utf-8") as out:
            json.dump(_records, out)


def main() -> None:
    target, *args = sys.argv[1:]
    module, _, function = target.partition(":")
    event.register("numba:compile", _Recorder())
    atexit.register(_dump)
    entry = getattr(importlib.import_module(module), function)
    sys.argv = [target, *args]
    sys.exit(entry())


if __name__ == "__main__":
    main()
