"""MAVSDK-Python 4 (the native binding, from the test extras) as the ground station of a real vehicle process:
health, a mission uploaded and flown, goto_location, return_to_launch."""

from __future__ import annotations

import contextlib
import math
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from pymavlink import mavutil

from autopilot import frames
from tests.e2e.conftest import wait_for_line

pytestmark = pytest.mark.subprocess  # a vehicle process and mavsdk_server

mavsdk = pytest.importorskip("mavsdk", minversion="4.1")

HOME = (35.7126, 139.7620, 40.0)


SPEEDUP = 10.0


class VehicleClock:
    """The vehicle's own clock, read from the SYSTEM_TIME it streams to its ``--udp`` destination (this socket):
    MAVSDK's waits are bounded in vehicle time, so a loaded machine, which slows the vehicle too, does not fail them."""

    def __init__(self) -> None:
        self.link = mavutil.mavlink_connection("udpin:127.0.0.1:0")
        self.port = self.link.port.getsockname()[1]

    def now_s(self) -> float:
        """The vehicle's latest time since boot [s], after reading all it sent (waiting up to 0.1 wall s for it);
        pymavlink keeps the latest message of each type in ``link.messages``."""
        message = self.link.recv_match(blocking=True, timeout=0.1)
        while message is not None:
            message = self.link.recv_match(blocking=False)
        latest = self.link.messages.get("SYSTEM_TIME")
        return latest.time_boot_ms / 1000.0 if latest is not None else 0.0

    def until(self, condition, timeout_s: float, what: str) -> None:
        """Poll a MAVSDK getter until ``condition()`` (MAVSDK's blocking API has no wait of its own), for at most
        ``timeout_s`` × the speedup of vehicle time."""
        deadline_s = self.now_s() + timeout_s * SPEEDUP
        while not condition():
            if self.now_s() > deadline_s:
                raise AssertionError(f"timed out after {timeout_s * SPEEDUP:g} s of vehicle time waiting for {what}")

    def ready_to_arm(self, timeout_s: float = 60.0) -> None:
        """Until SYS_STATUS says the pre-arm checks pass (MAV_SYS_STATUS_PREARM_CHECK healthy: the EKF has aligned),
        within ``timeout_s`` × the speedup of vehicle time; MAVSDK's health_all_ok can come first."""
        bit = mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK
        deadline_s = self.now_s() + timeout_s * SPEEDUP
        while not ((status := self.link.messages.get("SYS_STATUS")) and status.onboard_control_sensors_health & bit):
            if self.now_s() > deadline_s:
                raise AssertionError(f"the pre-arm checks did not pass within {timeout_s * SPEEDUP:g} s")

    def close(self) -> None:
        self.link.close()


@contextlib.contextmanager
def _vehicle_and_mavsdk(tmp_path: Path, *extra: str):
    """A vehicle process (``extra`` arguments added) and a MAVSDK system connected to it, once its readiness line has
    come; yields (system, the vehicle's log path, its :class:`VehicleClock`). Both are shut down after, and the
    vehicle must exit 0."""
    clock = VehicleClock()  # the vehicle's --udp destination: its clock
    log = tmp_path / "sitl.log"
    command = [sys.executable, "-m", "sitl.mavlink", "--udp", str(clock.port), "--local-port", "0", "--tcp", "0"]
    command += ["--speedup", f"{SPEEDUP:g}", "--log-level", "info", "--log-dir", str(tmp_path / "logs"), *extra]
    with open(log, "w") as stderr:  # the child keeps its own descriptor
        vehicle = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=stderr, text=True)
    system_of = None
    try:
        ready = wait_for_line(vehicle, vehicle.stdout, "sitl-tiltrotor ready", log)
        port = int(ready.split("udp 127.0.0.1:")[1].split(",")[0])
        system_of = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
        # MAVSDK talks first (udpout), so the vehicle answers it on the address it came from.
        assert system_of.add_any_connection(f"udpout://127.0.0.1:{port}") == mavsdk.ConnectionResult.SUCCESS
        system = system_of.first_autopilot(60.0)
        assert system is not None and system.autopilot_type() == mavsdk.Autopilot.ARDUPILOT
        yield system, log, clock
    finally:
        if system_of is not None:
            system_of.destroy()
        vehicle.terminate()
        clock.close()
        assert vehicle.wait(timeout=30) == 0


