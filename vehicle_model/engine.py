"""Internal combustion engine at its best-efficiency point (Section 2.1, Fig. 1, Eqs. 10-12).

Choices where the report is open (documented in docs/model.md and tested):

* **Below P_ice,min.** The report says the engine power "cannot drop below
  the minimum value" for positive propulsion. We let the engine deliver the
  requested power but burn the fuel of ``P_ice,min``: the same fuel as the
  literal reading (engine at P_ice,min with the surplus burnt in the brakes),
  without fictitious brake work in the energy breakdown.
* **No engine brake** (Eq. 11: "assuming no engine brake is employed"): a
  negative power request is met by regeneration (hybrid) and friction brakes;
  the engine then burns no fuel (overrun fuel cut-off). At standstill the
  engine is off (no idle fuel; the report has none).
* **Hybrid threshold.** ``P_ice,th`` is the lowest power at which the
  effective efficiency ``P / (mdot E_pgf)`` reaches 0.2 (Section 2.3).
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["efficiency", "fuel_rate_kgps", "threshold_power_w"]


def efficiency(engine, power_w):
    """Maximum brake efficiency ``eta_ice`` [-] at engine power ``power_w`` [W] (Fig. 1).

    Linear interpolation of ``engine.efficiency_curve_*`` in ``P / P_ice,max``;
    held constant outside the table.
    """
    pn = np.asarray(power_w, dtype=float) / engine.power_max_w
    return np.interp(pn, engine.efficiency_curve_power_norm, engine.efficiency_curve_efficiency)


def fuel_rate_kgps(engine, power_w):
    """Fuel mass flow [kg/s] at engine power ``power_w`` [W] (integrand of Eq. 12).

    ``mdot = max(P, P_ice,min) / (eta_ice(max(P, P_ice,min)) E_pgf)`` for P > 0,
    0 otherwise (see module docstring).
    """
    p = np.asarray(power_w, dtype=float)
    pe = np.maximum(p, engine.power_min_w)
    rate = pe / (efficiency(engine, pe) * engine.fuel_lhv_jpkg)
    return np.where(p > 0, rate, 0.0)


@functools.lru_cache(maxsize=4096)
def threshold_power_w(engine, min_efficiency: float = 0.2) -> float:
    """``P_ice,th`` [W]: lowest power where the effective efficiency reaches ``min_efficiency``.

    Effective efficiency = ``P / (mdot(P) E_pgf)``, which includes the fuel
    floor below ``P_ice,min``. Returns ``P_ice,max`` if never reached.
    """
    p = np.linspace(0.0, engine.power_max_w, 20001)[1:]
    eff = p / (fuel_rate_kgps(engine, p) * engine.fuel_lhv_jpkg)
    ok = np.nonzero(eff >= min_efficiency)[0]
    if ok.size == 0:
        return float(engine.power_max_w)
    i = int(ok[0])
    if i == 0:
        return float(p[0])
    # linear interpolation between the bracketing samples
    f = (min_efficiency - eff[i - 1]) / (eff[i] - eff[i - 1])
    return float(p[i - 1] + f * (p[i] - p[i - 1]))
