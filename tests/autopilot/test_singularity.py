"""The closed-form determinant P (docs/model.md §5) and the singularity analysis of the gait catalog."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from scipy import ndimage

from autopilot.airframe import ROTOR_SPIN_SIGN
from autopilot.feedback_linearization import EXACT, decoupling_matrix, new_linearization_workspace, output_dynamics
from autopilot.frames import rotation_from_euler
from autopilot.gaits import catalog_names, load_gait
from autopilot.linalg import solve4
from autopilot.navigation import NAV_ROTATION, NAV_ROTOR_SPEED, NAV_SIZE, NavigationState
from autopilot.singularity import (
    analyze_gait,
    decoupling_determinant,
    det_coefficients,
    det_polynomial,
    min_scale,
)
from autopilot.vehicle_parameters import SEED

CATALOG = catalog_names()


def _numeric_det(alpha: np.ndarray, roll: float, pitch: float, yaw: float, speed: np.ndarray) -> float:
    nav = NavigationState(np.zeros(3), np.zeros(3), rotation_from_euler(roll, pitch, yaw), np.zeros(3), speed)
    return float(np.linalg.det(decoupling_matrix(EXACT, nav.to_array(), alpha, SEED)))


def test_closed_form_matches_the_numeric_determinant(rng: np.random.Generator) -> None:
    for _ in range(500):
        alpha = rng.uniform(-1.2, 1.2, size=4)
        roll, pitch = rng.uniform(-1.4, 1.4, size=2)
        yaw = rng.uniform(-math.pi, math.pi)
        speed = rng.uniform(50.0, 800.0, size=4) * ROTOR_SPIN_SIGN
        numeric = _numeric_det(alpha, roll, pitch, yaw, speed)
        closed = decoupling_determinant(alpha, roll, pitch, speed)
        assert abs(closed - numeric) <= 1e-9 * abs(numeric)


def test_yaw_does_not_matter(rng: np.random.Generator) -> None:
    alpha = rng.uniform(-1.0, 1.0, size=4)
    speed = 361.0 * ROTOR_SPIN_SIGN
    dets = [_numeric_det(alpha, 0.3, -0.2, yaw, speed) for yaw in (-2.0, 0.0, 1.0, 3.0)]
    assert np.ptp(dets) <= 1e-12 * abs(dets[0])


def test_printed_coefficients_are_reproduced() -> None:
    kappa = SEED.drag_coefficient_nm_s2 / (SEED.arm_length_m * SEED.thrust_coefficient_n_s2)
    assert round(kappa, 4) == 0.1687
    assert round(1 / kappa - 2 * kappa, 3) == 5.592
    assert round(1 - kappa**2, 4) == 0.9716
    assert round((1 - kappa**2) / (2 * kappa), 3) == 2.880


def test_untilted_gives_four_cos_phi_cos_theta(rng: np.random.Generator) -> None:
    roll = rng.uniform(-1.5, 1.5, size=100)
    pitch = rng.uniform(-1.5, 1.5, size=100)
    np.testing.assert_allclose(det_polynomial(np.zeros(4), roll, pitch), 4 * np.cos(roll) * np.cos(pitch), rtol=1e-15)
    # and as a limit: α/n → 0 (seed eq. 17–18)
    alpha = rng.uniform(-1.0, 1.0, size=4)
    np.testing.assert_allclose(det_polynomial(alpha / 1e8, roll, pitch), 4 * np.cos(roll) * np.cos(pitch), rtol=1e-6)


def test_vectorised_over_alpha_and_attitude(rng: np.random.Generator) -> None:
    alpha = rng.uniform(-1.0, 1.0, size=(7, 4))
    roll = rng.uniform(-1.0, 1.0, size=(7,))
    values = det_polynomial(alpha, roll, 0.1)
    assert values.shape == (7,)
    for k in range(7):
        assert values[k] == pytest.approx(float(det_polynomial(alpha[k], roll[k], 0.1)), rel=1e-15)
    with pytest.raises(ValueError, match="4 entries in its last axis"):
        det_polynomial(np.zeros(3), 0.0, 0.0)


def test_yaw_row_cancels_at_the_drag_angle(rng: np.random.Generator) -> None:
    a = math.atan(SEED.drag_coefficient_nm_s2 / (SEED.arm_length_m * SEED.thrust_coefficient_n_s2))
    assert math.degrees(a) == pytest.approx(9.6, abs=0.05)
    alpha = a * np.array([1.0, -1.0, 1.0, -1.0])
    roll = rng.uniform(-1.5, 1.5, size=200)
    pitch = rng.uniform(-1.5, 1.5, size=200)
    assert np.max(np.abs(det_polynomial(alpha, roll, pitch))) < 1e-12
    speed = 361.0 * ROTOR_SPIN_SIGN
    reference = abs(_numeric_det(np.zeros(4), 0.0, 0.0, 0.0, speed))
    for r, p in zip(roll[:20], pitch[:20]):
        assert abs(_numeric_det(alpha, r, p, 0.0, speed)) < 1e-12 * reference


def _numeric_regular(tilts: np.ndarray, roll_rad: np.ndarray, pitch_rad: np.ndarray) -> np.ndarray:
    """regular[i, j]: det A > 0 (the sign it has level and untilted) at (φᵢ, θⱼ) for every tilt row, with A built by
    the control law's own model (output_dynamics) and its determinant by elimination: no closed form involved."""
    return _numeric_regular_core(
        tilts,
        roll_rad,
        pitch_rad,
        new_linearization_workspace(),
        SEED,
        SEED.hover_rotor_speed_rad_s() * ROTOR_SPIN_SIGN,
    )


