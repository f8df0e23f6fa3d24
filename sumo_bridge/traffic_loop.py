"""The SUMO step loop of the traffic modes: the model's driver drives the trucks, SUMO says what is safe.

:func:`run_loop` steps a started libsumo simulation. Per step it reads one
subscription per tracked truck (speed, lane, lane position, route index,
odometer, stop state) and appends it to the truck's record; the mapping onto
the route's distance grid is done once at the end, vectorised
(:func:`_finish`).

The driver (docs/traffic.md, "One driver"):

* at departure the evaluated truck's vehicle takes the model driver's
  parameters: ``accel`` = the comfortable acceleration, ``decel`` = the
  regeneration-aware braking rate (:func:`vehicle_model.timestep.braking_decel_mps2`;
  SUMO's safe-speed model plans every anticipated stop, light and leader
  with it), ``sigma`` 0 and the static cycle's ``speedFactor`` (``emergencyDecel``
  stays the vType's, for real emergencies); ``driver="sumo"`` keeps the
  scenario's vType and SUMO's driver;
* ``replay``: SUMO's car-following model drives with those parameters; the
  truck's maximum speed is capped at each position by the model driver's
  reference speed ahead (curve speeds, anticipation of limits and stops:
  ``vehicle.setMaxSpeed`` when the cap changes);
* ``coupled``: every step the truck is commanded the speed the model's
  driver wants (:func:`vehicle_model.timestep.coupled_command`: the reference
  speed, the powertrain's bound at the running SoC, the comfortable
  acceleration) with ``vehicle.setSpeed`` under speed mode
  :data:`SPEED_MODE`, so that SUMO applies ``min(command, safe speed)``;
  with ``driver="sumo"`` SUMO's driver keeps driving and only the
  powertrain bounds it (``vehicle.setMaxSpeed(v + a_max dt)``).

Robustness (a truck may disappear in any step):
* a truck that arrives is done, even when it was teleported in the same step
  (SUMO lists it in both; ``Vehicle 't17' is not known`` otherwise);
* a teleported truck is reported ``teleported`` and released to SUMO's driver;
* a truck that vanishes otherwise (removed by a collision, by TraCI) is
  reported ``removed``; the loop goes on;
* coupled: a truck that stands still because its powertrain cannot move it
  for :data:`sumo_bridge.traffic_run.STALL_RELEASE_S` is released to SUMO's
  driver and reported ``stalled`` (the mission is infeasible there), so that
  coupling does not jam the lane;
* a truck SUMO gives another route than the resolved one (routeDistribution
  drawn differently, rerouting) gets its cycle rebuilt on SUMO's route.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["run_loop", "SPEED_MODE", "SPEED_CREEP_MPS", "CAP_CHANGE_MPS"]

#: TraCI speed mode of a coupled truck (SUMO 1.28, ``MSVehicle::Influencer::setSpeedMode``):
#: bit 0 regard the safe speed (leaders, stops, junction approach), bit 3 regard right of way
#: at intersections, bit 4 brake hard rather than pass a red light; bits 1 and 2 off (the
#: command is not bounded by the vType's accel/decel: the model's driver and powertrain bound
#: it; SUMO's safe speed still includes its ``v + accel dt``); bits 5 and 6 (inverted) off:
#: foes inside the junction and the speed limit are regarded.
SPEED_MODE = 0b011001
#: the least speed the model's driver commands while its powertrain allows it [m/s]
SPEED_CREEP_MPS = 1.0
#: replay: the maximum speed cap is sent again when it changed by more than this [m/s]
CAP_CHANGE_MPS = 0.05
#: after a stop the driver reads its reference speed this far as if it had stood at the node [m]
STOP_RAMP_M = 60.0
#: SUMO's default speed mode (all checks on)
_SPEED_MODE_DEFAULT = 31


class _Truck:
    """The loop's state of one tracked truck (attributes: the loop reads them every step).

    ``rows`` the recorded samples; ``route_id``/``ri_off``/``ri_last`` SUMO's route and
    the offset of its route index on the cycle's route (:func:`_reroute`); ``after``/
    ``ramp_end``/``shift`` the stop just served and the reference read after it
    (:data:`STOP_RAMP_M`); ``dist``/``vref`` the base cycle's grid and reference speed;
    ``cap`` the last speed cap sent (replay); ``vtype_id`` the vehicle's own vType after the
    model driver's parameters were set (None with SUMO's driver). Coupled: the packed parameters ``p``, the
    ``grade`` and ``mass`` profiles, the running ``soc``, the speed ``v`` and grid index
    ``k`` of the step before, the records ``amax``/``socs``/``cmd``, the ``chargers`` of
    :mod:`sumo_bridge.traffic_run_charging` with ``charge_left_s``/``charge_w``, and the
    stall counter ``stuck_s``/``released``.
    """

    __slots__ = ("run", "rows", "route_id", "ri_off", "ri_last", "after", "ramp_end", "shift", "cap",
                 "dist", "vref", "p", "grade", "mass", "step", "soc", "v", "k", "amax", "socs", "cmd",
                 "chargers", "charge_left_s", "charge_w", "stuck_s", "released", "vtype_id")

    def __init__(self, run, rows, coupled):
        c = run.base_cycle
        self.run, self.rows = run, rows
        self.route_id, self.ri_off, self.ri_last = None, 0, 0
        self.after, self.shift, self.cap = -1.0, 0.0, -1.0
        self.ramp_end = self.after + STOP_RAMP_M
        self.dist, self.vref, self.step = c.distance_m, c.speed_ref_mps, c.step_m
        self.p = None
        self.vtype_id = None                # the vehicle's vType once the model driver's are set
        if coupled:
            from vehicle_model import kernel as K
            from vehicle_model.simulate import pack_parameters

            self.p = pack_parameters(run.vehicle, run.soc_initial, float(c.speed_ref_mps[0]))
            self.grade, self.mass = c.grade, self.p[K.P_MASS0] + c.mass_delta_profile_kg()
            self.soc, self.v, self.k = float(self.p[K.P_SOC0]), float(c.speed_ref_mps[0]), 0
            self.amax, self.socs, self.cmd = [], [], []
            self.chargers, self.charge_left_s, self.charge_w = None, 0.0, 0.0
            self.stuck_s, self.released = 0.0, False


def _drop(ls, vid, active, done):
    active.pop(vid, None)
    done.add(vid)
    try:
        ls.vehicle.unsubscribe(vid)
    except Exception:  # noqa: BLE001 - the vehicle may be gone already
        pass


def _release(ls, vid):
    """Give the truck back to SUMO's driver (its own maxSpeed, no speed command)."""
    try:
        ls.vehicle.setSpeed(vid, -1.0)
        ls.vehicle.setSpeedMode(vid, _SPEED_MODE_DEFAULT)
        ls.vehicle.setMaxSpeed(vid, ls.vehicletype.getMaxSpeed(ls.vehicle.getTypeID(vid)))
    except Exception:  # noqa: BLE001 - gone already
        pass


