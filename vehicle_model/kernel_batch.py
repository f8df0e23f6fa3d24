"""Batched kernel: :func:`kernel.run_one` for many vehicles, vectorised across vehicles.

The model is sequential in distance (the speed at ``s_k+1`` depends on
``s_k``), but independent across vehicles. :func:`run_batch_fast` therefore
processes the vehicles in blocks of ``LANES`` "lanes", block-major: for one
block it loops over all grid points and, at each point, advances every lane
of the block by one segment. The lane state and accumulators live in one small
struct-of-arrays buffer (``(field, lane)``, L1-resident) and each step is
split into

A. a branch-free lane loop: road load, requested force, Eq. (6) check,
   braking clamp test (SIMD across lanes);
B. where any lane is power/torque-limited: the limited lanes are compacted
   and the Newton solve runs on them as a masked SIMD loop (it iterates while
   any lane is unfinished; a finished lane is frozen by selects, so each lane
   does exactly run_one's iteration sequence), then the force on the limit;
   the braking clamp (SIMD, where needed) and stalls (scalar, rare);
C. one branch-free lane loop: split of F (Eq. 8, hybrid rule), engine and fuel
   (Fig. 1 interpolation on last step's segment), electric chain, SoC, empty
   detection and every accumulation (SIMD across lanes), followed by scalar
   fix-ups for the rare lanes whose Fig. 1 segment changed (their fuel of the
   step is added there) or whose battery just ran empty.

The physics of every phase is :mod:`vehicle_model._step`'s, the functions
``run_one`` calls too (numba inlines them into the lane loops, which LLVM
vectorises); the summary is written by :func:`kernel.finish_summary` from the
lane's accumulators, which use the summary's layout (rows ``X_S + S_*``). So
every lane performs the same floating-point operations in the same order as
``run_one`` (no fastmath, so no reassociation and no FMA contraction), and the
summaries are bit-identical to ``run_one``'s; ``tests/test_kernel_batch.py``
checks this. The mass terms (m, m g, A, braking force) are recomputed only
where the freight mass changes (the same operands give the same values).
Blocks run in parallel (``prange``). The block body is compiled in three
variants (conventional-only, battery-electric-only and general, for hybrids
or mixed blocks), chosen per block from the parameter flags.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from vehicle_model import _step as S
from vehicle_model import kernel as K
from vehicle_model._simd import always_inline, wide_vectors
from vehicle_model.kernel import (
    ETA_MAX_POINTS,
    GRAVITY,
    N_SUMMARY,
    P_AUX_EL,
    P_AUX_ICE,
    P_BETA,
    P_BRAKE_DECEL,
    P_CA1,
    P_CA2,
    P_CA3,
    P_CA_VHI,
    P_CA_VLO,
    P_CAERO,
    P_CAP,
    P_CRR,
    P_ENG_DRAG,
    P_ETA_EL,
    P_ETA_N,
    P_ETA_S,
    P_ETA_X,
    P_ETA_Y,
    P_HAS_EL,
    P_HAS_ICE,
    P_ICE_ETA,
    P_ICE_PMAX,
    P_ICE_PMIN,
    P_ICE_PTH,
    P_KAPPA,
    P_LHV,
    P_MASS0,
    P_SOC0,
    P_SOC_MAX,
    P_SOC_MIN,
    P_TR_DRAG,
    P_V0,
    S_AERO_J,
    S_BATTERY_EMPTY_DISTANCE_M,
    S_BATTERY_IN_J,
    S_BATTERY_LOSS_J,
    S_BATTERY_OUT_J,
    S_BRAKING_J,
    S_ELECTRIC_WHEEL_J,
    S_ENGINE_DRAG_J,
    S_ENGINE_ENERGY_J,
    S_FRICTION_BRAKE_J,
    S_FUEL_ENERGY_J,
    S_FUEL_KG,
    S_ICE_BELOW_THRESHOLD_S,
    S_ICE_CHARGING_J,
    S_KINETIC_J,
    S_MAX_OVERSPEED_MPS,
    S_MAX_SPEED_SHORTFALL_MPS,
    S_MOTOR_LOSS_J,
    S_REGENERATED_J,
    S_SOC_FINAL,
    S_SOC_MIN,
    S_TIME_ON_ROAD_S,
    S_TRACTION_J,
    S_TRANSMISSION_LOSS_J,
    drive_constants,
    finish_summary,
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
C_INV_CAP = 17
C_SOC_LO = 18
C_SOC_HI = 19
C_PW_EL_MAX = 20
C_PW_EL_MIN = 21
C_FT_EL = 22
C_FT_EL_REGEN = 23
C_ETA_EL = 24
C_INV_ETA_EL = 25
C_NE = 26        # points of the Fig. 1 curve
X_XL = 27        # the lane's current Fig. 1 segment: lower bound (X_XH: upper), line (X_XS..)
C_INV_ETA_ICE_M1 = 30  # 1 / eta_ice - 1
X_S = 31          # the accumulators, in the summary's layout: row X_S + S_* (kernel.S_*)
X_V0 = X_S + N_SUMMARY   # lane state
X_EMPTY = X_V0 + 1
X_M = X_V0 + 2    # mass terms of the current segment, updated where the freight mass changes
X_MG = X_V0 + 3
X_A = X_V0 + 4
X_FMIN = X_V0 + 5
X_B = X_V0 + 6    # phase A -> B -> C
X_FT2 = X_V0 + 7
X_PW2 = X_V0 + 8
X_REGEN_OK = X_V0 + 9
X_FIX = X_V0 + 10
X_OVER = X_V0 + 11
X_U = X_V0 + 12
X_F = X_V0 + 13
X_DONE = X_V0 + 14
X_STALL = X_V0 + 15
X_VBAR = X_V0 + 16  # phase C -> its deferred fix-ups (Fig. 1 segment change, battery empty)
X_PICE = X_V0 + 17
X_PE = X_V0 + 18
X_PN = X_V0 + 19
X_MISS = X_V0 + 20
X_SOC_PREV = X_V0 + 21
X_EMPTY_NOW = X_V0 + 22
X_XS = X_V0 + 23   # the lane's current Fig. 1 segment
X_YS = X_V0 + 24
X_SS = X_V0 + 25
X_XH = X_V0 + 26
Y_IDX = X_V0 + 27  # phase B, compacted: lane index of the j-th limited lane, its Newton state
Y_LIVE = Y_IDX + 1
Y_V0 = Y_IDX + 2
Y_A = Y_IDX + 3
Y_B = Y_IDX + 4
Y_U = Y_IDX + 5
Y_F = Y_IDX + 6
Y_FT1 = Y_IDX + 7
Y_PW1 = Y_IDX + 8
Y_FT2 = Y_IDX + 9
Y_PW2 = Y_IDX + 10
Y_ACT = Y_IDX + 11
Y_OK = Y_IDX + 12
Y_STALL = Y_IDX + 13
R_EX = Y_IDX + 14   # efficiency curve: x, y, slope of each segment (ETA_MAX_POINTS rows each)
R_EY = R_EX + ETA_MAX_POINTS
R_ES = R_EY + ETA_MAX_POINTS
C_AUX_ICE = R_ES + ETA_MAX_POINTS   # auxiliaries, drags, speed-dependent drag area (C_CAERO: c0)
C_AUX_EL = C_AUX_ICE + 1
C_FDRAG = C_AUX_ICE + 2
C_FTR0 = C_AUX_ICE + 3
C_CA1 = C_AUX_ICE + 4
C_CA2 = C_AUX_ICE + 5
C_CA3 = C_AUX_ICE + 6
C_CA_VLO = C_AUX_ICE + 7
C_CA_VHI = C_AUX_ICE + 8
X_CAERO = C_AUX_ICE + 9    # phase A -> C: 0.5 rho CdA at the segment's start speed
X_CROSS = X_CAERO + 1      # phase C -> fix-up: the fuel floor inside the power range (traction)
X_H = X_CAERO + 2          # phase C -> fix-up: half the engine power's spread over the segment
N_ROWS = X_H + 1
# accumulator rows
A_T = X_S + S_TIME_ON_ROAD_S
A_FUEL = X_S + S_FUEL_KG
A_SOC = X_S + S_SOC_FINAL
A_SOC_MIN = X_S + S_SOC_MIN
A_SHORT = X_S + S_MAX_SPEED_SHORTFALL_MPS
A_OVER = X_S + S_MAX_OVERSPEED_MPS
A_EMPTY_D = X_S + S_BATTERY_EMPTY_DISTANCE_M
A_AERO = X_S + S_AERO_J
A_KINETIC = X_S + S_KINETIC_J
A_TRACTION = X_S + S_TRACTION_J
A_BRAKING = X_S + S_BRAKING_J
A_FRICTION = X_S + S_FRICTION_BRAKE_J
A_FUEL_E = X_S + S_FUEL_ENERGY_J
A_ENGINE = X_S + S_ENGINE_ENERGY_J
A_TRANS_LOSS = X_S + S_TRANSMISSION_LOSS_J
A_ICE_BELOW = X_S + S_ICE_BELOW_THRESHOLD_S
A_MOTOR_LOSS = X_S + S_MOTOR_LOSS_J
A_BAT_LOSS = X_S + S_BATTERY_LOSS_J
A_EL_WHEEL = X_S + S_ELECTRIC_WHEEL_J
A_BAT_OUT = X_S + S_BATTERY_OUT_J
A_BAT_IN = X_S + S_BATTERY_IN_J
A_REGEN = X_S + S_REGENERATED_J
A_ICE_CHG = X_S + S_ICE_CHARGING_J
A_ENG_DRAG = X_S + S_ENGINE_DRAG_J


@njit(cache=True, error_model="numpy")
def road_prefix(s, sin_t, cos_t, dmass):
    """(4, n): the road sums (:func:`_step.road_sums`) over segments 0 .. j-1 in column j.

    Summed in the order of ``run_one``'s end-of-run loop, so the rolling and potential
    energies (:func:`_step.road_energy`) are bit-identical to its.
    """
    n = cos_t.size
    pref = np.zeros((4, n))
    sc = 0.0
    ss = 0.0
    sdc = 0.0
    sds = 0.0
    for k in range(n - 1):
        sc, ss, sdc, sds = S.road_sums(sc, ss, sdc, sds, s[k + 1] - s[k], cos_t[k], sin_t[k],
                                       dmass[k])
        pref[0, k + 1] = sc
        pref[1, k + 1] = ss
        pref[2, k + 1] = sdc
        pref[3, k + 1] = sds
    return pref


@njit(cache=True, error_model="numpy")
def _finish(w, l, k, s, stalled, stall_d, n, pref, out_row):
    """Lane ``l``'s summary (:func:`kernel.finish_summary`), stopped at point ``k`` if stalled.

    ``pref`` (4, n): the road sums of :func:`road_prefix` (rolling, potential energy).
    """
    always_inline()
    last = k if stalled else n - 1
    finish_summary(w[X_S:X_S + N_SUMMARY, l], out_row, w[C_MASS0, l], w[C_CRR, l],
                   pref[0, last], pref[1, last], pref[2, last], pref[3, last],
                   w[C_HI, l] > 0.5, w[C_HE, l] > 0.5, w[C_INV_ETA_ICE, l], w[C_LHV, l],
                   stalled, stall_d, stall_d if stalled else s[last], w[C_ETA_ICE, l],
                   w[C_AUX_ICE, l] + w[C_AUX_EL, l], w[C_FTR0, l])


@njit(cache=True, error_model="numpy")
def _setup(w, params, i0, nl, L):
    """Fill the lane constants and the initial state of the block's lanes."""
    always_inline()
    for l in range(L):
        p = params[i0 + (l if l < nl else nl - 1)]      # pad lanes repeat the last vehicle
        has_ice = p[P_HAS_ICE] > 0.5
        has_el = p[P_HAS_EL] > 0.5
        ft_ice, pw_ice, ft_el, ft_el_regen, pw_el_max, pw_el_min, _, _ = drive_constants(p)
        eta_ice = p[P_ICE_ETA]
        eta_el = p[P_ETA_EL]
        w[C_MASS0, l] = p[P_MASS0]
        w[C_CRR, l] = p[P_CRR]
        w[C_CAERO, l] = p[P_CAERO]
        w[C_BRAKE, l] = p[P_BRAKE_DECEL]
        w[C_HI, l] = 1.0 if has_ice else 0.0
        w[C_HE, l] = 1.0 if has_el else 0.0
        w[C_PW_ICE, l] = pw_ice
        w[C_FT_ICE, l] = ft_ice
        w[C_ETA_ICE, l] = eta_ice
        w[C_INV_ETA_ICE, l] = 1.0 / eta_ice
        w[C_INV_ETA_ICE_M1, l] = 1.0 / eta_ice - 1.0
        w[C_LHV, l] = p[P_LHV]
        w[C_INV_LHV, l] = 1.0 / p[P_LHV]
        w[C_INV_PMAX, l] = 1.0 / p[P_ICE_PMAX]
        w[C_PICE_MIN, l] = p[P_ICE_PMIN]
        w[C_PTH, l] = p[P_ICE_PTH]
        w[C_KAPPA, l] = p[P_KAPPA]
        w[C_BETA, l] = p[P_BETA]
        w[C_INV_CAP, l] = 1.0 / p[P_CAP]
        w[C_SOC_LO, l] = p[P_SOC_MIN]
        w[C_SOC_HI, l] = p[P_SOC_MAX]
        w[C_PW_EL_MAX, l] = pw_el_max
        w[C_PW_EL_MIN, l] = pw_el_min
        w[C_FT_EL, l] = ft_el
        w[C_FT_EL_REGEN, l] = ft_el_regen
        w[C_ETA_EL, l] = eta_el
        w[C_INV_ETA_EL, l] = 1.0 / eta_el
        w[C_NE, l] = max(int(p[P_ETA_N]), 1)
        w[C_AUX_ICE, l] = p[P_AUX_ICE]
        w[C_AUX_EL, l] = p[P_AUX_EL]
        w[C_FDRAG, l] = p[P_ENG_DRAG]
        w[C_FTR0, l] = p[P_TR_DRAG]
        w[C_CA1, l] = p[P_CA1]
        w[C_CA2, l] = p[P_CA2]
        w[C_CA3, l] = p[P_CA3]
        w[C_CA_VLO, l] = p[P_CA_VLO]
        w[C_CA_VHI, l] = p[P_CA_VHI]
        for j in range(ETA_MAX_POINTS):
            w[R_EX + j, l] = p[P_ETA_X + j]
            w[R_EY + j, l] = p[P_ETA_Y + j]
            w[R_ES + j, l] = p[P_ETA_S + j]
        w[X_XL, l] = np.nan                     # no segment yet: found at the first step
        w[X_XH, l] = np.nan
        soc0 = p[P_SOC0]
        w[A_SOC, l] = soc0
        w[A_SOC_MIN, l] = soc0
        w[X_V0, l] = p[P_V0]
        w[A_EMPTY_D, l] = np.nan


