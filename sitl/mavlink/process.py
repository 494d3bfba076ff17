"""The vehicle process: physics + autopilot at 1 kHz of sim time, paced to ``speedup`` × wall time, speaking MAVLink 2
as an ArduPilot Copter SITL does (docs/sitl.md).

:class:`VehicleProcess` owns the simulated vehicle (:mod:`sitl.simulated_vehicle`), the mode logic
(:mod:`autopilot.modes`), the parameters (:mod:`sitl.mavlink.params`) and the link (:mod:`sitl.mavlink.link`). Its
loop advances the vehicle in batches, hands every incoming message to its handler in :data:`HANDLERS` (message id →
function) and sends the telemetry that is due (:mod:`sitl.mavlink.telemetry`). Commands are in
:mod:`sitl.mavlink.commands`, target decoding in :mod:`sitl.mavlink.targets`, FTP in :mod:`sitl.mavlink.ftp`. Frames:
the vehicle works in the seed frame (Z up); everything on the wire is NED/FRD through :mod:`autopilot.frames`.
"""

from __future__ import annotations

import logging
import math
import select
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot import frames
from autopilot.battery import BatterySettings
from autopilot.events import RefusalKind
from autopilot.fence import FenceSettings, FenceType
from autopilot.gaits import GaitError
from autopilot.mission import WaypointSettings
from autopilot.modes import Command, FlightCheck, GcsFailsafe, Mode, ModeLogic, Motors
from autopilot.navigation import NAV, NAV_R22, NAV_VELOCITY
from autopilot.parameter_table import ParameterError, build_configuration, default_values
from autopilot.setpoint import (
    SETPOINT_ACCELERATION,
    SETPOINT_POSITION,
    SETPOINT_VELOCITY,
    SETPOINT_YAW,
    SETPOINT_YAW_RATE,
)
from autopilot.singularity import level_singular
from autopilot.targets import TargetRequest, hold
from sitl.battery import Battery, rotor_electrical_power_w
from sitl.mavlink import commands, ftp
from sitl.mavlink.conventions import MAV_SEVERITY
from sitl.mavlink.link import MavlinkLink, Peer, signing_file
from sitl.mavlink.logs import LOG_DATA_BYTES, FlightLogs
from sitl.mavlink.missions import (
    CAPACITY,
    MissionItem,
    MissionProtocol,
    fence_zones,
    item_from_message,
    mission_steps,
    reply_message,
    save_wpl,
)
from sitl.mavlink.params import BY_NAME, ParameterStore, param_name
from sitl.mavlink.targets import UnsupportedFrame, global_target_request, local_target_request
from sitl.mavlink.telemetry import DATA_STREAMS, VERSION, encode
from sitl.mavlink.view import (
    BatteryView,
    ControlView,
    FenceView,
    Home,
    MissionView,
    NavigationView,
    Pose,
    Rotors,
    StatusView,
    TargetView,
    VehicleView,
)
from sitl.physics import BODY_RATE, FLAG_REJECTED, POSITION, ROTATION, ROTOR_SPEED, VELOCITY
from sitl.simulated_vehicle import SimulatedVehicle
from sitl.world import IDEAL, WorldProfile
from sitl.world.sim_parameters import SIM_BY_NAME, battery_model, engine_efficiency, world_from_sim_values

LOG = logging.getLogger("sitl")
M = mavlink2
_MISSION_NAMES = {
    M.MAV_MISSION_TYPE_MISSION: "Mission",
    M.MAV_MISSION_TYPE_FENCE: "Fence",
    M.MAV_MISSION_TYPE_RALLY: "Rally",
}


def catch_up_limit_s(speedup: float) -> float:
    """How far [sim s] the vehicle may fall behind its clock and still catch up; beyond it re-anchors (SITL lagging).
    So in any wall window, sim time advanced ≤ speedup × window + this."""
    return max(1.0, 0.25 * speedup)


MAX_BATCH_TICKS = 20  # at most 20 ms of sim time between two looks at the link (more at high speedup: below)