def run_loop(ls, runs, maps, mode, dt, end_s, hold_charging, step_callback=None, stop_early=True,
             known=None) -> dict:
    """Step the simulation, drive and record the trucks (module docstring); fills the TruckRuns.

    Per step the subscription results of the active trucks are read once
    (``vehicle.getAllSubscriptionResults``) and each truck's sample is
    appended to its record; its driver's command goes to SUMO only when it
    changed (replay) or every step (coupled).

    A tracked truck that SUMO inserts with another vType than the scenario's
    reading resolved (a ``vTypeDistribution`` is drawn by SUMO's own random
    numbers, the reading's by its router's) is not tracked: status
    ``other_vtype``. Returns vType id -> the number of vehicles SUMO inserted
    with one of the evaluated trucks' vTypes that are none of the scenario's
    trucks (``known``: their ids), i.e. trucks of SUMO's draw not evaluated.
    """
    from sumo_bridge.traffic import _find_waits

    V = ls
    sub_vars = [V.VAR_SPEED, V.VAR_LANE_ID, V.VAR_LANEPOSITION, V.VAR_ROUTE_INDEX, V.VAR_DISTANCE,
                V.VAR_STOPSTATE, V.VAR_ROUTE_ID, V.VAR_TYPE]
    k_speed, k_lane, k_pos, k_ri, k_dist, k_stop, k_route, k_type = sub_vars
    tracked = set(runs)
    active, done = {}, set()             # active: vehicle id -> _Truck
    trucks = {}
    t = ls.simulation.getTime()
    collisions = 0
    from sumo_bridge.traffic_run import STALL_RELEASE_S
    from sumo_bridge.traffic_run_charging import charge_at_stop
    from vehicle_model.driver import ACCEL_COMFORT_MPS2
    from vehicle_model.timestep import coupled_command, speed_cap_mps

    consts = (ACCEL_COMFORT_MPS2, STALL_RELEASE_S)
    coupled = mode == "coupled"
    truck_types = {r.vtype for r in runs.values() if r.vtype}
    known = set(runs) if known is None else set(known) | set(runs)
    others: dict = {}
    get_type = ls.vehicle.getTypeID
    get_res = ls.vehicle.getAllSubscriptionResults
    set_max_speed = ls.vehicle.setMaxSpeed
    sim = ls.simulation
    creep, cap_change = SPEED_CREEP_MPS, CAP_CHANGE_MPS
    while True:
        if end_s is not None and t >= end_s - 1e-9:
            break
        if sim.getMinExpectedNumber() <= 0:
            break
        if stop_early and tracked and tracked <= done:
            break
        ls.simulationStep()
        t = sim.getTime()
        collisions += sim.getCollidingVehiclesNumber()
        if step_callback is not None:
            step_callback(ls, t)
        for vid in sim.getDepartedIDList():
            if vid not in known:
                if truck_types:
                    vt = get_type(vid)
                    if vt in truck_types:
                        others[vt] = others.get(vt, 0) + 1
                continue
            if vid in tracked and vid not in done:
                run = runs[vid]
                vt = get_type(vid) if run.vtype else None
                if vt is not None and vt != run.vtype:
                    run.status = "other_vtype"
                    run.error = (f"SUMO inserted it as vType {vt!r}, not {run.vtype!r} as the "
                                 "scenario's reading drew (a vTypeDistribution: SUMO draws with its own random "
                                 "numbers); not evaluated in this run")
                    done.add(vid)
                    continue
                own = None
                if run.driver == "model":                 # before the subscription: it shows the type
                    _drive_like_model(ls, vid, run, mode)
                    own = get_type(vid)
                _depart(ls, vid, run, maps, sub_vars, t)
                active[vid] = trucks[vid] = tk = _Truck(run, [], coupled)
                tk.vtype_id = own
        if not active:
            continue
        arrived = sim.getArrivedIDList()
        if arrived:
            for vid in [v for v in arrived if v in active]:
                runs[vid].arrival_s = t
                _drop(ls, vid, active, done)
        for vid in sim.getStartingTeleportIDList():
            if vid in active:
                run = runs[vid]
                run.status = "teleported"
                run.error = f"teleported at t={t:.0f} s (blocked too long; SUMO --time-to-teleport)"
                if run.driver == "model":
                    _release(ls, vid)
                _drop(ls, vid, active, done)
        if not active:
            continue
        res = get_res()
        seen = 0
        for vid, r in res.items():
            tk = active.get(vid)
            if tk is None:
                continue                      # another subscription (a step callback's)
            seen += 1
            d, stop = r[k_dist], r[k_stop]
            if r[k_route] != tk.route_id:
                if tk.route_id is not None:           # SUMO rerouted the truck en route
                    _reroute(ls, vid, tk, maps, int(r[k_ri]), d, t, coupled)
                tk.route_id = r[k_route]
            if tk.vtype_id is not None and r[k_type] != tk.vtype_id:
                _vtype_changed(ls, vid, tk, mode)
            ri = r[k_ri] + tk.ri_off
            tk.ri_last = ri
            v = r[k_speed]
            tk.rows.append((t, v, r[k_lane], r[k_pos], ri, d, stop))
            if stop & 1:
                tk.after = _served_node(tk.run.base_cycle, d)
                tk.shift = max(tk.after - d, 0.0)
                tk.ramp_end = tk.after + STOP_RAMP_M
            d_eff = d + tk.shift if d < tk.ramp_end else d
            if coupled:
                if not tk.released:
                    _couple(ls, tk, v, d_eff, bool(stop & 1), dt, hold_charging, coupled_command,
                            charge_at_stop, consts)
            elif tk.run.driver == "model":
                cap = speed_cap_mps(tk.dist, tk.vref, d_eff, v, dt, creep)
                if abs(cap - tk.cap) > cap_change:
                    set_max_speed(vid, cap)
                    tk.cap = cap
        if seen < len(active):                # gone without arriving or teleporting
            for vid in [v for v in active if v not in res]:
                run = runs[vid]
                run.status, run.error = "removed", f"removed from the simulation at t={t:.0f} s"
                _drop(ls, vid, active, done)
    for vid, run in runs.items():
        tk = trucks.get(vid)
        _finish(run, tk.rows if tk is not None else [], maps[vid], tk if coupled else None, collisions, dt,
                _find_waits)
    return others


