"""SUMO scenarios end to end: sumo_bridge.scenario and ``truck-energy evaluate -c``.

Uses the shipped scenarios (networks/intercity-136km, networks/urban-delivery)
and broken variants of them written into tmp_path.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from sumo_bridge.cli import main
from sumo_bridge.scenario import evaluate_scenario, load_scenario
from vehicle_model.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
INTERCITY = ROOT / "networks" / "intercity-136km"
URBAN = ROOT / "networks" / "urban-delivery"
INTERCITY_CFG = INTERCITY / "intercity-136km.sumocfg"
URBAN_CFG = URBAN / "urban-delivery.sumocfg"


def run(capsys, *argv):
    code = main(["evaluate", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def copy_scenario(src: Path, dst: Path) -> Path:
    """Copy a shipped scenario folder's inputs (not build/) into dst; return the .sumocfg."""
    dst.mkdir(parents=True, exist_ok=True)
    for f in src.iterdir():
        if f.is_file() and (f.name.endswith((".xml", ".xml.gz", ".sumocfg"))):
            shutil.copy(f, dst / f.name)
    return dst / f"{src.name}.sumocfg"


def edit(path: Path, old: str, new: str, count: int = -1) -> None:
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new, count))


def error_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("truck-energy: error:")]


# ------------------------------------------------------------------ shipped scenarios
def test_intercity_table_and_nodes(capsys):
    code, out, err = run(capsys, "-c", INTERCITY_CFG)
    assert code == 0, err
    lines = out.splitlines()
    head = next(ln for ln in lines if ln.startswith("truck"))
    for col in ("vehicle", "distance", "trip time", "charging", "battery", "feasible"):
        assert col in head
    assert any(ln.startswith("diesel_80t") and ln.rstrip().endswith("yes") for ln in lines)
    assert any(ln.startswith("bev_80t") and ln.rstrip().endswith("yes") for ln in lines)
    assert "nodes of bev_80t (bev-80t)" in out
    assert "cs_service_68km" in out
    assert err == ""


def test_intercity_outputs(tmp_path, capsys):
    outdir = tmp_path / "out"
    code, out, err = run(capsys, "-c", INTERCITY_CFG, "-o", outdir, "--plot")
    assert code == 0, err
    summary = pd.read_csv(outdir / "summary.csv")
    assert list(summary["truck"]) == ["diesel_80t", "bev_80t"]
    for col in ("vtype", "vehicle", "kind", "distance_m", "trip_time_s", "charging_time_s",
                "fuel_l", "electric_energy_kwh", "feasible", "energy_traction_j", "energy_aero_j",
                "energy_regenerated_j", "error"):
        assert col in summary.columns
    assert summary["distance_m"].iloc[0] == pytest.approx(136_000, rel=0.01)
    nodes = pd.read_csv(outdir / "nodes.csv")
    assert set(nodes["truck"]) == {"diesel_80t", "bev_80t"}
    for col in ("id", "distance_m", "arrival_time_s", "soc_arrival", "charging_time_s",
                "dwell_time_s", "soc_departure", "mass_kg"):
        assert col in nodes.columns
    bev_node = nodes[(nodes["truck"] == "bev_80t") & (nodes["id"] == "cs_service_68km")].iloc[0]
    assert bev_node["charging_time_s"] > 0
    assert bev_node["charger_power_kw"] == pytest.approx(350 * 0.95)   # power x efficiency
    for truck in ("diesel_80t", "bev_80t"):
        tr = pd.read_parquet(outdir / "traces" / f"{truck}.parquet")
        assert tr.index.name == "distance_m"
        assert {"time_s", "speed_mps", "mass_kg", "leg"} <= set(tr.columns)
        png = outdir / f"{truck}.png"
        assert png.is_file() and png.stat().st_size > 10_000
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "soc" in pd.read_parquet(outdir / "traces" / "bev_80t.parquet").columns


