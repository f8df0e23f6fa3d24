"""Simulate trucks on an operating cycle: :func:`simulate` and :func:`simulate_many`.

Both call the same compiled kernel (:mod:`vehicle_model.kernel`):
``simulate_many`` evaluates N configurations of one powertrain kind in one
compiled, parallel call (summaries only); ``simulate`` is its one-vehicle case
and also records the trace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from vehicle_model import kernel as K
from vehicle_model import kernel_batch as KB
from vehicle_model.cycle import OperatingCycle
from vehicle_model.engine import threshold_power_w
from vehicle_model.errors import InputError
from vehicle_model.params import BatteryElectricTruck, ConventionalTruck, HybridTruck, kind_of
from vehicle_model.road_load import aero_coefficient_kgpm

__all__ = ["SimulationResult", "simulate", "simulate_many", "pack_parameters", "summary_frame"]

ENERGY_TERMS = {
    "traction": "traction_j", "braking": "braking_j", "aero": "aero_j", "rolling": "rolling_j",
    "potential": "potential_j", "kinetic": "kinetic_j", "friction_brake": "friction_brake_j",
    "motor_loss": "motor_loss_j", "battery_loss": "battery_loss_j",
    "transmission_loss": "transmission_loss_j", "regenerated": "regenerated_j",
    "fuel": "fuel_energy_j", "engine": "engine_energy_j",
}


def pack_parameters(vehicle, soc_initial: float | None = None,
                    speed_initial_mps: float = 0.0) -> np.ndarray:
    """The kernel's parameter vector for one vehicle (see ``kernel.P_*``)."""
    p = np.zeros(K.N_PARAMS)
    c = vehicle.chassis
    p[K.P_MASS0] = vehicle.mass_kg
    p[K.P_CRR] = c.rolling_resistance
    p[K.P_CAERO] = aero_coefficient_kgpm(c)
    p[K.P_BRAKE_DECEL] = c.brake_decel_max_mps2
    p[K.P_V0] = speed_initial_mps
    p[K.P_ICE_ETA] = 1.0
    p[K.P_ETA_EL] = 1.0
    p[K.P_LHV] = 1.0
    p[K.P_ICE_PMAX] = 1.0
    p[K.P_CAP] = 1.0
    p[K.P_SOC_MAX] = 1.0
    engine = getattr(vehicle, "engine", None)
    if engine is not None:
        p[K.P_HAS_ICE] = 1.0
        p[K.P_ICE_PMAX] = engine.power_max_w
        p[K.P_ICE_PMIN] = engine.power_min_w
        eta = engine.transmission_efficiency
        p[K.P_ICE_FT] = eta * engine.torque_max_nm * engine.ratio_max / c.wheel_radius_m  # Eq. (11)
        p[K.P_ICE_ETA] = eta
        p[K.P_LHV] = engine.fuel_lhv_jpkg
        p[K.P_ICE_PTH] = threshold_power_w(engine) if isinstance(vehicle, HybridTruck) else 0.0
        x, y = engine.efficiency_curve_power_norm, engine.efficiency_curve_efficiency
        if len(x) > K.ETA_MAX_POINTS:
            raise InputError(f"{vehicle.name}: the engine efficiency curve has {len(x)} points; "
                             f"at most {K.ETA_MAX_POINTS} are supported")
        p[K.P_ETA_N] = len(x)
        p[K.P_ETA_X:K.P_ETA_X + len(x)] = x
        p[K.P_ETA_Y:K.P_ETA_Y + len(y)] = y
        p[K.P_ETA_S:K.P_ETA_S + len(x) - 1] = np.diff(y) / np.diff(x)
    drive = getattr(vehicle, "drive", None)
    if drive is not None:
        m, pk = drive.machine, drive.pack
        n_em, n_p = drive.motor_count, drive.pack_count
        eta = m.transmission_efficiency
        p[K.P_HAS_EL] = 1.0
        p[K.P_EM_PMAX] = n_em * m.power_max_w
        p[K.P_EM_PREGEN] = n_em * m.power_regen_max_w
        p[K.P_EM_FT] = eta * n_em * m.torque_max_nm * m.ratio_max / c.wheel_radius_m       # Eq. (16)
        p[K.P_EM_FT_REGEN] = n_em * m.torque_max_nm * m.ratio_max / (eta * c.wheel_radius_m)
        p[K.P_KAPPA] = m.loss_factor
        p[K.P_ETA_EL] = eta
        p[K.P_BAT_PMAX] = n_p * pk.power_discharge_max_w
        p[K.P_BAT_PCH] = n_p * pk.power_charge_max_w
        p[K.P_BETA] = pk.resistance_ohm / (n_p * pk.voltage_v**2)
        p[K.P_CAP] = drive.energy_capacity_j
        p[K.P_SOC_MIN] = pk.soc_min
        p[K.P_SOC_MAX] = pk.soc_max
        soc0 = pk.soc_max if soc_initial is None else float(soc_initial)
        if not 0.0 <= soc0 <= 1.0:
            raise InputError(f"soc_initial must be within [0, 1], got {soc0}")
        p[K.P_SOC0] = soc0
    return p


