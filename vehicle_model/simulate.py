"""Simulate trucks on an operating cycle: :func:`simulate` and :func:`simulate_many`.

All call the same compiled kernel (:mod:`vehicle_model.kernel`):
``simulate_many`` evaluates N configurations of one powertrain kind in one
compiled, parallel call (summaries only, one DataFrame row per vehicle);
:func:`simulate_many_columns` is the same as columns (one numpy array per
summary key, built column-wise from the kernel's raw summary array: the
batch's path), :func:`simulate_many_records` as a list of summary dicts (made
from those columns, so both give the same numbers); ``simulate`` is the
one-vehicle case and also records the trace (a
:class:`~vehicle_model.results.SimulationResult`).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from vehicle_model import kernel as K
from vehicle_model import kernel_batch as KB
from vehicle_model.battery import soh_loss
from vehicle_model.cycle import OperatingCycle
from vehicle_model.engine import threshold_power_w
from vehicle_model.errors import InputError, ModelWarning
from vehicle_model.params import BatteryElectricTruck, ConventionalTruck, HybridTruck, kind_of
from vehicle_model.results import SimulationResult
from vehicle_model.road_load import crosswind_fit

__all__ = ["SimulationResult", "simulate", "simulate_many", "simulate_many_records", "simulate_many_columns",
           "summary_columns", "summary_records", "pack_parameters", "summary_frame"]

ENERGY_TERMS = {
    "traction": "traction_j", "braking": "braking_j", "aero": "aero_j", "rolling": "rolling_j",
    "potential": "potential_j", "kinetic": "kinetic_j", "friction_brake": "friction_brake_j",
    "motor_loss": "motor_loss_j", "battery_loss": "battery_loss_j",
    "transmission_loss": "transmission_loss_j", "regenerated": "regenerated_j",
    "fuel": "fuel_energy_j", "engine": "engine_energy_j", "auxiliary": "auxiliary_j",
    "engine_drag": "engine_drag_j", "driveline_drag": "driveline_drag_j",
}


def pack_parameters(vehicle, soc_initial: float | None = None,
                    speed_initial_mps: float = 0.0) -> np.ndarray:
    """The kernel's parameter vector for one vehicle (see ``kernel.P_*``)."""
    return _pack_many([vehicle], [soc_initial], speed_initial_mps)[0]


_HEAD = K.P_ETA_X          # the scalar parameters P_MASS0 .. P_ETA_N precede the curve


def _pack_head(v, mass, soc_initial, speed_initial_mps, curves, hybrid):
    """The scalar parameters (indices ``< P_ETA_X``) of one vehicle as a list, and the
    index of its efficiency curve in ``curves`` (-1: no engine).
    """
    c = v.chassis
    r = [0.0] * _HEAD
    r[K.P_MASS0] = mass
    r[K.P_CRR] = c.rolling_resistance
    (r[K.P_CAERO], r[K.P_CA1], r[K.P_CA2], r[K.P_CA3], r[K.P_CA_VLO],
     r[K.P_CA_VHI]) = crosswind_fit(c)
    r[K.P_BRAKE_DECEL] = c.brake_decel_max_mps2
    r[K.P_V0] = speed_initial_mps
    r[K.P_ICE_ETA] = 1.0
    r[K.P_ETA_EL] = 1.0
    r[K.P_LHV] = 1.0
    r[K.P_ICE_PMAX] = 1.0
    r[K.P_CAP] = 1.0
    r[K.P_SOC_MAX] = 1.0
    ci = -1
    engine = getattr(v, "engine", None)
    if engine is not None:
        r[K.P_HAS_ICE] = 1.0
        r[K.P_ICE_PMAX] = engine.power_max_w
        r[K.P_ICE_PMIN] = engine.power_min_w
        eta = engine.transmission_efficiency
        r[K.P_ICE_FT] = eta * engine.torque_max_nm * engine.ratio_max / c.wheel_radius_m
        r[K.P_ICE_ETA] = eta
        r[K.P_LHV] = engine.fuel_lhv_jpkg
        # Sec. 2.3: the engine never runs below P_ice,th, nor below P_ice,min (Eq. 10)
        r[K.P_ICE_PTH] = max(threshold_power_w(engine), engine.power_min_w) if hybrid else 0.0
        r[K.P_ENG_DRAG] = 0.0 if hybrid else engine.drag_force_n
        r[K.P_TR_DRAG] = engine.transmission_drag_force_n
        x, y = engine.efficiency_curve_power_norm, engine.efficiency_curve_efficiency
        if len(x) > K.ETA_MAX_POINTS:
            raise InputError(f"{v.name}: the engine efficiency curve has {len(x)} points; "
                             f"at most {K.ETA_MAX_POINTS} are supported")
        r[K.P_ETA_N] = len(x)
        key = (x, y)
        ci = curves.get(key, -1)
        if ci < 0:
            ci = curves[key] = len(curves)
    drive = getattr(v, "drive", None)
    # the auxiliaries: on the packs' bus with an electric drive, else on the crank
    r[K.P_AUX_EL if drive is not None else K.P_AUX_ICE] = c.auxiliary_power_w
    if drive is not None:
        m, pk = drive.machine, drive.pack
        n_em, n_p = drive.motor_count, drive.pack_count
        eta = m.transmission_efficiency
        r[K.P_HAS_EL] = 1.0
        r[K.P_EM_PMAX] = n_em * m.power_max_w
        r[K.P_EM_PREGEN] = n_em * m.power_regen_max_w
        r[K.P_EM_FT] = eta * n_em * m.torque_max_nm * m.ratio_max / c.wheel_radius_m
        r[K.P_EM_FT_REGEN] = n_em * m.torque_max_nm * m.ratio_max / (eta * c.wheel_radius_m)
        r[K.P_KAPPA] = m.loss_factor
        r[K.P_ETA_EL] = eta
        r[K.P_BAT_PMAX] = n_p * pk.power_discharge_max_w
        r[K.P_BAT_PCH] = n_p * pk.power_charge_max_w
        r[K.P_BETA] = pk.resistance_ohm / (n_p * pk.voltage_v**2)
        r[K.P_CAP] = drive.energy_capacity_j
        r[K.P_SOC_MIN] = pk.soc_min
        r[K.P_SOC_MAX] = pk.soc_max
        soc0 = pk.soc_max if soc_initial is None else float(soc_initial)
        if not 0.0 <= soc0 <= 1.0:
            raise InputError(f"soc_initial must be within [0, 1], got {soc0}")
        r[K.P_SOC0] = soc0
    return r, ci