@njit(cache=True, inline="always", error_model="numpy")
def _newton_lane(w, j, l, live, vt):
    """Lane ``l``'s state into column ``j`` of the Newton rows (``Y_*``), active if ``live``.

    numba-inlined (its copy loops must see ``j == l`` to be vectorised)."""
    w[Y_LIVE, j] = 1.0 if live else 0.0
    w[Y_ACT, j] = 1.0 if live else 0.0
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


@njit(cache=True, inline="always", error_model="numpy")
def _newton(w, nover, L, vt, ds, inv2ds, ICE, EL):
    """Phase B: the limited lanes' Newton solve (Eq. 5, second case) as a masked SIMD loop.

    Where at most half the lanes are limited, they are first compacted (to a multiple of
    8 SIMD lanes, pad lanes inactive); otherwise they stay in place and the others are
    inactive (the copies are then contiguous, vectorised). A lane stops exactly where
    run_one's loop breaks (a stopped lane keeps its state by selects), so each lane
    performs run_one's iteration sequence. Then the force on the limit at the solved
    speed, or a stall. Returns the number of stalls.
    """
    # most limited steps limit (nearly) every lane, since a block's lanes share the cycle:
    # then the lanes stay in place (contiguous copies, vectorised; the others inactive)
    dense = 2 * nover > L
    if dense:
        npad = L
        for j in range(L):
            _newton_lane(w, j, j, w[X_OVER, j] != 0.0, vt)
    else:
        j = 0
        for l in range(L):
            if w[X_OVER, l] != 0.0:
                w[Y_IDX, j] = l
                j += 1
        npad = (nover + 7) // 8 * 8
        for j in range(npad):
            _newton_lane(w, j, int(w[Y_IDX, j if j < nover else 0]), j < nover, vt)
    for j in range(npad):
        w[Y_U, j] = S.newton_start(w[Y_V0, j], w[Y_A, j], w[Y_B, j], vt, w[Y_FT1, j], w[Y_PW1, j],
                                   w[Y_FT2, j], w[Y_PW2, j], inv2ds, ICE, EL)
    for _ in range(40):
        nact = 0
        for j in range(npad):
            act = w[Y_ACT, j] != 0.0
            u = w[Y_U, j]
            un, bad, done = S.newton_step(w[Y_V0, j], w[Y_A, j], w[Y_B, j], u, w[Y_FT1, j],
                                          w[Y_PW1, j], w[Y_FT2, j], w[Y_PW2, j], inv2ds, ICE, EL)
            w[Y_U, j] = un if (act & (not bad)) else u
            w[Y_OK, j] = 0.0 if (act & bad) else w[Y_OK, j]
            still = act & (not bad) & (not done)
            w[Y_ACT, j] = 1.0 if still else 0.0
            nact += 1 if still else 0
        if nact == 0:
            break
    for j in range(npad):
        live = w[Y_LIVE, j] != 0.0
        # (an absent driveline has F_T = P = 0: its force is 0.0 either way)
        f_lim, ok2, u_lim = S.limited_step(w[Y_V0, j], w[Y_A, j], w[Y_B, j], w[Y_U, j],
                                           w[Y_FT1, j] if ICE else 0.0, w[Y_PW1, j] if ICE else 0.0,
                                           w[Y_FT2, j] if EL else 0.0, w[Y_PW2, j] if EL else 0.0,
                                           ds)
        ok2 = (w[Y_OK, j] != 0.0) & ok2
        lim = live & ok2
        w[Y_U, j] = u_lim if lim else vt
        w[Y_F, j] = f_lim if lim else w[Y_F, j]
        w[Y_STALL, j] = 1.0 if (live & (not ok2)) else 0.0
    nstall = 0
    if dense:
        for j in range(L):
            live = w[Y_LIVE, j] != 0.0
            w[X_U, j] = w[Y_U, j] if live else w[X_U, j]
            w[X_F, j] = w[Y_F, j] if live else w[X_F, j]
            st = w[Y_STALL, j]            # (0 where not live; X_STALL is 0 between stalls)
            w[X_STALL, j] = st
            nstall += 1 if st != 0.0 else 0
        return nstall
    for j in range(nover):
        l = int(w[Y_IDX, j])
        w[X_U, l] = w[Y_U, j]
        w[X_F, l] = w[Y_F, j]
        st = w[Y_STALL, j]
        w[X_STALL, l] = st
        nstall += 1 if st != 0.0 else 0
    return nstall