@njit(cache=False)
def _numeric_regular_core(tilts, roll_rad, pitch_rad, work, params, rotor_speed):
    outputs = np.empty((4, 4))
    scratch = np.empty((4, 5))
    solution = np.empty(4)
    rhs = np.ones(4)
    nav = np.zeros(NAV_SIZE)
    for i in range(4):
        nav[NAV_ROTOR_SPEED + i] = rotor_speed[i]
    sin_t = np.empty(4)
    cos_t = np.empty(4)
    zero = np.zeros(4)
    regular = np.ones((roll_rad.size, pitch_rad.size), dtype=np.bool_)
    for i in range(roll_rad.size):
        for j in range(pitch_rad.size):
            rot = rotation_from_euler(roll_rad[i], pitch_rad[j], 0.0)
            for r in range(3):
                for c in range(3):
                    nav[NAV_ROTATION + 3 * r + c] = rot[r, c]
            for k in range(tilts.shape[0]):
                for m in range(4):
                    sin_t[m] = math.sin(tilts[k, m])
                    cos_t[m] = math.cos(tilts[k, m])
                output_dynamics(EXACT, nav, sin_t, cos_t, zero, params, work, outputs)
                if not solve4(work.decoupling, rhs, scratch, solution) > 0.0:
                    regular[i, j] = False
                    break
    return regular


