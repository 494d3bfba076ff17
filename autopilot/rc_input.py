"""The pilot's input as ArduPilot Copter reads it: a receiver's channels, the ground station's overrides and the
sticks they make. Pure logic, no I/O and no clock of its own: every call takes the time [s] of the clock the caller
keeps the overrides on (the vehicle process: wall time, as its other ground-station timeouts).

- the receiver (:class:`RcInput`): 16 channels of PWM [µs] from the simulated transmitter at rest (sticks centred,
  throttle low, as ArduPilot SITL's RC input), or none while SIM_RC_FAIL = 1 (no pulses), or centred sticks with the
  throttle at ``FAILSAFE_THROTTLE_US`` while SIM_RC_FAIL = 2;
- overrides (RC_CHANNELS_OVERRIDE from SYSID_MYGCS, as ArduPilot's handle_rc_channels_override): channels 1–8 take a
  value, 0 releases the channel, UINT16_MAX leaves it; channels 9–18 take a value, 0 and UINT16_MAX leave it,
  UINT16_MAX − 1 releases it. Each override lasts RC_OVERRIDE_TIME after it came (0: overrides are not taken; −1: they
  never expire), as RC_Channels' override timeout;
- MANUAL_CONTROL (Copter's handle_manual_control_axes): y → roll, x → pitch (reversed: forward is a low pitch
  PWM), z → throttle (0 … 1000; a negative z is no message at all), r → yaw, each ``RCn_MIN + (RCn_MAX − RCn_MIN) ·
  (v + offset) / scale`` on the channel RCMAP_* names; INT16_MAX leaves an axis;
- the sticks (:class:`Sticks`): roll, pitch and yaw in [−1, 1] about RCn_TRIM with RCn_DZ dead zone, throttle in
  [0, 1] above RCn_MIN + RCn_DZ, as RC_Channel's pwm_to_angle_dz_trim and pwm_to_range_dz (× 4500 and × 1000 there);
  RCn_REVERSED flips a channel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: Channels of the receiver and the overrides (ArduPilot's NUM_RC_CHANNELS).
CHANNEL_COUNT = 16
#: RC_CHANNELS_OVERRIDE's fields: 18 channels (9–16 are kept, 17–18 have no channel here).
OVERRIDE_FIELDS = 18
UINT16_MAX = 0xFFFF
INT16_MAX = 0x7FFF
#: The simulated transmitter at rest [µs]: sticks centred, throttle low (ArduPilot SITL's RC input).
REST_US = 1500
THROTTLE_LOW_US = 1000
#: SIM_RC_FAIL = 2: every channel centred, the throttle below its minimum (ArduPilot SITL's 950).
FAILSAFE_THROTTLE_US = 950


class RcFailure:
    """SIM_RC_FAIL's values (ArduPilot SITL's)."""

    NONE = 0
    NO_PULSES = 1
    NEUTRAL_THROTTLE_LOW = 2


@dataclass(frozen=True)
class ChannelSettings:
    """RCn_MIN, RCn_MAX, RCn_TRIM, RCn_DZ [µs] and RCn_REVERSED of one channel (ArduPilot's defaults)."""

    min_us: float = 1100.0
    max_us: float = 1900.0
    trim_us: float = 1500.0
    dead_zone_us: float = 0.0
    reversed: bool = False

    def angle(self, pwm_us: float) -> float:
        """An angle channel's stick in [−1, 1]: 0 within the dead zone about the trim, ±1 at the ends (RC_Channel's
        pwm_to_angle_dz_trim over ±1)."""
        pwm = min(max(pwm_us, self.min_us), self.max_us)
        high, low = self.trim_us + self.dead_zone_us, self.trim_us - self.dead_zone_us
        value = 0.0
        if pwm > high and self.max_us > high:
            value = (pwm - high) / (self.max_us - high)
        elif pwm < low and low > self.min_us:
            value = (pwm - low) / (low - self.min_us)
        return -value if self.reversed else value

    def range(self, pwm_us: float) -> float:
        """A range channel's stick (the throttle) in [0, 1]: 0 up to the minimum plus the dead zone (RC_Channel's
        pwm_to_range_dz over 1)."""
        pwm = min(max(pwm_us, self.min_us), self.max_us)
        if self.reversed:
            pwm = self.max_us - (pwm - self.min_us)
        low = self.min_us + self.dead_zone_us
        return (pwm - low) / (self.max_us - low) if pwm > low and self.max_us > low else 0.0

    def from_axis(self, value: float, offset: float, scale: float) -> float:
        """MANUAL_CONTROL's axis ``value`` as this channel's PWM [µs] (Copter's manual_override)."""
        return self.min_us + (self.max_us - self.min_us) * (value + offset) / scale


#: Copter's default dead zones [µs] (roll, pitch, yaw 20; throttle 30), set on the channels RCMAP_* names.
DEFAULT_DEAD_ZONES_US = {"roll": 20.0, "pitch": 20.0, "throttle": 30.0, "yaw": 20.0}


@dataclass(frozen=True)
class RcSettings:
    """What the parameters set: each channel's RCn_* (:class:`ChannelSettings`), RCMAP_ROLL / PITCH / THROTTLE / YAW
    (1-based channel numbers), RC_OVERRIDE_TIME [s] and SIM_RC_FAIL."""

    channels: tuple[ChannelSettings, ...] = tuple(ChannelSettings() for _ in range(CHANNEL_COUNT))
    roll: int = 1
    pitch: int = 2
    throttle: int = 3
    yaw: int = 4
    override_time_s: float = 3.0
    failure: int = RcFailure.NONE


@dataclass(frozen=True)
class Sticks:
    """The pilot's sticks: roll, pitch (forward < 0: nose down, as a transmitter's), yaw in [−1, 1], throttle in
    [0, 1]; ``valid`` False when there is no RC input (no pulses and no override in force)."""

    roll: float
    pitch: float
    throttle: float
    yaw: float
    valid: bool


@dataclass
class RcInput:
    """The receiver and the overrides of one vehicle (see the module docstring)."""

    settings: RcSettings = field(default_factory=RcSettings)
    override_us: np.ndarray = field(default_factory=lambda: np.zeros(CHANNEL_COUNT))  # 0: no override
    override_time_s: np.ndarray = field(default_factory=lambda: np.full(CHANNEL_COUNT, -math.inf))

    def _set(self, index: int, value_us: float, now_s: float) -> None:
        self.override_us[index] = value_us
        self.override_time_s[index] = now_s

    def rc_override(self, values: list[int], now_s: float) -> None:
        """RC_CHANNELS_OVERRIDE's chan1_raw … chan18_raw at ``now_s`` (their semantics in the module docstring);
        nothing when RC_OVERRIDE_TIME is 0 (overrides off)."""
        if self.settings.override_time_s == 0.0:
            return
        for index, raw in enumerate(values[:CHANNEL_COUNT]):
            if index < 8:
                if raw != UINT16_MAX:
                    self._set(index, float(raw), now_s)
            elif raw not in (0, UINT16_MAX):
                self._set(index, 0.0 if raw == UINT16_MAX - 1 else float(raw), now_s)

    def manual_control(self, x: int, y: int, z: int, r: int, now_s: float) -> None:
        """MANUAL_CONTROL's axes (−1000 … 1000; z 0 … 1000) onto the RCMAP_* channels (module docstring)."""
        s = self.settings
        if s.override_time_s == 0.0 or z < 0:  # Copter takes no negative thrust: the message is dropped
            return
        for channel, value, offset, scale, reverse in (
            (s.roll, y, 1000.0, 2000.0, False),
            (s.pitch, x, 1000.0, 2000.0, True),
            (s.throttle, z, 0.0, 1000.0, False),
            (s.yaw, r, 1000.0, 2000.0, False),
        ):
            if value == INT16_MAX:
                continue
            index = channel - 1
            signed = -value if reverse else value
            self._set(index, s.channels[index].from_axis(float(signed), offset, scale), now_s)

    def _overridden(self, now_s: float) -> np.ndarray:
        """Which channels an override holds at ``now_s``."""
        timeout = self.settings.override_time_s
        held = self.override_us > 0.0
        if timeout > 0.0:
            held &= now_s - self.override_time_s <= timeout
        return held if timeout != 0.0 else np.zeros(CHANNEL_COUNT, dtype=bool)

    def receiver_us(self) -> np.ndarray | None:
        """The simulated receiver's channels [µs], None while it has no pulses (SIM_RC_FAIL 1)."""
        failure = self.settings.failure
        if failure == RcFailure.NO_PULSES:
            return None
        channels = np.full(CHANNEL_COUNT, float(REST_US))
        throttle = self.settings.throttle - 1
        channels[throttle] = FAILSAFE_THROTTLE_US if failure == RcFailure.NEUTRAL_THROTTLE_LOW else THROTTLE_LOW_US
        return channels

    def channels_us(self, now_s: float) -> np.ndarray | None:
        """The channels the autopilot reads at ``now_s`` [µs] (RC_CHANNELS): the receiver's with the overrides in
        force over them; None with neither (no pulses, no override)."""
        held = self._overridden(now_s)
        receiver = self.receiver_us()
        if receiver is None and not held.any():
            return None
        channels = np.zeros(CHANNEL_COUNT) if receiver is None else receiver
        channels[held] = self.override_us[held]
        return channels

    def sticks(self, now_s: float) -> Sticks:
        """The pilot's sticks at ``now_s``; centred and invalid without RC input."""
        channels = self.channels_us(now_s)
        if channels is None:
            return Sticks(0.0, 0.0, 0.0, 0.0, valid=False)
        s = self.settings
        # a channel neither received nor overridden (no pulses, one channel overridden) reads as at rest
        pwm = [channels[c - 1] if channels[c - 1] > 0.0 else REST_US for c in (s.roll, s.pitch, s.throttle, s.yaw)]
        ch = s.channels
        return Sticks(
            ch[s.roll - 1].angle(pwm[0]),
            ch[s.pitch - 1].angle(pwm[1]),
            ch[s.throttle - 1].range(pwm[2]),
            ch[s.yaw - 1].angle(pwm[3]),
            valid=True,
        )