def _served_node(cycle, d_m) -> float:
    """The distance of the stop (node) a truck standing at a SUMO stop at ``d_m`` serves [m].

    SUMO stops the truck at its stop position, which may lie a little before
    the node's grid point; the driver then reads its reference speed shifted
    by that gap for :data:`STOP_RAMP_M` (the zero and the ramp after it belong
    to the stop just served), else the truck would creep out of the stop.
    """
    if not cycle.nodes:
        return -1.0
    dist = [n.distance_m for n in cycle.nodes]
    best = min(dist, key=lambda x: abs(x - d_m))
    return best if best > d_m else -1.0



def _reroute(ls, vid, tk, maps, ri_new, d, t, coupled):
    """Follow a route SUMO changed en route (rerouting device, TraCI): the cycle becomes the
    edges driven so far plus the new route from the current edge, and the recorded route
    indices count along that whole route (``tk.ri_off``)."""
    run = tk.run
    m = maps[vid]
    try:
        new = tuple(e for e in ls.vehicle.getRoute(vid) if not e.startswith(":"))
    except Exception:  # noqa: BLE001 - gone already
        return
    if not new or m.rebuild is None:
        return
    ri_new = min(max(ri_new, 0), len(new) - 1)
    cur = new[ri_new]
    old = m.edges
    here = min(tk.ri_last, len(old) - 1)
    ahead = [j for j in range(here, len(old)) if old[j] == cur]
    back = [j for j in range(here, -1, -1) if old[j] == cur]
    j = ahead[0] if ahead else back[0] if back else here + 1
    full = old[:j] + new[ri_new:]
    tk.ri_off = j - ri_new
    if full == old:
        return
    try:
        run.base_cycle, maps[vid] = m.rebuild(full)
    except Exception as exc:  # noqa: BLE001 - keep the route driven so far
        run.notes.append(f"SUMO rerouted the truck at t={t:.0f} s, but the new route could not be "
                         f"walked ({exc}); the cycle keeps the previous route")
        tk.ri_off = 0
        return
    maps[vid].rebuild = m.rebuild
    run.notes.append(f"SUMO rerouted the truck en route (t={t:.0f} s, {d:.0f} m driven); the cycle "
                     f"follows the route driven ({len(full)} edges)")
    c = run.base_cycle
    tk.dist, tk.vref = c.distance_m, c.speed_ref_mps
    if coupled:
        from vehicle_model import kernel as K

        tk.grade, tk.mass = c.grade, tk.p[K.P_MASS0] + c.mass_delta_profile_kg()
        tk.k = max(int(np.searchsorted(c.distance_m, d, side="right")) - 1, 0)


