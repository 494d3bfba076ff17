"""gcs-fly's takeoff and landing end on the vehicle's state (POSITION_TARGET_LOCAL_NED, HEARTBEAT,
EXTENDED_SYS_STATE), not on its wording: on the stepped vehicle, with every STATUSTEXT withheld from gcs-fly's link."""

from __future__ import annotations

from pymavlink import mavutil

from autopilot.modes import Mode
from gcs_scripts import fly

MAV = mavutil.mavlink


class _Deaf(list):
    """A text list that keeps nothing: the ground station hears no STATUSTEXT."""

    def append(self, text: str) -> None:
        pass


def test_gcs_fly_takes_off_and_lands_without_hearing_a_word(sitl) -> None:
    link = sitl.vehicle
    link.texts = _Deaf()
    link.request_streams(fly.fly_streams(recording=False))
    said: list[str] = []
    fly._take_off(link, 3.0, said.append)
    assert said == ["armed", "took off to 3 m"]
    assert link.wait("LOCAL_POSITION_NED", lambda m: abs(m.z + 3.0) < 0.1, 60.0).z < -2.9  # NED: up is −z
    link.set_mode(Mode.BRAKE, "BRAKE")
    link.command(MAV.MAV_CMD_NAV_LAND, what="land")
    fly._wait_landed(link, 120.0)
    beat = link.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1, 10.0)
    assert not beat.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED and not link.texts
