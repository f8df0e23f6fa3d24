"""Multi-node missions: loading/unloading, charging at nodes, trip time (Eqs. 4, 18-27 of [1]).

A mission is an :class:`~vehicle_model.cycle.OperatingCycle` with nodes. The
route is cut into legs at the nodes; the truck stands still at every node
(mass changes only there, Eq. 4) for ``max(t_lu, t_s, t_ch)`` (Eq. 27).

Battery-electric truck (Section 2.2.1):

1. ``Delta SoC`` of every leg with the SoC window relaxed (Eq. 17), each leg
   with its true mass;
2. going forward, at each node with a charger the charging time by Eq. (26):
   ``t_ch = min(max(t_lu, t_s, (SoC_min - dSoC_next - SoC_arr) C / P_ch),
   (SoC_max - SoC_arr) C / P_ch)``, the departure SoC by Eq. (20);
3. the leg is then simulated with its true initial SoC and the SoC window
   enforced. Where the enforced leg needs more than the relaxed one (no
   regeneration at SoC_max), the charging time is raised by the shortfall
   (at most up to the full-battery time) and the leg is simulated again;
4. a leg that still reaches ``SoC_min`` (or where the truck stalls) makes
   the mission infeasible: the result names that leg and the distance. A
   truck that stalled has ended its mission: its later legs (and their
   relaxed runs) are not simulated.

Auxiliaries at a node (beyond the report; ``Chassis.auxiliary_power_standstill_w``,
0 = off): a truck with an electric drive powers them from the charger first
(the charger's net power charges, and Eq. (26) is solved with it), without a
charger from the packs for the whole dwell (the SoC at departure is lower by
``P_aux t_dwell / C``); ``standstill_auxiliary_kwh`` in the summary. A
conventional truck's standstill is not simulated (no idle fuel, as the report).

Plug-in hybrid: Eq. (21), ``t_ch = min(max(t_lu, t_s), (SoC_max - SoC_arr) C / P_ch)``;
reaching SoC_min is normal for it (charge sustaining). Conventional truck: no
charging. A charger stronger than what the packs accept (``n_pack
P_pack,charge``) charges at the packs' limit. Battery wear of the mission is
Eq. (33) with the driving throughput and the charged energy.

:func:`simulate_mission_many` evaluates N configurations of one powertrain
kind in one compiled call per leg (:func:`vehicle_model.simulate.simulate_many`'s
kernel); :func:`simulate_mission_columns` gives the same summaries as columns
(:mod:`vehicle_model.mission_summary`; the batch's path); :func:`simulate_mission`
is the one-vehicle case and adds the trace.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from vehicle_model import kernel as K
from vehicle_model.cycle import OperatingCycle
from vehicle_model.errors import InputError
from vehicle_model.mission_summary import NODE_FIELDS, mission_columns, mission_records
from vehicle_model.params import HybridTruck
from vehicle_model.results import SimulationResult
from vehicle_model.simulate import _pack_many, run_batch_raw, simulate

__all__ = ["MissionResult", "simulate_mission", "simulate_mission_many", "simulate_mission_columns",
           "charging_time_s", "leg_delta_soc", "NODE_FIELDS"]

#: iterations of step 3 (module docstring)
_MAX_REPLAN = 4
#: SoC margin added when the charging time is raised in step 3 [-]
_SOC_MARGIN = 1e-6


def _run_lanes(raw, lanes, params, leg, enforce: bool = True) -> None:
    """``raw[lanes]`` = the leg of those configurations (all of them in one compiled call)."""
    if lanes.all():
        raw[:] = run_batch_raw(params, leg, enforce_soc_limits=enforce)
    elif lanes.any():
        idx = np.nonzero(lanes)[0]
        raw[idx] = run_batch_raw(params[idx], leg, enforce_soc_limits=enforce)


def charging_time_s(soc_arrival, delta_soc_next, soc_min, soc_max, capacity_j, charger_power_w,
                    loading_time_s=0.0, service_time_s=0.0, plug_in_hybrid=False):
    """Charging time at a node, Eq. (26) (battery-electric) or Eq. (21) (plug-in hybrid) [s].

    Vectorised over numpy arrays.

    Parameters
    ----------
    soc_arrival : float or array
        ``SoC(s_i^-)`` [-].
    delta_soc_next : float or array
        ``Delta SoC(s_{i+1}^-) = SoC(s_{i+1}^-) - SoC(s_i)`` of the next leg with
        the SoC window relaxed [-] (negative when the leg consumes energy).
    soc_min, soc_max : float or array
        SoC window [-].
    capacity_j : float or array
        ``n_pack C_pack`` [J].
    charger_power_w : float or array
        ``P_ch,i`` [W]; 0 means no charger (``t_ch = 0``).
    loading_time_s, service_time_s : float
        ``t_lu,i`` and ``t_s,i`` [s].
    plug_in_hybrid : bool or array
        Use Eq. (21) instead of Eq. (26).
    """
    p = np.asarray(charger_power_w, dtype=float)
    safe = np.where(p > 0, p, 1.0)
    t_full = np.maximum(0.0, (np.asarray(soc_max) - soc_arrival) * capacity_j / safe)
    t_dwell = max(loading_time_s, service_time_s)
    t_need = (np.asarray(soc_min) - delta_soc_next - soc_arrival) * capacity_j / safe
    t_bev = np.minimum(np.maximum(t_dwell, t_need), t_full)                      # Eq. (26)
    t_phev = np.minimum(t_dwell, t_full)                                          # Eq. (21)
    t = np.where(plug_in_hybrid, t_phev, t_bev)
    t = np.where(p > 0, t, 0.0)
    return float(t) if t.ndim == 0 else t


class MissionResult(SimulationResult):
    """Result of one truck on one mission: a :class:`~vehicle_model.results.SimulationResult`
    (``to_dict()``, ``energy_breakdown``, ``nodes``, ``plot()``, the notebook views) with its legs.

    Attributes
    ----------
    trace : pandas.DataFrame or None
        The legs' traces end to end, indexed by ``distance_m``, with a
        ``leg`` column; ``time_s`` includes the dwell times at nodes.
    summary : dict
        The summary of :func:`vehicle_model.simulate.simulate` over the whole
        route plus ``trip_time_s`` (Eq. 27), ``dwell_time_s``,
        ``charging_time_s``, ``charged_energy_kwh``, ``feasible``,
        ``infeasible_leg``, ``infeasible_distance_m`` and ``nodes`` (for now
        the dict itself, as :meth:`to_dict` gives it: ``sumo_bridge.traffic``
        still reads its nested ``energy_breakdown_j``; it becomes the flat
        Series of a SimulationResult once that reads ``to_dict()``).
    nodes : pandas.DataFrame
        One row per node (``summary["nodes"]``).
    legs : list of SimulationResult
    """

    def __init__(self, trace, summary: dict | None = None, legs=(), *, vehicle=None, cycle=None):
        super().__init__(trace, summary, vehicle=vehicle, cycle=cycle)
        self.legs = list(legs)


@dataclass
class _Plan:
    """What the batched mission computed, per leg and configuration."""

    bounds: list
    raw: list            # per leg (N, N_SUMMARY)
    soc_dep: list        # per leg (N,) SoC at departure of the leg
    rows: list           # per node visited: dict of arrays (N,)
    active: list         # per leg (N,) bool: the truck drove the leg (no stall before)
    payload0: np.ndarray
    dsoc: list = field(default_factory=list)   # per leg (N,) relaxed Delta SoC (step 1)


def _leg_bounds(cycle: OperatingCycle):
    idx = sorted({0, cycle.n_points - 1, *[int(i) for i in cycle.node_index()]})
    return [(idx[j], idx[j + 1]) for j in range(len(idx) - 1)]


def _plan(vehicles, cycle, soc_initial, relaxed_all: bool = False):
    """Steps 1-4 of the module docstring for N configurations of one kind.

    A truck that stalled on a leg has ended its mission there (the summary masks
    what comes after): its later legs are not simulated (NaN rows of the plan), and
    nor are their relaxed runs unless ``relaxed_all`` (:func:`leg_delta_soc`).
    """
    where = cycle.source or cycle.name
    v0 = vehicles[0]
    n = len(vehicles)
    electric = getattr(v0, "drive", None) is not None
    plug_in = isinstance(v0, HybridTruck)
    socs = soc_initial if isinstance(soc_initial, (list, tuple, np.ndarray)) else [soc_initial] * n
    params = _pack_many(vehicles, list(socs), 0.0)
    mass0 = params[:, K.P_MASS0].copy()
    payload0 = np.array([v.chassis.payload_kg for v in vehicles])
    cap = params[:, K.P_CAP]
    soc_lo, soc_hi = params[:, K.P_SOC_MIN], params[:, K.P_SOC_MAX]
    accept = params[:, K.P_BAT_PCH]
    dist = cycle.distance_m
    nodes_at = {int(k): nd for k, nd in zip(cycle.node_index(), cycle.nodes, strict=True)}
    bounds = _leg_bounds(cycle)
    legs = [cycle.slice(dist[i0], dist[i1], name=f"{cycle.name}/leg{j}")
            for j, (i0, i1) in enumerate(bounds)]
    # mass per leg (Eq. 4); freight can never become negative
    delta = 0.0
    leg_mass = []
    for j, (i0, _) in enumerate(bounds):
        if i0 in nodes_at:
            delta += nodes_at[i0].mass_delta_kg
            _check_payload(vehicles, payload0 + delta, where, nodes_at[i0].id or f"node {j}")
        leg_mass.append(mass0 + delta)
    last = bounds[-1][1]
    if last in nodes_at:
        _check_payload(vehicles, payload0 + delta + nodes_at[last].mass_delta_kg, where,
                       nodes_at[last].id or "last node")

    def leg_params(j, soc0):
        pj = params.copy()
        pj[:, K.P_MASS0] = leg_mass[j]
        pj[:, K.P_SOC0] = soc0
        pj[:, K.P_V0] = 0.0 if bounds[j][0] in nodes_at else cycle.speed_ref_mps[0]
        return pj

    # step 1: relaxed Delta SoC of every leg that Eq. (26) reads: one that starts at a node
    # with a charger (the first leg, a leg after a node without charger and a plug-in
    # hybrid's legs, Eq. 21, never need it)
    # (each leg's relaxed run depends on nothing before it: it is run when its node is reached,
    # for the trucks still on their mission, or for all with ``relaxed_all``)
    def relaxed_dsoc(j, lanes):
        node = nodes_at.get(bounds[j][0])
        if not (electric and not plug_in and node is not None and node.charger_power_w > 0):
            return np.zeros(n)
        raw = np.full((n, K.N_SUMMARY), np.nan)
        _run_lanes(raw, lanes, leg_params(j, 0.5), legs[j], enforce=False)
        return raw[:, K.S_SOC_FINAL] - 0.5

    dsoc = [relaxed_dsoc(j, np.ones(n, dtype=bool)) for j in range(len(bounds))] if relaxed_all else []
    soc = params[:, K.P_SOC0].copy()
    alive = np.ones(n, dtype=bool)
    plan = _Plan(bounds=bounds, raw=[], soc_dep=[], rows=[], active=[], payload0=payload0, dsoc=dsoc)
    t_clock = np.zeros(n)

    # auxiliaries while standing (beyond the report; 0 = off): a charger powers them
    # first (its net power charges), without one the packs do for the whole dwell
    p_aux = (np.array([v.chassis.auxiliary_power_standstill_w for v in vehicles]) if electric
             else np.zeros(n))

    def visit(k, soc_arr, dsoc_next):
        node = nodes_at[k]
        p_ch = (np.maximum(np.minimum(node.charger_power_w, accept) - p_aux, 0.0)
                if (electric and node.charger_power_w > 0) else np.zeros(n))
        t_ch = charging_time_s(soc_arr, dsoc_next, soc_lo, soc_hi, cap, p_ch, node.loading_time_s,
                               node.service_time_s, plug_in) if electric else np.zeros(n)
        return node, np.asarray(p_ch, dtype=float), np.asarray(t_ch, dtype=float)

    def depart(node, soc_arr, p_ch, t_ch):
        """SoC at departure: Eq. (20) with a charger, else the auxiliaries' drain."""
        dwell = np.maximum(max(node.loading_time_s, node.service_time_s), t_ch)
        charged = np.minimum(soc_arr + t_ch * p_ch / cap, soc_hi)                     # Eq. (20)
        return np.where(p_ch > 0, charged, soc_arr - dwell * p_aux / cap)

    for j, (i0, _) in enumerate(bounds):
        row = None
        soc_dep = soc.copy()
        if not relaxed_all:
            dsoc.append(relaxed_dsoc(j, alive))
        if i0 in nodes_at:
            node, p_ch, t_ch = visit(i0, soc, dsoc[j])
            if electric:
                soc_dep = depart(node, soc, p_ch, t_ch)
            row = {"node": node, "k": i0, "soc_arrival": soc.copy(), "p_ch": p_ch, "t_ch": t_ch}
        raw = np.full((n, K.N_SUMMARY), np.nan)
        _run_lanes(raw, alive, leg_params(j, soc_dep), legs[j])
        if electric and not plug_in and row is not None:
            # step 3: charge for what the enforced leg needs beyond the plan
            for _ in range(_MAX_REPLAN):
                empty = ~np.isnan(raw[:, K.S_BATTERY_EMPTY_DISTANCE_M])
                room = (row["p_ch"] > 0) & (soc_dep < soc_hi - 1e-12)
                redo = empty & room & alive
                if not redo.any():
                    break
                need = np.maximum(soc_lo - raw[:, K.S_SOC_MIN], 0.0) + np.maximum(
                    soc_lo - (soc_dep + dsoc[j]), 0.0) + _SOC_MARGIN
                t_full = np.maximum(0.0, (soc_hi - row["soc_arrival"]) * cap / np.where(
                    row["p_ch"] > 0, row["p_ch"], 1.0))
                t_new = np.minimum(row["t_ch"] + need * cap / np.where(row["p_ch"] > 0, row["p_ch"],
                                                                       1.0), t_full)
                row["t_ch"] = np.where(redo, t_new, row["t_ch"])
                soc_dep = np.where(redo, np.minimum(row["soc_arrival"] + row["t_ch"] * row["p_ch"] / cap,
                                                    soc_hi), soc_dep)
                _run_lanes(raw, redo, leg_params(j, soc_dep), legs[j])
        if row is not None:
            dwell = np.maximum(max(row["node"].loading_time_s, row["node"].service_time_s), row["t_ch"])
            row.update(soc_departure=soc_dep.copy(), dwell=dwell, arrival=t_clock.copy(),
                       alive=alive.copy(), mass=leg_mass[j].copy(), p_aux=p_aux)
            plan.rows.append(row)
            t_clock = t_clock + np.where(alive, dwell, 0.0)
        plan.raw.append(raw)
        plan.soc_dep.append(soc_dep)
        plan.active.append(alive.copy())
        t_clock = t_clock + np.where(alive, raw[:, K.S_TIME_ON_ROAD_S], 0.0)
        soc = np.where(alive, raw[:, K.S_SOC_FINAL], soc)
        alive = alive & (raw[:, K.S_STALLED] < 0.5)
    if last in nodes_at:
        node, p_ch, t_ch = visit(last, soc, np.zeros(n))
        soc_dep = depart(node, soc, p_ch, t_ch) if electric else soc
        dwell = np.maximum(max(node.loading_time_s, node.service_time_s), t_ch)
        plan.rows.append({"node": node, "k": last, "soc_arrival": soc.copy(), "p_ch": p_ch, "t_ch": t_ch,
                          "soc_departure": soc_dep, "dwell": dwell, "arrival": t_clock.copy(),
                          "alive": alive.copy(), "mass": leg_mass[-1] + node.mass_delta_kg,
                          "p_aux": p_aux})
    return plan


