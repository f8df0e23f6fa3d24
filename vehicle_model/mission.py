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
4. a leg that still reaches ``SoC_min`` makes the mission infeasible: the
   result names that leg and the distance.

Plug-in hybrid: Eq. (21), ``t_ch = min(max(t_lu, t_s), (SoC_max - SoC_arr) C / P_ch)``.
Conventional truck: no charging. A charger stronger than what the packs
accept (``n_pack P_pack,charge``) charges at the packs' limit.

Battery wear of the mission is Eq. (33) with the driving throughput and the
charged energy.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import pandas as pd

from vehicle_model.cycle import OperatingCycle
from vehicle_model.errors import InputError
from vehicle_model.params import HybridTruck
from vehicle_model.simulate import SimulationResult, simulate

__all__ = ["MissionResult", "simulate_mission", "charging_time_s", "mission_nodes_frame"]

#: additive summary fields of legs
_ADD = ("distance_m", "time_on_road_s", "fuel_kg", "fuel_l", "co2_kg", "electric_energy_kwh",
        "regenerated_energy_kwh", "battery_throughput_kwh", "ice_charging_kwh",
        "ice_below_threshold_s")
#: iterations of step 3 (module docstring)
_MAX_REPLAN = 4
#: SoC margin kept above SoC_min when the charging time is raised in step 3 [-]
_SOC_MARGIN = 1e-9


def charging_time_s(soc_arrival, delta_soc_next, soc_min, soc_max, capacity_j, charger_power_w,
                    loading_time_s=0.0, service_time_s=0.0, plug_in_hybrid=False) -> float:
    """Charging time at a node, Eq. (26) (battery-electric) or Eq. (21) (plug-in hybrid) [s].

    Parameters
    ----------
    soc_arrival : float
        ``SoC(s_i^-)`` [-].
    delta_soc_next : float
        ``Delta SoC(s_{i+1}^-) = SoC(s_{i+1}^-) - SoC(s_i)`` of the next leg with
        the SoC window relaxed [-] (negative when the leg consumes energy).
    soc_min, soc_max : float
        SoC window [-].
    capacity_j : float
        ``n_pack C_pack`` [J].
    charger_power_w : float
        ``P_ch,i`` [W]; 0 means no charger (``t_ch = 0``).
    loading_time_s, service_time_s : float
        ``t_lu,i`` and ``t_s,i`` [s].
    plug_in_hybrid : bool
        Use Eq. (21) instead of Eq. (26).
    """
    if charger_power_w <= 0:
        return 0.0
    t_full = max(0.0, (soc_max - soc_arrival) * capacity_j / charger_power_w)
    t_dwell = max(loading_time_s, service_time_s)
    if plug_in_hybrid:
        return min(t_dwell, t_full)                                              # Eq. (21)
    t_need = (soc_min - delta_soc_next - soc_arrival) * capacity_j / charger_power_w
    return min(max(t_dwell, t_need), t_full)                                     # Eq. (26)


@dataclass
class MissionResult:
    """Result of one truck on one mission.

    Attributes
    ----------
    trace : pandas.DataFrame or None
        The legs' traces end to end, indexed by ``distance_m``, with a
        ``leg`` column; ``time_s`` includes the dwell times at nodes.
    summary : dict
        The summary of :func:`vehicle_model.simulate.simulate` over the whole
        route plus ``trip_time_s`` (Eq. 27), ``dwell_time_s``,
        ``charging_time_s``, ``charged_energy_kwh``, ``feasible``,
        ``infeasible_leg``, ``infeasible_distance_m`` and ``nodes``.
    legs : list of SimulationResult
    """

    trace: pd.DataFrame | None
    summary: dict
    legs: list = field(default_factory=list)

    @property
    def nodes(self) -> list[dict]:
        return self.summary["nodes"]