def _brute_force(gait_name: str, scale: int, samples: int = 200, step_deg: float = 1.0) -> tuple[float, float]:
    """Accepted area and margin from the numeric determinant on a grid, flood-filled from (0, 0): independent of
    the closed form P and of the θ*(φ) the analysis uses."""
    tilt = load_gait(gait_name).with_scale(scale).cycle(samples).tilt_rad
    grid = np.arange(-90.0 + step_deg / 2, 90.0, step_deg)
    roll, pitch = np.meshgrid(np.radians(grid), np.radians(grid), indexing="ij")
    regular = _numeric_regular(np.ascontiguousarray(tilt), np.radians(grid), np.radians(grid))
    labels, _ = ndimage.label(regular)
    centre = labels[grid.size // 2, grid.size // 2]
    area = float(np.sum(labels == centre)) * step_deg**2
    margin = float(np.min(np.hypot(np.degrees(roll), np.degrees(pitch))[~regular]))
    return area, margin


@pytest.mark.parametrize("gait_name, scale", [("walk", 2), ("run", 1), ("rotary_gallop", 3), ("trot", 1)])
def test_area_and_margin_agree_with_a_brute_force_grid(gait_name: str, scale: int) -> None:
    result = analyze_gait(load_gait(gait_name).with_scale(scale), samples=200)
    area, margin = _brute_force(gait_name, scale)
    assert result.accepted_area_deg2 == pytest.approx(area, rel=1e-2)
    assert result.margin_deg == pytest.approx(margin, abs=1.0)


def test_ordinary_quadrotor_is_regular_on_the_whole_open_square() -> None:
    result = analyze_gait(load_gait("fixed:0,0,0,0"))
    assert not result.singular_at_level and result.hover_feasible
    assert result.margin_deg == pytest.approx(90.0)
    assert result.accepted_area_deg2 == pytest.approx(180.0**2, rel=1e-9)


def test_level_singularity_of_the_catalog() -> None:
    """Pins what the reconstructed catalog gives (docs/reproduction.md compares it with the seed)."""
    singular = {name for name in CATALOG if analyze_gait(load_gait(name)).singular_at_level}
    assert singular == {"walk", "transverse_gallop", "rotary_gallop", "bound"}
    scales = {name: min_scale(load_gait(name)) for name in CATALOG}
    assert scales == {"walk": 2, "transverse_gallop": 3, "rotary_gallop": 3, "bound": 4, "run": 1, "trot": 1, "pace": 1}


@pytest.mark.parametrize("gait_name", CATALOG)
def test_scaling_never_shrinks_the_accepted_region(gait_name: str) -> None:
    """The seed's claim (Section 4) checked at scales 1, 2, 3: the accepted region grows wherever it exists.
    The one exception, bound, stays singular at level through 1/3 (area 0 at every scale)."""
    gait = load_gait(gait_name)
    results = [analyze_gait(gait.with_scale(n)) for n in (1, 2, 3)]
    areas = [r.accepted_area_deg2 for r in results]
    margins = [r.margin_deg for r in results]
    for smaller, larger in zip(areas, areas[1:]):
        assert larger >= smaller
        if smaller > 0.0:
            assert larger > smaller
    assert margins == sorted(margins)
    if gait_name == "bound":
        assert areas == [0.0, 0.0, 0.0]
    else:
        assert areas[2] > 0.0


def test_proposition_1_is_overstated() -> None:
    """For any n the curve P = 0 still crosses every φ at some θ in (−90°, 90°): no scale makes the whole open
    square regular; the margin only approaches 90°."""
    gait = load_gait("walk")
    margins = []
    roll = np.radians(np.arange(-85.0, 86.0, 5.0))
    pitch = np.radians(90.0 - np.logspace(-4, math.log10(180.0 - 1e-4), 400))  # dense toward ±90°, open at both
    for n in (3, 10, 100, 1000):
        tilt = np.ascontiguousarray(gait.with_scale(n).cycle(100).tilt_rad)
        # numerically (A's determinant, not the closed form): at every φ some θ in (−90°, 90°) is singular
        regular = _numeric_regular(tilt, roll, pitch)
        assert np.all(~regular.all(axis=1)), f"n = {n}: a roll angle with no singular pitch"
        assert regular[roll.size // 2].any()  # and not trivially: the level attitude's row has regular points
        margins.append(analyze_gait(gait.with_scale(n), samples=100).margin_deg)
    assert margins == sorted(margins) and margins[-1] < 90.0 and margins[-1] > 89.0


def test_hover_trim_feasibility() -> None:
    assert analyze_gait(load_gait("trot")).hover_feasible
    walk = load_gait("walk")
    assert [analyze_gait(walk.with_scale(n)).hover_feasible for n in (1, 2, 3)] == [False, False, True]


def test_min_scale_with_a_margin() -> None:
    walk = load_gait("walk")
    assert min_scale(walk) == 2
    n = min_scale(walk, margin_deg=88.0)
    assert n is not None and n > 3
    assert analyze_gait(walk.with_scale(n)).margin_deg >= 88.0
    assert analyze_gait(walk.with_scale(n - 1)).margin_deg < 88.0
    assert min_scale(walk, margin_deg=90.0, max_scale=20) is None  # Proposition 1 again


def test_det_coefficients_shape() -> None:
    coeff = det_coefficients(np.zeros((3, 5, 4)))
    assert coeff.a.shape == coeff.b.shape == coeff.c.shape == (3, 5)
    assert np.all(coeff.c == 4.0)