def _pack_many(vehicles, socs, speed_initial_mps: float, masses=None) -> np.ndarray:
    """The kernel's parameter matrix (N, N_PARAMS) for N vehicles (see ``kernel.P_*``).

    The scalar parameters are gathered per vehicle into one list and converted at
    once; the efficiency-curve part (x, y and slopes, 3 * ETA_MAX_POINTS values) is
    built once per distinct curve (keyed by the curve's tuples) and broadcast.
    """
    n = len(vehicles)
    if masses is None:
        masses = [v.mass_kg for v in vehicles]
    curves: dict = {}
    heads = []
    cidx = []
    for v, mass, soc in zip(vehicles, masses, socs, strict=True):
        r, ci = _pack_head(v, mass, soc, speed_initial_mps, curves, isinstance(v, HybridTruck))
        heads.append(r)
        cidx.append(ci)
    P = np.zeros((n, K.N_PARAMS))
    P[:, :_HEAD] = heads
    if curves:
        blocks = np.zeros((len(curves), K.N_PARAMS - _HEAD))
        for (x, y), j in curves.items():
            b = blocks[j]
            nx = len(x)
            b[0:nx] = x
            b[K.P_ETA_Y - _HEAD:K.P_ETA_Y - _HEAD + len(y)] = y
            b[K.P_ETA_S - _HEAD:K.P_ETA_S - _HEAD + nx - 1] = np.diff(y) / np.diff(x)
        ci = np.asarray(cidx, dtype=np.intp)
        has = ci >= 0
        if has.all():
            P[:, _HEAD:] = blocks[ci]
        else:
            P[has, _HEAD:] = blocks[ci[has]]
    return P


def _cycle_arrays(cycle: OperatingCycle):
    """The kernels' cycle arguments: grid distances (segment lengths ``diff(distance_m)``, any
    grid), reference speed, sine and cosine of the road angle, freight mass change (Eq. 4)."""
    angle = np.arctan(cycle.grade)
    return (np.ascontiguousarray(cycle.distance_m, dtype=np.float64),
            np.ascontiguousarray(cycle.speed_ref_mps), np.sin(angle), np.cos(angle),
            cycle.mass_delta_profile_kg())


def _summary(vehicle, cycle: OperatingCycle, raw: np.ndarray, soc_initial=None) -> dict:
    return _summaries([vehicle], cycle, np.asarray(raw).reshape(1, -1), [soc_initial])[0]


