"""The control law's pieces: gain design, the exact law's model of y⃛, decoupler feed-forward, guards, setpoints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.airframe import (
    ROTOR_SPIN_SIGN,
    effectiveness,
    force_matrix,
    torque_matrix,
)
from autopilot.controller import Autopilot
from autopilot.decoupler import (
    command_filter,
    decoupler_feedforward,
    filter_advance,
    filter_derivatives,
)
from autopilot.feedback_linearization import (
    EXACT,
    PAPER,
    new_linearization_workspace,
    output_dynamics,
)
from autopilot.frames import euler_from_rotation, rotation_from_euler
from autopilot.gains import (
    GAIN_I,
    GAIN_P,
    SEED_CONTROL,
    chain_of_integrators,
    design_gains,
    place_chain,
)
from autopilot.gaits import load_gait
from autopilot.navigation import NavigationState
from autopilot.setpoint import SETPOINT_SIZE, Setpoint
from autopilot.vehicle_parameters import SEED
from sitl.integrators import RK4, integrate_step, new_workspace
from sitl.physics import FREE_FLIGHT, ROTATION, STATE_Z, ideal_environment
from sitl.plant import VehicleState
from tests.uncompiled import run_uncompiled

_DRAG_ANGLE_DEG = math.degrees(
    math.atan(SEED.drag_coefficient_nm_s2 / (SEED.arm_length_m * SEED.thrust_coefficient_n_s2))
)
#: α = a·(1, −1, 1, −1) with a = atan(K_m/(L K_f)) ≈ 9.57°: the yaw row of τ vanishes, A is singular everywhere.
SINGULAR_FIXED_TILT = "fixed:" + ",".join(f"{sign * _DRAG_ANGLE_DEG:.12f}" for sign in (1, -1, 1, -1))


def _closed_loop_poles(gains: np.ndarray) -> np.ndarray:
    a, b = chain_of_integrators(gains.size)
    return np.sort_complex(np.linalg.eigvals(a - b @ gains.reshape(1, -1)))


def _assert_places(gains: np.ndarray, poles) -> None:
    """The closed loop's characteristic polynomial is ∏(s − pᵢ) (robust to repeated poles, unlike eigenvalues)."""
    a, b = chain_of_integrators(gains.size)
    np.testing.assert_allclose(
        np.poly(a - b @ gains.reshape(1, -1)), np.real(np.poly(np.array(poles, dtype=complex))), rtol=1e-9, atol=1e-9
    )
    if len(set(poles)) == len(poles):
        np.testing.assert_allclose(
            _closed_loop_poles(gains), np.sort_complex(np.array(poles, dtype=complex)), atol=1e-6
        )


@pytest.mark.parametrize(
    "poles",
    [(-10.0, -12.0, -14.0), (-3.0, -3.0, -3.0), (-2.0 + 1.0j, -2.0 - 1.0j, -5.0), (-1.5, -2.0), (-0.5, -1.5, -2.0)],
)
def test_pole_placement_places_the_requested_poles(poles: tuple[complex, ...]) -> None:
    _assert_places(place_chain(poles), poles)


def test_design_gains_follows_the_spec() -> None:
    gains = design_gains(SEED_CONTROL)
    _assert_places(gains.attitude, SEED_CONTROL.attitude_poles_rad_s)
    _assert_places(gains.altitude, SEED_CONTROL.altitude_poles_rad_s)
    _assert_places(gains.position[GAIN_P:], SEED_CONTROL.position_poles_rad_s)
    assert not gains.position_integral and gains.position[GAIN_I] == 0.0
    pid = design_gains(SEED_CONTROL._replace(position_poles_rad_s=(-1.0, -1.5, -2.0)))
    assert pid.position_integral and pid.position[GAIN_I] > 0.0
    _assert_places(pid.position, (-1.0, -1.5, -2.0))
    # The authors' earlier position gains 750, 1875, 1562 are s³ + 750 s² + 1875 s + 1562: poles in, gains out.
    seed_poles = np.roots([1.0, 750.0, 1875.0, 1562.0])
    np.testing.assert_allclose(place_chain(seed_poles), [1562.0, 1875.0, 750.0], rtol=1e-9)
    for bad in (
        SEED_CONTROL._replace(attitude_poles_rad_s=(1.0, -2.0, -3.0)),
        SEED_CONTROL._replace(altitude_poles_rad_s=(-1.0, -2.0)),
        SEED_CONTROL._replace(max_tilt_rad=float("nan")),
    ):
        with pytest.raises(ValueError):
            design_gains(bad)


