"""SUMO scenarios: the trucks of a ``.sumocfg`` (or net + routes + additionals) as SUMO runs them.

:func:`load_scenario` is the one loader (static, traffic, batch and regress
take its :class:`Scenario`): the demand is resolved by SUMO's own router
(:mod:`sumo_bridge.demand`), the trucks are chosen
(:mod:`sumo_bridge.truck_select`) and each becomes a :class:`TruckCase`
(vehicle model, routed edges, stops, start conditions and the operating
cycle from SUMO's depart to its arrival position);
:func:`evaluate_scenario` runs :func:`vehicle_model.mission.simulate_mission`
for each.

SUMO attributes that mean the same as a model input
---------------------------------------------------
* vType ``maxSpeed`` [m/s] caps the reference speed; vType ``speedFactor``
  multiplies the lane speeds (a distribution ``norm(mean, ...)`` uses its
  mean: the evaluated truck is deterministic);
* vType ``mass`` [kg] is the total mass: the payload is set so that Eq. (4)
  at departure equals it (below the truck's mass without freight: error);
* vType ``vClass`` is the class the route must permit;
* ``departPos``/``arrivalPos`` [m] (front of the vehicle, SUMO's meaning;
  ``base``/default: the vehicle's length + 0.1 m on the first lane, as SUMO
  inserts it; default arrival: the end of the last lane) cut the route:
  the evaluated distance is SUMO's ``routeLength``;
* ``departSpeed`` (number, ``max``, ``desired``, ``avg`` (SUMO's default),
  ``speedLimit``, ...): the speed the truck starts with
  (:func:`sumo_bridge.cycle.cycle_from_route`);
* ``truck_energy.soc_initial`` (vType or vehicle param) is the SoC at departure.

Stops become mission nodes
--------------------------
``duration`` -> ``t_s``, stop params ``truck_energy.loading_time_s`` ->
``t_lu`` and ``truck_energy.mass_delta_kg``; a ``chargingStation`` charges
with ``power * efficiency``. The node's dwell is ``max(duration,
loading_time, charging_time)`` (Eq. 27). A stop with ``until`` [s] lasts
until then when the truck arrives earlier: in static mode the arrival time is
the model's (the depart time plus the mission's arrival time at the node),
found by re-running the mission until the dwell times settle
(:func:`evaluate_scenario`).

Errors
------
A bad scenario (unreadable files, duplicate ids, no trucks) is an
:class:`InputError`; a bad truck (unknown preset, a route or stop SUMO
rejects, missing chargingStation, ...) is in its :attr:`TruckCase.error` and
the others are still evaluated. Every message is one line naming the file
and element. Vehicles of a vType no file defines are not trucks (their
vClass is unknown) unless marked otherwise (:mod:`sumo_bridge.truck_select`):
they are :attr:`Scenario.undefined_vtypes`, and when there is no truck at
all, the error names them and the fix (``-a`` the file that defines them).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

from sumo_bridge.demand import SUMO_DEFAULT_VTYPES, resolve_demand, scan_demand
from sumo_bridge.network import SumoNetworkWarning, load_network, read_stopping_places
from sumo_bridge.sumocfg import SumoOptions, parse_sumocfg, scenario_files
from sumo_bridge.truck_case import TruckCase, resolve_model, truck_case
from sumo_bridge.truck_select import (
    PARAM_SOC_INITIAL,
    PARAM_VEHICLE,
    TRUCK_VCLASSES,
    Selection,
    no_trucks_message,
    params_of,
    parse_vehicle_map,
    undefined_vtypes,
    undefined_vtypes_message,
)
from vehicle_model.errors import InputError
from vehicle_model.mission import MissionResult, simulate_mission

__all__ = ["Scenario", "SumoOptions", "TruckCase", "TruckEvaluation", "evaluate_scenario", "load_scenario",
           "parse_sumocfg", "PARAM_VEHICLE", "PARAM_SOC_INITIAL", "SUMO_DEFAULT_VTYPES", "TRUCK_VCLASSES"]



@dataclass(frozen=True, eq=False)
class Scenario:
    """A SUMO scenario resolved into the trucks to evaluate.

    Parameters
    ----------
    name : str
    net_file : pathlib.Path
    route_files, additional_files : tuple of pathlib.Path
    trucks : tuple of TruckCase
        In SUMO's departure order.
    configuration_file : pathlib.Path or None
    options : SumoOptions
    skipped : dict
        Why vehicles that qualified were not evaluated -> how many.
    override_files : bool
        Files were given besides the configuration (SUMO gets ``-n/-r/-a`` after ``-c``).
    undefined_vtypes : dict
        vType id -> (file, vehicle ids) of the vehicles that are not trucks and whose
        ``type`` no file defines (:func:`sumo_bridge.truck_select.undefined_vtypes`):
        SUMO refuses them, so a traffic run must leave them out.
    """

    name: str
    net_file: Path
    route_files: tuple[Path, ...]
    additional_files: tuple[Path, ...]
    trucks: tuple[TruckCase, ...]
    configuration_file: Path | None = None
    options: SumoOptions = SumoOptions()
    skipped: dict = field(default_factory=dict)
    override_files: bool = False
    undefined_vtypes: dict = field(default_factory=dict)

    def undefined_note(self) -> str | None:
        """One line on :attr:`undefined_vtypes` (None when there are none)."""
        if not self.undefined_vtypes:
            return None
        return undefined_vtypes_message(self.undefined_vtypes, self.configuration_file,
                                        ": not trucks, but SUMO refuses such vehicles when it loads the "
                                        "routes (a traffic run leaves them out)")


@dataclass(frozen=True, eq=False)
class TruckEvaluation:
    """The result of one truck: a :class:`MissionResult` or an error message."""

    case: TruckCase
    result: MissionResult | None = None
    error: str | None = None

    @property
    def id(self) -> str:
        return self.case.id

    @property
    def ok(self) -> bool:
        return self.error is None


# --------------------------------------------------------------------------- load
def load_scenario(configuration_file=None, net_file=None, route_files=(), additional_files=(),
                  vehicle=None, step_m: float = 10.0, *, vehicle_map=None, vclasses=TRUCK_VCLASSES,
                  truck_ids=None, begin_s=None, end_s=None) -> Scenario:
    """Resolve a SUMO scenario into the trucks to evaluate (see module docstring).

    Parameters
    ----------
    configuration_file : path, optional
        ``.sumocfg``; its files are relative to it.
    net_file, route_files, additional_files : path / sequence of path
        Overrides of (or, without a configuration, the) files.
    vehicle : str, optional
        One model (preset or TOML) for every vehicle of ``vclasses``.
    step_m : float
        Distance step of the cycles [m].
    vehicle_map : dict or str, optional
        vType id / distribution id / vClass -> model
        (:func:`sumo_bridge.truck_select.parse_vehicle_map`).
    vclasses : sequence of str
        The vClasses ``vehicle`` maps.
    truck_ids : sequence of str, optional
        Only these vehicles (trucks whether or not a model is named).
    begin_s, end_s : float, optional
        The window of departures evaluated (default the configuration's
        ``<begin>``/``<end>``); trucks departing outside it are counted in
        :attr:`Scenario.skipped`.

    Raises
    ------
    InputError
        Unreadable configuration or files, duplicate ids, a bad ``vehicle``,
        ``vehicle_map`` or ``step_m``, or no truck to evaluate.
    """
    cfg, files, where, override = scenario_files(configuration_file, net_file, route_files, additional_files)
    if not (isinstance(step_m, (int, float)) and math.isfinite(step_m) and step_m > 0):
        raise InputError(f"{where}: the distance step must be a finite number > 0 m, got {step_m}")
    opts = files["options"]
    begin = opts.begin_s if begin_s is None else begin_s
    end = opts.end_s if end_s is None else end_s
    vmap = parse_vehicle_map(vehicle_map)
    models: dict = {}
    for owner, spec in ([("--vehicle", vehicle)] if vehicle else []) + \
            [(f"--vehicle-map {k}={v}", v) for k, v in vmap.items()]:
        models[(spec, None)] = resolve_model(spec, None, owner)       # a bad CLI model is a scenario error
    net = load_network(files["net_file"])
    adds, rous = tuple(files["additional_files"]), tuple(files["route_files"])
    sel = Selection(vehicle, vmap, tuple(vclasses), set(truck_ids) if truck_ids is not None else None)
    sel.scan = scan_demand(rous, adds)
    demand = resolve_demand(files["net_file"], rous, adds, keep=sel.may_qualify, seed=opts.seed,
                            begin_s=begin, end_s=end, where=where, scan=sel.scan)
    places = read_stopping_places(adds)
    routes = {r.get("id"): r for _f, root in demand.scan.roots for r in root.iter("route") if r.get("id")}
    ctx = {"net": net, "step_m": step_m, "cfg": cfg, "models": models, "cycles": {}, "places": places,
           "routes": routes, "opts": opts, "flat": 0, "sel": sel, "demand": demand}
    trucks, skipped = [], {}
    index = {el.get("id"): el for el, _f in demand.scan.vehicles}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for rv in demand.vehicles:
            orig = _original(index, rv)
            vparams = params_of(orig)
            found = sel.model(rv.id, rv.vtype, rv.type_attr, vparams)
            if found is None:
                continue
            depart = _depart(rv.element)
            if depart is not None and ((begin is not None and depart < begin)
                                       or (end is not None and end >= 0 and depart >= end)):
                skipped["departing outside the begin/end window"] = skipped.get(
                    "departing outside the begin/end window", 0) + 1
                continue
            try:
                case = truck_case(rv, orig, vparams, found, depart, ctx)
            except Exception as exc:  # noqa: BLE001 - one broken truck never stops the others
                case = TruckCase(rv.id, None, None, None, rv.vtype, depart, route_file=str(rv.source),
                                 error=f"{rv.source}: vehicle {rv.id!r}: internal error: "
                                       f"{type(exc).__name__}: {exc} (please report)", internal=True)
            trucks.append(case)
    _rewarn(caught, ctx["flat"], len(trucks), files["net_file"])
    if truck_ids is not None:
        missing = [t for t in truck_ids if t not in {c.id for c in trucks}]
        if missing:
            raise InputError(f"{where}: no vehicle(s) {', '.join(missing)} in the demand")
    undefined = undefined_vtypes(demand.scan, skip=sel.may_qualify)
    if not trucks:
        if undefined:       # the likely reason: the file with the vTypes was not given
            raise InputError(undefined_vtypes_message(undefined, cfg))
        raise InputError(no_trucks_message(where, sel, demand.scan, sum(skipped.values())))
    name = (cfg or (rous or adds)[0]).name.split(".")[0]
    return Scenario(name=name, net_file=files["net_file"], route_files=rous, additional_files=adds,
                    trucks=tuple(trucks), configuration_file=cfg, options=replace(opts, begin_s=begin,
                                                                                  end_s=end),
                    skipped=skipped, override_files=override, undefined_vtypes=undefined)


def _rewarn(caught, n_flat, n_trucks, net_file):
    """Re-emit the warnings of the loading, the flat-route ones as one line."""
    for w in caught:
        if issubclass(w.category, SumoNetworkWarning) and "has no elevation" in str(w.message):
            continue
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if n_flat:
        warnings.warn(f"{net_file}: {n_flat} of {n_trucks} truck routes have no elevation (every z is 0; "
                      "a 2-D network?): their cycles are flat (grade 0). Build the network from 3-D "
                      "shapes or a DEM (netconvert --heightmap.geotiff / --osm.elevation)",
                      SumoNetworkWarning, stacklevel=3)


def _original(index, rv):
    """The user's element of a resolved vehicle (its flow's for ``flow.N``)."""
    hit = index.get(rv.id)
    if hit is None:
        hit = index.get(rv.id.rpartition(".")[0])
    return rv.element if hit is None else hit


def _depart(el) -> float | None:
    try:
        d = float(el.get("depart", "nan"))
    except ValueError:
        return None
    return d if math.isfinite(d) else None


# --------------------------------------------------------------------------- evaluate
def _mission(case, soc, trace):
    """The mission of one truck; stops with ``until`` dwell until then (:func:`mission_until`)."""
    return mission_until(case.vehicle, case.cycle, case.until_s, case.depart_s, soc, trace)


def mission_until(vehicle, cycle, until_s, depart_s, soc=None, trace=True):
    """:func:`~vehicle_model.mission.simulate_mission`, stops with ``until`` [s] (node id -> absolute
    simulation time) dwelling until then when the truck arrives earlier (iterated to a fixed point:
    a longer dwell delays the arrivals after it); ``depart_s`` is the truck's SUMO ``depart`` [s]."""
    res = simulate_mission(vehicle, cycle, soc_initial=soc, trace=trace)
    if not until_s or depart_s is None:
        return res
    base = {n.id: n.service_time_s for n in cycle.nodes}
    for _ in range(len(until_s) + 1):
        arrival = {n["id"]: n["arrival_time_s"] for n in res.to_dict()["nodes"]}
        nodes = tuple(replace(n, service_time_s=max(base[n.id], until_s[n.id] - depart_s
                                                     - arrival.get(n.id, 0.0)))
                      if n.id in until_s else n for n in cycle.nodes)
        if all(abs(a.service_time_s - b.service_time_s) < 1e-6 for a, b in zip(nodes, cycle.nodes,
                                                                                strict=True)):
            break
        cycle = replace(cycle, nodes=nodes)
        res = simulate_mission(vehicle, cycle, soc_initial=soc, trace=trace)
    return res


