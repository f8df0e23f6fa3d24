"""One input mistake, one line: how ``truck-energy evaluate`` reports trucks that fail alike.

An outside trial on public SUMO scenarios (DLR-TS/sumo-scenarios, Lübeck port
and Bologna Acosta) got one error line per truck (40 for a misspelt preset in
a vType, 8,624 for a forgotten vType file) and exit 1. Here: trucks failing
for one reason are one line with a count and a few ids; every truck failing to
load for one reason is bad input (exit 2); vehicles of a vType no file defines
are not trucks, said once per vType; a ``.sumocfg`` given as a route file is
named as such. Scenarios: a 6 km route on the shipped intercity network
(:func:`tests.test_cli_faults.scenario`), written into tmp_path.
"""

from __future__ import annotations

import json

import pandas as pd
import pytest

from sumo_bridge.scenario import load_scenario
from sumo_bridge.scenario_cli import TABLE_FAILURES, grouped
from tests.test_cli_faults import GOOD, NET, VTYPES, scenario, vehicle
from tests.test_scenarios import error_lines, run

ERROR = "truck-energy: error: "
TYPO = VTYPES + '  <vType id="typo" vClass="truck"><param key="truck_energy.vehicle" value="bev-40"/></vType>\n'
PRESET_MSG = ("vType 'typo': param truck_energy.vehicle='bev-40': unknown vehicle preset 'bev-40' "
              "(presets: ")


def trucks(n, vtype="typo", body="", prefix="t"):
    return "".join(vehicle(f"{prefix}{k}", vtype=vtype, depart=10 * k, body=body) for k in range(n))


# ------------------------------------------------------------------ the grouping
def test_grouped_takes_the_truck_id_out():
    def stop(vid, k=0):
        return f"f: stop '{vid}.stop{k}' of vehicle '{vid}': chargingStation 'x' is not in the additional files"

    items = [("t1", stop("t1")), ("t10", stop("t10")), ("t2", stop("t2", 1)), ("t3", stop("t3")),
             ("t4", stop("t4")), ("t5", "f: vType 'a': unknown preset")]
    assert grouped(items) == [f"4 trucks (t1, t10, t3, ...): {stop('t1')}", f"t2: {stop('t2', 1)}",
                              "t5: f: vType 'a': unknown preset"]
    # with numbers=True (the traffic runs' notes) the numbers are aside too
    notes = [("a", "rerouted at 120.5 m"), ("b", "rerouted at 3 m"), ("c", "left the route")]
    # the first's figures are named as the first's (an outside trial read "61 trucks (...): SUMO
    # drove another route ... (42 edges)", 42 being the first truck's count); alike figures are not
    assert grouped(notes, numbers=True) == ["2 trucks (a, b): rerouted at 120.5 m (a's figures)",
                                            "c: left the route"]
    assert grouped(notes) == ["a: rerouted at 120.5 m", "b: rerouted at 3 m", "c: left the route"]
    assert grouped([("a", "stop 'a.stop0' at 3 m"), ("b", "stop 'b.stop0' at 3 m")], numbers=True) == [
        "2 trucks (a, b): stop 'a.stop0' at 3 m"]


# ------------------------------------------------------------------ every truck fails alike: exit 2
def test_misspelt_preset_of_every_truck_is_one_line_exit_2(tmp_path, capsys):
    """The Lübeck trial (a): 40 lines and 40 ERROR rows for one typo in a vType."""
    cfg = scenario(tmp_path, trucks(6), vtypes=TYPO)
    code, out, err = run(capsys, "-c", cfg)
    assert code == 2 and out == ""
    (line,) = err.strip().splitlines()
    assert line.startswith(f"{ERROR}6 trucks (t0, t1, t2, ...): {tmp_path / 's.rou.xml'}: {PRESET_MSG}"), line
    code, out, err = run(capsys, "-c", cfg, "--json")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("place", ["chargingStation", "containerStop"])
