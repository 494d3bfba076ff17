"""The pilot's input (autopilot.rc_input), without a process: the receiver, RC_CHANNELS_OVERRIDE's semantics as
ArduPilot's GCS_MAVLINK::handle_rc_channels_override (GCS_Common.cpp), MANUAL_CONTROL's as Copter's
handle_manual_control_axes (ArduCopter/GCS_Mavlink.cpp), the override timeout (RC_Channels' RC_OVERRIDE_TIME),
SIM_RC_FAIL (ArduPilot SITL's), and the sticks as RC_Channel.cpp's pwm_to_angle_dz_trim / pwm_to_range_dz."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.rc_input import (
    CHANNEL_COUNT,
    DEFAULT_DEAD_ZONES_US,
    INT16_MAX,
    UINT16_MAX,
    ChannelSettings,
    RcFailure,
    RcInput,
    RcSettings,
)
from tests.examples import examples

KEEP = [UINT16_MAX] * 8 + [0] * 10  # an override that changes nothing


def _copter() -> RcSettings:
    """ArduPilot Copter's channels: the default RCn_* with Copter's dead zones on roll, pitch, throttle, yaw."""
    zones = list(DEFAULT_DEAD_ZONES_US.values())
    channels = tuple(ChannelSettings(dead_zone_us=zones[i] if i < 4 else 0.0) for i in range(CHANNEL_COUNT))
    return RcSettings(channels=channels)


def test_the_transmitter_at_rest_gives_centred_sticks_and_no_throttle() -> None:
    rc = RcInput(_copter())
    sticks = rc.sticks(0.0)
    assert (sticks.roll, sticks.pitch, sticks.throttle, sticks.yaw, sticks.valid) == (0.0, 0.0, 0.0, 0.0, True)
    channels = rc.channels_us(0.0)
    assert channels is not None and list(channels[:4]) == [1500, 1500, 1000, 1500]


def test_an_override_holds_for_rc_override_time_and_follows_the_mavlink_semantics() -> None:
    rc = RcInput(_copter())
    rc.rc_override([1700, UINT16_MAX, 1500, UINT16_MAX, 0, 0, 0, 0, 1234, 0, *[0] * 8], now_s=10.0)
    channels = rc.channels_us(12.0)
    assert channels is not None and (channels[0], channels[1], channels[2], channels[8]) == (1700, 1500, 1500, 1234)
    assert rc.sticks(12.0).roll == pytest.approx((1700 - 1520) / (1900 - 1520))  # beyond trim + dead zone
    assert rc.sticks(12.0).throttle == pytest.approx((1500 - 1130) / (1900 - 1130))
    assert rc.sticks(13.5).roll == 0.0  # RC_OVERRIDE_TIME (3 s) passed: the receiver's again
    rc.rc_override([1700, *KEEP[1:]], now_s=20.0)
    rc.rc_override([0, *KEEP[1:]], now_s=20.5)  # 0 releases channel 1 at once
    assert rc.sticks(20.6).roll == 0.0
    rc.rc_override([UINT16_MAX] * 8 + [1600, *[0] * 9], now_s=30.0)
    rc.rc_override([UINT16_MAX] * 8 + [UINT16_MAX - 1, *[0] * 9], now_s=30.5)  # 9–18: UINT16_MAX − 1 releases
    channels = rc.channels_us(30.6)
    assert channels is not None and channels[8] == 1500


@pytest.mark.parametrize(("timeout", "held_at_100_s"), [(-1.0, True), (0.0, False), (3.0, False)])
def test_rc_override_time_minus_one_never_expires_and_zero_takes_none(timeout: float, held_at_100_s: bool) -> None:
    rc = RcInput(dataclasses.replace(_copter(), override_time_s=timeout))
    rc.rc_override([1900, *KEEP[1:]], now_s=0.0)
    assert (rc.sticks(100.0).roll == 1.0) == held_at_100_s
    assert (rc.sticks(0.0).roll == 1.0) == (timeout != 0.0)


def test_manual_control_maps_its_axes_as_copter() -> None:
    """x forward full is pitch channel at RC2_MIN (nose down, −1); y −1000 roll at RC1_MIN; z 500 throttle half way
    between RC3_MIN and RC3_MAX; r 0 yaw centred; INT16_MAX leaves an axis; a negative z drops the message."""
    rc = RcInput(_copter())
    rc.manual_control(x=1000, y=-1000, z=500, r=0, now_s=0.0)
    channels = rc.channels_us(0.1)
    assert channels is not None and list(channels[:4]) == [1100, 1100, 1500, 1500]
    sticks = rc.sticks(0.1)
    assert (sticks.roll, sticks.pitch, sticks.yaw) == (-1.0, -1.0, 0.0)
    rc.manual_control(x=INT16_MAX, y=INT16_MAX, z=1000, r=INT16_MAX, now_s=0.2)
    assert list(rc.channels_us(0.3)[:4]) == [1100, 1100, 1900, 1500]  # only the throttle changed
    rc.manual_control(x=0, y=0, z=-1, r=0, now_s=0.4)
    assert list(rc.channels_us(0.5)[:4]) == [1100, 1100, 1900, 1500]  # dropped


def test_sim_rc_fail_takes_the_pulses_or_centres_the_sticks_with_the_throttle_low() -> None:
    none = RcInput(dataclasses.replace(_copter(), failure=RcFailure.NO_PULSES))
    assert none.channels_us(0.0) is None and not none.sticks(0.0).valid
    none.rc_override([1600, *KEEP[1:]], now_s=0.0)  # an override is RC input (the GCS flies it)
    assert none.sticks(1.0).valid and none.sticks(1.0).roll > 0.0 and none.sticks(5.0).valid is False
    low = RcInput(dataclasses.replace(_copter(), failure=RcFailure.NEUTRAL_THROTTLE_LOW))
    channels = low.channels_us(0.0)
    assert channels is not None and list(channels[:4]) == [1500, 1500, 950, 1500]


def test_a_reversed_channel_flips_its_stick() -> None:
    channels = list(_copter().channels)
    channels[0] = dataclasses.replace(channels[0], reversed=True)
    rc = RcInput(dataclasses.replace(_copter(), channels=tuple(channels)))
    rc.rc_override([1900, *KEEP[1:]], now_s=0.0)
    assert rc.sticks(0.0).roll == -1.0


_UINT16 = st.integers(0, UINT16_MAX)
_INT16 = st.integers(-(2**15), 2**15 - 1)
_EVENT = st.one_of(
    st.tuples(st.just("override"), st.lists(_UINT16, min_size=18, max_size=18)),
    st.tuples(st.just("manual"), st.tuples(_INT16, _INT16, _INT16, _INT16)),
)


@settings(max_examples=examples(200), deadline=None)
@given(events=st.lists(st.tuples(_EVENT, st.floats(0.0, 5.0)), max_size=30), timeout=st.sampled_from([-1.0, 0, 3.0]))
def test_any_stream_of_overrides_gives_sticks_in_range(events, timeout) -> None:
    """Whatever a ground station sends (0, 65535, out-of-range PWM, any MANUAL_CONTROL axes), the sticks stay in
    [−1, 1] (throttle [0, 1]) and the channels finite."""
    rc = RcInput(dataclasses.replace(_copter(), override_time_s=timeout))
    now = 0.0
    for (kind, payload), dt in events:
        now += dt
        if kind == "override":
            rc.rc_override(list(payload), now)
        else:
            rc.manual_control(*payload, now_s=now)
        sticks = rc.sticks(now)
        assert all(-1.0 <= v <= 1.0 for v in (sticks.roll, sticks.pitch, sticks.yaw)) and 0.0 <= sticks.throttle <= 1.0
        channels = rc.channels_us(now)
        assert channels is None or all(math.isfinite(c) for c in channels)
