"""A test's function run again with numba's JIT disabled, in a child process, to compare with the compiled run.

The function lives in the test module (a real function, not a program in a string); it takes and returns JSON values.
``python -m tests.uncompiled MODULE:FUNCTION`` reads the argument as JSON on stdin and prints the result as JSON.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 900.0  # the interpreted kernels are slow: a 0.3 s flight of the full world takes minutes


def run_uncompiled(function: Callable[[Any], Any], argument: Any = None) -> Any:
    """``function(argument)`` evaluated with NUMBA_DISABLE_JIT=1 in a child; its JSON result."""
    run = subprocess.run(
        [sys.executable, "-m", "tests.uncompiled", f"{function.__module__}:{function.__qualname__}"],
        input=json.dumps(argument),
        capture_output=True,
        text=True,
        env=dict(os.environ, NUMBA_DISABLE_JIT="1"),
        cwd=ROOT,
        timeout=TIMEOUT_S,
        check=False,
    )
    if run.returncode != 0:
        raise AssertionError(f"the uncompiled {function.__qualname__} failed ({run.returncode}):\n{run.stderr}")
    return json.loads(run.stdout)


def main() -> None:
    module, name = sys.argv[1].split(":")
    function = getattr(importlib.import_module(module), name)
    print(json.dumps(function(json.loads(sys.stdin.read()))))


if __name__ == "__main__":
    main()