def test_effectiveness_rate_by_the_quarter_turn_identity(rng: np.random.Generator) -> None:
    """d/dt F(α(t)) = force_matrix(cos α, −sin α)·diag(α̇) (and τ likewise): checked by finite differences."""
    alpha, rate = rng.uniform(-1.0, 1.0, 4), rng.uniform(-3.0, 3.0, 4)
    h = 1e-6
    f_plus, t_plus = effectiveness(alpha + h * rate, SEED)
    f_minus, t_minus = effectiveness(alpha - h * rate, SEED)
    force_rate, torque_rate = np.empty((3, 4)), np.empty((3, 4))
    force_matrix(np.cos(alpha), -np.sin(alpha), SEED, force_rate)
    torque_matrix(np.cos(alpha), -np.sin(alpha), SEED, torque_rate)
    np.testing.assert_allclose(force_rate * rate, (f_plus - f_minus) / (2 * h), rtol=1e-7, atol=1e-14)
    np.testing.assert_allclose(torque_rate * rate, (t_plus - t_minus) / (2 * h), rtol=1e-7, atol=1e-15)


def _outputs(state: np.ndarray) -> np.ndarray:
    rpy = euler_from_rotation(np.ascontiguousarray(state[ROTATION].reshape(3, 3)))
    return np.array([rpy[0], rpy[1], rpy[2], state[STATE_Z]])


def test_exact_law_models_the_third_derivative_of_the_outputs(rng: np.random.Generator) -> None:
    """Along a tumbling flight with a gait (α̇ ≠ 0) and U held, y⃛ from finite differences of the integrated outputs
    equals A U + b of the exact law; the paper law's approximations miss it."""
    gait = load_gait("walk").with_scale(2).with_period(1.3)
    state = VehicleState(
        np.zeros(3),
        np.zeros(3),
        rotation_from_euler(0.3, -0.2, 0.4),
        np.array([0.8, -0.6, 0.5]),
        np.array([-380.0, 350.0, -340.0, 390.0]),
    ).to_array()
    rotor_accel = np.array([30.0, -20.0, 15.0, 25.0])
    h = 2e-4
    new_integrator_workspace = new_workspace()
    tilt_stages = np.empty((3, 4))
    states = [state.copy()]
    for k in range(6000):
        t = k * h
        for s, fraction in enumerate((0.0, 0.5, 1.0)):
            tilt_stages[s] = gait.sample(t + fraction * h).tilt_rad
        integrate_step(
            RK4, state, h, rotor_accel, tilt_stages, SEED, FREE_FLIGHT, ideal_environment(), new_integrator_workspace
        )
        states.append(state.copy())
    outputs = np.unwrap(np.array([_outputs(s) for s in states]), axis=0)
    lin_work = new_linearization_workspace()
    model_out = np.empty((4, 4))
    checked = 0
    for k in range(500, 6000, 550):
        y = outputs[k - 2 : k + 3]
        jerk_fd = (y[4] - 2 * y[3] + 2 * y[1] - y[0]) / (2 * h**3)
        sample = gait.sample(k * h)
        predictions = {}
        for law in (EXACT, PAPER):
            output_dynamics(
                law,
                states[k],
                np.sin(sample.tilt_rad),
                np.cos(sample.tilt_rad),
                sample.tilt_rate_rad_s,
                SEED,
                lin_work,
                model_out,
            )
            predictions[law] = lin_work.decoupling @ rotor_accel + model_out[3]
        scale = np.max(np.abs(jerk_fd))
        np.testing.assert_allclose(predictions[EXACT], jerk_fd, atol=1e-4 * scale)
        assert np.max(np.abs(predictions[PAPER] - jerk_fd)) > 100 * np.max(np.abs(predictions[EXACT] - jerk_fd))
        checked += 1
    assert checked == 10


def test_command_filter_outputs_consistent_derivatives() -> None:
    filt = command_filter(40.0, 1e-3)
    state = np.zeros(3)
    values = []
    derivatives = np.empty(4)
    for k in range(3000):
        command = np.sin(2.0 * k * 1e-3)
        filter_derivatives(filt, state, command, derivatives)
        values.append(derivatives.copy())
        filter_advance(filt, state, command)
    values = np.array(values)
    rate_fd = np.gradient(values[:, 0], 1e-3)
    np.testing.assert_allclose(values[100:-100, 1], rate_fd[100:-100], atol=2e-3)
    # Unit gain at low frequency: a step settles to the command.
    state = np.zeros(3)
    for _ in range(2000):
        filter_advance(filt, state, 1.0)
    assert state[0] == pytest.approx(1.0, abs=1e-9)  # the filter state (y, ẏ, ÿ)


def test_feedforward_of_a_fixed_tilt_is_the_eq_14_lateral_force() -> None:
    ff = decoupler_feedforward(load_gait("fixed:17.19,0,-17.19,0"), SEED, 40.0)
    weight = SEED.mass_kg * SEED.gravity_m_s2
    np.testing.assert_allclose(ff.table[0, 0], -0.621 / weight, atol=2e-4)  # φ_ff = F_Y/(m g)
    np.testing.assert_allclose(ff.table[1, 0], 0.0, atol=1e-12)  # θ_ff = −F_X/(m g)
    np.testing.assert_allclose(ff.table[:, 1:], 0.0, atol=1e-9)  # constant: no derivatives
    assert not ff.reverses_rotor and not ff.singular