class VehicleProcess:
    """The SITL vehicle: see the module docstring. ``home``: where the local origin is; ``heading_deg``: the initial
    heading (NED, degrees from north)."""

    def __init__(
        self,
        link: MavlinkLink,
        speedup: float,
        home: Home,
        heading_deg: float,
        parameters: ParameterStore,
        mission_file: Path | None = None,
        mission: tuple[MissionItem, ...] = (),
        world: WorldProfile = IDEAL,
        nav: str = "truth",
        log_dir: Path | None = None,
    ) -> None:
        self.link = link
        self.logs = FlightLogs(log_dir) if log_dir is not None else None  # a log per arming (sitl.mavlink.logs)
        self._log_peer: Peer | None = None  # who asked for LOG_DATA
        link.flight_log = self.logs
        self.world = world
        self.speedup = speedup
        self.home = home
        self.parameters = parameters
        self.configuration_error: str | None = None
        try:
            configuration = build_configuration(parameters.values)
        except (ParameterError, GaitError) as error:
            self.configuration_error = str(error)
            configuration = build_configuration(default_values())
        self.vehicle = SimulatedVehicle(
            configuration,
            parameters["IDLE_SPEED"],
            world=world_from_sim_values(world, parameters.values, home.lat_deg),
            nav=nav,
        )
        self.vehicle.set_engine_efficiency(engine_efficiency(parameters.values))
        self.battery = Battery(battery_model(parameters.values))
        self.vehicle.set_gps_disabled(not parameters.values["SIM_GPS1_ENABLE"])
        yaw_seed = -math.radians(heading_deg)
        self.vehicle.state[ROTATION] = frames.rotation_from_euler(0.0, 0.0, yaw_seed).reshape(9)
        self.vehicle.align()  # on the EKF: level and heading from the sensors at rest
        self.modes = ModeLogic()
        self._apply_mode_parameters()
        self.modes.hold_at(0.0, self.position_m(), yaw_seed)
        self.running = True
        self.on_ground = True
        self.wall_start = time.monotonic()
        self.sim_start = 0.0
        self.last_gcs_wall = math.nan  # the last heartbeat of SYSID_MYGCS [wall s]; NaN: none yet
        self.lag_warned_wall = -1e9
        self._peers_swept_wall = -1e9
        self._faults_reported: set[str] = set()
        self.boot_unix_us = int(time.time() * 1e6)
        # At high speedup, look at the link every 1 ms of wall time rather than every 20 ms of sim time.
        self.max_batch_ticks = max(MAX_BATCH_TICKS, int(self.speedup))
        # Wake at most about once per wall millisecond when keeping up (at 1x: every tick).
        self.min_batch_ticks = max(1, min(self.max_batch_ticks, int(self.speedup * 1e-3 / self.vehicle.step_s)))
        self.next_telemetry_s = 0.0  # the earliest due time of any stream on any link [sim s]
        self._prearm_cache: list[str] | None = None
        self._view: VehicleView | None = None
        self.mission_file = mission_file
        self.missions = {t: MissionProtocol(t) for t in CAPACITY}
        self.missions[M.MAV_MISSION_TYPE_MISSION].items = mission
        self.missions[M.MAV_MISSION_TYPE_MISSION].home = MissionItem(
            0,
            M.MAV_FRAME_GLOBAL,
            M.MAV_CMD_NAV_WAYPOINT,
            x=int(round(home.lat_deg * 1e7)),
            y=int(round(home.lon_deg * 1e7)),
            z=home.alt_m,
        )
        self.mission_current = 0  # the item AUTO would fly (MISSION_CURRENT); 0 is home
        self._mission_changed()

    def _mission_changed(self) -> None:
        """Hand the stored mission to the mode logic as steps in the seed frame (AUTO flies them)."""
        self.modes.mission = mission_steps(
            self.missions[M.MAV_MISSION_TYPE_MISSION].items, self.home.lat_deg, self.home.lon_deg, self.home.alt_m
        )
        self.modes.fence_zones = fence_zones(
            self.missions[M.MAV_MISSION_TYPE_FENCE].items, self.home.lat_deg, self.home.lon_deg
        )

    def set_home(self, home_m: np.ndarray) -> None:
        """Home moves to ``home_m`` (seed frame): RTL returns there and HOME_POSITION reports it; the local origin
        stays."""
        self.modes.home_m = np.array(home_m, dtype=np.float64)
        self.statustext("Home set")
        for peer in self.link.peers.values():
            self.send_now(M.MAVLINK_MSG_ID_HOME_POSITION, peer)

    def warm_up(self) -> None:
        """Compile (or load from the cache) every batch kind on a throwaway vehicle, before the clock starts."""
        scratch = SimulatedVehicle(self.vehicle.configuration, self.vehicle.idle_speed_rad_s, nav=self.vehicle.nav)
        for motors in (Motors.DISARMED, Motors.IDLE, Motors.FLYING):
            scratch.advance(2, Command(motors, hold(np.zeros(3), 0.0, 0.0)))

    # --- state the handlers share --------------------------------------------------------------------------------

    def position_m(self) -> np.ndarray:
        """The vehicle's position as the autopilot knows it (seed frame, Z up) [m], a copy."""
        return self.vehicle.navigation[NAV.position.slice]

    def _apply_mode_parameters(self) -> None:
        v = self.parameters
        self.modes.waypoints = WaypointSettings(  # ArduPilot's units on the wire: cm, cm/s, ms
            speed_m_s=v["WPNAV_SPEED"] / 100.0,
            accel_m_s2=v["WPNAV_ACCEL"] / 100.0,
            radius_m=v["WPNAV_RADIUS"] / 100.0,
            speed_up_m_s=v["WPNAV_SPEED_UP"] / 100.0,
            speed_down_m_s=v["WPNAV_SPEED_DN"] / 100.0,
            land_speed_m_s=v["LAND_SPEED"] / 100.0,
            rtl_altitude_m=v["RTL_ALT"] / 100.0,
            rtl_speed_m_s=v["RTL_SPEED"] / 100.0,
            rtl_loiter_s=v["RTL_LOIT_TIME"] / 1000.0,
        )
        self.modes.disarm_delay_s = v["DISARM_DELAY"]
        self.modes.gcs_failsafe = GcsFailsafe(int(v["FS_GCS_ENABLE"]))
        self.modes.crash_check = bool(v["FS_CRASH_CHECK"])
        self.modes.angle_max_rad = math.radians(v["ANGLE_MAX"] / 100.0)
        self.modes.accel_z_m_s2 = v["WPNAV_ACCEL_Z"] / 100.0
        self.modes.gravity_m_s2 = self.vehicle.params.gravity_m_s2
        self.modes.gcs_timeout_s = v["FS_GCS_TIMEOUT"]
        self.modes.ekf_failsafe = bool(v["FS_EKF_ACTION"])
        self.modes.ekf_threshold = v["FS_EKF_THRESH"]
        self.modes.target_timeout_s = v["GUID_TIMEOUT"]
        self.modes.battery_settings = BatterySettings(
            v["BATT_CAPACITY"],
            v["BATT_LOW_VOLT"],
            v["BATT_CRT_VOLT"],
            v["BATT_LOW_MAH"],
            v["BATT_CRT_MAH"],
            v["BATT_LOW_TIMER"],
            int(v["BATT_FS_LOW_ACT"]),
            int(v["BATT_FS_CRT_ACT"]),
        )
        self.modes.fence = FenceSettings(
            bool(v["FENCE_ENABLE"]),
            FenceType(int(v["FENCE_TYPE"])),
            int(v["FENCE_ACTION"]),
            v["FENCE_ALT_MAX"],
            v["FENCE_RADIUS"],
            v["FENCE_MARGIN"],
        )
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
        if not math.isfinite(self.vehicle.state.sum()):  # one reduction: a NaN or inf anywhere makes the sum so
            failures.append("state not finite")
        if not self.vehicle.navigation_aligned():
            failures.append("EKF not aligned")
        failures += self.modes.fence_failures(self.position_m())
        return failures

    def statustext(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        """Send a STATUSTEXT (and log it)."""
        LOG.info("%s", text)
        self.link.send(M.MAVLink_statustext_message(severity, text.encode("utf-8")[:50], 0, 0))

    def announce_events(self) -> None:
        """STATUSTEXT for every event the mode logic collected (failsafes as warnings)."""
        events, self.modes.events = self.modes.events, []
        for event in events:
            self.statustext(event.text, MAV_SEVERITY[event.severity])

    def set_parameter(self, name: str, value: float) -> str | None:
        """Set a parameter; None or the reason it was refused (the old value is kept)."""
        try:
            candidate, value = self.parameters.candidate(name, value)
        except ParameterError as error:
            return f"{error}"
        locked = BY_NAME[name].locked_when_armed
        if locked and self.modes.armed and value != self.parameters[name]:
            return f"{name} refused: disarm first (changes the controller)"
        if locked:
            try:
                configuration = build_configuration(candidate)
            except (ParameterError, GaitError, ValueError) as error:
                return f"{name} refused: {error}"
            self.vehicle.configure(configuration)
            self.configuration_error = None
            self._prearm_cache = None
        self.parameters.commit(candidate)
        if name in SIM_BY_NAME:  # the world changes under the flying vehicle
            self.battery.model = battery_model(candidate)
            self.vehicle.set_world(world_from_sim_values(self.world, candidate, self.home.lat_deg))
            self.vehicle.set_engine_efficiency(engine_efficiency(candidate))
            self.vehicle.set_gps_disabled(not candidate["SIM_GPS1_ENABLE"])
        self._apply_mode_parameters()
        return None

    # --- the loop ------------------------------------------------------------------------------------------------

    def run(self, stop_after_sim_s: float = math.inf, ready: Callable[[], None] | None = None) -> None:
        """Run until stopped (SIGINT/SIGTERM or ``running = False``) or ``stop_after_sim_s`` of sim time; ``ready`` is
        called once the compiled code is loaded, just before the clock starts."""
        step = self.vehicle.step_s
        self.warm_up()
        if ready is not None:
            ready()
        self.wall_start = time.monotonic()
        self.sim_start = self.vehicle.time_s
        self.statustext(
            f"sitl-tiltrotor {'.'.join(map(str, VERSION))}: {self.vehicle.gait.label}, speedup {self.speedup:g}"
        )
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
                if target_sim - self.vehicle.time_s > catch_up_limit_s(self.speedup):
                    self._lagging(now, target_sim)
                self._send_due_telemetry()
                wait = 0.0 if due - batch >= 1 else wait
            if wait > 0.0:  # until the wanted ticks are due (incoming datagrams end the wait at once)
                wait = min(wait, (self.vehicle.time_s + wanted * step - target_sim) / self.speedup)
            self._update_missions()
            self._update_logs()
            if now - self._peers_swept_wall > 1.0:
                self.link.forget_silent(now)
                self._peers_swept_wall = now
            readable, _, _ = select.select(self.link.filenos(), [], [], max(0.0, wait))
            if readable:
                self.receive()

    def receive(self) -> None:
        """Hand every message waiting on the link to its handler; a handler's fault skips that message only."""
        for peer, message in self.link.receive():
            try:
                self.handle(peer, message)
            except Exception as error:  # never let one message take the vehicle down
                self._report_fault(message.get_type(), error)

    def step(self, ticks: int) -> None:
        """One turn of the loop without its clock (in-process drivers and tests): ``ticks`` of flight, the telemetry
        due, the mission protocols and logs, and every message waiting."""
        self._advance(ticks)
        self._send_due_telemetry()
        self._update_missions()
        self._update_logs()
        self.receive()

    def _update_logs(self) -> None:
        """A log opens at arming and closes at disarming; a download in progress sends its next LOG_DATA batch."""
        if self.logs is None:
            return
        if self.modes.armed and not self.logs.writing:
            self.logs.start()
        elif not self.modes.armed and self.logs.writing:
            self.logs.stop()
        if self._log_peer is not None:
            for chunk in self.logs.pending_data():
                data = chunk.data + bytes(LOG_DATA_BYTES - len(chunk.data))
                self.link.send(
                    M.MAVLink_log_data_message(chunk.log_id, chunk.offset, len(chunk.data), data), [self._log_peer]
                )

    def set_signing_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        """Sign with ``key`` (None: stop signing) and keep it in the signing file beside --params (if any)."""
        self.link.set_signing_key(key, initial_timestamp)
        self.statustext("Signing on" if key is not None else "Signing off")
        path = signing_file(self.parameters.path)
        if path is None:
            return
        try:
            if key is None:
                path.unlink(missing_ok=True)
            else:
                path.write_text(key.hex() + "\n")
        except OSError as error:
            self.statustext(f"Signing key not saved: {error.strerror}", M.MAV_SEVERITY_WARNING)

    def close_logs(self) -> None:
        """Close the log being written (at shutdown)."""
        if self.logs is not None:
            self.logs.stop()

    def send_mission_replies(self, peer: Peer, replies: list, float_item: bool = False) -> None:
        """MAVLink messages for the mission protocol's replies, to ``peer``."""
        for reply in replies:
            self.link.send(reply_message(reply, float_item), [peer])

    def _update_missions(self) -> None:
        now = time.monotonic()
        for protocol in self.missions.values():
            if protocol.receiving:
                for reply in protocol.update(now):
                    peer = next((p for p in self.link.peers.values() if p.system_id == reply.system), None)
                    if peer is not None:
                        self.link.send(reply_message(reply), [peer])
            if protocol.changed:
                protocol.changed = False
                if protocol.mission_type in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE):
                    self._mission_changed()
                if protocol.mission_type == M.MAV_MISSION_TYPE_MISSION and self.mission_file is not None:
                    try:  # saved before it is announced: whoever reads the announcement finds the file written
                        save_wpl(self.mission_file, protocol.items)
                    except OSError as error:
                        self.statustext(f"Mission not saved: {error.strerror}", M.MAV_SEVERITY_WARNING)
                self.statustext(f"{_MISSION_NAMES[protocol.mission_type]}: {len(protocol.items)} items stored")

    def _lagging(self, now: float, target_sim: float) -> None:
        behind = target_sim - self.vehicle.time_s
        if now - self.lag_warned_wall > 10.0:
            self.statustext(f"SITL lagging: {behind:.2f} s behind speedup {self.speedup:g}", M.MAV_SEVERITY_WARNING)
            self.lag_warned_wall = now
        # Re-anchor so that the process does not try to catch up forever.
        self.sim_start = self.vehicle.time_s
        self.wall_start = now

    def _advance(self, ticks: int) -> None:
        silent = math.inf if math.isnan(self.last_gcs_wall) else time.monotonic() - self.last_gcs_wall
        horizontal, vertical, attitude = self.vehicle.navigation_sigma()
        ratio = max(horizontal / 1.0, vertical / 1.0, attitude / 0.1)  # as EKF_STATUS_REPORT's
        nav = self.vehicle.navigation
        command = self.modes.update(
            self.vehicle.time_s,
            nav[NAV.position.slice],
            self.on_ground,
            silent,
            ratio,
            self._flight_check(nav) if self.modes.flying else None,
        )
        self.announce_events()
        if self.modes.mode == Mode.AUTO:
            self.mission_current = self.modes.mission_current
        for seq in self.modes.reached:
            self.link.send(M.MAVLink_mission_item_reached_message(seq))
        self.modes.reached.clear()
        report = self.vehicle.advance(ticks, command)
        self.modes.track(self.vehicle.flown_setpoint)
        self._view = None
        dt = ticks * self.vehicle.step_s
        power = rotor_electrical_power_w(
            self.vehicle.state[ROTOR_SPEED], self.vehicle.params.drag_coefficient_nm_s2, self.battery.model
        )
        self.battery.step(power, dt)
        self.modes.battery_reading(
            self.battery.voltage_v, self.battery.current_a, dt, self.vehicle.time_s, self.position_m()
        )
        if report.flags & FLAG_REJECTED:
            self.statustext("physics refused a step (non-finite); disarming", M.MAV_SEVERITY_CRITICAL)
            self.modes.disarm(force=True)
        self.on_ground = report.on_ground
        if not self.modes.armed and self.on_ground and self.vehicle.navigation_contradicts_rest():
            # Disarmed on the ground, the filter says it moves or is under the ground (a crash's tumble): it holds
            # the ground again by a fresh alignment at rest, as at start-up.
            self.vehicle.align()
            self.statustext("EKF: re-aligned at rest on the ground", M.MAV_SEVERITY_WARNING)

    def _flight_check(self, nav: np.ndarray) -> FlightCheck:
        """What the land detector and the crash check read, from the navigation state ``nav`` (NAV_* layout) and the
        decoupler's desired attitude of the last tick (seed frame). The attitude error is the angle of R_dᵀ R:
        cos = (tr(R_dᵀ R) − 1)/2, tr(R_dᵀ R) = Σ R_d,ij R_ij."""
        rotation = nav[NAV.rotation.slice]
        desired = frames.rotation_from_euler(*self.vehicle.desired_rpy_rad).reshape(9)
        cosine = 0.5 * (float(desired @ rotation) - 1.0)
        error = math.acos(min(1.0, max(-1.0, cosine)))
        lean = math.acos(min(1.0, max(-1.0, float(nav[NAV_R22]))))  # R₃₃: the cosine of the lean
        return FlightCheck(error, lean, -float(nav[NAV_VELOCITY + 2]))

    # --- telemetry -----------------------------------------------------------------------------------------------

    def view(self) -> VehicleView:
        """The vehicle in MAVLink frames, computed once per telemetry round."""
        if self._view is None:
            v = self.vehicle
            s = v.state
            nav = v.navigation
            setpoint = v.setpoint
            elapsed = time.monotonic() - self.wall_start
            pose = Pose(
                frames.vector_seed_to_ned(nav[NAV.position.slice]),
                frames.vector_seed_to_ned(nav[NAV.velocity.slice]),
                np.ascontiguousarray(nav[NAV.rotation.slice].reshape(3, 3)),
                nav[NAV.body_rate.slice].copy(),
            )
            truth = Pose(
                frames.vector_seed_to_ned(s[POSITION]),
                frames.vector_seed_to_ned(s[VELOCITY]),
                np.ascontiguousarray(s[ROTATION].reshape(3, 3)),
                s[BODY_RATE].copy(),
            )
            target = TargetView(
                frames.vector_seed_to_ned(setpoint[SETPOINT_POSITION]),
                frames.vector_seed_to_ned(setpoint[SETPOINT_VELOCITY]),
                frames.vector_seed_to_ned(setpoint[SETPOINT_ACCELERATION]),
                float(-setpoint[SETPOINT_YAW]),
                float(-setpoint[SETPOINT_YAW_RATE]),
            )
            modes, battery, fence = self.modes, self.modes.battery_monitor, self.modes.fence_monitor
            self._view = VehicleView(
                time_s=v.time_s,
                wall_unix_us=int(time.time() * 1e6),
                pose=pose,
                truth=truth,
                rotors=Rotors(s[ROTOR_SPEED].copy(), v.params.rotor_speed_max_rad_s, v.tilt_rad.copy()),
                control=ControlView(v.desired_rpy_rad, v.decoupling_det, (v.time_s / v.gait.period_s) % 1.0, target),
                status=StatusView(
                    modes.mode,
                    modes.armed,
                    modes.flying,
                    modes.armed or not self.prearm_failures(),  # (armed: the checks passed)
                    self.link.system_id,
                    (v.time_s - self.sim_start) / elapsed if elapsed > 0 else 0.0,
                ),
                home=self.home,
                home_ned_m=frames.vector_seed_to_ned(modes.home_m),
                mission=MissionView(
                    self.mission_current,
                    self.missions[M.MAV_MISSION_TYPE_MISSION].count,
                    modes.mode == Mode.AUTO and modes.flying,
                    modes.mission_finished,
                ),
                battery=BatteryView(
                    self.battery.voltage_v,
                    self.battery.current_a,
                    battery.consumed_mah,
                    battery.consumed_j,
                    battery.remaining_pct(modes.battery_settings),
                    int(battery.level),
                ),
                fence=FenceView(modes.fence.enabled, int(fence.breached), fence.count, int(fence.last_breach_s * 1000)),
                navigation=NavigationView(
                    v.navigation_sigma(),
                    v.navigation_aligned(),
                    v.measurement,
                    v.gps_fix_age_s,
                    v.sensors.gps_satellites,
                ),
            )
        return self._view

    def send_now(self, message_id: int, peer: Peer) -> None:
        """Send the current value of ``message_id`` to ``peer``."""
        for message in encode(message_id, self.view()):
            self.link.send(message, [peer])

    def set_interval(self, peer: Peer, message_id: int, interval_s: float) -> None:
        """Stream ``message_id`` to ``peer`` every ``interval_s`` of sim time (0: off), the first one at once."""
        peer.intervals_s[message_id] = interval_s
        peer.next_due_s[message_id] = self.vehicle.time_s
        self.next_telemetry_s = self.vehicle.time_s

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
        self._view = None
        for message_id, peers in due_by_message.items():
            try:
                for message in encode(message_id, self.view()):
                    self.link.send(message, peers)
            except Exception as error:  # one encoder's fault skips its message, never the vehicle
                self._report_fault(f"telemetry {message_id}", error)

    def _report_fault(self, where: str, error: Exception) -> None:
        """A fault in a handler or an encoder: logged each time, reported by STATUSTEXT once per place."""
        LOG.error("fault in %s: %r", where, error)
        if where not in self._faults_reported:
            self._faults_reported.add(where)
            self.statustext(f"Internal error in {where}: skipped", M.MAV_SEVERITY_ERROR)

    # --- incoming messages ---------------------------------------------------------------------------------------

    def _for_us(self, message: mavlink2.MAVLink_message) -> bool:
        system = getattr(message, "target_system", self.link.system_id)
        component = getattr(message, "target_component", 0)
        return system in (0, self.link.system_id) and component in (0, 1)  # 0: broadcast

    def handle(self, peer: Peer, message: mavlink2.MAVLink_message) -> None:
        """Dispatch one incoming message through :data:`HANDLERS`."""
        handler = HANDLERS.get(message.get_msgId())
        if handler is None:
            return
        if hasattr(message, "target_system") and not self._for_us(message):
            return
        handler(self, peer, message)

    def stop_guided(self, reason: str) -> None:
        """ArduPilot's answer to a target it cannot use: in GUIDED flight, stop and hold where the target is."""
        self.statustext(reason, M.MAV_SEVERITY_WARNING)
        if self.modes.mode == Mode.GUIDED and self.modes.flying:
            self.modes.stop(self.vehicle.time_s)

    def set_target(self, message: mavlink2.MAVLink_message, request: TargetRequest) -> None:
        """Hand a decoded target to the mode logic, valid at the message's own time when it carries the vehicle's
        clock (time_boot_ms within the last 2 s), so that link and client latency do not delay a moving reference."""
        if request.kind() is None:
            self.stop_guided(f"target type_mask 0x{message.type_mask:04X} gives no GUIDED sub-mode: stopping")
            return
        valid_at = self.vehicle.time_s
        stamp = getattr(message, "time_boot_ms", 0) / 1000.0
        if 0.0 < stamp <= self.vehicle.time_s and self.vehicle.time_s - stamp < 2.0:
            valid_at = stamp
        nav = self.vehicle.navigation
        refusal = self.modes.set_target(request, valid_at, nav[NAV.position.slice], nav[NAV.velocity.slice])
        if refusal is not None and refusal.kind is RefusalKind.INVALID:
            self.statustext(refusal.text, MAV_SEVERITY[refusal.severity])
        elif refusal is not None:  # not now (not GUIDED, not flying): as ArduPilot, silently
            LOG.debug("%s", refusal.text)


