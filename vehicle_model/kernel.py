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

from vehicle_model import _step as S
from vehicle_model._simd import always_inline
from vehicle_model._step import GRAVITY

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
P_AUX_ICE = 26         # auxiliaries on the engine's crank [W] (conventional truck)
P_AUX_EL = 27          # auxiliaries on the packs' bus [W] (trucks with an electric drive)
P_ENG_DRAG = 28        # motored engine's drag as a wheel force (crank side) [N]
P_TR_DRAG = 29         # driveline's load-independent loss as a wheel force [N]
P_CA1 = 30             # speed-dependent 0.5 rho CdA(v): cubic coefficients in u = v - v_lo
P_CA2 = 31
P_CA3 = 32
P_CA_VLO = 33          # ... held constant below v_lo and above v_hi [m/s]
P_CA_VHI = 34
P_ETA_N = 35           # number of points of the engine efficiency curve (Fig. 1)
P_ETA_X = 36           # start of the curve's P/P_max values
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
    "ice_below_threshold_s", "electric_wheel_j", "auxiliary_j", "engine_drag_j",
    "driveline_drag_j", "max_overspeed_mps",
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
S_AUXILIARY_J = 29
S_ENGINE_DRAG_J = 30
S_DRIVELINE_DRAG_J = 31
#: the end speed above the target at most [m/s]: > 0 only where the friction
#: brake's bound (Eq. 5, third case) cannot hold v_ref (a downhill steeper than
#: brake_decel_max_mps2 / g, or a target dropping faster than it allows)
S_MAX_OVERSPEED_MPS = 32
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


@njit(cache=True, error_model="numpy")
def drive_constants(p):
    """Limits of both drivelines from the parameter vector (Eqs. 6, 7, 11, 16).

    Returns ``(ft_ice, pw_ice, ft_el, ft_el_regen, pw_el_max, pw_el_min, pm_max, pm_min)``:
    tractive-force limits [N] and wheel power limits [W] of the engine and of the
    electric drive (regeneration: ``ft_el_regen >= 0``, ``pw_el_min <= 0``), and the
    motors' shaft power limits [W] before SoC gating. An absent driveline has zeros.
    """
    always_inline()
    has_ice = p[P_HAS_ICE] > 0.5
    has_el = p[P_HAS_EL] > 0.5
    eta_el = p[P_ETA_EL]
    x_max, x_min = S.pack_power_limits(p[P_BETA], p[P_BAT_PMAX], p[P_BAT_PCH])
    # the electric auxiliaries take their share of the packs' limits first
    aux = p[P_AUX_EL]
    pm_max, pm_min = S.motor_power_limits(x_max - aux, x_min - aux, p[P_KAPPA], p[P_EM_PMAX],
                                          p[P_EM_PREGEN])
    return (p[P_ICE_FT] if has_ice else 0.0,
            p[P_ICE_ETA] * (p[P_ICE_PMAX] - p[P_AUX_ICE]) if has_ice else 0.0,
            p[P_EM_FT] if has_el else 0.0,
            p[P_EM_FT_REGEN] if has_el else 0.0,
            eta_el * pm_max if has_el else 0.0,
            pm_min / eta_el if has_el else 0.0,
            pm_max, pm_min)