def test_feedforward_derivatives_of_a_gait() -> None:
    gait = load_gait("walk").with_scale(3).with_period(2.0)
    ff = decoupler_feedforward(gait, SEED, 40.0)
    dt = gait.period_s / ff.table.shape[2]
    for order in range(3):  # each row is the derivative of the one before (periodic central differences)
        fd = (np.roll(ff.table[:, order], -1, axis=1) - np.roll(ff.table[:, order], 1, axis=1)) / (2 * dt)
        scale = np.max(np.abs(ff.table[:, order + 1]))
        np.testing.assert_allclose(fd, ff.table[:, order + 1], atol=0.02 * scale)


def _nav(state: VehicleState) -> np.ndarray:
    """The autopilot's navigation layout of a true state (what the in-process loop hands it when flying on truth)."""
    return NavigationState(
        state.position_m, state.velocity_m_s, state.rotation, state.body_rate_rad_s, state.rotor_speed_rad_s
    ).to_array()


def test_nan_setpoint_is_refused_and_the_last_valid_one_kept() -> None:
    autopilot = Autopilot(load_gait("trot"))
    reference = Autopilot(load_gait("trot"))
    state = _nav(VehicleState.seed_airborne())
    good = Setpoint(np.array([1.0, 2.0, 0.5])).to_array()
    for pilot in (autopilot, reference):
        pilot.update(state, good, 0.0)
    bad = good.copy()
    bad[1] = np.nan
    out = autopilot.update(state, bad, 0.001)
    expected = reference.update(state, good, 0.001)
    assert autopilot.refused_setpoints == 1 and reference.refused_setpoints == 0
    np.testing.assert_array_equal(out.rotor_accel_rad_s2, expected.rotor_accel_rad_s2)
    np.testing.assert_array_equal(autopilot.memory.last_setpoint, good)
    with pytest.raises(ValueError, match="setpoint must be finite"):
        Setpoint(np.array([0.0, np.inf, 0.0])).to_array()


def test_unknown_law_or_decoupler_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown control law 'pid'"):
        Autopilot(load_gait("trot"), law="pid")
    with pytest.raises(ValueError, match="unknown decoupler 'magic'"):
        Autopilot(load_gait("trot"), decoupler="magic")


def test_guard_damps_a_singular_decoupling_matrix_and_stays_finite() -> None:
    """α = a·(1, −1, 1, −1), a = atan(K_m/(L K_f)), makes A singular at every attitude: the law must not blow up."""
    autopilot = Autopilot(load_gait(SINGULAR_FIXED_TILT))
    state = _nav(VehicleState.hover(SEED))
    out = autopilot.update(state, np.zeros(SETPOINT_SIZE), 0.0)
    assert autopilot.singular_events == 1
    assert abs(out.decoupling_det) < SEED_CONTROL.singular_threshold
    assert np.all(np.isfinite(out.rotor_accel_rad_s2))
    assert np.all(np.abs(out.rotor_accel_rad_s2) <= SEED_CONTROL.max_rotor_accel_rad_s2)


def control_outputs(cases: list[dict]) -> list[list[list[float]]]:
    """U, the desired attitude and det A of each case's ticks (JSON in and out, for :func:`run_uncompiled`)."""
    out = []
    for case in cases:
        pilot = Autopilot(
            load_gait(case["gait"]), law=case["law"], decoupler=case["decoupler"], feedforward=case["feedforward"]
        )
        rows = []
        for k, (state, setpoint) in enumerate(zip(case["states"], case["setpoints"])):
            result = pilot.update(np.array(state), np.array(setpoint), 0.01 * k)
            rows.append(result.rotor_accel_rad_s2.tolist() + result.desired_rpy_rad.tolist() + [result.decoupling_det])
        out.append(rows)
    return out


@pytest.mark.subprocess  # the NUMBA_DISABLE_JIT run is a child process
def test_compiled_and_uncompiled_control_laws_agree(rng: np.random.Generator) -> None:
    cases = []
    for gait, law, decoupler, feedforward in (
        ("walk", "exact", "modified", "preview"),
        ("run", "paper", "conventional", "preview"),
        (SINGULAR_FIXED_TILT, "exact", "modified", "preview"),
        ("walk", "paper", "modified", "causal"),
    ):
        states, setpoints = [], []
        for _ in range(5):
            state = _nav(
                VehicleState(
                    rng.normal(size=3),
                    rng.normal(size=3),
                    rotation_from_euler(*rng.uniform(-0.5, 0.5, 3)),
                    rng.normal(size=3),
                    rng.uniform(200.0, 600.0, 4) * ROTOR_SPIN_SIGN,
                )
            )
            states.append(state.tolist())
            setpoints.append(
                Setpoint(rng.normal(size=3), rng.normal(size=3), rng.normal(size=3), float(rng.uniform(-3, 3)))
                .to_array()
                .tolist()
            )
        cases.append(
            {
                "gait": gait,
                "law": law,
                "decoupler": decoupler,
                "feedforward": feedforward,
                "states": states,
                "setpoints": setpoints,
            }
        )
    uncompiled = run_uncompiled(control_outputs, cases)
    for got, expected in zip(control_outputs(cases), uncompiled):
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)
