"""Missions flown in AUTO and RTL by the vehicle in process (:mod:`tests.vehicle.stepped`), uploaded with pymavlink's
mavwp loader over UDP."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pymavlink import mavutil, mavwp

from autopilot import frames
from gcs_scripts import plan as gcs_plan
from tests.vehicle.stepped import start_stepped
from tests.vehicle.test_over_mavlink import _upload_wpl

MAV = mavutil.mavlink
HOME = (35.7126, 139.7620, 40.0)
CORNERS_NE_M = [(20.0, 0.0), (20.0, 20.0), (0.0, 20.0), (0.0, 10.0)]


def _wpl(points_ne_m: list[tuple[float, float]], altitude_m: float = 10.0, finish: str = "rtl") -> str:
    """Home, NAV_TAKEOFF, a waypoint at each point (north, east of home) and then NAV_RETURN_TO_LAUNCH (``finish``
    "rtl") or NAV_LAND at the last point ("land")."""
    lines = [
        "QGC WPL 110",
        f"0\t1\t0\t16\t0\t0\t0\t0\t{HOME[0]:.7f}\t{HOME[1]:.7f}\t{HOME[2]:.6f}\t1",
        f"1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t{altitude_m:.6f}\t1",
    ]
    for seq, (north, east) in enumerate(points_ne_m, start=2):
        lat, lon = frames.global_from_local(HOME[0], HOME[1], north, east)
        lines.append(f"{seq}\t0\t3\t16\t0\t0\t0\t0\t{lat:.7f}\t{lon:.7f}\t{altitude_m:.6f}\t1")
    last = len(points_ne_m) + 2
    if finish == "land":
        lat, lon = frames.global_from_local(HOME[0], HOME[1], *points_ne_m[-1])
        lines.append(f"{last}\t0\t3\t21\t0\t0\t0\t0\t{lat:.7f}\t{lon:.7f}\t0\t1")
    else:
        lines.append(f"{last}\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1")
    return "\n".join(lines) + "\n"


def _square_wpl(altitude_m: float = 10.0) -> str:
    """Home, NAV_TAKEOFF, four waypoints of a 20 m square (north, east of home) and NAV_RETURN_TO_LAUNCH."""
    return _wpl(CORNERS_NE_M, altitude_m)


def test_a_square_mission_is_flown_in_auto_and_rtl_lands_at_home(tmp_path: Path) -> None:
    """MISSION_START from GUIDED on the ground: the vehicle takes off, passes every corner within WPNAV_RADIUS
    (MISSION_ITEM_REACHED for each, in order), returns and lands within 1 m of home, and disarms."""
    path = tmp_path / "square.waypoints"
    path.write_text(_square_wpl())
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == 7
    sitl = start_stepped(tmp_path, "--nav", "truth", speedup=20.0)
    try:
        assert _upload_wpl(sitl, loader) == MAV.MAV_MISSION_ACCEPTED
        for name, value in (
            ("WPNAV_SPEED", 400),
            ("WPNAV_RADIUS", 100),
            ("RTL_ALT", 1000),
            ("RTL_LOIT_TIME", 1000),
            ("LAND_SPEED", 100),
        ):
            assert sitl.set_param(name, value).param_value == value
        assert sitl.mode(4).result == MAV.MAV_RESULT_ACCEPTED
        assert sitl.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == MAV.MAV_RESULT_ACCEPTED
        assert sitl.command(MAV.MAV_CMD_MISSION_START, 0, 0).result == MAV.MAV_RESULT_ACCEPTED
        sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 3)  # AUTO
        closest = [math.inf] * len(CORNERS_NE_M)
        reached, states = [], set()
        while len(reached) < 6:  # the last one, RTL's, comes at touchdown
            message = sitl.wait(["LOCAL_POSITION_NED", "MISSION_ITEM_REACHED", "MISSION_CURRENT"], timeout=120)
            if message.get_type() == "MISSION_ITEM_REACHED":
                reached.append(message.seq)
            elif message.get_type() == "MISSION_CURRENT":
                states.add(message.mission_state)
            else:
                for i, (north, east) in enumerate(CORNERS_NE_M):
                    closest[i] = min(closest[i], math.dist((message.x, message.y, message.z), (north, east, -10.0)))
        sitl.wait_disarmed()
        assert MAV.MISSION_STATE_ACTIVE in states
        assert reached == [1, 2, 3, 4, 5, 6]
        assert max(closest) <= 1.0, closest  # WPNAV_RADIUS
        sitl.wait("HEARTBEAT", lambda m: not m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
        truth = sitl.wait("SIMSTATE")
        north, east = frames.local_from_global(HOME[0], HOME[1], truth.lat * 1e-7, truth.lng * 1e-7)
        print(
            f"closest approach to each corner [m]: {[round(c, 3) for c in closest]}; landed "
            f"{math.hypot(north, east):.3f} m from home"
        )
        assert math.hypot(north, east) < 1.0
    finally:
        assert sitl.stop() == 0


def test_rtl_from_guided_climbs_to_rtl_alt_flies_home_and_lands(tmp_path: Path) -> None:
    """MAV_CMD_NAV_RETURN_TO_LAUNCH from a GUIDED hover 12 m away at 4 m: RTL (6), a climb to RTL_ALT (8 m), home,
    landed and disarmed; on the vehicle's default EKF."""
    sitl = start_stepped(tmp_path, speedup=20.0)
    try:
        for name, value in (("RTL_ALT", 800), ("RTL_LOIT_TIME", 0), ("LAND_SPEED", 100)):
            assert sitl.set_param(name, value).param_value == value
        sitl.takeoff(4.0)
        sitl.goto_ned(12.0, 0.0, -4.0)
        sitl.wait("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (12.0, 0.0, -4.0)) < 0.3, 60)
        assert sitl.command(MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == MAV.MAV_RESULT_ACCEPTED
        sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 6)
        high = sitl.wait("LOCAL_POSITION_NED", lambda m: m.z < -7.7, timeout=60)
        assert high.x > 10.0  # climbed before going home
        sitl.wait_disarmed(timeout=120)
        landed = sitl.wait("LOCAL_POSITION_NED")
        assert math.hypot(landed.x, landed.y) < 1.5  # the estimate's error and the loop's
    finally:
        assert sitl.stop() == 0


def test_auto_is_refused_without_a_mission_and_arming_in_auto(tmp_path: Path) -> None:
    sitl = start_stepped(tmp_path, "--nav", "truth")
    try:
        assert sitl.mode(3).result == MAV.MAV_RESULT_DENIED
        sitl.statustext("Mode AUTO: no mission")
        assert sitl.command(MAV.MAV_CMD_MISSION_START, 0, 0).result == MAV.MAV_RESULT_FAILED
        sitl.statustext("Mission start: not armed")
    finally:
        assert sitl.stop() == 0


def test_guided_reposition_goto_yaw_speed_and_a_new_home(tmp_path: Path) -> None:
    """DO_REPOSITION (COMMAND_INT, relative altitude), MAVProxy's "guided" (MISSION_ITEM_INT current = 2),
    CONDITION_YAW, DO_CHANGE_SPEED and DO_SET_HOME: each flown or applied as ArduPilot's GUIDED does, and RTL then
    returns to the new home."""
    sitl = start_stepped(tmp_path, speedup=20.0)
    try:
        assert sitl.set_param("RTL_LOIT_TIME", 0).param_value == 0
        sitl.takeoff(5.0)
        lat, lon = frames.global_from_local(HOME[0], HOME[1], 15.0, -5.0)
        assert sitl.command(MAV.MAV_CMD_DO_CHANGE_SPEED, 1, 3.0).result == MAV.MAV_RESULT_ACCEPTED
        sitl.link.mav.command_int_send(
            1,
            0,
            MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            MAV.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            0,
            0,
            math.nan,
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            7.0,
        )
        assert (
            sitl.wait("COMMAND_ACK", lambda m: m.command == MAV.MAV_CMD_DO_REPOSITION).result == MAV.MAV_RESULT_ACCEPTED
        )
        speeds = []
        there = None
        while there is None:
            message = sitl.wait("LOCAL_POSITION_NED", timeout=60)
            speeds.append(math.hypot(message.vx, message.vy))
            if math.dist((message.x, message.y, message.z), (15.0, -5.0, -7.0)) < 0.3:
                there = message
        assert 2.5 < max(speeds) < 3.5  # DO_CHANGE_SPEED's 3 m/s, not WPNAV_SPEED's 10
        lat, lon = frames.global_from_local(HOME[0], HOME[1], 5.0, 5.0)
        sitl.link.mav.mission_item_int_send(
            1,
            0,
            0,
            MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            MAV.MAV_CMD_NAV_WAYPOINT,
            2,
            1,
            0,
            0,
            0,
            0,
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            6.0,
            MAV.MAV_MISSION_TYPE_MISSION,
        )
        assert sitl.wait("MISSION_ACK").type == MAV.MAV_MISSION_ACCEPTED
        sitl.wait("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (5.0, 5.0, -6.0)) < 0.3, 60)
        assert sitl.command(MAV.MAV_CMD_CONDITION_YAW, 90, 0, 1, 0).result == MAV.MAV_RESULT_ACCEPTED
        sitl.wait("ATTITUDE", lambda m: abs(m.yaw - math.pi / 2) < 0.1, 60)
        assert sitl.command(MAV.MAV_CMD_DO_SET_HOME, 1).result == MAV.MAV_RESULT_ACCEPTED
        home = sitl.wait("HOME_POSITION")
        assert (home.x, home.y) == pytest.approx((5.0, 5.0), abs=0.3) and home.z == 0.0
        sitl.goto_ned(0.0, 0.0, -5.0)
        sitl.wait("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (0.0, 0.0, -5.0)) < 0.3, 60)
        assert sitl.command(MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == MAV.MAV_RESULT_ACCEPTED
        sitl.wait_disarmed(timeout=120)
        landed = sitl.wait("LOCAL_POSITION_NED")
        assert math.hypot(landed.x - home.x, landed.y - home.y) < 0.5
    finally:
        assert sitl.stop() == 0


def _upload_fence(sitl, items: list[tuple[int, float, float, float]]) -> int:
    """Upload FENCE items (command, param1, north, east [m from home]) with the mission protocol; the MISSION_ACK."""
    sitl.link.mav.mission_count_send(1, 0, len(items), MAV.MAV_MISSION_TYPE_FENCE)
    while True:
        message = sitl.wait(["MISSION_REQUEST", "MISSION_ACK"])
        if message.get_type() == "MISSION_ACK":
            return message.type
        command, param1, north, east = items[message.seq]
        lat, lon = frames.global_from_local(HOME[0], HOME[1], north, east)
        sitl.link.mav.mission_item_int_send(
            1,
            0,
            message.seq,
            MAV.MAV_FRAME_GLOBAL,
            command,
            0,
            1,
            param1,
            0,
            0,
            0,
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            0.0,
            MAV.MAV_MISSION_TYPE_FENCE,
        )


def test_a_polygon_fence_refuses_arming_outside_and_a_breach_returns_home(tmp_path: Path) -> None:
    """FENCE items over the mission protocol: an exclusion circle about home refuses arming; an inclusion square
    (±15 m) enabled with DO_FENCE_ENABLE refuses a GUIDED goto 25 m north, and a velocity target north makes a breach:
    STATUSTEXT, FENCE_STATUS, SYS_STATUS's geofence health bit down, RTL, landing at home."""
    vertex = MAV.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    sitl = start_stepped(tmp_path, "--nav", "truth", speedup=20.0)
    try:
        assert (
            _upload_fence(sitl, [(MAV.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 5.0, 0.0, 0.0)]) == MAV.MAV_MISSION_ACCEPTED
        )
        assert sitl.command(MAV.MAV_CMD_DO_FENCE_ENABLE, 1).result == MAV.MAV_RESULT_ACCEPTED
        assert sitl.mode(4).result == MAV.MAV_RESULT_ACCEPTED
        assert sitl.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == MAV.MAV_RESULT_FAILED
        sitl.statustext("PreArm: Fence: vehicle outside fence")
        square = [
            (vertex, 4, 15.0, -15.0),
            (vertex, 4, 15.0, 15.0),
            (vertex, 4, -15.0, 15.0),
            (vertex, 4, -15.0, -15.0),
        ]
        assert _upload_fence(sitl, square) == MAV.MAV_MISSION_ACCEPTED
        sitl.statustext("Fence: 4 items stored")
        assert sitl.set_param("RTL_LOIT_TIME", 0).param_value == 0
        sitl.takeoff(5.0)
        status = sitl.wait("SYS_STATUS")
        assert status.onboard_control_sensors_enabled & MAV.MAV_SYS_STATUS_GEOFENCE
        assert status.onboard_control_sensors_health & MAV.MAV_SYS_STATUS_GEOFENCE
        sitl.goto_ned(25.0, 0.0, -5.0)  # outside: refused, as ArduPilot's set_destination
        sitl.statustext("target refused: outside the fence")
        start = sitl.wait("LOCAL_POSITION_NED")
        while not any("Fence breached: polygon" in text for text in sitl.texts):  # 5 m/s north crosses it
            sitl.link.mav.set_position_target_local_ned_send(
                0, 1, 0, MAV.MAV_FRAME_LOCAL_NED, 0x0DC7, 0, 0, 0, 5.0, 0, 0, 0, 0, 0, 0, 0
            )
            position = sitl.wait("LOCAL_POSITION_NED")
            assert position.time_boot_ms - start.time_boot_ms < 60_000, "no breach"
        sitl.statustext("Fence breached: polygon")
        sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 6)  # RTL
        fence = sitl.wait("FENCE_STATUS", lambda m: m.breach_status == 1)
        assert fence.breach_type == MAV.FENCE_BREACH_BOUNDARY and fence.breach_count == 1
        sitl.wait("SYS_STATUS", lambda m: not m.onboard_control_sensors_health & MAV.MAV_SYS_STATUS_GEOFENCE)
        sitl.statustext("Fence breach cleared", timeout=60)
        sitl.wait_disarmed(timeout=120)
        landed = sitl.wait("LOCAL_POSITION_NED")
        assert math.hypot(landed.x, landed.y) < 0.5
    finally:
        assert sitl.stop() == 0


def test_a_small_battery_runs_low_and_its_failsafe_lands(tmp_path: Path) -> None:
    """SIM_BATT_CAP_AH 0.02 (20 mAh) with BATT_FS_LOW_ACT 1: hovering draws ~5.5 A (BATTERY_STATUS, SYS_STATUS), the
    pack's voltage falls under BATT_LOW_VOLT, "Battery 1 is low", LAND, touchdown and disarm."""
    sitl = start_stepped(tmp_path, "--nav", "truth", speedup=10.0)
    try:
        for name, value in (("SIM_BATT_CAP_AH", 0.02), ("BATT_FS_LOW_ACT", 1), ("BATT_LOW_TIMER", 1)):
            assert sitl.set_param(name, value).param_value == pytest.approx(value)
        sitl.takeoff(3.0)
        status = sitl.wait("BATTERY_STATUS", lambda m: m.current_battery > 300)
        assert 400 < status.current_battery < 700 and status.voltages[0] < 12600  # cA: ~5.5 A; sagging
        assert status.charge_state == MAV.MAV_BATTERY_CHARGE_STATE_OK
        system = sitl.wait("SYS_STATUS")
        assert system.onboard_control_sensors_health & MAV.MAV_SYS_STATUS_SENSOR_BATTERY
        assert 10000 < system.voltage_battery < 12600 and 0 <= system.battery_remaining <= 100
        text = sitl.statustext("Battery 1 is low", timeout=60)
        assert "used" in text and "mAh" in text
        sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 9)  # LAND
        assert sitl.wait("BATTERY_STATUS").charge_state == MAV.MAV_BATTERY_CHARGE_STATE_LOW
        sitl.wait_disarmed(timeout=60)
    finally:
        assert sitl.stop() == 0


def test_each_arming_writes_a_flight_log_that_downloads_and_parses(tmp_path: Path) -> None:
    """Arm, take off, land, disarm: log 1 in --log-dir; LOG_REQUEST_LIST → LOG_ENTRY; LOG_REQUEST_DATA → LOG_DATA to
    its end, written to a file pymavlink reads as a tlog of the flight; LOG_ERASE empties the list."""
    sitl = start_stepped(tmp_path, "--nav", "truth", speedup=20.0)
    try:
        sitl.link.mav.log_request_list_send(1, 0, 0, 0xFFFF)
        assert sitl.wait("LOG_ENTRY").num_logs == 0
        sitl.takeoff(2.0)
        assert sitl.command(MAV.MAV_CMD_NAV_LAND).result == MAV.MAV_RESULT_ACCEPTED
        sitl.wait_disarmed(timeout=60)
        sitl.link.mav.log_request_list_send(1, 0, 0, 0xFFFF)
        entry = sitl.wait("LOG_ENTRY", lambda m: m.num_logs == 1)
        assert (entry.id, entry.last_log_num) == (1, 1) and entry.size > 1000
        sitl.link.mav.log_request_data_send(1, 0, 1, 0, 0xFFFFFFFF)
        received: dict[int, bytes] = {}
        while sum(len(d) for d in received.values()) < entry.size:
            chunk = sitl.wait("LOG_DATA", timeout=30)
            received[chunk.ofs] = bytes(chunk.data[: chunk.count])
        sitl.link.mav.log_request_end_send(1, 0)
        data = b"".join(received[o] for o in sorted(received))
        assert len(data) == entry.size
        (tmp_path / "flight.tlog").write_bytes(data)
        log = mavutil.mavlink_connection(str(tmp_path / "flight.tlog"))
        kinds, texts = set(), []
        while (message := log.recv_match()) is not None:
            kinds.add(message.get_type())
            if message.get_type() == "STATUSTEXT":
                texts.append(message.text)
        assert {"HEARTBEAT", "LOCAL_POSITION_NED", "COMMAND_LONG"} <= kinds
        assert "Takeoff complete" in texts and "Land complete, disarming" in texts
        sitl.link.mav.log_erase_send(1, 0)
        sitl.statustext("Logs erased")
        sitl.link.mav.log_request_list_send(1, 0, 0, 0xFFFF)
        assert sitl.wait("LOG_ENTRY").num_logs == 0
    finally:
        assert sitl.stop() == 0


def test_loiter_then_auto_resumes_the_mission_at_the_item_it_left(tmp_path: Path) -> None:
    """LOITER while AUTO flies to corner 2 (item 3), then AUTO again: MISSION_CURRENT is 3 at once and the items
    reached next are 3, 4, 5, not 1 and 2 again (ArduPilot's MIS_RESTART 0, the default)."""
    path = tmp_path / "square.waypoints"
    path.write_text(_square_wpl())
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    sitl = start_stepped(tmp_path, "--nav", "truth", speedup=20.0)
    try:
        assert _upload_wpl(sitl, loader) == MAV.MAV_MISSION_ACCEPTED
        assert sitl.set_param("WPNAV_SPEED", 400).param_value == 400
        assert sitl.mode(4).result == MAV.MAV_RESULT_ACCEPTED
        assert sitl.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == MAV.MAV_RESULT_ACCEPTED
        assert sitl.command(MAV.MAV_CMD_MISSION_START, 0, 0).result == MAV.MAV_RESULT_ACCEPTED
        sitl.wait("MISSION_CURRENT", lambda m: m.seq == 3, timeout=120)
        assert sitl.mode(5).result == MAV.MAV_RESULT_ACCEPTED  # LOITER
        sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 5)
        assert sitl.mode(3).result == MAV.MAV_RESULT_ACCEPTED  # AUTO again
        sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 3)
        assert sitl.wait("MISSION_CURRENT").seq == 3
        reached = [sitl.wait("MISSION_ITEM_REACHED", timeout=120).seq for _ in range(3)]
        assert reached == [3, 4, 5]
    finally:
        assert sitl.stop() == 0


