"""The world's effects against what physics says they must do (docs/model.md §11, docs/world.md)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.signal
from numba import njit

from autopilot.airframe import ROTOR_SPIN_SIGN, effectiveness
from autopilot.controller import ControlChoice
from autopilot.gains import GAIN_P, SEED_CONTROL, design_gains
from autopilot.gaits import load_gait
from autopilot.navigation import NAV
from autopilot.vehicle_parameters import SEED
from sitl.closed_loop import FlightConfig, fly
from sitl.integrators import ODE3, integrate_step, new_workspace
from sitl.physics import (
    ENV_WIND,
    ENVIRONMENT,
    FREE_FLIGHT,
    POSITION,
    STATE,
    STATE_SIZE,
    STATE_TILT,
    ideal_environment,
    state_derivative,
)
from sitl.plant import VehicleState
from sitl.world import IDEAL, World, WorldError, load_world
from sitl.world.dryden import low_altitude_scales, one_sided_psd
from sitl.world.profile import Aero, Failure, Gust, Mismatch, Servo, Wind
from sitl.world.runtime import world_tick
from sitl.world.sim_parameters import engine_efficiency, sim_values, world_from_sim_values
from tests.uncompiled import run_uncompiled

LEVEL = "fixed:0,0,0,0"


def _servo_response(options, command: float, seconds: float, step_s: float = 1e-4) -> np.ndarray:
    state = VehicleState.hover().to_array()
    tilt = np.full((3, 4), command)
    work, environment = new_workspace(), ideal_environment()
    trace = [state[STATE_TILT]]
    for _ in range(int(round(seconds / step_s))):
        integrate_step(ODE3, state, step_s, np.zeros(4), tilt, SEED, options, environment, work)
        trace.append(state[STATE_TILT])
    return np.array(trace)


def test_servo_step_reaches_63_percent_at_its_time_constant() -> None:
    options = FREE_FLIGHT._replace(servo_time_constant_s=0.05)
    trace = _servo_response(options, 0.4, 0.05)
    assert trace[-1] == pytest.approx(0.4 * (1.0 - math.exp(-1.0)), rel=1e-6)
    assert trace[-1] / 0.4 == pytest.approx(0.632, abs=1e-3)


def test_a_rate_limited_servo_ramps_at_the_limit_and_stops_at_its_travel() -> None:
    options = FREE_FLIGHT._replace(servo_time_constant_s=0.01, servo_rate_limit_rad_s=2.0, servo_max_rad=0.5)
    trace = _servo_response(options, 1.0, 0.4)
    slope = (trace[1500] - trace[500]) / 0.1  # 0.05 s .. 0.15 s: far from the target, on the limit
    assert slope == pytest.approx(2.0, rel=1e-9)
    assert trace[-1] == pytest.approx(0.5, abs=1e-6)  # the command is beyond the travel: settles at max_rad
    assert np.max(trace) <= 0.5


def _hover_derivative(wind_m_s: np.ndarray, options) -> np.ndarray:
    state = VehicleState.hover().to_array()
    environment = ideal_environment()
    environment[ENVIRONMENT.wind.slice] = wind_m_s
    out = np.empty(STATE_SIZE)
    zero = np.zeros(4)
    state_derivative(state, zero, np.sin(zero), np.cos(zero), zero, SEED, options, environment, np.empty((6, 4)), out)
    return out


def test_constant_wind_on_a_hovering_vehicle_gives_the_predicted_drag() -> None:
    kd, area, rho = 1e-4, 0.008, 1.225
    options = FREE_FLIGHT._replace(rotor_drag_coefficient=kd, body_drag_area_m2=area, air_density_kg_m3=rho)
    wind = 5.0
    accel = _hover_derivative(np.array([wind, 0.0, 0.0]), options)[STATE.velocity.slice]
    hover = SEED.hover_rotor_speed_rad_s()
    predicted = (4 * kd * hover * wind + 0.5 * rho * area * wind**2) / SEED.mass_kg  # v_air = −wind: pushed along it
    assert accel[0] == pytest.approx(predicted, rel=1e-12)
    assert accel[1] == pytest.approx(0.0, abs=1e-12) and accel[2] == pytest.approx(0.0, abs=1e-9)
    still = _hover_derivative(np.zeros(3), options)[STATE.velocity.slice]
    assert np.allclose(still, 0.0, atol=1e-12)  # no air-relative velocity, no drag


def test_a_pd_position_loop_holds_its_predicted_offset_in_wind() -> None:
    """Steady state of a PD loop against a constant drag force F: k_p e = F / m."""
    world = replace(
        IDEAL,
        aero=Aero(rotor_drag_coefficient=1e-4, body_drag_area_m2=0.008),
        wind=Wind(speed_m_s=4.0, direction_deg=0.0),
    )  # from the north: blows toward −X (seed)
    flight = fly(
        load_gait(LEVEL),
        "hover",
        FlightConfig(choice=ControlChoice(law="exact", decoupler="conventional"), world=world, duration_s=30.0),
    )
    kp = design_gains(SEED_CONTROL).position[GAIN_P]
    hover = SEED.hover_rotor_speed_rad_s()
    force = 4 * 1e-4 * hover * 4.0 + 0.5 * 1.225 * 0.008 * 16.0
    offset = flight.final.position_m[0] - flight.log.setpoint_position_m[-1, 0]
    assert offset == pytest.approx(-force / (SEED.mass_kg * kp), rel=0.03)


def test_a_mass_mismatch_gives_the_altitude_offset_the_loop_predicts() -> None:
    """The law tracks its model's Z̈ = f_z/m_model − g; at equilibrium f_z = m g, so k₀ e = k₂ g (m/m_model − 1)."""
    world = replace(IDEAL, mismatch=Mismatch(mass=0.10))
    flight = fly(
        load_gait(LEVEL),
        "hover",
        FlightConfig(choice=ControlChoice(law="exact", decoupler="conventional"), world=world, duration_s=20.0),
    )
    k0, _, k2 = design_gains(SEED_CONTROL).altitude
    predicted = -k2 / k0 * SEED.gravity_m_s2 * (1.0 / 1.1 - 1.0)  # Z − Z_d
    offset = flight.final.position_m[2] - flight.log.setpoint_position_m[-1, 2]
    assert offset == pytest.approx(predicted, rel=0.01)