def _vtype_changed(ls, vid, tk, mode):
    """SUMO gave the truck another vType en route (a type-changing ``<calibrator>``, e.g. the
    DLR-TS Bad Hersfeld scenario's ``steep_truck`` on its climbs; TraCI): the vehicle lost the
    model driver's parameters and speed cap (an outside trial: accel 1.1, decel 4.0, sigma 0.5
    of the new vType for the rest of the trip). They are set again, once per change."""
    _drive_like_model(ls, vid, tk.run, mode)
    tk.vtype_id = ls.vehicle.getTypeID(vid)
    tk.cap = -1.0                              # replay: the cap goes to the new vType too
    note = ("SUMO changed its vType en route (a calibrator or TraCI); the model driver's "
            "parameters were set again")
    if note not in tk.run.notes:
        tk.run.notes.append(note)


def _drive_like_model(ls, vid, run, mode):
    """The model driver's parameters for the truck's own vehicle (module docstring)."""
    from vehicle_model.driver import ACCEL_COMFORT_MPS2

    veh = ls.vehicle
    veh.setAccel(vid, ACCEL_COMFORT_MPS2)
    veh.setDecel(vid, run.decel_mps2)
    veh.setImperfection(vid, 0.0)
    veh.setSpeedFactor(vid, run.speed_factor)
    if mode == "coupled":
        veh.setSpeedMode(vid, SPEED_MODE)


def _depart(ls, vid, run, maps, sub_vars, t):
    ls.vehicle.subscribe(vid, sub_vars)
    run.depart_s = t
    m = maps[vid]
    try:
        route = tuple(e for e in ls.vehicle.getRoute(vid) if not e.startswith(":"))
    except Exception:  # noqa: BLE001
        return
    if route and route != m.edges and m.rebuild is not None:
        try:
            run.resolved_cycle = run.base_cycle
            run.base_cycle, maps[vid] = m.rebuild(route)
            maps[vid].rebuild = m.rebuild
            run.notes.append("SUMO drove another route than SUMO's router resolved "
                             f"({len(route)} edges); the cycle follows SUMO's")
        except Exception as exc:  # noqa: BLE001 - keep the resolved route
            run.resolved_cycle = None
            run.notes.append(f"SUMO's route could not be walked ({exc}); kept the resolved one")


