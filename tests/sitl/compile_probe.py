"""Run as ``python -m tests.sitl.compile_probe NAV``: a fresh process that warms a vehicle up as ``sitl-tiltrotor``
does before its readiness line, then flies what a ground station can ask for (GUIDED position, velocity and
acceleration targets, a mission with every kind of leg, RTL, LAND, the cascade controller, a windy realistic world)
with every telemetry message encoded; prints, as JSON, every compiled function that gained a signature after the
warm-up (what would compile after the readiness line on a cold cache). Used by ``test_nothing_compiles_after_ready``.
"""

from __future__ import annotations

import gc
import json
import sys

from numba.core.dispatcher import Dispatcher
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.telemetry import ENCODERS, encode
from sitl.world import load_world
from tests.sitl.inprocess import InProcessVehicle

M = mavlink2


def _signatures() -> dict[str, int]:
    return {
        f"{d.py_func.__module__}.{d.py_func.__qualname__}": len(d.overloads)
        for d in gc.get_objects()
        if isinstance(d, Dispatcher)
    }


def _grown(before: dict[str, int], after: dict[str, int]) -> dict[str, int]:
    """The functions that gained signatures from ``before`` to ``after``, and how many."""
    return {name: after[name] - before.get(name, 0) for name in after if after[name] > before.get(name, 0)}


def _mission(vehicle: InProcessVehicle) -> None:
    """Upload takeoff, waypoint, LOITER_TURNS, NAV_DELAY and RTL items over the mission protocol."""
    home = vehicle.process.home
    lat, lon = int(home.lat_deg * 1e7), int(home.lon_deg * 1e7)
    items = [
        (M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, 0, lat, lon, home.alt_m),
        (M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, 0, 0, 0, 6.0),
        (M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, 0, lat + 900, lon, 6.0),
        (M.MAV_CMD_NAV_LOITER_TURNS, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, 1, lat + 900, lon, 6.0),
        (M.MAV_CMD_NAV_DELAY, M.MAV_FRAME_MISSION, 1, 0, 0, 0.0),
        (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_FRAME_MISSION, 0, 0, 0, 0.0),
    ]
    vehicle.send(M.MAVLink_mission_count_message(1, 1, len(items), M.MAV_MISSION_TYPE_MISSION))
    for seq, (command, frame, p1, x, y, z) in enumerate(items):
        vehicle.run(0.05)
        vehicle.send(
            M.MAVLink_mission_item_int_message(
                1, 1, seq, frame, command, 0, 1, p1, 0, 3.0, 0, x, y, z, M.MAV_MISSION_TYPE_MISSION
            )
        )
    vehicle.run(0.1)


def main(nav: str) -> None:
    vehicle = InProcessVehicle.start(nav=nav, world=load_world("realistic"), SIM_WIND_SPD=3.0)
    process = vehicle.process
    process.warm_up()
    before = _signatures()
    vehicle.take_off(4.0)
    for kind in ("position", "velocity", "acceleration"):
        mask = {"position": 0b110111111000, "velocity": 0b110111000111, "acceleration": 0b110000111111}[kind]
        for _ in range(10):
            vehicle.send(
                M.MAVLink_set_position_target_local_ned_message(
                    0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, 3.0, 1.0, -4.0, 0.5, 0.2, 0.0, 0.2, 0.1, 0.0, 0.0, 0.0
                )
            )
            vehicle.run(0.1)
    _mission(vehicle)
    assert vehicle.command(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    vehicle.run(40.0)
    assert vehicle.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 9) == M.MAV_RESULT_ACCEPTED
    while process.modes.armed:  # LAND: touchdown and disarm
        vehicle.run(1.0)
        assert vehicle.time_s < 400.0, "LAND never disarmed"
    flown_fl = _signatures()
    vehicle.send(M.MAVLink_param_set_message(1, 1, b"CTRL_TYPE", 1.0, M.MAV_PARAM_TYPE_INT32))
    vehicle.run(1.0)
    # The loop is compiled per controller: setting CTRL_TYPE loads the cascade's at once, on the ground (its own
    # warm-up); what counts is that nothing compiles in the flight after it.
    texts = [m.text for m in vehicle.received if m.get_type() == "STATUSTEXT"]
    assert "CTRL_TYPE: controller cascade loaded" in texts, texts[-5:]
    loaded_cascade = _signatures()
    vehicle.take_off(3.0)  # the cascade
    for message_id in ENCODERS:
        encode(message_id, process.view())
    after = _signatures()
    grown = _grown(before, flown_fl) | _grown(loaded_cascade, after)
    print(json.dumps({"grown": grown, "flew_s": round(vehicle.time_s, 1), "armed": process.modes.armed}))
    vehicle.close()


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "ekf")