def _trim_with_efficiency(efficiency: np.ndarray) -> np.ndarray | None:
    """Rotor speeds that hold a level hover at α = 0 with rotor i keeping efficiency[i] of its thrust and torque;
    None when no trim exists (singular, a rotor reversing, or beyond the speed limits)."""
    force, torque = effectiveness(np.zeros(4), SEED)
    system = np.vstack([torque, force[2:3] / SEED.mass_kg]) * efficiency
    if abs(np.linalg.det(system)) < 1e-12 * np.prod(np.linalg.norm(system, axis=1) + 1e-300):
        return None
    w = np.linalg.solve(system, [0.0, 0.0, 0.0, SEED.gravity_m_s2])
    speed = np.sign(w) * np.sqrt(np.abs(w))
    ok = np.all(np.sign(w) == ROTOR_SPIN_SIGN) and np.all(np.abs(speed) <= SEED.rotor_speed_max_rad_s)
    return speed if ok else None


@pytest.mark.parametrize("factor", [0.8, 0.0])
def test_a_rotor_efficiency_loss_is_survived_or_lost_as_the_trim_analysis_says(factor: float) -> None:
    efficiency = np.array([factor, 1.0, 1.0, 1.0])
    trim = _trim_with_efficiency(efficiency)
    world = replace(IDEAL, failures=(Failure(time_s=2.0, kind="rotor_efficiency", rotor=1, factor=factor),))
    flight = fly(
        load_gait(LEVEL),
        "hover",
        FlightConfig(choice=ControlChoice(law="exact", decoupler="conventional"), world=world, duration_s=20.0),
    )
    late = flight.error_norm_m[int(10.0 / 1e-3) :]
    if trim is not None:
        # a trim exists within the limits: the vehicle, unaware of the loss, settles at a steady offset (the PD
        # loop's answer to the torque imbalance it sees as an attitude disturbance)
        assert factor == 0.8 and np.ptp(late) < 1e-3 and np.max(late) < 2.0
    else:
        assert factor == 0.0 and np.max(late) > 10.0  # no trim exists: control is lost