@njit(cache=True, error_model="numpy")
def finish_summary(acc, out, m0, crr, sc, ss, sdc, sds, has_ice, has_el, inv_eta_ice, lhv,
                   stalled, stall_d, distance, eta_ice, p_aux, f_tr0):
    """Write the summary ``out`` (S_* layout) from the accumulators ``acc`` (same layout).

    The terms that need no per-step work: rolling and potential energy from the road
    sums over the driven segments (Eqs. 2, 4); for a conventional truck the
    transmission loss (both directions) and fuel energy (identities of the split);
    for a battery-electric truck the electric wheel work, regenerated energy
    (= battery in) and no ICE charging; battery throughput (Eq. 33); the
    auxiliaries' energy ``P_aux t`` and the driveline's load-independent loss
    ``F_tr0 s`` (part of the transmission loss).
    Shared by both kernels (``acc`` is a lane's column of the batch kernel's buffer).
    """
    always_inline()
    for j in range(N_SUMMARY):
        out[j] = acc[j]
    out[S_ROLLING_J], out[S_POTENTIAL_J] = S.road_energy(m0, crr, sc, ss, sdc, sds)
    if has_ice and not has_el:
        out[S_TRANSMISSION_LOSS_J], out[S_FUEL_ENERGY_J] = S.conventional_energy(
            acc[S_TRACTION_J], acc[S_BRAKING_J], acc[S_FRICTION_BRAKE_J], acc[S_FUEL_KG],
            inv_eta_ice, eta_ice, lhv)
    elif has_el and not has_ice:
        out[S_ELECTRIC_WHEEL_J] = S.electric_wheel_work(acc[S_TRACTION_J], acc[S_BRAKING_J],
                                                        acc[S_FRICTION_BRAKE_J])
        out[S_REGENERATED_J] = acc[S_BATTERY_IN_J]
        out[S_ICE_CHARGING_J] = 0.0
    out[S_BATTERY_THROUGHPUT_J] = (S.battery_throughput(acc[S_BATTERY_OUT_J], acc[S_BATTERY_IN_J])
                                   if has_el else 0.0)
    out[S_BATTERY_ENERGY_J] = acc[S_BATTERY_OUT_J] - acc[S_BATTERY_IN_J]
    out[S_DISTANCE_DRIVEN_M] = distance
    out[S_AUXILIARY_J] = p_aux * acc[S_TIME_ON_ROAD_S]
    out[S_DRIVELINE_DRAG_J] = f_tr0 * distance
    out[S_TRANSMISSION_LOSS_J] = out[S_TRANSMISSION_LOSS_J] + out[S_DRIVELINE_DRAG_J]
    out[S_STALLED] = 1.0 if stalled else 0.0
    out[S_STALL_DISTANCE_M] = stall_d


