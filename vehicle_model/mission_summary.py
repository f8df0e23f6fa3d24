"""The summary of a planned mission, as columns and as one dict per truck (Eqs. 27, 33 of [1]).

:func:`mission_columns` adds up the legs the kernel ran (:mod:`vehicle_model.mission`'s plan)
column-wise: one numpy array per summary key for all configurations, the nodes as flat
arrays with offsets. :func:`mission_records` turns those columns into the summary dicts
of :func:`~vehicle_model.mission.simulate_mission_many` (so both give the same numbers).
"""

from __future__ import annotations

import numpy as np

from vehicle_model import kernel as K
from vehicle_model.battery import soh_loss
from vehicle_model.params import HybridTruck
from vehicle_model.simulate import OPTIONAL_FIELDS, summary_columns, summary_records

__all__ = ["mission_columns", "mission_records", "NODE_FIELDS"]

#: summary fields of the kernel that add up over legs
_ADDITIVE = [K.S_TIME_ON_ROAD_S, K.S_DISTANCE_DRIVEN_M, K.S_FUEL_KG, K.S_FUEL_ENERGY_J,
             K.S_ENGINE_ENERGY_J, K.S_TRACTION_J, K.S_BRAKING_J, K.S_AERO_J, K.S_ROLLING_J,
             K.S_POTENTIAL_J, K.S_KINETIC_J, K.S_FRICTION_BRAKE_J, K.S_BATTERY_ENERGY_J,
             K.S_BATTERY_OUT_J, K.S_BATTERY_IN_J, K.S_REGENERATED_J, K.S_ICE_CHARGING_J,
             K.S_MOTOR_LOSS_J, K.S_BATTERY_LOSS_J, K.S_TRANSMISSION_LOSS_J, K.S_BATTERY_THROUGHPUT_J,
             K.S_ICE_BELOW_THRESHOLD_S, K.S_ELECTRIC_WHEEL_J, K.S_AUXILIARY_J, K.S_ENGINE_DRAG_J,
             K.S_DRIVELINE_DRAG_J]
#: the fields of a node row of a mission summary (``summary["nodes"]``), in order
NODE_FIELDS = ("id", "distance_m", "arrival_time_s", "soc_arrival", "charger_power_kw", "charging_time_s",
               "dwell_time_s", "departure_time_s", "soc_departure", "mass_delta_kg", "mass_kg")
#: the mission's columns after the energy breakdown of a summary dict, in order
_MISSION_TAIL = ("trip_time_s", "dwell_time_s", "charging_time_s", "feasible", "infeasible_leg",
                 "infeasible_distance_m", "n_nodes", "charged_energy_kwh", "standstill_auxiliary_kwh")


