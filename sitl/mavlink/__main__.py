"""``python -m sitl.mavlink``: the vehicle process (same as ``sitl-tiltrotor``)."""

import sys

from sitl.mavlink.cli import main

sys.exit(main())