# --- message handlers (message id → function) ----------------------------------------------------------------------


def _ack(process: VehicleProcess, peer: Peer, message: mavlink2.MAVLink_message, result: int) -> None:
    process.link.send(
        M.MAVLink_command_ack_message(
            message.command, result, 0, 0, message.get_srcSystem(), message.get_srcComponent()
        ),
        [peer],
    )


def on_command_long(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    params = [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7]
    _ack(process, peer, m, commands.execute(process, peer, m.command, params))


def on_command_int(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    params = [m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z]
    _ack(process, peer, m, commands.execute(process, peer, m.command, params, m.frame))


def on_set_mode(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if m.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        commands.set_mode(process, int(m.custom_mode))


def on_request_data_stream(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    for message_id in DATA_STREAMS.get(m.req_stream_id, ()):
        off = m.start_stop == 0 or m.req_message_rate == 0
        process.set_interval(peer, message_id, 0.0 if off else 1.0 / m.req_message_rate)


def on_heartbeat(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """Only the heartbeat of SYSID_MYGCS keeps the GCS failsafe away, as ArduPilot's."""
    if m.get_srcSystem() == int(process.parameters["SYSID_MYGCS"]):
        process.last_gcs_wall = time.monotonic()


def on_timesync(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if m.tc1 == 0:
        process.link.send(M.MAVLink_timesync_message(int(process.vehicle.time_s * 1e9), m.ts1), [peer])


def on_ping(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if m.target_system == 0:
        process.link.send(M.MAVLink_ping_message(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent()), [peer])


def on_file_transfer_protocol(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    payload = ftp.reply(bytes(m.payload))
    process.link.send(
        M.MAVLink_file_transfer_protocol_message(0, m.get_srcSystem(), m.get_srcComponent(), list(payload)), [peer]
    )


def _mission(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> MissionProtocol | None:
    """The protocol of the message's mission type; an unknown type is answered UNSUPPORTED (None)."""
    protocol = process.missions.get(getattr(m, "mission_type", M.MAV_MISSION_TYPE_MISSION))
    if protocol is None:
        process.link.send(
            M.MAVLink_mission_ack_message(
                m.get_srcSystem(), m.get_srcComponent(), M.MAV_MISSION_UNSUPPORTED, m.mission_type
            ),
            [peer],
        )
    return protocol


def _source(m: mavlink2.MAVLink_message) -> tuple[int, int]:
    return m.get_srcSystem(), m.get_srcComponent()


def on_mission_request_list(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if (protocol := _mission(process, peer, m)) is not None:
        process.send_mission_replies(peer, protocol.on_request_list(_source(m)))


def on_mission_count(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if (protocol := _mission(process, peer, m)) is not None:
        process.send_mission_replies(peer, protocol.on_count(_source(m), m.count, time.monotonic()))


def on_mission_item(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """MISSION_ITEM_INT, and the float MISSION_ITEM that older ground stations send; current = 2 is a GUIDED "go
    there" (MAVProxy's ``guided LAT LON ALT``), answered with MISSION_ACK, as ArduPilot."""
    if m.current == 2 and getattr(m, "mission_type", M.MAV_MISSION_TYPE_MISSION) == M.MAV_MISSION_TYPE_MISSION:
        item = item_from_message(m)
        params = commands.location_params(process, [0.0] * 4 + [float(item.x), float(item.y), item.z], item.frame)
        result = commands.do_reposition(process, peer, params)
        process.link.send(
            M.MAVLink_mission_ack_message(
                m.get_srcSystem(),
                m.get_srcComponent(),
                M.MAV_MISSION_ACCEPTED if result == M.MAV_RESULT_ACCEPTED else M.MAV_MISSION_ERROR,
                M.MAV_MISSION_TYPE_MISSION,
            ),
            [peer],
        )
        return
    if (protocol := _mission(process, peer, m)) is not None:
        process.send_mission_replies(peer, protocol.on_item(_source(m), item_from_message(m), time.monotonic()))


def on_mission_request(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """MISSION_REQUEST_INT → MISSION_ITEM_INT; MISSION_REQUEST → MISSION_ITEM."""
    if (protocol := _mission(process, peer, m)) is not None:
        float_item = m.get_msgId() == M.MAVLINK_MSG_ID_MISSION_REQUEST
        process.send_mission_replies(peer, protocol.on_request(_source(m), m.seq), float_item)


def on_mission_clear_all(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if (protocol := _mission(process, peer, m)) is not None:
        process.send_mission_replies(peer, protocol.on_clear_all(_source(m)))


def on_mission_set_current(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """MISSION_SET_CURRENT (deprecated for MAV_CMD_DO_SET_MISSION_CURRENT, served alike): MISSION_CURRENT back."""
    commands.set_mission_current(process, m.seq)
    process.send_now(M.MAVLINK_MSG_ID_MISSION_CURRENT, peer)


def on_param_request_list(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    for index in range(len(process.parameters.values)):
        process.link.send(process.parameters.param_value(index), [peer])


def on_param_request_read(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    name = param_name(m.param_id)
    index = process.parameters.index_of(name, m.param_index)
    if index is None:
        process.statustext(f"unknown parameter {name!r}", M.MAV_SEVERITY_WARNING)
        return
    process.link.send(process.parameters.param_value(index), [peer])


def on_param_set(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    name = param_name(m.param_id)
    index = process.parameters.index_of(name)
    if index is None:
        process.statustext(f"unknown parameter {name!r}", M.MAV_SEVERITY_WARNING)
        return
    reason = process.set_parameter(name, float(m.param_value))
    if reason:
        process.statustext(reason, M.MAV_SEVERITY_WARNING)
    process.link.send(process.parameters.param_value(index))  # to every link, as ArduPilot


def on_set_position_target_local_ned(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    view = process.view()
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
        process.stop_guided(f"{error}: stopping")
        return
    process.set_target(m, request)


def on_setup_signing(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """SETUP_SIGNING: the key signs every link from now on (all zeros: signing off), kept beside the --params file so
    that it survives a restart, as ArduPilot keeps it in its storage; no reply, as ArduPilot."""
    key = bytes(m.secret_key)
    process.set_signing_key(None if not any(key) else key, m.initial_timestamp)


def on_log_request_list(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """LOG_ENTRY for each log in [start, end] (one with num_logs 0 when there are none, as ArduPilot)."""
    logs = process.logs.entries() if process.logs is not None else []
    last = logs[-1].log_id if logs else 0
    listed = [e for e in logs if m.start <= e.log_id <= m.end]
    for entry in listed:
        process.link.send(
            M.MAVLink_log_entry_message(entry.log_id, len(logs), last, entry.time_utc, entry.size), [peer]
        )
    if not listed:
        process.link.send(M.MAVLink_log_entry_message(0, len(logs), last, 0, 0), [peer])


def on_log_request_data(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if process.logs is not None and process.logs.request_data(m.id, m.ofs, m.count):
        process._log_peer = peer
    else:
        process.link.send(M.MAVLink_log_data_message(m.id, m.ofs, 0, bytes(LOG_DATA_BYTES)), [peer])


def on_log_erase(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if process.logs is not None:
        process.logs.erase()
        process.statustext("Logs erased")


def on_log_request_end(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    if process.logs is not None:
        process.logs.end()
    process._log_peer = None


def on_set_home_position(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    """SET_HOME_POSITION: latitude, longitude [degE7], altitude [mm above mean sea level]."""
    params = commands.location_params(
        process, [0.0] * 4 + [float(m.latitude), float(m.longitude), m.altitude * 1e-3], M.MAV_FRAME_GLOBAL_INT
    )
    if commands.do_set_home(process, peer, params) != M.MAV_RESULT_ACCEPTED:
        process.statustext("SET_HOME_POSITION refused: location out of range", M.MAV_SEVERITY_WARNING)


def on_set_position_target_global_int(process: VehicleProcess, peer: Peer, m: mavlink2.MAVLink_message) -> None:
    relative = (M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT)
    if m.coordinate_frame not in (M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL, *relative):
        process.stop_guided(f"target frame {m.coordinate_frame} not supported: stopping")
        return
    north, east = process.home.to_local(m.lat_int * 1e-7, m.lon_int * 1e-7)
    altitude = m.alt if m.coordinate_frame in relative else m.alt - process.home.alt_m
    request = global_target_request(
        m.type_mask,
        np.array([north, east, -altitude]),
        np.array([m.vx, m.vy, m.vz]),
        np.array([m.afx, m.afy, m.afz]),
        m.yaw,
        m.yaw_rate,
    )
    process.set_target(m, request)


Handler = Callable[[VehicleProcess, Peer, mavlink2.MAVLink_message], None]

#: Incoming message id → handler; anything else is ignored.
HANDLERS: dict[int, Handler] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: on_heartbeat,
    M.MAVLINK_MSG_ID_COMMAND_LONG: on_command_long,
    M.MAVLINK_MSG_ID_COMMAND_INT: on_command_int,
    M.MAVLINK_MSG_ID_SET_MODE: on_set_mode,
    M.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: on_request_data_stream,
    M.MAVLINK_MSG_ID_TIMESYNC: on_timesync,
    M.MAVLINK_MSG_ID_PING: on_ping,
    M.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: on_file_transfer_protocol,
    M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: on_mission_request_list,
    M.MAVLINK_MSG_ID_MISSION_COUNT: on_mission_count,
    M.MAVLINK_MSG_ID_MISSION_ITEM_INT: on_mission_item,
    M.MAVLINK_MSG_ID_MISSION_ITEM: on_mission_item,
    M.MAVLINK_MSG_ID_SET_HOME_POSITION: on_set_home_position,
    M.MAVLINK_MSG_ID_SETUP_SIGNING: on_setup_signing,
    M.MAVLINK_MSG_ID_LOG_REQUEST_LIST: on_log_request_list,
    M.MAVLINK_MSG_ID_LOG_REQUEST_DATA: on_log_request_data,
    M.MAVLINK_MSG_ID_LOG_ERASE: on_log_erase,
    M.MAVLINK_MSG_ID_LOG_REQUEST_END: on_log_request_end,
    M.MAVLINK_MSG_ID_MISSION_REQUEST_INT: on_mission_request,
    M.MAVLINK_MSG_ID_MISSION_REQUEST: on_mission_request,
    M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: on_mission_clear_all,
    M.MAVLINK_MSG_ID_MISSION_SET_CURRENT: on_mission_set_current,
    M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: on_param_request_list,
    M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: on_param_request_read,
    M.MAVLINK_MSG_ID_PARAM_SET: on_param_set,
    M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: on_set_position_target_local_ned,
    M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: on_set_position_target_global_int,
}
