"""The ``servo`` feed-forward (autopilot.decoupler): the preview tabulated from the tilt the servo model reaches. Its
servo model against the first-order response it must give, its limits, and the flight: bit for bit the preview with
an ideal servo."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot.controller import ControlChoice
from autopilot.decoupler import ServoModel, decoupler_feedforward, servo_response
from autopilot.gaits import Gait, load_gait
from autopilot.singularity import flying_scale
from autopilot.vehicle_parameters import SEED
from sitl.closed_loop import FlightConfig, fly
from sitl.world import IDEAL
from sitl.world.profile import Servo


def _sine(samples: int = 2048, amplitude: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    phase = 2.0 * math.pi * np.arange(samples) / samples
    command = np.stack([amplitude * np.sin(phase + k) for k in range(4)], axis=1)
    return phase, command


@pytest.mark.parametrize("tau_s", [0.01, 0.05, 0.15])
def test_a_lag_gives_the_first_order_gain_and_phase_of_a_sine(tau_s: float) -> None:
    """A sine at ω = 2π/T through 1/(τ s + 1): amplitude 1/√(1 + (ωτ)²), phase −atan(ωτ), in steady state."""
    period = 1.0
    phase, command = _sine()
    out = servo_response(command, period, ServoModel(tau_s))
    w = 2.0 * math.pi / period
    gain, lag = 1.0 / math.hypot(1.0, w * tau_s), math.atan(w * tau_s)
    expected = np.stack([0.3 * gain * np.sin(phase + k - lag) for k in range(4)], axis=1)
    np.testing.assert_allclose(out, expected, atol=2e-4 * 0.3)


def test_the_rate_limit_and_the_travel_bound_the_response() -> None:
    """A 1 rad sine at 1 Hz asks for 6.3 rad/s: at 2 rad/s the response's slope stays within 2 rad/s, and a travel
    of ±0.4 rad bounds it."""
    _, command = _sine(amplitude=1.0)
    servo = ServoModel(0.02, 2.0, -0.4, 0.4)
    out = servo_response(command, 1.0, servo)
    slope = np.diff(out, axis=0, append=out[:1]) / (1.0 / out.shape[0])
    assert np.max(np.abs(slope)) <= 2.0 + 1e-9 and np.max(np.abs(slope)) > 1.9
    assert out.min() >= -0.4 - 1e-12 and out.max() <= 0.4 + 1e-12


def test_an_ideal_servo_is_the_command_and_its_table_the_preview_bit_for_bit() -> None:
    gait = load_gait("walk")
    _, command = _sine()
    assert np.array_equal(servo_response(command, 1.0, ServoModel()), command)
    preview = decoupler_feedforward(gait, SEED, 40.0)
    servo = decoupler_feedforward(gait, SEED, 40.0, servo=ServoModel())
    assert np.array_equal(preview.table, servo.table) and np.array_equal(preview.raw, servo.raw)


def _walk() -> Gait:
    gait = load_gait("walk").with_period(1.0)
    return gait.with_scale(flying_scale(gait, SEED))


def test_with_an_ideal_servo_the_servo_feedforward_flies_the_preview_bit_for_bit() -> None:
    gait = _walk()
    preview = fly(gait, "circle", FlightConfig(choice=ControlChoice(feedforward="preview"), duration_s=5.0))
    servo = fly(gait, "circle", FlightConfig(choice=ControlChoice(feedforward="servo"), duration_s=5.0))
    assert np.array_equal(preview.log.position_m, servo.log.position_m)
    assert np.array_equal(preview.log.attitude_rpy_rad, servo.log.attitude_rpy_rad)
    assert preview.metrics.sup_error_m == servo.metrics.sup_error_m


def test_with_a_lagging_servo_the_servo_feedforward_beats_the_preview() -> None:
    """A 50 ms servo, otherwise the ideal world, the walk at T = 1 s on the circle: the feed-forward built from the
    tilt the servos reach flies with a smaller error than the one built from the gait's command."""
    world = replace(IDEAL, servo=Servo(0.05))
    errors = {
        ff: fly(
            _walk(), "circle", FlightConfig(choice=ControlChoice(feedforward=ff), world=world, duration_s=20.0)
        ).metrics.sup_error_m
        for ff in ("preview", "servo")
    }
    assert errors["servo"] < 0.7 * errors["preview"], errors
