"""The per-step physics of the distance-domain model, written once (Eqs. 1-18, 28-33 of [1]).

Small scalar functions that LLVM inlines into every compiled caller
(:func:`vehicle_model._simd.always_inline`). So the one-vehicle kernel
(:func:`vehicle_model.kernel.run_one`), the SIMD lane loops of the batch kernel
(:mod:`vehicle_model.kernel_batch`, where LLVM vectorises the inlined code across
configurations) and the time-step helpers of the traffic coupling
(:mod:`vehicle_model.timestep`) perform the same floating-point operations in the
same order. That is why the batch kernel is
bit-identical to ``run_one``.

Rules that keep the lane loops vectorisable: no loops, no array access, only
conditional expressions (``x if c else y``, which LLVM turns into selects);
the flags ``ICE`` and ``EL`` are compile-time constants of the batch kernel's
variants (an absent driveline's code is dropped), True in ``run_one``.

Units: SI. ``ds`` is the length of the grid segment [m], ``inv2ds = 0.5 / ds``;
``v0``, ``v1`` the speeds at its start and end [m/s]; inside a segment the
acceleration is constant (docs/model.md, "Distance-domain stepping").

References
----------
[1] The model report, docs/model.md.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vehicle_model import _cache  # noqa: F401  (kernel caches follow this file's changes)
from vehicle_model._simd import always_inline

GRAVITY = 9.81          # [m/s^2]

#: compiled once; :func:`~vehicle_model._simd.always_inline` (first in every body) makes LLVM
#: inline the machine code into each caller
_jit = njit(cache=True, error_model="numpy")

#: Newton's stopping step, relative to ``1 + u`` [-] (see :func:`newton_step`)
NEWTON_TOL = 1e-8


# ------------------------------------------------------------- road load (Eqs. 1, 2, 4)

@_jit
def mass_term(m, caero, ds):
    """``A = m + c ds`` [kg]: Eq. (1) with the exact mean ``v^2 = v0^2 + a ds`` is ``F = A a + B``."""
    always_inline()
    return m + caero * ds


@_jit
def caero_at(c0, c1, c2, c3, v_lo, v_hi, v):
    """``0.5 rho_a CdA(v)`` [kg/m] at speed ``v``: the speed-dependent drag area (VECTO's
    crosswind correction) as a cubic in ``u = clamp(v, v_lo, v_hi) - v_lo``, held constant
    outside ``[v_lo, v_hi]``; with ``c1 = c2 = c3 = 0`` the constant ``c0`` of Eq. (2)."""
    always_inline()
    vc = v_lo if v < v_lo else (v_hi if v > v_hi else v)
    u = vc - v_lo
    return c0 + u * (c1 + u * (c2 + u * c3))


@_jit
def road_force(mg, crr, cos_t, sin_t):
    """Rolling and grade resistance ``m g (f_r cos + sin)`` [N] (Eq. 2, ``phi`` = -angle)."""
    always_inline()
    return mg * (crr * cos_t + sin_t)


@_jit
def base_force(f_rg, caero, v0):
    """``B = F_rg + c v0^2`` [N]: the force at zero acceleration over the segment (Eq. 1)."""
    always_inline()
    return f_rg + caero * (v0 * v0)


@_jit
def requested_force(A, B, v0, v1, inv2ds):
    """Wheel force [N] to reach ``v1`` at the segment's end (Eq. 5, first case)."""
    always_inline()
    a_req = (v1 * v1 - v0 * v0) * inv2ds
    return A * a_req + B


@_jit
def braking_force_min(brake_decel, m):
    """Friction-brake capability ``-a_brake m`` [N] (Eq. 7's bound on F_fri)."""
    always_inline()
    return -brake_decel * m