def _cycle_arrays(cycle: OperatingCycle):
    angle = np.arctan(cycle.grade)
    return (cycle.step_m, np.ascontiguousarray(cycle.speed_ref_mps), np.sin(angle), np.cos(angle),
            cycle.mass_delta_profile_kg())


@dataclass
class SimulationResult:
    """Result of one vehicle on one cycle.

    Attributes
    ----------
    trace : pandas.DataFrame
        Indexed by ``distance_m``; state columns (time, speed, SoC, cumulative
        fuel) are values at the grid point, step columns (acceleration,
        forces, powers, rates) are the mean over the segment starting there
        (the last row has none).
    summary : dict
        Flat, JSON-able; SI plus edge units named in the key.
    """

    trace: pd.DataFrame | None
    summary: dict = field(default_factory=dict)


def _summary(vehicle, cycle: OperatingCycle, raw: np.ndarray, soc_initial=None) -> dict:
    r = {name: float(raw[i]) for i, name in enumerate(K.SUMMARY_FIELDS)}
    dist = r["distance_driven_m"]
    km = dist / 1000.0
    out = {
        "vehicle": vehicle.name,
        "kind": kind_of(vehicle),
        "cycle": cycle.name,
        "distance_m": dist,
        "route_length_m": cycle.length_m,
        "time_on_road_s": r["time_on_road_s"],
        "mean_speed_kmh": 3.6 * dist / r["time_on_road_s"] if r["time_on_road_s"] > 0 else 0.0,
        "mass_initial_kg": vehicle.mass_kg,
        "stalled": bool(r["stalled"]),
        "stall_distance_m": None if math.isnan(r["stall_distance_m"]) else r["stall_distance_m"],
        "max_speed_shortfall_mps": r["max_speed_shortfall_mps"],
    }
    engine = getattr(vehicle, "engine", None)
    if engine is not None:
        fuel_l = r["fuel_kg"] / engine.fuel_density_kgpm3 * 1000.0
        out.update({
            "fuel_kg": r["fuel_kg"],
            "fuel_l": fuel_l,
            "fuel_l_per_100km": fuel_l / km * 100.0 if km > 0 else 0.0,
            "co2_kg": r["fuel_kg"] * engine.fuel_co2_kgpkg,
        })
    else:
        out.update({"fuel_kg": 0.0, "fuel_l": 0.0, "fuel_l_per_100km": 0.0, "co2_kg": 0.0})
    drive = getattr(vehicle, "drive", None)
    if drive is not None:
        cap = drive.energy_capacity_j
        soc0 = drive.pack.soc_max if soc_initial is None else float(soc_initial)
        e_kwh = r["battery_energy_j"] / 3.6e6
        out.update({
            "electric_energy_kwh": e_kwh,
            "electric_energy_kwh_per_km": e_kwh / km if km > 0 else 0.0,
            "regenerated_energy_kwh": r["regenerated_j"] / 3.6e6,
            "soc_initial": soc0,
            "soc_final": r["soc_final"],
            "soc_min": r["soc_min"],
            "soh_loss": r["battery_throughput_j"] / (2.0 * drive.pack.cycle_life * cap),  # Eq. (33)
            "battery_throughput_kwh": r["battery_throughput_j"] / 3.6e6,
            "battery_empty_distance_m": (None if math.isnan(r["battery_empty_distance_m"])
                                         else r["battery_empty_distance_m"]),
        })
        if isinstance(vehicle, HybridTruck):
            out["ice_charging_kwh"] = r["ice_charging_j"] / 3.6e6
            out["ice_below_threshold_s"] = r["ice_below_threshold_s"]
    out["energy_breakdown_j"] = {k: r[v] for k, v in ENERGY_TERMS.items()}
    return out


def _validate_pair(vehicle, cycle):
    if not isinstance(vehicle, (ConventionalTruck, BatteryElectricTruck, HybridTruck)):
        raise InputError(f"not a vehicle: {type(vehicle).__name__}")
    if not isinstance(cycle, OperatingCycle):
        raise InputError(f"not an OperatingCycle: {type(cycle).__name__}")
    low = vehicle.mass_kg + float(np.min(cycle.mass_delta_profile_kg()))
    if low < vehicle.mass_kg - vehicle.chassis.payload_kg - 1e-6:
        raise InputError(f"{cycle.source or cycle.name}: unloading removes more freight than "
                         f"{vehicle.name} carries (payload {vehicle.chassis.payload_kg:.0f} kg, "
                         f"mass would become {low:.0f} kg)")