@njit(cache=True, error_model="numpy")
def run_one(p, s, v_ref, sin_t, cos_t, dmass, enforce_soc, record, trace, out):
    """Simulate one vehicle over one cycle; write the summary into ``out``.

    Parameters
    ----------
    p : (N_PARAMS,) float64 parameter vector (see P_* indices).
    s : (n,) distance of the grid points [m]; segment k is ``s[k] .. s[k+1]`` (any lengths).
    v_ref : (n,) reference speed [m/s].
    sin_t, cos_t : (n,) sine/cosine of the uphill road angle of segment k.
    dmass : (n,) freight mass change carried on segment k [kg] (Eq. 4).
    enforce_soc : apply the SoC window (Eq. 15); False = relaxed (Eq. 17).
    record : write the (n, N_TRACE) trace.
    """
    n = v_ref.size
    has_ice = p[P_HAS_ICE] > 0.5
    has_el = p[P_HAS_EL] > 0.5
    hybrid = has_ice and has_el
    conv = has_ice and not has_el      # its engine/transmission/friction/fuel energies: at the end
    crr = p[P_CRR]
    ca0, ca1, ca2, ca3, ca_lo, ca_hi = (p[P_CAERO], p[P_CA1], p[P_CA2], p[P_CA3], p[P_CA_VLO],
                                        p[P_CA_VHI])
    p_aux_ice = p[P_AUX_ICE]
    p_aux_el = p[P_AUX_EL]
    f_drag = p[P_ENG_DRAG]
    f_tr0 = p[P_TR_DRAG]
    eta_ice = p[P_ICE_ETA]
    eta_el = p[P_ETA_EL]
    kappa = p[P_KAPPA]
    beta = p[P_BETA]
    cap = p[P_CAP]
    soc_lo = p[P_SOC_MIN]
    soc_hi = p[P_SOC_MAX]
    ft_ice, pw_ice, ft_el, ft_el_regen, pw_el_max, pw_el_min, pm_max, pm_min = drive_constants(p)
    p_th = p[P_ICE_PTH]
    inv_eta_ice = 1.0 / eta_ice
    inv_eta_ice_m1 = inv_eta_ice - 1.0
    inv_eta_el = 1.0 / eta_el
    inv_pmax = 1.0 / p[P_ICE_PMAX]
    lhv = p[P_LHV]
    inv_lhv = 1.0 / lhv
    p_ice_min = p[P_ICE_PMIN]
    inv_cap = 1.0 / cap
    # Fig. 1 curve and its current segment (the engine power changes slowly)
    ne = max(int(p[P_ETA_N]), 1)
    ex = p[P_ETA_X:P_ETA_X + ETA_MAX_POINTS]
    ey = p[P_ETA_Y:P_ETA_Y + ETA_MAX_POINTS]
    es = p[P_ETA_S:P_ETA_S + ETA_MAX_POINTS]
    seg_lo = seg_hi = seg_x = seg_y = seg_s = np.nan

    acc = np.zeros(N_SUMMARY)
    acc[S_STALL_DISTANCE_M] = np.nan
    acc[S_BATTERY_EMPTY_DISTANCE_M] = np.nan
    soc = p[P_SOC0]
    acc[S_SOC_MIN] = soc
    v0 = p[P_V0]
    t = 0.0
    fuel = 0.0
    shortfall = 0.0
    overspeed = 0.0
    stalled = False
    empty = False
    last = n - 1
    for k in range(n - 1):
        ds = s[k + 1] - s[k]
        inv2ds = 0.5 / ds
        m = p[P_MASS0] + dmass[k]
        caero = S.caero_at(ca0, ca1, ca2, ca3, ca_lo, ca_hi, v0)
        A = S.mass_term(m, caero, ds)
        B = S.base_force(S.road_force(m * GRAVITY, crr, cos_t[k], sin_t[k]) + f_tr0, caero, v0)
        vt = v_ref[k + 1]
        f_req = S.requested_force(A, B, v0, vt, inv2ds)
        el_trac, el_regen = S.soc_window(has_el, enforce_soc, soc, soc_lo, soc_hi)
        ft2 = ft_el if el_trac else 0.0
        pw2 = pw_el_max if el_trac else 0.0
        u = vt
        f = f_req
        vbar_req = 0.5 * (v0 + vt)
        if S.over_limit(f_req, vbar_req, ft_ice, pw_ice, ft2, pw2):
            # Eq. (5), second case: the largest v1 within Eq. (6)'s limit (Newton, from vt down)
            ok = True
            u = S.newton_start(v0, A, B, vt, ft_ice, pw_ice, ft2, pw2, inv2ds, True, True)
            for _ in range(40):
                un, bad, done = S.newton_step(v0, A, B, u, ft_ice, pw_ice, ft2, pw2, inv2ds,
                                              True, True)
                if bad:
                    ok = False
                    break
                u = un
                if done:
                    break
            if ok:
                f, ok, u = S.limited_step(v0, A, B, u, ft_ice, pw_ice, ft2, pw2, ds)
            if not ok:
                # stall: even stopping within the segment needs more force than available
                stalled = True
                acc[S_STALL_DISTANCE_M] = s[k] + S.stall_distance(v0, A, B, ft_ice, pw_ice, ft2,
                                                                    pw2, ds)
                last = k
                break
        else:
            f_min = S.braking_force_min(p[P_BRAKE_DECEL], m)
            if f_req < f_min:                      # Eq. (5), third case
                f = f_min
                u = S.braking_speed(v0, A, B, f_min, ds)
        vbar, rv, dt, a = S.kinematics(v0, u, ds, inv2ds)
        dtk = dt
        # ------------------------------------------------ split of F (Eq. 8, Section 2.3)
        fel_min = 0.0
        if el_regen and (f < 0.0 or hybrid or record):
            fel_min = S.regen_force_min(ft_el_regen, pw_el_min, rv)
        f_el, f_ice, f_fric = S.split_force(f, vbar, rv, fel_min, ft2, pw2, hybrid, has_el, eta_ice,
                                            inv_eta_ice, p_th, ft_ice)
        # ------------------------------------------------------------ engine (Eqs. 10-12)
        p_ice = 0.0
        f_eb = 0.0
        if has_ice:
            # the engine side's share of braking (drag, auxiliaries), its crank power
            f_eb, p_ice = S.engine_side(f_ice, f_fric, vbar, rv, inv_eta_ice, eta_ice, p_aux_ice,
                                        f_drag)
            f_fric = f_fric + f_eb
        mdot = 0.0
        fuel_step = 0.0
        if has_ice and (conv or p_ice > 0.0):
            pe = S.engine_fuel_power(p_ice, S.engine_power_spread(f_ice, f_eb, v0, u, inv_eta_ice,
                                                                  eta_ice),
                                     S.engine_floor(p_ice_min, f_eb))
            pn = pe * inv_pmax
            if not ((pn > seg_lo) & (pn <= seg_hi)):
                seg_lo, seg_hi, seg_x, seg_y, seg_s = S.curve_segment_line(
                    ex, ey, es, ne, S.curve_segment(ex, ne, pn))
            eta_e = S.curve_value(pn, seg_x, seg_y, seg_s)
            fs, q = S.engine_fuel_step(pe, inv_lhv, eta_e, vbar, ds)
            if conv:
                dt = S.engine_travel_time(ds, eta_e, q)       # (the step's only division)
            if p_ice > 0.0:
                fuel_step = fs
                if record:
                    mdot = S.fuel_rate(pe, inv_lhv, eta_e)
        if hybrid and S.ice_below_threshold(p_ice, p_th):
            acc[S_ICE_BELOW_THRESHOLD_S] += dt
        # ------------------------------------------------- electric chain (Eqs. 13-18, 28-32)
        p_elw = f_el * vbar
        pm = 0.0
        p_bat = 0.0
        soc_prev = soc
        if has_el:
            pm = S.motor_power(p_elw, eta_el, inv_eta_el)
            x, p_bat = S.battery_power_aux(pm, kappa, beta, p_aux_el)
            acc[S_MOTOR_LOSS_J] += S.motor_loss(pm, kappa) * dt
            acc[S_BATTERY_LOSS_J] += S.pack_loss(x, beta) * dt
            acc[S_TRANSMISSION_LOSS_J] += S.transmission_loss(pm, p_elw) * dt
            if hybrid:
                acc[S_ELECTRIC_WHEEL_J] += f_el * ds
            soc_new = S.soc_after(soc, p_bat, dt, inv_cap)
            d_out, d_in, d_reg, d_chg = S.battery_energy_flows(p_bat, dt, f < 0.0)
            acc[S_BATTERY_OUT_J] += d_out
            acc[S_BATTERY_IN_J] -= d_in
            acc[S_REGENERATED_J] -= d_reg
            acc[S_ICE_CHARGING_J] -= d_chg
            if enforce_soc and not empty and S.runs_empty(soc_new, soc_lo, p_bat):
                empty = True
                acc[S_BATTERY_EMPTY_DISTANCE_M] = s[k] + S.empty_fraction(soc, soc_new, soc_lo) * ds
            if record:
                trace[k, T_MOTOR_POWER_W] = pm
                trace[k, T_MOTOR_LOSS_W] = S.motor_loss(pm, kappa)
                trace[k, T_BATTERY_LOSS_W] = S.pack_loss(x, beta)
            soc = soc_new
            if soc < acc[S_SOC_MIN]:
                acc[S_SOC_MIN] = soc
        if hybrid:
            acc[S_TRANSMISSION_LOSS_J] += S.engine_work(f_ice, ds, inv_eta_ice_m1)
        if has_ice:
            acc[S_ENGINE_ENERGY_J] += S.crank_work(p_ice, dt)
            acc[S_ENGINE_DRAG_J] += S.engine_drag_work(f_eb, ds, eta_ice, p_aux_ice, dtk)
        # ---------------------------------------------------------- energy terms
        # (rolling and potential do not depend on the speed: from the road sums at the end)
        acc[S_AERO_J] += S.aero_work(caero * ds, v0, a, ds)
        acc[S_KINETIC_J] += S.kinetic_work(m, a, ds)
        fw = S.wheel_force(A, B, a)
        if fw >= 0.0:
            acc[S_TRACTION_J] += fw * ds
        else:
            acc[S_BRAKING_J] -= fw * ds
        acc[S_FRICTION_BRAKE_J] -= f_fric * ds
        if not conv:
            acc[S_FUEL_ENERGY_J] += fuel_step * lhv
        sf = vt - u
        if sf > shortfall:
            shortfall = sf
        if -sf > overspeed:
            overspeed = -sf
        if record:
            trace[k, T_TIME_S] = t
            trace[k, T_SPEED_MPS] = v0
            trace[k, T_ACCELERATION_MPS2] = a
            trace[k, T_MASS_KG] = m
            trace[k, T_WHEEL_FORCE_N] = fw
            trace[k, T_WHEEL_POWER_W] = fw * vbar
            trace[k, T_POWER_DEMAND_W] = f_req * vbar_req
            trace[k, T_WHEEL_POWER_MAX_W] = S.force_max(ft_ice, pw_ice, ft2, pw2, vbar) * vbar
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
        fuel += fuel_step
        t += dt
        v0 = u
        last = k + 1
    if record:
        _trace_end(trace, last, t, v0, fuel, soc, p[P_MASS0] + dmass[last])
    # rolling and potential energy over the driven segments 0 .. last-1 (Eq. 2, Eq. 4)
    sc = 0.0
    ss = 0.0
    sdc = 0.0
    sds = 0.0
    for k in range(last):
        sc, ss, sdc, sds = S.road_sums(sc, ss, sdc, sds, s[k + 1] - s[k], cos_t[k], sin_t[k],
                                       dmass[k])
    acc[S_TIME_ON_ROAD_S] = t
    acc[S_FUEL_KG] = fuel
    acc[S_SOC_FINAL] = soc
    acc[S_MAX_SPEED_SHORTFALL_MPS] = shortfall
    acc[S_MAX_OVERSPEED_MPS] = overspeed
    finish_summary(acc, out, p[P_MASS0], crr, sc, ss, sdc, sds, has_ice, has_el, inv_eta_ice,
                   lhv, stalled, acc[S_STALL_DISTANCE_M],
                   acc[S_STALL_DISTANCE_M] if stalled else s[last], eta_ice,
                   p_aux_ice + p_aux_el, f_tr0)


