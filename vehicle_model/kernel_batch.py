"""Batched kernel: :func:`kernel.run_one` for many vehicles, vectorised across vehicles.

The model is sequential in distance (the speed at ``s_k+1`` depends on
``s_k``), but independent across vehicles. :func:`run_batch_fast` therefore
processes the vehicles in blocks of ``LANES`` "lanes", block-major: for one
block it loops over all grid points and, at each point, advances every lane
of the block by one segment. The lane state and accumulators live in small
struct-of-arrays buffers (``(field, lane)``, L1-resident) and each step is
split into

A. a branch-free lane loop: road load, requested force, Eq. (6) check,
   braking clamp test (SIMD across lanes);
B. a scalar fix-up over the lanes that are power/torque-limited (the Newton
   solve of ``run_one``), braking-clamped or stalled;
C. a branch-free lane loop: split of F (Eq. 8, hybrid rule), engine and fuel
   (Fig. 1 interpolation by selects), electric chain, SoC, empty detection
   and every accumulation (SIMD across lanes).

Every lane performs the same floating-point operations in the same order as
``run_one`` (no fastmath, so no reassociation and no FMA contraction), so the
summaries are bit-identical to ``run_one``'s; ``tests/test_kernel_batch.py``
checks this. Blocks run in parallel (``prange``). The block body is compiled
in three variants (conventional-only, battery-electric-only and general, for
hybrids or mixed blocks), chosen per block from the parameter flags.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from vehicle_model import kernel as K
from vehicle_model.kernel import (
    ETA_MAX_POINTS,
    GRAVITY,
    N_SUMMARY,
    P_BETA,
    P_BRAKE_DECEL,
    P_CAERO,
    P_CAP,
    P_CRR,
    P_EM_FT,
    P_EM_FT_REGEN,
    P_EM_PMAX,
    P_EM_PREGEN,
    P_ETA_EL,
    P_ETA_N,
    P_ETA_S,
    P_ETA_X,
    P_ETA_Y,
    P_HAS_EL,
    P_HAS_ICE,
    P_ICE_ETA,
    P_ICE_FT,
    P_ICE_PMAX,
    P_ICE_PMIN,
    P_ICE_PTH,
    P_KAPPA,
    P_LHV,
    P_MASS0,
    P_SOC0,
    P_SOC_MAX,
    P_SOC_MIN,
    P_V0,
    S_AERO_J,
    S_BATTERY_EMPTY_DISTANCE_M,
    S_BATTERY_ENERGY_J,
    S_BATTERY_IN_J,
    S_BATTERY_LOSS_J,
    S_BATTERY_OUT_J,
    S_BATTERY_THROUGHPUT_J,
    S_BRAKING_J,
    S_DISTANCE_DRIVEN_M,
    S_ELECTRIC_WHEEL_J,
    S_ENGINE_ENERGY_J,
    S_FRICTION_BRAKE_J,
    S_FUEL_ENERGY_J,
    S_FUEL_KG,
    S_ICE_BELOW_THRESHOLD_S,
    S_ICE_CHARGING_J,
    S_KINETIC_J,
    S_MAX_SPEED_SHORTFALL_MPS,
    S_MOTOR_LOSS_J,
    S_POTENTIAL_J,
    S_REGENERATED_J,
    S_ROLLING_J,
    S_SOC_FINAL,
    S_SOC_MIN,
    S_STALL_DISTANCE_M,
    S_STALLED,
    S_TIME_ON_ROAD_S,
    S_TRACTION_J,
    S_TRANSMISSION_LOSS_J,
    _force_max,
    _x_limits,
)

LANES = 16         # vehicles per block (run-time value for the compiled code, see below)
LMAX = 16          # row stride of the block buffer (compile-time): LANES <= LMAX


# All per-block data live in ONE (N_ROWS, LMAX) buffer `w`, row = field, column = lane.
# One base pointer and a constant row stride let LLVM prove the lane loops free of
# aliasing (no run-time checks), so it vectorises them.
C_MASS0 = 0
C_CRR = 1
C_CAERO = 2
C_BRAKE = 3
C_HI = 4
C_HE = 5
C_PW_ICE = 6
C_FT_ICE = 7
C_ETA_ICE = 8
C_INV_ETA_ICE = 9
C_LHV = 10
C_INV_LHV = 11
C_INV_PMAX = 12
C_PICE_MIN = 13
C_PTH = 14
C_KAPPA = 15
C_BETA = 16
C_CAP = 17
C_SOC_LO = 18
C_SOC_HI = 19
C_PW_EL_MAX = 20
C_PW_EL_MIN = 21
C_FT_EL = 22
C_FT_EL_REGEN = 23
C_ETA_EL = 24
C_INV_ETA_EL = 25
C_ETA_X0 = 26
C_ETA_Y0 = 27
C_ETA_XN = 28
C_ETA_YN = 29
X_V0 = 30
X_SOC = 31
X_SOC_MIN = 32
X_T = 33
X_FUEL = 34
X_SHORT = 35
X_EMPTY = 36
X_EMPTY_D = 37
X_AERO = 38
X_BAT_IN = 39
X_BAT_LOSS = 40
X_BAT_OUT = 41
X_THROUGH = 42
X_BRAKING = 43
X_EL_WHEEL = 44
X_ENGINE = 45
X_FRICTION = 46
X_FUEL_E = 47
X_ICE_BELOW = 48
X_ICE_CHG = 49
X_KINETIC = 50
X_MOTOR_LOSS = 51
X_POTENTIAL = 52
X_REGEN = 53
X_ROLLING = 54
X_TRACTION = 55
X_TRANS_LOSS = 56
X_A = 57
X_B = 58
X_FREQ = 59
X_FT2 = 60
X_PW2 = 61
X_REGEN_OK = 62
X_FIX = 63
X_U = 64
X_F = 65
X_M = 66
X_DONE = 67
X_VBAR = 68
X_DT = 69
X_FEL = 70
X_FICE = 71
X_FFRIC = 72
X_PICE = 73
X_PE = 74
X_PN = 75
X_XS = 76
X_YS = 77
X_SS = 78
X_XH = 79
R_EX = 80          # efficiency curve: x, y, slope of each segment (ETA_MAX_POINTS rows each)
R_EY = R_EX + ETA_MAX_POINTS
R_ES = R_EY + ETA_MAX_POINTS
N_ROWS = R_ES + ETA_MAX_POINTS


@njit(cache=True, inline="always", error_model="numpy")
def _finish(w, l, k, ds, stalled, stall_d, n, out_row):
    """Write lane ``l``'s summary exactly as the end of ``run_one`` does."""
    last = k if stalled else n - 1
    soc = w[X_SOC, l]
    out_row[S_AERO_J] = w[X_AERO, l]
    out_row[S_BATTERY_EMPTY_DISTANCE_M] = w[X_EMPTY_D, l]
    out_row[S_BATTERY_ENERGY_J] = w[X_BAT_OUT, l] - w[X_BAT_IN, l]
    out_row[S_BATTERY_IN_J] = w[X_BAT_IN, l]
    out_row[S_BATTERY_LOSS_J] = w[X_BAT_LOSS, l]
    out_row[S_BATTERY_OUT_J] = w[X_BAT_OUT, l]
    out_row[S_BATTERY_THROUGHPUT_J] = w[X_THROUGH, l]
    out_row[S_BRAKING_J] = w[X_BRAKING, l]
    out_row[S_DISTANCE_DRIVEN_M] = stall_d if stalled else last * ds
    out_row[S_ELECTRIC_WHEEL_J] = w[X_EL_WHEEL, l]
    out_row[S_ENGINE_ENERGY_J] = w[X_ENGINE, l]
    out_row[S_FRICTION_BRAKE_J] = w[X_FRICTION, l]
    out_row[S_FUEL_ENERGY_J] = w[X_FUEL_E, l]
    out_row[S_FUEL_KG] = w[X_FUEL, l]
    out_row[S_ICE_BELOW_THRESHOLD_S] = w[X_ICE_BELOW, l]
    out_row[S_ICE_CHARGING_J] = w[X_ICE_CHG, l]
    out_row[S_KINETIC_J] = w[X_KINETIC, l]
    out_row[S_MAX_SPEED_SHORTFALL_MPS] = w[X_SHORT, l]
    out_row[S_MOTOR_LOSS_J] = w[X_MOTOR_LOSS, l]
    out_row[S_POTENTIAL_J] = w[X_POTENTIAL, l]
    out_row[S_REGENERATED_J] = w[X_REGEN, l]
    out_row[S_ROLLING_J] = w[X_ROLLING, l]
    out_row[S_SOC_FINAL] = soc
    out_row[S_SOC_MIN] = w[X_SOC_MIN, l]
    out_row[S_STALLED] = 1.0 if stalled else 0.0
    out_row[S_STALL_DISTANCE_M] = stall_d
    out_row[S_TIME_ON_ROAD_S] = w[X_T, l]
    out_row[S_TRACTION_J] = w[X_TRACTION, l]
    out_row[S_TRANSMISSION_LOSS_J] = w[X_TRANS_LOSS, l]