def evaluate_scenario(scenario: Scenario, soc_initial: float | None = None,
                      trace: bool = True) -> list[TruckEvaluation]:
    """Simulate every truck of a scenario as a mission (Eqs. 18-27 of the report).

    Parameters
    ----------
    scenario : Scenario
    soc_initial : float, optional
        SoC at departure for every electric truck [-]; overrides ``truck_energy.soc_initial``.
    trace : bool
        Build the traces.

    Returns
    -------
    list of TruckEvaluation
        One per truck, in scenario order; a truck whose case has an error, or
        whose mission raises :class:`InputError`, has ``error`` set.
    """
    out = []
    for case in scenario.trucks:
        if case.error is not None:
            out.append(TruckEvaluation(case, None, case.error))
            continue
        if case.vehicle is None:
            out.append(TruckEvaluation(case, None, f"{case.route_file}: vehicle {case.id!r}: no "
                                                   f"vehicle model (param {PARAM_VEHICLE}, --vehicle or "
                                                   "--vehicle-map)"))
            continue
        soc = soc_initial if soc_initial is not None else case.soc_initial
        try:
            res = _mission(case, soc, trace)
        except InputError as exc:
            out.append(TruckEvaluation(case, None, str(exc)))
            continue
        except Exception as exc:  # noqa: BLE001 - one broken truck never stops the others
            out.append(TruckEvaluation(case, None, f"{case.route_file}: vehicle {case.id!r}: internal "
                                                   f"error: {type(exc).__name__}: {exc} (please report)"))
            continue
        out.append(TruckEvaluation(case, res, None))
    return out