_F = {name: i for i, name in enumerate(K.SUMMARY_FIELDS)}
#: a speed above the reference by more than this is warned about [m/s] (the kernel's
#: max_overspeed_mps is exactly 0 where the brakes hold the reference; a SUMO trajectory's
#: emergency stop may exceed the brakes' rate for a step: an assumption, 1 m/s = 3.6 km/h)
OVERSPEED_WARN_MPS = 1.0
_ENERGY_IDX = tuple((k, _F[v]) for k, v in ENERGY_TERMS.items())


#: summary fields that are None where the kernel's value is NaN (no stall, never empty)
OPTIONAL_FIELDS = ("stall_distance_m", "battery_empty_distance_m")
#: the flat energy-term columns of :func:`summary_columns`, in the order of ``energy_breakdown_j``
ENERGY_COLUMNS = tuple(f"energy_{k}_j" for k in ENERGY_TERMS)


def _attr(vehicles, get):
    return np.array([get(v) for v in vehicles], dtype=np.float64)


def summary_columns(vehicles, cycle: OperatingCycle, raw: np.ndarray, socs, masses=None, *,
                    stacklevel: int = 2) -> dict:
    """The summaries of N vehicles of one kind as columns, from the kernel's raw output.

    Parameters
    ----------
    vehicles : sequence of vehicles, all of one type
    cycle : OperatingCycle
    raw : numpy.ndarray
        The kernel's (N, N_SUMMARY) output (``kernel.SUMMARY_FIELDS``).
    socs : sequence
        Initial SoC per vehicle (None: the pack's ``soc_max``).
    masses : sequence of float, optional
        Initial mass per vehicle [kg] (default ``vehicle.mass_kg``).

    Returns
    -------
    dict of numpy.ndarray
        The keys of ``simulate(...).to_dict()`` in its order, ``energy_breakdown_j``
        flattened into :data:`ENERGY_COLUMNS` (last); one value per vehicle (float64,
        bool, or object for the names). :data:`OPTIONAL_FIELDS` are NaN where the
        dict has None. Same arithmetic as the dict, value for value.
    """
    raw = np.asarray(raw, dtype=np.float64).reshape(len(vehicles), -1)
    n = len(vehicles)
    v0 = vehicles[0]
    if masses is None:
        masses = [v.mass_kg for v in vehicles]

    def col(name):
        return np.ascontiguousarray(raw[:, _F[name]])

    dist = col("distance_driven_m")
    km = dist / 1000.0
    t_road = col("time_on_road_s")
    has_km = km > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        out = {
            "vehicle": np.array([v.name for v in vehicles], dtype=object),
            "kind": np.full(n, kind_of(v0), dtype=object),
            "cycle": np.full(n, cycle.name, dtype=object),
            "distance_m": dist,
            "route_length_m": np.full(n, float(cycle.length_m)),
            "time_on_road_s": t_road,
            "mean_speed_kmh": np.where(t_road > 0, 3.6 * dist / t_road, 0.0),
            "mass_initial_kg": np.asarray(masses, dtype=np.float64),
            "stalled": col("stalled") != 0.0,
            "stall_distance_m": col("stall_distance_m"),
            "max_speed_shortfall_mps": col("max_speed_shortfall_mps"),
            "max_overspeed_mps": col("max_overspeed_mps"),
        }
        if getattr(v0, "engine", None) is not None:
            fuel_kg = col("fuel_kg")
            fuel_l = fuel_kg / _attr(vehicles, lambda v: v.engine.fuel_density_kgpm3) * 1000.0
            out["fuel_kg"] = fuel_kg
            out["fuel_l"] = fuel_l
            out["fuel_l_per_100km"] = np.where(has_km, fuel_l / km * 100.0, 0.0)
            out["co2_kg"] = fuel_kg * _attr(vehicles, lambda v: v.engine.fuel_co2_kgpkg)
        else:
            for k in ("fuel_kg", "fuel_l", "fuel_l_per_100km", "co2_kg"):
                out[k] = np.zeros(n)
        if getattr(v0, "drive", None) is not None:
            cap = _attr(vehicles, lambda v: v.drive.energy_capacity_j)
            e_kwh = col("battery_energy_j") / 3.6e6
            thr = col("battery_throughput_j")
            out["electric_energy_kwh"] = e_kwh
            out["electric_energy_kwh_per_km"] = np.where(has_km, e_kwh / km, 0.0)
            out["regenerated_energy_kwh"] = col("regenerated_j") / 3.6e6
            out["soc_initial"] = np.array([v.drive.pack.soc_max if s is None else float(s)
                                           for v, s in zip(vehicles, socs, strict=True)], dtype=np.float64)
            out["soc_final"] = col("soc_final")
            out["soc_min"] = col("soc_min")
            out["soh_loss"] = soh_loss(thr, 0.0, cap,                                  # Eq. (33)
                                       _attr(vehicles, lambda v: v.drive.pack.cycle_life))
            out["battery_throughput_kwh"] = thr / 3.6e6
            out["battery_empty_distance_m"] = col("battery_empty_distance_m")
            if isinstance(v0, HybridTruck):
                out["ice_charging_kwh"] = col("ice_charging_j") / 3.6e6
                out["ice_below_threshold_s"] = col("ice_below_threshold_s")
    for (_, j), name in zip(_ENERGY_IDX, ENERGY_COLUMNS, strict=True):
        out[name] = np.ascontiguousarray(raw[:, j])
    over = float(np.max(out["max_overspeed_mps"])) if n else 0.0
    if over > OVERSPEED_WARN_MPS:
        warnings.warn(f"{cycle.name}: the brakes (brake_decel_max_mps2, Eq. 5) cannot hold the "
                      "reference speed (a steep downhill, or the reference slowing faster than "
                      "the brakes can): the truck runs faster than the reference, see "
                      "max_overspeed_mps in the summary", ModelWarning, stacklevel=stacklevel + 1)
    return out