@njit(cache=True, error_model="numpy")
def _trace_end(trace, last, t, v0, fuel, soc, mass):
    """The trace's last driven point (state only) and NaN rows after a stall."""
    n = trace.shape[0]
    for k in range(last + 1, n):
        for j in range(N_TRACE):
            trace[k, j] = np.nan
    for j in range(N_TRACE):
        trace[last, j] = 0.0
    trace[last, T_TIME_S] = t
    trace[last, T_SPEED_MPS] = v0
    trace[last, T_FUEL_KG] = fuel
    trace[last, T_SOC] = soc
    trace[last, T_MASS_KG] = mass
    for j in (T_WHEEL_POWER_MAX_W, T_WHEEL_POWER_MIN_W, T_BATTERY_POWER_MAX_W,
              T_BATTERY_POWER_MIN_W, T_MOTOR_POWER_MAX_W, T_MOTOR_POWER_MIN_W):
        trace[last, j] = np.nan


@njit(cache=True, parallel=True, error_model="numpy")
def run_batch(params, s, v_ref, sin_t, cos_t, dmass, enforce_soc):
    """:func:`run_one` for every row of ``params`` (N, N_PARAMS), in parallel; (N, N_SUMMARY)."""
    nv = params.shape[0]
    out = np.empty((nv, N_SUMMARY))
    dummy = np.empty((0, N_TRACE))
    for i in prange(nv):
        run_one(params[i], s, v_ref, sin_t, cos_t, dmass, enforce_soc, False, dummy, out[i])
    return out


def run_batch_serial(params, s, v_ref, sin_t, cos_t, dmass, enforce_soc):
    """:func:`run_batch` on the calling thread, one :func:`run_one` call per vehicle: for one
    or two vehicles, where waking the parallel threads costs more than the run (up to
    milliseconds on a loaded machine)."""
    out = np.empty((params.shape[0], N_SUMMARY))
    dummy = np.empty((0, N_TRACE))
    for i in range(params.shape[0]):
        run_one(params[i], s, v_ref, sin_t, cos_t, dmass, enforce_soc, False, dummy, out[i])
    return out


def numba_threads() -> int:
    """Number of threads the parallel batch uses."""
    import numba

    return numba.get_num_threads()
