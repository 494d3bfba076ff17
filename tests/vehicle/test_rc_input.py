"""The pilot's input over MAVLink, on the stepped vehicle (its wall clock is the stepped one, so RC_OVERRIDE_TIME runs
exactly): RC_CHANNELS_OVERRIDE and MANUAL_CONTROL from SYSID_MYGCS set the channels RC_CHANNELS reports, another
system's are ignored, an override expires after RC_OVERRIDE_TIME, and SIM_RC_FAIL takes the receiver's pulses or
centres it with the throttle low, as ArduPilot SITL's."""

from __future__ import annotations

from pathlib import Path

from pymavlink import mavutil

from tests.vehicle.stepped import start_stepped

MAV = mavutil.mavlink
KEEP = [65535] * 7 + [0] * 10  # channels 2–18 as they are


def _rc(sitl):
    """RC_CHANNELS asked for now (REQUEST_MESSAGE), as a ground station reads it."""
    assert sitl.command(MAV.MAV_CMD_REQUEST_MESSAGE, MAV.MAVLINK_MSG_ID_RC_CHANNELS).result == MAV.MAV_RESULT_ACCEPTED
    return sitl.link.messages["RC_CHANNELS"]  # sent just before its ACK


def test_overrides_and_manual_control_set_the_channels_rc_channels_reports(tmp_path: Path) -> None:
    sitl = start_stepped(tmp_path, "--nav", "truth")
    try:
        rc = _rc(sitl)
        assert (rc.chancount, rc.chan1_raw, rc.chan3_raw) == (16, 1500, 1000)  # the transmitter at rest
        sitl.link.mav.rc_channels_override_send(1, 1, 1700, *KEEP)
        sitl.run(0.2)
        assert _rc(sitl).chan1_raw == 1700
        other = sitl.link.mav.srcSystem
        sitl.link.mav.srcSystem = 200  # not SYSID_MYGCS: ignored, as ArduPilot's
        sitl.link.mav.rc_channels_override_send(1, 1, 1200, *KEEP)
        sitl.run(0.2)
        sitl.link.mav.srcSystem = other
        assert _rc(sitl).chan1_raw == 1700
        sitl.run(3.1 * sitl.speedup)  # RC_OVERRIDE_TIME (3 s of wall time) passes: the receiver's value again
        assert _rc(sitl).chan1_raw == 1500
        sitl.link.mav.manual_control_send(1, 1000, -1000, 500, 0, 0)  # x forward, y left, half throttle
        sitl.run(0.2)
        rc = _rc(sitl)
        assert [rc.chan1_raw, rc.chan2_raw, rc.chan3_raw, rc.chan4_raw] == [1100, 1100, 1500, 1500]
    finally:
        sitl.stop()


def test_sim_rc_fail_takes_the_pulses_or_centres_the_sticks_with_the_throttle_low(tmp_path: Path) -> None:
    sitl = start_stepped(tmp_path, "--nav", "truth")
    try:
        assert sitl.set_param("SIM_RC_FAIL", 1).param_value == 1
        rc = _rc(sitl)
        assert rc.chancount == 0 and rc.chan1_raw == 65535  # no pulses, no override: no RC input
        sitl.link.mav.rc_channels_override_send(1, 1, 1600, *KEEP)
        sitl.run(0.2)
        rc = _rc(sitl)
        assert rc.chancount == 16 and rc.chan1_raw == 1600 and rc.chan2_raw == 0  # only what the GCS holds
        assert sitl.set_param("SIM_RC_FAIL", 2).param_value == 2
        rc = _rc(sitl)
        assert [rc.chan2_raw, rc.chan3_raw, rc.chan4_raw] == [1500, 950, 1500]
    finally:
        sitl.stop()
