"""The column-wise summaries and batch rows equal the per-configuration dict path (issue 14).

A mixed unit (diesel, BEV, hybrid, a BEV that runs empty, one invalid configuration) on
a mission with a charger and an unloading node, and on a plain cycle: every figure and
TCO column of the worker's frame equals the one-vehicle result (``simulate_mission`` /
``simulate`` ``.to_dict()``, ``vehicle_model.cost.tco``), the failed row is null in every
figure column, and the stored part types those columns like the others.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pyarrow as pa
import pytest

from sumo_bridge.batch import apply_config
from sumo_bridge.batch.plan import WorkUnit
from sumo_bridge.batch.storage import NODE_FIELDS, part_table
from sumo_bridge.batch.worker import run_unit
from tests.helpers import constant_cycle, preset
from vehicle_model.cost import OUTPUT_COLUMNS, load_costs, tco
from vehicle_model.cycle import Node
from vehicle_model.mission import simulate_mission, simulate_mission_columns, simulate_mission_many
from vehicle_model.simulate import simulate, simulate_many_columns, simulate_many_records

#: the constant test cycle stops at its nodes faster than the brakes allow (a model warning, not the subject)
pytestmark = pytest.mark.filterwarnings("ignore::vehicle_model.errors.ModelWarning")

COSTS = dataclasses.replace(load_costs(), depot_node_ids=("charger",))
#: (base preset, configuration, soc_initial); pack_count 0 is invalid, 1 pack runs empty
CASES = [("conventional-80t", {"chassis.payload_kg": 52_000.0}, None),
         ("bev-80t", {"drive.pack_count": 13}, None),
         ("bev-80t", {"drive.pack_count": 10}, 0.35),
         ("bev-80t", {"drive.pack_count": 1}, None),
         ("bev-80t", {"drive.pack_count": 0}, None),
         ("hybrid-80t", {"chassis.payload_kg": 51_000.0}, 0.6)]


def _mission():
    c = constant_cycle(speed_mps=22.0, length_m=60_000.0)
    return c.with_nodes([Node(distance_m=20_000.0, service_time_s=600.0, charger_power_w=350e3, id="charger"),
                         Node(distance_m=40_000.0, loading_time_s=900.0, mass_delta_kg=-2000.0, id="unload")])


def _items():
    return [{"case_id": f"c{i}", "truck": f"t{i}", "vehicle": preset(name), "config": cfg, "soc_initial": soc}
            for i, (name, cfg, soc) in enumerate(CASES)]


def _unit(cycle, mission):
    return WorkUnit(unit_id="u", kind="static", source="test", source_kind="cycle", traffic="none",
                    items=_items(), cycle=cycle, mission=mission, costs=COSTS)


def _expected(vehicle, cycle, soc, mission):
    """The dict path: one vehicle, its summary flattened as the batch stores it, and its TCO."""
    if mission:
        s = simulate_mission(vehicle, cycle, soc_initial=soc, trace=False).to_dict()
    else:
        s = simulate(vehicle, cycle, soc_initial=soc, trace=False).to_dict()
    flat = {k: v for k, v in s.items() if not isinstance(v, (dict, list)) and k not in ("vehicle", "kind")}
    flat.update({f"energy_{k}_j": v for k, v in s["energy_breakdown_j"].items()})
    drive = getattr(vehicle, "drive", None)
    flat["energy_kwh"] = s["energy_breakdown_j"]["fuel"] / 3.6e6 + s.get("electric_energy_kwh", 0.0)
    flat["battery_kwh"] = drive.energy_capacity_j / 3.6e6 if drive is not None else 0.0
    flat.update(tco(s, vehicle, COSTS))
    return flat, s.get("nodes")


def _null(x) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def _same(got, want, what):
    if _null(want):
        assert _null(got), what
    elif isinstance(want, bool):
        assert bool(got) is want, what
    elif isinstance(want, str):
        assert got == want, what
    else:
        assert got == pytest.approx(want, rel=1e-12, abs=1e-300), what


@pytest.mark.parametrize("mission", [True, False], ids=["mission", "cycle"])
def test_unit_rows_equal_the_dict_path(mission):
    cycle = _mission() if mission else constant_cycle(speed_mps=22.0, length_m=30_000.0)
    frame = run_unit(_unit(cycle, mission))
    assert list(frame["case_id"]) == [f"c{i}" for i in range(len(CASES))]
    assert frame["error"].notna().sum() == 1
    for i, (name, cfg, soc) in enumerate(CASES):
        row = frame.iloc[i]
        if cfg.get("drive.pack_count") == 0:
            assert row["error"].startswith("invalid configuration:") and "pack_count" in row["error"]
            for k in ("distance_m", "trip_time_s", "energy_kwh", "soc_final", *OUTPUT_COLUMNS):
                assert math.isnan(row[k]), k
            assert _null(row["feasible"]) and _null(row["cycle"])
            continue
        assert _null(row["error"])
        want, nodes = _expected(apply_config(preset(name), cfg), cycle, soc, mission)
        for k, v in want.items():
            _same(row[k], v, (name, cfg, k))
        if not mission:
            assert row["trip_time_s"] == row["time_on_road_s"] and row["n_nodes"] == 0
    # one BEV runs empty on the first leg: infeasible, and the leg is named
    empty = frame.iloc[3]
    assert not empty["feasible"] and (not mission or empty["infeasible_leg"] == 0)


def test_stored_part_types_the_failed_row_like_the_others(tmp_path):
    import pyarrow.parquet as pq

    frame = run_unit(_unit(_mission(), True))
    table = part_table(frame)
    assert table.schema.field("error").type in (pa.string(), pa.large_string())
    for k in ("distance_m", "stall_distance_m", "infeasible_distance_m", "tco_eur_per_km"):
        assert table.schema.field(k).type == pa.float64(), k
    assert [f.name for f in table.schema.field("nodes").type.value_type] == [n for n, _ in NODE_FIELDS]
    bad = frame.index[frame["error"].notna()][0]
    assert not table.column("distance_m")[int(bad)].is_valid
    assert table.column("nodes")[int(bad)].as_py() is None
    pq.write_table(table, tmp_path / "p.parquet")
    back = pq.read_table(tmp_path / "p.parquet").to_pandas()
    assert list(back.columns) == list(frame.columns)
    for k in ("trip_time_s", "energy_kwh_per_km", "charging_time_s", "tco_eur_per_km"):
        np.testing.assert_allclose(back[k].to_numpy(float), frame[k].to_numpy(float), rtol=1e-12)
    # the nodes of a truck equal its summary's node rows
    v = apply_config(preset("bev-80t"), {"drive.pack_count": 10})
    ref = simulate_mission(v, _mission(), soc_initial=0.35, trace=False).to_dict()["nodes"]
    got = table.column("nodes")[2].as_py()
    assert [n["id"] for n in got] == ["charger", "unload"] and ref[0]["charging_time_s"] > 0
    for g, r in zip(got, ref, strict=True):
        for k, value in r.items():
            _same(g[k], value, k)


@pytest.mark.parametrize("name", ["conventional-80t", "bev-80t", "hybrid-80t"])
def test_columns_equal_the_records_and_balance(name):
    """simulate_mission_columns row i == simulate_mission_many's dict i (N configurations at once);
    trip time = time on road + the nodes' dwell; charged energy = sum of charger power x time."""
    base = preset(name)
    if getattr(base, "drive", None) is not None:
        vs = [apply_config(base, {"drive.pack_count": k}) for k in (1, 3, 8)]
    else:
        vs = [apply_config(base, {"chassis.payload_kg": p}) for p in (40_000.0, 50_000.0, 53_000.0)]
    socs = [None, 0.4, 0.3]
    cyc = _mission()
    cols = simulate_mission_columns(vs, cyc, soc_initial=socs)
    dicts = simulate_mission_many(vs, cyc, soc_initial=socs)
    nodes = cols["nodes"]
    for i, d in enumerate(dicts):
        for k, v in d.items():
            if k == "energy_breakdown_j":
                for term, e in v.items():
                    assert cols[f"energy_{term}_j"][i] == e
            elif k != "nodes":
                _same(cols[k][i].item() if hasattr(cols[k][i], "item") else cols[k][i], v, (i, k))
        lo, hi = nodes["offsets"][i], nodes["offsets"][i + 1]
        assert hi - lo == d["n_nodes"] == len(d["nodes"])
        assert list(nodes["id"][lo:hi]) == [n["id"] for n in d["nodes"]]
        dwell = nodes["dwell_time_s"][lo:hi]
        assert cols["trip_time_s"][i] == pytest.approx(cols["time_on_road_s"][i] + dwell.sum(), rel=1e-12)
        if "charged_energy_kwh" in cols:
            kwh = (nodes["charger_power_kw"][lo:hi] * nodes["charging_time_s"][lo:hi]).sum() / 3600.0
            assert cols["charged_energy_kwh"][i] == pytest.approx(kwh, rel=1e-12, abs=1e-12)
    flat = simulate_many_columns(vs, cyc, soc_initial=socs)
    for i, d in enumerate(simulate_many_records(vs, cyc, soc_initial=socs)):
        assert d == simulate(vs[i], cyc, soc_initial=socs[i], trace=False).to_dict()
        assert flat["distance_m"][i] == d["distance_m"] and flat["stalled"][i] == d["stalled"]