@pytest.mark.long
def test_mavsdk_flies_a_mission_goes_to_a_location_and_returns(tmp_path: Path) -> None:
    """health_all_ok once the EKF has aligned; upload_mission, arm, takeoff, start_mission (MAVSDK's Mission plugin
    does not add ArduPilot's home item 0, so the plan's first item is a placeholder, as it is for ArduPilot);
    goto_location; return_to_launch lands within 1 m of home and disarms; log_files lists and downloads its log; a GPS
    outage (SIM_GPS1_ENABLE = 0) turns health().is_global_position_ok false, and back."""
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.log_files import LogFiles, LogFilesResult
    from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
    from mavsdk.plugins.telemetry import Telemetry

    with _vehicle_and_mavsdk(tmp_path) as (system, _, clock):
        until = clock.until
        telemetry, action, mission = Telemetry(system), Action(system), Mission(system)
        until(telemetry.health_all_ok, 60.0, "health_all_ok")
        corners = [(0.0, 0.0), (12.0, 0.0), (12.0, 12.0), (0.0, 12.0)]  # the first: ArduPilot's home slot
        items = []
        for north, east in corners:
            lat, lon = frames.global_from_local(HOME[0], HOME[1], north, east)
            items.append(
                MissionItem(
                    latitude_deg=lat,
                    longitude_deg=lon,
                    relative_altitude_m=6.0,
                    speed_m_s=4.0,
                    is_fly_through=False,
                    acceptance_radius_m=1.0,
                )
            )
        mission.upload_mission(MissionPlan(items))
        clock.ready_to_arm()
        action.arm()
        action.set_takeoff_altitude(6.0)
        action.takeoff()
        until(lambda: telemetry.position().relative_altitude_m > 5.5, 60.0, "the takeoff")
        mission.start_mission()
        until(mission.is_mission_finished, 120.0, "the mission's end")
        position = telemetry.position()
        north, east = frames.local_from_global(HOME[0], HOME[1], position.latitude_deg, position.longitude_deg)
        assert math.hypot(north - 0.0, east - 12.0) < 1.5  # at the last corner
        lat, lon = frames.global_from_local(HOME[0], HOME[1], 6.0, 4.0)
        action.goto_location(lat, lon, HOME[2] + 5.0, 0.0)  # absolute altitude, as MAVSDK's API takes it

        def near_goal() -> bool:
            p = telemetry.position()
            n, e = frames.local_from_global(HOME[0], HOME[1], p.latitude_deg, p.longitude_deg)
            return math.hypot(n - 6.0, e - 4.0) < 0.5 and abs(p.relative_altitude_m - 5.0) < 0.5

        until(near_goal, 60.0, "goto_location's point")
        action.return_to_launch()
        until(lambda: not telemetry.armed(), 120.0, "landing and disarm")
        position = telemetry.position()
        north, east = frames.local_from_global(HOME[0], HOME[1], position.latitude_deg, position.longitude_deg)
        assert math.hypot(north, east) < 1.0
        # MAVSDK's in_air comes from EXTENDED_SYS_STATE (1 Hz), armed from HEARTBEAT: one may arrive before the other.
        until(lambda: not telemetry.in_air(), 10.0, "EXTENDED_SYS_STATE on the ground")
        # log_files: the flight just flown, downloaded and read back as a tlog
        log_files = LogFiles(system)  # one instance: it downloads the entries it listed
        entries = log_files.get_entries()
        assert [e.id for e in entries] == [1] and entries[0].size_bytes > 1000
        done = threading.Event()
        outcome = {}

        def progress(result, data, _user) -> None:
            outcome["result"] = result
            if result != LogFilesResult.NEXT:
                done.set()

        path = tmp_path / "downloaded.tlog"
        log_files.download_log_file_async(entries[0], str(path), progress)
        assert done.wait(60.0) and outcome["result"] == LogFilesResult.SUCCESS
        assert path.stat().st_size == entries[0].size_bytes
        log = mavutil.mavlink_connection(str(path))
        texts = []
        while (message := log.recv_match(type="STATUSTEXT")) is not None:
            texts.append(message.text)
        assert "Land complete, disarming" in texts
        # a GPS outage on the ground: MAVSDK's health follows SYS_STATUS and EKF_STATUS_REPORT, and comes back
        from mavsdk.plugins.param import Param

        params = Param(system)
        params.set_param_int("SIM_GPS1_ENABLE", 0)
        until(lambda: not telemetry.health().is_global_position_ok, 30.0, "is_global_position_ok false")
        assert not telemetry.health_all_ok()
        params.set_param_int("SIM_GPS1_ENABLE", 1)
        until(lambda: telemetry.health().is_global_position_ok, 60.0, "is_global_position_ok again")