@njit(cache=True, inline="always", error_model="numpy")
def _phase_c(w, L, ds, inv2ds, vt, enforce_soc, ICE, EL, MIXED, TRAC):
    """Phase C: split of F (Eq. 8), engine and fuel, electric chain, SoC, accumulations.

    ``TRAC`` (a constant of the caller; blocks of one kind): no lane of the block brakes on
    this segment (every force ``F >= 0``), which is most segments, since a block's lanes
    share the cycle. Then the engine side's share of braking, the engine drag and the
    friction brake are identities, and for conventional and battery-electric blocks the
    split, regeneration and the charge into the packs (the values the general code gives
    for ``F >= 0``, without computing them); with an engine, where the fuel floor lies
    inside the segment's power range, the exact integral (:func:`_step.engine_fuel_power`,
    a division) is left to the fix-up with the lanes whose Fig. 1 segment changed.
    Returns ``(nseg, nempty)``: the lanes to fix up.
    """
    nseg = 0
    nempty = 0
    # (a conventional or battery-electric block in traction: the split is an identity)
    IDENT = TRAC and not (ICE and EL)
    for l in range(L):
        v0 = w[X_V0, l]
        u = w[X_U, l]
        f = w[X_F, l]
        vbar, rv, dt, a = S.kinematics(v0, u, ds, inv2ds)
        dtk = dt
        if MIXED:
            hi = w[C_HI, l] > 0.5
            he = w[C_HE, l] > 0.5
        else:
            hi = ICE
            he = EL
        hybrid = hi & he
        # ------------------------------------------- split of F (Eq. 8, Section 2.3)
        fel_min = 0.0
        ft2 = 0.0
        pw2 = 0.0
        if EL and not IDENT:
            fm = S.regen_force_min(w[C_FT_EL_REGEN, l], w[C_PW_EL_MIN, l], rv)
            fel_min = fm if ((w[X_REGEN_OK, l] > 0.5) & ((f < 0.0) | hybrid)) else 0.0
            ft2 = w[X_FT2, l]
            pw2 = w[X_PW2, l]
        if IDENT:
            # (a conventional or battery-electric block: split_force's values for F >= 0)
            f_el = f if EL else 0.0
            f_ice = 0.0 if EL else f
            f_fric = 0.0
        else:
            f_el, f_ice, f_fric = S.split_force(f, vbar, rv, fel_min, ft2, pw2, hybrid, he,
                                                w[C_ETA_ICE, l], w[C_INV_ETA_ICE, l],
                                                w[C_PTH, l], w[C_FT_ICE, l])
        # ------------------------------------------------------- engine (Eqs. 10-12)
        fuel_step = 0.0
        miss = False
        tmiss = False
        f_eb = 0.0
        if ICE:
            # the engine side's share of braking (drag, auxiliaries), its crank power
            if TRAC:
                p_ice = S.engine_traction_side(f_ice, vbar, w[C_INV_ETA_ICE, l], w[C_AUX_ICE, l])
                h = S.engine_traction_spread(f_ice, v0, u, w[C_INV_ETA_ICE, l])
                p_min = w[C_PICE_MIN, l]
                # where the floor lies inside the power range: the exact integral in the fix-up
                cross = S.floor_crossed(p_ice, h, p_min)
                pe = p_ice if p_ice > p_min else p_min
                w[X_H, l] = h
            else:
                f_eb, p_ice_c = S.engine_side(f_ice, f_fric, vbar, rv, w[C_INV_ETA_ICE, l],
                                              w[C_ETA_ICE, l], w[C_AUX_ICE, l], w[C_FDRAG, l])
                f_fric = f_fric + f_eb
                p_ice = (p_ice_c if hi else 0.0) if MIXED else p_ice_c
                pe = S.engine_fuel_power(p_ice, S.engine_power_spread(
                    f_ice, f_eb, v0, u, w[C_INV_ETA_ICE, l], w[C_ETA_ICE, l]),
                    S.engine_floor(w[C_PICE_MIN, l], f_eb))
                cross = False
            w[X_CROSS, l] = 1.0 if cross else 0.0
            pn = pe * w[C_INV_PMAX, l]
            # the engine power changes slowly: last step's Fig. 1 segment usually holds;
            # where it does not, the fuel of this step is added in the fix-up below
            miss = hi & ((not ((pn > w[X_XL, l]) & (pn <= w[X_XH, l]))) | cross)
            eta_e = S.curve_value(pn, w[X_XS, l], w[X_YS, l], w[X_SS, l])
            fs, q = S.engine_fuel_step(pe, w[C_INV_LHV, l], eta_e, vbar, ds)
            fuel_step = fs if (hi & (p_ice > 0.0)) else 0.0
            # a conventional lane's travel time uses the same division (run_one's too);
            # where its segment missed, the time is added in the fix-up as well
            if not EL:
                dt = S.engine_travel_time(ds, eta_e, q)
                tmiss = miss
            elif MIXED:
                conv_lane = hi & (not he)
                dt = S.engine_travel_time(ds, eta_e, q) if conv_lane else dt
                tmiss = miss & conv_lane
            w[X_VBAR, l] = vbar
            w[X_PICE, l] = p_ice
            w[X_PE, l] = pe
            w[X_PN, l] = pn
            w[X_MISS, l] = 1.0 if miss else 0.0
            nseg += 1 if miss else 0
            if EL:
                below = hybrid & S.ice_below_threshold(p_ice, w[C_PTH, l])
                w[A_ICE_BELOW, l] += dt if below else 0.0
        # ---------------------------------------- electric chain (Eqs. 13-18, 28-32)
        if EL:
            kappa = w[C_KAPPA, l]
            beta = w[C_BETA, l]
            soc = w[A_SOC, l]
            empty = w[X_EMPTY, l]
            smin = w[A_SOC_MIN, l]
            p_elw = f_el * vbar
            # (traction: P_w >= 0, motor_power's first case)
            pm = (p_elw * w[C_INV_ETA_EL, l] if IDENT else
                  S.motor_power(p_elw, w[C_ETA_EL, l], w[C_INV_ETA_EL, l]))
            x, p_bat = S.battery_power_aux(pm, kappa, beta, w[C_AUX_EL, l])
            d_motor = S.motor_loss(pm, kappa) * dt
            d_bloss = S.pack_loss(x, beta) * dt
            d_trans = S.transmission_loss(pm, p_elw) * dt
            soc_new = S.soc_after(soc, p_bat, dt, w[C_INV_CAP, l])
            d_out, d_in, d_reg, d_chg = S.battery_energy_flows(p_bat, dt, f < 0.0)
            empty_now = (enforce_soc & (empty == 0.0)
                         & S.runs_empty(soc_new, w[C_SOC_LO, l], p_bat))
            if ICE:
                w[A_MOTOR_LOSS, l] += d_motor if he else 0.0
                w[A_BAT_LOSS, l] += d_bloss if he else 0.0
                w[A_TRANS_LOSS, l] += d_trans if he else 0.0
                w[A_EL_WHEEL, l] += f_el * ds if he else 0.0
                w[A_BAT_OUT, l] += d_out if he else 0.0
                w[A_BAT_IN, l] -= d_in if he else 0.0
                w[A_REGEN, l] -= d_reg if he else 0.0
                w[A_ICE_CHG, l] -= d_chg if he else 0.0
                empty_now = empty_now & he
                soc_n = soc_new if he else soc
            else:
                w[A_MOTOR_LOSS, l] += d_motor
                w[A_BAT_LOSS, l] += d_bloss
                w[A_TRANS_LOSS, l] += d_trans
                w[A_BAT_OUT, l] += d_out
                if not TRAC:
                    # (traction: P_bat = X + beta X^2 >= 0, X >= P_aux >= 0 (validated): none in)
                    w[A_BAT_IN, l] -= d_in
                # (regenerated = battery in, no ICE charging, throughput: in the finish)
                soc_n = soc_new
            # the battery runs empty (once per lane): its distance in the fix-up below
            w[X_EMPTY, l] = 1.0 if empty_now else empty
            w[X_EMPTY_NOW, l] = 1.0 if empty_now else 0.0
            w[X_SOC_PREV, l] = soc
            nempty += 1 if empty_now else 0
            w[A_SOC, l] = soc_n
            w[A_SOC_MIN, l] = soc_n if soc_n < smin else smin
        if ICE and EL:
            # (a conventional block's transmission loss and fuel energy are identities
            # of the split: set in the finish, as in run_one)
            d_ti = S.engine_work(f_ice, ds, w[C_INV_ETA_ICE_M1, l])
            w[A_TRANS_LOSS, l] += d_ti if hi else 0.0
        if ICE:
            # (a conventional lane's crank work needs its travel time: where the Fig. 1
            # segment missed, it is added in the fix-up, with the time)
            d_eng = S.crank_work(p_ice, dt)
            eng = w[A_ENGINE, l]
            if MIXED:
                w[A_ENGINE, l] = eng if (tmiss | (not hi)) else eng + d_eng
            else:
                w[A_ENGINE, l] = eng if tmiss else eng + d_eng
            if not TRAC:
                # (traction: no engine drag, no friction brake: += 0 would leave them as they are)
                d_drag = S.engine_drag_work(f_eb, ds, w[C_ETA_ICE, l], w[C_AUX_ICE, l], dtk)
                if MIXED:
                    w[A_ENG_DRAG, l] += d_drag if hi else 0.0
                else:
                    w[A_ENG_DRAG, l] += d_drag
        # ------------------------------------------------------------ energy terms
        # (rolling and potential do not depend on the speed: set in the finish)
        w[A_AERO, l] += S.aero_work(w[X_CAERO, l] * ds, v0, a, ds)
        w[A_KINETIC, l] += S.kinetic_work(w[X_M, l], a, ds)
        fw = S.wheel_force(w[X_A, l], w[X_B, l], a)
        fwp = fw >= 0.0
        w[A_TRACTION, l] += fw * ds if fwp else 0.0
        w[A_BRAKING, l] -= 0.0 if fwp else fw * ds
        if not TRAC:
            w[A_FRICTION, l] -= f_fric * ds
        fuel = w[A_FUEL, l]
        if ICE and EL:
            fuel_e = w[A_FUEL_E, l]
            w[A_FUEL_E, l] = fuel_e if miss else fuel_e + fuel_step * w[C_LHV, l]
        w[A_FUEL, l] = fuel if miss else fuel + fuel_step
        sf = vt - u
        sh = w[A_SHORT, l]
        w[A_SHORT, l] = sf if sf > sh else sh
        t = w[A_T, l]
        w[A_T, l] = t if tmiss else t + dt
        w[X_V0, l] = u
    return nseg, nempty