def _couple(ls, tk, v, d, at_stop, dt, hold_charging, coupled_command, charge_at_stop, consts):
    """One coupled step of one truck: running SoC, charging, the model driver's speed command."""
    run = tk.run
    accel_comfort, stall_release_s = consts
    if tk.chargers is None:
        from sumo_bridge.traffic_run_charging import chargers

        tk.chargers = chargers(run, tk.p) if hold_charging else []
    v_cmd, a, soc, k = coupled_command(tk.p, tk.dist, tk.vref, tk.grade, tk.mass, d, v, tk.v, tk.soc, tk.k, dt,
                                       accel_comfort, SPEED_CREEP_MPS)
    tk.soc = soc
    if at_stop and tk.chargers and v < 0.1:
        charge_at_stop(ls, run, tk, d, dt)
    if v < 0.1 and a <= 1e-6 and not at_stop:
        tk.stuck_s += dt
        if tk.stuck_s >= stall_release_s:
            tk.released = True
            run.notes.append(f"stalled at {d:.0f} m (t={ls.simulation.getTime():.0f} s): the powertrain "
                             "cannot move the truck there; released to SUMO's driver so that the lane "
                             "does not jam")
            run.stall_distance_m = d
            _release(ls, run.id)
            return
    else:
        tk.stuck_s = 0.0
    if run.driver == "model":
        ls.vehicle.setSpeed(run.id, v_cmd)               # acts on the next step: min(command, safe)
    else:                                                # SUMO's driver, bounded by the powertrain
        ls.vehicle.setMaxSpeed(run.id, max(v + a * dt, 1e-3))
    tk.v = v
    tk.k = k
    tk.amax.append(a)
    tk.socs.append(soc)
    tk.cmd.append(v_cmd)


def _route_distances(m, lanes, route_index, pos):
    """Distances along the cycle [m] of recorded (lane, route index, lane position) samples.

    The lane's span is looked up once per run of equal (lane, route index)
    samples (:meth:`sumo_bridge.traffic._RouteMap.span`); the rest is numpy.
    """
    n = lanes.size
    change = np.ones(n, dtype=bool)
    change[1:] = (lanes[1:] != lanes[:-1]) | (route_index[1:] != route_index[:-1])
    first = np.nonzero(change)[0]
    spans = np.array([m.span(lanes[i], int(route_index[i])) for i in first], dtype=np.float64).reshape(-1, 2)
    seg = np.cumsum(change) - 1
    d = spans[seg, 0] + np.clip(pos, 0.0, spans[seg, 1]) - m.start_m
    return np.clip(d, 0.0, m.length_m)



def _finish(run, rows, m, tk, collisions, dt, find_waits):
    """The truck's record as arrays on the route's distance grid, and its final status."""
    run.collisions = collisions
    if rows:
        t, v, lane, pos, ri, odo, stop = zip(*rows, strict=True)
        run.time_s = np.array(t, dtype=np.float64)
        run.speed_mps = np.array(v, dtype=np.float64)
        lanes = np.array(lane, dtype=object)
        run.edge_id = np.array([x[: x.rfind("_")] for x in lanes], dtype=object)
        dist = _route_distances(m, lanes, np.array(ri, dtype=np.int64), np.array(pos, dtype=np.float64))
        run.distance_m = np.maximum.accumulate(dist)
        run.odometer_m = np.array(odo, dtype=np.float64)
        run.stopped = (np.array(stop, dtype=np.int64) & 1).astype(bool)
    if tk is not None:
        n = len(tk.amax)
        pad = [math.nan] * (len(rows) - n)
        run.accel_max_mps2 = np.array(tk.amax + pad)
        run.soc = np.array(tk.socs + pad)
        run.speed_command_mps = np.array(tk.cmd + pad)
        if tk.released and run.status == "ok":
            run.status = "stalled"
            run.error = run.notes[-1] if run.notes else "stalled"
            return
    if run.status != "ok":
        return
    if math.isnan(run.depart_s):
        run.status = "not_departed"
        run.error = ("never departed (depart time after the end of the simulation, or the insertion "
                     "was blocked)")
    elif math.isnan(run.arrival_s):
        run.status = "not_arrived"
        last = run.distance_m[-1] if run.distance_m.size else 0.0
        run.error = (f"unfinished: did not arrive before the end of the simulation (at {last:.0f} m of "
                     f"{run.base_cycle.length_m:.0f} m)")
    else:
        run.waits = find_waits(run, dt)