def test_missing_stopping_place_of_every_truck_exit_2(tmp_path, capsys, place):
    """The Lübeck trial (c) when no truck has another stop: one line naming the stopping place."""
    cfg = scenario(tmp_path, trucks(4, vtype="bev", body=f'    <stop {place}="pier" duration="60"/>\n'))
    code, out, err = run(capsys, "-c", cfg)
    assert code == 2 and out == ""
    (line,) = err.strip().splitlines()
    assert line.startswith(f"{ERROR}4 trucks (t0, t1, t2, ...): {tmp_path / 's.rou.xml'}: stop 't0.stop0' of "
                           f"vehicle 't0': {place} 'pier' is not in the additional files"), line


def test_every_truck_broken_differently_exit_1(tmp_path, capsys):
    """Two reasons are no single input mistake: exit 1, one line per reason, the table."""
    body = '    <stop chargingStation="ghost" duration="60"/>\n'
    other = '  <vType id="other" vClass="truck"><param key="truck_energy.vehicle" value="bev-99t"/></vType>\n'
    cfg = scenario(tmp_path, trucks(3, vtype="bev", body=body) + trucks(2, prefix="u", vtype="other"),
                   vtypes=VTYPES + other)
    code, out, err = run(capsys, "-c", cfg)
    assert code == 1
    lines = error_lines(err)
    assert len(lines) == 2, err
    assert lines[0].startswith(f"{ERROR}3 trucks (t0, t1, t2): ") and "'ghost'" in lines[0]
    assert lines[1].startswith(f"{ERROR}2 trucks (u0, u1): ") and "'bev-99t'" in lines[1]
    assert sum("ERROR" in ln for ln in out.splitlines()) == 5


# ------------------------------------------------------------------ some trucks evaluate: exit 1, grouped
def test_misspelt_preset_of_some_trucks_one_line_exit_1(tmp_path, capsys):
    cfg = scenario(tmp_path, GOOD + trucks(5), vtypes=TYPO)
    code, out, err = run(capsys, "-c", cfg)
    assert code == 1
    (line,) = error_lines(err)
    assert line.startswith(f"{ERROR}5 trucks (t0, t1, t2, ...): ") and PRESET_MSG in line
    assert any(ln.startswith("good ") and ln.rstrip().endswith("yes") for ln in out.splitlines())
    assert sum(ln.rstrip().endswith("ERROR") for ln in out.splitlines()) == 5
    assert "more failed" not in out


def test_table_lists_the_first_failures_json_and_outputs_all(tmp_path, capsys):
    n = TABLE_FAILURES + 7
    cfg = scenario(tmp_path / "s", GOOD + trucks(n), vtypes=TYPO)
    code, out, err = run(capsys, "-c", cfg, "-o", tmp_path / "out")
    assert code == 1 and len(error_lines(err)) == 1
    rows = out.splitlines()
    assert sum(ln.rstrip().endswith("ERROR") for ln in rows) == TABLE_FAILURES
    assert "... 7 more failed (see the errors above)" in rows
    assert f"t{TABLE_FAILURES - 1} " in out and f"t{TABLE_FAILURES} " not in out
    summary = pd.read_csv(tmp_path / "out" / "summary.csv").set_index("truck")
    assert len(summary) == n + 1 and summary["error"].notna().sum() == n
    assert all(PRESET_MSG in summary.loc[f"t{k}", "error"] for k in range(n))
    code, out, err = run(capsys, "-c", cfg, "--json")
    data = json.loads(out)
    rows = {t["truck"]: t for t in data["trucks"]}
    assert code == 1 and len(rows) == n + 1
    assert all(PRESET_MSG in rows[f"t{k}"]["error"] for k in range(n))
    assert rows["good"]["feasible"] is True


# ------------------------------------------------------------------ vTypes defined nowhere
def car(k):
    return f'  <vehicle id="car{k}" type="private" depart="{k}"><route edges="depot townA_urban"/></vehicle>\n'


CARS = car(0) + car(1) + car(2)
LKW = "".join(vehicle(f"lkw{k}", vtype="lkw", depart=5 * k) for k in range(2))
LKW_TYPE = ('<additional><vType id="lkw" vClass="truck" sigma="0"><param key="truck_energy.vehicle" '
            'value="bev-40t"/></vType></additional>\n')


