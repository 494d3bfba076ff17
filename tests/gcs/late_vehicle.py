"""A stand-in for ``sitl-tiltrotor`` that becomes ready late: ``late_vehicle.py DELAY_S VEHICLE-FLAGS...``.

It waits ``DELAY_S`` seconds, as a first run's compile would, then becomes the real vehicle process with the flags it
was given (exec: same pid, the readiness line comes from the vehicle itself)."""

import os
import sys
import time

time.sleep(float(sys.argv[1]))
os.execv(sys.executable, [sys.executable, "-m", "sitl.mavlink", *sys.argv[2:]])