@_jit
def kinematics(v0, v1, ds, inv2ds):
    """Mean speed [m/s], its reciprocal, travel time [s] (Eq. 9, ``dt = 2 ds / (v0 + v1)``)
    and acceleration [m/s^2] of the segment; ``(vbar, 1 / vbar, dt, a)``.

    The one division of the step: every other ``/ vbar`` of the step uses the reciprocal.
    """
    always_inline()
    vbar = 0.5 * (v0 + v1)
    rv = 1.0 / vbar
    a = (v1 * v1 - v0 * v0) * inv2ds
    return vbar, rv, ds * rv, a


@_jit
def wheel_force(A, B, a):
    """Wheel force ``F = A a + B`` [N] at acceleration ``a`` (Eq. 1)."""
    always_inline()
    return A * a + B


@_jit
def aero_work(caero_ds, v0, a, ds):
    """Aerodynamic work of the segment ``c ds (v0^2 + a ds)`` [J] (Eq. 2, exact mean v^2)."""
    always_inline()
    return caero_ds * (v0 * v0 + a * ds)


@_jit
def kinetic_work(m, a, ds):
    """Change of kinetic energy over the segment ``m a ds`` [J]."""
    always_inline()
    return m * a * ds


@_jit
def road_sums(sc, ss, sdc, sds, ds, cos_t, sin_t, dmass):
    """The road sums of :func:`road_energy` with one more segment of length ``ds``."""
    always_inline()
    cds = cos_t * ds
    sds_ = sin_t * ds
    return sc + cds, ss + sds_, sdc + dmass * cds, sds + dmass * sds_


@_jit
def road_energy(m0, crr, sc, ss, sdc, sds):
    """Rolling and potential energy [J] from the road sums over the driven segments.

    ``sc, ss`` = sum of ``cos ds``, ``sin ds`` of the road angle; ``sdc, sds`` = the same
    weighted by the freight mass change (``m_k = m0 + dmass_k``, Eq. 4). They do not
    depend on the speed, so the kernels compute them once at the end.
    """
    always_inline()
    rolling = (m0 * sc + sdc) * GRAVITY * crr
    potential = (m0 * ss + sds) * GRAVITY
    return rolling, potential


# ------------------------------------------------------- powertrain limits (Eqs. 6, 7, 16)

@_jit
def driveline_force(ft, pw, vbar):
    """Eq. (6) for one driveline: ``min(F_T, P / vbar)`` [N]."""
    always_inline()
    return pw / vbar if pw < ft * vbar else ft


@_jit
def driveline_force_rv(ft, pw, rv):
    """:func:`driveline_force` with the reciprocal mean speed ``rv = 1 / vbar``."""
    always_inline()
    fp = pw * rv
    return fp if fp < ft else ft


@_jit
def force_max(ft1, pw1, ft2, pw2, vbar):
    """Eq. (6) summed over the engine (1) and electric (2) drivelines at mean speed vbar [N]."""
    always_inline()
    return driveline_force(ft1, pw1, vbar) + driveline_force(ft2, pw2, vbar)


@_jit
def over_limit(f, vbar, ft1, pw1, ft2, pw2):
    """True where the force ``f`` at mean speed ``vbar`` exceeds Eq. (6)'s limit.

    With one driveline (or none at its limit) the check needs no division.
    """
    always_inline()
    return (((f > ft1) | (f * vbar > pw1)) if pw2 == 0.0 else
            (((f > ft2) | (f * vbar > pw2)) if pw1 == 0.0 else
             (f > force_max(ft1, pw1, ft2, pw2, vbar))))


@_jit
def pack_power_limits(beta, pmax, pch):
    """Electric power limits of all motors ``X`` [W] from the pack limits, Eq. (16) exactly.

    ``P_bat = X + beta X^2`` (Eqs. 14, 28-29) within ``[-pch, pmax]``; returns
    ``(x_max, x_min)``.
    """
    always_inline()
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


