"""The inputs of the TCO model (:func:`vehicle_model.cost.tco_many`) from summaries and vehicles.

:func:`cost_input_columns` reads N configurations column-wise (the summaries as
columns, :func:`vehicle_model.simulate.simulate_many_columns` or
:func:`vehicle_model.mission.simulate_mission_columns`); :func:`cost_inputs` is its
one-summary case (a result or its ``to_dict()``). :func:`vehicle_cost_arrays` and its
one-vehicle case :func:`vehicle_cost_columns` give what the cost model reads of the
vehicles themselves. Re-exported by :mod:`vehicle_model.cost`.
"""

from __future__ import annotations

import numpy as np

from vehicle_model.errors import InputError

__all__ = ["vehicle_cost_columns", "vehicle_cost_arrays", "cost_inputs", "cost_input_columns"]


def vehicle_cost_columns(vehicle) -> dict:
    """The configuration columns of one vehicle that :func:`tco_many` needs.

    ``kind``, ``engine_power_kw`` (``P_ice,max``), ``motor_power_kw`` (``n_em
    P_em,max``), ``battery_kwh`` (``n_pack C_pack``), ``battery_soc_window``
    (``SoC_max - SoC_min``) and ``battery_cycle_life`` (``N_cycle``); 0 where
    the truck has no such component. The one-vehicle case of :func:`vehicle_cost_arrays`.
    """
    return {k: v[0] if k == "kind" else float(v[0]) for k, v in vehicle_cost_arrays([vehicle]).items()}


def vehicle_cost_arrays(vehicles) -> dict:
    """:func:`vehicle_cost_columns` of N vehicles as columns (name -> numpy array of N)."""
    from vehicle_model.params import kind_of

    engines = [getattr(v, "engine", None) for v in vehicles]
    drives = [getattr(v, "drive", None) for v in vehicles]

    def per_drive(get):
        return np.array([get(d) if d is not None else 0.0 for d in drives], dtype=np.float64)

    return {"kind": np.array([kind_of(v) for v in vehicles], dtype=object),
            "engine_power_kw": np.array([e.power_max_w if e is not None else 0.0 for e in engines],
                                        dtype=np.float64) / 1e3,
            "motor_power_kw": per_drive(lambda d: d.motor_count * d.machine.power_max_w) / 1e3,
            "battery_kwh": per_drive(lambda d: d.energy_capacity_j) / 3.6e6,
            "battery_soc_window": per_drive(lambda d: d.pack.soc_max - d.pack.soc_min),
            "battery_cycle_life": per_drive(lambda d: d.pack.cycle_life)}


def _summary_dict(summary) -> dict:
    """The summary dict of a result (``to_dict()``), or the dict itself. A flat summary
    Series of a plain cycle (no nodes) is read as it is; a mission's lacks the nodes (depot
    charging) and is refused rather than costed wrongly."""
    if hasattr(summary, "energy_breakdown") and hasattr(summary, "to_dict"):
        return summary.to_dict()                      # a SimulationResult / MissionResult
    if isinstance(summary, dict):
        return summary
    if hasattr(summary, "to_dict") and "trip_time_s" not in summary:
        return summary.to_dict()                      # simulate(...).summary: no nodes
    raise TypeError("tco/cost_inputs: give the result itself or result.to_dict() (a flat "
                    f"summary {type(summary).__name__} has no nodes), got {type(summary).__name__}")


def cost_inputs(summary: dict, vehicle, costs=None) -> dict:
    """All input columns of :func:`tco_many` for one summary and its vehicle.

    ``summary`` is a result, or its ``to_dict()``, of :func:`~vehicle_model.simulate.simulate` (no nodes:
    ``trip_time_s = time_on_road_s``, nothing charged) or of
    :func:`~vehicle_model.mission.simulate_mission`; ``depot_charged_energy_kwh``
    is the energy put into the packs at the nodes named in
    ``costs.depot_node_ids`` (``charger_power_kw x charging_time_s`` per node).
    The one-row case of :func:`cost_input_columns`.
    """
    summary = _summary_dict(summary)
    nodes = summary.get("nodes") or ()
    columns = {k: np.array([summary[k]]) for k in _SUMMARY_INPUTS if k in summary}
    columns["nodes"] = {"offsets": np.array([0, len(nodes)]),
                        "id": np.array([n.get("id") for n in nodes], dtype=object),
                        **{k: np.array([n.get(k, 0.0) for n in nodes], dtype=np.float64)
                           for k in ("charger_power_kw", "charging_time_s")}}
    out = cost_input_columns(columns, [vehicle], costs)
    return {k: v[0] if k == "kind" else float(v[0]) for k, v in out.items()}


#: the summary values :func:`cost_input_columns` reads
_SUMMARY_INPUTS = ("distance_m", "trip_time_s", "time_on_road_s", "fuel_l", "charged_energy_kwh", "soc_initial",
                   "soc_final", "soh_loss")


def cost_input_columns(columns, vehicles, costs=None) -> dict:
    """:func:`cost_inputs` of N configurations, column-wise (the batch's path).

    Parameters
    ----------
    columns : dict of numpy arrays
        The summaries as columns (:func:`vehicle_model.simulate.simulate_many_columns`
        or :func:`vehicle_model.mission.simulate_mission_columns`: ``nodes`` as flat
        arrays with ``offsets``; without ``nodes`` nothing is charged at a depot).
    vehicles : sequence of vehicles, one per row
    costs : CostParameters, optional

    Returns
    -------
    dict of numpy arrays
        The :func:`tco_many` input columns, as :func:`cost_inputs` gives them row by row.
    """
    if costs is None:
        from vehicle_model.cost import load_costs

        costs = load_costs()
    out = vehicle_cost_arrays(vehicles)
    n = len(vehicles)
    electric = out["battery_kwh"] > 0
    depot_kwh = np.zeros(n)
    nodes = columns.get("nodes")
    if nodes is not None and len(nodes["id"]):
        depot = set(costs.depot_node_ids)
        at_depot = np.array([i in depot for i in nodes["id"]], dtype=bool)
        owner = np.repeat(np.arange(n), np.diff(nodes["offsets"]))
        kwh = nodes["charger_power_kw"][at_depot] * nodes["charging_time_s"][at_depot] / 3600.0
        depot_kwh = np.bincount(owner[at_depot], weights=kwh, minlength=n)     # in node order, as sum()

    def electric_only(name, default=None):
        if not electric.any():
            return np.zeros(n)
        if name not in columns and default is None:
            raise KeyError(name)
        return np.where(electric, columns[name] if name in columns else default, 0.0)

    try:
        out.update(distance_m=columns["distance_m"],
                   trip_time_s=columns["trip_time_s"] if "trip_time_s" in columns
                   else columns["time_on_road_s"],
                   fuel_l=columns["fuel_l"] if "fuel_l" in columns else np.zeros(n),
                   charged_energy_kwh=electric_only("charged_energy_kwh", 0.0),
                   depot_charged_energy_kwh=np.where(electric, depot_kwh, 0.0),
                   soc_initial=electric_only("soc_initial"),
                   soc_final=electric_only("soc_final"),
                   soh_loss=electric_only("soh_loss"))
    except KeyError as exc:
        name = getattr(vehicles[0], "name", "?") if n else "?"
        raise InputError(f"cost of {name}: the summary has no {exc.args[0]!r}") from None
    return out
