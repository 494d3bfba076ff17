"""MAVProxy (from the test extras) as the ground station, driven on its console as a user types: it connects over UDP
or TCP (as to ArduPilot's SITL on tcp:127.0.0.1:5760), loads a mission with ``wp load``, lists it back with
``wp list``."""

from __future__ import annotations

import contextlib
import math
import os
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from gcs_scripts import plan as gcs_plan
from sitl.mavlink.params import DEFINITIONS
from tests.e2e.conftest import start_sitl, wait_for_line
from tests.vehicle.test_over_mavlink import WPL

pytestmark = [
    pytest.mark.skipif(shutil.which("mavproxy.py") is None, reason="MAVProxy is a test extra"),
    pytest.mark.subprocess,
]  # a vehicle process and MAVProxy


#: How long [vehicle s] MAVProxy may take to act on a typed command: it reacts in wall time, the vehicle runs at 5-10x,
#: and on a loaded machine MAVProxy's own loop takes seconds (a minute of wall time at 10x).
MAVPROXY_REACTS_S = 600.0


class Console:
    """MAVProxy's console: commands in on stdin, its output read until an expected text appears."""

    def __init__(self, process: subprocess.Popen, vehicle: mavutil.mavfile | None = None) -> None:
        self.process = process
        self.vehicle = vehicle  # what the vehicle itself sends (a console may drop a STATUSTEXT; this link does not)
        self.output = ""
        self.since = 0  # where expect() starts looking: mark() moves it (a shared console, one test after another)
        os.set_blocking(process.stdout.fileno(), False)

    def mark(self) -> None:
        """From now on, :meth:`expect` looks only at what MAVProxy prints after this call."""
        self._read()
        self.since = len(self.output)

    def _read(self) -> None:
        if select.select([self.process.stdout], [], [], 0)[0]:
            self.output += self.process.stdout.read() or ""

    def vehicle_time_ms(self) -> int:
        """The vehicle's clock now [ms]: its next SYSTEM_TIME on its own link."""
        while True:
            message = self.vehicle.recv_match(type="SYSTEM_TIME", blocking=True, timeout=0.5)
            self._read()
            if message is not None:
                latest = message
                while (message := self.vehicle.recv_match(type="SYSTEM_TIME", blocking=False)) is not None:
                    latest = message
                return latest.time_boot_ms
            if self.process.poll() is not None:
                raise AssertionError("MAVProxy exited")

    def stored(self, mission_type: int, count: int, within_vehicle_s: float = MAVPROXY_REACTS_S) -> None:
        """Until the vehicle itself holds ``count`` items of ``mission_type``: MAVProxy's effect on the vehicle, not a
        console line. The mission's size is read passively, from the MISSION_CURRENT the vehicle streams (``total``,
        home included); any other list is asked for on the vehicle's own link (MISSION_REQUEST_LIST, once a vehicle
        second), so call it only once MAVProxy has sent its items: a list request in the middle of an upload from
        the same system would end that upload, as ArduPilot's would."""
        if mission_type == mavutil.mavlink.MAV_MISSION_TYPE_MISSION:
            current = self.vehicle_message("MISSION_CURRENT", lambda m: m.total == count, within_vehicle_s)
            assert current.total == count
            return
        deadline_ms = self.vehicle_time_ms() + within_vehicle_s * 1000.0
        while True:
            self.vehicle.mav.mission_request_list_send(1, 0, mission_type)
            try:
                held = self.vehicle_message("MISSION_COUNT", lambda m: m.mission_type == mission_type, 1.0).count
            except AssertionError:
                held = None
            if held == count:
                return
            assert self.vehicle_time_ms() < deadline_ms, f"the vehicle holds {held} of type {mission_type}, not {count}"

    def type(self, command: str) -> None:
        self.process.stdin.write(command + "\n")
        self.process.stdin.flush()

    def expect(self, text: str, timeout_s: float = 60.0) -> str:
        """Wait until ``text`` has appeared in the output (since the start); the output so far. With the vehicle's
        own link, ``timeout_s`` × 10 of the vehicle's clock (SYSTEM_TIME; the tests run it at 5-10x) bound the wait,
        so a loaded machine, which slows the vehicle too, does not fail it; else ``timeout_s`` of wall time."""
        deadline = time.monotonic() + timeout_s
        deadline_ms = None
        while text not in self.output[self.since :]:
            if self.process.poll() is not None:
                raise AssertionError(f"MAVProxy exited before printing {text!r}; output:\n{self.output[-3000:]}")
            if self.vehicle is not None:
                while (beat := self.vehicle.recv_match(type="SYSTEM_TIME", blocking=False)) is not None:
                    deadline_ms = deadline_ms or beat.time_boot_ms + timeout_s * 10_000.0
                    if beat.time_boot_ms > deadline_ms:
                        raise AssertionError(
                            f"MAVProxy never printed {text!r} in {10 * timeout_s:g} s of vehicle "
                            f"time; output:\n{self.output[-3000:]}"
                        )
            elif time.monotonic() > deadline:
                raise AssertionError(f"MAVProxy never printed {text!r}; output:\n{self.output[-3000:]}")
            if select.select([self.process.stdout], [], [], 0.2)[0]:
                self.output += self.process.stdout.read() or ""
        return self.output[self.since :]

    def vehicle_message(self, kind: str, condition, within_vehicle_s: float):
        """The first ``kind`` message the vehicle sends meeting ``condition`` (what is queued already counts), within
        ``within_vehicle_s`` of the vehicle's own clock (SYSTEM_TIME) from now, however slowly a loaded machine runs
        it; MAVProxy's output is read meanwhile."""
        now_ms = None
        while True:  # what queued up since the last call: a match, and the vehicle's time now
            message = self.vehicle.recv_match(type=[kind, "SYSTEM_TIME"], blocking=False)
            if message is None:
                break
            if message.get_type() == "SYSTEM_TIME":
                now_ms = message.time_boot_ms
            elif condition(message):
                return message
        deadline_ms = None if now_ms is None else now_ms + within_vehicle_s * 1000.0
        while True:
            message = self.vehicle.recv_match(type=[kind, "SYSTEM_TIME"], blocking=True, timeout=0.5)
            if select.select([self.process.stdout], [], [], 0)[0]:
                self.output += self.process.stdout.read() or ""
            if message is None:
                if self.process.poll() is not None:
                    raise AssertionError(f"MAVProxy exited while waiting for {kind}")
                continue
            if message.get_type() == "SYSTEM_TIME":
                deadline_ms = deadline_ms or message.time_boot_ms + within_vehicle_s * 1000.0
                if message.time_boot_ms > deadline_ms:
                    raise AssertionError(f"no {kind} within {within_vehicle_s} s of vehicle time")
            elif condition(message):
                return message

    def expect_count(self, text: str, count: int, timeout_s: float = 60.0) -> None:
        """Wait until ``text`` has appeared ``count`` times in the output."""
        deadline = time.monotonic() + timeout_s
        while self.output[self.since :].count(text) < count:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or self.process.poll() is not None:
                raise AssertionError(f"MAVProxy printed {text!r} fewer than {count} times:\n{self.output[-3000:]}")
            if select.select([self.process.stdout], [], [], remaining)[0]:
                self.output += self.process.stdout.read() or ""


