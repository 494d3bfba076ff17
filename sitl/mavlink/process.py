"""The vehicle process: physics + autopilot at 1 kHz of sim time, paced to ``speedup`` × wall time, speaking MAVLink 2
as an ArduPilot Copter SITL does (docs/sitl.md).

:class:`VehicleProcess` owns the simulated vehicle (:mod:`sitl.simulated_vehicle`), the mode logic
(:mod:`autopilot.modes`), the parameters (:mod:`sitl.mavlink.params`) and a link (:class:`sitl.mavlink.face.Link`). Its
loop asks the pacer (:mod:`sitl.mavlink.pacing`) what is due, advances the vehicle in batches, hands every incoming
message to its handler (:data:`sitl.mavlink.handlers.HANDLERS`) and sends what the telemetry scheduler
(:mod:`sitl.mavlink.scheduler`) says is due, encoded by :mod:`sitl.mavlink.telemetry` from one
:class:`~sitl.mavlink.view.VehicleView`. The handlers see it through :class:`sitl.mavlink.face.VehicleFace`; logs and
the signing key are :mod:`sitl.mavlink.storage`'s. Frames: the vehicle works in the seed frame (Z up); everything on
the wire is NED/FRD through :mod:`autopilot.frames`.
"""

from __future__ import annotations

import logging
import math
import select
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot import frames
from autopilot.events import RefusalKind
from autopilot.gaits import GaitError
from autopilot.modes import MISSION_MODES, Command, FlightCheck, Mode, ModeLogic, Motors
from autopilot.navigation import NAV, NAV_R22, NAV_VELOCITY
from autopilot.parameter_table import (
    ParameterError,
    build_configuration,
    configure_modes,
    default_values,
    navigation_gates,
)
from autopilot.singularity import level_singular
from autopilot.targets import TargetRequest, hold
from sitl.battery_pack import Battery, rotor_electrical_power_w
from sitl.mavlink.conventions import MAV_SEVERITY
from sitl.mavlink.face import Link
from sitl.mavlink.handlers import HANDLERS
from sitl.mavlink.link import Peer
from sitl.mavlink.missions import (
    CAPACITY,
    MissionItem,
    MissionProtocol,
    fence_zones,
    mission_steps,
    reply_message,
    save_wpl,
)
from sitl.mavlink.pacing import Pacer
from sitl.mavlink.params import BY_NAME, ParameterStore
from sitl.mavlink.scheduler import TelemetryScheduler
from sitl.mavlink.snapshot import vehicle_view
from sitl.mavlink.storage import VehicleStorage
from sitl.mavlink.telemetry import ENCODERS, VERSION, encode
from sitl.mavlink.view import (
    Home,
    MissionView,
    VehicleView,
)
from sitl.physics import FLAG_REJECTED, ROTATION, ROTOR_SPEED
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


ARMING_CHECK_ALL = 1  # ARMING_CHECK's bits (ArduPilot's AP_Arming::ArmingChecks)
ARMING_CHECK_GPS = 8