def test_plot_into_its_own_directory(tmp_path, capsys):
    code, _out, err = run(capsys, "-c", URBAN_CFG, "--plot", tmp_path / "figs")
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["bev_40t.png", "diesel_40t.png"]


def test_intercity_json(capsys):
    code, out, err = run(capsys, "-c", INTERCITY_CFG, "--json")
    assert code == 0, err
    data = json.loads(out)["trucks"]
    assert [d["truck"] for d in data] == ["diesel_80t", "bev_80t"]
    bev = data[1]
    assert bev["vehicle"] == "bev-80t" and bev["vtype"] == "bev-80t"
    assert bev["depart_s"] == 60.0
    assert [n["id"] for n in bev["nodes"]][0] == "cs_service_68km"
    assert bev["nodes"][0]["mass_kg"] == pytest.approx(bev["mass_initial_kg"] - 20000)
    assert bev["feasible"] is True
    # Eq. 27: dwell at the service node is max(duration 1800, loading 1200, charging)
    n0 = bev["nodes"][0]
    assert n0["dwell_time_s"] == pytest.approx(max(1800.0, 1200.0, n0["charging_time_s"]))


def test_urban_delivery_bev_charges_at_depot(capsys):
    code, out, err = run(capsys, "-c", URBAN_CFG, "--json")
    assert code == 0, err
    data = {d["truck"]: d for d in json.loads(out)["trucks"]}
    bev = data["bev_40t"]
    assert bev["soc_initial"] == pytest.approx(0.135)       # vType param truck_energy.soc_initial
    assert bev["feasible"] is True
    depot = next(n for n in bev["nodes"] if n["id"] == "cs_depot")
    assert depot["charging_time_s"] > 0
    assert depot["soc_departure"] > depot["soc_arrival"]
    assert data["diesel_40t"]["feasible"] is True
    assert all(n["charging_time_s"] == 0 for n in data["diesel_40t"]["nodes"])


def test_urban_delivery_table(capsys):
    code, out, err = run(capsys, "-c", URBAN_CFG)
    assert code == 0, err
    assert "nodes of bev_40t (bev-40t)" in out and "cs_depot" in out


def test_net_and_route_files_without_cfg(capsys):
    code, out, err = run(capsys, "-n", INTERCITY / "intercity-136km.net.xml.gz",
                         "-r", INTERCITY / "intercity-136km.rou.xml",
                         "-a", INTERCITY / "intercity-136km.add.xml", "--json")
    assert code == 0, err
    assert [d["truck"] for d in json.loads(out)["trucks"]] == ["diesel_80t", "bev_80t"]


def test_vehicle_option_applies_to_every_truck(capsys):
    code, out, err = run(capsys, "-c", INTERCITY_CFG, "--vehicle", "hybrid-80t", "--json",
                         "--soc-initial", "0.6")
    assert code == 0, err
    data = json.loads(out)["trucks"]
    assert {d["vehicle"] for d in data} == {"hybrid-80t"}
    assert all(d["soc_initial"] == pytest.approx(0.6) for d in data)


def test_load_scenario_api():
    sc = load_scenario(INTERCITY_CFG)
    assert sc.name == "intercity-136km"
    assert [t.id for t in sc.trucks] == ["diesel_80t", "bev_80t"]
    bev = sc.trucks[1]
    assert bev.error is None and bev.depart_s == 60.0 and bev.vtype == "bev-80t"
    # vType maxSpeed 22.22 m/s caps the reference speed
    assert bev.cycle.speed_ref_mps.max() <= 22.22 + 1e-9
    assert [n.id for n in bev.cycle.nodes] == ["cs_service_68km", "bev_80t.stop1"]
    cs = bev.cycle.nodes[0]
    assert cs.service_time_s == 1800.0 and cs.loading_time_s == 1200.0
    assert cs.mass_delta_kg == -20000.0 and cs.charger_power_w == pytest.approx(350e3 * 0.95)
    evs = evaluate_scenario(sc, trace=False)
    assert all(ev.ok for ev in evs)
    assert evs[1].result.trace is None