def simulate(vehicle, cycle: OperatingCycle, *, soc_initial: float | None = None,
             enforce_soc_limits: bool = True, speed_initial_mps: float | None = None,
             trace: bool = True) -> SimulationResult:
    """Simulate one vehicle on one cycle (the one-vehicle case of :func:`simulate_many`).

    Parameters
    ----------
    vehicle : ConventionalTruck | BatteryElectricTruck | HybridTruck
    cycle : OperatingCycle
    soc_initial : float, optional
        Initial state of charge [-]; default ``soc_max`` of the pack.
    enforce_soc_limits : bool
        Apply ``SoC_min <= SoC <= SoC_max`` (Eq. 15). ``False`` relaxes it, as
        Eq. (17) and the mission's leg ΔSoC need.
    speed_initial_mps : float, optional
        Speed at ``s = 0`` [m/s]; default ``v_ref(0)``.
    trace : bool
        Record the trace DataFrame.
    """
    _validate_pair(vehicle, cycle)
    v0 = float(cycle.speed_ref_mps[0]) if speed_initial_mps is None else float(speed_initial_mps)
    p = pack_parameters(vehicle, soc_initial, v0)
    step, v_ref, sin_t, cos_t, dmass = _cycle_arrays(cycle)
    n = cycle.n_points
    tr = np.empty((n if trace else 0, K.N_TRACE))
    out = np.empty(K.N_SUMMARY)
    K.run_one(p, step, v_ref, sin_t, cos_t, dmass, enforce_soc_limits, trace, tr, out)
    frame = None
    if trace:
        frame = pd.DataFrame(tr, columns=list(K.TRACE_FIELDS), index=pd.Index(cycle.distance_m,
                                                                                name="distance_m"))
        frame.insert(2, "speed_ref_mps", v_ref)
        frame.insert(3, "grade", cycle.grade)
        frame.insert(4, "elevation_m", cycle.elevation_m)
        if not isinstance(vehicle, (BatteryElectricTruck, HybridTruck)):
            frame = frame.drop(columns=[c for c in frame.columns if c.startswith(("soc", "battery",
                                                                                  "motor"))])
        if isinstance(vehicle, BatteryElectricTruck):
            frame = frame.drop(columns=["engine_power_w", "fuel_rate_kgps", "fuel_kg"])
    return SimulationResult(trace=frame, summary=_summary(vehicle, cycle, out, soc_initial))


def simulate_many(vehicles, cycle: OperatingCycle, *, soc_initial=None,
                  enforce_soc_limits: bool = True, speed_initial_mps: float | None = None):
    """Evaluate N configurations of one powertrain kind over one cycle in one compiled call.

    Runs in parallel over the machine's cores (numba ``prange``).

    Parameters
    ----------
    vehicles : sequence of vehicles, all of the same type
    cycle : OperatingCycle
    soc_initial : float or sequence of float, optional
        Initial SoC per vehicle (default each pack's ``soc_max``).

    Returns
    -------
    list of dict
        One summary per vehicle, as ``simulate(...).summary``.
    """
    vehicles = list(vehicles)
    if not vehicles:
        raise InputError("simulate_many: no vehicles given")
    kinds = {type(v) for v in vehicles}
    if len(kinds) != 1:
        raise InputError("simulate_many: all vehicles must be of one powertrain kind, got "
                         + ", ".join(sorted(k.__name__ for k in kinds)))
    socs = (soc_initial if isinstance(soc_initial, (list, tuple, np.ndarray))
            else [soc_initial] * len(vehicles))
    if len(socs) != len(vehicles):
        raise InputError("simulate_many: soc_initial must have one value per vehicle")
    for v in vehicles:
        _validate_pair(v, cycle)
    v0 = float(cycle.speed_ref_mps[0]) if speed_initial_mps is None else float(speed_initial_mps)
    params = np.stack([pack_parameters(v, s, v0) for v, s in zip(vehicles, socs, strict=True)])
    raw = run_batch_raw(params, cycle, enforce_soc_limits)
    return [_summary(v, cycle, raw[i], socs[i]) for i, v in enumerate(vehicles)]


def run_batch_raw(params: np.ndarray, cycle: OperatingCycle, enforce_soc_limits: bool = True):
    """The kernel's raw (N, N_SUMMARY) output for a packed parameter matrix."""
    step, v_ref, sin_t, cos_t, dmass = _cycle_arrays(cycle)
    # vectorised across vehicles; bit-identical to K.run_batch (tests/test_kernel_batch.py)
    return KB.run_batch_fast(np.ascontiguousarray(params), step, v_ref, sin_t, cos_t, dmass,
                             enforce_soc_limits)


def summary_frame(summaries) -> pd.DataFrame:
    """Flatten summaries (``energy_breakdown_j`` -> ``energy_<term>_j`` columns)."""
    rows = []
    for s in summaries:
        row = {k: v for k, v in s.items() if not isinstance(v, (dict, list))}
        for term, value in s.get("energy_breakdown_j", {}).items():
            row[f"energy_{term}_j"] = value
        rows.append(row)
    return pd.DataFrame(rows)