def _check_types(vehicles, cycle):
    if not isinstance(cycle, OperatingCycle):
        raise InputError(f"not an OperatingCycle: {type(cycle).__name__}")
    for v in vehicles:
        if not hasattr(v, "chassis") or not hasattr(v, "mass_kg"):
            raise InputError(f"not a vehicle: {type(v).__name__}")


def _check_payload(vehicles, payload, where, node_id):
    bad = np.nonzero(payload < -1e-6)[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{where}: node {node_id}: unloading makes the freight of {vehicles[i].name} "
                         f"negative ({payload[i]:.0f} kg); check the stops' mass_delta_kg")


def simulate_mission_columns(vehicles, cycle: OperatingCycle, *, soc_initial=None) -> dict:
    """:func:`simulate_mission_many` as columns (the batch's path: no dict per vehicle).

    Returns
    -------
    dict
        One numpy array of N values per key of ``simulate_mission(...).summary``
        (as :func:`vehicle_model.simulate.summary_columns`: the energy breakdown as
        ``energy_<term>_j``; NaN where a summary has None; ``infeasible_leg`` as
        float, NaN when feasible), and ``nodes``: a dict of flat arrays, one per
        :data:`NODE_FIELDS` entry (NaN SoC for a truck without a battery) plus
        ``offsets`` (N + 1): truck ``i``'s nodes are ``offsets[i]:offsets[i + 1]``.
    """
    return simulate_mission_many(vehicles, cycle, soc_initial=soc_initial, as_columns=True)