def test_a_mission_uploaded_while_auto_flies_is_flown_from_the_next_index(tmp_path: Path) -> None:
    """Mission A (north) flies item 3 when mission B (east) is uploaded: ACCEPTED, and the download returns B; item 3
    is completed where A put it (AP_Mission keeps the command being flown), then B's item 4 is flown and B's landing
    (item 5), not A's: the plan the ground station shows is the one the vehicle flies."""
    loaders = []
    for name, points in (
        ("north", [(15.0, 0.0), (30.0, 0.0), (45.0, 0.0)]),
        ("east", [(0, 15.0), (0, 30.0), (0, 45.0)]),
    ):
        path = tmp_path / f"{name}.waypoints"
        path.write_text(_wpl(points, finish="land"))
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(path)) == 6
        loaders.append(loader)
    sitl = start_stepped(tmp_path, "--nav", "truth", speedup=20.0)
    try:
        assert _upload_wpl(sitl, loaders[0]) == MAV.MAV_MISSION_ACCEPTED
        for name, value in (("WPNAV_SPEED", 500), ("LAND_SPEED", 100)):
            assert sitl.set_param(name, value).param_value == value
        assert sitl.mode(4).result == MAV.MAV_RESULT_ACCEPTED
        assert sitl.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == MAV.MAV_RESULT_ACCEPTED
        assert sitl.command(MAV.MAV_CMD_MISSION_START, 0, 0).result == MAV.MAV_RESULT_ACCEPTED
        sitl.wait("MISSION_CURRENT", lambda m: m.seq == 3, timeout=120)
        assert _upload_wpl(sitl, loaders[1]) == MAV.MAV_MISSION_ACCEPTED  # in flight
        where: dict[int, tuple[float, float]] = {}
        position = (0.0, 0.0)
        while 5 not in where:
            message = sitl.wait(["LOCAL_POSITION_NED", "MISSION_ITEM_REACHED"], timeout=120)
            if message.get_type() == "LOCAL_POSITION_NED":
                position = (message.x, message.y)
            else:
                where[message.seq] = position
        sitl.wait("HEARTBEAT", lambda m: not m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
        landed = sitl.wait("LOCAL_POSITION_NED")
        print(f"reached at (north, east) [m]: {where}; landed at ({landed.x:.2f}, {landed.y:.2f})")
        assert math.dist(where[3], (30.0, 0.0)) < 3.0  # A's item 3
        assert math.dist(where[4], (0.0, 45.0)) < 3.0  # B's item 4
        assert math.dist((landed.x, landed.y), (0.0, 45.0)) < 1.0  # B's landing (item 5)
        sitl.link.mav.mission_request_list_send(1, 0, MAV.MAV_MISSION_TYPE_MISSION)
        assert sitl.wait("MISSION_COUNT").count == 6
        sitl.link.mav.mission_request_int_send(1, 0, 4, MAV.MAV_MISSION_TYPE_MISSION)
        item = sitl.wait("MISSION_ITEM_INT", lambda m: m.seq == 4)
        assert abs(item.x * 1e-7 - loaders[1].wp(4).x) < 1e-6 and abs(item.y * 1e-7 - loaders[1].wp(4).y) < 1e-6
    finally:
        assert sitl.stop() == 0


def test_a_qgroundcontrol_survey_converted_by_gcs_plan_loads_with_mission_and_flies(tmp_path: Path) -> None:
    """docs/examples/survey.plan (a QGroundControl survey: takeoff, camera trigger distance, four transects, trigger
    off, RTL) converted by `gcs-plan` loads with `--mission` and flies: every transect waypoint is reached in order
    within WPNAV_RADIUS, each camera item is skipped with one STATUSTEXT, and RTL lands at home."""
    survey = tmp_path / "survey.waypoints"
    plan = Path(__file__).resolve().parents[2] / "docs" / "examples" / "survey.plan"
    assert gcs_plan.main([str(plan), "--out", str(survey)]) == 0
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(survey)) == 13
    sitl = start_stepped(
        tmp_path, "--nav", "truth", "--mission", str(survey), "--param", "LAND_SPEED=100", speedup=20.0
    )
    try:
        sitl.link.mav.mission_request_list_send(1, 0, MAV.MAV_MISSION_TYPE_MISSION)
        assert sitl.wait("MISSION_COUNT").count == 13
        assert sitl.mode(4).result == MAV.MAV_RESULT_ACCEPTED
        assert sitl.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == MAV.MAV_RESULT_ACCEPTED
        assert sitl.command(MAV.MAV_CMD_MISSION_START, 0, 0).result == MAV.MAV_RESULT_ACCEPTED
        reached, position, closest = [], (0.0, 0.0, 0.0), {}
        while 12 not in reached:
            message = sitl.wait(["LOCAL_POSITION_NED", "MISSION_ITEM_REACHED"], timeout=120)
            if message.get_type() == "LOCAL_POSITION_NED":
                position = (message.x, message.y, message.z)
            else:
                reached.append(message.seq)
                closest[message.seq] = position
        assert reached == [1, *range(3, 11), 12]
        misses = []
        for seq in range(3, 11):
            north, east = frames.local_from_global(HOME[0], HOME[1], loader.wp(seq).x, loader.wp(seq).y)
            misses.append(math.dist(closest[seq], (north, east, -10.0)))
        print(f"survey: each transect waypoint reached within {max(misses):.3f} m (WPNAV_RADIUS 2 m)")
        assert max(misses) <= 2.0
        sitl.statustext("Mission: command 206 (item 2) not acted on")
        sitl.statustext("Mission: command 206 (item 11) not acted on")
        sitl.wait("HEARTBEAT", lambda m: not m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
        landed = sitl.wait("LOCAL_POSITION_NED")
        assert math.hypot(landed.x, landed.y) < 1.0
    finally:
        assert sitl.stop() == 0
