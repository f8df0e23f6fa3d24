"""Planning: load the sources of a spec and cut its cases into work units.

Work units
----------
* ``static`` (traffic ``none``, and every cycle file): all configurations of
  one base vehicle on one route, in chunks of ``chunk_size``: one compiled,
  parallel call per leg (:func:`vehicle_model.mission.simulate_mission_many`
  or :func:`vehicle_model.simulate.simulate_many`).
* ``replay``: one SUMO run of the scenario per chunk, then every
  configuration on the replayed cycle.
* ``coupled``: one SUMO run per configuration.
* ``error``: cases that cannot run (a source that cannot be loaded, a
  broken truck); they are stored as failed with the message.

Planning never raises for a broken source: whatever goes wrong while loading
a cycle or a scenario becomes that source's failed cases with a one-line
message naming the file, and the other sources are planned as usual.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

from sumo_bridge.batch.configs import configurations
from sumo_bridge.batch.keys import ContentKeys, case_digest, case_tail, costs_digest, digest, vehicle_digest
from sumo_bridge.batch.spec import BatchSpec

__all__ = ["WorkUnit", "BatchPlan", "plan_batch", "one_line"]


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
    #: traffic units: the scenario's broken trucks, left out of the SUMO run (SUMO would refuse the file)
    exclude: tuple = ()
    #: the TCO model's parameters (:class:`vehicle_model.cost.CostParameters`; None: the defaults)
    costs: object = None

    @property
    def case_ids(self) -> list[str]:
        return [it["case_id"] for it in self.items]


@dataclass
class BatchPlan:
    """All work units of a spec, and the case ids in spec order."""

    spec: BatchSpec
    units: list
    case_ids: list = field(default_factory=list)


def one_line(text: str, limit: int = 400) -> str:
    """``text`` on one line (whitespace runs collapsed), at most ``limit`` characters."""
    s = " ".join(str(text).split())
    return s if len(s) <= limit else s[:limit - 3] + "..."


def _failure(where: str, what: str, exc: BaseException) -> str:
    """The one-line message of a source that cannot be loaded."""
    from vehicle_model.errors import InputError

    if isinstance(exc, InputError):
        return one_line(str(exc))
    return one_line(f"{where}: cannot {what} ({type(exc).__name__}: {exc})")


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


def _source_keys(paths, content) -> list:
    """Content key per source; a repeated content gets an occurrence number (so ids stay unique)."""
    seen: dict = {}
    out = []
    for p in paths:
        c = content(p)
        out.append({"content": c, "occurrence": seen.get(c, 0)})
        seen[c] = seen.get(c, 0) + 1
    return out


def plan_batch(spec: BatchSpec) -> BatchPlan:
    """Load the sources and cut the cases into work units (see module docstring).

    A source that cannot be loaded (whatever the exception), or a truck whose
    case has an error, gives an ``error`` unit: its cases are stored as failed
    with that message. Case ids are content keys (:mod:`sumo_bridge.batch.keys`).
    """
    from sumo_bridge.scenario import load_scenario
    from vehicle_model.cycle import OperatingCycle
    from vehicle_model.vehicle_io import resolve_vehicle

    units: list[WorkUnit] = []
    case_ids: list[str] = []
    soc_spec = spec.soc_initial
    base_vehicles = {v: resolve_vehicle(v) for v in spec.vehicles}
    keys = ContentKeys()
    costs_key = costs_digest(spec.costs)

    vehicle_keys: dict = {}        # the base vehicle's digest, once per vehicle object

    def vehicle_key(vehicle):
        k = id(vehicle)
        if k not in vehicle_keys:
            vehicle_keys[k] = (vehicle, vehicle_digest(vehicle))   # keep it alive: ids stay unique
        return vehicle_keys[k][1]

    tails: dict = {}               # the key's JSON after the configuration, once per truck and source

    def case(src_key, truck, vehicle, config, soc, mode):
        k = (id(src_key), truck, id(vehicle), soc, mode)
        if k not in tails:
            rest = {"source": src_key, "truck": truck, "vehicle": vehicle_key(vehicle), "traffic": mode,
                    "soc_initial": soc, "step_m": spec.step_m, "seed": spec.seed if mode != "none" else None,
                    "costs": costs_key}
            tails[k] = (src_key, rest, case_tail(rest))          # src_key kept alive: its id stays unique
        _, rest, tail = tails[k]
        cid = case_digest(config, rest, tail)[:20]
        case_ids.append(cid)
        return {"case_id": cid, "truck": truck, "vehicle": vehicle, "config": config, "soc_initial": soc}

    def add(kind, source, source_kind, mode, items, **kw):
        for chunk in _chunks(items, spec.chunk_size if kind != "coupled" else 1):
            uid = digest([it["case_id"] for it in chunk])[:16]
            units.append(WorkUnit(uid, kind, source, source_kind, mode, list(chunk), seed=spec.seed,
                                  step_m=spec.step_m, costs=spec.costs, **kw))

    # cycle files: static, every vehicle
    for path, key in zip(spec.cycles, _source_keys(spec.cycles, keys.cycle), strict=True):
        src = _display(path, spec)
        key = {"kind": "cycle", **key}
        try:
            cycle = OperatingCycle.from_file(path, step_m=spec.step_m)
            err = None
        except Exception as exc:  # noqa: BLE001 - any broken file is this source's failed cases
            cycle, err = None, _failure(src, "read the cycle", exc)
        label = path.stem
        for veh in base_vehicles.values():
            items = [case(key, label, veh, cfg, soc_spec, "none") for cfg in configurations(veh, spec.grid)]
            if err is not None:
                add("error", src, "cycle", "none", items, error=err)
            else:
                add("static", src, "cycle", "none", items, cycle=cycle, mission=bool(cycle.nodes))

    # scenarios
    for path, key in zip(spec.scenarios, _source_keys(spec.scenarios, keys.scenario), strict=True):
        src = _display(path, spec)
        key = {"kind": "scenario", **key}
        for vspec in list(spec.vehicles) or [None]:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    scn = load_scenario(configuration_file=path, vehicle=vspec, step_m=spec.step_m)
                trucks, err = scn.trucks, None
            except Exception as exc:  # noqa: BLE001 - any broken file is this source's failed cases
                trucks, err = (), _failure(src, "load the scenario", exc)
            if err is not None:
                veh = base_vehicles.get(vspec)
                cfgs = configurations(veh, spec.grid) if veh is not None else [{}]
                items = [case(key, "*", veh, cfg, soc_spec, spec.traffic) for cfg in cfgs]
                add("error", src, "scenario", spec.traffic, items, error=err)
                continue
            _plan_scenario(spec, src, path, key, trucks, case, add, units)
    return BatchPlan(spec, units, case_ids)


def _plan_scenario(spec, src, path, key, trucks, case, add, units) -> None:
    """The units of one loaded scenario (static per truck, or traffic over all trucks)."""
    soc_spec = spec.soc_initial
    if spec.traffic == "none":
        for tc in trucks:
            soc = soc_spec if soc_spec is not None else tc.soc_initial
            if tc.vehicle is None:
                add("error", src, "scenario", "none", [case(key, tc.id, None, {}, soc, "none")],
                    error=one_line(tc.error))
                continue
            items = [case(key, tc.id, tc.vehicle, cfg, soc, "none")
                     for cfg in configurations(tc.vehicle, spec.grid)]
            if tc.error is not None:
                add("error", src, "scenario", "none", items, error=one_line(tc.error))
            else:
                add("static", src, "scenario", "none", items, cycle=tc.cycle, mission=bool(tc.cycle.nodes))
        return
    # traffic: a unit covers all good trucks of the scenario for a chunk of configurations; a broken
    # truck is its own failed cases and is not handed to the traffic run
    per_truck, broken = [], []
    for tc in trucks:
        soc = soc_spec if soc_spec is not None else tc.soc_initial
        cfgs = configurations(tc.vehicle, spec.grid) if tc.vehicle is not None else [{}]
        items = [case(key, tc.id, tc.vehicle, cfg, soc, spec.traffic) for cfg in cfgs]
        if tc.error is not None or tc.vehicle is None:
            add("error", src, "scenario", spec.traffic, items, error=one_line(tc.error or f"{tc.id}: no model"))
            broken.append(tc.id)
        else:
            per_truck.append(items)
    if not per_truck:
        return
    size = spec.chunk_size if spec.traffic == "replay" else 1
    n_cfg = max(len(t) for t in per_truck)
    for i0 in range(0, n_cfg, size):
        chunk = [it for t in per_truck for it in t[i0:i0 + size]]
        uid = digest([it["case_id"] for it in chunk])[:16]
        units.append(WorkUnit(uid, spec.traffic, src, "scenario", spec.traffic, chunk,
                              scenario=str(path), seed=spec.seed, step_m=spec.step_m, exclude=tuple(broken),
                              costs=spec.costs))