def test_a_stuck_servo_holds_its_angle_and_the_autopilot_sees_it() -> None:
    world = replace(
        IDEAL,
        servo=Servo(time_constant_s=0.02, rate_limit_rad_s=8.0, min_rad=-1.0, max_rad=1.0),
        failures=(Failure(time_s=1.0, kind="servo_stuck", rotor=2, angle_rad=0.05),),
    )
    flight = fly(
        load_gait("walk").with_scale(3),
        "hover",
        FlightConfig(choice=ControlChoice(law="exact", decoupler="modified"), world=world, duration_s=3.0),
    )
    assert np.all(flight.log.tilt_rad[flight.log.time_s > 1.0, 1] == 0.05)
    assert flight.final_tilt_rad[1] == 0.05


@njit
def _wind_samples(config, memory, noise, step_s):
    out = np.empty((noise.shape[0], 3))
    state = np.zeros(STATE_SIZE)
    for k in range(noise.shape[0]):
        world_tick(config, memory, noise, k, k * step_s, state)
        for j in range(3):
            out[k, j] = memory.environment[ENV_WIND + j]
    return out


def test_dryden_samples_have_the_variance_and_spectrum_of_mil_hdbk_1797() -> None:
    """Variance within 5 % of σ² and band-averaged Welch PSD within 10 % of the analytic spectrum over a decade."""
    step_s, speed, height = 0.01, 20.0, 3.0
    wind = Wind(speed_m_s=speed, direction_deg=90.0, turbulence=1.0, height_m=height, seed=7)  # from the east
    world = World(replace(IDEAL, wind=wind), step_s)
    n = 2_000_000
    samples = _wind_samples(world.config, world.new_memory(), world.noise(n), step_s)
    mean = world.config.mean_wind_m_s
    # axes: u along the mean wind (toward the west: seed +Y), v across (seed −X), w up (seed Z)
    axes = np.column_stack([samples[:, 1] - mean[1], -(samples[:, 0] - mean[0]), samples[:, 2] - mean[2]])
    scales = low_altitude_scales(height, 1.0)
    for axis in range(3):
        series = axes[n // 100 :, axis]
        assert np.var(series) == pytest.approx(scales.sigma_m_s[axis] ** 2, rel=0.05)
        freq, psd = scipy.signal.welch(series, fs=1.0 / step_s, nperseg=2**15)
        corner = speed / scales.length_m[axis] / (2 * math.pi)  # [Hz]
        for low in (corner / 3, corner, 3 * corner):  # a decade around the corner, in three bands
            band = (freq >= low) & (freq < low * 10 ** (1 / 3))
            analytic = 2 * math.pi * one_sided_psd(axis, 2 * math.pi * freq[band], scales, speed)
            assert np.mean(psd[band]) == pytest.approx(np.mean(analytic), rel=0.10)


def test_the_same_seed_gives_the_same_turbulence_and_another_seed_another() -> None:
    world = load_world("realistic")
    a = fly(load_gait("walk").with_scale(3), "hover", FlightConfig(world=world, duration_s=2.0))
    b = fly(load_gait("walk").with_scale(3), "hover", FlightConfig(world=world, duration_s=2.0))
    c = fly(load_gait("walk").with_scale(3), "hover", FlightConfig(world=world.with_wind(seed=2), duration_s=2.0))
    assert np.array_equal(a.error_norm_m, b.error_norm_m)
    assert not np.array_equal(a.error_norm_m, c.error_norm_m)


def test_the_ideal_profile_is_todays_world_bit_for_bit() -> None:
    gait = load_gait("walk").with_scale(3)
    default = fly(gait, "circle", FlightConfig(duration_s=3.0))
    named = fly(gait, "circle", FlightConfig(world=load_world("ideal"), duration_s=3.0))
    assert load_world("ideal").is_ideal
    assert np.array_equal(default.error_norm_m, named.error_norm_m)
    assert np.array_equal(default.final.position_m, named.final.position_m)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[wind]\nspeed_m_s = 3\nfoo = 1\n", r"\[wind\]: unknown key 'foo'"),
        ("[servo]\ntime_constant_s = -1\n", r"\[servo\]: time_constant_s must be in"),
        ("[servo]\nrate_limit_rad_s = 5\n", r"rate_limit_rad_s needs time_constant_s > 0"),
        ('[wind]\nturbulence = "stormy"\n', r"turbulence must be none, from_wind, light"),
        (
            "[wind]\nspeed_m_s = 3\n",
            r"\[wind\]: a wind without drag pushes nothing: .* add them \(the realistic profile has",
        ),
        (
            '[aero]\nrotor_drag_coefficient = 1e-4\n[wind]\nturbulence = "from_wind"\nroughness_m = 5\n',
            r"roughness_m must be in",
        ),
        ("[mismatch]\ncog_offset_m = [0.1]\n", r"cog_offset_m must be \[x, y, z\]"),
        ("[mismatch]\nmotor_time_constant = -1.5\n", r"\[mismatch\]: motor_time_constant must be in"),
        ("[mismatch]\nmotor_time_constant = inf\n", r"\[mismatch\]: motor_time_constant must be a finite number"),
        ('[[failure]]\ntime_s = 1\nkind = "servo_stuck"\nrotor = 5\nangle_rad = 0.1\n', r"rotor must be in \[1, 4\]"),
        ('[[failure]]\ntime_s = 1\nkind = "explode"\n', r"kind must be one of"),
        ("[motor]\ntime_constant_s = nan\n", r"\[motor\]: time_constant_s must be a finite number"),
        ("[weather]\nrain = 1\n", r"unknown table or key 'weather'"),
        ("[sensors]\ngps_lag_s = 2.0\n", r"\[sensors\]: gps_lag_s must be in"),
        ("[sensors]\nlidar = 1\n", r"\[sensors\]: unknown key 'lidar'"),
        ("not toml [", r"not valid TOML"),
    ],
)
def test_bad_world_files_are_refused_naming_file_table_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(WorldError, match=message) as error:
        load_world(path)
    assert str(path) in str(error.value)