@njit(cache=True, inline="always", error_model="numpy")
def _block(params, i0, nl, L, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out, ICE, EL, MIXED):
    """Simulate vehicles ``i0 .. i0+nl-1`` (``nl <= L <= LMAX``) over the cycle.

    ``ICE``, ``EL``, ``MIXED`` are constants of the caller: conventional-only
    (True, False, False), battery-electric-only (False, True, False), hybrid-only
    (True, True, False) or the general case (True, True, True: per-lane flags,
    mixed blocks). ``ICE and EL`` compiles the hybrid terms.
    Lane loops load every operand unconditionally and select (no conditional
    loads, no inner loops), so that LLVM if-converts and vectorises them.
    """
    n = v_ref.size
    w = np.zeros((N_ROWS, LMAX))
    pref = road_prefix(s, sin_t, cos_t, dmass)    # O(n) per block, against O(n L) lane-steps
    _setup(w, params, i0, nl, L)
    ndone = 0
    for k in range(n - 1):
        ds = s[k + 1] - s[k]
        inv2ds = 0.5 / ds
        dmk = dmass[k]
        ck = cos_t[k]
        sk = sin_t[k]
        vt = v_ref[k + 1]
        if k == 0 or dmk != dmass[k - 1]:
            # the mass terms change only where freight is loaded or unloaded (Eq. 4);
            # the same operands give the same values, so they are computed only then
            for l in range(L):
                m = w[C_MASS0, l] + dmk
                w[X_M, l] = m
                w[X_MG, l] = m * GRAVITY
                w[X_FMIN, l] = S.braking_force_min(w[C_BRAKE, l], m)
        # ------------------------------------------- phase A: requested force, Eq. (6) check
        nfix = 0
        nover = 0
        nneg = 0
        for l in range(L):
            v0 = w[X_V0, l]
            caero = S.caero_at(w[C_CAERO, l], w[C_CA1, l], w[C_CA2, l], w[C_CA3, l],
                               w[C_CA_VLO, l], w[C_CA_VHI, l], v0)
            w[X_CAERO, l] = caero
            A = S.mass_term(w[X_M, l], caero, ds)
            B = S.base_force(S.road_force(w[X_MG, l], w[C_CRR, l], ck, sk) + w[C_FTR0, l], caero,
                             v0)
            f_req = S.requested_force(A, B, v0, vt, inv2ds)
            vbar_req = 0.5 * (v0 + vt)
            ft2 = 0.0
            pw2 = 0.0
            if EL:
                he = (w[C_HE, l] > 0.5) if MIXED else True
                el_trac, el_regen = S.soc_window(he, enforce_soc, w[A_SOC, l], w[C_SOC_LO, l],
                                                 w[C_SOC_HI, l])
                ft2 = w[C_FT_EL, l] if el_trac else 0.0
                pw2 = w[C_PW_EL_MAX, l] if el_trac else 0.0
                w[X_FT2, l] = ft2
                w[X_PW2, l] = pw2
                w[X_REGEN_OK, l] = 1.0 if el_regen else 0.0
            over = S.over_limit(f_req, vbar_req, w[C_FT_ICE, l] if ICE else 0.0,
                                w[C_PW_ICE, l] if ICE else 0.0, ft2, pw2)
            live = w[X_DONE, l] == 0.0
            fix = (over | (f_req < w[X_FMIN, l])) & live
            over = over & live
            w[X_A, l] = A
            w[X_B, l] = B
            w[X_FIX, l] = 1.0 if fix else 0.0
            w[X_OVER, l] = 1.0 if over else 0.0
            w[X_U, l] = vt
            w[X_F, l] = f_req
            nfix += 1 if fix else 0
            nover += 1 if over else 0
            nneg += 1 if ((f_req < 0.0) & live) else 0
        # ------------------------------- phase B: limits (masked Newton), braking clamp, stall
        if nfix > 0:
            nstall = _newton(w, nover, L, vt, ds, inv2ds, ICE, EL) if nover > 0 else 0
            if nfix > nover:
                for l in range(L):
                    # Eq. (5), third case: braking clamp
                    brk = (w[X_FIX, l] != 0.0) & (w[X_OVER, l] == 0.0)
                    f_min = w[X_FMIN, l]
                    u_brk = S.braking_speed(w[X_V0, l], w[X_A, l], w[X_B, l], f_min, ds)
                    w[X_U, l] = u_brk if brk else w[X_U, l]
                    w[X_F, l] = f_min if brk else w[X_F, l]
                    # the speed above the target: only where the brakes bound (every other lane
                    # ends at or below it), so it is tracked here, off the every-step path
                    ov = u_brk - vt
                    w[A_OVER, l] = ov if (brk & (ov > w[A_OVER, l])) else w[A_OVER, l]
            if nstall > 0:
                for l in range(L):
                    if w[X_STALL, l] == 0.0:
                        continue
                    # stall: even stopping within the segment needs more force than available
                    dstop = S.stall_distance(w[X_V0, l], w[X_A, l], w[X_B, l], w[C_FT_ICE, l],
                                             w[C_PW_ICE, l], w[X_FT2, l], w[X_PW2, l], ds)
                    if l < nl:
                        _finish(w, l, k, s, True, s[k] + dstop, n, pref, out[i0 + l])
                    w[X_DONE, l] = 1.0
                    w[X_STALL, l] = 0.0
                    ndone += 1
                    w[X_U, l] = vt        # the lane keeps running, harmlessly, unused
                    # (w[X_F, l] is still the requested force: a stalled lane is not `lim`)
                if ndone == L:
                    return
        # ---------- phase C: split of F (Eq. 8), engine and fuel, electric chain, accumulations
        if (not MIXED) and nneg == 0:
            nseg, nempty = _phase_c(w, L, ds, inv2ds, vt, enforce_soc, ICE, EL, MIXED, True)
        else:
            nseg, nempty = _phase_c(w, L, ds, inv2ds, vt, enforce_soc, ICE, EL, MIXED, False)
        # -------- fix-up: the Fig. 1 segment changed (scalar search), then this step's fuel
        if ICE and nseg > 0:
            for l in range(L):
                if w[X_MISS, l] == 0.0:
                    continue
                nseg -= 1
                if w[X_CROSS, l] != 0.0:
                    # traction with the fuel floor inside the power range: its exact integral
                    w[X_PE, l] = S.engine_fuel_power(w[X_PICE, l], w[X_H, l], w[C_PICE_MIN, l])
                    w[X_PN, l] = w[X_PE, l] * w[C_INV_PMAX, l]
                pn = w[X_PN, l]
                ne = int(w[C_NE, l])
                ex = w[R_EX:R_EX + ETA_MAX_POINTS, l]
                lo, hi_, xs, ys, ss = S.curve_segment_line(ex, w[R_EY:R_EY + ETA_MAX_POINTS, l],
                                                           w[R_ES:R_ES + ETA_MAX_POINTS, l], ne,
                                                           S.curve_segment(ex, ne, pn))
                w[X_XL, l] = lo
                w[X_XH, l] = hi_
                w[X_XS, l] = xs
                w[X_YS, l] = ys
                w[X_SS, l] = ss
                eta_e = S.curve_value(pn, xs, ys, ss)
                fs, q = S.engine_fuel_step(w[X_PE, l], w[C_INV_LHV, l], eta_e, w[X_VBAR, l], ds)
                hi = (w[C_HI, l] > 0.5) if MIXED else True
                fuel_step = fs if (hi and w[X_PICE, l] > 0.0) else 0.0
                conv_lane = (not EL) or (MIXED and hi and w[C_HE, l] < 0.5)
                if conv_lane:
                    dt = S.engine_travel_time(ds, eta_e, q)
                    w[A_T, l] += dt
                    w[A_ENGINE, l] += S.crank_work(w[X_PICE, l], dt)
                if EL:
                    w[A_FUEL_E, l] += fuel_step * w[C_LHV, l]
                w[A_FUEL, l] += fuel_step
                if nseg == 0:
                    break
        # ------------------------------ fix-up: where the battery ran empty on this segment
        if EL and nempty > 0:
            for l in range(L):
                if w[X_EMPTY_NOW, l] != 0.0:
                    frac = S.empty_fraction(w[X_SOC_PREV, l], w[A_SOC, l], w[C_SOC_LO, l])
                    w[A_EMPTY_D, l] = s[k] + frac * ds
                    nempty -= 1
                    if nempty == 0:
                        break
    for l in range(nl):
        if w[X_DONE, l] == 0.0:
            _finish(w, l, n - 1, s, False, np.nan, n, pref, out[i0 + l])