def _leg_bounds(cycle: OperatingCycle):
    idx = sorted({0, cycle.n_points - 1, *[int(i) for i in cycle.node_index()]})
    return [(idx[j], idx[j + 1]) for j in range(len(idx) - 1)]


def _with_payload(vehicle, payload_kg, where):
    if payload_kg < -1e-6:
        raise InputError(f"{where}: unloading makes the freight of {vehicle.name} negative "
                         f"({payload_kg:.0f} kg); check the stops' mass_delta_kg")
    return replace(vehicle, chassis=replace(vehicle.chassis, payload_kg=max(payload_kg, 0.0)))


def simulate_mission(vehicle, cycle: OperatingCycle, *, soc_initial: float | None = None,
                     trace: bool = True) -> MissionResult:
    """Simulate a truck on a multi-node mission (see module docstring).

    Parameters
    ----------
    vehicle : ConventionalTruck | BatteryElectricTruck | HybridTruck
    cycle : OperatingCycle
        The route with its nodes (stops).
    soc_initial : float, optional
        SoC at departure [-]; default the pack's ``soc_max``.
    trace : bool
        Build the mission trace.
    """
    where = cycle.source or cycle.name
    drive = getattr(vehicle, "drive", None)
    electric = drive is not None
    cap = drive.energy_capacity_j if electric else 1.0
    soc_lo = drive.pack.soc_min if electric else 0.0
    soc_hi = drive.pack.soc_max if electric else 1.0
    accept_w = drive.pack_count * drive.pack.power_charge_max_w if electric else 0.0
    soc = (drive.pack.soc_max if soc_initial is None else float(soc_initial)) if electric else None
    if electric and not 0.0 <= soc <= 1.0:
        raise InputError(f"soc_initial must be within [0, 1], got {soc}")
    soc0 = soc
    step = cycle.step_m
    nodes_at = {int(k): n for k, n in zip(cycle.node_index(), cycle.nodes, strict=True)}
    bounds = _leg_bounds(cycle)
    # per-leg vehicles with their payload (Eq. 4); the relaxed legs (step 1)
    payload = vehicle.chassis.payload_kg
    leg_vehicles, leg_cycles, relaxed = [], [], []
    for j, (i0, i1) in enumerate(bounds):
        if i0 in nodes_at:
            payload += nodes_at[i0].mass_delta_kg
        leg_vehicles.append(_with_payload(vehicle, payload, f"{where}: node "
                                          f"{nodes_at[i0].id if i0 in nodes_at else j}"))
        leg_cycles.append(cycle.slice(i0 * step, i1 * step, name=f"{cycle.name}/leg{j}"))
        if electric:
            r = simulate(leg_vehicles[j], leg_cycles[j], soc_initial=0.5, enforce_soc_limits=False,
                         speed_initial_mps=0.0 if i0 in nodes_at else None, trace=False)
            relaxed.append(r.summary["soc_final"] - 0.5)
    if bounds and bounds[-1][1] in nodes_at:
        payload += nodes_at[bounds[-1][1]].mass_delta_kg
        _with_payload(vehicle, payload, f"{where}: node {nodes_at[bounds[-1][1]].id}")

    legs: list[SimulationResult] = []
    node_rows: list[dict] = []
    t = 0.0
    charged_j = 0.0
    charge_time = 0.0
    dwell_total = 0.0
    infeasible_leg = None
    infeasible_at = None
    plug_in = isinstance(vehicle, HybridTruck)

    def visit(k, soc_arr, dsoc_next, extra_s=0.0):
        node = nodes_at[k]
        p_ch = min(node.charger_power_w, accept_w) if electric else 0.0
        t_ch = 0.0
        if electric and p_ch > 0:
            t_ch = charging_time_s(soc_arr, dsoc_next, soc_lo, soc_hi, cap, p_ch,
                                   node.loading_time_s, node.service_time_s, plug_in)
            t_full = max(0.0, (soc_hi - soc_arr) * cap / p_ch)
            t_ch = min(max(t_ch + extra_s, 0.0), t_full)
        return node, p_ch, t_ch

    for j, (i0, _i1) in enumerate(bounds):
        row = None
        extra = 0.0
        for _ in range(_MAX_REPLAN):
            soc_dep = soc
            if i0 in nodes_at:
                node, p_ch, t_ch = visit(i0, soc, relaxed[j] if electric else 0.0, extra)
                if electric and p_ch > 0:
                    soc_dep = min(soc + t_ch * p_ch / cap, soc_hi)                   # Eq. (20)
                dwell = max(node.loading_time_s, node.service_time_s, t_ch)         # Eq. (27)
                row = {"id": node.id, "distance_m": i0 * step, "arrival_time_s": t,
                       "soc_arrival": soc, "charger_power_kw": p_ch / 1e3,
                       "charging_time_s": t_ch, "dwell_time_s": dwell,
                       "departure_time_s": t + dwell, "soc_departure": soc_dep,
                       "mass_delta_kg": node.mass_delta_kg, "mass_kg": leg_vehicles[j].mass_kg}
            res = simulate(leg_vehicles[j], leg_cycles[j], soc_initial=soc_dep,
                           speed_initial_mps=0.0 if i0 in nodes_at else None, trace=trace)
            s = res.summary
            if not electric or plug_in or s["battery_empty_distance_m"] is None or row is None:
                break
            # step 3: the enforced leg needs more than planned -> charge for the shortfall
            shortfall = soc_lo + _SOC_MARGIN - (soc_dep + relaxed[j])
            need = max(shortfall, 0.0) + (soc_lo - s["soc_min"]) + 1e-6
            if row["charger_power_kw"] <= 0 or row["soc_departure"] >= soc_hi - 1e-12:
                break
            extra += need * cap / (row["charger_power_kw"] * 1e3)
        if row is not None:
            node_rows.append(row)
            t += row["dwell_time_s"]
            dwell_total += row["dwell_time_s"]
            charge_time += row["charging_time_s"]
            charged_j += row["charging_time_s"] * row["charger_power_kw"] * 1e3
        legs.append(res)
        s = res.summary
        t += s["time_on_road_s"]
        if electric:
            soc = s["soc_final"]
        if infeasible_leg is None and (s["stalled"] or (electric and s["battery_empty_distance_m"]
                                                        is not None and not plug_in)):
            infeasible_leg = j
            local = s["battery_empty_distance_m"] if s["battery_empty_distance_m"] is not None \
                else s["stall_distance_m"]
            infeasible_at = i0 * step + local
        if s["stalled"]:
            break
    # the final node (destination)
    last = bounds[-1][1]
    if last in nodes_at and len(legs) == len(bounds):
        node, p_ch, t_ch = visit(last, soc, 0.0)
        soc_dep = min(soc + t_ch * p_ch / cap, soc_hi) if electric and p_ch > 0 else soc
        dwell = max(node.loading_time_s, node.service_time_s, t_ch)
        node_rows.append({"id": node.id, "distance_m": last * step, "arrival_time_s": t,
                          "soc_arrival": soc, "charger_power_kw": p_ch / 1e3,
                          "charging_time_s": t_ch, "dwell_time_s": dwell,
                          "departure_time_s": t + dwell, "soc_departure": soc_dep,
                          "mass_delta_kg": node.mass_delta_kg,
                          "mass_kg": leg_vehicles[-1].mass_kg + node.mass_delta_kg})
        t += dwell
        dwell_total += dwell
        charge_time += t_ch
        charged_j += t_ch * p_ch

    summary = _aggregate(vehicle, cycle, legs, soc0)
    summary.update({
        "trip_time_s": summary["time_on_road_s"] + dwell_total,                       # Eq. (27)
        "dwell_time_s": dwell_total,
        "charging_time_s": charge_time,
        "feasible": infeasible_leg is None,
        "infeasible_leg": infeasible_leg,
        "infeasible_distance_m": infeasible_at,
        "n_nodes": len(node_rows),
    })
    if electric:
        summary["charged_energy_kwh"] = charged_j / 3.6e6
        summary["soh_loss"] = ((summary["battery_throughput_kwh"] * 3.6e6 + charged_j)
                               / (2.0 * drive.pack.cycle_life * cap))                  # Eq. (33)
    summary["nodes"] = node_rows
    frame = _join_traces(legs, bounds, step, node_rows) if trace else None
    return MissionResult(trace=frame, summary=summary, legs=legs)


