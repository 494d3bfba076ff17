"""The navigation filter's health, computed once from its named states: what every check and message reads.

One record (:class:`NavigationHealth`) per batch of the vehicle process, from the filter's covariance (named by
``autopilot.estimator.ERROR``), its last innovation tests and the GPS fix's age. The pre-arm check ("EKF not
aligned"), the EKF failsafe, EKF_STATUS_REPORT, SYS_STATUS's sensor health bits, GPS_RAW_INT's fix and the Rerun
navigation tab all read it, so that they cannot disagree (docs/estimation.md, "Health").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.estimator import (
    ERROR,
    FUSE_BARO,
    FUSE_GPS_POSITION,
    FUSE_GPS_VELOCITY,
    FUSE_MAG,
    INNOVATION_GATES_SIGMA,
)


@dataclass(frozen=True)
class HealthGates:
    """Where the filter counts as healthy: 1σ bounds of horizontal and vertical position [m], horizontal velocity
    [m/s] and attitude [rad] (ratio 1 at the bound, as ArduPilot's test ratios), the GPS fusions an aligned filter has
    taken, the age beyond which a GPS fix is lost [s] (at least ``gps_missed_fixes`` of the receiver's intervals, so
    that a slow receiver is not lost between its fixes) and the innovation gates [σ] of the test ratios (per kind of
    correction, ``FUSE_*`` order: the filter's own)."""

    position_horizontal_m: float = 1.0
    position_vertical_m: float = 1.0
    velocity_m_s: float = 1.0
    attitude_rad: float = 0.1
    aligned_gps_fusions: int = 30
    gps_timeout_s: float = 0.5
    gps_missed_fixes: float = 2.5
    innovation_gate_sigma: tuple[float, float, float, float] = INNOVATION_GATES_SIGMA


GATES = HealthGates()

#: The flags every reader shows, in this order (:meth:`NavigationHealth.flags`): EKF_STATUS_REPORT's attitude,
#: horizontal velocity, absolute horizontal and vertical position and constant-position mode, SYS_STATUS's GPS,
#: magnetometer and AHRS health.
HEALTH_FLAGS = (
    "attitude",
    "velocity_horizontal",
    "position_horizontal_absolute",
    "position_vertical_absolute",
    "constant_position_mode",
    "gps",
    "magnetometer",
    "ahrs",
)


@dataclass(frozen=True)
class NavigationHealth:
    """The filter's health at one instant (on truth: ``on_filter`` False, everything valid, sigmas 0).

    ``sigma_*``: 1σ [m, m/s, rad]; ``*_ratio``: the sigma over its gate (1 at the gate); ``aligned``: GPS positions
    fused and every sigma inside its gate; ``gps_fix``: a fix younger than the timeout, ``gps_fix_age_s`` [s] (inf:
    none yet); ``*_test_ratio``: √NIS of the last correction of each kind over the innovation gate (ArduPilot's
    EKF_STATUS_REPORT variances: 1 at the gate); ``finite``: the estimate holds no NaN or inf."""

    on_filter: bool = False
    sigma_horizontal_m: float = 0.0
    sigma_vertical_m: float = 0.0
    sigma_velocity_m_s: float = 0.0
    sigma_attitude_rad: float = 0.0
    horizontal_ratio: float = 0.0
    vertical_ratio: float = 0.0
    velocity_ratio: float = 0.0
    attitude_ratio: float = 0.0
    aligned: bool = True
    gps_fix: bool = True
    gps_fix_age_s: float = 0.0
    position_test_ratio: float = 0.0
    velocity_test_ratio: float = 0.0
    height_test_ratio: float = 0.0
    heading_test_ratio: float = 0.0
    finite: bool = True

    @property
    def variance_ratio(self) -> float:
        """The largest of the position and attitude sigma ratios: what the EKF failsafe compares with
        FS_EKF_THRESH."""
        return max(self.horizontal_ratio, self.vertical_ratio, self.attitude_ratio)

    @property
    def attitude_valid(self) -> bool:
        return self.finite and self.attitude_ratio < 1.0

    @property
    def velocity_horizontal_valid(self) -> bool:
        return self.attitude_valid and self.velocity_ratio < 1.0 and (self.gps_fix or not self.on_filter)

    @property
    def velocity_vertical_valid(self) -> bool:
        return self.attitude_valid and self.velocity_ratio < 1.0

    @property
    def position_horizontal_absolute_valid(self) -> bool:
        """No horizontal absolute position without a recent GPS fix (as ArduPilot's EKF drops it)."""
        return self.aligned and self.gps_fix and self.horizontal_ratio < 1.0

    @property
    def position_horizontal_relative_valid(self) -> bool:
        return self.aligned and self.horizontal_ratio < 1.0

    @property
    def position_vertical_absolute_valid(self) -> bool:
        return self.finite and self.vertical_ratio < 1.0

    @property
    def constant_position_mode(self) -> bool:
        """The attitude holds but the absolute position is gone with the GPS fix (ArduPilot's CONST_POS_MODE)."""
        return self.attitude_valid and not self.position_horizontal_absolute_valid and not self.gps_fix

    @property
    def gps_healthy(self) -> bool:
        return self.gps_fix and self.position_test_ratio < 1.0

    @property
    def magnetometer_healthy(self) -> bool:
        return self.heading_test_ratio < 1.0

    @property
    def ahrs_healthy(self) -> bool:
        return self.attitude_valid

    def flags(self) -> tuple[bool, ...]:
        """The flags named by :data:`HEALTH_FLAGS`, in its order."""
        return (
            self.attitude_valid,
            self.velocity_horizontal_valid,
            self.position_horizontal_absolute_valid,
            self.position_vertical_absolute_valid,
            self.constant_position_mode,
            self.gps_healthy,
            self.magnetometer_healthy,
            self.ahrs_healthy,
        )


TRUTH = NavigationHealth()


def navigation_health(
    cov: np.ndarray,
    nis: np.ndarray,
    gps_fusions: int,
    gps_fix_age_s: float,
    finite: bool,
    gates: HealthGates = GATES,
    gps_interval_s: float = 0.1,
) -> NavigationHealth:
    """The health record of a filter with error covariance ``cov`` (the estimator's ``ERROR`` layout), last NIS per
    kind of correction ``nis`` (``FUSE_*``), ``gps_fusions`` GPS positions fused, a fix delivered ``gps_fix_age_s``
    ago [s] by a receiver with fixes every ``gps_interval_s`` [s]."""
    sigma = np.sqrt(np.maximum(np.diag(cov), 0.0))
    position = sigma[ERROR.position.slice]
    velocity = sigma[ERROR.velocity.slice]
    horizontal = float(max(position[0], position[1]))
    vertical = float(position[2])
    speed = float(max(velocity[0], velocity[1]))
    attitude = float(np.max(sigma[ERROR.attitude.slice]))
    ratios = (
        horizontal / gates.position_horizontal_m,
        vertical / gates.position_vertical_m,
        speed / gates.velocity_m_s,
        attitude / gates.attitude_rad,
    )

    def test_ratio(kind: int) -> float:
        value = float(nis[kind])
        gate = gates.innovation_gate_sigma[kind]
        return math.sqrt(value) / gate if math.isfinite(value) and value >= 0.0 else math.inf

    finite = finite and all(math.isfinite(r) for r in ratios)
    return NavigationHealth(
        on_filter=True,
        sigma_horizontal_m=horizontal,
        sigma_vertical_m=vertical,
        sigma_velocity_m_s=speed,
        sigma_attitude_rad=attitude,
        horizontal_ratio=ratios[0],
        vertical_ratio=ratios[1],
        velocity_ratio=ratios[2],
        attitude_ratio=ratios[3],
        aligned=finite
        and gps_fusions >= gates.aligned_gps_fusions
        and ratios[0] < 1.0
        and ratios[1] < 1.0
        and ratios[3] < 1.0,
        gps_fix=gps_fix_age_s <= max(gates.gps_timeout_s, gates.gps_missed_fixes * gps_interval_s),
        gps_fix_age_s=gps_fix_age_s,
        position_test_ratio=test_ratio(int(FUSE_GPS_POSITION)),
        velocity_test_ratio=test_ratio(int(FUSE_GPS_VELOCITY)),
        height_test_ratio=test_ratio(int(FUSE_BARO)),
        heading_test_ratio=test_ratio(int(FUSE_MAG)),
        finite=finite,
    )
