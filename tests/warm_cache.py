"""Run as ``python -m tests.warm_cache``: compile (or load) the flight kernels into the numba cache once, before the
suite's xdist workers fan out (``tests/conftest.py``), so that no two workers compile the same kernel at the same time
on an empty cache. It warms what nearly every tier flies: the vehicle on each navigation source, as
``sitl-tiltrotor`` warms itself before its readiness line (:meth:`VehicleProcess.warm_up`), and the in-process flight
of ``tiltrotor-sim fly``, the gait analysis and the open-loop integrator. Prints one line of seconds per part."""

from __future__ import annotations

import contextlib
import io
import sys
import tempfile
import time

from autopilot.gaits import load_gait
from autopilot.singularity import analyze_gait
from sitl.closed_loop import fly
from sitl.mavlink.cli import assemble, build_parser
from sitl.offline import sim_cli


def _vehicle(nav: str, log_dir: str) -> None:
    argv = ["--nav", nav, "--udp", "9", "--local-port", "0", "--no-tcp", "--log-dir", log_dir]
    assembly = assemble(build_parser().parse_args(argv))
    try:
        assembly.process.warm_up()
    finally:
        assembly.process.close_logs()
        assembly.link.close()


def main() -> int:
    parts: list[str] = []
    with tempfile.TemporaryDirectory() as log_dir:
        for nav in ("truth", "ekf"):
            start = time.monotonic()
            _vehicle(nav, log_dir)
            parts.append(f"vehicle {nav} {time.monotonic() - start:.1f} s")
    start = time.monotonic()
    fly(load_gait("walk").with_scale(3), "circle", duration_s=0.01)
    analyze_gait(load_gait("walk"))  # the singularity analysis' own kernels
    with contextlib.redirect_stdout(io.StringIO()):
        sim_cli.main(["openloop", "--duration", "0.01", "--json"])  # the open-loop integrator
    parts.append(f"fly, analysis, open loop {time.monotonic() - start:.1f} s")
    print("warm_cache: " + ", ".join(parts), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
