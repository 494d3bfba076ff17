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

import numpy as np

from autopilot.controller import CONTROLLERS, ControlChoice
from autopilot.estimator import estimator_step
from autopilot.gaits import load_gait
from autopilot.kernel import kernel
from autopilot.parameter_table import build_configuration
from autopilot.singularity import analyze_gait
from autopilot.targets import hold
from sitl.closed_loop import FlightConfig, fly
from sitl.loop_kernels import FLY, _log_estimator, _tick_control_and_step, _tick_inputs
from sitl.loop_types import LoopNoise, new_loop_log
from sitl.mavlink.cli import assemble, build_parser
from sitl.offline import sim_cli
from sitl.sensors import encoder_reading, sample_sensors
from sitl.simulated_vehicle import SimulatedVehicle

# The two halves of a tick, each compiled by one of the two warm-up processes first: the one warming the vehicle on
# the truth compiles the autopilot and the integrator (the second half), the one on the EKF the world, the gait, the
# servos, the sensors and the filter (the first half and the EKF's own stages). Each then compiles its vehicle's
# kernel, and finds the other's half in the cache instead of compiling it too.


@kernel
def _second_half(setup, memory, log, state, k, t, spool_speed_rad_s):  # type: ignore[no-untyped-def]
    return _tick_control_and_step(setup, memory, log, state, k, t, spool_speed_rad_s)


@kernel
def _first_half_on_the_ekf(setup, memory, log, state, reference, noise, k, t):  # type: ignore[no-untyped-def]
    _tick_inputs(setup, memory, state, reference, noise, k, t)
    encoder_reading(setup.sensors, noise.sensors[k], memory.scratch.measured[0])
    sample_sensors(
        setup.sensors, memory.sensors, state, setup.plant.gravity_m_s2, t, noise.sensors[k], memory.scratch.meas
    )
    estimator_step(setup.estimator, memory.estimator, memory.scratch.meas, memory.nav)
    _log_estimator(memory, log, k)


def _half(nav: str) -> None:
    """Compile this process's half of a tick on a throwaway vehicle (one tick of it runs)."""
    vehicle = SimulatedVehicle(build_configuration({}), 150.0, nav=nav)
    setup, memory, state = vehicle._setup, vehicle._memory, vehicle._state
    log = new_loop_log(1, 1, 1, 0)
    if nav == "truth":
        _second_half(setup, memory, log, state, 0, 0.0, FLY)
    else:
        noise = LoopNoise(vehicle.world.noise(1), vehicle._sensor_noise(1))
        reference = hold(np.zeros(3), 0.0, 0.0).reference()
        _first_half_on_the_ekf(setup, memory, log, state, reference, noise, 0, 0.0)


def _vehicle(nav: str, log_dir: str) -> None:
    argv = ["--nav", nav, "--udp", "9", "--local-port", "0", "--no-tcp", "--log-dir", log_dir]
    assembly = assemble(build_parser().parse_args(argv))
    try:
        assembly.process.warm_up()
    finally:
        assembly.process.storage.close()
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
                for controller in CONTROLLERS:  # the loop is compiled per controller (autopilot.controllers)
                    choice = ControlChoice(controller=controller)
                    fly(load_gait("walk").with_scale(3), "circle", FlightConfig(choice=choice, duration_s=0.01))
                analyze_gait(load_gait("walk"))  # the singularity analysis' own kernels
                with contextlib.redirect_stdout(io.StringIO()):
                    sim_cli.main(["openloop", "--duration", "0.01", "--json"])  # the open-loop integrator
            else:
                _half(part)
                _vehicle(part, log_dir)
            report.append(f"{part} {time.monotonic() - start:.1f} s")
    print("warm_cache: " + ", ".join(report), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