@_jit
def motor_power_limits(x_max, x_min, kappa, pm_rated, pm_regen_rated):
    """Shaft power limits of all motors [W] (Eqs. 16, 31-32): the pack's ``X`` through
    ``1 +- kappa``, capped by the motors' ratings; ``(pm_max >= 0, pm_min <= 0)``."""
    always_inline()
    pm_max = x_max / (1.0 + kappa)
    if pm_max > pm_rated:
        pm_max = pm_rated
    pm_min = x_min / (1.0 - kappa)
    if pm_min < -pm_regen_rated:
        pm_min = -pm_regen_rated
    return pm_max, pm_min


@_jit
def soc_window(has_el, enforce_soc, soc, soc_lo, soc_hi):
    """Eq. (15): electric traction above SoC_min, regeneration below SoC_max; ``(trac, regen)``."""
    always_inline()
    trac = has_el & ((not enforce_soc) | (soc > soc_lo))
    regen = has_el & ((not enforce_soc) | (soc < soc_hi))
    return trac, regen


@_jit
def regen_force_min(ft_regen, pw_regen, rv):
    """Largest regenerative wheel force (most negative) [N] at the mean speed ``1 / rv``
    (Eq. 16): ``max(-F_T,regen, P_regen / vbar)``."""
    always_inline()
    f0 = -ft_regen
    fp = pw_regen * rv
    return fp if fp > f0 else f0


# ------------------------------------------------------ the power-limited step (Eq. 5)

@_jit
def newton_start(v0, A, B, vt, ft1, pw1, ft2, pw2, inv2ds, ICE, EL):
    """Start of the Newton solve (Eq. 5, second case): one Newton step from ``u = v0``.

    ``h`` is convex, so that step lands at or above the largest root wherever
    ``h'(v0) > 0``; the start is the lower of it and the requested speed ``vt``
    (which is above the root). Halves the iterations (the speed changes little
    within a segment).
    """
    always_inline()
    un, bad, _ = newton_step(v0, A, B, v0, ft1, pw1, ft2, pw2, inv2ds, ICE, EL)
    return un if ((not bad) & (un < vt)) else vt


@_jit
def newton_step(v0, A, B, u, ft1, pw1, ft2, pw2, inv2ds, ICE, EL):
    """One Newton iteration on ``h(u) = F(u) vbar - sum min(F_T vbar, P)`` (Eq. 5, second case).

    ``h`` is convex in the end speed ``u``, so from the requested speed the iterates
    decrease monotonically to the largest feasible ``u``. Returns ``(u_new, bad, done)``:
    ``bad`` where the iteration cannot go on (``h' <= 0`` or ``u_new <= 0``: the truck
    stalls), ``done`` where it converged: where the step ``du`` is below
    :data:`NEWTON_TOL` ``(1 + u)``, the new iterate is exact to round-off (Newton's error
    after a step is of order ``du^2 / u``).
    """
    always_inline()
    vb = 0.5 * (v0 + u)
    a2 = A * inv2ds                       # (loop invariants: LLVM hoists them)
    fu = a2 * (u * u - v0 * v0) + B
    h = fu * vb
    dh = 2.0 * a2 * u * vb + 0.5 * fu
    if ICE:
        c1 = ft1 * vb < pw1
        h = (h - ft1 * vb) if c1 else (h - pw1)
        dh = (dh - 0.5 * ft1) if c1 else dh
    if EL:
        c2 = ft2 * vb < pw2
        h = (h - ft2 * vb) if c2 else (h - pw2)
        dh = (dh - 0.5 * ft2) if c2 else dh
    du = h / dh
    un = u - du
    bad = (dh <= 0.0) | (un <= 0.0)
    done = du < NEWTON_TOL * (1.0 + un)
    return un, bad, done


@_jit
def limited_step(v0, A, B, u, ft1, pw1, ft2, pw2, ds):
    """The force exactly on Eq. (6)'s limit at the solved mean speed; ``(F, ok, v1)``.

    ``ok`` is False where even that force leaves no speed at the segment's end (stall).
    """
    always_inline()
    f = force_max(ft1, pw1, ft2, pw2, 0.5 * (v0 + u))
    a = (f - B) / A
    u2 = v0 * v0 + 2.0 * a * ds
    return f, u2 > 1e-12, np.sqrt(u2)