def summary_records(columns: dict, tail=(), optional=OPTIONAL_FIELDS, ints=()) -> list:
    """One summary dict per row of :func:`summary_columns`-style columns.

    The keys in column order, ``energy_breakdown_j`` (from :data:`ENERGY_COLUMNS`)
    after the columns not named in ``tail`` and before those that are; values as
    Python numbers; the columns in ``optional`` give None for NaN, those in
    ``ints`` an int (or None for NaN).
    """
    energy = [c for c in ENERGY_COLUMNS if c in columns]
    terms = [c[len("energy_"):-len("_j")] for c in energy]
    head = [k for k in columns if k not in energy and k not in tail]
    tail = [k for k in tail if k in columns]
    isnan = math.isnan

    def values(k):
        vals = columns[k].tolist()
        if k in ints:
            return [None if isnan(x) else int(x) for x in vals]
        if k in optional:
            return [None if isnan(x) else x for x in vals]
        return vals

    heads = list(zip(*[values(k) for k in head], strict=True))
    tails = list(zip(*[values(k) for k in tail], strict=True)) if tail else [()] * len(heads)
    breakdowns = list(zip(*[columns[c].tolist() for c in energy], strict=True)) if energy \
        else [()] * len(heads)
    out = []
    for h, e, t in zip(heads, breakdowns, tails, strict=True):
        d = dict(zip(head, h, strict=True))
        d["energy_breakdown_j"] = dict(zip(terms, e, strict=True))
        d.update(zip(tail, t, strict=True))
        out.append(d)
    return out


def _summaries(vehicles, cycle: OperatingCycle, raw: np.ndarray, socs, masses=None) -> list:
    """The summary dict of each vehicle (row ``i`` of the kernel's raw output):
    :func:`summary_records` of :func:`summary_columns`."""
    return summary_records(summary_columns(vehicles, cycle, raw, socs, masses, stacklevel=3))


def _validate_many(vehicles, cycle, dmass):
    """:func:`_validate_pair` for every vehicle (same checks, same order, same errors),
    with the cycle's mass-delta profile ``dmass`` computed once."""
    low_delta = None
    for vehicle in vehicles:
        if not isinstance(vehicle, (ConventionalTruck, BatteryElectricTruck, HybridTruck)):
            raise InputError(f"not a vehicle: {type(vehicle).__name__}")
        if low_delta is None:
            if not isinstance(cycle, OperatingCycle):
                raise InputError(f"not an OperatingCycle: {type(cycle).__name__}")
            low_delta = float(np.min(dmass if dmass is not None
                                     else cycle.mass_delta_profile_kg()))
        mass = vehicle.mass_kg
        low = mass + low_delta
        if low < mass - vehicle.chassis.payload_kg - 1e-6:
            raise InputError(f"{cycle.source or cycle.name}: unloading removes more freight than "
                             f"{vehicle.name} carries (payload {vehicle.chassis.payload_kg:.0f} kg, "
                             f"mass would become {low:.0f} kg)")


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
    s, v_ref, sin_t, cos_t, dmass = _cycle_arrays(cycle)
    n = cycle.n_points
    tr = np.empty((n if trace else 0, K.N_TRACE))
    out = np.empty(K.N_SUMMARY)
    K.run_one(p, s, v_ref, sin_t, cos_t, dmass, enforce_soc_limits, trace, tr, out)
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
    return SimulationResult(frame, _summary(vehicle, cycle, out, soc_initial), vehicle=vehicle, cycle=cycle)


