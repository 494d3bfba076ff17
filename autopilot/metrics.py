"""The tracking metric of the seed's Section 6, defined once and used by every flight (in-process and over MAVLink).

"Supremum of the dynamic state error after sufficient time": with e(t) = ‖P(t) − P_ref(t)‖ the 3-D position error
norm [m] sampled along the flight, ``sup_error_m`` is the maximum of e over the **last half** of the flight
(t ≥ t_end / 2: the last 60 s of a 120 s flight) and ``rms_error_m`` its root mean square over the same window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The window is the last ``1 − SUP_ERROR_WINDOW_START`` of the flight.
SUP_ERROR_WINDOW_START = 0.5


@dataclass(frozen=True)
class TrackingMetrics:
    """Sup and RMS of the position error norm [m] over [window_start_s, window_end_s]."""

    sup_error_m: float
    rms_error_m: float
    window_start_s: float
    window_end_s: float


def tracking_metrics(time_s: np.ndarray, error_m: np.ndarray, end_time_s: float | None = None) -> TrackingMetrics:
    """The metric over the samples (``time_s`` [s] increasing from the start of the flight, ``error_m`` [m] the error
    norm at those times); ``end_time_s`` is the end of the flight (default: the last sample)."""
    time = np.asarray(time_s, dtype=np.float64)
    error = np.asarray(error_m, dtype=np.float64)
    if time.shape != error.shape or time.size == 0:
        raise ValueError(f"time and error must be non-empty and of one shape, got {time.shape} and {error.shape}")
    end = float(time[-1]) if end_time_s is None else float(end_time_s)
    start = time[0] + SUP_ERROR_WINDOW_START * (end - time[0])
    window = error[time >= start]
    if window.size == 0:
        raise ValueError(f"no samples in the window [{start}, {end}] s")
    return TrackingMetrics(float(np.max(window)), float(np.sqrt(np.mean(window**2))), float(start), end)