# ------------------------------------------------------------------ vType attributes
def test_vtype_mass_sets_payload(tmp_path, capsys):
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    rou = tmp_path / "s" / "intercity-136km.rou.xml"
    edit(rou, '<vType id="bev-80t" vClass="truck"', '<vType id="bev-80t" mass="85000" vClass="truck"')
    edit(rou, 'maxSpeed="22.22"', 'speedFactor="norm(0.9,0.1)" maxSpeed="20"', 1)  # conventional-80t
    sc = load_scenario(cfg)
    diesel, bev = sc.trucks
    assert bev.vehicle.mass_kg == pytest.approx(85000.0)
    assert bev.vehicle.chassis.payload_kg == pytest.approx(50000.0 + 85000.0 - 79853.0)
    assert diesel.cycle.speed_ref_mps.max() <= 20.0 + 1e-9
    code, out, err = run(capsys, "-c", cfg, "--json")
    assert code == 0, err
    assert json.loads(out)["trucks"][1]["mass_initial_kg"] == pytest.approx(85000.0)


def test_vtype_mass_below_empty_mass_is_a_truck_error(tmp_path, capsys):
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    rou = tmp_path / "s" / "intercity-136km.rou.xml"
    edit(rou, '<vType id="bev-80t" vClass="truck"', '<vType id="bev-80t" mass="20000" vClass="truck"')
    code, out, err = run(capsys, "-c", cfg)
    assert code == 1
    (line,) = error_lines(err)
    assert line.startswith("truck-energy: error: bev_80t: ")
    assert "vType 'bev-80t'" in line and "mass 20000 kg" in line and "negative payload" in line
    assert "diesel_80t" in out


# ------------------------------------------------------------------ broken trucks (exit 1)
def _check_one_truck_error(code, out, err, truck, *needles):
    assert code == 1
    lines = error_lines(err)
    assert len(lines) == 1, err
    assert len(err.strip().splitlines()) == 1, err
    assert lines[0].startswith(f"truck-energy: error: {truck}: ")
    for n in needles:
        assert n in lines[0], lines[0]
    other = {"bev_80t": "diesel_80t", "diesel_80t": "bev_80t"}[truck]
    row = next(ln for ln in out.splitlines() if ln.startswith(other))
    assert row.rstrip().endswith("yes")                # the other truck is still evaluated
    assert f"nodes of {other}" in out
    assert any(ln.startswith(truck) and "ERROR" in ln for ln in out.splitlines())


def test_unknown_preset(tmp_path, capsys):
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    rou = tmp_path / "s" / "intercity-136km.rou.xml"
    edit(rou, 'value="bev-80t"', 'value="no-such-truck"')
    code, out, err = run(capsys, "-c", cfg)
    _check_one_truck_error(code, out, err, "bev_80t", "intercity-136km.rou.xml", "vType 'bev-80t'",
                           "truck_energy.vehicle", "no-such-truck")


def test_missing_vehicle_toml(tmp_path, capsys):
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    rou = tmp_path / "s" / "intercity-136km.rou.xml"
    edit(rou, 'value="bev-80t"', 'value="trucks/mine.toml"')
    code, out, err = run(capsys, "-c", cfg)
    _check_one_truck_error(code, out, err, "bev_80t", "mine.toml")


def test_vehicle_toml_relative_to_route_file(tmp_path, capsys):
    from vehicle_model.vehicle_io import load_preset, save_vehicle

    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    (tmp_path / "s" / "trucks").mkdir()
    save_vehicle(load_preset("bev-80t"), tmp_path / "s" / "trucks" / "mine.toml")
    edit(tmp_path / "s" / "intercity-136km.rou.xml", 'value="bev-80t"', 'value="trucks/mine.toml"')
    code, out, err = run(capsys, "-c", cfg, "--json")
    assert code == 0, err
    assert json.loads(out)["trucks"][1]["feasible"] is True