def test_forgotten_vtype_file_is_one_line_exit_2(tmp_path, capsys):
    """The Acosta trial (b): the vType file not given, 8,624 lines and 8,622 'trucks' (cars among them)."""
    rou = tmp_path / "d.rou.xml"
    rou.write_text(f"<routes>{CARS}{LKW}</routes>\n")
    code, out, err = run(capsys, "-n", NET, "-r", rou)
    assert code == 2 and out == ""
    assert err.strip() == (f"{ERROR}{rou}: vTypes 'private' (3 vehicles) and 'lkw' (2 vehicles) are not "
                           "defined in the route or additional files: give the file that defines them with -a")
    (tmp_path / "cars.rou.xml").write_text(f"<routes>{car(0)}</routes>\n")
    code, _out, err = run(capsys, "-n", NET, "-r", tmp_path / "cars.rou.xml")
    assert code == 2
    assert err.strip() == (f"{ERROR}{tmp_path / 'cars.rou.xml'}: vType 'private' (1 vehicle) is not defined in "
                           "the route or additional files: give the file that defines it with -a")


def test_undefined_car_vtype_still_evaluates_the_trucks(tmp_path, capsys):
    """The trucks' vType is given, the cars' is not: the trucks are evaluated, one note (exit 0)."""
    rou, add = tmp_path / "d.rou.xml", tmp_path / "lkw.add.xml"
    rou.write_text(f"<routes>{CARS}{LKW}</routes>\n")
    add.write_text(LKW_TYPE)
    code, out, err = run(capsys, "-n", NET, "-r", rou, "-a", add)
    assert code == 0, err
    (line,) = err.strip().splitlines()
    assert line == (f"truck-energy: note: {rou}: vType 'private' (3 vehicles) is not defined in the route or "
                    "additional files: not trucks, but SUMO refuses such vehicles when it loads the routes (a "
                    "traffic run leaves them out): give the file that defines it with -a")
    assert "scenario d: 2 truck(s)" in out
    assert sum(ln.rstrip().endswith("yes") for ln in out.splitlines()) == 2
    scn = load_scenario(net_file=NET, route_files=[rou], additional_files=[add])
    assert [c.id for c in scn.trucks] == ["lkw0", "lkw1"]
    assert {k: (str(f), ids) for k, (f, ids) in scn.undefined_vtypes.items()} == {
        "private": (str(rou), ["car0", "car1", "car2"])}


def test_undefined_vtype_note_names_the_configuration(tmp_path, capsys):
    cfg = scenario(tmp_path, GOOD + CARS)
    code, _out, err = run(capsys, "-c", cfg)
    assert code == 0
    (line,) = err.strip().splitlines()
    assert line.endswith(f"(a traffic run leaves them out): add the file that defines it to <additional-files> "
                         f"of {cfg}")


def test_undefined_vtype_marked_as_truck_is_a_truck_error(tmp_path, capsys):
    """A vehicle's own model param or --vehicle-map on the type id make it a truck (which SUMO refuses);
    its vClass is unknown, so a vClass rule does not."""
    own = ('  <vehicle id="mine" type="nosuch" depart="0"><route edges="depot townA_urban"/>'
           '<param key="truck_energy.vehicle" value="bev-40t"/></vehicle>\n')
    cfg = scenario(tmp_path, GOOD + own + CARS)
    code, _out, err = run(capsys, "-c", cfg)
    assert code == 1
    (line,) = error_lines(err)
    assert line == (f"{ERROR}mine: {tmp_path / 's.rou.xml'}: vehicle 'mine': vType 'nosuch' is not defined in "
                    "the route or additional files")
    assert "vType 'private' (3 vehicles)" in err
    code, _out, err = run(capsys, "-c", cfg, "--vehicle-map", "private=bev-40t")
    assert code == 1 and "is not defined in the route or additional files: not trucks" not in err
    mine, cars = error_lines(err)
    assert mine.startswith(f"{ERROR}mine: ")
    assert cars.startswith(f"{ERROR}3 trucks (car0, car1, car2): ") and "vType 'private' is not defined" in cars
    for kw in ({"vehicle_map": "passenger=bev-40t"}, {"vehicle": "bev-40t", "vclasses": ("passenger",)}):
        scn = load_scenario(cfg, **kw)
        assert {c.id for c in scn.trucks} == {"good", "mine"}, kw
        assert set(scn.undefined_vtypes) == {"private"}


