"""``sitl-tiltrotor``'s command line in process (``main(argv)``, :mod:`tests.cli`): a bad flag or value exits 2 with
a reason and starts nothing. The installed command's own exit status: ``tests/e2e/test_sitl_process.py``."""

from __future__ import annotations

import pytest

from sitl.mavlink import cli
from tests.cli import run_main


@pytest.mark.parametrize(
    "args, reason",
    [
        (("--bogus",), "unrecognized arguments: --bogus"),
        (("--speedup", "-3"), "expected a finite number > 0"),
        (("--udp", "70000"), "expected a UDP port in 1..65535"),
        (("--param", "LAND_SPEED=999"), "LAND_SPEED must be in"),
        (("--home", "95,0,0,0"), "expected LAT,LON,ALT,YAW"),
        (("--instance", "101"), "--instance must be in 0..100"),
        (("--world", "mars"), "mars"),
    ],
)
def test_bad_command_lines_exit_non_zero_with_a_reason(args, reason) -> None:
    """In process (``main(argv)``): the status and the reason; nothing is bound, nothing runs."""
    run = run_main(cli.main, *args)
    assert run.returncode == 2 and reason in run.stderr, run.stderr