def test_a_mavsdk_mission_with_a_loiter_a_photo_and_a_gimbal_pitch_uploads_and_flies(tmp_path: Path) -> None:
    """MAVSDK's Mission items with loiter_time_s, camera_action TAKE_PHOTO and gimbal_pitch_deg upload as the
    commands MAVSDK makes of them (a delay, a camera item, a gimbal item): ACCEPTED (main refused the whole upload as
    UNSUPPORTED), and flown to the end; the camera and gimbal items are skipped with a STATUSTEXT."""
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
    from mavsdk.plugins.telemetry import Telemetry

    with _vehicle_and_mavsdk(tmp_path, "--nav", "truth") as (system, log, clock):
        until = clock.until
        telemetry, action, mission = Telemetry(system), Action(system), Mission(system)
        until(telemetry.health_all_ok, 60.0, "health_all_ok")
        items = []
        for north, east, extra in (
            (0.0, 0.0, {}),  # ArduPilot's home slot
            (8.0, 0.0, {"loiter_time_s": 2.0, "camera_action": MissionItem.CameraAction.TAKE_PHOTO}),
            (8.0, 8.0, {"gimbal_pitch_deg": -45.0}),
        ):
            lat, lon = frames.global_from_local(HOME[0], HOME[1], north, east)
            items.append(
                MissionItem(
                    latitude_deg=lat,
                    longitude_deg=lon,
                    relative_altitude_m=6.0,
                    speed_m_s=4.0,
                    is_fly_through=False,
                    acceptance_radius_m=1.0,
                    **extra,
                )
            )
        mission.upload_mission(MissionPlan(items))  # raises MissionError unless ACCEPTED
        clock.ready_to_arm()
        action.arm()
        action.set_takeoff_altitude(6.0)
        action.takeoff()
        until(lambda: telemetry.position().relative_altitude_m > 5.5, 60.0, "the takeoff")
        mission.start_mission()
        until(mission.is_mission_finished, 120.0, "the mission's end")
        position = telemetry.position()
        north, east = frames.local_from_global(HOME[0], HOME[1], position.latitude_deg, position.longitude_deg)
        assert math.hypot(north - 8.0, east - 8.0) < 1.5  # at the last item
    assert "not acted on" in log.read_text()  # the camera and gimbal items, skipped with a STATUSTEXT (logged)


def test_mavsdk_sees_param_set_answered_as_ardupilot_answers_it(tmp_path: Path) -> None:
    """MAVSDK's Param plugin: a value out of range succeeds (stored and echoed as sent, as ArduPilot's answer; main
    echoed the old value and MAVSDK timed out) and reads back as sent while the vehicle flies it constrained and says
    so; the standard parameters read with ArduPilot's values and types (a read-only one refused is a MAVSDK timeout,
    as on ArduPilot: tests/e2e/test_sitl_process.py shows its answer with pymavlink)."""
    from mavsdk.plugins.param import Param

    with _vehicle_and_mavsdk(tmp_path, "--params", str(tmp_path / "vehicle.parm")) as (system, log, clock):
        until = clock.until
        params = Param(system)
        params.set_param_int("LAND_SPEED", 999)
        assert params.get_param_int("LAND_SPEED") == 999
        until(lambda: "LAND_SPEED 999 out of range: flying 200" in log.read_text(), 10.0, "the warning")
        assert (tmp_path / "vehicle.parm").read_text() == "LAND_SPEED 999\nSTAT_BOOTCNT 1\n"  # and the boot count
        params.set_param_float("WPNAV_SPEED", 5.0)  # below WPNAV_SPEED's 20: flown at 20
        assert params.get_param_float("WPNAV_SPEED") == pytest.approx(5.0)
        assert params.get_param_int("FRAME_CLASS") == 1 and params.get_param_int("FRAME_TYPE") == 0
        assert params.get_param_int("SYSID_THISMAV") == 1 and params.get_param_int("ARMING_CHECK") == 1
        assert params.get_param_int("BATT_MONITOR") == 4 and params.get_param_int("MIS_RESTART") == 0