def mission_columns(vehicles, cycle, plan, soc_initial) -> dict:
    """The mission summaries of the planned vehicles as columns.

    ``plan`` is what :func:`vehicle_model.mission._plan` computed for ``vehicles``
    (per leg the kernel's raw output, per node visited its arrays); the columns are
    described in :func:`vehicle_model.mission.simulate_mission_columns`.
    """
    n = len(vehicles)
    electric = getattr(vehicles[0], "drive", None) is not None
    plug_in = isinstance(vehicles[0], HybridTruck)
    dist = cycle.distance_m
    agg = np.zeros((n, K.N_SUMMARY))
    agg[:, K.S_SOC_MIN] = np.inf
    agg[:, K.S_STALL_DISTANCE_M] = np.nan
    agg[:, K.S_BATTERY_EMPTY_DISTANCE_M] = np.nan
    infeasible_leg = np.full(n, -1)
    infeasible_at = np.full(n, np.nan)
    for j, (raw, act) in enumerate(zip(plan.raw, plan.active, strict=True)):
        s0 = dist[plan.bounds[j][0]]
        a = act[:, None]
        agg[:, _ADDITIVE] += np.where(a, raw[:, _ADDITIVE], 0.0)
        agg[:, K.S_SOC_MIN] = np.where(act, np.minimum(agg[:, K.S_SOC_MIN], raw[:, K.S_SOC_MIN]),
                                       agg[:, K.S_SOC_MIN])
        agg[:, K.S_SOC_FINAL] = np.where(act, raw[:, K.S_SOC_FINAL], agg[:, K.S_SOC_FINAL])
        for f in (K.S_MAX_SPEED_SHORTFALL_MPS, K.S_MAX_OVERSPEED_MPS):
            agg[:, f] = np.where(act, np.maximum(agg[:, f], raw[:, f]), agg[:, f])
        stall = act & (raw[:, K.S_STALLED] > 0.5)
        agg[stall, K.S_STALLED] = 1.0
        agg[stall, K.S_STALL_DISTANCE_M] = s0 + raw[stall, K.S_STALL_DISTANCE_M]
        emp = act & ~np.isnan(raw[:, K.S_BATTERY_EMPTY_DISTANCE_M]) & np.isnan(
            agg[:, K.S_BATTERY_EMPTY_DISTANCE_M])
        agg[emp, K.S_BATTERY_EMPTY_DISTANCE_M] = s0 + raw[emp, K.S_BATTERY_EMPTY_DISTANCE_M]
        bad = act & (infeasible_leg < 0) & (stall | (emp if (electric and not plug_in) else False))
        infeasible_leg[bad] = j
        # the distance where SoC_min is reached, else where the truck stalled
        empty_at = raw[bad, K.S_BATTERY_EMPTY_DISTANCE_M]
        infeasible_at[bad] = s0 + np.where(np.isnan(empty_at), raw[bad, K.S_STALL_DISTANCE_M], empty_at)
    socs = soc_initial if isinstance(soc_initial, (list, tuple, np.ndarray)) else [soc_initial] * n
    out = summary_columns(vehicles, cycle, agg, socs, stacklevel=4)
    # the nodes each truck reached, in order; the sums over them as the dict's running sums
    dwell, charge_t, charged, aux_stand = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    fields = {k: [] for k in NODE_FIELDS}
    alive = []
    for r in plan.rows:
        on = r["alive"]
        alive.append(on)
        nd = r["node"]
        fields["id"].append(np.full(n, nd.id, dtype=object))
        fields["distance_m"].append(np.full(n, float(dist[r["k"]])))
        fields["arrival_time_s"].append(r["arrival"])
        fields["soc_arrival"].append(r["soc_arrival"] if electric else np.full(n, np.nan))
        fields["charger_power_kw"].append(r["p_ch"] / 1e3)
        fields["charging_time_s"].append(r["t_ch"])
        fields["dwell_time_s"].append(r["dwell"])
        fields["departure_time_s"].append(r["arrival"] + r["dwell"])
        fields["soc_departure"].append(r["soc_departure"] if electric else np.full(n, np.nan))
        fields["mass_delta_kg"].append(np.full(n, float(nd.mass_delta_kg)))
        fields["mass_kg"].append(np.asarray(r["mass"], dtype=np.float64))
        dwell = dwell + np.where(on, r["dwell"], 0.0)
        charge_t = charge_t + np.where(on, r["t_ch"], 0.0)
        charged = charged + np.where(on, r["t_ch"] * r["p_ch"], 0.0)
        aux_stand = aux_stand + np.where(on, r["dwell"] * r["p_aux"], 0.0)
    mask = np.array(alive, dtype=bool).reshape(len(plan.rows), n).T              # (N, rows)
    count = mask.sum(axis=1)
    nodes = {"offsets": np.concatenate([[0], np.cumsum(count)]).astype(np.int64)}
    for k, vals in fields.items():
        m = np.array(vals, dtype=object if k == "id" else np.float64).reshape(len(plan.rows), n).T
        nodes[k] = m[mask]                             # vehicle by vehicle, nodes in route order
    feasible = infeasible_leg < 0
    out.update({
        "trip_time_s": out["time_on_road_s"] + dwell,                            # Eq. (27)
        "dwell_time_s": dwell,
        "charging_time_s": charge_t,
        "feasible": feasible,
        "infeasible_leg": np.where(feasible, np.nan, infeasible_leg.astype(np.float64)),
        "infeasible_distance_m": np.where(feasible, np.nan, infeasible_at),
        "n_nodes": count.astype(np.int64),
    })
    if electric:
        cap = np.array([v.drive.energy_capacity_j for v in vehicles], dtype=np.float64)
        life = np.array([v.drive.pack.cycle_life for v in vehicles], dtype=np.float64)
        out["charged_energy_kwh"] = charged / 3.6e6
        out["standstill_auxiliary_kwh"] = aux_stand / 3.6e6
        out["soh_loss"] = soh_loss(agg[:, K.S_BATTERY_THROUGHPUT_J], charged, cap, life)   # Eq. (33)
    out["nodes"] = nodes
    return out


def mission_records(columns, electric: bool) -> list[dict]:
    """The summary dicts of :func:`mission_columns` (``nodes`` as a list of dicts per truck)."""
    nodes = columns["nodes"]
    flat = {k: v for k, v in columns.items() if k != "nodes"}
    out = summary_records(flat, tail=_MISSION_TAIL,
                          optional=(*OPTIONAL_FIELDS, "infeasible_distance_m"), ints=("infeasible_leg",))
    lists = [nodes[k].tolist() for k in NODE_FIELDS]
    if not electric:
        lists[NODE_FIELDS.index("soc_arrival")] = lists[NODE_FIELDS.index("soc_departure")] = \
            [None] * len(lists[0])
    rows = [dict(zip(NODE_FIELDS, vals, strict=True)) for vals in zip(*lists, strict=True)]
    off = nodes["offsets"].tolist()
    for i, s in enumerate(out):
        s["nodes"] = rows[off[i]:off[i + 1]]
    return out
