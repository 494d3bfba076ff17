"""The physics model against analytic results (docs/model.md §1–3, §6)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.airframe import ROTOR_SPIN_SIGN, WRENCH, trim
from autopilot.tilt import FixedTilt, HarmonicTilt, TiltSample
from autopilot.vehicle_parameters import SEED, vehicle_parameters
from sitl.integrators import new_workspace
from sitl.open_loop import fly_open_loop
from sitl.physics import (
    BODY_RATE,
    ENV_PAYLOAD_KG,
    ENV_SERVO_STUCK,
    ENV_STUCK_ANGLE,
    ENVIRONMENT,
    FREE_FLIGHT,
    POSITION,
    ROTATION,
    ROTOR_COMMAND,
    ROTOR_SPEED,
    STATE_P,
    STATE_Q,
    STATE_R,
    STATE_ROTOR_SPEED,
    STATE_SIZE,
    STATE_VX,
    STATE_VY,
    STATE_VZ,
    STATE_X,
    STATE_Z,
    TILT,
    VELOCITY,
    PhysicsOptions,
    ideal_environment,
    state_derivative,
)
from sitl.plant import Plant, VehicleState
from tests.uncompiled import run_uncompiled

LEVEL = FixedTilt([0.0, 0.0, 0.0, 0.0])
NO_TILT = HarmonicTilt.create([0.0] * 4, [0.0] * 4, [0.0] * 4, 1.0)


def derivative(
    state: VehicleState,
    tilt_rad=(0.0, 0.0, 0.0, 0.0),
    rotor_accel=(0.0, 0.0, 0.0, 0.0),
    params=SEED,
    options=FREE_FLIGHT,
) -> np.ndarray:
    tilt = np.asarray(tilt_rad, dtype=np.float64)
    out = np.empty(STATE_SIZE)
    state_derivative(
        state.to_array(),
        np.asarray(rotor_accel, dtype=np.float64),
        np.sin(tilt),
        np.cos(tilt),
        tilt,
        params,
        options,
        ideal_environment(),
        np.empty((6, 4)),
        out,
    )
    return out


def test_parameter_sets_differ_only_in_inertia() -> None:
    seed, authors = vehicle_parameters("seed"), vehicle_parameters("authors_simulink")
    assert seed.inertia_xx_kg_m2 == 2.24e-3 and authors.inertia_xx_kg_m2 == 2.237568e-3
    assert authors.inertia_zz_kg_m2 == 4.80374e-3
    different = {name for name in seed._fields if getattr(seed, name) != getattr(authors, name)}
    assert different == {"inertia_xx_kg_m2", "inertia_yy_kg_m2", "inertia_zz_kg_m2"}
    assert seed.hover_rotor_speed_rad_s() == pytest.approx(361.4, abs=0.05)
    with pytest.raises(ValueError, match="unknown parameter set 'bogus'"):
        vehicle_parameters("bogus")


def test_hover_equilibrium_holds_for_ten_seconds(params) -> None:
    for method in ("ode3", "rk4"):
        start = VehicleState.hover(params, position_m=(1.0, -2.0, 3.0))
        flight = fly_open_loop(start, np.zeros(4), NO_TILT, 10.0, params, FREE_FLIGHT, method)
        assert np.linalg.norm(flight.final.position_m - start.position_m) < 1e-9
        assert np.allclose(flight.final.rotation, np.eye(3), atol=1e-12)


def test_seed_start_drops_at_the_documented_rate() -> None:
    # docs/model.md §1: at 300 rad/s the rotors lift 69 % of the weight, Z̈(0) = −3.05 m/s².
    d = derivative(VehicleState.seed_airborne())
    assert d[STATE_VZ] == pytest.approx(-3.05, abs=0.005)
    assert 4 * SEED.thrust_coefficient_n_s2 * 300.0**2 / (SEED.mass_kg * SEED.gravity_m_s2) == pytest.approx(
        0.69, abs=0.005
    )


def test_free_fall_matches_half_g_t_squared() -> None:
    # Rotors barely turning (limit lowered so that the thrust is ~1e-15 N): the fall is ½ g t².
    params = SEED._replace(rotor_speed_min_rad_s=1e-6)
    start = VehicleState.level(position_m=(0.0, 0.0, 100.0), rotor_speed_rad_s=1e-6 * ROTOR_SPIN_SIGN)
    flight = fly_open_loop(start, np.zeros(4), NO_TILT, 3.0, params, FREE_FLIGHT, record_every=500)
    expected = 100.0 - 0.5 * SEED.gravity_m_s2 * flight.time_s**2
    assert np.allclose(flight.states[:, STATE_Z], expected, rtol=0, atol=1e-9)
    assert np.allclose(flight.states[:, STATE_VZ], -SEED.gravity_m_s2 * flight.time_s, atol=1e-9)
    assert np.allclose(flight.states[:, STATE_X:STATE_Z], 0.0, atol=1e-12)


def test_pure_yaw_torque_gives_the_analytic_angular_acceleration(params) -> None:
    a, b = 380.0, 340.0  # rotors 1, 3 faster than 2, 4: no roll or pitch torque, yaw torque 2 K_m (a² − b²)
    state = VehicleState.level(rotor_speed_rad_s=[-a, b, -a, b])
    d = derivative(state, params=params)
    expected = 2.0 * params.drag_coefficient_nm_s2 * (a**2 - b**2) / params.inertia_zz_kg_m2
    assert d[STATE_R] == pytest.approx(expected, rel=1e-12)
    assert d[STATE_P] == 0.0 and d[STATE_Q] == 0.0
    assert d[STATE_VX] == 0.0 and d[STATE_VY] == 0.0
    # Integrated: constant angular acceleration, so ψ(t) = ½ ψ̈ t² and r(t) = ψ̈ t.
    vehicle = Plant(params, FREE_FLIGHT, state)
    for _ in range(500):
        vehicle.step(np.zeros(4), LEVEL)
    assert vehicle.state.body_rate_rad_s[2] == pytest.approx(expected * 0.5, rel=1e-9)
    assert vehicle.state.euler_rad()[2] == pytest.approx(0.5 * expected * 0.25, rel=1e-9)


def test_gyroscopic_switch_reproduces_eq_4() -> None:
    state = VehicleState(
        np.zeros(3),
        np.zeros(3),
        np.eye(3),
        np.array([2.0, -3.0, 0.0]),
        SEED.hover_rotor_speed_rad_s() * ROTOR_SPIN_SIGN,
    )
    with_gyro = derivative(state, options=PhysicsOptions(gyroscopic=True, ground_height_m=-np.inf))
    without = derivative(state, options=PhysicsOptions(gyroscopic=False, ground_height_m=-np.inf))
    ixx, iyy, izz = SEED.inertia_xx_kg_m2, SEED.inertia_yy_kg_m2, SEED.inertia_zz_kg_m2
    assert with_gyro[STATE_R] == pytest.approx(-(iyy - ixx) * 2.0 * -3.0 / izz, rel=1e-12)
    assert without[BODY_RATE] == pytest.approx([0.0, 0.0, 0.0], abs=1e-15)


def test_tilted_trim_gives_the_lateral_force_of_model_section_6() -> None:
    tilt = np.array([0.3, 0.0, -0.3, 0.0])
    solution = trim(tilt, SEED)
    assert not solution.reverses_rotor
    state = VehicleState.level(rotor_speed_rad_s=solution.rotor_speed_rad_s)
    d = derivative(state, tilt_rad=tilt)
    lateral_force_n = SEED.mass_kg * d[STATE_VX:STATE_VZ]
    assert lateral_force_n[0] == pytest.approx(0.0, abs=1e-12)
    assert lateral_force_n[1] == pytest.approx(-0.621, abs=0.0005)
    assert solution.lateral_force_n == pytest.approx(lateral_force_n, abs=1e-12)
    assert d[STATE_VZ] == pytest.approx(0.0, abs=1e-12)  # the weight is carried
    assert d[BODY_RATE] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)  # no torque


def test_trim_reports_a_tilt_that_needs_a_rotor_to_reverse() -> None:
    assert trim(0.2 * np.ones(4), SEED).reverses_rotor
    level = trim(np.zeros(4), SEED)
    assert not level.reverses_rotor
    assert level.rotor_speed_rad_s == pytest.approx(SEED.hover_rotor_speed_rad_s() * ROTOR_SPIN_SIGN, rel=1e-12)


def test_attitude_stays_orthonormal_over_a_million_steps() -> None:
    tilt = HarmonicTilt.create([0.0] * 4, [0.3, 0.2, 0.25, 0.35], [0.0, 1.0, 2.0, 3.0], 0.7)
    start = VehicleState(
        np.zeros(3),
        np.zeros(3),
        np.eye(3),
        np.array([1.0, -2.0, 3.0]),
        SEED.hover_rotor_speed_rad_s() * ROTOR_SPIN_SIGN,
    )
    flight = fly_open_loop(start, np.zeros(4), tilt, 1000.0, SEED, FREE_FLIGHT, record_every=100_000)
    assert flight.states.shape[0] == 10
    for row in flight.states:
        rot = row[ROTATION].reshape(3, 3)
        assert np.max(np.abs(rot.T @ rot - np.eye(3))) < 1e-13
        assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-13)
    # The vehicle really tumbled: the attitude moved far from level.
    assert np.max(np.abs(flight.states[:, ROTATION] - np.eye(3).reshape(9))) > 0.5


def test_rotor_speeds_saturate_at_their_limits_and_never_change_sign() -> None:
    start = VehicleState.hover(SEED)
    vehicle = Plant(SEED, FREE_FLIGHT, start)
    # Rotor 1 decelerated toward zero, rotor 2 accelerated past the maximum, rotors 3, 4 untouched.
    push = np.array([50_000.0, 50_000.0, 0.0, 0.0])
    reports = [vehicle.step(push, LEVEL) for _ in range(100)]
    speed = vehicle.state.rotor_speed_rad_s
    assert speed[0] == -SEED.rotor_speed_min_rad_s
    assert speed[1] == SEED.rotor_speed_max_rad_s
    assert speed[2:] == pytest.approx(start.rotor_speed_rad_s[2:], rel=1e-15)
    assert reports[0].rotor_saturated == (False, False, False, False)
    assert reports[-1].rotor_saturated == (True, True, False, False)
    assert vehicle.saturation_count[0] > 80 and vehicle.saturation_count[1] > 80
    assert vehicle.saturation_count[2] == 0 and vehicle.saturation_count[3] == 0
    # Pulling back away from the limit is immediate.
    vehicle.step(np.array([-1000.0, -1000.0, 0.0, 0.0]), LEVEL)
    assert vehicle.state.rotor_speed_rad_s[0] < -SEED.rotor_speed_min_rad_s
    assert vehicle.state.rotor_speed_rad_s[1] < SEED.rotor_speed_max_rad_s


def test_resting_on_the_ground_stays_at_rest() -> None:
    ground = PhysicsOptions(ground_height_m=0.0)
    vehicle = Plant(SEED, ground, VehicleState.level())  # 300 rad/s: 69 % of the weight
    for _ in range(10_000):
        report = vehicle.step(np.zeros(4), LEVEL)
        assert report.on_ground
    state = vehicle.state
    assert np.all(state.position_m == 0.0) and np.all(state.velocity_m_s == 0.0)
    assert np.all(state.rotation == np.eye(3)) and np.all(state.body_rate_rad_s == 0.0)


def test_lifts_off_when_thrust_exceeds_weight() -> None:
    speed = 400.0
    vehicle = Plant(
        SEED, PhysicsOptions(ground_height_m=0.0), VehicleState.level(rotor_speed_rad_s=speed * ROTOR_SPIN_SIGN)
    )
    for _ in range(1000):
        report = vehicle.step(np.zeros(4), LEVEL)
    accel = 4 * SEED.thrust_coefficient_n_s2 * speed**2 / SEED.mass_kg - SEED.gravity_m_s2
    assert not report.on_ground
    assert vehicle.state.position_m[2] == pytest.approx(0.5 * accel * 1.0**2, rel=1e-3)


def test_touchdown_neither_sinks_nor_bounces() -> None:
    vehicle = Plant(SEED, PhysicsOptions(ground_height_m=0.0), VehicleState.level(position_m=(0.0, 0.0, 0.5)))
    heights = []
    for _ in range(3000):
        report = vehicle.step(np.zeros(4), LEVEL)
        heights.append(vehicle.state.position_m[2])
    heights = np.array(heights)
    assert report.on_ground
    assert heights.min() == 0.0  # never below the ground
    first_contact = int(np.argmax(heights == 0.0))
    assert 0.4 < first_contact * 1e-3 < 0.7  # falls 0.5 m at 3.05 m/s²: t = 0.57 s
    assert np.all(heights[first_contact:] == 0.0)  # stays down: no bounce
    assert np.all(vehicle.state.velocity_m_s == 0.0)


class _BadTilt:
    def sample(self, time_s: float) -> TiltSample:
        return TiltSample(np.array([0.0, np.inf, 0.0, 0.0]), np.zeros(4))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_is_refused_and_changes_nothing(bad: float) -> None:
    vehicle = Plant(SEED, FREE_FLIGHT, VehicleState.seed_airborne())
    vehicle.step(np.zeros(4), LEVEL)
    before, time_before = vehicle.state_array, vehicle.time_s
    with pytest.raises(ValueError, match="rotor_accel_rad_s2 must be finite"):
        vehicle.step(np.array([0.0, bad, 0.0, 0.0]), LEVEL)
    with pytest.raises(ValueError, match="tilt schedule gave an invalid tilt"):
        vehicle.step(np.zeros(4), _BadTilt())
    assert np.array_equal(vehicle.state_array, before) and vehicle.time_s == time_before
    with pytest.raises(ValueError, match="tilt_rad must be finite"):
        FixedTilt([0.0, bad, 0.0, 0.0])


def test_compiled_step_refuses_non_finite_input_itself() -> None:
    from sitl.integrators import ODE3, integrate_step
    from sitl.physics import FLAG_REJECTED

    state = VehicleState.seed_airborne().to_array()
    before = state.copy()
    flags = integrate_step(
        ODE3,
        state,
        1e-3,
        np.array([np.nan, 0, 0, 0.0]),
        np.zeros((3, 4)),
        SEED,
        FREE_FLIGHT,
        ideal_environment(),
        new_workspace(),
    )
    assert flags & FLAG_REJECTED and np.array_equal(state, before)
    tilt = np.zeros((3, 4))
    tilt[2, 1] = np.nan
    flags = integrate_step(
        ODE3, state, 1e-3, np.zeros(4), tilt, SEED, FREE_FLIGHT, ideal_environment(), new_workspace()
    )
    assert flags & FLAG_REJECTED and np.array_equal(state, before)


def test_inadmissible_initial_states_are_refused() -> None:
    with pytest.raises(ValueError, match=r"rotor_speed_rad_s\[0\].*must spin negative"):
        Plant(SEED, FREE_FLIGHT, VehicleState.level(rotor_speed_rad_s=[300.0, 300.0, -300.0, 300.0]))
    with pytest.raises(ValueError, match=r"rotor_speed_rad_s\[1\]"):
        Plant(SEED, FREE_FLIGHT, VehicleState.level(rotor_speed_rad_s=[-300.0, 900.0, -300.0, 300.0]))
    with pytest.raises(ValueError, match="position_m must be finite"):
        Plant(SEED, FREE_FLIGHT, VehicleState.level(position_m=[0.0, np.nan, 0.0]))
    skewed = VehicleState(
        np.zeros(3), np.zeros(3), 1.1 * np.eye(3), np.zeros(3), VehicleState.level().rotor_speed_rad_s
    )
    with pytest.raises(ValueError, match="orthonormal"):
        Plant(SEED, FREE_FLIGHT, skewed)
    with pytest.raises(ValueError, match="mass_kg must be finite"):
        Plant(SEED._replace(mass_kg=float("nan")))
    with pytest.raises(ValueError, match="unknown integrator"):
        Plant(method="euler")


def derivatives(cases: list[dict]) -> list[list[float]]:
    """dstate/dt of each case (JSON in and out: run compiled here and uncompiled by :func:`run_uncompiled`)."""
    outs = []
    for case in cases:
        out = np.empty(STATE_SIZE)
        tilt = np.array(case["tilt"])
        state_derivative(
            np.array(case["state"]),
            np.array(case["u"]),
            np.sin(tilt),
            np.cos(tilt),
            np.array(case["cmd"]),
            SEED,
            PhysicsOptions(**case["options"]),
            np.array(case["env"]),
            np.empty((WRENCH.size, 4)),
            out,
        )
        outs.append(out.tolist())
    return outs


@pytest.mark.subprocess  # the NUMBA_DISABLE_JIT run is a child process
def test_compiled_and_uncompiled_derivatives_agree(rng: np.random.Generator) -> None:
    cases = []
    for k in range(40):
        state = np.empty(STATE_SIZE)
        state[POSITION], state[VELOCITY] = rng.normal(size=3), rng.normal(size=3)
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        from autopilot.frames import rotation_from_quaternion

        state[ROTATION] = rotation_from_quaternion(q).reshape(9)
        state[BODY_RATE] = rng.normal(scale=3.0, size=3)
        state[ROTOR_SPEED] = rng.uniform(40.0, 790.0, size=4) * ROTOR_SPIN_SIGN
        if k % 4 == 0:  # exercise the ground and the speed limits too
            state[STATE_Z], state[STATE_VZ] = -0.1, -0.2
            state[STATE_ROTOR_SPEED] = -SEED.rotor_speed_max_rad_s
        state[TILT] = rng.uniform(-1.0, 1.0, size=4)
        state[ROTOR_COMMAND] = state[ROTOR_SPEED] + rng.normal(scale=20.0, size=4)
        options = {"gyroscopic": True, "ground_height_m": 0.0 if k % 2 == 0 else -1e300}
        environment = ideal_environment()
        if k % 3 != 0:  # the world's effects (docs/model.md §11): servos, motors, drag, wind, CoG, failures
            options.update(
                servo_time_constant_s=0.02,
                servo_rate_limit_rad_s=8.0,
                servo_min_rad=-1.0,
                servo_max_rad=1.0,
                motor_time_constant_s=0.03,
                motor_max_accel_rad_s2=5000.0,
                rotor_drag_coefficient=1e-4,
                body_drag_area_m2=0.01,
                cog_offset_x_m=0.01,
                cog_offset_y_m=-0.005,
                cog_offset_z_m=0.002,
            )
            environment[ENVIRONMENT.wind.slice] = rng.normal(scale=4.0, size=3)
            environment[ENVIRONMENT.efficiency.slice] = rng.uniform(0.5, 1.0, size=4)
            environment[ENV_SERVO_STUCK] = 1.0
            environment[ENV_STUCK_ANGLE] = 0.3
            environment[ENV_PAYLOAD_KG] = 0.05
        cases.append(
            {
                "state": state.tolist(),
                "u": rng.normal(scale=500.0, size=4).tolist(),
                "tilt": rng.uniform(-1.2, 1.2, size=4).tolist(),
                "cmd": rng.uniform(-1.2, 1.2, size=4).tolist(),
                "options": options,
                "env": environment.tolist(),
            }
        )
    uncompiled = np.array(run_uncompiled(derivatives, cases))
    compiled = np.array(derivatives(cases))
    assert np.any(compiled[:, VELOCITY] == 0.0)  # some cases were resting on the ground
    np.testing.assert_allclose(compiled, uncompiled, rtol=1e-12, atol=1e-12)
