"""What every controller writes and counts, whichever flies (:mod:`autopilot.controllers`): the output layout
(``OUT_*``: U, the desired attitude, det, guard flags, the integrators) and the guard counters (``COUNT_*``)."""

from __future__ import annotations

import numpy as np

from autopilot.feedback_linearization import GUARD_CLIPPED, GUARD_DAMPED, GUARD_NON_FINITE
from autopilot.kernel import inner_stage
from autopilot.layout import Layout

# Counters (AutopilotMemory.counters, int64).
COUNTERS = Layout(
    "autopilot counters",
    singular=1,  # ticks on which the damped inverse was used
    clipped=1,  # ticks on which some |Uᵢ| was clipped
    non_finite=1,  # ticks on which the law produced a non-finite U (replaced by 0)
    refused_setpoint=1,  # non-finite setpoints refused
    tilt_limited=1,  # ticks on which the desired roll or pitch hit max_tilt_rad
)
COUNT_SINGULAR, COUNT_CLIPPED, COUNT_NON_FINITE = (
    COUNTERS.singular.start,
    COUNTERS.clipped.start,
    COUNTERS.non_finite.start,
)
COUNT_REFUSED_SETPOINT, COUNT_TILT_LIMITED = COUNTERS.refused_setpoint.start, COUNTERS.tilt_limited.start

# Output layout (flat, AUTOPILOT_OUTPUT_SIZE).
OUTPUT = Layout(
    "autopilot output",
    rotor_accel=4,  # U [rad/s²]
    desired_rpy=3,  # φ_d, θ_d, ψ_d [rad]
    det=1,  # signed det of the row-scaled decoupling matrix (1 at the nominal hover, 0 singular)
    flags=1,  # guard flags of this tick
    integral=4,  # the integrators after this tick: FL ∫e of φ, θ, ψ, Z; cascade ∫ rate error p, q, r, ∫ climb error
)
OUT_ROTOR_ACCEL, OUT_DESIRED_RPY = OUTPUT.rotor_accel.slice, OUTPUT.desired_rpy.slice
OUT_U1 = OUTPUT.rotor_accel.start  # U₁; U₂..U₄ follow
OUT_DESIRED_ROLL, OUT_DESIRED_PITCH, OUT_DESIRED_YAW = (OUTPUT.desired_rpy.at(i) for i in range(3))
OUT_DET, OUT_FLAGS = OUTPUT.det.start, OUTPUT.flags.start
OUT_INTEGRAL, OUT_INTEGRAL_START = OUTPUT.integral.slice, OUTPUT.integral.start
AUTOPILOT_OUTPUT_SIZE = OUTPUT.size


@inner_stage
def count_guards(counters: np.ndarray, flags: int) -> None:
    """Stage 4b: the guard events of the law into the counters."""
    if flags & GUARD_DAMPED:
        counters[COUNT_SINGULAR] += 1
    if flags & GUARD_CLIPPED:
        counters[COUNT_CLIPPED] += 1
    if flags & GUARD_NON_FINITE:
        counters[COUNT_NON_FINITE] += 1