@_jit
def braking_speed(v0, A, B, f_min, ds):
    """End speed [m/s] with the wheel force at the friction-brake bound (Eq. 5, third case)."""
    always_inline()
    a = (f_min - B) / A
    u2 = v0 * v0 + 2.0 * a * ds
    return np.sqrt(u2) if u2 > 0.0 else 0.0


@_jit
def stall_distance(v0, A, B, ft1, pw1, ft2, pw2, ds):
    """Where the truck stops inside a segment it cannot climb [m from the segment's start]."""
    always_inline()
    vb = 0.5 * v0
    f = force_max(ft1, pw1, ft2, pw2, vb) if vb > 0 else ft1 + ft2
    a = (f - B) / A
    dstop = 0.0
    if a < 0.0:
        dstop = v0 * v0 / (-2.0 * a)
        if dstop > ds:
            dstop = ds
    return dstop


# ------------------------------------------- split of the wheel force (Eq. 8, Section 2.3)

@_jit
def split_force(f, vbar, rv, fel_min, ft2, pw2, hybrid, has_el, eta_ice, inv_eta_ice, p_th,
                ft_ice):
    """Wheel force of the electric drive, the engine and the friction brake [N].

    Traction: a battery-electric truck's motors carry all of it; a hybrid's motors
    deliver up to their (SoC-gated, Eq. 15) limit first and the engine the rest,
    but the engine never runs below ``P_ice,th``: it then runs at the threshold and
    the surplus charges the battery, within the regeneration limit ``fel_min``.
    Braking: regeneration down to ``fel_min``, the friction brake the rest.
    ``rv = 1 / vbar``. Returns ``(f_el, f_ice, f_fric)``.
    """
    always_inline()
    pos = f >= 0.0
    fel_max = driveline_force_rv(ft2, pw2, rv)
    fel_h = f if f < fel_max else fel_max
    f_el_p = fel_h if hybrid else (f if has_el else 0.0)
    f_ice_p = f - f_el_p
    p_ice_h = f_ice_p * vbar * inv_eta_ice
    f_ice_th = p_th * eta_ice * rv
    f_ice_th = ft_ice if f_ice_th > ft_ice else f_ice_th
    f_el_new = f - f_ice_th
    f_el_new = fel_min if f_el_new < fel_min else f_el_new
    hyb_on = hybrid & (f_ice_p > 0.0)
    apply = hyb_on & (p_ice_h < p_th) & (f_el_new < f_el_p)
    f_el_p2 = f_el_new if apply else f_el_p
    f_ice_p2 = (f - f_el_p2) if apply else f_ice_p
    f_ice_p3 = 0.0 if ((not hyb_on) & (f_ice_p2 < 0.0)) else f_ice_p2
    f_el_n = f if f > fel_min else fel_min
    f_el = f_el_p2 if pos else f_el_n
    f_ice = f_ice_p3 if pos else 0.0
    f_fric = 0.0 if pos else f - f_el_n
    return f_el, f_ice, f_fric


# ---------------------------------------------------------------- engine (Eqs. 10-12)

@_jit
def engine_power(f_ice, vbar, inv_eta_ice):
    """Engine power [W] for the engine's wheel force (Eqs. 10-11, ``eta_ctr``)."""
    always_inline()
    return f_ice * vbar * inv_eta_ice