def _aggregate(vehicle, cycle, legs, soc0) -> dict:
    s0 = legs[0].summary
    out = {k: v for k, v in s0.items() if not isinstance(v, dict)}
    out["cycle"] = cycle.name
    out["route_length_m"] = cycle.length_m
    for k in _ADD:
        if k in s0:
            out[k] = float(sum(leg.summary.get(k, 0.0) for leg in legs))
    out["energy_breakdown_j"] = {k: float(sum(leg.summary["energy_breakdown_j"][k] for leg in legs))
                                 for k in s0["energy_breakdown_j"]}
    km = out["distance_m"] / 1000.0
    out["mean_speed_kmh"] = 3.6 * out["distance_m"] / out["time_on_road_s"] if out["time_on_road_s"] else 0
    out["max_speed_shortfall_mps"] = max(leg.summary["max_speed_shortfall_mps"] for leg in legs)
    out["stalled"] = any(leg.summary["stalled"] for leg in legs)
    out["stall_distance_m"] = None
    offset = 0.0
    for leg in legs:
        if leg.summary["stalled"]:
            out["stall_distance_m"] = offset + leg.summary["stall_distance_m"]
            break
        offset += leg.summary["route_length_m"]
    out["mass_initial_kg"] = vehicle.mass_kg
    if getattr(vehicle, "engine", None) is not None:
        out["fuel_l_per_100km"] = out["fuel_l"] / km * 100 if km > 0 else 0.0
    if getattr(vehicle, "drive", None) is not None:
        out["electric_energy_kwh_per_km"] = out["electric_energy_kwh"] / km if km > 0 else 0.0
        out["soc_initial"] = soc0
        out["soc_final"] = legs[-1].summary["soc_final"]
        out["soc_min"] = min(leg.summary["soc_min"] for leg in legs)
        out["battery_empty_distance_m"] = None
        offset = 0.0
        for leg in legs:
            if leg.summary["battery_empty_distance_m"] is not None:
                out["battery_empty_distance_m"] = offset + leg.summary["battery_empty_distance_m"]
                break
            offset += leg.summary["route_length_m"]
    return out


def _join_traces(legs, bounds, step, node_rows):
    frames = []
    dwell_by_dist = {round(r["distance_m"], 6): r["dwell_time_s"] for r in node_rows}
    t_off = 0.0
    for j, (leg, (i0, _)) in enumerate(zip(legs, bounds, strict=False)):
        tr = leg.trace.copy()
        s0 = i0 * step
        t_off += dwell_by_dist.get(round(s0, 6), 0.0)
        tr.index = pd.Index(tr.index.to_numpy() + s0, name="distance_m")
        tr["time_s"] = tr["time_s"] + t_off
        tr.insert(0, "leg", j)
        if j < len(legs) - 1:
            t_off = float(tr["time_s"].iloc[-1])
            tr = tr.iloc[:-1]          # the next leg starts at this point
        frames.append(tr)
    out = pd.concat(frames)
    return out


def mission_nodes_frame(result: MissionResult, truck: str | None = None) -> pd.DataFrame:
    """The nodes of a mission as a table (one row per node)."""
    df = pd.DataFrame(result.summary["nodes"])
    if truck is not None:
        df.insert(0, "truck", truck)
    return df
