"""The vehicle process: physics + autopilot at 1 kHz of sim time, paced to ``speedup`` × wall time, speaking MAVLink 2
as an ArduPilot Copter SITL does (docs/sitl.md).

:class:`VehicleProcess` owns the simulated vehicle (:mod:`sitl.simulated_vehicle`), the mode logic
(:mod:`autopilot.modes`), the parameters (:mod:`sitl.mavlink.params`) and a link (:class:`sitl.mavlink.face.Link`). Its
loop asks the pacer (:mod:`sitl.mavlink.pacing`) what is due, advances the vehicle in batches, hands every incoming
message to its handler (:func:`sitl.mavlink.handlers.dispatch`) and sends what the telemetry scheduler
(:mod:`sitl.mavlink.scheduler`) says is due, encoded by :mod:`sitl.mavlink.telemetry` from one
:class:`~sitl.mavlink.view.VehicleView`. The handlers see it through :class:`sitl.mavlink.face.VehicleFace`. Its
services: what a parameter change rebuilds (:mod:`sitl.mavlink.parameter_effects`), the pre-arm checks
(:mod:`sitl.mavlink.prearm`), the stored lists (:mod:`sitl.mavlink.mission_store`), logs and the signing key
(:mod:`sitl.mavlink.storage`). Frames: the vehicle works in the seed frame (Z up); everything on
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
from autopilot.events import Event, Refusal
from autopilot.modes import MISSION_MODES, FlightCheck
from autopilot.navigation import NAV, NAV_R22, NAV_VELOCITY
from sitl.mavlink.conventions import MAV_SEVERITY
from sitl.mavlink.face import Link
from sitl.mavlink.handlers import dispatch
from sitl.mavlink.link import Peer
from sitl.mavlink.mission_store import MissionStore
from sitl.mavlink.missions import MissionItem, reply_message
from sitl.mavlink.outbox import Outbox
from sitl.mavlink.pacing import Pacer
from sitl.mavlink.parameter_effects import ParameterEffects
from sitl.mavlink.params import ParameterStore
from sitl.mavlink.prearm import PrearmChecks
from sitl.mavlink.snapshot import vehicle_view
from sitl.mavlink.storage import VehicleStorage
from sitl.mavlink.telemetry import ENCODERS, VERSION, encode
from sitl.mavlink.view import Home, VehicleView
from sitl.physics import FLAG_REJECTED, ROTATION, ROTOR_SPEED
from sitl.world import IDEAL, WorldProfile

LOG = logging.getLogger("sitl")
M = mavlink2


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
        self.home, self.parameters = home, parameters
        parameters.values["SIM_SPEEDUP"] = speedup  # the flag sets it at start, as sim_vehicle.py's --speedup
        self.effects, error = ParameterEffects.assemble(parameters.values, world, home.lat_deg, nav)
        self.vehicle, self.battery, self.modes = self.effects.vehicle, self.effects.battery, self.effects.modes
        self.rc = self.effects.rc
        self.prearm = PrearmChecks(error)
        yaw_seed = -math.radians(heading_deg)
        self.vehicle.state[ROTATION] = frames.rotation_from_euler(0.0, 0.0, yaw_seed).reshape(9)
        self.vehicle.align()  # on the EKF: level and heading from the sensors at rest
        self.effects.apply_modes(parameters.values)
        self.modes.hold_at(0.0, self.position_m(), yaw_seed)
        self.running, self.reboot_requested, self.on_ground = True, False, True
        self.pacer = Pacer(speedup, self.vehicle.step_s)
        self.pacer.start(wall_clock(), 0.0)
        self.outbox = Outbox(link, self._build_view)
        self.last_gcs_wall = math.nan  # the last heartbeat of SYSID_MYGCS [wall s]; NaN: none yet
        self._peers_swept_wall = -1e9
        self.health = self.vehicle.navigation_health()  # the filter's health record, once per batch
        self.mission_store = MissionStore(home, mission, mission_file, self.modes, parameters)
        self.missions = self.mission_store.protocols
        self.mission_current = 0  # the item AUTO would fly (MISSION_CURRENT); 0 is home

    def set_home(self, home_m: np.ndarray) -> None:
        """Home moves to ``home_m`` (seed frame): RTL returns there and HOME_POSITION reports it; the local origin
        stays."""
        self.modes.home_m = np.array(home_m, dtype=np.float64)
        self.mission_store.hand_over()  # item 0 and the RELATIVE_ALT items follow home
        self.statustext("Home set")
        for peer in self.link.peers.values():
            self.send_now(M.MAVLINK_MSG_ID_HOME_POSITION, peer)

    def warm_up(self) -> None:
        """Compile (or load from the cache) every batch kind and the telemetry's helpers (attitude, wrapped angles)
        before the clock starts: nothing compiles after the readiness line."""
        self.vehicle.warm_up()
        for message_id in ENCODERS:
            encode(message_id, self.view())
        self.outbox.changed()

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

    def request_reboot(self) -> None:
        self.running, self.reboot_requested = False, True

    def position_m(self) -> np.ndarray:
        """The vehicle's position as the autopilot knows it (seed frame, Z up) [m], a copy."""
        return self.vehicle.navigation[NAV.position.slice]

    def velocity_m_s(self) -> np.ndarray:
        """The vehicle's velocity as the autopilot knows it (seed frame, Z up) [m/s], a copy."""
        return self.vehicle.navigation[NAV.velocity.slice]

    def prearm_failures(self) -> list[str]:
        """Reasons the vehicle may not arm (empty: it may): :class:`sitl.mavlink.prearm.PrearmChecks`."""
        return self.prearm.failures(self.vehicle, int(self.parameters["ARMING_CHECK"]), self.health, self.modes)

    def say(self, events: Iterable[Event]) -> None:
        """A STATUSTEXT for each event, at its severity."""
        for event in events:
            self.statustext(event.text, MAV_SEVERITY[event.severity])

    def announce_events(self) -> None:
        """STATUSTEXT for every event the mode logic collected (failsafes as warnings)."""
        self.say(self.modes.take_events())

    def set_parameter(self, name: str, value: float) -> Refusal | None:
        """Set a parameter and rebuild what it affects (:mod:`sitl.mavlink.parameter_effects`); None or the reason it
        was refused (the old value is kept)."""
        change = self.effects.change(self.parameters, name, value)
        if change.reconfigured:
            self.prearm.reconfigured()
        if change.speedup is not None:
            self.pacer.set_speedup(change.speedup, self.wall_clock(), self.vehicle.time_s)
        self.say(change.notices)
        return change.refusal

    # --- the loop ------------------------------------------------------------------------------------------------

    def run(self, stop_after_sim_s: float = math.inf, ready: Callable[[], None] | None = None) -> None:
        """Run until stopped (SIGINT/SIGTERM or ``running = False``) or ``stop_after_sim_s`` of sim time; ``ready`` is
        called once the compiled code is loaded, just before the clock starts."""
        self.warm_up()
        if ready is not None:
            ready()
        self.pacer.start(self.wall_clock(), self.vehicle.time_s)
        version = ".".join(map(str, VERSION))
        self.statustext(f"sitl-tiltrotor {version}: {self.vehicle.gait.label}, speedup {self.pacer.speedup:g}")
        while self.running and self.vehicle.time_s < stop_after_sim_s:
            now = self.wall_clock()
            plan = self.pacer.plan(now, self.vehicle.time_s, self.outbox.scheduler.next_due_s)
            if plan.ticks:
                self._advance(plan.ticks)
                behind = self.pacer.lagging(now, plan, self.vehicle.time_s)
                if behind is not None:
                    text = f"SITL lagging: {behind:.2f} s behind speedup {self.pacer.speedup:g}"
                    self.statustext(text, M.MAV_SEVERITY_WARNING)
                self.outbox.send_due(self.vehicle.time_s)
            wait = self.pacer.wait_s(plan, self.vehicle.time_s)
            self._service()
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
                dispatch(self, self.link.system_id, peer, message)
            except Exception as error:  # never let one message take the vehicle down
                self.outbox.report_fault(message.get_type(), error)

    def step(self, ticks: int) -> None:
        """One turn of the loop without its clock (in-process drivers and tests): ``ticks`` of flight, the telemetry
        due, the mission protocols and logs, and every message waiting."""
        self._advance(ticks)
        self.outbox.send_due(self.vehicle.time_s)
        self._service()
        self.receive()

    def _service(self) -> None:
        """Mission uploads' timeouts and changed lists; a log per arming, a download's next LOG_DATA batch."""
        for reply in self.mission_store.timeouts(self.wall_clock()):
            peer = next((p for p in self.link.peers.values() if p.system_id == reply.system), None)
            if peer is not None:
                self.link.send(reply_message(reply), [peer])
        self.store_missions()
        for message, peer in self.storage.update(self.modes.armed):
            self.link.send(message, [peer])

    def set_signing_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        """Sign with ``key`` (None: stop signing) and keep it in the signing file beside --params (if any)."""
        self.link.set_signing_key(key, initial_timestamp)
        self.statustext("Signing on" if key is not None else "Signing off")
        error = self.storage.save_signing_key(key)
        if error is not None:
            self.statustext(f"Signing key not saved: {error}", M.MAV_SEVERITY_WARNING)

    def store_missions(self) -> None:
        """Act on every list an upload or a clear changed: hand it to the mode logic and write the ``--mission`` file
        (durably), then announce it. The handlers call it before they send the upload's MISSION_ACK, so that a ground
        station that reads the ACK finds the file written and the new list in force."""
        self.say(self.mission_store.store())

    def _advance(self, ticks: int) -> None:
        silent = math.inf if math.isnan(self.last_gcs_wall) else self.wall_clock() - self.last_gcs_wall
        nav, modes = self.vehicle.navigation, self.modes
        check = flight_check(nav, self.vehicle.desired_rpy_rad) if modes.flying else None
        command = modes.update(
            self.vehicle.time_s, nav[NAV.position.slice], self.on_ground, silent, self.health.variance_ratio, check
        )
        self.announce_events()
        if modes.mode in MISSION_MODES:
            self.mission_current = modes.mission_current
        for seq in modes.take_reached():
            self.link.send(M.MAVLink_mission_item_reached_message(seq))
        report = self.vehicle.advance(ticks, command)
        self.health = self.vehicle.navigation_health()
        modes.track(self.vehicle.flown_setpoint)
        self.outbox.changed()
        dt = ticks * self.vehicle.step_s
        self.battery.power_rotors(self.vehicle.state[ROTOR_SPEED], self.vehicle.params.drag_coefficient_nm_s2, dt)
        modes.battery_reading(
            self.battery.voltage_v, self.battery.current_a, dt, self.vehicle.time_s, self.position_m()
        )
        if report.flags & FLAG_REJECTED:
            self.statustext("physics refused a step (non-finite); disarming", M.MAV_SEVERITY_CRITICAL)
            modes.disarm(force=True)
        self.on_ground = report.on_ground
        if not modes.armed and self.on_ground and self.vehicle.realign_if_contradicted():  # a crash's tumble
            self.health = self.vehicle.navigation_health()
            self.statustext("EKF: re-aligned at rest on the ground", M.MAV_SEVERITY_WARNING)

    # --- telemetry (sitl.mavlink.outbox) --------------------------------------------------------------------------

    def view(self) -> VehicleView:
        """The vehicle in MAVLink frames, computed once per telemetry round."""
        return self.outbox.view()

    def send_now(self, message_id: int, peer: Peer) -> None:
        """The current value of ``message_id`` to ``peer``, from a fresh view."""
        self.outbox.send_now(message_id, peer)

    def set_interval(self, peer: Peer, message_id: int, interval_s: float) -> None:
        """Stream ``message_id`` to ``peer`` every ``interval_s`` of sim time (0: off), the first one at once."""
        self.outbox.set_interval(peer, message_id, interval_s, self.vehicle.time_s)

    def statustext(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        """Send a STATUSTEXT (and log it)."""
        self.outbox.statustext(text, severity)

    def _build_view(self) -> VehicleView:
        return vehicle_view(
            self.vehicle,
            self.modes,
            self.battery,
            self.home,
            self.link.system_id,
            self.mission_store.view(self.mission_current),
            self.modes.armed or not self.prearm_failures(),  # (armed: the checks passed)
            self.pacer.achieved_speedup(self.wall_clock(), self.vehicle.time_s),
            self.health,
            arming_checks=int(self.parameters["ARMING_CHECK"]) != 0,
            rc_us=self.rc.channels_us(self.wall_clock()),
        )


def flight_check(nav: np.ndarray, desired_rpy_rad: np.ndarray) -> FlightCheck:
    """What the land detector and the crash check read, from the navigation state ``nav`` (NAV_* layout) and the
    decoupler's desired attitude (φ, θ, ψ) of the last tick (seed frame) [rad]. The attitude error is the angle of
    R_dᵀ R: cos = (tr(R_dᵀ R) − 1)/2, tr(R_dᵀ R) = Σ R_d,ij R_ij."""
    rotation = nav[NAV.rotation.slice]
    desired = frames.rotation_from_euler(*desired_rpy_rad).reshape(9)
    cosine = 0.5 * (float(desired @ rotation) - 1.0)
    error = math.acos(min(1.0, max(-1.0, cosine)))
    lean = math.acos(min(1.0, max(-1.0, float(nav[NAV_R22]))))  # R₃₃: the cosine of the lean
    return FlightCheck(error, lean, -float(nav[NAV_VELOCITY + 2]))