def test_a_profile_sensors_table_reaches_the_sensor_models(tmp_path: Path) -> None:
    from sitl.sensors import sensor_config

    path = tmp_path / "sensors.toml"
    path.write_text("[sensors]\ngps_lag_s = 0.1\ngps_rate_hz = 5.0\nbaro_noise_m = 0.5\n")
    config = sensor_config(1e-3, load_world(path).sensors)
    assert (config.gps_lag_ticks, config.gps_period_ticks, config.baro_noise_m) == (100, 200, 0.5)
    assert sensor_config(1e-3, IDEAL.sensors).gps_lag_ticks == 200


def test_builtin_profiles_load_and_an_unknown_name_is_refused() -> None:
    realistic = load_world("realistic")
    assert not realistic.is_ideal and realistic.wind.turbulence == "from_wind"
    with pytest.raises(WorldError, match="unknown world 'nope'"):
        load_world("nope")


def full_world_flight(profile: str) -> list[float]:
    """A 0.3 s circle in the world of ``profile`` (a TOML path): the error norms and the final position."""
    flight = fly(
        load_gait("walk").with_scale(3),
        "circle",
        FlightConfig(
            choice=ControlChoice(law="exact", decoupler="modified", feedforward="causal"),
            world=load_world(profile),
            duration_s=0.3,
        ),
    )
    return flight.error_norm_m.tolist() + flight.final.position_m.tolist()


@pytest.mark.subprocess  # the NUMBA_DISABLE_JIT run is a child process
def test_compiled_and_uncompiled_flights_in_a_full_world_agree(tmp_path: Path) -> None:
    """The whole realistic world plus a gust and every failure kind, flown compiled and with NUMBA_DISABLE_JIT."""
    gusty = tmp_path / "gusty.toml"
    gusty.write_text(_realistic_text())
    with gusty.open("a") as f:
        f.write(
            "\n[[wind.gust]]\nstart_s = 0.05\nduration_s = 0.2\nspeed_m_s = 5.0\ndirection_deg = 90.0\n"
            '\n[[failure]]\ntime_s = 0.1\nkind = "rotor_efficiency"\nrotor = 3\nfactor = 0.9\n'
            '\n[[failure]]\ntime_s = 0.15\nkind = "servo_stuck"\nrotor = 4\nangle_rad = 0.02\n'
            '\n[[failure]]\ntime_s = 0.2\nkind = "payload"\nmass_kg = 0.02\n'
        )
    uncompiled = np.array(run_uncompiled(full_world_flight, str(gusty)))
    compiled = np.array(full_world_flight(str(gusty)))
    np.testing.assert_allclose(compiled, uncompiled, rtol=1e-9, atol=1e-12)