def test_stop_off_the_route(tmp_path, capsys):
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    rou = tmp_path / "s" / "intercity-136km.rou.xml"
    edit(rou, '<stop lane="destination_0" endPos="255.00"', '<stop lane="-destination_0" endPos="255.00"')
    code, out, err = run(capsys, "-c", cfg)
    _check_one_truck_error(code, out, err, "bev_80t", "intercity-136km.rou.xml", "vehicle 'bev_80t'",
                           "'-destination'", "not in the route")


def test_missing_charging_station(tmp_path, capsys):
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    rou = tmp_path / "s" / "intercity-136km.rou.xml"
    edit(rou, 'chargingStation="cs_service_68km"', 'chargingStation="cs_nowhere"', 1)  # diesel only
    code, out, err = run(capsys, "-c", cfg)
    _check_one_truck_error(code, out, err, "diesel_80t", "intercity-136km.rou.xml", "chargingStation",
                           "'cs_nowhere'", "additional files")


def test_negative_mass_after_unloading(tmp_path, capsys):
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    rou = tmp_path / "s" / "intercity-136km.rou.xml"
    text = rou.read_text()
    k = text.index('<vehicle id="bev_80t"')
    rou.write_text(text[:k] + text[k:].replace('value="-30000"', 'value="-45000"'))
    code, out, err = run(capsys, "-c", cfg)
    _check_one_truck_error(code, out, err, "bev_80t", "intercity-136km.rou.xml", "vehicle 'bev_80t'",
                           "bev_80t.stop1", "negative")


def test_all_trucks_broken_alike_exit_2(tmp_path, capsys):
    """Every truck failing to load for one reason is one input mistake (tests/test_scenario_errors.py)."""
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    rou = tmp_path / "s" / "intercity-136km.rou.xml"
    edit(rou, 'chargingStation="cs_service_68km"', 'chargingStation="cs_nowhere"')
    code, out, err = run(capsys, "-c", cfg, "--json")
    assert code == 2 and out == ""
    (line,) = err.strip().splitlines()
    assert line.startswith("truck-energy: error: 2 trucks (diesel_80t, bev_80t): ") and "'cs_nowhere'" in line


def test_bad_soc_initial_param(tmp_path, capsys):
    cfg = copy_scenario(URBAN, tmp_path / "s")
    edit(tmp_path / "s" / "urban-delivery.rou.xml", 'value="0.135"', 'value="1.5"')
    code, out, err = run(capsys, "-c", cfg)
    assert code == 1
    (line,) = error_lines(err)
    assert "bev_40t" in line and "truck_energy.soc_initial" in line and "[0, 1]" in line


# ------------------------------------------------------------------ bad scenarios (exit 2)
def test_unreadable_sumocfg(tmp_path, capsys):
    cfg = tmp_path / "broken.sumocfg"
    cfg.write_text("<configuration><input><net-file value='x.net.xml'/></input>")  # not closed
    code, out, err = run(capsys, "-c", cfg)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("truck-energy: error: ") and "broken.sumocfg" in err


def test_missing_sumocfg(tmp_path, capsys):
    code, _out, err = run(capsys, "-c", tmp_path / "nowhere.sumocfg")
    assert code == 2
    assert "nowhere.sumocfg" in err and len(err.strip().splitlines()) == 1


def test_sumocfg_with_missing_route_file(tmp_path, capsys):
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    edit(cfg, "intercity-136km.rou.xml", "gone.rou.xml")
    code, _out, err = run(capsys, "-c", cfg)
    assert code == 2
    assert "intercity-136km.sumocfg" in err and "<route-files>" in err and "gone.rou.xml" in err


def test_not_a_configuration(tmp_path, capsys):
    code, _out, err = run(capsys, "-c", INTERCITY / "intercity-136km.add.xml")
    assert code == 2 and "not a SUMO configuration" in err