@_jit
def engine_fuel_power(p_ice, h, p_ice_min):
    """The power whose fuel the engine burns over the segment [W]: the time mean of
    ``max(P(t), P_ice,min)`` (docs/model.md, "Engine").

    With constant acceleration the engine power is linear in time over the segment,
    from ``p_ice - h`` to ``p_ice + h`` (``p_ice`` its mean, ``h >= 0`` half its
    spread, :func:`engine_power_spread`). Where the floor lies between the two
    ends the floor's share is integrated exactly:
    ``p_ice + (P_min - P_lo)^2 / (4 h)``; otherwise ``max(p_ice, P_min)``.
    """
    always_inline()
    lo = p_ice - h
    e = p_ice_min - lo
    cross = (lo < p_ice_min) & (p_ice + h > p_ice_min)
    return (p_ice + e * e / (4.0 * h)) if cross else (p_ice if p_ice > p_ice_min else p_ice_min)


@_jit
def floor_crossed(p_ice, h, p_ice_min):
    """True where the fuel floor lies strictly inside the segment's engine power range
    ``(p_ice - h, p_ice + h)``: there :func:`engine_fuel_power` integrates it exactly (the
    one case that needs its division); elsewhere it is ``max(p_ice, P_min)``."""
    always_inline()
    return (p_ice - h < p_ice_min) & (p_ice + h > p_ice_min)


@_jit
def engine_traction_side(f_ice, vbar, inv_eta_ice, p_aux):
    """:func:`engine_side` where the wheels do not brake (``f_fric = 0``): the crank power
    ``F_ice vbar / eta_ctr + P_aux`` [W] (the same operations, so the same value)."""
    always_inline()
    return f_ice * vbar * inv_eta_ice + p_aux


@_jit
def engine_traction_spread(f_ice, v0, v1, inv_eta_ice):
    """:func:`engine_power_spread` with ``F_eb = 0`` (traction): ``|F_ice (v1 - v0) / eta_ctr| / 2``
    [W] (``x - 0 eta = x``: the same value)."""
    always_inline()
    return 0.5 * abs(f_ice * inv_eta_ice * (v1 - v0))


@_jit
def engine_floor(p_ice_min, f_eb):
    """The fuel floor of the step [W]: ``P_ice,min`` for propulsion (Eqs. 10-11); none
    while the wheels brake and the engine fires only for what the auxiliaries need
    beyond them (``f_eb > 0``): it then burns the fuel of that power at the efficiency
    of the curve's first point (continuous down to fuel cut-off; docs/model.md)."""
    always_inline()
    return p_ice_min if f_eb <= 0.0 else 0.0


@_jit
def engine_power_spread(f_ice, f_eb, v0, v1, inv_eta_ice, eta_ice):
    """Half the change of the engine power over the segment [W]: ``|k (v1 - v0)| / 2`` with
    ``k = F_ice / eta_ctr`` (traction) or ``-F_eb eta_ctr`` (the wheels drive the engine)."""
    always_inline()
    return 0.5 * abs((f_ice * inv_eta_ice - f_eb * eta_ice) * (v1 - v0))


@_jit
def engine_side(f_ice, f_fric, vbar, rv, inv_eta_ice, eta_ice, p_aux, f_drag):
    """The engine's share of braking and its crank power (Eq. 11 with auxiliaries and drag).

    Traction (``f_fric = 0``): crank power ``F_ice vbar / eta_ctr + P_aux``. Braking
    (``f_fric < 0``: what regeneration left to the brakes): the engine stays
    coupled and takes from the wheels up to ``(F_drag + P_aux / vbar) / eta_ctr``
    (``F_drag``: its motoring drag as a wheel force, fuel cut off); where the wheels
    give less than the auxiliaries need, the engine fires for the rest. Returns
    ``(F_eb, P_crank)``: the wheel force the engine side absorbs (>= 0, taken off
    the friction brake) and the crank power (> 0: firing).
    """
    always_inline()
    b = -f_fric
    aux_w = p_aux * rv * inv_eta_ice
    cap = f_drag * inv_eta_ice + aux_w
    f_eb = b if b < cap else cap
    p_brk = (p_aux - b * vbar * eta_ice) if b < aux_w else 0.0
    p_trac = f_ice * vbar * inv_eta_ice + p_aux
    return (f_eb, p_brk) if b > 0.0 else (0.0, p_trac)


