"""The navigation health record against hand-set covariances, innovations and fixes: each flag of EKF_STATUS_REPORT
and each sensor bit of SYS_STATUS follows it (docs/estimation.md, "Health")."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from autopilot.estimator import E_SIZE, ERROR, FUSE_GPS_POSITION, FUSE_KINDS, FUSE_MAG
from autopilot.navigation_health import GATES, HEALTH_FLAGS, TRUTH, navigation_health
from sitl.mavlink.telemetry import _sensor_health, ekf_flags, health_flags_from_wire

ROOT = Path(__file__).resolve().parents[2]
ABSOLUTE = M.EKF_POS_HORIZ_ABS | M.EKF_PRED_POS_HORIZ_ABS
HEALTHY_BITS = M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_AHRS


def _covariance(
    position_m: float = 0.3, vertical_m: float = 0.3, velocity_m_s: float = 0.1, attitude_rad: float = 0.01
):
    sigma = np.full(E_SIZE, 1e-3)
    sigma[ERROR.position.slice] = (position_m, position_m, vertical_m)
    sigma[ERROR.velocity.slice] = velocity_m_s
    sigma[ERROR.attitude.slice] = attitude_rad
    return np.diag(sigma**2)


def _health(cov=None, nis=None, fusions: int = 100, age_s: float = 0.1, finite: bool = True):
    return navigation_health(
        _covariance() if cov is None else cov, np.ones(FUSE_KINDS) if nis is None else nis, fusions, age_s, finite
    )


def test_a_healthy_filter_reports_everything_valid() -> None:
    health = _health()
    assert health.aligned and health.gps_fix and health.on_filter
    assert health.sigma_horizontal_m == pytest.approx(0.3) and health.horizontal_ratio == pytest.approx(0.3)
    assert health.attitude_ratio == pytest.approx(0.1) and health.variance_ratio == pytest.approx(0.3)
    assert health.position_test_ratio == pytest.approx(1.0 / GATES.innovation_gate_sigma[FUSE_GPS_POSITION])
    flags = ekf_flags(health)
    for bit in (M.EKF_ATTITUDE, M.EKF_VELOCITY_HORIZ, M.EKF_VELOCITY_VERT, M.EKF_POS_HORIZ_REL, M.EKF_POS_VERT_ABS):
        assert flags & bit
    assert flags & ABSOLUTE == ABSOLUTE and not flags & M.EKF_CONST_POS_MODE
    assert _sensor_health(health) & HEALTHY_BITS == HEALTHY_BITS
    assert ekf_flags(TRUTH) & ABSOLUTE == ABSOLUTE and _sensor_health(TRUTH) & HEALTHY_BITS == HEALTHY_BITS


def test_a_lost_fix_drops_the_absolute_position_and_the_gps_bit() -> None:
    health = _health(age_s=GATES.gps_timeout_s + 0.01)
    assert not health.gps_fix and health.aligned  # the estimate is still inside its gates, for now
    flags = ekf_flags(health)
    assert not flags & ABSOLUTE and not flags & M.EKF_VELOCITY_HORIZ
    assert flags & M.EKF_POS_HORIZ_REL and flags & M.EKF_CONST_POS_MODE and flags & M.EKF_ATTITUDE
    bits = _sensor_health(health)
    assert not bits & M.MAV_SYS_STATUS_SENSOR_GPS and bits & M.MAV_SYS_STATUS_AHRS
    assert not _health(age_s=math.inf).gps_fix  # none yet
    # a 1 Hz receiver is not lost between its fixes: 2.5 of its intervals
    slow = navigation_health(_covariance(), np.ones(FUSE_KINDS), 100, 1.2, True, gps_interval_s=1.0)
    assert (
        slow.gps_fix and not navigation_health(_covariance(), np.ones(FUSE_KINDS), 100, 2.6, True, GATES, 1.0).gps_fix
    )


def test_a_glitch_clears_the_gps_bit_but_keeps_the_fix() -> None:
    nis = np.ones(FUSE_KINDS)
    nis[FUSE_GPS_POSITION] = (1.2 * GATES.innovation_gate_sigma[FUSE_GPS_POSITION]) ** 2  # refused by the gate
    health = _health(nis=nis)
    assert health.position_test_ratio == pytest.approx(1.2) and health.gps_fix
    assert not _sensor_health(health) & M.MAV_SYS_STATUS_SENSOR_GPS
    assert ekf_flags(health) & ABSOLUTE == ABSOLUTE


def test_a_heading_refused_by_its_gate_clears_the_magnetometer_bit() -> None:
    nis = np.ones(FUSE_KINDS)
    nis[FUSE_MAG] = 30.0
    bits = _sensor_health(_health(nis=nis))
    assert not bits & M.MAV_SYS_STATUS_SENSOR_3D_MAG and bits & M.MAV_SYS_STATUS_SENSOR_GPS


@pytest.mark.parametrize(
    ("cov", "cleared"),
    [
        (_covariance(position_m=2.0), M.EKF_POS_HORIZ_REL | ABSOLUTE),
        (_covariance(vertical_m=1.5), M.EKF_POS_VERT_ABS | ABSOLUTE),
        (_covariance(velocity_m_s=1.5), M.EKF_VELOCITY_HORIZ | M.EKF_VELOCITY_VERT),
        (_covariance(attitude_rad=0.2), M.EKF_ATTITUDE | M.EKF_VELOCITY_HORIZ | ABSOLUTE),
    ],
)
def test_a_sigma_beyond_its_gate_drops_its_flags(cov: np.ndarray, cleared: int) -> None:
    health = _health(cov=cov)
    assert ekf_flags(health) & cleared == 0
    assert health.variance_ratio > 1.0 or health.velocity_ratio > 1.0
    if health.attitude_ratio > 1.0:
        assert not _sensor_health(health) & M.MAV_SYS_STATUS_AHRS


def test_not_aligned_before_enough_gps_and_nothing_valid_when_not_finite() -> None:
    assert not _health(fusions=GATES.aligned_gps_fusions - 1).aligned
    assert _health(fusions=GATES.aligned_gps_fusions).aligned
    broken = _health(finite=False)
    assert ekf_flags(broken) == 0 and not broken.aligned
    assert ekf_flags(_health(cov=_covariance() * math.nan)) == 0
    gated = navigation_health(_covariance(), np.ones(FUSE_KINDS), 100, 0.1, True, replace(GATES, attitude_rad=0.005))
    assert not gated.aligned and gated.attitude_ratio == pytest.approx(2.0)


def test_no_covariance_is_read_by_number_outside_the_estimator() -> None:
    """The filter names its error states (``ERROR``): nobody else indexes its covariance by number."""
    subscript = re.compile(r"\b(?:cov|covariance)\[([^\]]*)\]")
    numeric = re.compile(r"^-?\d*(?::-?\d*)*$")  # 3, 0:3, 6:9, :3 (a bare ":" or a name is fine)

    def by_number(line: str) -> bool:
        return any(
            numeric.match(part.strip()) and any(c.isdigit() for c in part)
            for index in subscript.findall(line)
            for part in index.split(",")
        )

    offenders = [
        f"{path.relative_to(ROOT)}:{number}"
        for top in ("autopilot", "sitl", "gcs_scripts", "tests")
        for path in sorted((ROOT / top).rglob("*.py"))
        if path.name not in ("estimator.py", Path(__file__).name)  # the filter itself; this test's own examples
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if by_number(line)
    ]
    assert by_number("covariance[:, 0, 0]") and by_number("cov[6:9, 6:9]") and not by_number("cov[E_POSITION + 2]")
    assert offenders == []


def test_a_ground_station_reads_back_the_flags_the_record_holds() -> None:
    """EKF_STATUS_REPORT's flags and SYS_STATUS's health bits decoded (what gcs-rerun's navigation tab shows) are the
    health record's flags, for each way the record can be unhealthy."""
    cases = [
        _health(),
        _health(age_s=5.0),
        _health(cov=_covariance(position_m=2.0)),
        _health(cov=_covariance(vertical_m=2.0)),
        _health(cov=_covariance(attitude_rad=0.5)),
        _health(cov=_covariance(velocity_m_s=3.0)),
        _health(nis=np.full(FUSE_KINDS, 100.0)),
        _health(finite=False),
        _health(fusions=3),
        TRUTH,
    ]
    assert len({case.flags() for case in cases}) >= 8  # the cases differ
    for case in cases:
        assert health_flags_from_wire(ekf_flags(case), _sensor_health(case)) == case.flags(), case
        assert len(case.flags()) == len(HEALTH_FLAGS)