def test_invalid_route_xml(tmp_path, capsys):
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    (tmp_path / "s" / "intercity-136km.rou.xml").write_text("<routes><vehicle></routes>")
    code, _out, err = run(capsys, "-c", cfg)
    assert code == 2 and "intercity-136km.rou.xml" in err


def test_no_trucks(tmp_path, capsys):
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    rou = tmp_path / "s" / "intercity-136km.rou.xml"
    edit(rou, 'key="truck_energy.vehicle"', 'key="something.else"')
    code, _out, err = run(capsys, "-c", cfg)
    assert code == 2 and "no trucks to evaluate" in err


def test_traffic_replay_through_the_cli(tmp_path, capsys):
    """--traffic replay on urban-delivery with background traffic: the table against none."""
    import json

    cfg = URBAN / "urban-delivery-traffic.sumocfg"
    code, out, err = run(capsys, "-c", cfg, "--traffic", "replay", "--seed", "7", "-o", tmp_path / "o")
    assert code == 0, err
    assert "against --traffic none" in out and "Δ energy %" in out
    comp = (tmp_path / "o" / "traffic_comparison.csv").read_text().splitlines()
    assert comp[0].startswith("truck,") and len(comp) == 3
    # lights and queues appear as wait nodes of the replayed missions
    nodes = (tmp_path / "o" / "nodes.csv").read_text()
    assert "wait@" in nodes
    code, out, _ = run(capsys, "-c", cfg, "--traffic", "replay", "--seed", "7", "--json")
    data = json.loads(out)
    assert {r["truck"] for r in data["traffic_comparison"]} == {"diesel_40t", "bev_40t"}
    for r in data["traffic_comparison"]:
        assert r["status"] == "ok" and r["energy_traffic_kwh"] > 0 and r["stops_traffic"] > r["stops_none"]


def test_load_scenario_errors():
    with pytest.raises(InputError, match="no network"):
        load_scenario(route_files=[INTERCITY / "intercity-136km.rou.xml"])
    with pytest.raises(InputError, match="no route files"):
        load_scenario(net_file=INTERCITY / "intercity-136km.net.xml.gz")


def test_any_configuration_root_is_read_as_sumo_reads_it(tmp_path, capsys):
    """SUMO's option loader takes the options whatever the root is called: the older
    <sumoConfiguration> of public scenarios (DLR-TS/sumo-scenarios bologna/*/run.sumocfg) evaluates
    like <configuration>; a routes or network file given with -c still says what it is."""
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    text = cfg.read_text()
    assert "<configuration" in text and "</configuration>" in text
    cfg.write_text(text.replace("<configuration", "<sumoConfiguration").replace("</configuration>",
                                                                              "</sumoConfiguration>"))
    code, out, err = run(capsys, "-c", cfg)
    assert code == 0 and "diesel_80t" in out and "bev_80t" in out, err
    code, _out, err = run(capsys, "-c", cfg.parent / "intercity-136km.rou.xml")
    assert code == 2 and "not a SUMO configuration (root element <routes>" in err


def test_a_truck_inserted_moving_gets_one_note(tmp_path, capsys):
    """departSpeed > 0: the cycle starts at that speed as SUMO inserts the truck; its kinetic energy
    at the start is not part of the energy, and a note says so (an outside trial: a BEV on a 3 km
    port route at 0.58 kWh/km, 4 kWh of free start on a 3 kWh trip); a truck that starts at rest
    gets none."""
    cfg = copy_scenario(INTERCITY, tmp_path / "s")
    edit(tmp_path / "s" / "intercity-136km.rou.xml",
         'id="diesel_80t" type="conventional-80t" depart="0.00" departSpeed="0"',
         'id="diesel_80t" type="conventional-80t" depart="0.00" departSpeed="20"')
    code, _out, err = run(capsys, "-c", cfg)
    notes = [line for line in err.splitlines() if "starts moving" in line]
    assert code == 0 and len(notes) == 1 and "diesel_80t" in notes[0] and "departSpeed '20" in notes[0]
    assert "bev_80t" not in notes[0]
