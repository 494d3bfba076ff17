"""The vehicle process's services, each alone: the pacer (pure arithmetic on instants), the telemetry scheduler, the
storage (flight logs and the signing key on a real directory), and the ground side's sampler fed real messages."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_scripts.sampler import TelemetrySampler
from sitl.mavlink.conventions import ACTUATOR, ACTUATOR_COUNT, NAMED_DET, NAMED_GAIT_PHASE
from sitl.mavlink.logs import LOG_DATA_BYTES
from sitl.mavlink.pacing import LAG_WARNING_INTERVAL_S, Pacer, catch_up_limit_s
from sitl.mavlink.scheduler import TelemetryScheduler
from sitl.mavlink.storage import VehicleStorage
from tests.examples import examples
from tests.sitl.fake_link import FakeLink

M = mavlink2
STEP_S = 0.001


# --- the pacer -----------------------------------------------------------------------------------------------------


def test_the_pacer_runs_what_the_clock_asks_for_in_batches_ending_on_telemetry() -> None:
    pacer = Pacer(10.0, STEP_S)
    pacer.start(100.0, 0.0)
    plan = pacer.plan(100.0105, 0.0, next_telemetry_s=0.5)  # 10.5 ms of wall at 10x: 105 ticks due
    assert plan.due == 105 and plan.ticks == min(105, pacer.max_batch_ticks)
    telemetry_soon = pacer.plan(100.0105, 0.0, next_telemetry_s=0.007)
    assert telemetry_soon.ticks == 7  # ends on the telemetry instant
    early = pacer.plan(100.0000001, 0.0, next_telemetry_s=0.5)
    assert early.ticks == 0 and 0.0 < pacer.wait_s(early, 0.0) <= 0.01  # nothing due yet: wait for the wanted ticks


def test_a_vehicle_far_behind_re_anchors_and_warns_once_per_interval() -> None:
    pacer = Pacer(20.0, STEP_S)
    pacer.start(0.0, 0.0)
    limit = catch_up_limit_s(20.0)
    plan = pacer.plan(1.0, 0.0, math.inf)  # 20 s due, nothing flown
    assert pacer.lagging(1.0, plan, 0.02) == pytest.approx(20.0 - 0.02)
    assert pacer.plan(1.0, 0.02, math.inf).due == 0  # re-anchored: it does not try to catch up
    behind_again = pacer.plan(2.0, 0.02, math.inf)
    assert behind_again.target_sim_s - 0.02 > limit and pacer.lagging(2.0, behind_again, 0.02) is None  # quiet
    later = pacer.plan(2.0 + LAG_WARNING_INTERVAL_S + 1.0, 0.02, math.inf)
    assert pacer.lagging(2.0 + LAG_WARNING_INTERVAL_S + 1.0, later, 0.02) is not None
    within = pacer.plan(3.0 + LAG_WARNING_INTERVAL_S, 0.02 + 19.5, math.inf)
    assert pacer.lagging(3.0 + LAG_WARNING_INTERVAL_S, within, 0.02 + 19.5) is None  # within the limit: catches up


@settings(max_examples=examples(200), deadline=None)
@given(
    speedup=st.sampled_from([0.5, 1.0, 5.0, 20.0, 100.0]),
    gaps=st.lists(st.floats(min_value=0.0, max_value=0.05), min_size=1, max_size=60),
    telemetry_period=st.sampled_from([0.001, 0.01, 0.1, math.inf]),
)
def test_the_pacer_never_runs_ahead_of_its_clock(speedup: float, gaps: list[float], telemetry_period: float) -> None:
    """Whatever the loop's wall instants: sim time never passes speedup × wall since the anchor, and a batch never
    passes the next telemetry instant."""
    pacer = Pacer(speedup, STEP_S)
    pacer.start(0.0, 0.0)
    now, sim = 0.0, 0.0
    for gap in gaps:
        now += gap
        next_telemetry = (math.floor(sim / telemetry_period + 1e-9) + 1) * telemetry_period
        plan = pacer.plan(now, sim, next_telemetry)
        sim += plan.ticks * STEP_S
        assert sim <= plan.target_sim_s + 1e-9
        assert plan.ticks <= 1 or sim <= next_telemetry + 1e-9
        pacer.lagging(now, plan, sim)
        assert 0.0 <= pacer.wait_s(plan, sim) <= 0.01
    if now > pacer.wall_start:
        assert pacer.achieved_speedup(now, sim) <= speedup + 1e-9


# --- the telemetry scheduler ---------------------------------------------------------------------------------------


def test_streams_fall_on_the_grid_of_their_interval_per_peer() -> None:
    link = FakeLink()
    one, two = link.peer(255, 1), link.peer(254, 2)
    scheduler = TelemetryScheduler()
    scheduler.set_interval(one, M.MAVLINK_MSG_ID_ATTITUDE, 0.1, 0.033)
    scheduler.set_interval(two, M.MAVLINK_MSG_ID_ATTITUDE, 0.1, 0.05)
    scheduler.set_interval(two, M.MAVLINK_MSG_ID_HEARTBEAT, 0.0, 0.05)  # off
    assert scheduler.due(0.05, [one, two]) == {M.MAVLINK_MSG_ID_ATTITUDE: [one, two]}  # both due at once
    assert scheduler.next_due_s == pytest.approx(0.1)  # on the grid, whenever they were asked for
    assert scheduler.due(0.09, [one, two]) == {}
    assert scheduler.due(0.1, [one, two]) == {M.MAVLINK_MSG_ID_ATTITUDE: [one, two]}
    assert scheduler.due(1.0, []) == {} and scheduler.next_due_s == math.inf  # nothing streams


# --- storage: flight logs and the signing key ----------------------------------------------------------------------


def test_a_log_per_arming_downloaded_in_batches(tmp_path: Path) -> None:
    storage = VehicleStorage(tmp_path / "logs", tmp_path / "vehicle.parm")
    peer = FakeLink().peer()
    assert storage.update(armed=True) == [] and storage.logs.writing
    storage.logs.write(bytes(range(200)))
    assert storage.update(armed=False) == [] and not storage.logs.writing
    (entry,) = storage.entries()
    assert entry.log_id == 1 and entry.size == 200
    assert not storage.request_data(peer, 7, 0, 90)  # no log 7
    assert storage.request_data(peer, 1, 0, 0xFFFFFFFF)
    sent = storage.update(armed=False)
    assert [m.get_type() for m, _ in sent] == ["LOG_DATA"] * 3 and all(to is peer for _, to in sent)
    data = b"".join(bytes(m.data[: m.count]) for m, _ in sent)
    assert data == bytes(range(200)) and all(len(m.data) == LOG_DATA_BYTES for m, _ in sent)
    storage.end_download()
    assert storage.download_peer is None and storage.update(armed=False) == []
    assert storage.erase() and storage.entries() == []


def test_the_signing_key_is_kept_beside_the_parameters_and_forgotten(tmp_path: Path) -> None:
    storage = VehicleStorage(None, tmp_path / "vehicle.parm")
    assert storage.save_signing_key(bytes(range(32))) is None
    assert (tmp_path / "vehicle.parm.signing").read_text().strip() == bytes(range(32)).hex()
    assert storage.save_signing_key(None) is None and not (tmp_path / "vehicle.parm.signing").exists()
    nowhere = VehicleStorage(None, None)
    assert nowhere.save_signing_key(b"k" * 32) is None and not nowhere.erase() and nowhere.update(True) == []
    (tmp_path / "ro").mkdir()
    blocked = VehicleStorage(None, tmp_path / "ro" / "missing" / "vehicle.parm")
    assert blocked.save_signing_key(b"k" * 32)  # the directory is not there: the reason, not an exception


# --- the ground side's sampler -------------------------------------------------------------------------------------


def _wire(message: mavlink2.MAVLink_message) -> mavlink2.MAVLink_message:
    return M.MAVLink(None).parse_buffer(message.pack(M.MAVLink(None, srcSystem=1, srcComponent=1)))[0]


def test_the_sampler_holds_each_stream_and_converts_a_batch_to_seed_frames() -> None:
    sampler = TelemetrySampler(time_origin_ms=1000)
    actuator = [0.0] * ACTUATOR_COUNT
    actuator[ACTUATOR.rotor_speed.slice] = [-400.0, 401.0, -402.0, 403.0]
    actuator[ACTUATOR.tilt.slice] = [0.1, -0.2, 0.3, -0.4]
    for message in (
        M.MAVLink_attitude_message(1000, 0.1, -0.2, 0.3, 0, 0, 0),
        M.MAVLink_actuator_output_status_message(0, 0xFF, actuator),
        M.MAVLink_named_value_float_message(1000, NAMED_DET.encode(), 0.8),
        M.MAVLink_named_value_float_message(1000, NAMED_GAIT_PHASE.encode(), 0.25),
        M.MAVLink_position_target_local_ned_message(1000, 1, 0, 1.0, 2.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0),
        M.MAVLink_heartbeat_message(2, 3, 0, 4, 0, 3),
    ):
        assert not sampler.add(_wire(message))
    assert sampler.add(_wire(M.MAVLink_local_position_ned_message(1500, 1.5, 2.5, -3.5, 0, 0, 0)))
    samples = sampler.take()
    assert samples.time_s.tolist() == [0.5]
    np.testing.assert_allclose(samples.position_m, [[1.5, -2.5, 3.5]])  # NED → seed (Z up)
    np.testing.assert_allclose(samples.reference_m, [[1.0, -2.0, 3.0]])
    np.testing.assert_allclose(samples.attitude_rpy_rad, [[0.1, 0.2, -0.3]], atol=1e-7)  # roll kept, pitch, yaw flip
    np.testing.assert_allclose(samples.rotor_speed_rad_s, [[-400.0, 401.0, -402.0, 403.0]])
    np.testing.assert_allclose(samples.tilt_rad, [[0.1, -0.2, 0.3, -0.4]], rtol=1e-6)
    assert samples.decoupling_det.tolist() == pytest.approx([0.8]) and samples.gait_phase.tolist() == [0.25]
    assert samples.mode.tolist() == [4.0] and sampler.take() is None  # taken: cleared
    assert sampler.take_estimation() is None  # no SIM_STATE and HOME_POSITION yet: no navigation rows


def test_a_new_speedup_anchors_the_clock_again_without_a_jump() -> None:
    """SIM_SPEEDUP set while running: from then on sim time runs at the new rate from where it is (no backlog of the
    old rate, no jump), and the batches follow the new rate."""
    pacer = Pacer(1.0, STEP_S)
    pacer.start(100.0, 0.0)
    pacer.set_speedup(50.0, 101.0, 1.0)
    assert pacer.plan(101.0, 1.0, math.inf).ticks == 0  # nothing owed at the switch
    assert pacer.plan(101.1, 1.0, math.inf).ticks == pacer.max_batch_ticks  # 5 s of sim due: capped batches
    assert pacer.max_batch_ticks == 50 and pacer.speedup == 50.0
