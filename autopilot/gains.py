"""Gain design with python-control: pole placement on each channel's chain of integrators.

The designed gains are data (:class:`ControlGains`, a NamedTuple that compiled code takes as an argument); nothing in
the control law is a hand-typed gain.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from autopilot.layout import Layout

#: Gains of a triple-integrator channel (attitude, altitude): k₀ on the error e, k₁ on ė, k₂ on ë.
OUTPUT_GAIN = Layout("output channel gains", error=1, rate=1, acceleration=1)
GAIN_K0, GAIN_K1, GAIN_K2 = OUTPUT_GAIN.error.start, OUTPUT_GAIN.rate.start, OUTPUT_GAIN.acceleration.start
#: Gains of the horizontal position loop: k_i on ∫e (0 for a PD loop), k_p on e, k_d on ė.
POSITION_GAIN = Layout("position gains", integral=1, proportional=1, derivative=1)
GAIN_I, GAIN_P, GAIN_D = POSITION_GAIN.integral.start, POSITION_GAIN.proportional.start, POSITION_GAIN.derivative.start


class ControlSpec(NamedTuple):
    """Closed-loop specifications of the autopilot; :func:`design_gains` turns them into gains.

    Poles are closed-loop pole locations [rad/s] (real parts negative). The attitude and altitude channels are triple
    integrators (relative degree 3, jerk-level virtual input): three poles, or four with an integral of the output
    error (disturbance rejection, docs/control.md); the horizontal position loop is a double integrator closed
    through the attitude (PD: two poles; PID: three).
    """

    attitude_poles_rad_s: tuple[float, ...] = (-10.0, -12.0, -14.0)
    altitude_poles_rad_s: tuple[float, ...] = (-6.0, -8.0, -10.0)
    position_poles_rad_s: tuple[float, ...] = (-1.5, -2.0)
    #: Bandwidth of the third-order filter (ω³/(s+ω)³) that smooths the desired roll and pitch and yields their
    #: first three derivatives for the jerk-level law.
    command_filter_bandwidth_rad_s: float = 40.0
    #: Largest desired roll or pitch of the body [rad].
    max_tilt_rad: float = 0.6
    #: Largest desired horizontal acceleration [m/s²] (norm).
    max_horizontal_accel_m_s2: float = 6.0
    #: Largest commanded rotor angular acceleration |Uᵢ| [rad/s²] (motor torque limit).
    max_rotor_accel_rad_s2: float = 20000.0
    #: Normalised |det A| (determinant over the product of row norms) below which the law damps its inverse.
    singular_threshold: float = 0.02
    #: Damping λ of the damped least-squares inverse at an exactly singular A (row-normalised units).
    singular_damping: float = 0.05
    #: The largest constant angular acceleration [rad/s²] and vertical acceleration [m/s²] the output integrals may
    #: cancel (their anti-windup bound; used only with four poles).
    max_integral_angular_accel_rad_s2: float = 50.0
    max_integral_vertical_accel_m_s2: float = 2.0
    #: The output integrals integrate the error clipped to these [rad, m]: a large transient (a fall, a recovery)
    #: feeds them at a bounded rate instead of winding them up, while a small steady error is integrated as it is.
    integral_error_band_rad: float = 0.1
    integral_error_band_m: float = 0.05
    #: With disturbance rejection the horizontal position integral clips its error likewise [m] (a lag behind a
    #: fast-moving setpoint would otherwise wind it up and overshoot the speed limit; the PID loop alone keeps the
    #: raw error, as flown in docs/reproduction.md's PID columns).
    integral_error_band_position_m: float = 0.25


SEED_CONTROL = ControlSpec()
#: The PID position loop's poles: the PD's two and a slower one for the integral.
PID_POSITION_POLES_RAD_S = (-1.0, -1.5, -2.0)
#: The horizontal position loop: ``pd`` (the default, as the seed's experiments) or ``pid`` (our option: an integral
#: that removes the steady offset a constant force leaves, e.g. wind drag or a centre-of-gravity offset).
POSITION_LOOPS: dict[str, ControlSpec] = {
    "pd": SEED_CONTROL,
    "pid": SEED_CONTROL._replace(position_poles_rad_s=PID_POSITION_POLES_RAD_S),
}
#: The integral poles added to the attitude and altitude chains with disturbance rejection on [rad/s]: below the
#: chains' own poles (−10…−14, −6…−10) and above the position loop's (−1…−2), docs/control.md.
ATTITUDE_INTEGRAL_POLE_RAD_S = -4.0
ALTITUDE_INTEGRAL_POLE_RAD_S = -3.0
#: ``--disturbance-rejection`` values: off (the seed's law, bit for bit) or on.
DISTURBANCE_REJECTION = ("off", "on")


def with_disturbance_rejection(spec: ControlSpec) -> ControlSpec:
    """``spec`` with an integral on every output channel (a fourth pole on the attitude and altitude chains) and on the
    horizontal position (the PID loop's third pole), unless it already has them."""
    attitude = spec.attitude_poles_rad_s
    altitude = spec.altitude_poles_rad_s
    position = spec.position_poles_rad_s
    return spec._replace(
        attitude_poles_rad_s=attitude if len(attitude) == 4 else (*attitude, ATTITUDE_INTEGRAL_POLE_RAD_S),
        altitude_poles_rad_s=altitude if len(altitude) == 4 else (*altitude, ALTITUDE_INTEGRAL_POLE_RAD_S),
        position_poles_rad_s=position if len(position) == 3 else PID_POSITION_POLES_RAD_S,
    )


def control_spec(position_loop: str = "pd", disturbance_rejection: str | bool = "off") -> ControlSpec:
    """The spec of a named position loop (:data:`POSITION_LOOPS`) with disturbance rejection ``off`` or ``on``
    (:data:`DISTURBANCE_REJECTION`, or a bool); unknown names raise ``ValueError``."""
    if position_loop not in POSITION_LOOPS:
        raise ValueError(f"unknown position loop {position_loop!r}; known: {', '.join(POSITION_LOOPS)}")
    rejection = rejection_enabled(disturbance_rejection)
    spec = POSITION_LOOPS[position_loop]
    return with_disturbance_rejection(spec) if rejection else spec


def rejection_enabled(value: str | bool) -> bool:
    """``"on"``/``"off"`` (or a bool) as a bool; anything else raises ``ValueError`` naming the known values."""
    if isinstance(value, bool):
        return value
    if value not in DISTURBANCE_REJECTION:
        raise ValueError(f"unknown disturbance rejection {value!r}; known: {', '.join(DISTURBANCE_REJECTION)}")
    return value == "on"


class ControlGains(NamedTuple):
    """Feedback gains per channel, lowest derivative first.

    ``attitude``: (k₀, k₁, k₂) of v = y⃛_d + k₂ ë + k₁ ė + k₀ e + k_I ∫e for φ, θ, ψ; ``altitude``: the same for Z
    (``OUTPUT_GAIN``); ``output_integral``: k_I per channel (columns of ``CHANNEL``; zeros without disturbance
    rejection, ``output_integral_on`` False), ``output_integral_limit``: the bound on each |∫e| [rad·s, m·s], and
    ``output_integral_band``: the error is clipped to ± this before it is integrated [rad, m];
    ``position``: (k_i, k_p, k_d) of the horizontal acceleration command (``POSITION_GAIN``; k_i = 0 for the PD loop,
    ``position_integral`` False); plus the limits and guard settings of the :class:`ControlSpec` they came from.
    """

    attitude: np.ndarray
    altitude: np.ndarray
    output_integral: np.ndarray
    output_integral_limit: np.ndarray
    output_integral_band: np.ndarray
    output_integral_on: bool
    position_integral_band_m: float
    position: np.ndarray
    position_integral: bool
    command_filter_bandwidth_rad_s: float
    max_tilt_rad: float
    max_horizontal_accel_m_s2: float
    max_rotor_accel_rad_s2: float
    singular_threshold: float
    singular_damping: float


def chain_of_integrators(order: int) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of ``order`` integrators in series, state (y, ẏ, …), input the highest derivative."""
    a = np.diag(np.ones(order - 1), k=1)
    b = np.zeros((order, 1))
    b[-1, 0] = 1.0
    return a, b


def place_chain(poles: Sequence[float]) -> np.ndarray:
    """Gains k (lowest derivative first) with u = −k·x placing the chain's closed-loop poles at ``poles``."""
    roots = np.asarray(poles, dtype=complex)
    if roots.ndim != 1 or roots.size < 1:
        raise ValueError(f"poles must be a non-empty sequence, got {roots!r}")
    if np.any(roots.real >= 0.0):
        raise ValueError(f"closed-loop poles must have negative real parts, got {roots.tolist()}")
    a, b = chain_of_integrators(roots.size)
    if roots.size == 1:
        return np.array([-roots[0].real])
    import control  # here, not at the top: it takes ~1 s to import, and the specs and limits above do not need it

    return np.asarray(control.acker(a, b, roots), dtype=np.float64).reshape(-1)


def _position_gains(chain: np.ndarray) -> np.ndarray:
    """(k_i, k_p, k_d) from the placed chain's gains: 3 (PID) as they are, 2 (PD) with k_i = 0."""
    out = np.zeros(POSITION_GAIN.size)
    out[POSITION_GAIN.size - chain.size :] = chain
    return out


def _output_chain(poles: Sequence[float]) -> tuple[np.ndarray, float]:
    """(k₀, k₁, k₂) and k_I of a triple-integrator channel: 3 poles place the chain (k_I = 0), 4 place the chain
    augmented with ∫e (state ∫e, e, ė, ë)."""
    chain = place_chain(poles)
    if chain.size == 3:
        return chain, 0.0
    return chain[1:], float(chain[0])


def design_gains(spec: ControlSpec) -> ControlGains:
    """Gains meeting ``spec``: pole placement (python-control's Ackermann formula) on each chain of integrators."""
    if len(spec.attitude_poles_rad_s) not in (3, 4) or len(spec.altitude_poles_rad_s) not in (3, 4):
        raise ValueError(
            "attitude and altitude channels are triple integrators: give 3 poles each (4 with the output integral)"
        )
    if len(spec.attitude_poles_rad_s) != len(spec.altitude_poles_rad_s):
        raise ValueError("give the attitude and altitude chains the same number of poles (both with or without ∫e)")
    if len(spec.position_poles_rad_s) not in (2, 3):
        raise ValueError("the position loop takes 2 poles (PD) or 3 poles (PID)")
    for name in (
        "command_filter_bandwidth_rad_s",
        "max_tilt_rad",
        "max_horizontal_accel_m_s2",
        "max_rotor_accel_rad_s2",
        "singular_threshold",
        "singular_damping",
        "max_integral_angular_accel_rad_s2",
        "max_integral_vertical_accel_m_s2",
        "integral_error_band_rad",
        "integral_error_band_m",
        "integral_error_band_position_m",
    ):
        value = getattr(spec, name)
        if not (np.isfinite(value) and value > 0.0):
            raise ValueError(f"control spec {name} must be finite and > 0, got {value!r}")
    attitude, attitude_ki = _output_chain(spec.attitude_poles_rad_s)
    altitude, altitude_ki = _output_chain(spec.altitude_poles_rad_s)
    integral = np.array([attitude_ki, attitude_ki, attitude_ki, altitude_ki])
    # At rest under a constant disturbance d (in ÿ), the integral settles where k_I ∫e = k₂ d: bound ∫e there.
    limit = np.zeros(4)
    if attitude_ki > 0.0:
        limit[:3] = attitude[GAIN_K2] * spec.max_integral_angular_accel_rad_s2 / attitude_ki
        limit[3] = altitude[GAIN_K2] * spec.max_integral_vertical_accel_m_s2 / altitude_ki
    return ControlGains(
        attitude=attitude,
        altitude=altitude,
        output_integral=integral,
        output_integral_limit=limit,
        output_integral_band=np.array([spec.integral_error_band_rad] * 3 + [spec.integral_error_band_m]),
        output_integral_on=attitude_ki > 0.0,
        # inf: the PID loop without disturbance rejection integrates the raw error, as it always has
        position_integral_band_m=float(spec.integral_error_band_position_m) if attitude_ki > 0.0 else math.inf,
        position=_position_gains(place_chain(spec.position_poles_rad_s)),
        position_integral=len(spec.position_poles_rad_s) == 3,
        command_filter_bandwidth_rad_s=float(spec.command_filter_bandwidth_rad_s),
        max_tilt_rad=float(spec.max_tilt_rad),
        max_horizontal_accel_m_s2=float(spec.max_horizontal_accel_m_s2),
        max_rotor_accel_rad_s2=float(spec.max_rotor_accel_rad_s2),
        singular_threshold=float(spec.singular_threshold),
        singular_damping=float(spec.singular_damping),
    )