@njit(cache=True, error_model="numpy")
def _block_conv(params, i0, nl, L, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out):
    wide_vectors()
    _block(params, i0, nl, L, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out, True, False, False)


@njit(cache=True, error_model="numpy")
def _block_bev(params, i0, nl, L, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out):
    wide_vectors()
    _block(params, i0, nl, L, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out, False, True, False)


@njit(cache=True, error_model="numpy")
def _block_hyb(params, i0, nl, L, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out):
    wide_vectors()
    _block(params, i0, nl, L, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out, True, True, False)


@njit(cache=True, error_model="numpy")
def _block_gen(params, i0, nl, L, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out):
    wide_vectors()
    _block(params, i0, nl, L, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out, True, True, True)


@njit(cache=True, parallel=True, error_model="numpy")
def _run_batch_fast(params, s, v_ref, sin_t, cos_t, dmass, enforce_soc, lanes):
    """Same result as :func:`kernel.run_batch` (bit-identical), vectorised across vehicles."""
    nv = params.shape[0]
    out = np.empty((nv, N_SUMMARY))
    nblocks = (nv + lanes - 1) // lanes
    for b in prange(nblocks):
        i0 = b * lanes
        nl = min(lanes, nv - i0)
        conv = True
        bev = True
        hyb = True
        for l in range(nl):
            hi = params[i0 + l, P_HAS_ICE] > 0.5
            he = params[i0 + l, P_HAS_EL] > 0.5
            conv = conv and hi and not he
            bev = bev and he and not hi
            hyb = hyb and he and hi
        if conv:
            _block_conv(params, i0, nl, lanes, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out)
        elif bev:
            _block_bev(params, i0, nl, lanes, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out)
        elif hyb:
            _block_hyb(params, i0, nl, lanes, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out)
        else:
            _block_gen(params, i0, nl, lanes, s, v_ref, sin_t, cos_t, dmass, enforce_soc, out)
    return out