class VehicleProcess:
    """The SITL vehicle: see the module docstring. ``home``: where the local origin is; ``heading_deg``: the initial
    heading (NED, degrees from north)."""

    def __init__(
        self,
        link: Link,
        speedup: float,
        home: Home,
        heading_deg: float,
        parameters: ParameterStore,
        mission_file: Path | None = None,
        mission: tuple[MissionItem, ...] = (),
        world: WorldProfile = IDEAL,
        nav: str = "truth",
        log_dir: Path | None = None,
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        #: The wall clock [s] that the pacing, the GCS silence, the mission protocol's timeouts and the peer sweep
        #: read; a stepped driver (tests) hands one that follows its own clock, so these stay deterministic.
        self.wall_clock = wall_clock
        self.link = link
        self.storage = VehicleStorage(log_dir, parameters.path)  # a log per arming, the signing key
        link.flight_log = self.storage.logs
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
        self.pacer = Pacer(speedup, self.vehicle.step_s)
        self.pacer.start(wall_clock(), 0.0)
        self.scheduler = TelemetryScheduler()
        self.last_gcs_wall = math.nan  # the last heartbeat of SYSID_MYGCS [wall s]; NaN: none yet
        self._peers_swept_wall = -1e9
        self._faults_reported: set[str] = set()
        self._prearm_cache: list[str] | None = None
        self._view: VehicleView | None = None
        self.health = self.vehicle.navigation_health()  # the filter's health record, once per batch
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
        self.mission_changed()

    def mission_changed(self) -> None:
        """Hand the stored mission to the mode logic as steps in the seed frame (AUTO flies them)."""
        self.modes.mission_changed(
            mission_steps(
                self.missions[M.MAV_MISSION_TYPE_MISSION].items, self.home.lat_deg, self.home.lon_deg, self.home.alt_m
            )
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
        """Compile (or load from the cache) every batch kind on a throwaway vehicle, and the telemetry's helpers on a
        view of this one, before the clock starts: nothing compiles after the readiness line."""
        scratch = SimulatedVehicle(
            self.vehicle.configuration, self.vehicle.idle_speed_rad_s, nav=self.vehicle.nav_source
        )
        for motors in (Motors.DISARMED, Motors.IDLE, Motors.FLYING):
            scratch.advance(2, Command(motors, hold(np.zeros(3), 0.0, 0.0)))
        view = self.view()  # the telemetry's own compiled helpers (attitude from the rotation, wrapped angles)
        for message_id in ENCODERS:
            encode(message_id, view)
        self._view = None

    # --- what the handlers see (sitl.mavlink.face.VehicleFace) ------------------------------------------------------

    @property
    def time_s(self) -> float:
        """Sim time since boot [s]."""
        return self.vehicle.time_s

    @property
    def step_s(self) -> float:
        return self.vehicle.step_s

    def send(self, message: mavlink2.MAVLink_message, peers: Iterable[Peer] | None = None) -> None:
        """To ``peers`` (None: every recipient)."""
        self.link.send(message, peers)

    def heard_gcs(self) -> None:
        """A heartbeat of SYSID_MYGCS: the GCS failsafe's clock restarts."""
        self.last_gcs_wall = self.wall_clock()

    def position_m(self) -> np.ndarray:
        """The vehicle's position as the autopilot knows it (seed frame, Z up) [m], a copy."""
        return self.vehicle.navigation[NAV.position.slice]

    def _apply_mode_parameters(self) -> None:
        configure_modes(self.modes, self.parameters.values, self.vehicle.params.gravity_m_s2)
        self.vehicle.set_navigation_gates(navigation_gates(self.parameters.values))
        self.vehicle.idle_speed_rad_s = self.parameters["IDLE_SPEED"]

    def prearm_failures(self) -> list[str]:
        """Reasons the vehicle may not arm (empty: it may). The gait check is cached until the configuration changes.
        ARMING_CHECK's bits 1 (all) and 8 (GPS lock) ask for the EKF's alignment; the controller's (a vehicle without
        a valid controller cannot fly), the state's and the fence's are mandatory, as ArduPilot's mandatory checks."""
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
        if int(self.parameters["ARMING_CHECK"]) & (ARMING_CHECK_ALL | ARMING_CHECK_GPS) and not self.health.aligned:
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
        sent = value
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
        self.parameters.commit(candidate, name, sent)
        if value != sent:  # ArduPilot stores what was sent and constrains what it flies
            self.statustext(
                f"{name} {sent:g} out of range: flying {value:g}",  # within STATUSTEXT's 50 characters
                M.MAV_SEVERITY_WARNING,
            )
        if name in SIM_BY_NAME:  # the world changes under the flying vehicle
            self.battery.model = battery_model(candidate)
            world = world_from_sim_values(self.world, candidate, self.home.lat_deg)
            self.vehicle.set_world(world)
            if world.wind.blows and not world.aero.drags:
                self.statustext(
                    f"{name}: no drag, no push: set SIM_DRAG_*",  # docs/sitl.md: the values and why
                    M.MAV_SEVERITY_WARNING,
                )
            self.vehicle.set_engine_efficiency(engine_efficiency(candidate))
            self.vehicle.set_gps_disabled(not candidate["SIM_GPS1_ENABLE"])
        self._apply_mode_parameters()
        return None

    # --- the loop ------------------------------------------------------------------------------------------------

    def run(self, stop_after_sim_s: float = math.inf, ready: Callable[[], None] | None = None) -> None:
        """Run until stopped (SIGINT/SIGTERM or ``running = False``) or ``stop_after_sim_s`` of sim time; ``ready`` is
        called once the compiled code is loaded, just before the clock starts."""
        self.warm_up()
        if ready is not None:
            ready()
        self.pacer.start(self.wall_clock(), self.vehicle.time_s)
        self.statustext(
            f"sitl-tiltrotor {'.'.join(map(str, VERSION))}: {self.vehicle.gait.label}, speedup {self.speedup:g}"
        )
        while self.running and self.vehicle.time_s < stop_after_sim_s:
            now = self.wall_clock()
            plan = self.pacer.plan(now, self.vehicle.time_s, self.scheduler.next_due_s)
            if plan.ticks:
                self._advance(plan.ticks)
                behind = self.pacer.lagging(now, plan, self.vehicle.time_s)
                if behind is not None:
                    self.statustext(
                        f"SITL lagging: {behind:.2f} s behind speedup {self.speedup:g}", M.MAV_SEVERITY_WARNING
                    )
                self._send_due_telemetry()
            wait = self.pacer.wait_s(plan, self.vehicle.time_s)
            self._update_missions()
            self._update_logs()
            if now - self._peers_swept_wall > 1.0:
                self.link.forget_silent(now)
                self._peers_swept_wall = now
            readable, _, _ = select.select(self.link.filenos(), [], [], wait)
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
        for message, peer in self.storage.update(self.modes.armed):
            self.link.send(message, [peer])

    def set_signing_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        """Sign with ``key`` (None: stop signing) and keep it in the signing file beside --params (if any)."""
        self.link.set_signing_key(key, initial_timestamp)
        self.statustext("Signing on" if key is not None else "Signing off")
        error = self.storage.save_signing_key(key)
        if error is not None:
            self.statustext(f"Signing key not saved: {error}", M.MAV_SEVERITY_WARNING)

    def close_logs(self) -> None:
        """Close the log being written (at shutdown)."""
        self.storage.close()

    def _update_missions(self) -> None:
        now = self.wall_clock()
        for protocol in self.missions.values():
            if protocol.receiving:
                for reply in protocol.update(now):
                    peer = next((p for p in self.link.peers.values() if p.system_id == reply.system), None)
                    if peer is not None:
                        self.link.send(reply_message(reply), [peer])
        self.store_missions()

    def store_missions(self) -> None:
        """Act on every list an upload or a clear changed: hand it to the mode logic and write the ``--mission`` file
        (durably), then announce it. The handlers call it before they send the upload's MISSION_ACK, so that a ground
        station that reads the ACK finds the file written and the new list in force."""
        for protocol in self.missions.values():
            if protocol.changed:
                protocol.changed = False
                if protocol.mission_type in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE):
                    self.mission_changed()
                if protocol.mission_type == M.MAV_MISSION_TYPE_MISSION and self.mission_file is not None:
                    try:
                        save_wpl(self.mission_file, protocol.items)
                    except OSError as error:
                        self.statustext(f"Mission not saved: {error.strerror}", M.MAV_SEVERITY_WARNING)
                self.statustext(f"{_MISSION_NAMES[protocol.mission_type]}: {len(protocol.items)} items stored")

    def _advance(self, ticks: int) -> None:
        silent = math.inf if math.isnan(self.last_gcs_wall) else self.wall_clock() - self.last_gcs_wall
        nav = self.vehicle.navigation
        command = self.modes.update(
            self.vehicle.time_s,
            nav[NAV.position.slice],
            self.on_ground,
            silent,
            self.health.variance_ratio,
            self._flight_check(nav) if self.modes.flying else None,
        )
        self.announce_events()
        if self.modes.mode in MISSION_MODES:
            self.mission_current = self.modes.mission_current
        for seq in self.modes.reached:
            self.link.send(M.MAVLink_mission_item_reached_message(seq))
        self.modes.reached.clear()
        report = self.vehicle.advance(ticks, command)
        self.health = self.vehicle.navigation_health()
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
            self.health = self.vehicle.navigation_health()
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
            modes = self.modes
            mission = MissionView(
                self.mission_current,
                self.missions[M.MAV_MISSION_TYPE_MISSION].count,
                modes.mode in MISSION_MODES and modes.flying,
                modes.mission_finished,
            )
            self._view = vehicle_view(
                self.vehicle,
                modes,
                self.battery,
                self.home,
                self.link.system_id,
                mission,
                modes.armed or not self.prearm_failures(),  # (armed: the checks passed)
                self.pacer.achieved_speedup(self.wall_clock(), self.vehicle.time_s),
                self.health,
            )
        return self._view

    def send_now(self, message_id: int, peer: Peer) -> None:
        """Send the current value of ``message_id`` to ``peer`` (from a fresh view: a command that has just changed
        the vehicle, DO_SET_HOME say, answers with the change, not with this telemetry round's view)."""
        self._view = None
        for message in encode(message_id, self.view()):
            self.link.send(message, [peer])

    def set_interval(self, peer: Peer, message_id: int, interval_s: float) -> None:
        """Stream ``message_id`` to ``peer`` every ``interval_s`` of sim time (0: off), the first one at once."""
        self.scheduler.set_interval(peer, message_id, interval_s, self.vehicle.time_s)

    def time_boot_ms(self) -> int:
        """Sim time since boot [ms] (the vehicle's clock on the wire)."""
        return int(round(self.vehicle.time_s * 1000.0))

    def _send_due_telemetry(self) -> None:
        due_by_message = self.scheduler.due(self.vehicle.time_s, self.link.peers.values())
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