def simulate_mission_many(vehicles, cycle: OperatingCycle, *, soc_initial=None, as_columns: bool = False):
    """Missions of N configurations of one powertrain kind, one compiled call per leg.

    Parameters
    ----------
    vehicles : sequence of vehicles of one type
    cycle : OperatingCycle with nodes
    soc_initial : float or sequence, optional
        SoC at departure per vehicle (default each pack's ``soc_max``).
    as_columns : bool
        Return the summaries as columns (:func:`simulate_mission_columns`).

    Returns
    -------
    list of dict
        One summary per vehicle, as ``simulate_mission(...).summary`` (made from
        the columns: the same numbers).
    """
    vehicles = list(vehicles)
    if not vehicles:
        raise InputError("simulate_mission_many: no vehicles given")
    if len({type(v) for v in vehicles}) != 1:
        raise InputError("simulate_mission_many: all vehicles must be of one powertrain kind")
    _check_types(vehicles, cycle)
    plan = _plan(vehicles, cycle, soc_initial)
    if as_columns:
        return mission_columns(vehicles, cycle, plan, soc_initial)
    return _summaries(vehicles, cycle, plan, soc_initial)


def _summaries(vehicles, cycle, plan, soc_initial) -> list[dict]:
    electric = getattr(vehicles[0], "drive", None) is not None
    return mission_records(mission_columns(vehicles, cycle, plan, soc_initial), electric)