@njit(cache=True, inline="always", error_model="numpy")
def _block(params, i0, nl, L, ds, v_ref, sin_t, cos_t, dmass, enforce_soc, out, ICE, EL, GEN):
    """Simulate vehicles ``i0 .. i0+nl-1`` (``nl <= L <= LMAX``) over the cycle.

    ``ICE``, ``EL``, ``GEN`` are constants of the caller: conventional-only
    (True, False, False), battery-electric-only (False, True, False) or the
    general case (GEN True: per-lane flags, hybrids, mixed blocks).
    Lane loops load every operand unconditionally and select (no conditional
    loads, no inner loops), so that LLVM if-converts and vectorises them.
    """
    n = v_ref.size
    inv2ds = 0.5 / ds
    w = np.zeros((N_ROWS, LMAX))
    for l in range(L):
        p = params[i0 + (l if l < nl else nl - 1)]      # pad lanes repeat the last vehicle
        has_ice = p[P_HAS_ICE] > 0.5
        has_el = p[P_HAS_EL] > 0.5
        eta_ice = p[P_ICE_ETA]
        eta_el = p[P_ETA_EL]
        kappa = p[P_KAPPA]
        x_max, x_min = _x_limits(p)
        pm_max = x_max / (1.0 + kappa)
        if pm_max > p[P_EM_PMAX]:
            pm_max = p[P_EM_PMAX]
        pm_min = x_min / (1.0 - kappa)
        if pm_min < -p[P_EM_PREGEN]:
            pm_min = -p[P_EM_PREGEN]
        w[C_MASS0, l] = p[P_MASS0]
        w[C_CRR, l] = p[P_CRR]
        w[C_CAERO, l] = p[P_CAERO]
        w[C_BRAKE, l] = p[P_BRAKE_DECEL]
        w[C_HI, l] = 1.0 if has_ice else 0.0
        w[C_HE, l] = 1.0 if has_el else 0.0
        w[C_PW_ICE, l] = eta_ice * p[P_ICE_PMAX] if has_ice else 0.0
        w[C_FT_ICE, l] = p[P_ICE_FT] if has_ice else 0.0
        w[C_ETA_ICE, l] = eta_ice
        w[C_INV_ETA_ICE, l] = 1.0 / eta_ice
        w[C_LHV, l] = p[P_LHV]
        w[C_INV_LHV, l] = 1.0 / p[P_LHV]
        w[C_INV_PMAX, l] = 1.0 / p[P_ICE_PMAX]
        w[C_PICE_MIN, l] = p[P_ICE_PMIN]
        w[C_PTH, l] = p[P_ICE_PTH]
        w[C_KAPPA, l] = kappa
        w[C_BETA, l] = p[P_BETA]
        w[C_CAP, l] = p[P_CAP]
        w[C_SOC_LO, l] = p[P_SOC_MIN]
        w[C_SOC_HI, l] = p[P_SOC_MAX]
        w[C_PW_EL_MAX, l] = eta_el * pm_max if has_el else 0.0
        w[C_PW_EL_MIN, l] = pm_min / eta_el if has_el else 0.0
        w[C_FT_EL, l] = p[P_EM_FT] if has_el else 0.0
        w[C_FT_EL_REGEN, l] = p[P_EM_FT_REGEN] if has_el else 0.0
        w[C_ETA_EL, l] = eta_el
        w[C_INV_ETA_EL, l] = 1.0 / eta_el
        ne = int(p[P_ETA_N])
        if ne < 1:
            ne = 1
        w[C_ETA_X0, l] = p[P_ETA_X]
        w[C_ETA_Y0, l] = p[P_ETA_Y]
        w[C_ETA_XN, l] = p[P_ETA_X + ne - 1]
        w[C_ETA_YN, l] = p[P_ETA_Y + ne - 1]
        for j in range(ETA_MAX_POINTS):
            if j < ne - 1:
                w[R_EX + j, l] = p[P_ETA_X + j]
                w[R_EY + j, l] = p[P_ETA_Y + j]
                w[R_ES + j, l] = p[P_ETA_S + j]
            else:
                w[R_EX + j, l] = np.inf       # never selected: segments are 0 .. ne-2
        w[X_XS, l] = w[R_EX, l]                 # Fig. 1 segment 1 (points 0 .. 1)
        w[X_XH, l] = w[R_EX + 1, l]
        w[X_YS, l] = w[R_EY, l]
        w[X_SS, l] = w[R_ES, l]
        soc0 = p[P_SOC0]
        w[X_SOC, l] = soc0
        w[X_SOC_MIN, l] = soc0
        w[X_V0, l] = p[P_V0]
        w[X_EMPTY_D, l] = np.nan
    ndone = 0
    for k in range(n - 1):
        dmk = dmass[k]
        ck = cos_t[k]
        sk = sin_t[k]
        vt = v_ref[k + 1]
        # ------------------------------------------- phase A: requested force, Eq. (6) check
        nfix = 0
        for l in range(L):
            v0 = w[X_V0, l]
            soc = w[X_SOC, l]
            caero = w[C_CAERO, l]
            ft_ice = w[C_FT_ICE, l]
            pw_ice = w[C_PW_ICE, l]
            crr = w[C_CRR, l]
            brake = w[C_BRAKE, l]
            m = w[C_MASS0, l] + dmk
            f_rg = m * GRAVITY * (crr * ck + sk)
            A = m + caero * ds
            B = f_rg + caero * v0 * v0
            a_req = (vt * vt - v0 * v0) * inv2ds
            f_req = A * a_req + B
            vbar_req = 0.5 * (v0 + vt)
            over1 = (f_req > ft_ice) | (f_req * vbar_req > pw_ice)
            ft2 = 0.0
            pw2 = 0.0
            el_regen = False
            over = over1
            if EL:
                he = (w[C_HE, l] > 0.5) if GEN else True
                soc_lo = w[C_SOC_LO, l]
                soc_hi = w[C_SOC_HI, l]
                ft_el = w[C_FT_EL, l]
                pw_el_max = w[C_PW_EL_MAX, l]
                el_trac = he & ((not enforce_soc) | (soc > soc_lo))
                el_regen = he & ((not enforce_soc) | (soc < soc_hi))
                ft2 = ft_el if el_trac else 0.0
                pw2 = pw_el_max if el_trac else 0.0
                over2 = (f_req > ft2) | (f_req * vbar_req > pw2)
                if GEN:
                    over3 = f_req > _force_max(ft_ice, pw_ice, ft2, pw2, vbar_req)
                    over = over1 if pw2 == 0.0 else (over2 if pw_ice == 0.0 else over3)
                else:
                    over = over1 if pw2 == 0.0 else over2
            f_min = -brake * m
            fix = over | (f_req < f_min)
            w[X_A, l] = A
            w[X_B, l] = B
            w[X_FREQ, l] = f_req
            w[X_FT2, l] = ft2
            w[X_PW2, l] = pw2
            w[X_REGEN_OK, l] = 1.0 if el_regen else 0.0
            w[X_FIX, l] = 1.0 if fix else 0.0
            w[X_M, l] = m
            w[X_U, l] = vt
            w[X_F, l] = f_req
            nfix += 1 if fix else 0
        # ------------------------------- phase B: scalar fix-up (limits, braking clamp, stall)
        if nfix > 0:
            for l in range(L):
                if w[X_FIX, l] == 0.0 or w[X_DONE, l] != 0.0:
                    continue
                v0 = w[X_V0, l]
                A = w[X_A, l]
                B = w[X_B, l]
                f_req = w[X_FREQ, l]
                ft2 = w[X_FT2, l]
                pw2 = w[X_PW2, l]
                ft_ice = w[C_FT_ICE, l]
                pw_ice = w[C_PW_ICE, l]
                m = w[X_M, l]
                u = vt
                f = f_req
                vbar_req = 0.5 * (v0 + vt)
                if pw2 == 0.0:
                    over = f_req > ft_ice or f_req * vbar_req > pw_ice
                elif pw_ice == 0.0:
                    over = f_req > ft2 or f_req * vbar_req > pw2
                else:
                    over = f_req > _force_max(ft_ice, pw_ice, ft2, pw2, vbar_req)
                if over:
                    # Eq. (5), second case: exactly run_one's Newton solve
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
                        vb = 0.5 * v0
                        f = _force_max(ft_ice, pw_ice, ft2, pw2, vb) if vb > 0 else ft_ice + ft2
                        a = (f - B) / A
                        dstop = 0.0
                        if a < 0.0:
                            dstop = v0 * v0 / (-2.0 * a)
                            if dstop > ds:
                                dstop = ds
                        if l < nl:
                            _finish(w, l, k, ds, True, k * ds + dstop, n, out[i0 + l])
                        w[X_DONE, l] = 1.0
                        ndone += 1
                        u = vt                   # the lane keeps running, harmlessly, unused
                        f = f_req
                else:
                    f_min = -w[C_BRAKE, l] * m
                    if f_req < f_min:            # Eq. (5), third case
                        f = f_min
                        a = (f - B) / A
                        u2 = v0 * v0 + 2.0 * a * ds
                        u = np.sqrt(u2) if u2 > 0.0 else 0.0
                w[X_U, l] = u
                w[X_F, l] = f
            if ndone == L:
                return
        # ------------------------------------ phase C1: split of F (Eq. 8), engine power
        nseg = 0
        for l in range(L):
            v0 = w[X_V0, l]
            u = w[X_U, l]
            f = w[X_F, l]
            vbar = 0.5 * (v0 + u)
            dt = ds / vbar
            pos = f >= 0.0
            if GEN:
                hi = w[C_HI, l] > 0.5
                he = w[C_HE, l] > 0.5
            else:
                hi = ICE
                he = EL
            hybrid = hi & he
            if EL:
                el_regen = w[X_REGEN_OK, l] > 0.5
                ft2 = w[X_FT2, l]
                pw2 = w[X_PW2, l]
                pw_el_min = w[C_PW_EL_MIN, l]
                fm0 = -w[C_FT_EL_REGEN, l]
                fm1 = pw_el_min / vbar if pw_el_min > fm0 * vbar else fm0
                fel_min = fm1 if (el_regen & ((f < 0.0) | hybrid)) else 0.0
                if GEN:
                    eta_ice = w[C_ETA_ICE, l]
                    p_th = w[C_PTH, l]
                    ft_ice = w[C_FT_ICE, l]
                    fel_max = pw2 / vbar if pw2 < ft2 * vbar else ft2
                    fel_h = f if f < fel_max else fel_max
                    f_el_p = fel_h if hybrid else (f if he else 0.0)
                    f_ice_p = f - f_el_p
                    p_ice_h = f_ice_p * vbar / eta_ice
                    f_ice_th = p_th * eta_ice / vbar
                    f_ice_th = ft_ice if f_ice_th > ft_ice else f_ice_th
                    f_el_new = f - f_ice_th
                    f_el_new = fel_min if f_el_new < fel_min else f_el_new
                    hyb_on = hybrid & (f_ice_p > 0.0)
                    apply = hyb_on & (p_ice_h < p_th) & (f_el_new < f_el_p)
                    f_el_p2 = f_el_new if apply else f_el_p
                    f_ice_p2 = (f - f_el_p2) if apply else f_ice_p
                    f_ice_p3 = 0.0 if ((not hyb_on) & (f_ice_p2 < 0.0)) else f_ice_p2
                else:
                    f_el_p2 = f
                    f_ice_p = f - f_el_p2
                    f_ice_p3 = 0.0 if f_ice_p < 0.0 else f_ice_p
                f_el_n = f if f > fel_min else fel_min
            else:
                f_el_p2 = 0.0
                f_ice_p = f - 0.0
                f_ice_p3 = 0.0 if f_ice_p < 0.0 else f_ice_p
                f_el_n = f if f > 0.0 else 0.0
            f_el = f_el_p2 if pos else f_el_n
            f_ice = f_ice_p3 if pos else 0.0
            f_fric = 0.0 if pos else f - f_el_n
            w[X_VBAR, l] = vbar
            w[X_DT, l] = dt
            w[X_FEL, l] = f_el
            w[X_FICE, l] = f_ice
            w[X_FFRIC, l] = f_fric
            if ICE:
                inv_eta_ice = w[C_INV_ETA_ICE, l]
                pmin = w[C_PICE_MIN, l]
                inv_pmax = w[C_INV_PMAX, l]
                p_ice_c = f_ice * vbar * inv_eta_ice
                p_ice = (p_ice_c if hi else 0.0) if GEN else p_ice_c
                pe = p_ice if p_ice > pmin else pmin
                pn = pe * inv_pmax
                x0 = w[C_ETA_X0, l]
                xn = w[C_ETA_XN, l]
                xl = w[X_XS, l]
                xh = w[X_XH, l]
                w[X_PICE, l] = p_ice
                w[X_PE, l] = pe
                w[X_PN, l] = pn
                # the engine power changes slowly: last step's Fig. 1 segment usually holds
                miss = (pn > x0) & (pn < xn) & (not ((pn > xl) & (pn <= xh)))
                nseg += 1 if miss else 0
        # ------------ phase C2: scalar search of the Fig. 1 segment where it changed
        if ICE and nseg > 0:
            for l in range(L):
                pn = w[X_PN, l]
                if not (pn > w[C_ETA_X0, l] and pn < w[C_ETA_XN, l]):
                    continue
                if w[X_XS, l] < pn <= w[X_XH, l]:
                    continue
                i = 1
                while pn > w[R_EX + i, l]:
                    i += 1
                w[X_XS, l] = w[R_EX + i - 1, l]
                w[X_XH, l] = w[R_EX + i, l]
                w[X_YS, l] = w[R_EY + i - 1, l]
                w[X_SS, l] = w[R_ES + i - 1, l]
        # -------------------- phase C3: fuel, electric chain, SoC, all accumulations
        fk = float(k)
        for l in range(L):
            v0 = w[X_V0, l]
            u = w[X_U, l]
            f = w[X_F, l]
            m = w[X_M, l]
            A = w[X_A, l]
            B = w[X_B, l]
            vbar = w[X_VBAR, l]
            dt = w[X_DT, l]
            f_el = w[X_FEL, l]
            f_ice = w[X_FICE, l]
            f_fric = w[X_FFRIC, l]
            caero = w[C_CAERO, l]
            crr = w[C_CRR, l]
            lhv = w[C_LHV, l]
            a = (u * u - v0 * v0) * inv2ds
            if GEN:
                hi = w[C_HI, l] > 0.5
                he = w[C_HE, l] > 0.5
            else:
                hi = ICE
                he = EL
            hybrid = hi & he
            mdot = 0.0
            if ICE:
                p_ice = w[X_PICE, l]
                pe = w[X_PE, l]
                pn = w[X_PN, l]
                xs = w[X_XS, l]
                ys = w[X_YS, l]
                ss = w[X_SS, l]
                x0 = w[C_ETA_X0, l]
                y0 = w[C_ETA_Y0, l]
                xn = w[C_ETA_XN, l]
                yn = w[C_ETA_YN, l]
                inv_lhv = w[C_INV_LHV, l]
                eta_i = ys + (pn - xs) * ss
                eta_e = y0 if pn <= x0 else (yn if pn >= xn else eta_i)
                mdot_c = pe * inv_lhv / eta_e
                mdot = mdot_c if (hi & (p_ice > 0.0)) else 0.0
                if GEN:
                    p_th = w[C_PTH, l]
                    below = hybrid & (p_ice > 0.0) & (p_ice < p_th * (1.0 - 1e-9))
                    w[X_ICE_BELOW, l] += dt if below else 0.0
            if EL:
                eta_el = w[C_ETA_EL, l]
                inv_eta_el = w[C_INV_ETA_EL, l]
                kappa = w[C_KAPPA, l]
                beta = w[C_BETA, l]
                cap = w[C_CAP, l]
                soc_lo = w[C_SOC_LO, l]
                soc = w[X_SOC, l]
                empty = w[X_EMPTY, l]
                empty_d = w[X_EMPTY_D, l]
                smin = w[X_SOC_MIN, l]
                p_elw = f_el * vbar
                pm = p_elw * inv_eta_el if p_elw >= 0.0 else p_elw * eta_el     # Eq. (13)
                apm = abs(pm)
                x = pm + kappa * apm                                             # Eqs. (14), (31)
                p_bat = x + beta * x * x                                         # Eq. (28)
                d_motor = kappa * apm * dt
                d_bloss = beta * x * x * dt
                d_trans = abs(pm - p_elw) * dt
                d_elw = f_el * ds
                soc_new = soc - p_bat * dt / cap                                 # Eq. (18)
                e_bat = p_bat * dt
                dis = p_bat >= 0.0
                d_out = e_bat if dis else 0.0
                d_in = 0.0 if dis else e_bat
                d_reg = e_bat if ((not dis) & (f < 0.0)) else 0.0
                d_chg = e_bat if ((not dis) & (not (f < 0.0))) else 0.0
                d_thr = abs(p_bat) * dt
                empty_now = (enforce_soc & (empty == 0.0) & (soc_new <= soc_lo) & (p_bat > 0.0))
                frac = (soc - soc_lo) / (soc - soc_new)
                if GEN:
                    w[X_MOTOR_LOSS, l] += d_motor if he else 0.0
                    w[X_BAT_LOSS, l] += d_bloss if he else 0.0
                    w[X_TRANS_LOSS, l] += d_trans if he else 0.0
                    w[X_EL_WHEEL, l] += d_elw if he else 0.0
                    w[X_BAT_OUT, l] += d_out if he else 0.0
                    w[X_BAT_IN, l] -= d_in if he else 0.0
                    w[X_REGEN, l] -= d_reg if he else 0.0
                    w[X_ICE_CHG, l] -= d_chg if he else 0.0
                    w[X_THROUGH, l] += d_thr if he else 0.0
                    empty_now = empty_now & he
                    soc_n = soc_new if he else soc
                else:
                    w[X_MOTOR_LOSS, l] += d_motor
                    w[X_BAT_LOSS, l] += d_bloss
                    w[X_TRANS_LOSS, l] += d_trans
                    w[X_EL_WHEEL, l] += d_elw
                    w[X_BAT_OUT, l] += d_out
                    w[X_BAT_IN, l] -= d_in
                    w[X_REGEN, l] -= d_reg
                    w[X_ICE_CHG, l] -= d_chg
                    w[X_THROUGH, l] += d_thr
                    soc_n = soc_new
                w[X_EMPTY_D, l] = (fk + frac) * ds if empty_now else empty_d
                w[X_EMPTY, l] = 1.0 if empty_now else empty
                w[X_SOC, l] = soc_n
                w[X_SOC_MIN, l] = soc_n if soc_n < smin else smin
            if ICE:
                inv_eta_ice = w[C_INV_ETA_ICE, l]
                d_ti = f_ice * ds * (inv_eta_ice - 1.0)
                d_eng = f_ice * ds * inv_eta_ice
                if GEN:
                    w[X_TRANS_LOSS, l] += d_ti if hi else 0.0
                    w[X_ENGINE, l] += d_eng if hi else 0.0
                else:
                    w[X_TRANS_LOSS, l] += d_ti
                    w[X_ENGINE, l] += d_eng
            # ------------------------------------------------ energy terms
            w[X_AERO, l] += caero * ds * (v0 * v0 + a * ds)
            w[X_ROLLING, l] += m * GRAVITY * crr * ck * ds
            w[X_POTENTIAL, l] += m * GRAVITY * sk * ds
            w[X_KINETIC, l] += m * a * ds
            fw = A * a + B
            fwp = fw >= 0.0
            w[X_TRACTION, l] += fw * ds if fwp else 0.0
            w[X_BRAKING, l] -= 0.0 if fwp else fw * ds
            w[X_FRICTION, l] -= f_fric * ds
            w[X_FUEL_E, l] += mdot * dt * lhv
            sf = vt - u
            sh = w[X_SHORT, l]
            w[X_SHORT, l] = sf if sf > sh else sh
            w[X_FUEL, l] += mdot * dt
            w[X_T, l] += dt
            w[X_V0, l] = u
    for l in range(nl):
        if w[X_DONE, l] == 0.0:
            _finish(w, l, n - 1, ds, False, np.nan, n, out[i0 + l])


