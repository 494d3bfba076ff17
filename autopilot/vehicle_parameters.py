"""The vehicle parameter table: one home for every physical constant of the tilt-rotor.

Values are from the seed, Section 2 (docs/model.md §1). Two named sets differ only in the inertia: ``"seed"`` uses the
rounded values printed in the paper, ``"authors_simulink"`` the values of the authors' public Simulink parameter file.

:class:`VehicleParameters` is a ``NamedTuple`` so that compiled (numba) code can take it as an argument unchanged;
fields are read by name everywhere.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class VehicleParameters(NamedTuple):
    """Physical parameters of Ryll's tilt-rotor (SI units).

    Frames: inertia is about the body axes (x toward rotor 1, y toward rotor 2, z up), diagonal.
    Rotor speed limits bound the magnitude |ϖᵢ|; the sign of each rotor is fixed (ϖ₁,₃ < 0, ϖ₂,₄ > 0).
    """

    mass_kg: float = 0.429
    arm_length_m: float = 0.1785
    gravity_m_s2: float = 9.8
    #: K_f, thrust per rotor = K_f·ϖ|ϖ|, in N·s²/rad².
    thrust_coefficient_n_s2: float = 8.048e-6
    #: K_m, reaction (drag) torque per rotor = K_m·ϖ|ϖ|, in N·m·s²/rad².
    drag_coefficient_nm_s2: float = 2.423e-7
    inertia_xx_kg_m2: float = 2.24e-3
    inertia_yy_kg_m2: float = 2.99e-3
    inertia_zz_kg_m2: float = 4.80e-3
    #: Smallest allowed |ϖᵢ|: a rotor at 0 rad/s loses all authority (the factor 2|ϖᵢ| of the decoupling matrix).
    rotor_speed_min_rad_s: float = 30.0
    #: Largest allowed |ϖᵢ|: thrust-to-weight (800/361.4)² ≈ 4.9 at α = 0.
    rotor_speed_max_rad_s: float = 800.0

    def hover_rotor_speed_rad_s(self) -> float:
        """|ϖ| at which four untilted rotors carry the weight: sqrt(m g / (4 K_f)) (361.4 rad/s for the seed)."""
        return math.sqrt(self.mass_kg * self.gravity_m_s2 / (4.0 * self.thrust_coefficient_n_s2))

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first field that is not a finite, physically meaningful value."""
        for name in self._fields:
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"vehicle parameter {name} must be finite and > 0, got {value!r}")
        if self.rotor_speed_min_rad_s >= self.rotor_speed_max_rad_s:
            raise ValueError(
                "vehicle parameter rotor_speed_min_rad_s must be below rotor_speed_max_rad_s, got "
                f"{self.rotor_speed_min_rad_s!r} >= {self.rotor_speed_max_rad_s!r}"
            )


SEED = VehicleParameters()
AUTHORS_SIMULINK = SEED._replace(
    inertia_xx_kg_m2=2.237568e-3,
    inertia_yy_kg_m2=2.985236e-3,
    inertia_zz_kg_m2=4.80374e-3,
)

PARAMETER_SETS: dict[str, VehicleParameters] = {"seed": SEED, "authors_simulink": AUTHORS_SIMULINK}


def vehicle_parameters(name: str = "seed") -> VehicleParameters:
    """The named parameter set ``"seed"`` or ``"authors_simulink"``; an unknown name raises ``ValueError``."""
    try:
        return PARAMETER_SETS[name]
    except KeyError:
        known = ", ".join(sorted(PARAMETER_SETS))
        raise ValueError(f"unknown parameter set {name!r}; known sets: {known}") from None
