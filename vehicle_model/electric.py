"""Electric drive: motor, transmission and battery-pack power chain (Eqs. 13-16, 28-32).

Pure vectorised functions; the compiled kernel (:mod:`vehicle_model.kernel`)
implements the same equations and the tests check one against the other.

Power chain for a wheel power ``P_w`` delivered by the electric drive:

* Eq. (13): shaft power of all motors ``P_em = P_w / eta_tr`` (traction) or
  ``eta_tr P_w`` (regeneration).
* Eqs. (30)-(32): on the optimal line ``T = b w`` the loss is
  ``2 k_w w^2 = (2 k_w / b) |P_em|`` (``|.|`` so that regeneration also loses).
* Eqs. (14), (28), (29): ``X = n_em (P_em + P_em,loss)`` (all motors),
  ``I = X / (n_pack V_pack)``, ``P_bat = X + n_pack I^2 R_pack
  = X + beta X^2`` with ``beta = R_pack / (n_pack V_pack^2)``.
* Eq. (16): the pack limit ``P_pack,min <= P_bat / n_pack <= P_pack,max``
  is quadratic in X and solved exactly.
"""

from __future__ import annotations

import numpy as np

__all__ = ["motor_shaft_power_w", "motor_loss_w", "pack_current_a", "battery_power_w",
           "electric_power_limits_w"]


def motor_shaft_power_w(wheel_power_w, transmission_efficiency):
    """Eq. (13): shaft power [W] for a wheel power [W] (positive traction)."""
    pw = np.asarray(wheel_power_w, dtype=float)
    return np.where(pw >= 0, pw / transmission_efficiency, pw * transmission_efficiency)


def motor_loss_w(shaft_power_w, loss_coefficient_w_s2, loss_line_slope_nm_s):
    """Eqs. (31)-(32): ``P_em,loss = 2 k_w w^2`` with ``w = sqrt(|P| / b)`` [W]."""
    omega_sq = np.abs(np.asarray(shaft_power_w, dtype=float)) / loss_line_slope_nm_s
    return 2.0 * loss_coefficient_w_s2 * omega_sq


def pack_current_a(motor_electric_power_w, pack_count, voltage_v):
    """Eq. (29): current of one pack [A] for the electric power of all motors [W]."""
    return np.asarray(motor_electric_power_w, dtype=float) / (pack_count * voltage_v)


def battery_power_w(wheel_power_w, drive):
    """Battery terminal power of all packs ``P_bat`` [W] (Eqs. 13, 14, 28-32).

    Returns ``(p_bat, shaft_power, motor_loss, pack_loss_total)``.
    """
    m = drive.machine
    pm = motor_shaft_power_w(wheel_power_w, m.transmission_efficiency)
    loss = motor_loss_w(pm, m.loss_coefficient_w_s2, m.loss_line_slope_nm_s)
    x = pm + loss
    i = pack_current_a(x, drive.pack_count, drive.pack.voltage_v)
    pack_loss = drive.pack_count * i**2 * drive.pack.resistance_ohm           # Eq. (28)
    return x + pack_loss, pm, loss, pack_loss


def electric_power_limits_w(drive):
    """Eq. (16): wheel power limits (max traction >= 0, max regeneration <= 0) [W].

    Solves ``X + beta X^2 = n_pack P_pack,max`` (and ``= -n_pack P_pack,charge``)
    exactly, converts to shaft power through the loss factor ``2 k_w / b`` and
    caps by the motors' ratings.
    """
    m, pk, n_p = drive.machine, drive.pack, drive.pack_count
    beta = pk.resistance_ohm / (n_p * pk.voltage_v**2)
    pmax, pch = n_p * pk.power_discharge_max_w, n_p * pk.power_charge_max_w
    if beta > 0:
        x_max = (np.sqrt(1 + 4 * beta * pmax) - 1) / (2 * beta)
        x_min = (np.sqrt(max(1 - 4 * beta * pch, 0.0)) - 1) / (2 * beta)
    else:
        x_max, x_min = pmax, -pch
    kappa = m.loss_factor
    pm_max = min(x_max / (1 + kappa), drive.motor_count * m.power_max_w)
    pm_min = max(x_min / (1 - kappa), -drive.motor_count * m.power_regen_max_w)
    return m.transmission_efficiency * pm_max, pm_min / m.transmission_efficiency