def test_traffic_run_leaves_undefined_vtype_vehicles_out(tmp_path, capsys):
    """SUMO refuses a route file with a vehicle of an undefined vType: the replay runs without them."""
    cfg = scenario(tmp_path, GOOD + CARS)
    code, out, err = run(capsys, "-c", cfg, "--traffic", "replay", "--seed", "1", "--json")
    assert code == 0, err
    assert "vType 'private' (3 vehicles) is not defined" in err and not error_lines(err)
    comp = {r["truck"]: r for r in json.loads(out)["traffic_comparison"]}
    assert comp["good"]["status"] == "ok" and comp["good"]["energy_traffic_kwh"] > 0


def test_traffic_run_leaves_undefined_vtype_trips_and_flows_out(tmp_path, capsys):
    """A <trip> and a <flow> of an undefined vType are reported with the vehicles (one line) and left
    out of SUMO's input like them (SUMO stopped on them before); the copy differs only by them."""
    import xml.etree.ElementTree as ET

    from sumo_bridge.demand_filter import filter_demand

    odd = ('  <trip id="tripU" type="undefinedType" depart="1" from="depot" to="townA_urban"/>\n'
           '  <flow id="flowU" type="undefinedType" begin="0" end="20" number="3" from="depot" '
           'to="townA_urban"/>\n')
    cfg = scenario(tmp_path, GOOD + odd + CARS)
    rou = tmp_path / "s.rou.xml"
    scn = load_scenario(cfg)
    assert {k: ids for k, (_f, ids) in scn.undefined_vtypes.items()} == {
        "undefinedType": ["tripU", "flowU"], "private": ["car0", "car1", "car2"]}
    drop = [vid for _f, ids in scn.undefined_vtypes.values() for vid in ids]
    (tmp_path / "copy").mkdir()
    (copy,), adds = filter_demand(scn.route_files, scn.additional_files, drop, tmp_path / "copy")
    assert adds == list(scn.additional_files)
    kept = ET.fromstring(f"<routes>{VTYPES}{GOOD}</routes>")
    assert ET.canonicalize(ET.tostring(ET.parse(copy).getroot()), strip_text=True) == \
        ET.canonicalize(ET.tostring(kept), strip_text=True)
    assert "undefinedType" in rou.read_text()                 # the user's file is left as it is
    code, out, err = run(capsys, "-c", cfg, "--traffic", "replay", "--seed", "1", "--json")
    assert code == 0, err
    assert "vTypes 'private' (3 vehicles) and 'undefinedType' (2 vehicles) are not defined" in err
    assert not error_lines(err)
    comp = {r["truck"]: r for r in json.loads(out)["traffic_comparison"]}
    assert comp["good"]["status"] == "ok" and comp["good"]["energy_traffic_kwh"] > 0


# ------------------------------------------------------------------ a configuration as a route file
@pytest.mark.parametrize("root", ["configuration", "sumoConfiguration"])
def test_sumocfg_given_as_route_or_additional_file(tmp_path, capsys, root):
    """The trial's (d): '-r X.sumocfg' said 'no trucks'."""
    cfg = scenario(tmp_path, GOOD)
    cfg.write_text(cfg.read_text().replace("configuration>", f"{root}>"))
    code, out, err = run(capsys, "-n", NET, "-r", cfg)
    assert code == 2 and out == ""
    assert err.strip() == f"{ERROR}{cfg}: a SUMO configuration, not a route file: use -c {cfg}"
    code, _out, err = run(capsys, "-n", NET, "-r", tmp_path / "s.rou.xml", "-a", cfg)
    assert code == 2
    assert err.strip() == f"{ERROR}{cfg}: a SUMO configuration, not an additional file: use -c {cfg}"


def test_network_given_as_route_file(tmp_path, capsys):
    import gzip

    net = tmp_path / "n.net.xml"
    net.write_bytes(gzip.decompress(NET.read_bytes()))
    code, _out, err = run(capsys, "-n", NET, "-r", net)
    assert code == 2
    assert err.strip() == f"{ERROR}{net}: a SUMO network, not a route file: use -n {net}"
