"""The messages QGroundControl, MAVProxy and MAVSDK ask for on REQUEST_MESSAGE, answered as ArduPilot Copter answers
them (docs/sitl.md): RC_CHANNELS, SERVO_OUTPUT_RAW, VIBRATION, POWER_STATUS, MEMINFO."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.mavlink.telemetry import PWM_MAX_US, PWM_MIN_US, PWM_TRIM_US
from sitl.physics import ROTOR_SPEED
from tests.sitl.inprocess import InProcessVehicle, M


def _request(vehicle: InProcessVehicle, message_id: int):
    first = len(vehicle.received)
    assert vehicle.command(M.MAV_CMD_REQUEST_MESSAGE, message_id) == M.MAV_RESULT_ACCEPTED
    answers = [m for m in vehicle.received[first:] if m.get_msgId() == message_id]
    assert answers, message_id
    return answers[0]


@pytest.fixture(scope="module")
def hovering():
    vehicle = InProcessVehicle.start(SIM_ACC1_RND=3.0)
    vehicle.take_off(5.0)
    yield vehicle
    vehicle.close()


def test_rc_channels_are_the_transmitter_at_rest(hovering) -> None:
    """ArduPilot SITL's RC input at rest: 16 channels, the sticks centred and the throttle low; 17, 18 unused."""
    rc = _request(hovering, M.MAVLINK_MSG_ID_RC_CHANNELS)
    assert rc.chancount == 16 and [rc.chan1_raw, rc.chan2_raw, rc.chan3_raw, rc.chan4_raw] == [1500, 1500, 1000, 1500]
    assert rc.chan16_raw == 1500 and rc.chan17_raw == rc.chan18_raw == 65535 and rc.rssi == 255  # unknown


def test_servo_output_raw_maps_the_rotors_and_the_tilts_to_pwm(hovering) -> None:
    """servo1–4: 1000 + 1000 |ϖ|/ϖ_max; servo5–8: 1500 + 500 α/(π/2), the vehicle's own state at the answer."""
    servo = _request(hovering, M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW)
    vehicle = hovering.process.vehicle
    speed = np.abs(vehicle.state[ROTOR_SPEED]) / vehicle.params.rotor_speed_max_rad_s
    motors = [servo.servo1_raw, servo.servo2_raw, servo.servo3_raw, servo.servo4_raw]
    tilts = [servo.servo5_raw, servo.servo6_raw, servo.servo7_raw, servo.servo8_raw]
    # the answer was encoded one tick before the state read here: within a PWM step or two
    np.testing.assert_allclose(motors, PWM_MIN_US + (PWM_MAX_US - PWM_MIN_US) * speed, atol=2.0)
    np.testing.assert_allclose(tilts, PWM_TRIM_US + 500.0 * vehicle.tilt_rad / (math.pi / 2.0), atol=2.0)
    assert all(1250 < m < 1750 for m in motors)  # a hover: about half of the speed range


def test_vibration_follows_the_imu_model_and_the_throttle(hovering) -> None:
    """SIM_ACC1_RND 3 m/s² in a hover at about 45 % throttle: 3 · throttle/√3 ≈ 0.8 m/s² per axis; 0 without it."""
    level = _request(hovering, M.MAVLINK_MSG_ID_VIBRATION)
    vehicle = hovering.process.vehicle
    throttle = float(np.mean(np.abs(vehicle.state[ROTOR_SPEED]))) / vehicle.sensors.full_speed_rad_s
    assert 0.3 < throttle < 0.7
    assert level.vibration_x == pytest.approx(3.0 * throttle / math.sqrt(3.0), rel=0.02)
    assert level.vibration_x == level.vibration_y == level.vibration_z and level.clipping_0 == 0
    quiet = InProcessVehicle.start()
    try:
        assert _request(quiet, M.MAVLINK_MSG_ID_VIBRATION).vibration_z == 0.0
    finally:
        quiet.close()


def test_power_status_and_meminfo_answer(hovering) -> None:
    power = _request(hovering, M.MAVLINK_MSG_ID_POWER_STATUS)
    assert power.Vcc == 5000 and power.flags & M.MAV_POWER_STATUS_BRICK_VALID
    memory = _request(hovering, M.MAVLINK_MSG_ID_MEMINFO)
    assert memory.freemem == 65535 and memory.freemem32 > 0
