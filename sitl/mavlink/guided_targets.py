"""SET_POSITION_TARGET_LOCAL_NED and SET_POSITION_TARGET_GLOBAL_INT: GUIDED targets, decoded by
:mod:`sitl.mavlink.target_decoding` and handed to the mode machine (:meth:`autopilot.modes.ModeLogic.set_target`).

A target that gives no GUIDED sub-mode, or in a frame this vehicle does not fly, stops the vehicle where it is and
says so, as ArduPilot's GUIDED does; a target the mode machine refuses as invalid is said, one it ignores for now (not
GUIDED, not flying) is not, as ArduPilot.
"""

from __future__ import annotations

import logging

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot.events import RefusalKind
from autopilot.modes import Mode
from autopilot.targets import TargetRequest
from sitl.mavlink.command_request import RELATIVE_FRAMES, Location
from sitl.mavlink.conventions import MAV_SEVERITY
from sitl.mavlink.face import VehicleFace, datum_of
from sitl.mavlink.link import Peer
from sitl.mavlink.target_decoding import UnsupportedFrame, global_target_request, local_target_request

LOG = logging.getLogger("sitl")
M = mavlink2
#: A target stamped with the vehicle's clock (time_boot_ms) within this of now is valid at its stamp [s].
STAMP_WINDOW_S = 2.0


def stop_guided(vehicle: VehicleFace, reason: str) -> None:
    """ArduPilot's answer to a target it cannot use: in GUIDED flight, stop and hold where the target is."""
    vehicle.statustext(reason, M.MAV_SEVERITY_WARNING)
    if vehicle.modes.mode == Mode.GUIDED and vehicle.modes.flying:
        vehicle.modes.stop(vehicle.time_s)


def fly_target(vehicle: VehicleFace, message: mavlink2.MAVLink_message, request: TargetRequest) -> None:
    """Hand a decoded target to the mode machine, valid at the message's own time when it carries the vehicle's
    clock (time_boot_ms within ``STAMP_WINDOW_S``), so that link and client latency do not delay a moving reference."""
    if request.kind() is None:
        stop_guided(vehicle, f"target type_mask 0x{message.type_mask:04X} gives no GUIDED sub-mode: stopping")
        return
    now = vehicle.time_s
    stamp = getattr(message, "time_boot_ms", 0) / 1000.0
    valid_at = stamp if 0.0 < stamp <= now and now - stamp < STAMP_WINDOW_S else now
    refusal = vehicle.modes.set_target(request, valid_at, vehicle.position_m(), vehicle.velocity_m_s())
    if refusal is not None and refusal.kind is RefusalKind.INVALID:
        vehicle.statustext(refusal.text, MAV_SEVERITY[refusal.severity])
    elif refusal is not None:  # not now (not GUIDED, not flying): as ArduPilot, silently
        LOG.debug("%s", refusal.text)


def on_set_position_target_local_ned(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    view = vehicle.view()
    try:
        request = local_target_request(
            m.type_mask,
            m.coordinate_frame,
            np.array([m.x, m.y, m.z]),
            np.array([m.vx, m.vy, m.vz]),
            np.array([m.afx, m.afy, m.afz]),
            m.yaw,
            m.yaw_rate,
            view.pose.position_ned_m,
            float(view.pose.rpy_ned_rad[2]),
        )
    except UnsupportedFrame as error:
        stop_guided(vehicle, f"{error}: stopping")
        return
    fly_target(vehicle, m, request)


def on_set_position_target_global_int(vehicle: VehicleFace, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if m.coordinate_frame not in (M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL, *RELATIVE_FRAMES):
        stop_guided(vehicle, f"target frame {m.coordinate_frame} not supported: stopping")
        return
    location = Location.from_int(float(m.lat_int), float(m.lon_int), m.alt, m.coordinate_frame, datum_of(vehicle))
    north, east = vehicle.home.to_local(location.lat_deg, location.lon_deg)
    request = global_target_request(
        m.type_mask,
        np.array([north, east, -location.alt_m]),
        np.array([m.vx, m.vy, m.vz]),
        np.array([m.afx, m.afy, m.afz]),
        m.yaw,
        m.yaw_rate,
    )
    fly_target(vehicle, m, request)
