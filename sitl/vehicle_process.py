"""``sitl-tiltrotor``: the vehicle process. Physics + autopilot at 1 kHz of sim time, speaking MAVLink 2 as an
ArduPilot Copter SITL does (docs/sitl.md).

Structure: :class:`VehicleProcess` owns the simulated vehicle (:mod:`sitl.vehicle_runtime`), the mode logic
(:mod:`autopilot.modes`), the parameter values (:mod:`autopilot.parameter_table`) and the link
(:mod:`sitl.mavlink_link`). Its loop paces sim time to ``speedup`` × wall time, advances the vehicle in batches,
handles incoming messages and sends the telemetry that is due. Frames: the vehicle works in the seed frame (Z up);
everything on the wire is NED/FRD through :mod:`autopilot.frames`.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import select
import signal
import sys
import struct
import time
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot import frames
from autopilot.gaits import GaitError
from autopilot.modes import Command, Mode, ModeLogic, Motors
from autopilot.parameter_table import (
    BY_NAME,
    DEFINITIONS,
    ParameterError,
    build_configuration,
    check_value,
    default_values,
)
from autopilot.targets import TargetRequest, hold
from autopilot.singularity import level_singular
from sitl.argtypes import positive_float, udp_port
from sitl.mavlink.targets import UnsupportedFrame, global_target_request, local_target_request
from sitl.mavlink_link import MavlinkLink, Peer, signing_key
from sitl.physics import FLAG_REJECTED
from sitl.vehicle_runtime import SimulatedVehicle

LOG = logging.getLogger("sitl")
EARTH_RADIUS_M = 6378137.0
LOCAL_PORT_BASE = 5760  # the vehicle's own UDP port: 5760 + 10·instance
MAX_BATCH_TICKS = 20  # at most 20 ms of sim time between two looks at the link (more at high speedup: below)
FORCE_MAGIC = 21196  # param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces
VERSION = (0, 1, 0)

# Default telemetry intervals [sim s] (ArduPilot's SITL streams at least this often); every streamable message is
# here, 0 for off by default.
M = mavlink2
DEFAULT_INTERVALS_S: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 0.2,
    M.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.1,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 0.0,  # streamable, off unless asked for
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.1,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    M.MAVLINK_MSG_ID_HOME_POSITION: 5.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 0.25,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 0.1,
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 0.1,
    M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: 0.1,
}
# REQUEST_DATA_STREAM groups (MAV_DATA_STREAM) → messages.
DATA_STREAMS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                                        M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED),
    M.MAV_DATA_STREAM_POSITION: (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                               M.MAVLINK_MSG_ID_ATTITUDE_TARGET),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS,
                               M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT),
}
DATA_STREAMS[M.MAV_DATA_STREAM_ALL] = tuple(m for group in DATA_STREAMS.values() for m in group)

# MAVLink FTP (FILE_TRANSFER_PROTOCOL payload): the opcodes and errors the vehicle answers.
FTP_TERMINATE_SESSION, FTP_RESET_SESSIONS, FTP_LIST_DIRECTORY, FTP_OPEN_FILE_RO = 1, 2, 3, 4
FTP_ACK, FTP_NAK = 128, 129
FTP_ERR_UNKNOWN_COMMAND, FTP_ERR_FILE_NOT_FOUND = 7, 10


class VehicleProcess:
    """The SITL vehicle: see the module docstring."""

    def __init__(self, link: MavlinkLink, speedup: float, home: tuple[float, float, float, float],
                 values: dict[str, float], params_file: Path | None = None) -> None:
        self.link = link
        self.speedup = speedup
        self.home_lat_deg, self.home_lon_deg, self.home_alt_m, home_yaw_deg = home
        self.values = values
        self.params_file = params_file
        self.configuration_error: str | None = None
        try:
            configuration = build_configuration(values)
        except (ParameterError, GaitError) as error:
            self.configuration_error = str(error)
            configuration = build_configuration(default_values())
        self.vehicle = SimulatedVehicle(configuration, values["IDLE_SPEED"])
        yaw_seed = -math.radians(home_yaw_deg)
        self.vehicle.state[6:15] = frames.rotation_from_euler(0.0, 0.0, yaw_seed).reshape(9)
        self.modes = ModeLogic()
        self._apply_mode_parameters()
        self.modes.hold_at(0.0, self.vehicle.state[0:3].copy(), yaw_seed)
        self.running = True
        self.on_ground = True
        self.wall_start = time.monotonic()
        self.sim_start = 0.0
        self.last_gcs_wall = time.monotonic()
        self.lag_warned_wall = -1e9
        self.boot_unix_us = int(time.time() * 1e6)
        # At high speedup, look at the link every 0.25 ms of wall time rather than every 20 ms of sim time.
        self.max_batch_ticks = max(MAX_BATCH_TICKS, int(self.speedup / 4.0))
        # Wake at most about once per wall millisecond when keeping up (at 1x: every tick).
        self.min_batch_ticks = max(1, min(self.max_batch_ticks, int(self.speedup * 1e-3 / self.vehicle.step_s)))
        self.next_telemetry_s = 0.0  # the earliest due time of any stream on any link [sim s]
        self._prearm_cache: list[str] | None = None
        self._snapshot: dict[str, object] | None = None

    def warm_up(self) -> None:
        """Compile (or load from the cache) every batch kind on a throwaway vehicle, before the clock starts."""
        scratch = SimulatedVehicle(self.vehicle.configuration, self.vehicle.idle_speed_rad_s)
        for motors in (Motors.DISARMED, Motors.IDLE, Motors.FLYING):
            scratch.advance(2, Command(motors, hold(np.zeros(3), 0.0, 0.0)))

    # --- configuration -------------------------------------------------------------------------------------------

    def _apply_mode_parameters(self) -> None:
        v = self.values
        self.modes.land_speed_m_s = v["LAND_SPEED"]
        self.modes.disarm_delay_s = v["DISARM_DELAY"]
        self.modes.gcs_failsafe = bool(v["FS_GCS_ENABLE"])
        self.modes.gcs_timeout_s = v["FS_GCS_TIMEOUT"]
        self.modes.target_timeout_s = v["GUID_TIMEOUT"]
        self.modes.takeoff_alt_max_m = v["TKOFF_ALT_MAX"]
        self.vehicle.idle_speed_rad_s = v["IDLE_SPEED"]

    def prearm_failures(self) -> list[str]:
        """Reasons the vehicle may not arm (empty: it may). The gait check is cached until the configuration changes."""
        if self._prearm_cache is None:
            cached = []
            if self.configuration_error:
                cached.append(f"invalid parameters: {self.configuration_error}")
            if level_singular(self.vehicle.gait):
                cached.append(f"gait {self.vehicle.gait.label} is singular at level (raise GAIT_SCALE)")
            self._prearm_cache = cached
        failures = list(self._prearm_cache)
        if not np.all(np.isfinite(self.vehicle.state)):
            failures.append("state not finite")
        return failures

    def statustext(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        """Send a STATUSTEXT (and log it)."""
        LOG.info("%s", text)
        self.link.send(M.MAVLink_statustext_message(severity, text.encode("utf-8")[:50], 0, 0))

    # --- the loop ------------------------------------------------------------------------------------------------

    def run(self, stop_after_sim_s: float = math.inf) -> None:
        """Run until stopped (SIGINT/SIGTERM or ``running = False``) or ``stop_after_sim_s`` of sim time."""
        step = self.vehicle.step_s
        self.warm_up()
        self.wall_start = time.monotonic()
        self.sim_start = self.vehicle.time_s
        self.statustext(f"sitl-tiltrotor {'.'.join(map(str, VERSION))}: {self.vehicle.gait.label}, speedup "
                        f"{self.speedup:g}")
        while self.running and self.vehicle.time_s < stop_after_sim_s:
            now = time.monotonic()
            target_sim = self.sim_start + self.speedup * (now - self.wall_start)
            due = int((target_sim - self.vehicle.time_s) / step + 1e-9)
            # A batch ends on the next telemetry instant (so messages carry their exact due times) and is at most
            # max_batch_ticks; the loop waits for min_batch_ticks to be due unless a telemetry instant comes first.
            ahead = (self.next_telemetry_s - self.vehicle.time_s) / step  # inf when no link streams anything
            longest = max(1, math.ceil(ahead - 1e-6)) if ahead < self.max_batch_ticks else self.max_batch_ticks
            wanted = min(self.min_batch_ticks, longest)
            wait = 0.01
            if due >= wanted:
                batch = min(due, longest)
                self._advance(batch)
                if target_sim - self.vehicle.time_s > max(1.0, 0.25 * self.speedup):
                    self._lagging(now, target_sim)
                self._send_due_telemetry()
                wait = 0.0 if due - batch >= 1 else wait
            if wait > 0.0:  # until the wanted ticks are due (incoming datagrams end the wait at once)
                wait = min(wait, (self.vehicle.time_s + wanted * step - target_sim) / self.speedup)
            readable, _, _ = select.select([self.link.fileno()], [], [], max(0.0, wait))
            if readable:
                for peer, message in self.link.receive():
                    try:
                        self.handle(peer, message)
                    except Exception:  # never let one message take the vehicle down
                        LOG.exception("while handling %s", message.get_type())

    def _lagging(self, now: float, target_sim: float) -> None:
        behind = target_sim - self.vehicle.time_s
        if now - self.lag_warned_wall > 10.0:
            self.statustext(f"SITL lagging: {behind:.2f} s behind speedup {self.speedup:g}", M.MAV_SEVERITY_WARNING)
            self.lag_warned_wall = now
        # Re-anchor so that the process does not try to catch up forever.
        self.sim_start = self.vehicle.time_s
        self.wall_start = now

    def _advance(self, ticks: int) -> None:
        silent = time.monotonic() - self.last_gcs_wall
        command = self.modes.update(self.vehicle.time_s, self.vehicle.state[0:3].copy(), self.on_ground, silent)
        for event in self._drain_events():
            self.statustext(event, M.MAV_SEVERITY_WARNING if "Failsafe" in event else M.MAV_SEVERITY_INFO)
        report = self.vehicle.advance(ticks, command)
        self._snapshot = None
        if report.flags & FLAG_REJECTED:
            self.statustext("physics refused a step (non-finite); disarming", M.MAV_SEVERITY_CRITICAL)
            self.modes.disarm(force=True)
        self.on_ground = report.on_ground

    def _drain_events(self) -> list[str]:
        events, self.modes.events = self.modes.events, []
        return events

    # --- telemetry -----------------------------------------------------------------------------------------------

    def time_boot_ms(self) -> int:
        """Sim time since boot [ms] (the vehicle's clock on the wire)."""
        return int(round(self.vehicle.time_s * 1000.0))

    def _send_due_telemetry(self) -> None:
        now = self.vehicle.time_s
        due_by_message: dict[int, list[Peer]] = {}
        next_due = math.inf
        for peer in self.link.peers.values():
            for message_id, interval in peer.intervals_s.items():
                if interval <= 0.0:
                    continue
                due = peer.next_due_s.get(message_id, 0.0)
                if now >= due - 1e-9:
                    due_by_message.setdefault(message_id, []).append(peer)
                    # Next on the stream's grid (multiples of its interval on the vehicle clock), so that streams of
                    # one rate share their instants whenever they were asked for: fewer batch ends, aligned samples.
                    due = (math.floor(now / interval + 1e-6) + 1) * interval
                    peer.next_due_s[message_id] = due
                next_due = min(next_due, due)
        self.next_telemetry_s = next_due
        self._snapshot = None
        for message_id, peers in due_by_message.items():
            for message in self.telemetry(message_id):
                self.link.send(message, peers)

    def _state_snapshot(self) -> dict[str, object]:
        """The state in MAVLink frames, computed once per telemetry round."""
        if self._snapshot is None:
            s = self.vehicle.state
            rotation = s[6:15].reshape(3, 3)
            euler = frames.euler_from_rotation(np.ascontiguousarray(rotation))
            self._snapshot = {
                "rotation": rotation,
                "rpy_ned": frames.euler_seed_to_ned(euler),
                "rates_frd": frames.body_vector_flu_to_frd(s[15:18]),
                "position_ned": frames.vector_seed_to_ned(s[0:3]),
                "velocity_ned": frames.vector_seed_to_ned(s[3:6]),
            }
        return self._snapshot

    def telemetry(self, message_id: int) -> list[mavlink2.MAVLink_message]:
        """The current value of a streamable message (empty if it is not one)."""
        s = self.vehicle.state
        t_ms = self.time_boot_ms()
        snapshot = self._state_snapshot()
        rotation = snapshot["rotation"]
        rpy_ned = snapshot["rpy_ned"]
        rates_frd = snapshot["rates_frd"]
        position_ned = snapshot["position_ned"]
        velocity_ned = snapshot["velocity_ned"]
        if message_id == M.MAVLINK_MSG_ID_HEARTBEAT:
            return [self.heartbeat()]
        if message_id == M.MAVLINK_MSG_ID_SYS_STATUS:
            sensors = M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | \
                M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            # No fence, none breached: GEOFENCE healthy but neither present nor enabled, as ArduPilot reports it
            # (a ground station reads a missing health bit as "fence breach").
            health = sensors | M.MAV_SYS_STATUS_GEOFENCE | \
                (M.MAV_SYS_STATUS_PREARM_CHECK if not self.prearm_failures() else 0)
            return [M.MAVLink_sys_status_message(sensors | M.MAV_SYS_STATUS_PREARM_CHECK, sensors, health, 0, 12600,
                                                 -1, -1, 0, 0, 0, 0, 0, 0)]
        if message_id == M.MAVLINK_MSG_ID_SYSTEM_TIME:
            return [M.MAVLink_system_time_message(int(time.time() * 1e6), t_ms)]
        if message_id == M.MAVLINK_MSG_ID_ATTITUDE:
            return [M.MAVLink_attitude_message(t_ms, *rpy_ned, *rates_frd)]
        if message_id == M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
            q = frames.quaternion_seed_to_ned(frames.quaternion_from_rotation(rotation))
            return [M.MAVLink_attitude_quaternion_message(t_ms, *q, *rates_frd, [0.0, 0.0, 0.0, 0.0])]
        if message_id == M.MAVLINK_MSG_ID_ATTITUDE_TARGET:
            # The decoupler's desired (φ, θ) and the setpoint's ψ; rates not given, thrust as in VFR_HUD (0..1).
            desired = np.array(self.vehicle.output[4:7])
            q = frames.quaternion_seed_to_ned(frames.quaternion_from_euler(desired))
            ignore_rates = M.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE | \
                M.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE | M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
            return [M.MAVLink_attitude_target_message(t_ms, ignore_rates, [float(v) for v in q], 0.0, 0.0, 0.0,
                                                      self._collective_thrust())]
        if message_id == M.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            return [M.MAVLink_local_position_ned_message(t_ms, *position_ned, *velocity_ned)]
        if message_id == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            lat, lon = self.local_to_global(position_ned[0], position_ned[1])
            heading = int(round(math.degrees(rpy_ned[2]) % 360.0 * 100.0)) % 36000
            return [M.MAVLink_global_position_int_message(
                t_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round((self.home_alt_m + s[2]) * 1000)),
                int(round(s[2] * 1000)), *(int(round(v * 100)) for v in velocity_ned), heading)]
        if message_id == M.MAVLINK_MSG_ID_HOME_POSITION:
            return [self.home_position()]
        if message_id == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            if not self.modes.armed or not self.modes.flying:
                landed = M.MAV_LANDED_STATE_ON_GROUND
            elif self.modes.mode == Mode.LAND:
                landed = M.MAV_LANDED_STATE_LANDING
            else:
                landed = M.MAV_LANDED_STATE_IN_AIR
            return [M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, landed)]
        if message_id == M.MAVLINK_MSG_ID_VFR_HUD:
            return [M.MAVLink_vfr_hud_message(float(np.linalg.norm(s[3:5])), float(np.linalg.norm(s[3:5])),
                                              int(math.degrees(rpy_ned[2]) % 360),
                                              int(round(100 * self._collective_thrust())),
                                              float(self.home_alt_m + s[2]), float(s[5]))]
        if message_id == M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED:
            sp = self.vehicle.setpoint
            return [M.MAVLink_position_target_local_ned_message(
                t_ms, M.MAV_FRAME_LOCAL_NED, 0, *frames.vector_seed_to_ned(sp[0:3]), *frames.vector_seed_to_ned(sp[3:6]),
                *frames.vector_seed_to_ned(sp[6:9]), float(-sp[9]), float(-sp[10]))]
        if message_id == M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS:
            actuators = [float(v) for v in s[18:22]] + [float(a) for a in self.vehicle.tilt_rad] + [0.0] * 24
            return [M.MAVLink_actuator_output_status_message(int(self.vehicle.time_s * 1e6), 0xFF, actuators)]
        if message_id == M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT:
            phase = (self.vehicle.time_s / self.vehicle.gait.period_s) % 1.0
            elapsed = time.monotonic() - self.wall_start
            achieved = (self.vehicle.time_s - self.sim_start) / elapsed if elapsed > 0 else 0.0
            return [M.MAVLink_named_value_float_message(t_ms, b"GAIT_PHASE", float(phase)),
                    M.MAVLink_named_value_float_message(t_ms, b"DET_A", float(self.vehicle.output[7])),
                    M.MAVLink_named_value_float_message(t_ms, b"SPEEDUP", float(achieved))]
        if message_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return [self.autopilot_version()]
        return []

    def _collective_thrust(self) -> float:
        """Σϖᵢ² / (4 ϖ_max²): 0 stopped, 1 all rotors at their limit."""
        speeds = self.vehicle.state[18:22]
        return float(np.sum(speeds ** 2) / (4.0 * self.vehicle.params.rotor_speed_max_rad_s ** 2))

    def heartbeat(self) -> mavlink2.MAVLink_heartbeat_message:
        """HEARTBEAT: a quadrotor with ArduPilot's autopilot id, so clients map mode names as for Copter."""
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.modes.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        status = M.MAV_STATE_ACTIVE if self.modes.armed else M.MAV_STATE_STANDBY
        return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                                           int(self.modes.mode), status, 3)

    def home_position(self) -> mavlink2.MAVLink_home_position_message:
        """HOME_POSITION: home on the ground at the local origin."""
        return M.MAVLink_home_position_message(int(round(self.home_lat_deg * 1e7)), int(round(self.home_lon_deg * 1e7)),
                                               int(round(self.home_alt_m * 1000)), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0],
                                               0.0, 0.0, 0.0, int(time.time() * 1e6))

    def autopilot_version(self) -> mavlink2.MAVLink_autopilot_version_message:
        """AUTOPILOT_VERSION with the capabilities we implement (C-cast parameter encoding among them)."""
        capabilities = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                        | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                        | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                        | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT)
        version = (VERSION[0] << 24) | (VERSION[1] << 16) | (VERSION[2] << 8) | 255
        return M.MAVLink_autopilot_version_message(capabilities, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
                                                   self.link.system_id, [0] * 18)

    def local_to_global(self, north_m: float, east_m: float) -> tuple[float, float]:
        """Flat-earth position [deg] of a local NED offset from home."""
        lat = self.home_lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
        lon = self.home_lon_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(self.home_lat_deg))))
        return lat, lon

    def global_to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """Local NED (north, east) [m] of a position, flat earth about home."""
        north = math.radians(lat_deg - self.home_lat_deg) * EARTH_RADIUS_M
        east = math.radians(lon_deg - self.home_lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(self.home_lat_deg))
        return north, east

    # --- incoming messages ---------------------------------------------------------------------------------------

    def _for_us(self, message: mavlink2.MAVLink_message) -> bool:
        system = getattr(message, "target_system", self.link.system_id)
        component = getattr(message, "target_component", 0)
        return system in (0, self.link.system_id) and component in (0, 1)  # 0: broadcast

    def handle(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        """Dispatch one incoming message."""
        kind = message.get_type()
        if message.get_srcSystem() != self.link.system_id:
            self.last_gcs_wall = time.monotonic()
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is None:
            return
        if hasattr(message, "target_system") and not self._for_us(message):
            return
        handler(peer, message)

    def _ack(self, peer: Peer, message: mavlink2.MAVLink_message, command: int, result: int) -> None:
        self.link.send(M.MAVLink_command_ack_message(command, result, 0, 0, message.get_srcSystem(),
                                                     message.get_srcComponent()), [peer])

    def _on_command_long(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        params = [message.param1, message.param2, message.param3, message.param4, message.param5, message.param6,
                  message.param7]
        self._ack(peer, message, message.command, self.command(peer, message.command, params))

    def _on_command_int(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        params = [message.param1, message.param2, message.param3, message.param4, float(message.x), float(message.y),
                  message.z]
        self._ack(peer, message, message.command, self.command(peer, message.command, params))

    def command(self, peer: Peer, command: int, p: list[float]) -> int:
        """Execute a MAV_CMD; returns its MAV_RESULT."""
        t = self.vehicle.time_s
        position = self.vehicle.state[0:3].copy()
        if command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            force = abs(p[1] - FORCE_MAGIC) < 0.5
            if p[0] == 1.0:
                reason = self.modes.arm(t, self.prearm_failures(), force)
            elif p[0] == 0.0:
                reason = self.modes.disarm(force)
            else:
                return M.MAV_RESULT_DENIED
            for event in self._drain_events():
                self.statustext(event)
            if reason:
                self.statustext(reason, M.MAV_SEVERITY_CRITICAL)
                return M.MAV_RESULT_FAILED
            return M.MAV_RESULT_ACCEPTED
        if command == M.MAV_CMD_DO_SET_MODE:
            return self._set_mode(int(p[1]) if int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else -1, t, position)
        if command == M.MAV_CMD_NAV_TAKEOFF:
            reason = self.modes.takeoff(float(p[6]), t, position)
            return self._result(reason, M.MAV_RESULT_DENIED if reason and "altitude" in reason
                                else M.MAV_RESULT_TEMPORARILY_REJECTED)
        if command == M.MAV_CMD_NAV_LAND:
            if not self.modes.armed:
                return M.MAV_RESULT_TEMPORARILY_REJECTED
            return self._result(self.modes.land(t, position), M.MAV_RESULT_FAILED)
        if command == M.MAV_CMD_GET_HOME_POSITION:
            self.link.send(self.home_position(), [peer])
            return M.MAV_RESULT_ACCEPTED
        if command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(peer, int(p[0]), p[1])
        if command == M.MAV_CMD_REQUEST_MESSAGE:
            return self._request_message(peer, int(p[0]), p)
        if command == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.link.send(self.autopilot_version(), [peer])
            return M.MAV_RESULT_ACCEPTED
        return M.MAV_RESULT_UNSUPPORTED

    def _result(self, reason: str | None, failure: int) -> int:
        for event in self._drain_events():
            self.statustext(event)
        if reason:
            self.statustext(reason, M.MAV_SEVERITY_WARNING)
            return failure
        return M.MAV_RESULT_ACCEPTED

    def _set_mode(self, mode: int, t: float, position: np.ndarray) -> int:
        if mode < 0:
            return M.MAV_RESULT_DENIED
        return self._result(self.modes.set_mode(mode, t, position), M.MAV_RESULT_DENIED)

    def _set_interval(self, peer: Peer, message_id: int, interval_us: float) -> int:
        if message_id not in DEFAULT_INTERVALS_S and message_id != M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return M.MAV_RESULT_DENIED if message_id not in M.mavlink_map else M.MAV_RESULT_UNSUPPORTED
        if interval_us == -1.0:
            peer.intervals_s[message_id] = 0.0
        elif interval_us == 0.0:
            peer.intervals_s[message_id] = DEFAULT_INTERVALS_S.get(message_id, 0.0)
        elif math.isfinite(interval_us) and interval_us > 0.0:
            peer.intervals_s[message_id] = max(interval_us * 1e-6, self.vehicle.step_s)
        else:
            return M.MAV_RESULT_DENIED
        peer.next_due_s[message_id] = self.vehicle.time_s
        self.next_telemetry_s = self.vehicle.time_s
        return M.MAV_RESULT_ACCEPTED

    def _request_message(self, peer: Peer, message_id: int, p: list[float]) -> int:
        if message_id == M.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            asked = int(p[1])
            interval = peer.intervals_s.get(asked, 0.0)
            self.link.send(M.MAVLink_message_interval_message(asked, int(interval * 1e6) if interval > 0 else -1),
                           [peer])
            return M.MAV_RESULT_ACCEPTED
        messages = self.telemetry(message_id)
        if not messages:
            return M.MAV_RESULT_UNSUPPORTED if message_id in M.mavlink_map else M.MAV_RESULT_DENIED
        for message in messages:
            self.link.send(message, [peer])
        return M.MAV_RESULT_ACCEPTED

    def _on_set_mode(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        if message.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self._set_mode(int(message.custom_mode), self.vehicle.time_s, self.vehicle.state[0:3].copy())

    def _on_request_data_stream(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        group = DATA_STREAMS.get(message.req_stream_id)
        if group is None:
            return
        for message_id in group:
            if message.start_stop == 0 or message.req_message_rate == 0:
                peer.intervals_s[message_id] = 0.0
            else:
                peer.intervals_s[message_id] = 1.0 / message.req_message_rate
            peer.next_due_s[message_id] = self.vehicle.time_s
            self.next_telemetry_s = self.vehicle.time_s

    def _on_heartbeat(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        self.last_gcs_wall = time.monotonic()

    def _on_timesync(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        if message.tc1 == 0:
            self.link.send(M.MAVLink_timesync_message(int(self.vehicle.time_s * 1e9), message.ts1), [peer])

    def _on_ping(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        if message.target_system == 0:
            self.link.send(M.MAVLink_ping_message(message.time_usec, message.seq, message.get_srcSystem(),
                                                  message.get_srcComponent()), [peer])

    def _on_file_transfer_protocol(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        """MAVLink FTP: the vehicle has no file system. Session resets and ends are acknowledged, opening or listing
        answers FileNotFound and anything else UnknownCommand, so that a ground station (MAVProxy fetching
        @PARAM/param.pck) falls back to the parameter protocol at once instead of timing out."""
        payload = bytes(message.payload)
        seq, session, opcode = struct.unpack_from("<HBB", payload)
        if opcode in (FTP_TERMINATE_SESSION, FTP_RESET_SESSIONS):
            reply_opcode, data = FTP_ACK, b""
        else:
            reply_opcode = FTP_NAK
            data = bytes([FTP_ERR_FILE_NOT_FOUND if opcode in (FTP_LIST_DIRECTORY, FTP_OPEN_FILE_RO)
                          else FTP_ERR_UNKNOWN_COMMAND])
        header = struct.pack("<HBBBBBBI", (seq + 1) % 65536, session, reply_opcode, len(data), opcode, 0, 0, 0)
        reply = (header + data).ljust(251, b"\0")
        self.link.send(M.MAVLink_file_transfer_protocol_message(0, message.get_srcSystem(), message.get_srcComponent(),
                                                                list(reply)), [peer])

    def _on_mission_request_list(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        self.link.send(M.MAVLink_mission_count_message(message.get_srcSystem(), message.get_srcComponent(), 0,
                                                       message.mission_type), [peer])

    def _on_mission_count(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        self.link.send(M.MAVLink_mission_ack_message(message.get_srcSystem(), message.get_srcComponent(),
                                                     M.MAV_MISSION_UNSUPPORTED, message.mission_type), [peer])

    # --- parameters ----------------------------------------------------------------------------------------------

    def param_value(self, index: int) -> mavlink2.MAVLink_param_value_message:
        """PARAM_VALUE of parameter ``index`` (C-cast: integers are sent as their value converted to float)."""
        definition = DEFINITIONS[index]
        kind = M.MAV_PARAM_TYPE_INT32 if definition.integer else M.MAV_PARAM_TYPE_REAL32
        return M.MAVLink_param_value_message(definition.name.encode(), float(self.values[definition.name]), kind,
                                             len(DEFINITIONS), index)

    def _on_param_request_list(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        for index in range(len(DEFINITIONS)):
            self.link.send(self.param_value(index), [peer])

    def _on_param_request_read(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        name = _param_name(message.param_id)
        index = message.param_index
        if index < 0:
            index = next((i for i, d in enumerate(DEFINITIONS) if d.name == name), -1)
        if 0 <= index < len(DEFINITIONS):
            self.link.send(self.param_value(index), [peer])
        else:
            self.statustext(f"unknown parameter {name!r}", M.MAV_SEVERITY_WARNING)

    def _on_param_set(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        name = _param_name(message.param_id)
        if name not in BY_NAME:
            self.statustext(f"unknown parameter {name!r}", M.MAV_SEVERITY_WARNING)
            return
        index = next(i for i, d in enumerate(DEFINITIONS) if d.name == name)
        reason = self.set_parameter(name, float(message.param_value))
        if reason:
            self.statustext(reason, M.MAV_SEVERITY_WARNING)
        self.link.send(self.param_value(index))

    def set_parameter(self, name: str, value: float) -> str | None:
        """Set a parameter; returns None or the reason it was refused (the old value is kept)."""
        try:
            value = check_value(name, value)
        except ParameterError as error:
            return f"{error}"
        definition = BY_NAME[name]
        if definition.locked_when_armed and self.modes.armed and value != self.values[name]:
            return f"{name} refused: disarm first (changes the controller)"
        candidate = {**self.values, name: value}
        if definition.locked_when_armed:
            try:
                configuration = build_configuration(candidate)
            except (ParameterError, GaitError, ValueError) as error:
                return f"{name} refused: {error}"
            self.vehicle.configure(configuration)
            self.configuration_error = None
            self._prearm_cache = None
        self.values = candidate
        self._apply_mode_parameters()
        self.save_parameters()
        return None

    def save_parameters(self) -> None:
        """Write the parameters that differ from their defaults to ``--params`` (MAVProxy's "NAME VALUE" format)."""
        if self.params_file is None:
            return
        defaults = default_values()
        lines = [f"{name} {value:.9g}\n" for name, value in self.values.items() if value != defaults[name]]
        temporary = self.params_file.with_suffix(self.params_file.suffix + ".tmp")
        temporary.write_text("".join(lines))
        os.replace(temporary, self.params_file)

    # --- setpoints -----------------------------------------------------------------------------------------------

    def _on_set_position_target_local_ned(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        m = message
        try:
            request = local_target_request(m.type_mask, m.coordinate_frame, np.array([m.x, m.y, m.z]),
                                           np.array([m.vx, m.vy, m.vz]), np.array([m.afx, m.afy, m.afz]), m.yaw,
                                           m.yaw_rate, self._state_snapshot()["position_ned"],
                                           float(self._state_snapshot()["rpy_ned"][2]))
        except UnsupportedFrame as error:
            self._stop_guided(f"{error}: stopping")
            return
        self._target(message, request)

    def _on_set_position_target_global_int(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        m = message
        frames_relative = (M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT)
        if m.coordinate_frame not in (M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL, *frames_relative):
            self._stop_guided(f"target frame {m.coordinate_frame} not supported: stopping")
            return
        north, east = self.global_to_local(m.lat_int * 1e-7, m.lon_int * 1e-7)
        altitude = m.alt if m.coordinate_frame in frames_relative else m.alt - self.home_alt_m
        request = global_target_request(m.type_mask, np.array([north, east, -altitude]), np.array([m.vx, m.vy, m.vz]),
                                        np.array([m.afx, m.afy, m.afz]), m.yaw, m.yaw_rate)
        self._target(message, request)

    def _stop_guided(self, reason: str) -> None:
        """ArduPilot's answer to a target it cannot use: in GUIDED flight, stop and hold where the target is."""
        self.statustext(reason, M.MAV_SEVERITY_WARNING)
        if self.modes.mode == Mode.GUIDED and self.modes.flying:
            self.modes.stop(self.vehicle.time_s)

    def _target(self, message: mavlink2.MAVLink_message, request: TargetRequest) -> None:
        if request.kind() is None:
            self._stop_guided(f"target type_mask 0x{message.type_mask:04X} gives no GUIDED sub-mode: stopping")
            return
        # A target stamped with the vehicle's clock (time_boot_ms, within the last 2 s) is valid at that time and
        # propagated from it, so link and client latency do not delay a moving reference.
        valid_at = self.vehicle.time_s
        stamp = getattr(message, "time_boot_ms", 0) / 1000.0
        if 0.0 < stamp <= self.vehicle.time_s and self.vehicle.time_s - stamp < 2.0:
            valid_at = stamp
        state = self.vehicle.state
        reason = self.modes.set_target(request, valid_at, state[0:3].copy(), state[3:6].copy())
        if reason and reason.startswith("target refused"):
            self.statustext(reason, M.MAV_SEVERITY_WARNING)
        elif reason:
            LOG.debug("%s", reason)


def _param_name(raw: bytes | str) -> str:
    text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else str(raw)
    return text.split("\x00", 1)[0].strip()


# --- command line ------------------------------------------------------------------------------------------------


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, udp_port(port)


def _home(text: str) -> tuple[float, float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4 or not all(math.isfinite(v) for v in values) or abs(values[0]) > 90 or abs(values[1]) > 180:
        raise argparse.ArgumentTypeError(f"expected LAT,LON,ALT,YAW (degrees, m, degrees), got {text!r}")
    return values  # type: ignore[return-value]


def _param_assignment(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name.strip(), check_value(name.strip(), float(value))
    except (ParameterError, ValueError) as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``sitl-tiltrotor``."""
    parser = argparse.ArgumentParser(prog="sitl-tiltrotor", description="Tilt-rotor SITL vehicle speaking MAVLink 2")
    parser.add_argument("--udp", type=udp_port, default=14550, help="send telemetry to 127.0.0.1:PORT (default 14550)")
    parser.add_argument("--out", type=_address, action="append", default=[], metavar="HOST:PORT",
                        help="another destination (repeatable)")
    parser.add_argument("--speedup", type=positive_float, default=1.0, help="sim time per wall time (default 1)")
    parser.add_argument("--home", type=_home, default=(35.7126, 139.7620, 40.0, 0.0), metavar="LAT,LON,ALT,YAW",
                        help="home position and initial heading (default: University of Tokyo, 40 m, north)")
    parser.add_argument("--instance", type=int, default=0, help="ports +10·N and system id N+1 (default 0)")
    parser.add_argument("--sysid", type=int, help="MAVLink system id (default instance+1)")
    parser.add_argument("--local-port", type=udp_port, help=f"the vehicle's own UDP port (default {LOCAL_PORT_BASE}+10·N)")
    parser.add_argument("--signing-key", help="MAVLink 2 signing passphrase (SHA-256) or 64 hex digits")
    parser.add_argument("--tlog", type=Path, help="log every packet sent and received (pymavlink .tlog)")
    parser.add_argument("--params", type=Path, help="parameter file: loaded at start, saved on change")
    parser.add_argument("--param", type=_param_assignment, action="append", default=[], metavar="NAME=VALUE",
                        help="set a parameter at start (repeatable)")
    parser.add_argument("--log-level", choices=("debug", "info", "warning", "error"), default="info")
    parser.add_argument("--duration", type=positive_float, help="stop after this much sim time [s]")
    return parser


def _load_params_file(path: Path) -> dict[str, float]:
    values: dict[str, float] = {}
    if not path.exists():
        return values
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.replace(",", " ").split()
        if len(parts) != 2:
            raise ValueError(f"{path}:{number}: expected 'NAME VALUE'")
        values[parts[0]] = check_value(parts[0], float(parts[1]))
    return values


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``sitl-tiltrotor``: 0 on a clean stop, 2 on a bad flag or value, 1 on a start-up failure."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    if not 0 <= args.instance <= 100:
        print("sitl-tiltrotor: error: --instance must be in 0..100", file=sys.stderr)
        return 2
    sysid = args.sysid if args.sysid is not None else args.instance + 1
    if not 1 <= sysid <= 255:
        print("sitl-tiltrotor: error: --sysid must be in 1..255", file=sys.stderr)
        return 2
    values = default_values()
    try:
        if args.params is not None:
            values.update(_load_params_file(args.params))
    except (ParameterError, ValueError) as error:
        print(f"sitl-tiltrotor: error: {error}", file=sys.stderr)
        return 2
    values.update(dict(args.param))
    offset = 10 * args.instance
    destinations = [("127.0.0.1", args.udp + offset), *args.out]
    try:
        local_port = args.local_port if args.local_port is not None else LOCAL_PORT_BASE + offset
        link = MavlinkLink(local_port, destinations, sysid, DEFAULT_INTERVALS_S,
                           signing_key(args.signing_key) if args.signing_key else None, args.tlog)
    except OSError as error:
        print(f"sitl-tiltrotor: error: {error}", file=sys.stderr)
        return 1
    process = VehicleProcess(link, args.speedup, args.home, values, args.params)

    def stop(_signum: int, _frame: object) -> None:
        process.running = False

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    try:
        process.run(args.duration if args.duration is not None else math.inf)
    finally:
        link.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