@njit(cache=True, error_model="numpy")
def _block_conv(params, i0, nl, L, ds, v_ref, sin_t, cos_t, dmass, enforce_soc, out):
    _block(params, i0, nl, L, ds, v_ref, sin_t, cos_t, dmass, enforce_soc, out, True, False, False)


@njit(cache=True, error_model="numpy")
def _block_bev(params, i0, nl, L, ds, v_ref, sin_t, cos_t, dmass, enforce_soc, out):
    _block(params, i0, nl, L, ds, v_ref, sin_t, cos_t, dmass, enforce_soc, out, False, True, False)


@njit(cache=True, error_model="numpy")
def _block_gen(params, i0, nl, L, ds, v_ref, sin_t, cos_t, dmass, enforce_soc, out):
    _block(params, i0, nl, L, ds, v_ref, sin_t, cos_t, dmass, enforce_soc, out, True, True, True)


@njit(cache=True, parallel=True, error_model="numpy")
def _run_batch_fast(params, step, v_ref, sin_t, cos_t, dmass, enforce_soc, lanes):
    """Same result as :func:`kernel.run_batch` (bit-identical), vectorised across vehicles."""
    nv = params.shape[0]
    out = np.empty((nv, N_SUMMARY))
    nblocks = (nv + lanes - 1) // lanes
    for b in prange(nblocks):
        i0 = b * lanes
        nl = min(lanes, nv - i0)
        conv = True
        bev = True
        for l in range(nl):
            hi = params[i0 + l, P_HAS_ICE] > 0.5
            he = params[i0 + l, P_HAS_EL] > 0.5
            conv = conv and hi and not he
            bev = bev and he and not hi
        if conv:
            _block_conv(params, i0, nl, lanes, step, v_ref, sin_t, cos_t, dmass, enforce_soc, out)
        elif bev:
            _block_bev(params, i0, nl, lanes, step, v_ref, sin_t, cos_t, dmass, enforce_soc, out)
        else:
            _block_gen(params, i0, nl, lanes, step, v_ref, sin_t, cos_t, dmass, enforce_soc, out)
    return out


def run_batch_fast(params, step, v_ref, sin_t, cos_t, dmass, enforce_soc, lanes=LANES):
    """Same result as :func:`kernel.run_batch` (bit-identical), vectorised across vehicles.

    ``lanes`` is passed to the compiled code as a run-time value on purpose: with a
    compile-time trip count LLVM fully unrolls the lane loops before its loop
    vectoriser runs, and the unrolled scalar code is not SLP-vectorised.
    """
    params = np.ascontiguousarray(params, dtype=np.float64)
    if params.shape[0] < 3 and lanes == LANES:
        # one or two vehicles: the scalar run_one per vehicle is cheaper than a padded block
        return K.run_batch(params, float(step), v_ref, sin_t, cos_t, dmass, bool(enforce_soc))
    if not 1 <= lanes <= LMAX:
        raise ValueError(f"lanes must be within 1 .. {LMAX}")
    lanes = min(int(lanes), 4 * ((params.shape[0] + 3) // 4))    # no needless padding
    return _run_batch_fast(params, float(step), v_ref,
                           sin_t, cos_t, dmass, bool(enforce_soc), int(lanes))
