"""Batch sweeps: a TOML spec -> a grid of vehicle configurations x routes -> a Parquet dataset.

The spec format is documented in ``docs/batch.md`` (commented example:
``networks/sweep-example.toml``). In short: sources (SUMO scenarios and/or
cycle files), vehicles (presets or TOML files), a parameter ``[grid]`` of
dotted paths onto the vehicle dataclass fields (``drive.pack_count``,
``chassis.payload_kg``, ...) and a traffic mode.

Work units
----------
* ``static`` (traffic ``none``, and every cycle file): all configurations of
  one base vehicle on one route go through
  :func:`vehicle_model.mission.simulate_mission_many` (routes with nodes) or
  :func:`vehicle_model.simulate.simulate_many` (node-less cycles) in chunks of
  ``chunk_size`` configurations: one compiled, parallel call per leg.
* ``replay``: one SUMO run of the scenario per chunk (the realised speed does
  not depend on the truck's powertrain), then every configuration on the
  replayed cycle as above.
* ``coupled``: one SUMO run per configuration (the powertrain acts on the
  traffic).

Units run in local processes (:class:`concurrent.futures.ProcessPoolExecutor`,
``spawn`` context; libsumo allows one simulation per process and a worker runs
one unit at a time) or on dask.distributed (:class:`distributed.LocalCluster`
or a scheduler address). With several workers each worker's numba pool is
limited (``NUMBA_NUM_THREADS``) to ``cores // workers`` threads. With one
worker and no dask the units run in this process (numba uses every core).

Results and resuming
--------------------
Every completed unit is written as ``OUTDIR/results/part-<unit_id>.parquet``
(atomically: a temporary file renamed), one row per case with a ``case_id``
that hashes the source, the truck, the full base vehicle, the configuration,
the traffic mode, the start SoC, the grid step and (traffic) the seed. On
start the ids already stored are skipped, so an interrupted batch resumes
where it stopped. A case that fails (invalid configuration, broken scenario,
SUMO error, ...) is a row with its ``error``; the others complete.

This module imports :mod:`vehicle_model` lazily (inside functions) so that a
spawned worker can set ``NUMBA_NUM_THREADS`` before numba is imported.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import time
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["BatchSpec", "GridAxis", "BatchReport", "load_spec", "parse_spec", "apply_config",
           "plan_batch", "run_batch", "read_results", "pareto_front", "TRAFFIC_MODES",
           "DEFAULT_OBJECTIVES", "OBJECTIVES"]

TRAFFIC_MODES = ("none", "replay", "coupled")
#: objectives of the Pareto front by default (all minimised)
DEFAULT_OBJECTIVES = ("energy_kwh_per_km", "trip_time_s", "battery_mass_kg")
#: result columns that may be objectives (all minimised)
OBJECTIVES = ("energy_kwh_per_km", "trip_time_s", "battery_mass_kg", "battery_kwh", "fuel_l_per_100km",
              "electric_energy_kwh_per_km", "charging_time_s", "soh_loss", "co2_kg", "mass_initial_kg",
              "time_on_road_s")
_SPEC_KEYS = {"name", "scenarios", "cycles", "vehicles", "traffic", "grid", "chunk_size", "soc_initial",
              "step_m", "seed", "objectives"}
_DEFAULT_CHUNK = 500
#: columns that describe a case (not figures)
ID_COLUMNS = ("case_id", "unit_id", "source", "source_kind", "truck", "vehicle", "kind", "traffic",
              "error")


def _input_error(msg: str) -> Exception:
    from vehicle_model.errors import InputError

    return InputError(msg)


# --------------------------------------------------------------------------- spec
@dataclass(frozen=True)
class GridAxis:
    """One axis of the parameter grid.

    Parameters
    ----------
    path : str
        Dotted path onto the vehicle's dataclass fields, e.g. ``drive.pack_count``.
    values : tuple
        The values, typed like the field (``int`` or ``float``).
    """

    path: str
    values: tuple


@dataclass(frozen=True)
class BatchSpec:
    """A parsed, validated batch spec (see ``docs/batch.md``).

    Parameters
    ----------
    path : pathlib.Path or None
        The spec file (relative paths in it are relative to its folder).
    name : str
    scenarios, cycles : tuple of pathlib.Path
        SUMO ``.sumocfg`` files and ``.vdri``/``.csv`` cycle files.
    vehicles : tuple of str
        Preset names or TOML paths (resolved); for scenarios: when given, every
        ``vClass="truck"`` vehicle is evaluated with each of them, else the
        scenario's own vType models.
    traffic : str
        ``none``, ``replay`` or ``coupled`` (scenarios only; cycles are static).
    grid : tuple of GridAxis
    chunk_size : int
        Configurations per work unit.
    soc_initial : float or None
        Start SoC for every electric truck [-] (None: the scenario's
        ``truck_energy.soc_initial``, else the pack's ``soc_max``).
    step_m : float
        Distance step of the cycles [m].
    seed : int
        SUMO seed of traffic runs.
    objectives : tuple of str
        Pareto objectives (minimised).
    """

    path: Path | None
    name: str
    scenarios: tuple
    cycles: tuple
    vehicles: tuple
    traffic: str
    grid: tuple
    chunk_size: int = _DEFAULT_CHUNK
    soc_initial: float | None = None
    step_m: float = 10.0
    seed: int = 42
    objectives: tuple = DEFAULT_OBJECTIVES

    @property
    def n_configurations(self) -> int:
        """Size of the full Cartesian grid."""
        return math.prod(len(a.values) for a in self.grid)


def _vehicle_classes():
    from vehicle_model.params import VEHICLE_TYPES

    return tuple(VEHICLE_TYPES.values())


def _leaf_type(path: str, where: str):
    """The field type (``int`` or ``float``) at a dotted path; InputError if no such field."""
    parts = path.split(".")
    if len(parts) < 2 or not all(parts):
        raise _input_error(f"{where}: grid key {path!r}: expected a dotted path onto a vehicle "
                           "component, e.g. drive.pack_count or chassis.payload_kg")
    roots = {}
    for cls in _vehicle_classes():
        for f in dataclasses.fields(cls):
            hint = typing.get_type_hints(cls).get(f.name)
            if dataclasses.is_dataclass(hint):
                roots[f.name] = hint
    if parts[0] not in roots:
        raise _input_error(f"{where}: grid key {path!r}: unknown component {parts[0]!r} "
                           f"(known: {', '.join(sorted(roots))})")
    cls = roots[parts[0]]
    for i, name in enumerate(parts[1:], start=1):
        hints = typing.get_type_hints(cls)
        names = [f.name for f in dataclasses.fields(cls)]
        if name not in names:
            raise _input_error(f"{where}: grid key {path!r}: {cls.__name__} has no field {name!r} "
                               f"(fields: {', '.join(names)})")
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            if i == len(parts) - 1:
                raise _input_error(f"{where}: grid key {path!r} is a component; give one of its "
                                   f"fields ({', '.join(f.name for f in dataclasses.fields(hint))})")
            cls = hint
            continue
        if i != len(parts) - 1:
            raise _input_error(f"{where}: grid key {path!r}: {cls.__name__}.{name} is not a component")
        if hint not in (int, float):
            raise _input_error(f"{where}: grid key {path!r}: {cls.__name__}.{name} is a {hint}; only "
                               "numeric fields can be swept")
        return hint
    raise AssertionError(path)  # pragma: no cover


def _axis_values(path: str, raw, typ, where: str) -> tuple:
    label = f"{where}: grid {path}"

    def number(x):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise _input_error(f"{label}: {x!r} is not a number")
        if typ is int:
            if isinstance(x, float) and not x.is_integer():
                raise _input_error(f"{label}: {x!r} is not an integer (the field is an int)")
            return int(x)
        if not math.isfinite(x):
            raise _input_error(f"{label}: {x!r} is not finite")
        return float(x)

    if isinstance(raw, list):
        values = tuple(number(x) for x in raw)
    elif isinstance(raw, dict):
        unknown = sorted(set(raw) - {"from", "to", "step", "num"})
        if unknown:
            raise _input_error(f"{label}: unknown key(s) {', '.join(unknown)} (a range is "
                               "{from=, to=, step=} or {from=, to=, num=})")
        if "from" not in raw or "to" not in raw:
            raise _input_error(f"{label}: a range needs 'from' and 'to'")
        if "step" in raw and "num" in raw:
            raise _input_error(f"{label}: give 'step' or 'num', not both")
        lo, hi = number(raw["from"]), number(raw["to"])
        if hi < lo:
            raise _input_error(f"{label}: 'to' ({hi}) is below 'from' ({lo})")
        if "num" in raw:
            num = raw["num"]
            if isinstance(num, bool) or not isinstance(num, int) or num < 1:
                raise _input_error(f"{label}: 'num' must be an integer >= 1, got {num!r}")
            grid = np.linspace(lo, hi, num) if num > 1 else np.array([lo])
            values = tuple(number(round(float(x)) if typ is int else float(x)) for x in grid)
        else:
            step = number(raw.get("step", 1))
            if not step > 0:
                raise _input_error(f"{label}: 'step' must be > 0, got {step}")
            n = int(math.floor((hi - lo) / step + 1e-9)) + 1
            if n > 1_000_000:
                raise _input_error(f"{label}: {n} values; use a coarser step")
            values = tuple(number(lo + k * step if typ is int else float(lo + k * step)) for k in range(n))
    else:
        raise _input_error(f"{label}: expected a list of values or a range table "
                           "{from=, to=, step=}, got {raw!r}")
    if not values:
        raise _input_error(f"{label}: no values (empty grid axis)")
    if len(set(values)) != len(values):
        raise _input_error(f"{label}: repeated values {list(values)}")
    return values


def parse_spec(data: dict, base_dir=None, where: str = "<spec>") -> BatchSpec:
    """Validate the parsed TOML structure of a batch spec.

    Parameters
    ----------
    data : dict
        The parsed TOML.
    base_dir : path, optional
        Folder that relative paths are relative to (the spec's folder).
    where : str
        Name for messages (the spec path).

    Returns
    -------
    BatchSpec

    Raises
    ------
    InputError
        Unknown keys, an empty or invalid grid, missing files, unknown
        presets, bad types: one line naming the key.
    """
    from vehicle_model.vehicle_io import resolve_vehicle

    base = Path(base_dir) if base_dir is not None else Path.cwd()
    unknown = sorted(set(data) - _SPEC_KEYS)
    if unknown:
        raise _input_error(f"{where}: unknown key(s) {', '.join(unknown)} "
                           f"(known: {', '.join(sorted(_SPEC_KEYS))})")

    def str_list(key):
        value = data.get(key, [])
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            raise _input_error(f"{where}: {key} must be a list of strings")
        return value

    def path_list(key, suffixes):
        out = []
        for v in str_list(key):
            p = Path(v) if Path(v).is_absolute() else base / v
            if not any(p.name.endswith(s) for s in suffixes):
                raise _input_error(f"{where}: {key}: {v!r} is not a {' / '.join(suffixes)} file")
            if not p.is_file():
                raise _input_error(f"{where}: {key}: {v!r}: no such file ({p})")
            out.append(p)
        return tuple(out)

    scenarios = path_list("scenarios", (".sumocfg",))
    cycles = path_list("cycles", (".vdri", ".csv"))
    if not scenarios and not cycles:
        raise _input_error(f"{where}: nothing to evaluate: give scenarios = [\"x.sumocfg\"] and/or "
                           "cycles = [\"x.vdri\"]")
    vehicles = []
    for v in str_list("vehicles"):
        spec = str(base / v) if v.endswith(".toml") and not Path(v).is_absolute() else v
        try:
            resolve_vehicle(spec)
        except Exception as exc:
            raise _input_error(f"{where}: vehicles: {v!r}: {exc}") from None
        vehicles.append(spec)
    if cycles and not vehicles:
        raise _input_error(f"{where}: cycles need vehicles = [\"PRESET\" | \"file.toml\", ...]")
    traffic = data.get("traffic", "none")
    if traffic not in TRAFFIC_MODES:
        raise _input_error(f"{where}: traffic must be one of {', '.join(TRAFFIC_MODES)}, got {traffic!r}")
    if traffic != "none" and not scenarios:
        raise _input_error(f"{where}: traffic {traffic!r} needs SUMO scenarios (cycle files are static)")
    grid_raw = data.get("grid")
    if grid_raw is None or (isinstance(grid_raw, dict) and not grid_raw):
        raise _input_error(f"{where}: empty grid: give a [grid] table, e.g. "
                           "\"drive.pack_count\" = {from = 6, to = 16}")
    if not isinstance(grid_raw, dict):
        raise _input_error(f"{where}: grid must be a table of dotted paths")
    grid = []
    flat = _flatten_grid(grid_raw)
    for path, raw in flat.items():
        typ = _leaf_type(path, where)
        grid.append(GridAxis(path, _axis_values(path, raw, typ, where)))
    chunk = data.get("chunk_size", _DEFAULT_CHUNK)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise _input_error(f"{where}: chunk_size must be an integer >= 1, got {chunk!r}")
    soc = data.get("soc_initial")
    if soc is not None and (isinstance(soc, bool) or not isinstance(soc, (int, float)) or not 0 <= soc <= 1):
        raise _input_error(f"{where}: soc_initial must be a number within [0, 1], got {soc!r}")
    step = data.get("step_m", 10.0)
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not step > 0:
        raise _input_error(f"{where}: step_m must be a number > 0, got {step!r}")
    seed = data.get("seed", 42)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise _input_error(f"{where}: seed must be an integer, got {seed!r}")
    objectives = tuple(str_list("objectives")) if "objectives" in data else DEFAULT_OBJECTIVES
    bad = [o for o in objectives if o not in OBJECTIVES]
    if bad or not objectives:
        raise _input_error(f"{where}: objectives: unknown {', '.join(bad) or '(none given)'} "
                           f"(choose from {', '.join(OBJECTIVES)})")
    name = data.get("name", Path(where).stem if where != "<spec>" else "batch")
    if not isinstance(name, str):
        raise _input_error(f"{where}: name must be a string")
    return BatchSpec(path=Path(where) if where != "<spec>" else None, name=name, scenarios=scenarios,
                     cycles=cycles, vehicles=tuple(vehicles), traffic=traffic, grid=tuple(grid),
                     chunk_size=chunk, soc_initial=None if soc is None else float(soc),
                     step_m=float(step), seed=seed, objectives=objectives)


def _flatten_grid(raw: dict, prefix: str = "") -> dict:
    """``{"drive": {"pack_count": [..]}}`` and ``{"drive.pack_count": [..]}`` -> dotted keys.

    A table with ``from``/``to`` is a range (a leaf), any other table nests.
    """
    out = {}
    for k, v in raw.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and not ({"from", "to", "step", "num"} & set(v)):
            if not v:
                raise _input_error(f"grid: {key}: empty table")
            out.update(_flatten_grid(v, key + "."))
        else:
            out[key] = v
    return out


def load_spec(path) -> BatchSpec:
    """Read and validate a batch spec TOML file (see :func:`parse_spec`)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise _input_error(f"{p}: cannot read batch spec ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _input_error(f"{p}: not valid TOML ({exc})") from None
    return parse_spec(data, p.parent, str(p))


# --------------------------------------------------------------------------- configurations
def _applicable(vehicle, path: str) -> bool:
    obj = vehicle
    for name in path.split("."):
        if not dataclasses.is_dataclass(obj) or name not in {f.name for f in dataclasses.fields(obj)}:
            return False
        obj = getattr(obj, name)
    return True


def apply_config(vehicle, config: dict):
    """The vehicle with ``config`` (dotted path -> value) applied by :func:`dataclasses.replace`.

    All changes of one component are applied in one ``replace`` (so e.g.
    ``engine.power_min_w`` and ``engine.power_max_w`` are validated together).

    Raises
    ------
    InputError
        The dataclasses' own validation message (e.g. ``ElectricDrive.pack_count:
        must be an integer >= 1``).
    """
    tree: dict = {}
    for path, value in config.items():
        node = tree
        parts = path.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value

    def build(obj, changes):
        kw = {k: (build(getattr(obj, k), v) if isinstance(v, dict) else v) for k, v in changes.items()}
        return dataclasses.replace(obj, **kw)

    return build(vehicle, tree)


def _configurations(vehicle, grid) -> list[dict]:
    """The Cartesian product of the grid axes that apply to this vehicle (at least ``{}``)."""
    axes = [a for a in grid if _applicable(vehicle, a.path)]
    return [dict(zip([a.path for a in axes], combo, strict=True))
            for combo in itertools.product(*[a.values for a in axes])]


def _digest(obj) -> str:
    return hashlib.sha1(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def _vehicle_digest(vehicle) -> str:
    from vehicle_model.vehicle_io import vehicle_to_dict

    return None if vehicle is None else _digest(vehicle_to_dict(vehicle))


# --------------------------------------------------------------------------- plan
@dataclass
class WorkUnit:
    """One task: ``kind`` is ``static``, ``replay``, ``coupled`` or ``error``.

    ``items`` is a list of dicts ``{case_id, truck, vehicle (base), config, soc_initial}``;
    ``cycle`` (static) or ``scenario`` (traffic) says where they run.
    """

    unit_id: str
    kind: str
    source: str
    source_kind: str
    traffic: str
    items: list
    cycle: object = None
    scenario: str | None = None
    mission: bool = True
    error: str | None = None
    seed: int = 42
    step_m: float = 10.0

    @property
    def case_ids(self) -> list[str]:
        return [it["case_id"] for it in self.items]


@dataclass
class BatchPlan:
    """All work units of a spec, and the case ids in spec order."""

    spec: BatchSpec
    units: list
    case_ids: list = field(default_factory=list)


def _display(p: Path, spec: BatchSpec) -> str:
    """The path relative to the spec's folder (or the working folder) when inside it, else absolute."""
    p = Path(p).resolve()
    for base in ([spec.path.parent.resolve()] if spec.path is not None else []) + [Path.cwd().resolve()]:
        try:
            return str(p.relative_to(base))
        except ValueError:
            continue
    return str(p)


def _chunks(seq, n):
    for i in range(0, len(seq), n):
        yield seq[i:i + n]


def plan_batch(spec: BatchSpec) -> BatchPlan:
    """Load the sources and cut the cases into work units (see module docstring).

    A scenario that cannot be loaded, or a truck whose case has an error, gives
    an ``error`` unit: its cases are recorded as failed with that message.
    """
    import warnings

    from sumo_bridge.scenario import load_scenario
    from vehicle_model.cycle import OperatingCycle
    from vehicle_model.errors import InputError
    from vehicle_model.vehicle_io import resolve_vehicle

    units: list[WorkUnit] = []
    case_ids: list[str] = []
    soc_spec = spec.soc_initial
    base_vehicles = {v: resolve_vehicle(v) for v in spec.vehicles}

    def case(src_key, truck, vehicle, config, soc, mode):
        cid = _digest({"source": src_key, "truck": truck, "vehicle": _vehicle_digest(vehicle),
                       "config": config, "traffic": mode, "soc_initial": soc, "step_m": spec.step_m,
                       "seed": spec.seed if mode != "none" else None})[:20]
        case_ids.append(cid)
        return {"case_id": cid, "truck": truck, "vehicle": vehicle, "config": config, "soc_initial": soc}

    def add(kind, source, source_kind, mode, items, **kw):
        for chunk in _chunks(items, spec.chunk_size if kind != "coupled" else 1):
            uid = _digest([it["case_id"] for it in chunk])[:16]
            units.append(WorkUnit(uid, kind, source, source_kind, mode, list(chunk), seed=spec.seed,
                                  step_m=spec.step_m, **kw))

    # cycle files: static, every vehicle
    for path in spec.cycles:
        src = _display(path, spec)
        key = str(path.resolve())
        try:
            cycle = OperatingCycle.from_file(path, step_m=spec.step_m)
            err = None
        except InputError as exc:
            cycle, err = None, str(exc)
        label = path.stem
        for veh in base_vehicles.values():
            items = [case(key, label, veh, cfg, soc_spec, "none") for cfg in _configurations(veh, spec.grid)]
            if err is not None:
                add("error", src, "cycle", "none", items, error=err)
            else:
                add("static", src, "cycle", "none", items, cycle=cycle, mission=bool(cycle.nodes))

    # scenarios
    for path in spec.scenarios:
        src = _display(path, spec)
        key = str(path.resolve())
        overrides = list(spec.vehicles) or [None]
        for vspec in overrides:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    scn = load_scenario(configuration_file=path, vehicle=vspec, step_m=spec.step_m)
                trucks, err = scn.trucks, None
            except InputError as exc:
                trucks, err = (), str(exc)
            if err is not None:
                veh = base_vehicles.get(vspec)
                cfgs = _configurations(veh, spec.grid) if veh is not None else [{}]
                items = [case(key, "*", veh, cfg, soc_spec, spec.traffic) for cfg in cfgs]
                add("error", src, "scenario", spec.traffic, items, error=err)
                continue
            if spec.traffic == "none":
                for tc in trucks:
                    soc = soc_spec if soc_spec is not None else tc.soc_initial
                    if tc.vehicle is None:
                        items = [case(key, tc.id, None, {}, soc, "none")]
                        add("error", src, "scenario", "none", items, error=tc.error)
                        continue
                    items = [case(key, tc.id, tc.vehicle, cfg, soc, "none")
                             for cfg in _configurations(tc.vehicle, spec.grid)]
                    if tc.error is not None:
                        add("error", src, "scenario", "none", items, error=tc.error)
                    else:
                        add("static", src, "scenario", "none", items, cycle=tc.cycle,
                            mission=bool(tc.cycle.nodes))
                continue
            # traffic: a unit covers all trucks of the scenario for a chunk of configurations
            per_truck = []
            for tc in trucks:
                soc = soc_spec if soc_spec is not None else tc.soc_initial
                cfgs = _configurations(tc.vehicle, spec.grid) if tc.vehicle is not None else [{}]
                items = [case(key, tc.id, tc.vehicle, cfg, soc, spec.traffic) for cfg in cfgs]
                if tc.error is not None or tc.vehicle is None:
                    add("error", src, "scenario", spec.traffic, items, error=tc.error)
                else:
                    per_truck.append(items)
            if not per_truck:
                continue
            size = spec.chunk_size if spec.traffic == "replay" else 1
            n_cfg = max(len(t) for t in per_truck)
            for i0 in range(0, n_cfg, size):
                chunk = [it for t in per_truck for it in t[i0:i0 + size]]
                uid = _digest([it["case_id"] for it in chunk])[:16]
                units.append(WorkUnit(uid, spec.traffic, src, "scenario", spec.traffic, chunk,
                                      scenario=str(path), seed=spec.seed, step_m=spec.step_m))
    return BatchPlan(spec, units, case_ids)


# --------------------------------------------------------------------------- evaluation (workers)
def _init_worker(numba_threads: int | None) -> None:
    """Process-pool initializer: limit numba's pool before numba is imported."""
    if numba_threads:
        os.environ["NUMBA_NUM_THREADS"] = str(int(numba_threads))


def _limit_threads(numba_threads: int | None) -> None:
    if not numba_threads:
        return
    import numba

    numba.set_num_threads(max(1, min(int(numba_threads), numba.config.NUMBA_NUM_THREADS)))


def _row_base(unit: WorkUnit, item: dict) -> dict:
    from vehicle_model.params import kind_of

    veh = item["vehicle"]
    row = {"case_id": item["case_id"], "unit_id": unit.unit_id, "source": unit.source,
           "source_kind": unit.source_kind, "truck": item["truck"],
           "vehicle": veh.name if veh is not None else None,
           "kind": kind_of(veh) if veh is not None else None, "traffic": unit.traffic, "error": None}
    for path, value in item["config"].items():
        row[path] = value
    return row


def _figures(summary: dict, vehicle, mission: bool) -> dict:
    """Flat figures of one summary, plus the derived trade-off columns."""
    from vehicle_model.simulate import summary_frame

    s = dict(summary)
    nodes = s.pop("nodes", None)
    flat = summary_frame([s]).iloc[0].to_dict()
    for k in ("vehicle", "kind"):
        flat.pop(k, None)
    if not mission:
        flat["trip_time_s"] = flat["time_on_road_s"]
        flat["dwell_time_s"] = 0.0
        flat["charging_time_s"] = 0.0
        empty = flat.get("battery_empty_distance_m")
        flat["feasible"] = bool(not flat["stalled"] and (empty is None or pd.isna(empty)
                                                         or getattr(vehicle, "engine", None) is not None))
        flat["n_nodes"] = 0
    km = flat["distance_m"] / 1000.0
    fuel_kwh = flat.get("energy_fuel_j", 0.0) / 3.6e6
    elec_kwh = flat.get("electric_energy_kwh", 0.0) or 0.0
    flat["energy_kwh"] = fuel_kwh + elec_kwh
    flat["energy_kwh_per_km"] = flat["energy_kwh"] / km if km > 0 else math.nan
    drive = getattr(vehicle, "drive", None)
    flat["battery_kwh"] = drive.energy_capacity_j / 3.6e6 if drive is not None else 0.0
    flat["battery_mass_kg"] = drive.pack_count * drive.pack.mass_kg if drive is not None else 0.0
    flat["nodes_json"] = json.dumps(nodes) if nodes is not None else None
    flat["feasible"] = bool(flat["feasible"])
    return flat


def _evaluate_many(vehicles, cycle, socs, mission: bool) -> list:
    """Summaries of vehicles of one kind; on an InputError of the batch, one by one.

    Returns a list of (summary or None, error or None).
    """
    from vehicle_model.errors import InputError
    from vehicle_model.mission import simulate_mission_many
    from vehicle_model.simulate import simulate_many

    fn = simulate_mission_many if mission else simulate_many
    try:
        return [(s, None) for s in fn(vehicles, cycle, soc_initial=list(socs))]
    except InputError:
        if len(vehicles) == 1:
            raise
    out = []
    for v, s in zip(vehicles, socs, strict=True):
        try:
            out.append((fn([v], cycle, soc_initial=[s])[0], None))
        except InputError as exc:
            out.append((None, str(exc)))
    return out


def _evaluate_items(unit: WorkUnit, items: list, cycle, mission: bool) -> list[dict]:
    """Rows for items (configs of one or more base vehicles) on one cycle."""
    from vehicle_model.errors import InputError

    rows, ok = [], []
    for it in items:
        row = _row_base(unit, it)
        try:
            veh = apply_config(it["vehicle"], it["config"])
        except (InputError, TypeError, ValueError) as exc:
            row["error"] = f"invalid configuration: {exc}"
            rows.append(row)
            continue
        rows.append(row)
        ok.append((row, veh, it["soc_initial"]))
    # one compiled call per powertrain type (all items of a static unit share one base vehicle)
    by_type: dict = {}
    for entry in ok:
        by_type.setdefault(type(entry[1]), []).append(entry)
    for entries in by_type.values():
        vehicles = [e[1] for e in entries]
        socs = [e[2] for e in entries]
        try:
            results = _evaluate_many(vehicles, cycle, socs, mission)
        except InputError as exc:
            results = [(None, str(exc))] * len(entries)
        for (row, veh, _), (summary, err) in zip(entries, results, strict=True):
            if err is not None:
                row["error"] = err
            else:
                row.update(_figures(summary, veh, mission))
    return rows


_SUMO_LOCK = None


def _sumo_lock():
    """One libsumo simulation per process: serialise traffic units of one process."""
    global _SUMO_LOCK
    if _SUMO_LOCK is None:
        import threading

        _SUMO_LOCK = threading.Lock()
    return _SUMO_LOCK


def _run_traffic_unit(unit: WorkUnit) -> list[dict]:
    from sumo_bridge.traffic import run_traffic
    from vehicle_model.errors import InputError

    rows = []
    trucks: dict = {}
    for it in unit.items:
        trucks.setdefault(it["truck"], []).append(it)
    vehicles, socs, ids = {}, {}, []
    bad = {}
    for tid, its in trucks.items():
        socs[tid] = its[0]["soc_initial"]
        if unit.kind == "coupled":
            try:
                vehicles[tid] = apply_config(its[0]["vehicle"], its[0]["config"])
            except (InputError, TypeError, ValueError) as exc:
                bad[tid] = f"invalid configuration: {exc}"
                continue
        else:
            vehicles[tid] = its[0]["vehicle"]
        ids.append(tid)
    runs, run_err = {}, None
    if ids:
        try:
            with _sumo_lock():
                runs = run_traffic(unit.scenario, ids, mode=unit.kind, seed=unit.seed, vehicles=vehicles,
                                   soc_initial=socs, step_m=unit.step_m)
        except InputError as exc:
            run_err = str(exc)
    for tid, its in trucks.items():
        if tid in bad or run_err is not None:
            for it in its:
                row = _row_base(unit, it)
                row["error"] = bad.get(tid) or run_err
                rows.append(row)
            continue
        run = runs.get(tid)
        if run is None or not run.ok or run.cycle is None:
            msg = (run.error if run is not None else None) or f"{tid}: no traffic result"
            for it in its:
                row = _row_base(unit, it)
                row["error"] = f"traffic {unit.kind}: {run.status if run else 'missing'}: {msg}"
                rows.append(row)
            continue
        out = _evaluate_items(unit, its, run.cycle, mission=True)
        wait = run.wait_time_s
        for row in out:
            row["sumo_trip_time_s"] = float(run.arrival_s - run.depart_s)
            row["traffic_wait_time_s"] = wait
            row["traffic_waits"] = len(run.waits)
        rows.extend(out)
    return rows


def run_unit(unit: WorkUnit, numba_threads: int | None = None) -> pd.DataFrame:
    """Evaluate one work unit (the function workers run); never raises for a case's error.

    Parameters
    ----------
    unit : WorkUnit
    numba_threads : int, optional
        Limit numba's parallel threads in this process (several workers).

    Returns
    -------
    pandas.DataFrame
        One row per case of the unit (``error`` set for failed cases).
    """
    _limit_threads(numba_threads)
    if unit.kind == "error":
        rows = []
        for it in unit.items:
            row = _row_base(unit, it)
            row["error"] = unit.error
            rows.append(row)
    elif unit.kind == "static":
        rows = _evaluate_items(unit, unit.items, unit.cycle, unit.mission)
    else:
        rows = _run_traffic_unit(unit)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------- storage
def _results_dir(outdir) -> Path:
    return Path(outdir) / "results"


def stored_case_ids(outdir) -> set:
    """The case ids already in ``OUTDIR/results/part-*.parquet``."""
    import pyarrow.parquet as pq

    d = _results_dir(outdir)
    ids: set = set()
    if not d.is_dir():
        return ids
    for f in sorted(d.glob("part-*.parquet")):
        try:
            ids.update(pq.read_table(f, columns=["case_id"]).column("case_id").to_pylist())
        except Exception:  # noqa: BLE001 - an unreadable part is recomputed
            f.unlink(missing_ok=True)
    return ids


def _write_part(outdir, unit_id: str, frame: pd.DataFrame) -> Path:
    d = _results_dir(outdir)
    d.mkdir(parents=True, exist_ok=True)
    final = d / f"part-{unit_id}.parquet"
    tmp = d / f".part-{unit_id}.parquet.tmp"
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, final)
    return final


def read_results(outdir, case_ids=None) -> pd.DataFrame:
    """All stored rows (optionally only ``case_ids``), one per case id.

    The parts may have different columns (e.g. a part of failed cases only);
    they are concatenated by name.
    """
    d = _results_dir(outdir)
    files = sorted(d.glob("part-*.parquet")) if d.is_dir() else []
    frames = [pd.read_parquet(f) for f in files]
    frames = [f for f in frames if len(f)]
    if not frames:
        return pd.DataFrame(columns=list(ID_COLUMNS))
    with _quiet_concat():
        df = pd.concat(frames, ignore_index=True, sort=False)
    df = df.drop_duplicates("case_id", keep="last")
    if case_ids is not None:
        order = {c: i for i, c in enumerate(case_ids)}
        df = df[df["case_id"].isin(order)].copy()
        df["_order"] = df["case_id"].map(order)
        df = df.sort_values("_order").drop(columns="_order")
    return df.reset_index(drop=True)


class _quiet_concat:
    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", FutureWarning)

    def __exit__(self, *exc):
        return self._w.__exit__(*exc)


# --------------------------------------------------------------------------- pareto and plot
def pareto_front(frame: pd.DataFrame, objectives=DEFAULT_OBJECTIVES) -> pd.DataFrame:
    """Non-dominated feasible configurations per (source, truck, vehicle, traffic), all objectives minimised.

    A row is dominated when another row of its group is no worse in every
    objective and better in one. Failed and infeasible cases never enter.
    """
    if frame.empty or "feasible" not in frame:
        return frame.iloc[0:0]
    ok = frame[frame["error"].isna() & frame["feasible"].fillna(False).astype(bool)]
    keep = []
    for _, g in ok.groupby(["source", "truck", "vehicle", "traffic"], sort=False, dropna=False):
        x = g[list(objectives)].to_numpy(dtype=float)
        x = np.where(np.isnan(x), np.inf, x)
        n = len(x)
        dominated = np.zeros(n, dtype=bool)
        for i in range(n):
            if dominated[i]:
                continue
            le = np.all(x <= x[i], axis=1)
            lt = np.any(x < x[i], axis=1)
            if np.any(le & lt):
                dominated[i] = True
        keep.extend(g.index[~dominated])
    return frame.loc[keep]


def plot_tradeoff(frame: pd.DataFrame, pareto: pd.DataFrame, path) -> Path:
    """PNG: energy per km against battery mass and against trip time; feasible o, infeasible x."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = frame[frame["error"].isna()] if "error" in frame else frame
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    groups = list(ok.groupby(["source", "truck", "vehicle", "traffic"], sort=False, dropna=False))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, xcol, xlabel in ((axes[0], "battery_mass_kg", "battery mass [kg]"),
                             (axes[1], "trip_time_s", "trip time [h]")):
        for gi, (key, g) in enumerate(groups):
            if "energy_kwh_per_km" not in g:
                continue
            c = colors[gi % len(colors)]
            scale = 1 / 3600.0 if xcol == "trip_time_s" else 1.0
            feas = g["feasible"].fillna(False).astype(bool)
            label = f"{key[1]} ({key[2]}, {key[3]})"
            ax.scatter(g.loc[feas, xcol] * scale, g.loc[feas, "energy_kwh_per_km"], s=12, marker="o",
                       color=c, alpha=0.6, label=f"{label} feasible")
            if (~feas).any():
                ax.scatter(g.loc[~feas, xcol] * scale, g.loc[~feas, "energy_kwh_per_km"], s=14, marker="x",
                           color=c, alpha=0.5, label=f"{label} infeasible")
            pg = pareto[pareto.index.isin(g.index)]
            if len(pg):
                ax.scatter(pg[xcol] * scale, pg["energy_kwh_per_km"], s=40, facecolors="none",
                           edgecolors="k", linewidths=1.0)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("energy [kWh/km] (fuel LHV + battery)")
        ax.grid(alpha=0.3)
    axes[1].scatter([], [], s=40, facecolors="none", edgecolors="k", label="Pareto-optimal")
    axes[1].legend(fontsize=7, loc="best")
    fig.suptitle("batch trade-off")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- executors
class _InlineExecutor:
    """Runs units in this process, in order (one worker, no dask)."""

    def run(self, units, numba_threads):
        for u in units:
            try:
                yield u, run_unit(u, None), None
            except Exception as exc:  # noqa: BLE001 - recorded as the unit's error
                yield u, None, f"{type(exc).__name__}: {exc}"

    def close(self):
        pass


class _PoolExecutor:
    def __init__(self, workers: int, numba_threads: int | None):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_init_worker, initargs=(numba_threads,))

    def run(self, units, numba_threads):
        from concurrent.futures import as_completed

        futs = {self.pool.submit(run_unit, u, numba_threads): u for u in units}
        for f in as_completed(futs):
            u = futs[f]
            try:
                yield u, f.result(), None
            except Exception as exc:  # noqa: BLE001 - e.g. a worker died
                yield u, None, f"{type(exc).__name__}: {exc}"

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)


class _DaskExecutor:
    def __init__(self, address: str | None, workers: int, numba_threads: int | None, timeout_s: float):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise _input_error("dask.distributed is not installed (pip install 'sumo-truck-energy[dask]')") \
                from None
        self.cluster = None
        if address is None:
            env = {"NUMBA_NUM_THREADS": str(numba_threads)} if numba_threads else {}
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, env=env)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(address, timeout=timeout_s)
            except (OSError, TimeoutError, ValueError) as exc:
                raise _input_error(f"cannot reach the dask scheduler at {address} ({exc})") from None

    def run(self, units, numba_threads):
        from distributed import as_completed

        futs = {}
        for u in units:
            f = self.client.submit(run_unit, u, numba_threads, pure=False, key=f"unit-{u.unit_id}")
            futs[f.key] = (f, u)
        for f in as_completed([f for f, _ in futs.values()]):
            u = futs[f.key][1]
            try:
                yield u, f.result(), None
            except Exception as exc:  # noqa: BLE001
                yield u, None, f"{type(exc).__name__}: {exc}"

    def close(self):
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


# --------------------------------------------------------------------------- run
@dataclass
class BatchReport:
    """What :func:`run_batch` did.

    Attributes
    ----------
    outdir : pathlib.Path
    n_cases : int
        Cases of the spec.
    n_skipped : int
        Cases already stored (not recomputed).
    n_computed : int
        Cases computed in this run.
    units_computed : int
        Work units (chunks) computed and written in this run.
    n_failed : int
        Cases of the spec with an error (stored ones included).
    results, pareto : pandas.DataFrame
        The results of the spec's cases, and the Pareto-optimal ones.
    wall_s : float
        Wall time of the computation (planning excluded) [s].
    files : dict
        Output files (``results_csv``, ``pareto_csv``, ``plot``).
    """

    outdir: Path
    n_cases: int
    n_skipped: int
    n_computed: int
    units_computed: int
    n_failed: int
    results: pd.DataFrame
    pareto: pd.DataFrame
    wall_s: float
    files: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.n_failed == 0


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def run_batch(spec: BatchSpec, outdir, *, workers: int | None = None, scheduler: str | None = None,
              dask_local: bool = False, progress: bool = True, on_unit=None, plot: bool = True,
              scheduler_timeout_s: float = 10.0) -> BatchReport:
    """Run (or resume) a batch: compute the missing cases, write the outputs.

    Parameters
    ----------
    spec : BatchSpec
    outdir : path
        Output folder: ``results/part-*.parquet``, ``results.csv``,
        ``pareto.csv``, ``tradeoff.png``.
    workers : int, optional
        Worker processes (default: the cores). 1 without dask: in this process.
    scheduler : str, optional
        dask.distributed scheduler address (``tcp://host:8786``).
    dask_local : bool
        Run on a :class:`distributed.LocalCluster` of ``workers`` processes.
    progress : bool
        Show a tqdm progress bar (cases, rate, ETA) on stderr.
    on_unit : callable, optional
        ``on_unit(unit_id, n_cases)`` after each unit is written (tests use it
        to interrupt a batch).
    plot : bool
        Write ``tradeoff.png``.
    scheduler_timeout_s : float
        Connection timeout for ``scheduler`` [s].

    Returns
    -------
    BatchReport

    Raises
    ------
    InputError
        Unreachable scheduler, dask not installed, bad worker count (before any work).
    """
    from tqdm import tqdm

    if scheduler and dask_local:
        raise _input_error("give --scheduler ADDRESS or --dask-local, not both")
    cores = _cores()
    workers = cores if workers is None else int(workers)
    if workers < 1:
        raise _input_error(f"workers must be >= 1, got {workers}")
    numba_threads = max(1, cores // workers) if (workers > 1 or scheduler or dask_local) else None
    executor = None
    if scheduler or dask_local:
        executor = _DaskExecutor(scheduler, workers, numba_threads, scheduler_timeout_s)
    try:
        outdir = Path(outdir)
        outdir.mkdir(parents=True, exist_ok=True)
        plan = plan_batch(spec)
        done = stored_case_ids(outdir)
        todo = []
        for u in plan.units:
            missing = [it for it in u.items if it["case_id"] not in done]
            if len(missing) == len(u.items):
                todo.append(u)
            elif missing:
                todo.append(dataclasses.replace(u, unit_id=_digest([it["case_id"] for it in missing])[:16],
                                                items=missing))
        n_todo = sum(len(u.items) for u in todo)
        n_skipped = len(set(plan.case_ids) & done)
        units_done = n_done = 0
        t0 = time.perf_counter()
        if todo:
            if executor is None:
                executor = _InlineExecutor() if workers == 1 else _PoolExecutor(workers, numba_threads)
            bar = tqdm(total=n_todo, unit="case", desc=f"batch {spec.name}", disable=not progress,
                       dynamic_ncols=True)
            try:
                for unit, frame, err in executor.run(todo, numba_threads):
                    if frame is None:
                        frame = pd.DataFrame([{**_row_base(unit, it), "error": f"worker failed: {err}"}
                                              for it in unit.items])
                    _write_part(outdir, unit.unit_id, frame)
                    units_done += 1
                    n_done += len(unit.items)
                    bar.update(len(unit.items))
                    if on_unit is not None:
                        on_unit(unit.unit_id, len(unit.items))
            finally:
                bar.close()
        wall = time.perf_counter() - t0
    finally:
        if executor is not None:
            executor.close()
    results = read_results(outdir, plan.case_ids)
    pareto = pareto_front(results, spec.objectives)
    files = {}
    csv_path = outdir / "results.csv"
    results.drop(columns=["nodes_json"], errors="ignore").to_csv(csv_path, index=False)
    files["results_csv"] = csv_path
    cols = _pareto_columns(results, spec)
    pareto[cols].to_csv(outdir / "pareto.csv", index=False)
    files["pareto_csv"] = outdir / "pareto.csv"
    if plot and len(results) and "energy_kwh_per_km" in results:
        files["plot"] = plot_tradeoff(results, pareto, outdir / "tradeoff.png")
    n_failed = int(results["error"].notna().sum()) if len(results) else 0
    return BatchReport(outdir, len(plan.case_ids), n_skipped, n_done, units_done, n_failed, results, pareto,
                       wall, files)


def _pareto_columns(results: pd.DataFrame, spec: BatchSpec) -> list:
    cols = ["source", "truck", "vehicle", "traffic"] + [a.path for a in spec.grid if a.path in results]
    cols += [o for o in spec.objectives if o in results]
    cols += [c for c in ("energy_kwh_per_km", "fuel_l_per_100km", "electric_energy_kwh_per_km", "trip_time_s",
                         "charging_time_s", "battery_kwh", "battery_mass_kg", "soh_loss", "case_id")
             if c in results and c not in cols]
    return cols