def simulate_mission(vehicle, cycle: OperatingCycle, *, soc_initial: float | None = None,
                     trace: bool = True) -> MissionResult:
    """Simulate one truck on a multi-node mission (see module docstring).

    The one-vehicle case of :func:`simulate_mission_many`; with ``trace`` the
    legs are simulated again from their planned departure SoC to record the
    trace (same kernel, same numbers).
    """
    if soc_initial is not None and not 0.0 <= float(soc_initial) <= 1.0:
        raise InputError(f"soc_initial must be within [0, 1], got {soc_initial}")
    _check_types([vehicle], cycle)
    plan = _plan([vehicle], cycle, soc_initial)
    summary = _summaries([vehicle], cycle, plan, soc_initial)[0]
    legs = []
    frame = None
    if trace:
        dist = cycle.distance_m
        from dataclasses import replace

        delta = 0.0
        nodes_at = {int(k): nd for k, nd in zip(cycle.node_index(), cycle.nodes, strict=True)}
        for j, (i0, i1) in enumerate(plan.bounds):
            if not plan.active[j][0]:
                break
            if i0 in nodes_at:
                delta += nodes_at[i0].mass_delta_kg
            vj = replace(vehicle, chassis=replace(vehicle.chassis,
                                                  payload_kg=max(plan.payload0[0] + delta, 0.0)))
            leg = cycle.slice(dist[i0], dist[i1], name=f"{cycle.name}/leg{j}")
            soc0 = float(plan.soc_dep[j][0]) if getattr(vehicle, "drive", None) is not None else None
            legs.append(simulate(vj, leg, soc_initial=soc0,
                                 speed_initial_mps=0.0 if i0 in nodes_at else None, trace=True))
        frame = _join_traces(legs, plan.bounds, dist, summary["nodes"])
    return MissionResult(frame, summary, legs, vehicle=vehicle, cycle=cycle)