def _realistic_text() -> str:
    from importlib import resources

    return (resources.files("sitl.world") / "profiles" / "realistic.toml").read_text()


def test_a_discrete_gust_has_the_one_minus_cosine_shape() -> None:
    gust = Gust(start_s=1.0, duration_s=2.0, speed_m_s=4.0, direction_deg=0.0, vertical_m_s=1.0)
    world = World(replace(IDEAL, wind=Wind(gusts=(gust,))), 0.01)
    samples = _wind_samples(world.config, world.new_memory(), np.zeros((400, 3, 2)), 0.01)
    t = np.arange(400) * 0.01
    shape = np.where((t >= 1.0) & (t <= 3.0), 0.5 * (1 - np.cos(2 * np.pi * (t - 1.0) / 2.0)), 0.0)
    np.testing.assert_allclose(samples[:, 0], -4.0 * shape, atol=1e-12)  # from the north: toward −X (south)
    np.testing.assert_allclose(samples[:, 2], 1.0 * shape, atol=1e-12)
    assert samples[200, 0] == pytest.approx(-4.0) and np.all(samples[:100] == 0.0)


def test_sim_parameters_map_onto_the_world_and_the_engines() -> None:
    realistic = load_world("realistic")
    values = sim_values(realistic)
    assert values["SIM_WIND_SPD"] == 3.0 and values["SIM_WIND_DIR"] == 270.0
    assert values["SIM_WIND_TURB"] == pytest.approx(0.2744, abs=1e-4)  # from the wind: 0.1 W20, W20 from 3 m/s
    assert world_from_sim_values(realistic, values).wind.speed_m_s == pytest.approx(3.0)
    # The rule stays while SIM_WIND_TURB is what the world reported: σ_w then follows the wind speed.
    assert world_from_sim_values(realistic, values).wind.turbulence == "from_wind"
    windier = world_from_sim_values(realistic, {**values, "SIM_WIND_SPD": 6.0}).wind
    assert windier.turbulence == "from_wind" and windier.turbulence_sigma_w_m_s() == pytest.approx(2 * 0.2744, abs=2e-4)
    assert world_from_sim_values(realistic, {**values, "SIM_WIND_TURB": 1.0}).wind.turbulence == 1.0
    tilted = world_from_sim_values(realistic, {**values, "SIM_WIND_SPD": 5.0, "SIM_WIND_DIR_Z": 30.0})
    assert tilted.wind.speed_m_s == pytest.approx(5.0 * math.cos(math.radians(30.0)))
    assert tilted.wind.vertical_m_s == pytest.approx(-2.5)  # positive SIM_WIND_DIR_Z blows downward
    assert tilted.mismatch == realistic.mismatch and tilted.servo.min_rad == realistic.servo.min_rad
    efficiency = engine_efficiency({**values, "SIM_ENGINE_MUL": 0.6, "SIM_ENGINE_FAIL": 0b0101})
    assert efficiency.tolist() == [0.6, 1.0, 0.6, 1.0]


def test_a_vehicle_on_the_ekf_is_not_aligned_until_the_filter_has_converged() -> None:
    from autopilot.modes import Command, Motors
    from autopilot.parameter_table import build_configuration, default_values
    from autopilot.targets import hold
    from sitl.simulated_vehicle import SimulatedVehicle

    vehicle = SimulatedVehicle(build_configuration(default_values()), 150.0, nav="ekf")
    vehicle.align()
    assert not vehicle.navigation_aligned()
    for _ in range(30):  # 3 s on the ground, idling
        vehicle.advance(100, Command(Motors.IDLE, hold(np.zeros(3), 0.0, 0.0)))
    assert vehicle.navigation_aligned()
    estimate = vehicle.navigation
    assert np.linalg.norm(estimate[NAV.position.slice] - vehicle.state[POSITION]) < 1.5
    truth = SimulatedVehicle(build_configuration(default_values()), 150.0)
    assert truth.navigation_aligned() and np.array_equal(truth.navigation[NAV.position.slice], truth.state[POSITION])