def simulate_many(vehicles, cycle: OperatingCycle, *, soc_initial=None,
                  enforce_soc_limits: bool = True, speed_initial_mps: float | None = None) -> pd.DataFrame:
    """Evaluate N configurations of one powertrain kind over one cycle in one compiled call.

    Runs in parallel over the machine's cores (numba ``prange``).

    Parameters
    ----------
    vehicles : sequence of vehicles, all of the same type
    cycle : OperatingCycle
    soc_initial : float or sequence of float, optional
        Initial SoC per vehicle (default each pack's ``soc_max``).
    enforce_soc_limits, speed_initial_mps
        As for :func:`simulate`.

    Returns
    -------
    pandas.DataFrame
        One row per vehicle, in the order given: the columns of
        ``simulate(...).summary`` (the flat figures; the energy breakdown is
        in :func:`summary_frame` of :func:`simulate_many_records`).
    """
    records = simulate_many_records(vehicles, cycle, soc_initial=soc_initial,
                                    enforce_soc_limits=enforce_soc_limits, speed_initial_mps=speed_initial_mps)
    return pd.DataFrame([{k: v for k, v in r.items() if not isinstance(v, (dict, list))} for r in records])


def simulate_many_records(vehicles, cycle: OperatingCycle, *, soc_initial=None,
                          enforce_soc_limits: bool = True, speed_initial_mps: float | None = None) -> list:
    """:func:`simulate_many` as one summary dict per vehicle (``SimulationResult.to_dict()`` of
    each; no DataFrame is built): :func:`summary_records` of :func:`simulate_many_columns`.

    Returns
    -------
    list of dict
    """
    return summary_records(simulate_many_columns(vehicles, cycle, soc_initial=soc_initial,
                                                 enforce_soc_limits=enforce_soc_limits,
                                                 speed_initial_mps=speed_initial_mps, _stacklevel=3))


def simulate_many_columns(vehicles, cycle: OperatingCycle, *, soc_initial=None,
                          enforce_soc_limits: bool = True, speed_initial_mps: float | None = None,
                          _stacklevel: int = 2) -> dict:
    """:func:`simulate_many` as columns (the batch's path: no dict, no DataFrame per vehicle).

    Returns
    -------
    dict of numpy.ndarray
        :func:`summary_columns`: one array of N values per summary key (the energy
        breakdown as ``energy_<term>_j``; NaN where a summary has None).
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
    arrays = None
    if vehicles and isinstance(vehicles[0], (ConventionalTruck, BatteryElectricTruck, HybridTruck)) \
            and isinstance(cycle, OperatingCycle):
        arrays = _cycle_arrays(cycle)           # once: its mass-delta profile serves the checks
    _validate_many(vehicles, cycle, None if arrays is None else arrays[4])
    v0 = float(cycle.speed_ref_mps[0]) if speed_initial_mps is None else float(speed_initial_mps)
    masses = [v.mass_kg for v in vehicles]
    params = _pack_many(vehicles, socs, v0, masses)
    raw = _run_batch_arrays(params, arrays, enforce_soc_limits)
    return summary_columns(vehicles, cycle, raw, socs, masses, stacklevel=_stacklevel + 1)


def _run_batch_arrays(params: np.ndarray, arrays, enforce_soc_limits: bool = True):
    s, v_ref, sin_t, cos_t, dmass = arrays
    # vectorised across vehicles; bit-identical to K.run_batch (tests/test_kernel_batch.py)
    return KB.run_batch_fast(np.ascontiguousarray(params), s, v_ref, sin_t, cos_t, dmass,
                             enforce_soc_limits)


def run_batch_raw(params: np.ndarray, cycle: OperatingCycle, enforce_soc_limits: bool = True):
    """The kernel's raw (N, N_SUMMARY) output for a packed parameter matrix."""
    return _run_batch_arrays(params, _cycle_arrays(cycle), enforce_soc_limits)


def summary_frame(summaries) -> pd.DataFrame:
    """Flatten summaries (``energy_breakdown_j`` -> ``energy_<term>_j`` columns)."""
    rows = []
    for s in summaries:
        row = {k: v for k, v in s.items() if not isinstance(v, (dict, list))}
        for term, value in s.get("energy_breakdown_j", {}).items():
            row[f"energy_{term}_j"] = value
        rows.append(row)
    return pd.DataFrame(rows)
