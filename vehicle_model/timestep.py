"""Time-domain helpers for coupling the truck model to a time-stepped traffic simulation.

The distance-domain kernel (:mod:`vehicle_model.kernel`) evaluates energy; a
traffic simulation (SUMO) advances in time steps ``dt``. For the coupled run
we need, at every step, two small things with the *same* equations and the
same packed parameter vector (:func:`vehicle_model.simulate.pack_parameters`):

* :func:`accel_max_mps2` -- the largest constant acceleration the powertrain
  can deliver over the next step at speed ``v``, grade, mass and SoC
  (Eq. 1 solved for ``a`` with ``F = F_max`` of Eqs. 6, 7, 16);
* :func:`soc_step` -- the SoC after one step of a given speed change
  (Eqs. 13-18, 28-32), the running estimate that gates the electric limits;
* :func:`regen_decel_mps2` -- the deceleration regeneration alone can give
  (Eq. 1 with the wheel force at Eq. 16's regeneration limit), from which
  :func:`braking_decel_mps2` takes the driver's regeneration-aware braking rate;
* :func:`coupled_command` -- the model's driver in one time step: the speed it
  wants at the end of the step (the cycle's reference speed, the powertrain's
  bound, the comfortable acceleration), the running SoC included;
* :func:`step_friction_j` / :func:`trajectory_friction_j` -- the friction-brake
  energy of a time step (Eq. 8's split with the regeneration limit), used to
  report the braking that traffic forced.

Grade is rise/run, positive UPHILL (the report's ``phi`` is positive
downhill: ``phi = -arctan(grade)``).

No SUMO here: this is pure numba/numpy, usable with any time-stepped driver.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vehicle_model import _step as S
from vehicle_model import kernel as K
from vehicle_model._simd import always_inline

__all__ = ["accel_max_mps2", "soc_step", "drive_limits", "regen_decel_mps2", "braking_decel_mps2",
           "coupled_command", "step_friction_j", "trajectory_friction_j", "speed_cap_mps", "reference_at",
           "DECEL_FLOOR_MPS2"]

#: speed floor of the power limit P/v [m/s] (DESIGN: below it the torque limit holds)
SPEED_FLOOR_MPS = 0.5
#: the driver never plans its braking gentler than this [m/s^2] (assumption: with a weaker
#: regeneration, e.g. a hybrid's, the planned gaps of SUMO's safe-speed model would grow
#: without bound; the friction brake then takes the rest)
DECEL_FLOOR_MPS2 = 0.3


@njit(cache=True)
def drive_limits(p):
    """Wheel force and power limits of both drivelines (Eqs. 6, 7, 11, 16).

    Parameters
    ----------
    p : numpy.ndarray
        Packed parameter vector (``kernel.P_*``).

    Returns
    -------
    numpy.ndarray
        ``[F_T,ice, P_w,ice, F_T,el, P_w,el,max, P_w,el,min]`` [N, W, N, W, W];
        the electric regeneration power limit is negative.
    """
    ft_ice, pw_ice, ft_el, _, pw_el_max, pw_el_min, _, _ = K.drive_constants(p)
    out = np.zeros(5)
    out[0] = ft_ice
    out[1] = pw_ice
    out[2] = ft_el
    out[3] = pw_el_max
    out[4] = pw_el_min
    return out


@njit(cache=True)
def _road_force(p, grade, mass_kg):
    """Eq. (2) without aero at the grade (rise/run, uphill positive) [N]."""
    always_inline()
    ang = math.atan(grade)
    return S.road_force(mass_kg * K.GRAVITY, p[K.P_CRR], math.cos(ang), math.sin(ang))


@njit(cache=True)
def accel_max_mps2(p, speed_mps, grade, mass_kg, soc, dt_s):
    """Largest constant acceleration over the next time step [m/s^2].

    Eq. (1) with the wheel force at its limit, ``F_max(v_bar)`` of Eqs. (6),
    (7) and (16) at the step's mean speed ``v_bar = v + a dt / 2`` (the
    kernel applies the power limit to the mean power of a step the same
    way), aerodynamic drag at ``v_bar``; solved by fixed-point iteration
    (monotone: a higher ``a`` gives a higher ``v_bar`` and a lower force).
    The electric drive delivers no traction at ``soc <= SoC_min`` (Eq. 15).

    Parameters
    ----------
    p : numpy.ndarray
        Packed parameters (:func:`vehicle_model.simulate.pack_parameters`).
    speed_mps : float
        Speed at the start of the step [m/s].
    grade : float
        Road grade, rise/run, positive uphill [-].
    mass_kg : float
        Current vehicle mass (incl. freight changes at stops) [kg].
    soc : float
        Current state of charge [-] (ignored without an electric drive).
    dt_s : float
        Step length [s].

    Returns
    -------
    float
        ``a_max`` [m/s^2]; negative when the truck cannot hold its speed.
    """
    ft_ice, pw_ice, ft_el, _, pw_el, _, _, _ = K.drive_constants(p)
    trac, _ = S.soc_window(p[K.P_HAS_EL] > 0.5, True, soc, p[K.P_SOC_MIN], p[K.P_SOC_MAX])
    if not trac:
        ft_el = 0.0
        pw_el = 0.0
    f_rg = _road_force(p, grade, mass_kg)
    caero = p[K.P_CAERO]
    a = 0.0
    for _ in range(8):
        vbar = speed_mps + 0.5 * a * dt_s
        if vbar < SPEED_FLOOR_MPS:
            vbar = SPEED_FLOOR_MPS
        f_max = S.force_max(ft_ice, pw_ice, ft_el, pw_el, vbar)                 # Eqs. (6), (16)
        a_new = (f_max - S.base_force(f_rg, caero, vbar)) / mass_kg             # Eq. (1)
        if abs(a_new - a) < 1e-9:
            a = a_new
            break
        a = a_new
    return a


@njit(cache=True, inline="always")
def _step_force(p, speed0_mps, speed1_mps, dt_s, grade, mass_kg):
    """The wheel force of one time step [N] (Eq. 1 with the step's mean acceleration) and its
    mean speed [m/s]; ``dt_s > 0``."""
    vbar = 0.5 * (speed0_mps + speed1_mps)
    a = (speed1_mps - speed0_mps) / dt_s
    return mass_kg * a + S.base_force(_road_force(p, grade, mass_kg), p[K.P_CAERO], vbar), vbar


@njit(cache=True)
def soc_step(p, speed0_mps, speed1_mps, dt_s, grade, mass_kg, soc):
    """State of charge after one time step from ``speed0`` to ``speed1`` (Eqs. 13-18, 28-32).

    The wheel force of the step is Eq. (1) with the mean acceleration; the
    electric drive takes all the traction it can (the kernel's split for the
    BEV, and for the hybrid before its ICE threshold rule, which this
    running estimate ignores); braking regenerates up to the motor/pack
    limits, the rest is friction. Only the running estimate that gates the
    powertrain limit during a coupled run; the reported energy comes from
    the distance kernel.

    Returns
    -------
    float
        SoC at the end of the step [-] (``soc`` unchanged without an electric drive).
    """
    if p[K.P_HAS_EL] < 0.5 or dt_s <= 0.0:
        return soc
    _, _, ft_el, ft_regen, pw_el_max, pw_el_min, _, _ = K.drive_constants(p)
    trac, regen = S.soc_window(True, True, soc, p[K.P_SOC_MIN], p[K.P_SOC_MAX])
    f, vbar = _step_force(p, speed0_mps, speed1_mps, dt_s, grade, mass_kg)          # Eq. (1)
    vb = vbar if vbar > SPEED_FLOOR_MPS else SPEED_FLOOR_MPS
    if (f >= 0.0 and not trac) or (f < 0.0 and not regen):
        return soc
    rv = 1.0 / vb
    fel_min = S.regen_force_min(ft_regen, pw_el_min, rv)
    # all the traction the motors can give: the hybrid split without its threshold rule
    f_el, _, _ = S.split_force(f, vb, rv, fel_min, ft_el, pw_el_max, True, True, 1.0, 1.0, 0.0,
                               0.0)
    eta = p[K.P_ETA_EL]
    pm = S.motor_power(f_el * vbar, eta, 1.0 / eta)                                # Eq. (13)
    _, p_bat = S.battery_power(pm, p[K.P_KAPPA], p[K.P_BETA])                      # Eqs. (14), (28)
    return S.soc_after(soc, p_bat, dt_s, 1.0 / p[K.P_CAP])                         # Eq. (18)


@njit(cache=True)
def regen_decel_mps2(p, speed_mps, grade, mass_kg, soc):
    """Deceleration with the regenerative braking force at its limit and no friction brake [m/s^2].

    Eq. (1) solved for ``-a`` with ``F = F_regen,min(v)`` of Eq. (16)
    (:func:`vehicle_model._step.regen_force_min`: torque and power limit of
    the motors and packs), rolling and grade resistance (Eq. 2) and drag at
    ``v``: ``a = (|F_regen| + F_rg + c v^2) / m``. No regeneration without an
    electric drive or at ``soc >= SoC_max`` (Eq. 15): then the road load alone.
    """
    _, _, _, ft_regen, _, pw_el_min, _, _ = K.drive_constants(p)
    _, regen = S.soc_window(p[K.P_HAS_EL] > 0.5, True, soc, p[K.P_SOC_MIN], p[K.P_SOC_MAX])
    vb = speed_mps if speed_mps > SPEED_FLOOR_MPS else SPEED_FLOOR_MPS
    f_regen = S.regen_force_min(ft_regen, pw_el_min, 1.0 / vb) if regen else 0.0
    return (S.base_force(_road_force(p, grade, mass_kg), p[K.P_CAERO], vb) - f_regen) / mass_kg


def braking_decel_mps2(p, speed_mps, mass_kg, comfort_mps2=None) -> float:
    """The driver's regeneration-aware braking rate at ``speed_mps`` on the flat [m/s^2].

    An electric drive brakes no harder than regeneration can absorb
    (:func:`regen_decel_mps2` with regeneration allowed), at most the
    comfortable rate (:data:`vehicle_model.driver.DECEL_COMFORT_MPS2`) and not
    below :data:`DECEL_FLOOR_MPS2`; a truck without an electric drive brakes at
    the comfortable rate (its friction brake takes all of it in any case).

    Parameters
    ----------
    p : numpy.ndarray
        Packed parameters.
    speed_mps : float
        The speed it brakes from [m/s] (regeneration's power limit binds more at
        higher speed, so the rate at the highest speed holds for all lower ones).
    mass_kg : float
        Vehicle mass [kg].
    comfort_mps2 : float, optional
        Comfortable deceleration (default the driver's).
    """
    from vehicle_model.driver import DECEL_COMFORT_MPS2

    comfort = DECEL_COMFORT_MPS2 if comfort_mps2 is None else float(comfort_mps2)
    if p[K.P_HAS_EL] < 0.5:
        return comfort
    soc_regen = 0.5 * (p[K.P_SOC_MIN] + p[K.P_SOC_MAX])
    a = float(regen_decel_mps2(p, float(speed_mps), 0.0, float(mass_kg), soc_regen))
    return min(comfort, max(DECEL_FLOOR_MPS2, a))


@njit(cache=True)
def coupled_command(p, dist_m, speed_ref_mps, grade, mass_kg, d_m, v, v_prev, soc, k_prev, dt_s,
                    accel_comfort_mps2, speed_creep_mps):
    """The model's driver in one time step of a coupled run.

    Parameters
    ----------
    p : numpy.ndarray
        Packed parameters.
    dist_m, speed_ref_mps, grade, mass_kg : numpy.ndarray
        The cycle's grid [m] (any spacing), its reference speed ``v_ref`` [m/s]
        (limits, curves, stops, the driver's anticipation: the ``--traffic none``
        driver), grade (rise/run, uphill positive) and mass profile [kg].
    d_m, v : float
        Distance along the cycle [m] and speed [m/s] now.
    v_prev, soc, k_prev : float, float, int
        Speed and SoC one step ago and the grid index then (for :func:`soc_step`).
    dt_s : float
        Step [s].
    accel_comfort_mps2 : float
        The driver's comfortable acceleration [m/s^2].
    speed_creep_mps : float
        Least speed commanded while the powertrain allows it [m/s]: the stops
        and the route end are approached by SUMO's own stop logic (its safe
        speed), so the command must not stand the truck still short of them.

    Returns
    -------
    (v_cmd, a_max, soc, k)
        The wanted speed at the end of the step [m/s]: ``min(v_ref(d + v dt)``
        (:func:`reference_at`)``,
        v + min(a_max, a_comfort) dt)``, at least ``min(v_creep, v + a_max dt)``
        and >= 0; the powertrain's bound ``a_max`` (:func:`accel_max_mps2`)
        [m/s^2]; the running SoC after the step just driven; the grid index of ``d``.
    """
    n = dist_m.size
    soc = soc_step(p, v_prev, v, dt_s, grade[k_prev], mass_kg[k_prev], soc)
    k = np.searchsorted(dist_m, d_m, side="right") - 1
    if k < 0:
        k = 0
    if k > n - 2:
        k = n - 2
    a_max = accel_max_mps2(p, v, grade[k], mass_kg[k], soc, dt_s)
    a_up = a_max if a_max < accel_comfort_mps2 else accel_comfort_mps2
    v_cmd = reference_at(dist_m, speed_ref_mps, d_m + v * dt_s)
    up = v + a_up * dt_s
    if v_cmd > up:
        v_cmd = up
    floor = v + a_max * dt_s
    if floor > speed_creep_mps:
        floor = speed_creep_mps
    if v_cmd < floor:
        v_cmd = floor
    if v_cmd < 0.0:
        v_cmd = 0.0
    return v_cmd, a_max, soc, k


@njit(cache=True)
def step_friction_j(p, speed0_mps, speed1_mps, dt_s, grade, mass_kg, soc):
    """Friction-brake energy of one time step from ``speed0`` to ``speed1`` [J] (>= 0).

    The wheel force of Eq. (1) with the step's mean acceleration; a braking
    force beyond the regeneration limit (Eq. 16, SoC-gated by Eq. 15; zero
    without an electric drive) goes to the friction brake (Eq. 8,
    :func:`vehicle_model._step.split_force`).
    """
    if dt_s <= 0.0 or speed1_mps >= speed0_mps:
        return 0.0
    _, _, ft_el, ft_regen, pw_el_max, pw_el_min, _, _ = K.drive_constants(p)
    has_el = p[K.P_HAS_EL] > 0.5
    _, regen = S.soc_window(has_el, True, soc, p[K.P_SOC_MIN], p[K.P_SOC_MAX])
    f, vbar = _step_force(p, speed0_mps, speed1_mps, dt_s, grade, mass_kg)          # Eq. (1)
    if f >= 0.0:
        return 0.0
    vb = vbar if vbar > SPEED_FLOOR_MPS else SPEED_FLOOR_MPS
    rv = 1.0 / vb
    fel_min = S.regen_force_min(ft_regen, pw_el_min, rv) if regen else 0.0
    _, _, f_fric = S.split_force(f, vb, rv, fel_min, ft_el, pw_el_max, False, has_el, 1.0, 1.0,
                                 0.0, 0.0)
    return -f_fric * vbar * dt_s


@njit(cache=True)
def step_braking_j(p, speed0_mps, speed1_mps, dt_s, grade, mass_kg):
    """Braking work at the wheel of one time step [J] (>= 0): Eq. (1)'s force with the step's
    mean acceleration, where it brakes (regeneration and friction brake together)."""
    if dt_s <= 0.0 or speed1_mps >= speed0_mps:
        return 0.0
    f, vbar = _step_force(p, speed0_mps, speed1_mps, dt_s, grade, mass_kg)
    return -f * vbar * dt_s if f < 0.0 else 0.0


@njit(cache=True)
def trajectory_friction_parts_j(p, speed_mps, dt_s, grade, mass_kg, soc0, decel_mps2):
    """Per step of a trajectory (arrays of its samples): the friction-brake energy
    (:func:`step_friction_j`) and its part beyond what braking at ``decel_mps2`` would send to
    the friction brake [J] (both >= 0; the part is 0 where the step brakes at most that hard).

    ``out[i]`` is the step from sample ``i`` to ``i + 1`` (the last is 0); ``grade`` and
    ``mass_kg`` at the step's start; the SoC that gates the regeneration (Eq. 15) is the
    running estimate of :func:`soc_step` from ``soc0``. The step's braking work
    (:func:`step_braking_j`) times the friction share of a step from the same speed at
    ``decel_mps2`` (:func:`step_friction_j` over :func:`step_braking_j` of that step; 1
    without an electric drive, ~0 where regeneration takes it all) is the friction the
    driver's own rate would have cost; the part is the step's friction beyond it.
    """
    n = speed_mps.size
    fric = np.zeros(n)
    extra = np.zeros(n)
    soc = soc0
    for i in range(n - 1):
        v0 = speed_mps[i]
        v1 = speed_mps[i + 1]
        dt = dt_s[i]
        fr = step_friction_j(p, v0, v1, dt, grade[i], mass_kg[i], soc)
        fric[i] = fr
        if fr > 0.0 and (v0 - v1) > decel_mps2 * dt:
            vg = v0 - decel_mps2 * dt
            vg = vg if vg > 0.0 else 0.0
            bg = step_braking_j(p, v0, vg, dt, grade[i], mass_kg[i])
            share = step_friction_j(p, v0, vg, dt, grade[i], mass_kg[i], soc) / bg if bg > 0.0 else 0.0
            ex = fr - share * step_braking_j(p, v0, v1, dt, grade[i], mass_kg[i])
            extra[i] = ex if ex > 0.0 else 0.0
        soc = soc_step(p, v0, v1, dt, grade[i], mass_kg[i], soc)
    return fric, extra


@njit(cache=True)
def trajectory_friction_j(p, speed_mps, dt_s, grade, mass_kg, soc0):
    """:func:`step_friction_j` of every step of a trajectory [J]
    (:func:`trajectory_friction_parts_j`'s first part)."""
    return trajectory_friction_parts_j(p, speed_mps, dt_s, grade, mass_kg, soc0, np.inf)[0]


@njit(cache=True)
def speed_cap_mps(dist_m, speed_ref_mps, d_m, v, dt_s, speed_creep_mps):
    """The model driver's reference speed where the next step ends, ``v_ref(d + v dt)`` [m/s],
    at least ``speed_creep_mps`` (replay: the cap of SUMO's driver; stops are SUMO's)."""
    cap = reference_at(dist_m, speed_ref_mps, d_m + v * dt_s)
    return cap if cap > speed_creep_mps else speed_creep_mps


@njit(cache=True)
def reference_at(dist_m, speed_ref_mps, x_m):
    """The reference speed at ``x_m`` between grid points [m/s]: constant acceleration within a
    segment (``v^2`` linear in the distance, the kernel's stepping, Eq. 3), clamped to the grid."""
    n = dist_m.size
    if x_m <= dist_m[0]:
        return speed_ref_mps[0]
    if x_m >= dist_m[n - 1]:
        return speed_ref_mps[n - 1]
    k = np.searchsorted(dist_m, x_m, side="right") - 1
    v0 = speed_ref_mps[k]
    v1 = speed_ref_mps[k + 1]
    f = (x_m - dist_m[k]) / (dist_m[k + 1] - dist_m[k])
    return np.sqrt(v0 * v0 + (v1 * v1 - v0 * v0) * f)
