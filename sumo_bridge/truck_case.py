"""One truck of a resolved SUMO demand as a :class:`~sumo_bridge.scenario.TruckCase`.

:func:`truck_case` turns a vehicle as SUMO's router resolved it
(:class:`sumo_bridge.demand.ResolvedVehicle`) and the model the truck rules
chose for it (:mod:`sumo_bridge.truck_select`) into a case: the vehicle
model (payload from the vType ``mass``), the initial SoC, the stops (read
from the user's element, so that messages name the user's file), the routed
edges (``repeat`` applied) and the operating cycle from SUMO's depart to its
arrival position with SUMO's ``departSpeed`` (see
:mod:`sumo_bridge.scenario`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from sumo_bridge.cycle import cycle_from_polyline
from sumo_bridge.demand import DEFAULT_LENGTH_M
from sumo_bridge.network import _route_polyline, read_stops, stop_elements
from sumo_bridge.truck_select import PARAM_SOC_INITIAL, PARAM_VEHICLE, params_of
from vehicle_model.cycle import OperatingCycle
from vehicle_model.errors import InputError
from vehicle_model.vehicle_io import resolve_vehicle

__all__ = ["POSITION_EPS_M", "TruckCase", "resolve_model", "truck_case"]

#: SUMO's POSITION_EPS: a vehicle inserted at departPos "base" has its front at length + this [m]
POSITION_EPS_M = 0.1


@dataclass(frozen=True, eq=False)
class TruckCase:
    """One truck of a scenario, ready to simulate (or the reason why not).

    Parameters
    ----------
    id, vtype : str
        SUMO vehicle id and vType (a distribution's drawn member).
    vehicle : ConventionalTruck | BatteryElectricTruck | HybridTruck | None
        The model (payload from the vType ``mass``); None when unknown.
    cycle : OperatingCycle or None
        From SUMO's depart to its arrival position, stops as nodes; None on error.
    soc_initial : float or None
        SoC at departure [-]; None: the pack's ``soc_max``.
    depart_s : float or None
        SUMO ``depart`` [s]; None when it is not a number (``triggered``...).
    error : str or None
        One line naming file and element when the truck cannot be evaluated.
    route_file : str
        The user's file that defines the vehicle.
    edges : tuple of str
        The routed edges (SUMO's router).
    stops : tuple of RouteStop
    vclass : str
    start_m, end_m : float
        SUMO's depart and arrival positions as distances along the walked route [m].
    speed_initial_mps : float
        The speed the cycle starts with [m/s] (``departSpeed``).
    max_speed_mps, speed_factor : float or None
        vType ``maxSpeed`` [m/s] and ``speedFactor`` (mean) [-].
    until_s : dict
        Node id -> the stop's ``until`` [s] (absolute simulation time).
    notes : tuple of str
        Remarks (route repaired, departPos not deterministic, ...).
    internal : bool
        ``error`` is an internal error (a bug), not a mistake in the input.
    """

    id: str
    vehicle: object | None
    cycle: OperatingCycle | None
    soc_initial: float | None
    vtype: str
    depart_s: float | None
    error: str | None = None
    route_file: str = ""
    edges: tuple = ()
    stops: tuple = ()
    vclass: str = "truck"
    start_m: float = 0.0
    end_m: float | None = None
    speed_initial_mps: float = 0.0
    max_speed_mps: float | None = None
    speed_factor: float = 1.0
    until_s: dict = field(default_factory=dict)
    notes: tuple = ()
    internal: bool = False



def _number(text, what) -> float:
    """A float, or the mean of a SUMO distribution ``norm(mean, dev...)``/``normc(...)``."""
    t = str(text).strip()
    m = re.fullmatch(r"(norm|normc)\(\s*([^,\s)]+).*\)", t)
    if m:
        t = m.group(2)
    try:
        v = float(t)
    except ValueError:
        raise InputError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise InputError(f"{what}: {text!r} is not a finite number")
    return v


def _set_total_mass(vehicle, mass_kg: float, where: str):
    """The vehicle with the payload that makes its Eq. (4) mass equal ``mass_kg``."""
    empty = vehicle.mass_kg - vehicle.chassis.payload_kg
    payload = mass_kg - empty
    if payload < -1e-6:
        raise InputError(f"{where}: mass {mass_kg:.0f} kg is below the mass of {vehicle.name} "
                         f"without freight ({empty:.0f} kg); it would need a negative payload")
    return replace(vehicle, chassis=replace(vehicle.chassis, payload_kg=max(payload, 0.0)))


def resolve_model(spec, base, owner):
    """The vehicle model of a preset name or TOML file; any failure is one InputError."""
    try:
        return resolve_vehicle(spec, base_dir=base) if base is not None else resolve_vehicle(spec)
    except InputError as exc:
        raise InputError(f"{owner}: {exc}") from None
    except (TypeError, ValueError, KeyError, AttributeError) as exc:   # a TOML with wrong types
        raise InputError(f"{owner}: {spec}: not a valid vehicle file ({type(exc).__name__}: {exc})") \
            from None


def _model(spec, owner, file, where, vt_where, rv, ctx):
    if spec is None:
        return None
    if file is None:
        key = (spec, None)
        if key not in ctx["models"]:
            ctx["models"][key] = resolve_model(spec, None, owner)
        return ctx["models"][key]
    base = Path(rv.source).parent if file == "vehicle" else Path(file).parent
    cfg = ctx["cfg"]
    if spec.endswith(".toml") and not (base / spec).is_file() and cfg is not None:
        base = cfg.parent
    key = (spec, str(base))
    who = f"{where if file == 'vehicle' else vt_where}: param {PARAM_VEHICLE}={spec!r}"
    failed = ("failed", who, str(base))       # one look-up per vType, however many trucks use it
    if failed in ctx["models"]:
        raise InputError(ctx["models"][failed])
    if key not in ctx["models"]:
        try:
            ctx["models"][key] = resolve_model(spec, base, who)
        except InputError as exc:
            ctx["models"][failed] = str(exc)
            raise
    return ctx["models"][key]


def truck_case(rv, orig, vparams, found, depart, ctx):
    spec, owner, file = found
    scan, el = ctx["sel"].scan, rv.element
    vt_el = ctx["demand"].vtypes.get(rv.vtype)
    if vt_el is None:
        vt_el = scan.vtypes.get(rv.vtype, (None, None))[0]
    vt_file = scan.vtypes.get(rv.vtype, (None, rv.source))[1] or rv.source
    where, vt_where = f"{rv.source}: vehicle {rv.id!r}", f"{vt_file}: vType {rv.vtype!r}"
    vclass = scan.vclass(rv.vtype)

    def fail(msg, model=None):
        return TruckCase(rv.id, model, None, None, rv.vtype, depart, error=msg, route_file=str(rv.source),
                         vclass=vclass, notes=rv.notes)

    if not scan.defined(rv.type_attr) and rv.vtype not in ctx["demand"].vtypes:
        return fail(f"{where}: vType {rv.type_attr!r} is not defined in the route or additional files")
    model = None
    try:
        model = _model(spec, owner, file, where, vt_where, rv, ctx)
        if model is not None and vt_el is not None and vt_el.get("mass") is not None:
            model = _set_total_mass(model, _number(vt_el.get("mass"), f"{vt_where}: mass"), vt_where)
        params = {**params_of(vt_el), **vparams}
        soc0 = None
        if params.get(PARAM_SOC_INITIAL) is not None:
            who = where if PARAM_SOC_INITIAL in vparams else vt_where
            soc0 = _number(params[PARAM_SOC_INITIAL], f"{who}: param {PARAM_SOC_INITIAL}")
            if not 0.0 <= soc0 <= 1.0:
                raise InputError(f"{who}: param {PARAM_SOC_INITIAL} must be within [0, 1], got {soc0}")
        route_el = orig.find("route")
        if route_el is None:
            route_el = ctx["routes"].get(orig.get("route", ""))
        stops = read_stops(rv.source, orig, rv.id, route_el, ctx["places"])
        until = [st.get("until") for st in stop_elements(orig, route_el)]
        given = tuple(route_el.get("edges", "").split()) if route_el is not None else ()
        if given:
            on_route = set(given)
            for st in stops:
                edge = st.edge_id
                if edge not in on_route and edge.rpartition("_")[0] in on_route:
                    edge = edge.rpartition("_")[0]          # a lane id
                if edge not in on_route:
                    raise InputError(f"{where}: stop {st.id!r}: edge {edge!r} is not in the route "
                                     "(SUMO rejects such a stop; its router would reroute the truck "
                                     "through it)")
        elif rv.error is not None and orig.tag == "vehicle" and not any(
                orig.get(a) for a in ("from", "to", "fromTaz", "toTaz", "fromJunction", "toJunction")):
            raise InputError(f"{where} has no route")
        edges = tuple(el.find("route").get("edges", "").split()) if el.find("route") is not None else ()
        if rv.repeat:
            edges = edges * (rv.repeat + 1)
            stops = stops * (rv.repeat + 1) if stops else stops
            until = until * (rv.repeat + 1)
        notes = list(rv.notes)
        if rv.repeat and given == edges[: len(edges) // (rv.repeat + 1)]:
            notes = []          # duarouter "repairs" a repeated route it then writes once: not a repair
        max_speed = _number(vt_el.get("maxSpeed"), f"{vt_where}: maxSpeed") \
            if vt_el is not None and vt_el.get("maxSpeed") is not None else None
        factor = _number(vt_el.get("speedFactor"), f"{vt_where}: speedFactor") \
            if vt_el is not None and vt_el.get("speedFactor") is not None else 1.0
        length = _number(vt_el.get("length"), f"{vt_where}: length") \
            if vt_el is not None and vt_el.get("length") is not None else DEFAULT_LENGTH_M.get(vclass, 5.0)
        if rv.error is not None:
            if given:          # our own, more precise message when the given route itself is bad
                _cycle(rv, given, stops, vclass, max_speed, factor, length, [], where, ctx)
            return fail(rv.error, model)
        cyc, start, end, v0 = _cycle(rv, edges, stops, vclass, max_speed, factor, length, notes, where, ctx)
        if v0 >= START_MOVING_NOTE_MPS:
            dspeed = rv.element.get("departSpeed") or ctx["opts"].default_depart_speed
            notes.append(f"departSpeed {dspeed!r}: the truck starts moving, as SUMO inserts it; the kinetic "
                         "energy of that start is not part of its energy (it counts on a short trip)")
    except InputError as exc:
        return fail(str(exc), model)
    until_s = {}
    for st, u in zip(stops, until, strict=False):
        if u is not None:
            until_s[st.id] = _number(u, f"{where}: stop {st.id!r}: until")
    return TruckCase(rv.id, model, cyc, soc0, rv.vtype, depart, route_file=str(rv.source), edges=edges,
                     stops=stops, vclass=vclass, start_m=start, end_m=end, speed_initial_mps=v0,
                     max_speed_mps=max_speed, speed_factor=factor, until_s=until_s, notes=tuple(notes))


#: a truck that starts at least this fast gets a note: its start's kinetic energy is free [m/s]
START_MOVING_NOTE_MPS = 5.0


def _position(text, lane_len, default, what, notes, where):
    """A SUMO depart/arrival position [m] on a lane: a number (negative from the lane's end)."""
    if text is None or text in ("base", "max"):
        return default
    try:
        pos = float(text)
    except ValueError:
        notes.append(f"{what} {text!r} is not deterministic: evaluated with SUMO's default")
        return default
    if pos < 0:
        pos += lane_len
    if not -0.1 <= pos <= lane_len + 0.1:
        raise InputError(f"{where}: {what} {text} m is outside its lane (length {lane_len:.1f} m)")
    return min(max(pos, 0.0), lane_len)


def _cycle(rv, edges, stops, vclass, max_speed, factor, length, notes, where, ctx):
    """The cycle from SUMO's depart to its arrival position, the positions and the start speed."""
    el = rv.element
    if not edges:
        raise InputError(f"{where}: has no route")
    try:
        pl = _route_polyline(ctx["net"], edges, None, vclass, stacklevel=4)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    if pl.flat:
        ctx["flat"] += 1
    first = next(s for s in pl.spans if not s.internal)
    last = [s for s in pl.spans if not s.internal][-1]
    start = first.start_m + _position(el.get("departPos"), first.length_m,
                                      min(first.length_m, length + POSITION_EPS_M), "departPos", notes, where)
    end = last.start_m + _position(el.get("arrivalPos"), last.length_m, last.length_m, "arrivalPos",
                                   notes, where)
    if end <= start:
        raise InputError(f"{where}: arrivalPos ({end:.1f} m along the route) is not after departPos "
                         f"({start:.1f} m)")
    dspeed = el.get("departSpeed") or ctx["opts"].default_depart_speed
    key = (edges, stops, max_speed, factor, vclass, ctx["step_m"], start, end, dspeed)
    if key not in ctx["cycles"]:
        try:
            cyc = cycle_from_polyline(pl, step_m=ctx["step_m"], stops=stops, max_speed_mps=max_speed,
                                      speed_factor=factor, name=rv.id, source=where, start_m=start,
                                      end_m=end, depart_speed=dspeed)
        except InputError as exc:
            msg = str(exc)
            raise InputError(msg if msg.startswith(where) else f"{where}: {msg}") from None
        ctx["cycles"][key] = cyc
    cyc = ctx["cycles"][key]
    # nodes snapped to their grid point, so that the node distances reported equal the legs' bounds
    snapped = tuple(replace(n, distance_m=float(cyc.distance_m[k]))
                    for n, k in zip(cyc.nodes, cyc.node_index(), strict=True))
    cyc = replace(cyc, nodes=snapped, name=rv.id, source=where)
    return cyc, start, end, float(cyc.speed_ref_mps[0])