@_jit
def engine_drag_work(f_eb, ds, eta_ice, p_aux, dt):
    """Energy the motored engine's drag absorbs over the segment [J] (crank side): what the
    wheels deliver beyond the auxiliaries' ``P_aux dt``."""
    always_inline()
    e = f_eb * ds * eta_ice - p_aux * dt
    return e if e > 0.0 else 0.0


@_jit
def curve_value(pn, xs, ys, ss):
    """Fig. 1: ``eta_max(P / P_max)`` on the curve segment through ``(xs, ys)`` with slope ``ss``
    (linear interpolation, held constant outside the curve: = ``np.interp``)."""
    always_inline()
    return ys + (pn - xs) * ss


@_jit
def curve_segment(x, ne, pn):
    """Segment ``j`` (0 .. ne) of the curve's points ``x[0 .. ne-1]`` that holds ``pn``:
    ``x[j-1] < pn <= x[j]``, with ``x[-1] = -inf`` and ``x[ne] = +inf``."""
    always_inline()
    j = 0
    while j < ne and pn > x[j]:
        j += 1
    return j


@_jit
def curve_segment_line(x, y, slope, ne, j):
    """Bounds and line of segment ``j`` (:func:`curve_segment`): ``(lo, hi, xs, ys, ss)``.

    The two end segments extend the curve flat (slope 0 through its first and last
    point), so :func:`curve_value` needs no clamp.
    """
    always_inline()
    lo = x[j - 1] if j > 0 else -np.inf
    hi = x[j] if j < ne else np.inf
    if j == 0:
        return lo, hi, x[0], y[0], 0.0
    if j == ne:
        return lo, hi, x[ne - 1], y[ne - 1], 0.0
    return lo, hi, x[j - 1], y[j - 1], slope[j - 1]


@_jit
def engine_work(f_ice, ds, factor):
    """Engine work of the segment ``F_ice ds / eta_ctr`` [J] (``factor = 1 / eta_ctr``; with
    ``1 / eta_ctr - 1`` the engine transmission's loss)."""
    always_inline()
    return f_ice * ds * factor


@_jit
def ice_below_threshold(p_ice, p_th):
    """True where a running hybrid engine is below ``P_ice,th`` (Section 2.3, rule 2)."""
    always_inline()
    return (p_ice > 0.0) & (p_ice < p_th * (1.0 - 1e-9))


@_jit
def engine_fuel_step(pe, inv_lhv, eta, vbar, ds):
    """Fuel burnt over the segment [kg], Eq. (12) times Eq. (9): ``P ds / (eta E_pgf vbar)``.

    One division, ``q = 1 / (vbar eta)``, returned too: a conventional truck's travel
    time is ``ds eta q`` (:func:`engine_travel_time`), so its step needs no other.
    Returns ``(fuel_kg, q)``.
    """
    always_inline()
    q = 1.0 / (vbar * eta)
    return pe * inv_lhv * ds * q, q


@_jit
def engine_travel_time(ds, eta, q):
    """Travel time ``ds / vbar`` [s] (Eq. 9) from :func:`engine_fuel_step`'s ``q``."""
    always_inline()
    return ds * eta * q


@_jit
def fuel_rate(pe, inv_lhv, eta):
    """Fuel mass flow [kg/s] at the best-efficiency point, Eq. (12): ``P / (eta E_pgf)``."""
    always_inline()
    return pe * inv_lhv / eta


# --------------------------------------------------- electric drive (Eqs. 13-18, 28-33)

@_jit
def motor_power(p_w, eta_tr, inv_eta_tr):
    """Eq. (13): shaft power of all motors [W] for the electric drive's wheel power."""
    always_inline()
    return p_w * inv_eta_tr if p_w >= 0.0 else p_w * eta_tr