@pytest.mark.parametrize("speed", [2.0, 5.0, 8.0])
def test_turbulence_from_the_wind_has_the_handbooks_sigma_and_spectrum_at_three_mean_winds(speed: float) -> None:
    """turbulence = "from_wind": W₂₀ = U ln(20 ft/z₀)/ln(h/z₀) from the mean wind U at h, σ_w = 0.1 W₂₀, σ_u = σ_v =
    σ_w/(0.177 + 0.000823 h[ft])^0.4, convected at U (Taylor): the sampled wind has those variances (within 5 %) and
    the Dryden spectra at U (band means within 10 % over a decade around each corner)."""
    # 4e6 samples 0.4/U apart: a record of 24,000 correlation times L_u/U (L_u = 67 m), the exact discretisation
    # keeping each sample's statistics; the bands lie far below the Nyquist frequency (1.25 U per metre)
    step_s, height, z0 = 0.4 / speed, 10.0, 0.03
    wind = Wind(
        speed_m_s=speed, direction_deg=90.0, turbulence="from_wind", height_m=height, roughness_m=z0, seed=int(speed)
    )
    w20 = speed * math.log(6.096 / z0) / math.log(height / z0)
    assert wind.turbulence_sigma_w_m_s() == pytest.approx(0.1 * w20, rel=1e-12)
    aero = Aero(rotor_drag_coefficient=1e-4)
    world = World(replace(IDEAL, aero=aero, wind=wind), step_s)
    n = 4_000_000
    samples = _wind_samples(world.config, world.new_memory(), world.noise(n), step_s)
    mean = world.config.mean_wind_m_s
    axes = np.column_stack([samples[:, 1] - mean[1], -(samples[:, 0] - mean[0]), samples[:, 2] - mean[2]])
    scales = low_altitude_scales(height, 0.1 * w20)
    h_ft = height / 0.3048
    assert scales.sigma_m_s[0] == pytest.approx(0.1 * w20 / (0.177 + 0.000823 * h_ft) ** 0.4)
    intensity = scales.sigma_m_s[0] / speed
    assert 0.10 < intensity < 0.25  # the 10–25 % typical near the ground, at every mean wind
    for axis in range(3):
        series = axes[n // 100 :, axis]
        assert np.var(series) == pytest.approx(scales.sigma_m_s[axis] ** 2, rel=0.05)
        freq, psd = scipy.signal.welch(series, fs=1.0 / step_s, nperseg=2**14)
        corner = speed / scales.length_m[axis] / (2 * math.pi)
        for low in (corner / 3, corner, 3 * corner):
            band = (freq >= low) & (freq < low * 10 ** (1 / 3))
            analytic = 2 * math.pi * one_sided_psd(axis, 2 * math.pi * freq[band], scales, speed)
            assert np.mean(psd[band]) == pytest.approx(np.mean(analytic), rel=0.10)


def test_turbulence_from_an_intensity_and_none_without_a_mean_wind() -> None:
    """With an intensity I, σ_u = I U; with no mean wind there is no turbulence to carry (no 1 m/s floor)."""
    wind = Wind(speed_m_s=4.0, turbulence="from_wind", intensity=0.15, height_m=10.0)
    assert low_altitude_scales(10.0, wind.turbulence_sigma_w_m_s()).sigma_m_s[0] == pytest.approx(0.6, rel=1e-12)
    calm = replace(wind, speed_m_s=0.0)
    assert calm.turbulence_sigma_w_m_s() == 0.0 and not calm.blows
    assert not World(replace(IDEAL, wind=calm)).config.turbulent


def test_a_wind_without_drag_is_refused_where_a_campaign_draws_it() -> None:
    with pytest.raises(WorldError, match="a wind without drag pushes nothing"):
        IDEAL.with_wind(speed_m_s=3.0)
    assert load_world("realistic").with_wind(speed_m_s=6.0).wind.speed_m_s == 6.0