def _quit(mavproxy: subprocess.Popen) -> None:
    """MAVProxy leaves on "exit" (it does not stop on SIGTERM while its threads run)."""
    try:
        mavproxy.stdin.write("exit\n")
        mavproxy.stdin.close()
        mavproxy.wait(timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        mavproxy.kill()
        mavproxy.wait(timeout=30)


@contextlib.contextmanager
def vehicle_and_mavproxy(tmp_path: Path, speedup: float, *vehicle_flags: str):
    """A vehicle process (its --udp destination a bound socket nobody reads; logs in tmp_path) and MAVProxy connected
    to it over UDP, started in ``tmp_path``; yields MAVProxy's :class:`Console`. MAVProxy talks first (udpout), so the
    vehicle answers it on the address it came from."""
    # The vehicle's --udp destination: its own word. Its own system id, not MAVProxy's 255: the vehicle sends a
    # mission protocol's retries to the first peer of the uploader's system id, which must be MAVProxy.
    sink = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=253)
    vehicle = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl.mavlink",
            "--udp",
            str(sink.port.getsockname()[1]),
            "--local-port",
            "0",
            "--tcp",
            "0",
            "--speedup",
            f"{speedup:g}",
            "--log-dir",
            str(tmp_path / "logs"),
            *vehicle_flags,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    mavproxy = None
    try:
        ready = wait_for_line(vehicle, vehicle.stdout, "sitl-tiltrotor ready")
        port = int(ready.split("udp 127.0.0.1:")[1].split(",")[0])
        mavproxy = subprocess.Popen(
            ["mavproxy.py", f"--master=udpout:127.0.0.1:{port}"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=tmp_path,
        )
        console = Console(mavproxy, sink)
        console.expect("online system 1")
        yield console
    finally:
        if mavproxy is not None:
            _quit(mavproxy)
        vehicle.terminate()
        vehicle.wait()
        sink.close()


@pytest.fixture(scope="module")
def mavproxy_session(tmp_path_factory: pytest.TempPathFactory):
    """One vehicle process and one MAVProxy for the tests that only upload and list (each marks the console first);
    yields the console and MAVProxy's working directory."""
    folder = tmp_path_factory.mktemp("mavproxy")
    with vehicle_and_mavproxy(folder, 5.0) as console:
        console.expect(f"Received {len(DEFINITIONS)} parameters")
        yield console, folder


def test_mavproxy_loads_and_lists_a_mission(mavproxy_session) -> None:
    console, tmp_path = mavproxy_session
    console.mark()
    (tmp_path / "square.waypoints").write_text(WPL)
    console.type("wp load square.waypoints")
    console.expect("Sent all 6 waypoints")
    console.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
    console.stored(mavutil.mavlink.MAV_MISSION_TYPE_MISSION, 6)
    console.type("wp list")
    output = console.expect("Saved 6 waypoints to way.txt")
    assert "16 3 35.7127000000 139.7620000000 10.000000 p1=2.0" in output
    saved = [line.split()[3:11] for line in (tmp_path / "way.txt").read_text().splitlines()[1:]]
    loaded = [line.split()[3:11] for line in WPL.splitlines()[1:]]
    assert [[float(v) for v in row] for row in saved] == [[float(v) for v in row] for row in loaded]
    # The world's SIM_* parameters, as with ArduPilot SITL: set and read back from MAVProxy.
    console.type("param set SIM_WIND_SPD 6")
    for _ in range(20):  # MAVProxy sends the set from its idle loop: read back until the vehicle has it
        seen = console.output[console.since :].count("SIM_WIND_SPD = ")
        console.type("param fetch SIM_WIND_SPD")
        console.expect_count("SIM_WIND_SPD = ", seen + 1)
        if console.output.rsplit("SIM_WIND_SPD = ", 1)[1].startswith("6.0"):
            break
    else:
        raise AssertionError(f"SIM_WIND_SPD never read back as 6; output:\n{console.output[-2000:]}")


@pytest.mark.long
def test_mavproxy_over_tcp_beside_other_tcp_clients(tmp_path: Path) -> None:
    """ArduPilot SITL's first port is TCP: MAVProxy connects there (``--master tcp:…``) while two more TCP clients
    come and go; each gets the stream, a client leaving disturbs nobody, and the UDP ground station keeps flying."""
    from pymavlink import mavutil

    sitl = start_sitl(tmp_path)
    mavproxy = None
    try:
        first = mavutil.mavlink_connection(f"tcp:127.0.0.1:{sitl.tcp_port}", source_system=201)
        second = mavutil.mavlink_connection(f"tcp:127.0.0.1:{sitl.tcp_port}", source_system=202)
        for client in (first, second):
            assert client.wait_heartbeat(timeout=30) is not None
        # A command over TCP is answered over TCP, to that client.
        second.mav.command_long_send(1, 0, mavutil.mavlink.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0)
        ack = second.recv_match(type="COMMAND_ACK", blocking=True, timeout=30)
        assert ack is not None and ack.result == 0 and ack.target_system == 202
        first.close()
        assert second.recv_match(type="HEARTBEAT", blocking=True, timeout=30) is not None
        mavproxy = subprocess.Popen(
            ["mavproxy.py", f"--master=tcp:127.0.0.1:{sitl.tcp_port}"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=tmp_path,
        )
        console = Console(mavproxy)
        console.expect("online system 1")
        console.expect(f"Received {len(DEFINITIONS)} parameters")  # the whole parameter list, over TCP
        console.type("param show GAIT_PERIOD")
        assert "1.0" in console.expect("GAIT_PERIOD").split("GAIT_PERIOD", 1)[1].splitlines()[0]
        console.type("mode guided")
        console.expect("GUIDED>")
        assert sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 4).custom_mode == 4  # seen on UDP too
        second.close()
    finally:
        if mavproxy is not None:
            _quit(mavproxy)
        sitl.stop()


def _in_mode(custom_mode: int):
    """A HEARTBEAT of the vehicle's autopilot in ArduPilot Copter mode ``custom_mode``."""
    return lambda m: m.get_srcComponent() == 1 and m.custom_mode == custom_mode


@pytest.mark.long
def test_mavproxy_flies_a_mission_in_auto_then_rtl(tmp_path: Path) -> None:
    """`wp load`, `mode guided`, `arm throttle`, `mode auto` (the mission takes off from the ground), then `rtl`
    after the first waypoint: the vehicle flies home, lands and disarms, on the vehicle's default EKF; `log list`
    then lists that flight's log."""
    (tmp_path / "square.waypoints").write_text(WPL)
    # DISARM_DELAY at its top: on a loaded machine MAVProxy may take seconds of wall time (tens of vehicle seconds at
    # --speedup 10) to pass on "mode auto", and an armed vehicle that has not taken off disarms after the delay.
    with vehicle_and_mavproxy(tmp_path, 10.0, "--param", "DISARM_DELAY=120") as console:
        console.type("wp load square.waypoints")
        console.stored(mavutil.mavlink.MAV_MISSION_TYPE_MISSION, 6)
        console.type("mode guided")
        console.vehicle_message("HEARTBEAT", _in_mode(4), within_vehicle_s=MAVPROXY_REACTS_S)
        for _ in range(60):  # until the EKF has aligned ("PreArm: EKF not aligned" until then): the vehicle's word
            console.type("arm throttle")
            try:
                console.vehicle_message(
                    "HEARTBEAT",
                    lambda m: m.get_srcComponent() == 1 and m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                    within_vehicle_s=5.0,
                )
                break
            except AssertionError:
                continue
        console.type("mode auto")
        console.vehicle_message("HEARTBEAT", _in_mode(3), within_vehicle_s=MAVPROXY_REACTS_S)
        console.vehicle_message("MISSION_ITEM_REACHED", lambda m: m.seq == 2, within_vehicle_s=600.0)
        console.type("rtl")
        console.vehicle_message("HEARTBEAT", _in_mode(6), within_vehicle_s=MAVPROXY_REACTS_S)
        console.vehicle_message(
            "HEARTBEAT",
            lambda m: m.get_srcComponent() == 1 and not m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
            within_vehicle_s=600.0,
        )
        # The flight just flown is log 1. On a loaded machine MAVProxy's socket can overflow with the 10x streams
        # and drop the one LOG_ENTRY (UDP; `log list` does not ask again), so type it again, as its user would.
        for attempt in range(5):
            console.mark()
            console.type("log list")
            try:
                console.expect("Log 1  numLogs 1 lastLog 1 size", timeout_s=12.0)
                break
            except AssertionError:
                if attempt == 4:
                    raise


FENCE_WPL = """QGC WPL 110
0\t0\t0\t5001\t4\t0\t0\t0\t35.7127000\t139.7619000\t0.000000\t1
1\t0\t0\t5001\t4\t0\t0\t0\t35.7127000\t139.7621000\t0.000000\t1
2\t0\t0\t5001\t4\t0\t0\t0\t35.7125000\t139.7621000\t0.000000\t1
3\t0\t0\t5001\t4\t0\t0\t0\t35.7125000\t139.7619000\t0.000000\t1
"""


def test_mavproxy_loads_enables_and_lists_a_fence(mavproxy_session) -> None:
    """`fence load` (an inclusion square, QGC WPL items of the FENCE type), `fence enable` (DO_FENCE_ENABLE: MAVProxy
    reads SYS_STATUS's geofence bits and says so), `fence list` (downloaded back)."""
    console, tmp_path = mavproxy_session
    console.mark()
    (tmp_path / "square.fence").write_text(FENCE_WPL)
    console.type("fence load square.fence")
    console.expect("Sent all 4 fence items")
    console.stored(mavutil.mavlink.MAV_MISSION_TYPE_FENCE, 4)
    console.type("fence enable")
    console.expect("fence enabled")
    console.type("fence list")
    console.expect("Saved 4 fence items")


def test_mavproxy_wp_load_uploads_a_qgroundcontrol_survey_converted_by_gcs_plan(mavproxy_session) -> None:
    """The survey of docs/examples/survey.plan, converted by `gcs-plan`, goes up with MAVProxy's `wp load` (13
    items, its camera items included: ArduPilot stores them too) and comes back the same with `wp list`."""
    console, tmp_path = mavproxy_session
    console.mark()
    plan = Path(__file__).resolve().parents[2] / "docs" / "examples" / "survey.plan"
    survey = tmp_path / "survey.waypoints"
    assert gcs_plan.main([str(plan), "--out", str(survey)]) == 0
    console.type("wp load survey.waypoints")
    console.expect("Sent all 13 waypoints")
    console.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
    console.stored(mavutil.mavlink.MAV_MISSION_TYPE_MISSION, 13)
    console.type("wp list")
    console.expect("Saved 13 waypoints to way.txt")
    saved = [line.split()[3:11] for line in (tmp_path / "way.txt").read_text().splitlines()[1:]]
    loaded = [line.split()[3:11] for line in survey.read_text().splitlines()[1:]]
    assert len(saved) == 13
    for got, sent in zip(saved[1:], loaded[1:], strict=True):  # item 0 is the vehicle's home
        assert got[0] == sent[0]
        for a, b in zip(got[1:], sent[1:], strict=True):  # MAVProxy lists with MISSION_ITEM: float32 degrees
            assert (math.isnan(float(a)) and math.isnan(float(b))) or float(a) == pytest.approx(float(b), abs=4e-6)