def run_batch_fast(params, s, v_ref, sin_t, cos_t, dmass, enforce_soc, lanes=LANES):
    """Same result as :func:`kernel.run_batch` (bit-identical), vectorised across vehicles.

    ``lanes`` is passed to the compiled code as a run-time value on purpose: with a
    compile-time trip count LLVM fully unrolls the lane loops before its loop
    vectoriser runs, and the unrolled scalar code is not SLP-vectorised.
    """
    params = np.ascontiguousarray(params, dtype=np.float64)
    if params.shape[0] < 3 and lanes == LANES:
        # one or two vehicles: the scalar run_one per vehicle (on this thread) is cheaper
        # than a padded block
        return K.run_batch_serial(params, s, v_ref, sin_t, cos_t, dmass, bool(enforce_soc))
    if not 1 <= lanes <= LMAX:
        raise ValueError(f"lanes must be within 1 .. {LMAX}")
    nv = params.shape[0]
    nblocks = (nv + int(lanes) - 1) // int(lanes)
    per_block = (nv + nblocks - 1) // nblocks
    lanes = min(int(lanes), 8 * ((per_block + 7) // 8))    # as few pad lanes as possible
    return _run_batch_fast(params, s, v_ref,
                           sin_t, cos_t, dmass, bool(enforce_soc), int(lanes))
