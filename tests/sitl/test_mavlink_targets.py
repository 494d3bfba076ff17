"""type_mask and frame decoding of SET_POSITION_TARGET_* (sitl.mavlink.target_decoding), without a socket."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.targets import TargetKind
from sitl.mavlink.target_decoding import (
    UnsupportedFrame,
    global_target_request,
    local_target_request,
)

POS, VEL, ACC = np.array([1.0, 2.0, -3.0]), np.array([0.1, 0.2, 0.3]), np.array([0.01, 0.02, 0.03])
YAW, YAW_RATE = 0.5, 0.1


def _decode(mask: int, frame: int = 1, vehicle: np.ndarray | None = None, heading: float = 0.0):
    vehicle = np.zeros(3) if vehicle is None else vehicle
    return local_target_request(mask, frame, POS, VEL, ACC, YAW, YAW_RATE, vehicle, heading)


# The masks clients send (MAVProxy, MAVSDK, QGC, the ArduPilot wiki) and ArduPilot Copter's sub-mode for each.
MASKS = [
    (0x0DF8, TargetKind.POSITION, "pos"),  # position only (MAVProxy/MAVSDK goto)
    (0x09F8, TargetKind.POSITION, "pos, yaw"),
    (0x05F8, TargetKind.POSITION, "pos, yaw rate"),
    (0x0DC7, TargetKind.VEL, "vel"),  # velocity only (MAVSDK offboard velocity)
    (0x09C7, TargetKind.VEL, "vel, yaw"),
    (0x0C07, TargetKind.VEL, "vel, acc"),
    (0x0C3F, TargetKind.ACCEL, "acc"),
    (0x0DC0, TargetKind.POS_VEL, "pos, vel"),
    (0x0C00, TargetKind.POS_VEL, "pos, vel, acc"),
    (0x0000, TargetKind.POS_VEL, "everything"),
    (0x0E00, None, "force bit with an acceleration: not supported, stop (ArduPilot's)"),
    (0x0FC0, TargetKind.POS_VEL, "force bit, acceleration ignored: pos, vel"),
    (0x0C38, None, "pos, acc: no sub-mode (stop)"),
    (0x0DFF, None, "nothing (stop)"),
    (0x09FF, None, "yaw only (stop, as ArduPilot)"),
    (0x0DF9, None, "one position bit set: position ignored, nothing left"),
]


@pytest.mark.parametrize("mask, kind, what", MASKS, ids=[f"0x{m:04X}" for m, _, _ in MASKS])
def test_masks_clients_send(mask: int, kind, what: str) -> None:
    request = _decode(mask)
    assert request.kind() == kind, what


def test_every_mask_decodes_by_groups() -> None:
    """All 4096 masks: a group (position, velocity, acceleration) is ignored when any of its bits is set; yaw and yaw
    rate by their own bit; values come out in the seed frame (N, −E, −D), yaw ψ = −yaw."""
    for mask in range(1 << 12):
        request = _decode(mask)
        if mask & (1 << 9) and not mask & (0b111 << 6):  # force with an acceleration: nothing (stop)
            assert request.kind() is None and request.position_m is None and request.velocity_m_s is None
            continue
        for bits, field, value in (
            (0b111, "position_m", POS),
            (0b111 << 3, "velocity_m_s", VEL),
            (0b111 << 6, "acceleration_m_s2", ACC),
        ):
            got = getattr(request, field)
            if mask & bits:
                assert got is None, (hex(mask), field)
            else:
                np.testing.assert_array_equal(got, value * [1, -1, -1])
        assert request.yaw_rad == (None if mask & (1 << 10) else -YAW)
        assert request.yaw_rate_rad_s == (None if mask & (1 << 11) else -YAW_RATE)


def test_frames() -> None:
    vehicle = np.array([10.0, 20.0, -5.0])
    heading = math.pi / 2  # facing east
    local = _decode(0x0000, 1, vehicle, heading)
    np.testing.assert_allclose(local.position_m, POS * [1, -1, -1])
    offset = _decode(0x0000, 7, vehicle, heading)
    np.testing.assert_allclose(offset.position_m, (POS + vehicle) * [1, -1, -1])
    np.testing.assert_allclose(offset.velocity_m_s, VEL * [1, -1, -1])
    for frame in (8, 9):  # forward → east, right → south; position relative to the vehicle; yaw relative
        body = _decode(0x0000, frame, vehicle, heading)
        np.testing.assert_allclose(body.position_m, (vehicle + [-2.0, 1.0, -3.0]) * [1, -1, -1], atol=1e-12)
        np.testing.assert_allclose(body.velocity_m_s, np.array([-0.2, 0.1, 0.3]) * [1, -1, -1], atol=1e-12)
        np.testing.assert_allclose(body.acceleration_m_s2, np.array([-0.02, 0.01, 0.03]) * [1, -1, -1], atol=1e-12)
        assert body.yaw_rad == pytest.approx(-(YAW + heading))
    for frame in (0, 2, 3, 6, 10, 11, 12, 21):
        with pytest.raises(UnsupportedFrame, match=f"frame {frame} not supported"):
            _decode(0x0DF8, frame)


def test_global_target_uses_the_callers_local_position() -> None:
    request = global_target_request(0x0DF8, np.array([3.0, 4.0, -12.0]), VEL, ACC, YAW, YAW_RATE)
    np.testing.assert_allclose(request.position_m, [3.0, -4.0, 12.0])
    assert request.kind() == TargetKind.POSITION


def test_non_finite_values_are_named() -> None:
    request = local_target_request(0x0DC7, 1, POS, np.array([0.0, math.nan, 0.0]), ACC, YAW, YAW_RATE, np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="velocity_m_s not finite"):
        request.check()
    # An ignored field may hold anything (clients send NaN there).
    local_target_request(
        0x0DF8, 1, POS, np.full(3, math.nan), np.full(3, math.nan), math.nan, math.nan, np.zeros(3), 0.0
    ).check()
