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
B. where any lane is power/torque-limited: the limited lanes are compacted
   and run_one's Newton solve runs on them as a masked SIMD loop (it iterates
   while any lane is unfinished; a finished lane is frozen by selects, so each
   lane does exactly run_one's iteration sequence), then the force on the
   limit; the braking clamp (SIMD, where needed) and stalls (scalar, rare);
C. one branch-free lane loop: split of F (Eq. 8, hybrid rule), engine and fuel
   (Fig. 1 interpolation on last step's segment, by selects), electric chain,
   SoC, empty detection and every accumulation (SIMD across lanes), followed
   by scalar fix-ups for the rare lanes whose Fig. 1 segment changed (their
   fuel of the step is added there) or whose battery just ran empty.

The mass terms (m, m g, m g f_r, A, braking force) are recomputed only where
the freight mass changes (the same operands give the same values).

Summary terms that need no per-step work are set in :func:`_finish`, with the
same formulas as the end of ``run_one``: rolling and potential energy from the
road sums of :func:`road_prefix` (they do not depend on the speed), battery
throughput = out + in; for a conventional lane engine, transmission loss,
friction brake and fuel energy (identities of the split), for a
battery-electric lane the electric wheel work, regenerated energy (= battery
in) and ICE charging (0). (Rows X_ROLLING, X_POTENTIAL, X_THROUGH are unused.)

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
    _bev_electric_wheel,
    _conv_energy,
    _force_max,
    _road_energy,
    _x_limits,
)

LANES = 32         # vehicles per block (run-time value for the compiled code, see below)
LMAX = 32          # row stride of the block buffer (compile-time): LANES <= LMAX


# All per-block data live in ONE (N_ROWS, LMAX) buffer `w`, row = field, column = lane.
# One base pointer and a constant row stride let LLVM prove the lane loops free of
# aliasing (no run-time checks), so it vectorises them.
C_MASS0 = 0       # lane constants (C_*)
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
C_CAERO_DS = 30   # caero * ds
C_INV_ETA_ICE_M1 = 31 # 1 / eta_ice - 1
X_V0 = 32         # lane state and accumulators
X_SOC = 33
X_SOC_MIN = 34
X_T = 35
X_FUEL = 36
X_SHORT = 37
X_EMPTY = 38
X_EMPTY_D = 39
X_AERO = 40
X_BAT_IN = 41
X_BAT_LOSS = 42
X_BAT_OUT = 43
X_THROUGH = 44
X_BRAKING = 45
X_EL_WHEEL = 46
X_ENGINE = 47
X_FRICTION = 48
X_FUEL_E = 49
X_ICE_BELOW = 50
X_ICE_CHG = 51
X_KINETIC = 52
X_MOTOR_LOSS = 53
X_POTENTIAL = 54
X_REGEN = 55
X_ROLLING = 56
X_TRACTION = 57
X_TRANS_LOSS = 58
X_M = 59          # mass terms of the current segment, updated where the freight mass changes
X_MG = 60
X_MGCRR = 61
X_A = 62
X_FMIN = 63
X_B = 64          # phase A -> B -> C
X_FT2 = 65
X_PW2 = 66
X_REGEN_OK = 67
X_FIX = 68
X_OVER = 69
X_U = 70
X_F = 71
X_DONE = 72
X_ACT = 73        # phase B: Newton still iterating, solve ok so far, stall on this segment
X_OK = 74
X_STALL = 75
X_DT = 76         # phase C -> its deferred fix-ups (Fig. 1 segment change, battery empty)
X_PICE = 77
X_PE = 78
X_PN = 79
X_MISS = 80
X_SOC_PREV = 81
X_EMPTY_NOW = 82
X_XS = 83         # the lane's current Fig. 1 segment
X_YS = 84
X_SS = 85
X_XH = 86
Y_IDX = 87         # phase B, compacted: lane index of the j-th limited lane, its Newton state
Y_LIVE = 88
Y_V0 = 89
Y_A = 90
Y_B = 91
Y_U = 92
Y_F = 93
Y_FT1 = 94
Y_PW1 = 95
Y_FT2 = 96
Y_PW2 = 97
Y_ACT = 98
Y_OK = 99
Y_STALL = 100
R_EX = 101          # efficiency curve: x, y, slope of each segment (ETA_MAX_POINTS rows each)
R_EY = R_EX + ETA_MAX_POINTS
R_ES = R_EY + ETA_MAX_POINTS
N_ROWS = R_ES + ETA_MAX_POINTS


