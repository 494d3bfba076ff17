"""GUIDED target propagation (autopilot.targets) without a socket: a table over the sub-modes, the runaway sequence of
issue 10, and a property test of random target sequences against the envelope each target defines."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.setpoint import (
    SETPOINT_ACCELERATION,
    SETPOINT_KINEMATICS,
    SETPOINT_MOTION,
    SETPOINT_POSITION,
    SETPOINT_VELOCITY,
    SETPOINT_YAW,
)
from autopilot.targets import (
    JERK_ESTIMATE_MAX_M_S3,
    JERK_HOLD_S,
    Target,
    TargetKind,
    TargetRequest,
    hold,
    next_target,
)
from sitl.mavlink.target_decoding import local_target_request
from tests.examples import examples

TIMEOUT_S = 3.0
HERE = np.array([1.0, 2.0, 10.0])  # seed frame, Z up
P, V, A = np.array([5.0, -1.0, 8.0]), np.array([0.5, 0.2, -0.1]), np.array([0.3, 0.0, 0.1])


def _follow(current: Target, request: TargetRequest, time_s: float) -> Target:
    """next_target with a vehicle exactly on its target."""
    now = current.sample(time_s)
    return next_target(current, request, time_s, now[SETPOINT_POSITION], now[SETPOINT_VELOCITY], TIMEOUT_S)


# kind, request, expected (position, velocity, acceleration) at t0 when the current target is a hold at HERE.
TABLE = [
    (TargetKind.POSITION, TargetRequest(position_m=P), (P, 0 * V, 0 * A)),
    (TargetKind.POS_VEL, TargetRequest(position_m=P, velocity_m_s=V), (P, V, 0 * A)),
    (TargetKind.POS_VEL, TargetRequest(position_m=P, velocity_m_s=V, acceleration_m_s2=A), (P, V, A)),
    (TargetKind.VEL, TargetRequest(velocity_m_s=V), (HERE, V, 0 * A)),
    (TargetKind.VEL, TargetRequest(velocity_m_s=V, acceleration_m_s2=A), (HERE, V, A)),
    (TargetKind.ACCEL, TargetRequest(acceleration_m_s2=A), (HERE, 0 * V, A)),
]


@pytest.mark.parametrize("kind, request_, expected", TABLE, ids=[f"{k.name}-{i}" for i, (k, _, _) in enumerate(TABLE)])
def test_each_sub_mode_sets_and_propagates_its_fields(kind, request_, expected) -> None:
    start = hold(HERE, 0.25, 0.0)
    target = next_target(start, request_, 1.0, HERE, np.zeros(3), TIMEOUT_S)
    assert target.kind == kind and target.time_s == 1.0
    assert np.all(target.jerk_m_s3 == 0.0)  # a first target never has a jerk
    p, v, a = expected
    for dt in (0.0, 0.4, 2.0):
        s = target.sample(1.0 + dt)
        np.testing.assert_allclose(s[SETPOINT_POSITION], p + v * dt + 0.5 * a * dt * dt, atol=1e-12)
        np.testing.assert_allclose(s[SETPOINT_VELOCITY], v + a * dt, atol=1e-12)
        np.testing.assert_allclose(s[SETPOINT_ACCELERATION], a, atol=1e-12)
        assert s[9] == 0.25  # yaw not given: kept
    late = target.sample(1.0 + TIMEOUT_S + 5.0)
    if kind == TargetKind.POSITION:
        np.testing.assert_allclose(late[SETPOINT_POSITION], P)  # a position target never times out
    else:
        at_timeout = p + v * TIMEOUT_S + 0.5 * a * TIMEOUT_S**2
        np.testing.assert_allclose(late[SETPOINT_POSITION], at_timeout, atol=1e-12)
        assert np.all(late[SETPOINT_MOTION] == 0.0)  # stopped: held where it got to


@pytest.mark.parametrize(
    "request_", [TargetRequest(position_m=P, acceleration_m_s2=A), TargetRequest(), TargetRequest(yaw_rad=1.0)]
)
def test_combinations_without_a_sub_mode_stop(request_) -> None:
    """Position with acceleration but no velocity, or nothing: ArduPilot stops (ModeGuided::init)."""
    moving = next_target(hold(HERE, 0.0, 0.0), TargetRequest(velocity_m_s=V), 0.0, HERE, np.zeros(3), TIMEOUT_S)
    stopped = next_target(moving, request_, 2.0, HERE, np.zeros(3), TIMEOUT_S)
    assert stopped.kind == TargetKind.HOLD
    np.testing.assert_allclose(stopped.sample(9.0)[SETPOINT_POSITION], HERE + 2.0 * V)
    assert np.all(stopped.sample(9.0)[SETPOINT_MOTION] == 0.0)


def test_continuing_kind_integrates_ignored_fields_and_forms_a_jerk() -> None:
    first = _follow(hold(HERE, 0.0, 0.0), TargetRequest(acceleration_m_s2=np.array([1.0, 0.0, 0.0])), 1.0)
    second = _follow(first, TargetRequest(acceleration_m_s2=np.array([1.2, 0.0, 0.0])), 1.5)
    np.testing.assert_allclose(second.setpoint[SETPOINT_POSITION], HERE + [0.125, 0.0, 0.0])  # ½·1·0.5²
    np.testing.assert_allclose(second.setpoint[SETPOINT_VELOCITY], [0.5, 0.0, 0.0])
    np.testing.assert_allclose(second.jerk_m_s3, [0.4, 0.0, 0.0])
    assert second.jerk_duration_s == JERK_HOLD_S == 1.0
    # The jerk acts for JERK_HOLD_S only: afterwards the acceleration stays at A + J·1.0.
    np.testing.assert_allclose(second.sample(1.75)[6], 1.3)
    np.testing.assert_allclose(second.sample(4.0)[6], 1.6)
    # A kind change (acceleration → velocity + acceleration) never carries a jerk over.
    third = _follow(second, TargetRequest(velocity_m_s=np.zeros(3), acceleration_m_s2=np.zeros(3)), 1.6)
    assert np.all(third.jerk_m_s3 == 0.0)


def test_runaway_sequence_of_issue_10_stays_put() -> None:
    """Four acceleration-only targets (ax = 1 m/s² north, 0.25 s apart), then position (0, 0, −10) NED with velocity
    zero: the propagated target must stay at the commanded position (it ran 46 m away when a jerk was formed
    between an acceleration target and one without acceleration)."""
    target = hold(np.array([0.0, 0.0, 10.0]), 0.0, 0.0)
    time_s = 10.0
    for _ in range(4):
        request = local_target_request(
            0x0C3F, 1, np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.0, 0.0, np.array([0.0, 0.0, -10.0]), 0.0
        )
        target = _follow(target, request, time_s)
        time_s += 0.25
    request = local_target_request(
        0x0DC0, 1, np.array([0.0, 0.0, -10.0]), np.zeros(3), np.zeros(3), 0.0, 0.0, np.zeros(3), 0.0
    )
    final = _follow(target, request, time_s)
    assert final.kind == TargetKind.POS_VEL and np.all(final.jerk_m_s3 == 0.0)
    for dt in np.linspace(0.0, 10.0, 41):
        np.testing.assert_allclose(
            final.sample(time_s + dt)[SETPOINT_KINEMATICS], [0, 0, 10, 0, 0, 0, 0, 0, 0], atol=1e-12
        )


# --- property: random target sequences never leave the envelope of the last target --------------------------------

VECTORS = st.lists(st.floats(-20.0, 20.0, allow_nan=False), min_size=3, max_size=3).map(np.array)
MASK_GROUPS = st.tuples(st.booleans(), st.booleans(), st.booleans(), st.booleans(), st.booleans())
MESSAGES = st.tuples(
    MASK_GROUPS,
    st.sampled_from([1, 7, 8, 9]),
    VECTORS,
    VECTORS,
    VECTORS,
    st.floats(-math.pi, math.pi),
    st.floats(-1.0, 1.0),
    st.floats(0.0, 1.0),
)


def _mask(groups: tuple[bool, bool, bool, bool, bool]) -> int:
    ignore_p, ignore_v, ignore_a, ignore_yaw, ignore_rate = groups
    return (
        (0b111 * ignore_p)
        | (0b111 << 3) * ignore_v
        | (0b111 << 6) * ignore_a
        | (1 << 10) * ignore_yaw
        | (1 << 11) * ignore_rate
    )


def _jerk_bounds(dt: float, duration_s: float) -> tuple[float, float, float]:
    """Largest deviation of (position, velocity, acceleration) a jerk of at most J_max can cause after dt."""
    tau = min(dt, duration_s)
    rest = dt - tau
    j = JERK_ESTIMATE_MAX_M_S3 * 1.0000001
    return (j * (tau**3 / 6 + tau**2 * rest / 2 + tau * rest**2 / 2), j * (tau**2 / 2 + tau * rest), j * tau)


@settings(max_examples=examples(300), deadline=None)
@given(st.lists(MESSAGES, min_size=1, max_size=8), st.lists(st.floats(0.0, 8.0), min_size=4, max_size=4))
def test_random_target_sequences_stay_in_the_envelope_of_the_last_target(messages, probes) -> None:
    target = hold(np.array([0.0, 0.0, 10.0]), 0.0, 0.0)
    time_s = 1.0
    for groups, frame, position, velocity, acceleration, yaw, yaw_rate, spacing in messages:
        previous = target
        time_s += spacing
        now = previous.sample(time_s)
        request = local_target_request(
            _mask(groups),
            frame,
            position,
            velocity,
            acceleration,
            yaw,
            yaw_rate,
            now[SETPOINT_POSITION] * [1, -1, -1],
            -now[SETPOINT_YAW],
        )
        target = _follow(previous, request, time_s)
        if np.any(target.jerk_m_s3 != 0.0):  # a jerk only between consecutive targets that both carry acceleration
            assert previous.acceleration_given and target.acceleration_given
            assert 0.0 < target.jerk_duration_s <= JERK_HOLD_S
            assert np.linalg.norm(target.jerk_m_s3) <= JERK_ESTIMATE_MAX_M_S3
        if target.kind == TargetKind.HOLD:
            assert np.all(target.setpoint[SETPOINT_MOTION] == 0.0)
    p, v, a = (
        target.setpoint[SETPOINT_POSITION],
        target.setpoint[SETPOINT_VELOCITY],
        target.setpoint[SETPOINT_ACCELERATION],
    )
    if not target.acceleration_given:
        assert np.all(a == 0.0) and np.all(target.jerk_m_s3 == 0.0)
    for probe in probes:
        if abs(probe - target.timeout_s) < 1e-9:
            continue  # on the timeout itself, (t + probe) − t rounds to either side of it: both answers are right
        sample = target.sample(target.time_s + probe)
        assert np.all(np.isfinite(sample))
        dt = min(probe, target.timeout_s)
        bound_p, bound_v, bound_a = _jerk_bounds(dt, target.jerk_duration_s)
        assert np.all(np.abs(sample[SETPOINT_POSITION] - (p + v * dt + 0.5 * a * dt * dt)) <= bound_p + 1e-9)
        if probe > target.timeout_s:  # timed out: stopped where it got to
            assert np.all(sample[SETPOINT_MOTION] == 0.0)
        else:
            assert np.all(np.abs(sample[SETPOINT_VELOCITY] - (v + a * dt)) <= bound_v + 1e-9)
            assert np.all(np.abs(sample[SETPOINT_ACCELERATION] - a) <= bound_a + 1e-9)
