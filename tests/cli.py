"""A command's ``main(argv)`` run in this process as a user's shell would run the command: its stdout, stderr and
exit status captured (argparse's ``SystemExit`` is the status), the environment changed for the call only. The CLI
tests use it for arguments, output and errors; one real subprocess per entry point checks the installed command's
exit status and signals."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
from collections.abc import Callable, Mapping


@contextlib.contextmanager
def _environment(env: Mapping[str, str] | None):
    if env is None:
        yield
        return
    saved = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def run_main(
    main: Callable[[list[str]], int | None], *args: str, env: Mapping[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """``main(list(args))`` with its output captured: a ``CompletedProcess`` as ``subprocess.run`` would give."""
    out, err = io.StringIO(), io.StringIO()
    with _environment(env), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as stop:  # argparse: 2 on a bad flag, 0 on --help
            if isinstance(stop.code, str):
                print(stop.code, file=err)
                code = 1
            else:
                code = stop.code
    return subprocess.CompletedProcess(list(args), int(code or 0), out.getvalue(), err.getvalue())
