"""Road load (Eq. 2 of [1]) and the mass of the loaded vehicle (Eq. 4).

Pure vectorised functions. Grade is rise/run, positive uphill; the report's
angle ``phi`` is positive downhill, so ``sin(phi) = -grade / sqrt(1 + grade^2)``.
"""

from __future__ import annotations

import numpy as np

from vehicle_model.params import GRAVITY_MPS2

__all__ = ["resistance_force_n", "aero_coefficient_kgpm", "road_angle"]


def road_angle(grade):
    """Uphill road angle [rad] from the grade (rise/run) [-]; the report's phi is its negative."""
    return np.arctan(np.asarray(grade, dtype=float))


def aero_coefficient_kgpm(chassis) -> float:
    """``0.5 rho_a A_f c_d`` [kg/m] (Eq. 2)."""
    return 0.5 * chassis.air_density_kgpm3 * chassis.frontal_area_m2 * chassis.drag_coefficient


def resistance_force_n(mass_kg, speed_mps, grade, chassis):
    """Resistance force ``F_r`` [N], Eq. (2) of [1].

    ``F_r = m g f_r cos(phi) + 0.5 rho_a A_f c_d v^2 - m g sin(phi)`` with
    ``phi = -arctan(grade)`` (positive downhill in the report).

    Parameters
    ----------
    mass_kg : array_like
        Mass of the loaded vehicle ``m(s)`` [kg] (Eq. 4).
    speed_mps : array_like
        Speed ``v`` [m/s].
    grade : array_like
        Road grade, rise/run, positive uphill [-].
    chassis : vehicle_model.params.Chassis
        ``f_r``, ``rho_a``, ``A_f``, ``c_d``.
    """
    phi = -road_angle(grade)
    m = np.asarray(mass_kg, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    return (m * GRAVITY_MPS2 * chassis.rolling_resistance * np.cos(phi)
            + aero_coefficient_kgpm(chassis) * v**2 - m * GRAVITY_MPS2 * np.sin(phi))
