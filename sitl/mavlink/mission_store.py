"""The vehicle's stored lists (mission, fence, rally: ArduPilot's three MAV_MISSION_TYPEs), each with its protocol
(:class:`sitl.mavlink.missions.MissionProtocol`), and the ``--mission`` file the mission is kept in.

Item 0 of the mission is home (ArduPilot's); what the mode machine flies is the rest, as steps in the seed frame
(:func:`sitl.mavlink.missions.mission_steps`), and the fence's zones (:func:`sitl.mavlink.missions.fence_zones`).
"""

from __future__ import annotations

from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot.events import Event, Severity
from autopilot.fence import FenceZones
from autopilot.mission import MissionStep
from autopilot.modes import MISSION_MODES, ModeLogic
from sitl.mavlink.command_request import Datum
from sitl.mavlink.missions import (
    CAPACITY,
    MissionItem,
    MissionProtocol,
    Reply,
    fence_zones,
    mission_steps,
    rally_points,
    save_wpl,
)
from sitl.mavlink.params import ParameterStore
from sitl.mavlink.view import Home, MissionView

M = mavlink2
NAMES = {
    M.MAV_MISSION_TYPE_MISSION: "Mission",
    M.MAV_MISSION_TYPE_FENCE: "Fence",
    M.MAV_MISSION_TYPE_RALLY: "Rally",
}


class MissionStore:
    """The lists of one vehicle with home ``home``, the mission starting as ``mission``, kept in ``mission_file``
    (None: not kept); ``modes`` flies the mission and keeps to the fence (it is handed both whenever they change);
    ``parameters``' read-only MIS_TOTAL reports the mission's items, home included, as AP_Mission's does."""

    def __init__(
        self,
        home: Home,
        mission: tuple[MissionItem, ...],
        mission_file: Path | None,
        modes: ModeLogic,
        parameters: ParameterStore,
    ) -> None:
        self.home = home
        self.modes = modes
        self.parameters = parameters
        self.mission_file = mission_file
        self.protocols = {t: MissionProtocol(t) for t in CAPACITY}
        self.protocols[M.MAV_MISSION_TYPE_MISSION].items = mission
        self.hand_over()

    def hand_over(self) -> None:
        """Item 0 from home as it is now, the mission (as steps), the fence's zones and the rally points to the mode
        machine; again whenever home moves, since the RELATIVE_ALT items are above home (AP_Mission reads them when it
        flies them)."""
        north, east = float(self.modes.home_m[0]), -float(self.modes.home_m[1])
        lat, lon = self.home.to_global(north, east)
        self.protocols[M.MAV_MISSION_TYPE_MISSION].home = MissionItem(
            0,
            M.MAV_FRAME_GLOBAL,
            M.MAV_CMD_NAV_WAYPOINT,
            x=int(round(lat * 1e7)),
            y=int(round(lon * 1e7)),
            z=self.home.alt_m + float(self.modes.home_m[2]),
        )
        self.modes.mission_changed(self.steps())
        self.modes.fence_zones = self.zones()
        datum = Datum(self.home.alt_m, float(self.modes.home_m[2]))
        rally = self.protocols[M.MAV_MISSION_TYPE_RALLY].items
        self.modes.rally_points_m = rally_points(rally, self.home.lat_deg, self.home.lon_deg, datum)
        self.parameters.values["MIS_TOTAL"] = float(self.protocols[M.MAV_MISSION_TYPE_MISSION].count)
        self.parameters.values["RALLY_TOTAL"] = float(len(rally))

    def steps(self) -> tuple[MissionStep, ...]:
        """The mission as the executor's steps (seed frame)."""
        home, datum = self.home, Datum(self.home.alt_m, float(self.modes.home_m[2]))
        return mission_steps(self.protocols[M.MAV_MISSION_TYPE_MISSION].items, home.lat_deg, home.lon_deg, datum)

    def view(self, current: int) -> MissionView:
        """MISSION_CURRENT's view with item ``current`` the one flown (the process's, set by AUTO and the commands)."""
        modes = self.modes
        flying = modes.mode in MISSION_MODES and modes.flying
        count = self.protocols[M.MAV_MISSION_TYPE_MISSION].count
        return MissionView(current, count, flying, modes.mission_finished)

    def zones(self) -> FenceZones:
        """The fence's zones (seed frame)."""
        return fence_zones(self.protocols[M.MAV_MISSION_TYPE_FENCE].items, self.home.lat_deg, self.home.lon_deg)

    def timeouts(self, now_wall_s: float) -> list[Reply]:
        """What the uploads in progress send again or give up with, at wall time ``now_wall_s``."""
        return [reply for p in self.protocols.values() if p.receiving for reply in p.update(now_wall_s)]

    def store(self) -> list[Event]:
        """Take every list an upload or a clear changed: hand the mission and the fence to the mode machine, write the
        mission file (durably); what to tell the operator."""
        flown_changed, notices = False, []
        for protocol in self.protocols.values():
            if not protocol.changed:
                continue
            protocol.changed = False
            flown_changed = True  # the mission, the fence and the rally points are all flown
            if protocol.mission_type == M.MAV_MISSION_TYPE_MISSION and self.mission_file is not None:
                try:
                    save_wpl(self.mission_file, protocol.items)
                except OSError as error:
                    notices.append(Event(f"Mission not saved: {error.strerror}", Severity.WARNING))
            notices.append(Event(f"{NAMES[protocol.mission_type]}: {len(protocol.items)} items stored"))
        if flown_changed:
            self.hand_over()
        return notices