@njit(cache=True, error_model="numpy")
def road_prefix(sin_t, cos_t, dmass):
    """(4, n): sums over segments 0 .. j-1 of cos, sin, dmass cos, dmass sin in column j.

    Summed in the order of ``run_one``'s end-of-run loop, so the rolling and potential
    energies (:func:`kernel._road_energy`) are bit-identical to its.
    """
    n = cos_t.size
    pref = np.zeros((4, n))
    sc = 0.0
    ss = 0.0
    sdc = 0.0
    sds = 0.0
    for k in range(n - 1):
        sc += cos_t[k]
        ss += sin_t[k]
        sdc += dmass[k] * cos_t[k]
        sds += dmass[k] * sin_t[k]
        pref[0, k + 1] = sc
        pref[1, k + 1] = ss
        pref[2, k + 1] = sdc
        pref[3, k + 1] = sds
    return pref


@njit(cache=True, inline="always", error_model="numpy")
def _finish(w, l, k, ds, stalled, stall_d, n, pref, out_row):
    """Write lane ``l``'s summary exactly as the end of ``run_one`` does.

    ``pref`` (4, n): the road sums of :func:`road_prefix` (rolling, potential energy).
    """
    last = k if stalled else n - 1
    soc = w[X_SOC, l]
    hi = w[C_HI, l] > 0.5
    he = w[C_HE, l] > 0.5
    rolling, potential = _road_energy(w[C_MASS0, l], w[C_CRR, l], ds, pref[0, last],
                                      pref[1, last], pref[2, last], pref[3, last])
    engine = w[X_ENGINE, l]
    trans = w[X_TRANS_LOSS, l]
    friction = w[X_FRICTION, l]
    fuel_e = w[X_FUEL_E, l]
    el_wheel = w[X_EL_WHEEL, l]
    if hi and not he:
        engine, trans, friction, fuel_e = _conv_energy(w[X_TRACTION, l], w[X_BRAKING, l],
                                                       w[X_FUEL, l], w[C_INV_ETA_ICE, l],
                                                       w[C_LHV, l])
    regen = w[X_REGEN, l]
    ice_chg = w[X_ICE_CHG, l]
    if he and not hi:
        el_wheel = _bev_electric_wheel(w[X_TRACTION, l], w[X_BRAKING, l], friction)
        regen = w[X_BAT_IN, l]
        ice_chg = 0.0
    through = w[X_BAT_OUT, l] + w[X_BAT_IN, l] if he else 0.0       # Eq. (33)
    out_row[S_AERO_J] = w[X_AERO, l]
    out_row[S_BATTERY_EMPTY_DISTANCE_M] = w[X_EMPTY_D, l]
    out_row[S_BATTERY_ENERGY_J] = w[X_BAT_OUT, l] - w[X_BAT_IN, l]
    out_row[S_BATTERY_IN_J] = w[X_BAT_IN, l]
    out_row[S_BATTERY_LOSS_J] = w[X_BAT_LOSS, l]
    out_row[S_BATTERY_OUT_J] = w[X_BAT_OUT, l]
    out_row[S_BATTERY_THROUGHPUT_J] = through
    out_row[S_BRAKING_J] = w[X_BRAKING, l]
    out_row[S_DISTANCE_DRIVEN_M] = stall_d if stalled else last * ds
    out_row[S_ELECTRIC_WHEEL_J] = el_wheel
    out_row[S_ENGINE_ENERGY_J] = engine
    out_row[S_FRICTION_BRAKE_J] = friction
    out_row[S_FUEL_ENERGY_J] = fuel_e
    out_row[S_FUEL_KG] = w[X_FUEL, l]
    out_row[S_ICE_BELOW_THRESHOLD_S] = w[X_ICE_BELOW, l]
    out_row[S_ICE_CHARGING_J] = ice_chg
    out_row[S_KINETIC_J] = w[X_KINETIC, l]
    out_row[S_MAX_SPEED_SHORTFALL_MPS] = w[X_SHORT, l]
    out_row[S_MOTOR_LOSS_J] = w[X_MOTOR_LOSS, l]
    out_row[S_POTENTIAL_J] = potential
    out_row[S_REGENERATED_J] = regen
    out_row[S_ROLLING_J] = rolling
    out_row[S_SOC_FINAL] = soc
    out_row[S_SOC_MIN] = w[X_SOC_MIN, l]
    out_row[S_STALLED] = 1.0 if stalled else 0.0
    out_row[S_STALL_DISTANCE_M] = stall_d
    out_row[S_TIME_ON_ROAD_S] = w[X_T, l]
    out_row[S_TRACTION_J] = w[X_TRACTION, l]
    out_row[S_TRANSMISSION_LOSS_J] = trans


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
    pref = road_prefix(sin_t, cos_t, dmass)       # O(n) per block, against O(n L) lane-steps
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
        w[C_CAERO_DS, l] = p[P_CAERO] * ds
        w[C_BRAKE, l] = p[P_BRAKE_DECEL]
        w[C_HI, l] = 1.0 if has_ice else 0.0
        w[C_HE, l] = 1.0 if has_el else 0.0
        w[C_PW_ICE, l] = eta_ice * p[P_ICE_PMAX] if has_ice else 0.0
        w[C_FT_ICE, l] = p[P_ICE_FT] if has_ice else 0.0
        w[C_ETA_ICE, l] = eta_ice
        w[C_INV_ETA_ICE, l] = 1.0 / eta_ice
        w[C_INV_ETA_ICE_M1, l] = 1.0 / eta_ice - 1.0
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
        if k == 0 or dmk != dmass[k - 1]:
            # the mass terms change only where freight is loaded or unloaded (Eq. 4);
            # the same operands give the same values, so they are computed only then
            for l in range(L):
                m = w[C_MASS0, l] + dmk
                mg = m * GRAVITY
                w[X_M, l] = m
                w[X_MG, l] = mg
                w[X_MGCRR, l] = mg * w[C_CRR, l]
                w[X_A, l] = m + w[C_CAERO_DS, l]
                w[X_FMIN, l] = -w[C_BRAKE, l] * m
        # ------------------------------------------- phase A: requested force, Eq. (6) check
        nfix = 0
        nover = 0
        for l in range(L):
            v0 = w[X_V0, l]
            caero = w[C_CAERO, l]
            ft_ice = w[C_FT_ICE, l]
            pw_ice = w[C_PW_ICE, l]
            crr = w[C_CRR, l]
            mg = w[X_MG, l]
            A = w[X_A, l]
            f_min = w[X_FMIN, l]
            f_rg = mg * (crr * ck + sk)
            B = f_rg + caero * v0 * v0
            a_req = (vt * vt - v0 * v0) * inv2ds
            f_req = A * a_req + B
            vbar_req = 0.5 * (v0 + vt)
            over1 = (f_req > ft_ice) | (f_req * vbar_req > pw_ice)
            over = over1
            if EL:
                soc = w[X_SOC, l]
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
                w[X_FT2, l] = ft2
                w[X_PW2, l] = pw2
                w[X_REGEN_OK, l] = 1.0 if el_regen else 0.0
            live = w[X_DONE, l] == 0.0
            fix = (over | (f_req < f_min)) & live
            over = over & live
            w[X_B, l] = B
            w[X_FIX, l] = 1.0 if fix else 0.0
            w[X_OVER, l] = 1.0 if over else 0.0
            w[X_U, l] = vt
            w[X_F, l] = f_req
            nfix += 1 if fix else 0
            nover += 1 if over else 0
        # ------------------------------- phase B: limits (masked Newton), braking clamp, stall
        if nfix > 0:
            nstall = 0
            if nover > 0:
                # Eq. (5), second case: run_one's Newton solve in every limited lane at once.
                # The limited lanes are first compacted (to a multiple of 4 SIMD lanes, pad
                # lanes inactive). A lane stops exactly where run_one's loop breaks (a
                # stopped lane keeps its state by selects), so each lane performs
                # run_one's iteration sequence.
                j = 0
                for l in range(L):
                    if w[X_OVER, l] != 0.0:
                        w[Y_IDX, j] = l
                        j += 1
                npad = (nover + 3) // 4 * 4
                for j in range(npad):
                    l = int(w[Y_IDX, j if j < nover else 0])
                    w[Y_LIVE, j] = 1.0 if j < nover else 0.0
                    w[Y_ACT, j] = 1.0 if j < nover else 0.0
                    w[Y_OK, j] = 1.0
                    w[Y_V0, j] = w[X_V0, l]
                    w[Y_A, j] = w[X_A, l]
                    w[Y_B, j] = w[X_B, l]
                    w[Y_U, j] = vt
                    w[Y_F, j] = w[X_F, l]
                    w[Y_FT1, j] = w[C_FT_ICE, l]
                    w[Y_PW1, j] = w[C_PW_ICE, l]
                    w[Y_FT2, j] = w[X_FT2, l]
                    w[Y_PW2, j] = w[X_PW2, l]
                for _ in range(40):
                    nact = 0
                    for j in range(npad):
                        act = w[Y_ACT, j] != 0.0
                        v0 = w[Y_V0, j]
                        A = w[Y_A, j]
                        B = w[Y_B, j]
                        u = w[Y_U, j]
                        okl = w[Y_OK, j]
                        vb = 0.5 * (v0 + u)
                        fu = A * (u * u - v0 * v0) * inv2ds + B
                        h = fu * vb
                        dh = 2.0 * A * u * inv2ds * vb + 0.5 * fu
                        # (an absent driveline has F_T = P = 0, and h - 0.0 == h exactly)
                        if ICE:
                            ft_ice = w[Y_FT1, j]
                            pw_ice = w[Y_PW1, j]
                            c1 = ft_ice * vb < pw_ice
                            h = (h - ft_ice * vb) if c1 else (h - pw_ice)
                            dh = (dh - 0.5 * ft_ice) if c1 else dh
                        if EL:
                            ft2 = w[Y_FT2, j]
                            pw2 = w[Y_PW2, j]
                            c2 = ft2 * vb < pw2
                            h = (h - ft2 * vb) if c2 else (h - pw2)
                            dh = (dh - 0.5 * ft2) if c2 else dh
                        bad1 = dh <= 0.0
                        du = h / dh
                        un = u - du
                        bad2 = un <= 0.0
                        conv = du < 1e-10 * (1.0 + un)
                        w[Y_U, j] = un if (act & (not bad1)) else u
                        w[Y_OK, j] = 0.0 if (act & (bad1 | bad2)) else okl
                        still = act & (not bad1) & (not bad2) & (not conv)
                        w[Y_ACT, j] = 1.0 if still else 0.0
                        nact += 1 if still else 0
                    if nact == 0:
                        break
                for j in range(npad):
                    live = w[Y_LIVE, j] != 0.0
                    okl = w[Y_OK, j] != 0.0
                    v0 = w[Y_V0, j]
                    A = w[Y_A, j]
                    B = w[Y_B, j]
                    u = w[Y_U, j]
                    # limited: the force exactly on the limit at the solved speed
                    vb = 0.5 * (v0 + u)
                    if ICE:
                        ft_ice = w[Y_FT1, j]
                        pw_ice = w[Y_PW1, j]
                        f1 = pw_ice / vb if pw_ice < ft_ice * vb else ft_ice
                    else:
                        f1 = 0.0                          # ft_ice = pw_ice = 0
                    if EL:
                        ft2 = w[Y_FT2, j]
                        pw2 = w[Y_PW2, j]
                        f2 = pw2 / vb if pw2 < ft2 * vb else ft2
                    else:
                        f2 = 0.0                          # ft2 = pw2 = 0
                    f_lim = f1 + f2
                    a = (f_lim - B) / A
                    u2 = v0 * v0 + 2.0 * a * ds
                    ok2 = okl & (u2 > 1e-12)
                    u_lim = np.sqrt(u2)
                    lim = live & ok2
                    w[Y_U, j] = u_lim if lim else vt
                    w[Y_F, j] = f_lim if lim else w[Y_F, j]
                    w[Y_STALL, j] = 1.0 if (live & (not ok2)) else 0.0
                for j in range(nover):
                    l = int(w[Y_IDX, j])
                    w[X_U, l] = w[Y_U, j]
                    w[X_F, l] = w[Y_F, j]
                    st = w[Y_STALL, j]
                    w[X_STALL, l] = st
                    nstall += 1 if st != 0.0 else 0
            if nfix > nover:
                for l in range(L):
                    # Eq. (5), third case: braking clamp
                    brk = (w[X_FIX, l] != 0.0) & (w[X_OVER, l] == 0.0)
                    v0 = w[X_V0, l]
                    A = w[X_A, l]
                    B = w[X_B, l]
                    f_min = w[X_FMIN, l]
                    ab = (f_min - B) / A
                    u2b = v0 * v0 + 2.0 * ab * ds
                    u_brk = np.sqrt(u2b) if u2b > 0.0 else 0.0
                    w[X_U, l] = u_brk if brk else w[X_U, l]
                    w[X_F, l] = f_min if brk else w[X_F, l]
            if nstall > 0:
                for l in range(L):
                    if w[X_STALL, l] == 0.0:
                        continue
                    # stall: even stopping within the segment needs more force than available
                    v0 = w[X_V0, l]
                    A = w[X_A, l]
                    B = w[X_B, l]
                    ft2 = w[X_FT2, l]
                    pw2 = w[X_PW2, l]
                    ft_ice = w[C_FT_ICE, l]
                    pw_ice = w[C_PW_ICE, l]
                    vb = 0.5 * v0
                    f = _force_max(ft_ice, pw_ice, ft2, pw2, vb) if vb > 0 else ft_ice + ft2
                    a = (f - B) / A
                    dstop = 0.0
                    if a < 0.0:
                        dstop = v0 * v0 / (-2.0 * a)
                        if dstop > ds:
                            dstop = ds
                    if l < nl:
                        _finish(w, l, k, ds, True, k * ds + dstop, n, pref, out[i0 + l])
                    w[X_DONE, l] = 1.0
                    w[X_STALL, l] = 0.0
                    ndone += 1
                    w[X_U, l] = vt        # the lane keeps running, harmlessly, unused
                    # (w[X_F, l] is still the requested force: a stalled lane is not `lim`)
                if ndone == L:
                    return
        # ---------- phase C: split of F (Eq. 8), engine and fuel, electric chain, accumulations
        fk = float(k)
        nseg = 0
        nempty = 0
        for l in range(L):
            v0 = w[X_V0, l]
            u = w[X_U, l]
            f = w[X_F, l]
            m = w[X_M, l]
            A = w[X_A, l]
            B = w[X_B, l]
            vbar = 0.5 * (v0 + u)
            dt = ds / vbar
            a = (u * u - v0 * v0) * inv2ds
            pos = f >= 0.0
            if GEN:
                hi = w[C_HI, l] > 0.5
                he = w[C_HE, l] > 0.5
            else:
                hi = ICE
                he = EL
            hybrid = hi & he
            # ------------------------------------------- split of F (Eq. 8, Section 2.3)
            if EL:
                el_regen = w[X_REGEN_OK, l] > 0.5
                pw_el_min = w[C_PW_EL_MIN, l]
                fm0 = -w[C_FT_EL_REGEN, l]
                fm1 = pw_el_min / vbar if pw_el_min > fm0 * vbar else fm0
                fel_min = fm1 if (el_regen & ((f < 0.0) | hybrid)) else 0.0
                if GEN:
                    ft2 = w[X_FT2, l]
                    pw2 = w[X_PW2, l]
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
            # ------------------------------------------------------- engine (Eqs. 10-12)
            mdot = 0.0
            miss = False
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
                xs = w[X_XS, l]
                xh = w[X_XH, l]
                # the engine power changes slowly: last step's Fig. 1 segment usually holds;
                # where it does not, the fuel of this step is added in the fix-up below
                miss = (pn > x0) & (pn < xn) & (not ((pn > xs) & (pn <= xh)))
                ys = w[X_YS, l]
                ss = w[X_SS, l]
                y0 = w[C_ETA_Y0, l]
                yn = w[C_ETA_YN, l]
                inv_lhv = w[C_INV_LHV, l]
                eta_i = ys + (pn - xs) * ss
                eta_e = y0 if pn <= x0 else (yn if pn >= xn else eta_i)
                mdot_c = pe * inv_lhv / eta_e
                mdot = mdot_c if (hi & (p_ice > 0.0)) else 0.0
                w[X_DT, l] = dt
                w[X_PICE, l] = p_ice
                w[X_PE, l] = pe
                w[X_PN, l] = pn
                w[X_MISS, l] = 1.0 if miss else 0.0
                nseg += 1 if miss else 0
                if GEN:
                    p_th = w[C_PTH, l]
                    below = hybrid & (p_ice > 0.0) & (p_ice < p_th * (1.0 - 1e-9))
                    w[X_ICE_BELOW, l] += dt if below else 0.0
            # ---------------------------------------- electric chain (Eqs. 13-18, 28-32)
            if EL:
                eta_el = w[C_ETA_EL, l]
                inv_eta_el = w[C_INV_ETA_EL, l]
                kappa = w[C_KAPPA, l]
                beta = w[C_BETA, l]
                cap = w[C_CAP, l]
                soc_lo = w[C_SOC_LO, l]
                soc = w[X_SOC, l]
                empty = w[X_EMPTY, l]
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
                empty_now = (enforce_soc & (empty == 0.0) & (soc_new <= soc_lo) & (p_bat > 0.0))
                if GEN:
                    w[X_MOTOR_LOSS, l] += d_motor if he else 0.0
                    w[X_BAT_LOSS, l] += d_bloss if he else 0.0
                    w[X_TRANS_LOSS, l] += d_trans if he else 0.0
                    w[X_EL_WHEEL, l] += d_elw if he else 0.0
                    w[X_BAT_OUT, l] += d_out if he else 0.0
                    w[X_BAT_IN, l] -= d_in if he else 0.0
                    w[X_REGEN, l] -= d_reg if he else 0.0
                    w[X_ICE_CHG, l] -= d_chg if he else 0.0
                    empty_now = empty_now & he
                    soc_n = soc_new if he else soc
                else:
                    w[X_MOTOR_LOSS, l] += d_motor
                    w[X_BAT_LOSS, l] += d_bloss
                    w[X_TRANS_LOSS, l] += d_trans
                    w[X_BAT_OUT, l] += d_out
                    w[X_BAT_IN, l] -= d_in
                    # (regenerated = battery in, no ICE charging, throughput: in _finish)
                    soc_n = soc_new
                # the battery runs empty (once per lane): its distance in the fix-up below
                w[X_EMPTY, l] = 1.0 if empty_now else empty
                w[X_EMPTY_NOW, l] = 1.0 if empty_now else 0.0
                w[X_SOC_PREV, l] = soc
                nempty += 1 if empty_now else 0
                w[X_SOC, l] = soc_n
                w[X_SOC_MIN, l] = soc_n if soc_n < smin else smin
            if GEN:
                # (a conventional block's engine, transmission loss, friction brake and fuel
                # energy are identities of the split: set in _finish, as in run_one)
                d_ti = f_ice * ds * w[C_INV_ETA_ICE_M1, l]
                d_eng = f_ice * ds * w[C_INV_ETA_ICE, l]
                w[X_TRANS_LOSS, l] += d_ti if hi else 0.0
                w[X_ENGINE, l] += d_eng if hi else 0.0
            # ------------------------------------------------------------ energy terms
            # (rolling and potential do not depend on the speed: set in _finish)
            w[X_AERO, l] += w[C_CAERO_DS, l] * (v0 * v0 + a * ds)
            w[X_KINETIC, l] += m * a * ds
            fw = A * a + B
            fwp = fw >= 0.0
            w[X_TRACTION, l] += fw * ds if fwp else 0.0
            w[X_BRAKING, l] -= 0.0 if fwp else fw * ds
            if EL:
                w[X_FRICTION, l] -= f_fric * ds
            fuel = w[X_FUEL, l]
            if GEN:
                fuel_e = w[X_FUEL_E, l]
                w[X_FUEL_E, l] = fuel_e if miss else fuel_e + mdot * dt * w[C_LHV, l]
            w[X_FUEL, l] = fuel if miss else fuel + mdot * dt
            sf = vt - u
            sh = w[X_SHORT, l]
            w[X_SHORT, l] = sf if sf > sh else sh
            w[X_T, l] += dt
            w[X_V0, l] = u
        # -------- fix-up: the Fig. 1 segment changed (scalar search), then this step's fuel
        if ICE and nseg > 0:
            for l in range(L):
                if w[X_MISS, l] == 0.0:
                    continue
                pn = w[X_PN, l]
                i = 1
                while pn > w[R_EX + i, l]:
                    i += 1
                xs = w[R_EX + i - 1, l]
                ys = w[R_EY + i - 1, l]
                ss = w[R_ES + i - 1, l]
                w[X_XS, l] = xs
                w[X_XH, l] = w[R_EX + i, l]
                w[X_YS, l] = ys
                w[X_SS, l] = ss
                eta_e = ys + (pn - xs) * ss           # pn is strictly inside the curve
                mdot_c = w[X_PE, l] * w[C_INV_LHV, l] / eta_e
                hi = (w[C_HI, l] > 0.5) if GEN else True
                mdot = mdot_c if (hi and w[X_PICE, l] > 0.0) else 0.0
                dt = w[X_DT, l]
                if GEN:
                    w[X_FUEL_E, l] += mdot * dt * w[C_LHV, l]
                w[X_FUEL, l] += mdot * dt
        # ------------------------------ fix-up: where the battery ran empty on this segment
        if EL and nempty > 0:
            for l in range(L):
                if w[X_EMPTY_NOW, l] != 0.0:
                    soc = w[X_SOC_PREV, l]
                    frac = (soc - w[C_SOC_LO, l]) / (soc - w[X_SOC, l])
                    w[X_EMPTY_D, l] = (fk + frac) * ds
    for l in range(nl):
        if w[X_DONE, l] == 0.0:
            _finish(w, l, n - 1, ds, False, np.nan, n, pref, out[i0 + l])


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
    nv = params.shape[0]
    nblocks = (nv + int(lanes) - 1) // int(lanes)
    per_block = (nv + nblocks - 1) // nblocks
    lanes = min(int(lanes), 4 * ((per_block + 3) // 4))    # as few pad lanes as possible
    return _run_batch_fast(params, float(step), v_ref,
                           sin_t, cos_t, dmass, bool(enforce_soc), int(lanes))
