"""Run as ``python -m tests.warm_cache``: compile (or load) the flight kernels into the numba cache once, before the
suite's xdist workers fan out (``tests/conftest.py``), so that no two workers compile the same kernel at the same time
on an empty cache. It warms what nearly every tier flies: the vehicle on each navigation source, as
``sitl-tiltrotor`` warms itself before its readiness line (:meth:`VehicleProcess.warm_up`), and the in-process flight
of ``tiltrotor-sim fly``, the gait analysis and the open-loop integrator. ``python -m tests.warm_cache PART...`` warms
some of them (the suite runs two such processes at once, one per core). Prints one line of seconds per part."""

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


PARTS = ("truth", "ekf", "offline")


def main(argv: list[str] | None = None) -> int:
    """Warm the parts named in ``argv`` (default all): ``truth`` and ``ekf`` (the vehicle on each), ``offline`` (an
    in-process flight, the gait analysis, the open-loop integrator)."""
    parts = list(argv if argv is not None else sys.argv[1:]) or list(PARTS)
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        print(f"warm_cache: unknown parts {unknown}; known: {', '.join(PARTS)}", file=sys.stderr)
        return 2
    report: list[str] = []
    with tempfile.TemporaryDirectory() as log_dir:
        for part in parts:
            start = time.monotonic()
            if part == "offline":
                fly(load_gait("walk").with_scale(3), "circle", duration_s=0.01)
                analyze_gait(load_gait("walk"))  # the singularity analysis' own kernels
                with contextlib.redirect_stdout(io.StringIO()):
                    sim_cli.main(["openloop", "--duration", "0.01", "--json"])  # the open-loop integrator
            else:
                _vehicle(part, log_dir)
            report.append(f"{part} {time.monotonic() - start:.1f} s")
    print("warm_cache: " + ", ".join(report), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
