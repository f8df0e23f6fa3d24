"""The compiled distance-domain kernel (Eqs. 1-18, 28-32 and the rule-based EMS of [1]).

One kernel serves all powertrains: a conventional truck is a vehicle without
an electric drive, a battery-electric truck one without an engine, a hybrid
has both. Which parts are present is decided by the parameter vector that
:mod:`vehicle_model.simulate` packs from the typed parameter objects; nothing
here is selected by string.

Stepping (see docs/model.md): on each grid segment ``[s_k, s_k+1]`` the
acceleration ``a`` is constant, so ``v1^2 = v0^2 + 2 a ds`` and
``dt = 2 ds / (v0 + v1)`` (Eq. 3 integrated exactly; no 1/v at standstill).
Aerodynamic drag uses the exact mean of ``v^2`` over the segment,
``v0^2 + a ds``, so Eq. (1) becomes ``F = (m + c ds) a + F_rg + c v0^2``,
linear in ``a``. A power limit applies to the mean power ``F ds / dt =
F (v0 + v1) / 2``; the largest feasible ``v1`` is found by Newton's method on a
convex function from the requested speed downwards (monotone convergence),
then the force is set exactly on the limit, so no limit is ever exceeded.

References
----------
[1] The model report, docs/model.md.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

GRAVITY = 9.81

# ---------------------------------------------------------------- parameters
P_MASS0 = 0            # departure mass (Eq. 4) [kg]
P_CRR = 1              # f_r
P_CAERO = 2            # 0.5 rho_a A_f c_d [kg/m]
P_BRAKE_DECEL = 3      # friction brake capability [m/s^2]
P_HAS_ICE = 4
P_ICE_PMAX = 5         # P_ice,max [W]
P_ICE_PMIN = 6         # P_ice,min [W]
P_ICE_FT = 7           # eta_ctr T_max Ratio_max / R [N]  (Eqs. 6, 11)
P_ICE_ETA = 8          # eta_ctr
P_LHV = 9              # E_pgf [J/kg]
P_ICE_PTH = 10         # hybrid ICE threshold power P_ice,th [W]
P_HAS_EL = 11
P_EM_PMAX = 12         # n_em P_em,max [W] (shaft)
P_EM_PREGEN = 13       # n_em |P_em,min| [W] (shaft)
P_EM_FT = 14           # eta_tr n_em T_em,max Ratio / R [N]  (Eq. 16)
P_EM_FT_REGEN = 15     # n_em T_em,max Ratio / (eta_tr R) [N] (Eq. 16, T_min)
P_KAPPA = 16           # 2 k_w / b (Eqs. 31-32)
P_ETA_EL = 17          # eta_tr
P_BAT_PMAX = 18        # n_pack P_pack,max [W]
P_BAT_PCH = 19         # n_pack |P_pack,min| [W]
P_BETA = 20            # R_pack / (n_pack V_pack^2) [1/W] (Eqs. 28-29)
P_CAP = 21             # n_pack C_pack [J]
P_SOC_MIN = 22
P_SOC_MAX = 23
P_SOC0 = 24
P_V0 = 25              # initial speed [m/s]
P_ETA_N = 26           # number of points of the engine efficiency curve (Fig. 1)
P_ETA_X = 27           # start of the curve's P/P_max values
ETA_MAX_POINTS = 32    # most points a curve may have
P_ETA_Y = P_ETA_X + ETA_MAX_POINTS   # start of the curve's efficiencies
P_ETA_S = P_ETA_Y + ETA_MAX_POINTS   # slopes d eta / d(P/P_max) of the curve's segments
N_PARAMS = P_ETA_S + ETA_MAX_POINTS

# ------------------------------------------------------------------- summary
SUMMARY_FIELDS = (
    "time_on_road_s", "distance_driven_m", "fuel_kg", "fuel_energy_j", "engine_energy_j",
    "traction_j", "braking_j", "aero_j", "rolling_j", "potential_j", "kinetic_j",
    "friction_brake_j", "battery_energy_j", "battery_out_j", "battery_in_j",
    "regenerated_j", "ice_charging_j", "motor_loss_j", "battery_loss_j",
    "transmission_loss_j", "battery_throughput_j", "soc_final", "soc_min",
    "max_speed_shortfall_mps", "stalled", "stall_distance_m", "battery_empty_distance_m",
    "ice_below_threshold_s", "electric_wheel_j",
)
S_TIME_ON_ROAD_S = 0
S_DISTANCE_DRIVEN_M = 1
S_FUEL_KG = 2
S_FUEL_ENERGY_J = 3
S_ENGINE_ENERGY_J = 4
S_TRACTION_J = 5
S_BRAKING_J = 6
S_AERO_J = 7
S_ROLLING_J = 8
S_POTENTIAL_J = 9
S_KINETIC_J = 10
S_FRICTION_BRAKE_J = 11
S_BATTERY_ENERGY_J = 12
S_BATTERY_OUT_J = 13
S_BATTERY_IN_J = 14
S_REGENERATED_J = 15
S_ICE_CHARGING_J = 16
S_MOTOR_LOSS_J = 17
S_BATTERY_LOSS_J = 18
S_TRANSMISSION_LOSS_J = 19
S_BATTERY_THROUGHPUT_J = 20
S_SOC_FINAL = 21
S_SOC_MIN = 22
S_MAX_SPEED_SHORTFALL_MPS = 23
S_STALLED = 24
S_STALL_DISTANCE_M = 25
S_BATTERY_EMPTY_DISTANCE_M = 26
S_ICE_BELOW_THRESHOLD_S = 27
S_ELECTRIC_WHEEL_J = 28
N_SUMMARY = len(SUMMARY_FIELDS)

# --------------------------------------------------------------------- trace
TRACE_FIELDS = (
    "time_s", "speed_mps", "acceleration_mps2", "mass_kg", "wheel_force_n", "wheel_power_w",
    "power_demand_w", "wheel_power_max_w", "wheel_power_min_w", "engine_power_w",
    "fuel_rate_kgps", "fuel_kg", "soc", "battery_power_w", "motor_power_w", "motor_loss_w",
    "battery_loss_w", "friction_brake_power_w", "battery_power_max_w", "battery_power_min_w",
    "motor_power_max_w", "motor_power_min_w",
)
T_TIME_S = 0
T_SPEED_MPS = 1
T_ACCELERATION_MPS2 = 2
T_MASS_KG = 3
T_WHEEL_FORCE_N = 4
T_WHEEL_POWER_W = 5
T_POWER_DEMAND_W = 6
T_WHEEL_POWER_MAX_W = 7
T_WHEEL_POWER_MIN_W = 8
T_ENGINE_POWER_W = 9
T_FUEL_RATE_KGPS = 10
T_FUEL_KG = 11
T_SOC = 12
T_BATTERY_POWER_W = 13
T_MOTOR_POWER_W = 14
T_MOTOR_LOSS_W = 15
T_BATTERY_LOSS_W = 16
T_FRICTION_BRAKE_POWER_W = 17
T_BATTERY_POWER_MAX_W = 18
T_BATTERY_POWER_MIN_W = 19
T_MOTOR_POWER_MAX_W = 20
T_MOTOR_POWER_MIN_W = 21
N_TRACE = len(TRACE_FIELDS)


@njit(cache=True, inline="always", error_model="numpy")
def _eta(p, pnorm, i):
    """Fig. 1: linear interpolation of the curve's points, held constant outside (= np.interp).

    ``i`` is the segment found last time (the engine power changes slowly):
    returns ``(eta, segment)``; segment ``i`` spans points ``i-1 .. i``.
    """
    n = int(p[P_ETA_N])
    if pnorm <= p[P_ETA_X]:
        return p[P_ETA_Y], 1
    if pnorm >= p[P_ETA_X + n - 1]:
        return p[P_ETA_Y + n - 1], n - 1
    if not (p[P_ETA_X + i - 1] < pnorm <= p[P_ETA_X + i]):
        i = 1
        while pnorm > p[P_ETA_X + i]:
            i += 1
    return p[P_ETA_Y + i - 1] + (pnorm - p[P_ETA_X + i - 1]) * p[P_ETA_S + i - 1], i


@njit(cache=True, inline="always", error_model="numpy")
def _force_max(ft1, pw1, ft2, pw2, vbar):
    """Eq. (6) summed over the engine and electric drivelines at mean speed vbar."""
    f1 = ft1
    if pw1 < ft1 * vbar:
        f1 = pw1 / vbar
    f2 = ft2
    if pw2 < ft2 * vbar:
        f2 = pw2 / vbar
    return f1 + f2


@njit(cache=True, inline="always", error_model="numpy")
def _x_limits(p):
    """Motor electrical power limits (all motors) from the pack limits, Eq. (16) exactly.

    ``P_bat = X + beta X^2`` with ``X = n_em (P_em + P_em,loss)`` (Eqs. 14, 28-29).
    """
    beta = p[P_BETA]
    pmax = p[P_BAT_PMAX]
    pch = p[P_BAT_PCH]
    if beta > 0.0:
        x_max = (np.sqrt(1.0 + 4.0 * beta * pmax) - 1.0) / (2.0 * beta)
        disc = 1.0 - 4.0 * beta * pch
        if disc < 0.0:
            disc = 0.0
        x_min = (np.sqrt(disc) - 1.0) / (2.0 * beta)
    else:
        x_max = pmax
        x_min = -pch
    return x_max, x_min


@njit(cache=True, inline="always", error_model="numpy")
def _road_energy(m0, crr, ds, sc, ss, sdc, sds):
    """Rolling and potential energy [J] from the road sums over the driven segments.

    ``sc, ss`` = sum of cos, sin of the road angle; ``sdc, sds`` = sum of the freight
    mass change times cos, sin (m_k = m0 + dmass_k, Eq. 4). Shared by both kernels.
    """
    rolling = (m0 * sc + sdc) * GRAVITY * crr * ds
    potential = (m0 * ss + sds) * GRAVITY * ds
    return rolling, potential


@njit(cache=True, inline="always", error_model="numpy")
def _conv_energy(traction, braking, fuel, inv_eta_ice, lhv):
    """Conventional truck: engine, transmission loss, friction brake, fuel energy [J]."""
    return traction * inv_eta_ice, traction * (inv_eta_ice - 1.0), braking, fuel * lhv


@njit(cache=True, inline="always", error_model="numpy")
def _bev_electric_wheel(traction, braking, friction):
    """Battery-electric truck: wheel work of the electric drive [J] (all but friction)."""
    return traction - braking + friction


@njit(cache=True, error_model="numpy")
def run_one(p, step, v_ref, sin_t, cos_t, dmass, enforce_soc, record, trace, out):
    """Simulate one vehicle over one cycle; write the summary into ``out``.

    Parameters
    ----------
    p : (N_PARAMS,) float64 parameter vector (see P_* indices).
    step : grid step ds [m].
    v_ref : (n,) reference speed [m/s].
    sin_t, cos_t : (n,) sine/cosine of the uphill road angle of segment k.
    dmass : (n,) freight mass change carried on segment k [kg] (Eq. 4).
    enforce_soc : apply the SoC window (Eq. 15); False = relaxed (Eq. 17).
    record : write the (n, N_TRACE) trace.
    """
    n = v_ref.size
    ds = step
    has_ice = p[P_HAS_ICE] > 0.5
    has_el = p[P_HAS_EL] > 0.5
    hybrid = has_ice and has_el
    conv = has_ice and not has_el      # its engine/transmission/friction/fuel energies: at the end
    caero = p[P_CAERO]
    eta_ice = p[P_ICE_ETA]
    eta_el = p[P_ETA_EL]
    kappa = p[P_KAPPA]
    beta = p[P_BETA]
    cap = p[P_CAP]
    soc_lo = p[P_SOC_MIN]
    soc_hi = p[P_SOC_MAX]
    x_max, x_min = _x_limits(p)
    # wheel power limits of the electric drive (Eq. 16), before SoC gating
    pm_max = x_max / (1.0 + kappa)
    if pm_max > p[P_EM_PMAX]:
        pm_max = p[P_EM_PMAX]
    pm_min = x_min / (1.0 - kappa)          # negative
    if pm_min < -p[P_EM_PREGEN]:
        pm_min = -p[P_EM_PREGEN]
    pw_el_max = eta_el * pm_max if has_el else 0.0
    pw_el_min = pm_min / eta_el if has_el else 0.0   # <= 0
    ft_el = p[P_EM_FT] if has_el else 0.0
    ft_el_regen = p[P_EM_FT_REGEN] if has_el else 0.0
    pw_ice = eta_ice * p[P_ICE_PMAX] if has_ice else 0.0
    ft_ice = p[P_ICE_FT] if has_ice else 0.0
    p_th = p[P_ICE_PTH]
    inv2ds = 0.5 / ds
    inv_eta_ice = 1.0 / eta_ice
    inv_eta_el = 1.0 / eta_el
    inv_pmax = 1.0 / p[P_ICE_PMAX]
    inv_lhv = 1.0 / p[P_LHV]
    p_ice_min = p[P_ICE_PMIN]
    i_eta = 1

    acc_aero_j = 0.0
    acc_battery_empty_distance_m = 0.0
    acc_battery_energy_j = 0.0
    acc_battery_in_j = 0.0
    acc_battery_loss_j = 0.0
    acc_battery_out_j = 0.0
    acc_battery_throughput_j = 0.0
    acc_braking_j = 0.0
    acc_distance_driven_m = 0.0
    acc_electric_wheel_j = 0.0
    acc_engine_energy_j = 0.0
    acc_friction_brake_j = 0.0
    acc_fuel_energy_j = 0.0
    acc_fuel_kg = 0.0
    acc_ice_below_threshold_s = 0.0
    acc_ice_charging_j = 0.0
    acc_kinetic_j = 0.0
    acc_max_speed_shortfall_mps = 0.0
    acc_motor_loss_j = 0.0
    acc_potential_j = 0.0
    acc_regenerated_j = 0.0
    acc_rolling_j = 0.0
    acc_soc_final = 0.0
    acc_soc_min = 0.0
    acc_stalled = 0.0
    acc_stall_distance_m = 0.0
    acc_time_on_road_s = 0.0
    acc_traction_j = 0.0
    acc_transmission_loss_j = 0.0
    acc_stall_distance_m = np.nan
    acc_battery_empty_distance_m = np.nan
    soc = p[P_SOC0]
    acc_soc_min = soc
    v0 = p[P_V0]
    t = 0.0
    fuel = 0.0
    shortfall = 0.0
    stalled = False
    empty = False
    last = n - 1
    for k in range(n - 1):
        m = p[P_MASS0] + dmass[k]
        f_rg = m * GRAVITY * (p[P_CRR] * cos_t[k] + sin_t[k])      # Eq. (2), phi = -angle
        A = m + caero * ds
        B = f_rg + caero * v0 * v0
        vt = v_ref[k + 1]
        a_req = (vt * vt - v0 * v0) * inv2ds
        f_req = A * a_req + B
        # SoC gating of the electric limits (Eq. 15)
        el_trac = has_el and (not enforce_soc or soc > soc_lo)
        el_regen = has_el and (not enforce_soc or soc < soc_hi)
        ft2 = ft_el if el_trac else 0.0
        pw2 = pw_el_max if el_trac else 0.0
        u = vt
        f = f_req
        vbar_req = 0.5 * (v0 + vt)
        # Eq. (6) check; one driveline (or none at the limit) needs no division
        if pw2 == 0.0:
            over = f_req > ft_ice or f_req * vbar_req > pw_ice
        elif pw_ice == 0.0:
            over = f_req > ft2 or f_req * vbar_req > pw2
        else:
            over = f_req > _force_max(ft_ice, pw_ice, ft2, pw2, vbar_req)
        if over:
            # Eq. (5), second case: largest v1 with F(v1) <= F_max(vbar(v1)). Newton on the
            # convex h(u) = F(u) vbar - sum min(F_T vbar, P) from u = vt downwards.
            ok = True
            for _ in range(40):
                vb = 0.5 * (v0 + u)
                fu = A * (u * u - v0 * v0) * inv2ds + B
                h = fu * vb
                dh = 2.0 * A * u * inv2ds * vb + 0.5 * fu
                if ft_ice * vb < pw_ice:
                    h -= ft_ice * vb
                    dh -= 0.5 * ft_ice
                else:
                    h -= pw_ice
                if ft2 * vb < pw2:
                    h -= ft2 * vb
                    dh -= 0.5 * ft2
                else:
                    h -= pw2
                if dh <= 0.0:
                    ok = False
                    break
                du = h / dh
                u -= du
                if u <= 0.0:
                    ok = False
                    break
                if du < 1e-10 * (1.0 + u):
                    break
            if ok:
                vb = 0.5 * (v0 + u)
                f = _force_max(ft_ice, pw_ice, ft2, pw2, vb)
                a = (f - B) / A
                u2 = v0 * v0 + 2.0 * a * ds
                ok = u2 > 1e-12
                if ok:
                    u = np.sqrt(u2)
            if not ok:
                # stall: even stopping within the segment needs more force than available
                vb = 0.5 * v0
                f = _force_max(ft_ice, pw_ice, ft2, pw2, vb) if vb > 0 else ft_ice + ft2
                a = (f - B) / A
                dstop = 0.0
                if a < 0.0:
                    dstop = v0 * v0 / (-2.0 * a)
                    if dstop > ds:
                        dstop = ds
                stalled = True
                acc_stall_distance_m = k * ds + dstop
                last = k
                break
        else:
            f_min = -p[P_BRAKE_DECEL] * m
            if f_req < f_min:                      # Eq. (5), third case
                f = f_min
                a = (f - B) / A
                u2 = v0 * v0 + 2.0 * a * ds
                u = np.sqrt(u2) if u2 > 0.0 else 0.0
        a = (u * u - v0 * v0) * inv2ds
        vbar = 0.5 * (v0 + u)
        dt = ds / vbar
        # ------------------------------------------------ split of F (Eq. 8, Section 2.3)
        f_el = 0.0
        f_ice = 0.0
        f_fric = 0.0
        fel_min = 0.0
        if el_regen and (f < 0.0 or hybrid or record):
            fel_min = -ft_el_regen
            if pw_el_min > fel_min * vbar:
                fel_min = pw_el_min / vbar
        if f >= 0.0:
            if hybrid:
                fel_max = ft2
                if pw2 < ft2 * vbar:
                    fel_max = pw2 / vbar
                f_el = f if f < fel_max else fel_max     # all available electric power first
            elif has_el:
                f_el = f                                 # feasible by Eq. (6)
            f_ice = f - f_el
            if hybrid and f_ice > 0.0:
                p_ice = f_ice * vbar / eta_ice
                if p_ice < p_th:
                    # ICE never below P_ice,th: run it at the threshold, surplus charges
                    f_ice_th = p_th * eta_ice / vbar
                    if f_ice_th > ft_ice:
                        f_ice_th = ft_ice
                    f_el_new = f - f_ice_th
                    if f_el_new < fel_min:
                        f_el_new = fel_min
                    if f_el_new < f_el:
                        f_el = f_el_new
                        f_ice = f - f_el
            elif f_ice < 0.0:
                f_ice = 0.0
        else:
            f_el = f if f > fel_min else fel_min          # regeneration first
            f_fric = f - f_el
        # ------------------------------------------------------------ engine (Eqs. 10-12)
        p_ice = f_ice * vbar * inv_eta_ice if has_ice else 0.0
        mdot = 0.0
        if has_ice and p_ice > 0.0:
            pe = p_ice if p_ice > p_ice_min else p_ice_min
            eta_e, i_eta = _eta(p, pe * inv_pmax, i_eta)
            mdot = pe * inv_lhv / eta_e
        if hybrid and p_ice > 0.0 and p_ice < p_th * (1.0 - 1e-9):
            acc_ice_below_threshold_s += dt
        # ------------------------------------------------- electric chain (Eqs. 13-18, 28-32)
        p_elw = f_el * vbar
        pm = 0.0
        p_bat = 0.0
        if has_el:
            pm = p_elw * inv_eta_el if p_elw >= 0.0 else p_elw * eta_el     # Eq. (13)
            x = pm + kappa * abs(pm)                                         # Eqs. (14), (31)
            p_bat = x + beta * x * x                                         # Eqs. (14), (28)
            acc_motor_loss_j += kappa * abs(pm) * dt
            acc_battery_loss_j += beta * x * x * dt
            acc_transmission_loss_j += abs(pm - p_elw) * dt
            if hybrid:
                acc_electric_wheel_j += f_el * ds
            soc_new = soc - p_bat * dt / cap                                 # Eq. (18)
            if p_bat >= 0.0:
                acc_battery_out_j += p_bat * dt
            else:
                acc_battery_in_j -= p_bat * dt
                if f < 0.0:
                    acc_regenerated_j -= p_bat * dt
                else:
                    acc_ice_charging_j -= p_bat * dt
            if enforce_soc and not empty and soc_new <= soc_lo and p_bat > 0.0:
                empty = True
                frac = (soc - soc_lo) / (soc - soc_new)
                acc_battery_empty_distance_m = (k + frac) * ds
            if record:
                trace[k, T_MOTOR_POWER_W] = pm
                trace[k, T_MOTOR_LOSS_W] = kappa * abs(pm)
                trace[k, T_BATTERY_LOSS_W] = beta * x * x
            soc_prev = soc
            soc = soc_new
            if soc < acc_soc_min:
                acc_soc_min = soc
        else:
            soc_prev = soc
        if has_ice and not conv:
            acc_transmission_loss_j += f_ice * ds * (inv_eta_ice - 1.0)
        # ---------------------------------------------------------- energy terms
        # (rolling and potential do not depend on the speed: from the road sums at the end)
        acc_aero_j += caero * ds * (v0 * v0 + a * ds)
        acc_kinetic_j += m * a * ds
        fw = A * a + B
        if fw >= 0.0:
            acc_traction_j += fw * ds
        else:
            acc_braking_j -= fw * ds
        if not conv:
            acc_friction_brake_j -= f_fric * ds
            if has_ice:
                acc_engine_energy_j += f_ice * ds * inv_eta_ice
            acc_fuel_energy_j += mdot * dt * p[P_LHV]
        sf = vt - u
        if sf > shortfall:
            shortfall = sf
        if record:
            trace[k, T_TIME_S] = t
            trace[k, T_SPEED_MPS] = v0
            trace[k, T_ACCELERATION_MPS2] = a
            trace[k, T_MASS_KG] = m
            trace[k, T_WHEEL_FORCE_N] = fw
            trace[k, T_WHEEL_POWER_W] = fw * vbar
            trace[k, T_POWER_DEMAND_W] = f_req * vbar_req
            trace[k, T_WHEEL_POWER_MAX_W] = _force_max(ft_ice, pw_ice, ft2, pw2, vbar) * vbar
            trace[k, T_WHEEL_POWER_MIN_W] = fel_min * vbar
            trace[k, T_ENGINE_POWER_W] = p_ice
            trace[k, T_FUEL_RATE_KGPS] = mdot
            trace[k, T_FUEL_KG] = fuel
            trace[k, T_SOC] = soc_prev
            trace[k, T_BATTERY_POWER_W] = p_bat
            trace[k, T_FRICTION_BRAKE_POWER_W] = -f_fric * vbar
            trace[k, T_BATTERY_POWER_MAX_W] = p[P_BAT_PMAX] if el_trac else 0.0
            trace[k, T_BATTERY_POWER_MIN_W] = -p[P_BAT_PCH] if el_regen else 0.0
            trace[k, T_MOTOR_POWER_MAX_W] = pm_max if el_trac else 0.0
            trace[k, T_MOTOR_POWER_MIN_W] = pm_min if el_regen else 0.0
        fuel += mdot * dt
        t += dt
        v0 = u
        last = k + 1
    if record:
        for k in range(last + 1, n):
            for j in range(N_TRACE):
                trace[k, j] = np.nan
        trace[last, T_TIME_S] = t
        trace[last, T_SPEED_MPS] = v0
        trace[last, T_FUEL_KG] = fuel
        trace[last, T_SOC] = soc
        trace[last, T_MASS_KG] = p[P_MASS0] + dmass[last]
        trace[last, T_ACCELERATION_MPS2] = 0.0
        trace[last, T_WHEEL_FORCE_N] = 0.0
        trace[last, T_WHEEL_POWER_W] = 0.0
        trace[last, T_POWER_DEMAND_W] = 0.0
        trace[last, T_ENGINE_POWER_W] = 0.0
        trace[last, T_FUEL_RATE_KGPS] = 0.0
        trace[last, T_BATTERY_POWER_W] = 0.0
        trace[last, T_MOTOR_POWER_W] = 0.0
        trace[last, T_MOTOR_LOSS_W] = 0.0
        trace[last, T_BATTERY_LOSS_W] = 0.0
        trace[last, T_FRICTION_BRAKE_POWER_W] = 0.0
        trace[last, T_WHEEL_POWER_MAX_W] = np.nan
        trace[last, T_WHEEL_POWER_MIN_W] = np.nan
        trace[last, T_BATTERY_POWER_MAX_W] = np.nan
        trace[last, T_BATTERY_POWER_MIN_W] = np.nan
        trace[last, T_MOTOR_POWER_MAX_W] = np.nan
        trace[last, T_MOTOR_POWER_MIN_W] = np.nan
    # rolling and potential energy over the driven segments 0 .. last-1 (Eq. 2, Eq. 4)
    sc = 0.0
    ss = 0.0
    sdc = 0.0
    sds = 0.0
    for k in range(last):
        sc += cos_t[k]
        ss += sin_t[k]
        sdc += dmass[k] * cos_t[k]
        sds += dmass[k] * sin_t[k]
    acc_rolling_j, acc_potential_j = _road_energy(p[P_MASS0], p[P_CRR], ds, sc, ss, sdc, sds)
    if conv:
        # no electric drive, no engine brake: the split's identities
        acc_engine_energy_j, acc_transmission_loss_j, acc_friction_brake_j, acc_fuel_energy_j = \
            _conv_energy(acc_traction_j, acc_braking_j, fuel, inv_eta_ice, p[P_LHV])
    elif has_el and not has_ice:
        acc_electric_wheel_j = _bev_electric_wheel(acc_traction_j, acc_braking_j,
                                                   acc_friction_brake_j)
        # no engine: the battery is charged by regeneration only
        acc_regenerated_j = acc_battery_in_j
        acc_ice_charging_j = 0.0
    if has_el:
        acc_battery_throughput_j = acc_battery_out_j + acc_battery_in_j    # Eq. (33)
    acc_time_on_road_s = t
    acc_distance_driven_m = last * ds if not stalled else acc_stall_distance_m
    acc_fuel_kg = fuel
    acc_battery_energy_j = acc_battery_out_j - acc_battery_in_j
    acc_soc_final = soc
    acc_max_speed_shortfall_mps = shortfall
    acc_stalled = 1.0 if stalled else 0.0
    out[S_AERO_J] = acc_aero_j
    out[S_BATTERY_EMPTY_DISTANCE_M] = acc_battery_empty_distance_m
    out[S_BATTERY_ENERGY_J] = acc_battery_energy_j
    out[S_BATTERY_IN_J] = acc_battery_in_j
    out[S_BATTERY_LOSS_J] = acc_battery_loss_j
    out[S_BATTERY_OUT_J] = acc_battery_out_j
    out[S_BATTERY_THROUGHPUT_J] = acc_battery_throughput_j
    out[S_BRAKING_J] = acc_braking_j
    out[S_DISTANCE_DRIVEN_M] = acc_distance_driven_m
    out[S_ELECTRIC_WHEEL_J] = acc_electric_wheel_j
    out[S_ENGINE_ENERGY_J] = acc_engine_energy_j
    out[S_FRICTION_BRAKE_J] = acc_friction_brake_j
    out[S_FUEL_ENERGY_J] = acc_fuel_energy_j
    out[S_FUEL_KG] = acc_fuel_kg
    out[S_ICE_BELOW_THRESHOLD_S] = acc_ice_below_threshold_s
    out[S_ICE_CHARGING_J] = acc_ice_charging_j
    out[S_KINETIC_J] = acc_kinetic_j
    out[S_MAX_SPEED_SHORTFALL_MPS] = acc_max_speed_shortfall_mps
    out[S_MOTOR_LOSS_J] = acc_motor_loss_j
    out[S_POTENTIAL_J] = acc_potential_j
    out[S_REGENERATED_J] = acc_regenerated_j
    out[S_ROLLING_J] = acc_rolling_j
    out[S_SOC_FINAL] = acc_soc_final
    out[S_SOC_MIN] = acc_soc_min
    out[S_STALLED] = acc_stalled
    out[S_STALL_DISTANCE_M] = acc_stall_distance_m
    out[S_TIME_ON_ROAD_S] = acc_time_on_road_s
    out[S_TRACTION_J] = acc_traction_j
    out[S_TRANSMISSION_LOSS_J] = acc_transmission_loss_j


@njit(cache=True, parallel=True, error_model="numpy")
def run_batch(params, step, v_ref, sin_t, cos_t, dmass, enforce_soc):
    """:func:`run_one` for every row of ``params`` (N, N_PARAMS), in parallel; (N, N_SUMMARY)."""
    nv = params.shape[0]
    out = np.empty((nv, N_SUMMARY))
    dummy = np.empty((0, N_TRACE))
    for i in prange(nv):
        run_one(params[i], step, v_ref, sin_t, cos_t, dmass, enforce_soc, False, dummy, out[i])
    return out


@njit(cache=True, error_model="numpy")
def road_load_floor(mass_kg, crr, caero, step, v_ref, sin_t, cos_t):
    """Benchmark floor: the bare road-load loop (Eq. 2 on v_ref, no limits) [J]."""
    e = 0.0
    for k in range(v_ref.size - 1):
        v0 = v_ref[k]
        v1 = v_ref[k + 1]
        a = (v1 * v1 - v0 * v0) / (2.0 * step)
        f = mass_kg * (a + GRAVITY * (crr * cos_t[k] + sin_t[k])) + caero * 0.5 * (v0 * v0 + v1 * v1)
        if f > 0.0:
            e += f * step
    return e


@njit(cache=True, parallel=True, error_model="numpy")
def road_load_floor_batch(masses, crr, caero, step, v_ref, sin_t, cos_t):
    out = np.empty(masses.size)
    for i in prange(masses.size):
        out[i] = road_load_floor(masses[i], crr, caero, step, v_ref, sin_t, cos_t)
    return out


def numba_threads() -> int:
    """Number of threads the parallel batch uses."""
    import numba

    return numba.get_num_threads()