@_jit
def motor_loss(pm, kappa):
    """Eqs. (30)-(32): ``P_loss = 2 k_w w^2 = kappa |P_em|`` on the optimal line [W]."""
    always_inline()
    return kappa * abs(pm)


@_jit
def battery_power(pm, kappa, beta):
    """Eqs. (14), (28), (29): ``X = P_em + P_loss``, ``P_bat = X + beta X^2``; ``(X, P_bat)``."""
    always_inline()
    return battery_power_aux(pm, kappa, beta, 0.0)


@_jit
def battery_power_aux(pm, kappa, beta, p_aux):
    """:func:`battery_power` with the electric auxiliaries ``P_aux`` on the packs' bus:
    ``X = P_em + P_loss + P_aux``, ``P_bat = X + beta X^2``; ``(X, P_bat)``."""
    always_inline()
    x = pm + motor_loss(pm, kappa) + p_aux
    return x, x + pack_loss(x, beta)


@_jit
def transmission_loss(pm, p_w):
    """Loss of the electric drive's transmission ``|P_em - P_w|`` [W] (Eq. 13)."""
    always_inline()
    return abs(pm - p_w)


@_jit
def battery_energy_flows(p_bat, dt, braking):
    """Energy out of and into the packs over a step [J]: ``(out, in, regenerated, ice_charging)``.

    ``in`` and its parts are negative (``P_bat dt`` for charging); charging while
    braking is regeneration, while driving the hybrid engine's surplus (Section 2.3).
    """
    always_inline()
    e = p_bat * dt
    dis = p_bat >= 0.0
    return (e if dis else 0.0, 0.0 if dis else e, e if ((not dis) & braking) else 0.0,
            e if ((not dis) & (not braking)) else 0.0)


@_jit
def runs_empty(soc_new, soc_lo, p_bat):
    """True where a discharging step reaches ``SoC_min`` (Eq. 15; the step completes)."""
    always_inline()
    return (soc_new <= soc_lo) & (p_bat > 0.0)


@_jit
def pack_loss(x, beta):
    """Eq. (28): the packs' ``I^2 R`` loss ``beta X^2`` [W]."""
    always_inline()
    return beta * x * x


@_jit
def soc_after(soc, p_bat, dt, inv_cap):
    """Eq. (18) over one step: ``SoC - P_bat dt / (n_pack C_pack)`` (``inv_cap = 1 / (n C)``)."""
    always_inline()
    return soc - p_bat * dt * inv_cap


@_jit
def empty_fraction(soc, soc_new, soc_lo):
    """Where inside the step the SoC reached ``SoC_min`` (linear in the step) [0..1]."""
    always_inline()
    return (soc - soc_lo) / (soc - soc_new)


@_jit
def battery_throughput(out_j, in_j):
    """Eq. (33)'s driving part ``int |P_bat| dt`` [J] from the energy out of and into the packs."""
    always_inline()
    return out_j + in_j


# ---------------------------------------------------- identities of the split (Eq. 8)

@_jit
def conventional_energy(traction, braking, friction, fuel, inv_eta_ice, eta_ice, lhv):
    """Conventional truck: transmission loss (both directions: traction and what the
    engine side took of the braking) and fuel energy [J]."""
    always_inline()
    return (traction * (inv_eta_ice - 1.0) + (braking - friction) * (1.0 - eta_ice), fuel * lhv)


@_jit
def crank_work(p_ice, dt):
    """Positive crank work of the segment ``max(P, 0) dt`` [J] (``dt``: the step's travel time,
    Eq. 9; a conventional truck's from :func:`engine_travel_time`, so that its step needs no
    division beyond the fuel's)."""
    always_inline()
    return p_ice * dt if p_ice > 0.0 else 0.0


@_jit
def electric_wheel_work(traction, braking, friction):
    """Battery-electric truck: wheel work of the electric drive [J] (all but friction)."""
    always_inline()
    return traction - braking + friction