def leg_delta_soc(vehicle, cycle: OperatingCycle, soc_initial=None) -> dict[str, float]:
    """Relaxed ``Delta SoC`` of the leg that departs each node (step 1, Eqs. 17 and 23).

    Returns ``{node id: SoC(s_{i+1}^-) - SoC(s_i)}`` (negative when the leg
    consumes energy); what a charger at that node must cover by Eq. (26).
    """
    _check_types([vehicle], cycle)
    plan = _plan([vehicle], cycle, soc_initial, relaxed_all=True)
    nodes_at = {int(k): nd for k, nd in zip(cycle.node_index(), cycle.nodes, strict=True)}
    return {nodes_at[i0].id: float(plan.dsoc[j][0]) for j, (i0, _) in enumerate(plan.bounds)
            if i0 in nodes_at}


def _join_traces(legs, bounds, dist, node_rows):
    frames = []
    dwell_by_dist = {round(r["distance_m"], 6): r["dwell_time_s"] for r in node_rows}
    t_off = 0.0
    fuel_off = 0.0
    for j, (leg, (i0, _)) in enumerate(zip(legs, bounds, strict=False)):
        tr = leg.trace.copy()
        s0 = float(dist[i0])
        t_off += dwell_by_dist.get(round(s0, 6), 0.0)
        tr.index = pd.Index(tr.index.to_numpy() + s0, name="distance_m")
        tr["time_s"] = tr["time_s"] + t_off
        if "fuel_kg" in tr:
            tr["fuel_kg"] = tr["fuel_kg"] + fuel_off
        tr.insert(0, "leg", j)
        if j < len(legs) - 1:
            t_off = float(tr["time_s"].iloc[-1])
            if "fuel_kg" in tr:
                fuel_off = float(tr["fuel_kg"].iloc[-1])
            tr = tr.iloc[:-1]          # the next leg starts at this point
        frames.append(tr)
    return pd.concat(frames)
