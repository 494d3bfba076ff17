"""The vehicle's state at one instant turned into a :class:`~sitl.mavlink.view.VehicleView` (MAVLink frames and
units): the simulated vehicle (estimate and truth, rotors, the autopilot's figures), the mode logic (status, home,
battery monitor, fence monitor) and the simulated battery. Frames through :mod:`autopilot.frames` (seed → NED)."""

from __future__ import annotations

import time

import numpy as np

from autopilot import frames
from autopilot.modes import ModeLogic
from autopilot.navigation import NAV
from autopilot.navigation_health import NavigationHealth
from autopilot.setpoint import (
    SETPOINT_ACCELERATION,
    SETPOINT_POSITION,
    SETPOINT_VELOCITY,
    SETPOINT_YAW,
    SETPOINT_YAW_RATE,
)
from sitl.battery_pack import Battery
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
from sitl.physics import BODY_RATE, POSITION, ROTATION, ROTOR_SPEED, VELOCITY
from sitl.sensors import UNIFORM_TO_SIGMA
from sitl.simulated_vehicle import SimulatedVehicle


def _pose(position_m: np.ndarray, velocity_m_s: np.ndarray, rotation: np.ndarray, body_rate: np.ndarray) -> Pose:
    """A pose from seed-frame position, velocity, ᵂR (9, row-major) and body rates (FLU)."""
    return Pose(
        frames.vector_seed_to_ned(position_m),
        frames.vector_seed_to_ned(velocity_m_s),
        np.ascontiguousarray(rotation.reshape(3, 3)),
        body_rate.copy(),
    )


def vehicle_view(
    vehicle: SimulatedVehicle,
    modes: ModeLogic,
    battery: Battery,
    home: Home,
    system_id: int,
    mission: MissionView,
    prearm_ok: bool,
    achieved_speedup: float,
    health: NavigationHealth,
    arming_checks: bool = True,
    rc_us: np.ndarray | None = None,
) -> VehicleView:
    """The view of ``vehicle`` now; ``mission``, ``prearm_ok``, ``achieved_speedup``, the navigation ``health``
    (computed once per batch) and the RC channels ``rc_us`` [µs] (None: no RC input) are the process's own."""
    v, s, nav, setpoint = vehicle, vehicle.state, vehicle.navigation, vehicle.setpoint
    target = TargetView(
        frames.vector_seed_to_ned(setpoint[SETPOINT_POSITION]),
        frames.vector_seed_to_ned(setpoint[SETPOINT_VELOCITY]),
        frames.vector_seed_to_ned(setpoint[SETPOINT_ACCELERATION]),
        float(-setpoint[SETPOINT_YAW]),
        float(-setpoint[SETPOINT_YAW_RATE]),
    )
    monitor, fence = modes.battery_monitor, modes.fence_monitor
    return VehicleView(
        time_s=v.time_s,
        wall_unix_us=int(time.time() * 1e6),
        pose=_pose(nav[NAV.position.slice], nav[NAV.velocity.slice], nav[NAV.rotation.slice], nav[NAV.body_rate.slice]),
        truth=_pose(s[POSITION], s[VELOCITY], s[ROTATION], s[BODY_RATE]),
        rotors=Rotors(s[ROTOR_SPEED].copy(), v.params.rotor_speed_max_rad_s, v.tilt_rad.copy()),
        control=ControlView(v.desired_rpy_rad, v.decoupling_det, (v.time_s / v.gait.period_s) % 1.0, target),
        status=StatusView(
            mode=modes.mode,
            armed=modes.armed,
            flying=modes.flying,
            prearm_ok=prearm_ok,
            system_id=system_id,
            achieved_speedup=achieved_speedup,
            arming_checks=arming_checks,
        ),
        home=home,
        home_ned_m=frames.vector_seed_to_ned(modes.home_m),
        mission=mission,
        battery=BatteryView(
            battery.voltage_v,
            battery.current_a,
            monitor.consumed_mah,
            monitor.consumed_j,
            monitor.remaining_pct(modes.settings.battery),
            int(monitor.level),
        ),
        fence=FenceView(
            modes.settings.fence.enabled, int(fence.breached), fence.count, int(fence.last_breach_s * 1000)
        ),
        navigation=NavigationView(health, v.measurement, v.sensors.gps_satellites, _vibration_m_s2(v)),
        rc_us=None if rc_us is None else rc_us.copy(),
    )


def _vibration_m_s2(vehicle: SimulatedVehicle) -> float:
    """The accelerometer's motor vibration now, 1σ per axis [m/s²]: the sensor model's a · throttle / √3, throttle the
    mean |ϖ| over the full-throttle speed (sitl.sensors)."""
    sensors = vehicle.sensors
    throttle = float(np.mean(np.abs(vehicle.state[ROTOR_SPEED]))) / sensors.full_speed_rad_s
    return sensors.vibration_accel_m_s2 * throttle * UNIFORM_TO_SIGMA
