"""A user's SUMO demand as SUMO runs it (issue 11): every form against SUMO's own tripinfo.

One small scenario (a 4 x 4 netgenerate grid, 200 m blocks) holds one truck of
each demand form; ``sumo`` runs the same configuration with
``--tripinfo-output`` and every truck's evaluated distance must equal SUMO's
``routeLength`` (within 1 % or 15 m).
"""

from __future__ import annotations

import json
import subprocess
import xml.etree.ElementTree as ET

import pytest

from sumo_bridge.cli import main
from sumo_bridge.scenario import evaluate_scenario, load_scenario
from vehicle_model.errors import InputError

VTYPES = """<additional>
  <vType id="lkw" vClass="truck" sigma="0" speedDev="0">
    <param key="truck_energy.vehicle" value="conventional-40t-vecto"/></vType>
  <vType id="pkw" vClass="passenger" sigma="0" speedDev="0"/>
  <vTypeDistribution id="mix">
    <vType id="sattel" vClass="trailer" sigma="0" speedDev="0" probability="1">
      <param key="truck_energy.vehicle" value="conventional-40t-vecto"/></vType>
    <vType id="mixcar" vClass="passenger" probability="0"/>
  </vTypeDistribution>
  <route id="r_add" edges="A0B0 B0C0 C0D0"/>
  <tazs><taz id="taz_w" edges="A0A1"/><taz id="taz_e" edges="C2C3"/></tazs>
  <vehicle id="addveh" type="lkw" depart="3" route="r_add"/>
  <vehicle id="sparse" type="lkw" depart="8"><route edges="A0A1 C1C2"/>
    <param key="has.rerouting.device" value="true"/></vehicle>
</additional>
"""

DEMAND = """<routes>
  <routeDistribution id="rd">
    <route id="rd1" edges="A0A1 A1A2" probability="1"/>
    <route id="rd2" edges="A0B0 B0B1" probability="0"/>
  </routeDistribution>
  <vehicle id="v_route" type="lkw" depart="0"><route edges="A0A1 A1B1 B1C1"/></vehicle>
  <vehicle id="v_ref" type="lkw" depart="1" route="r_add"/>
  <vehicle id="car" type="pkw" depart="1" route="r_add"/>
  <trip id="t_ft" type="lkw" depart="2" from="A0A1" to="C2C3"/>
  <trip id="t_via" type="lkw" depart="4" from="A0A1" to="C2C3" via="B1B2"/>
  <trip id="t_taz" type="lkw" depart="5" fromTaz="taz_w" toTaz="taz_e"/>
  <trip id="t_junction" type="lkw" depart="5" fromJunction="A0" toJunction="D3"/>
  <flow id="f" type="lkw" begin="6" end="50" number="2" route="r_add"/>
  <flow id="fp" type="lkw" begin="6" end="70" period="30" from="A0B0" to="D0D1"/>
  <vehicle id="v_rd" type="lkw" depart="7" route="rd"/>
  <vehicle id="v_mix" type="mix" depart="9" route="r_add"/>
  <vehicle id="v_pos" type="lkw" depart="10" departPos="50" arrivalPos="100" departSpeed="max">
    <route edges="A0B0 B0C0 C0D0"/></vehicle>
  <vehicle id="v_speed" type="lkw" depart="11" departSpeed="5"><route edges="A0B0 B0C0 C0D0"/></vehicle>
  <vehicle id="v_rep" type="lkw" depart="12"><route edges="A0B0 B0B1 B1A1 A1A0" repeat="1"/></vehicle>
  <vehicle id="v_stop" type="lkw" depart="13"><route edges="A0B0 B0C0 C0D0"/>
    <stop lane="B0C0_0" endPos="100" until="200"/></vehicle>
  <vehicle id="late" type="lkw" depart="450"><route edges="A0B0 B0C0"/></vehicle>
</routes>
"""

CONFIG = """<configuration>
  <input><net-file value="grid.net.xml"/><route-files value="demand.rou.xml"/>
    <additional-files value="types.add.xml"/></input>
  <time><begin value="0"/><end value="400"/></time>
  <processing><ignore-route-errors value="true"/></processing>
  <routing><junction-taz value="true"/></routing>
  <random_number><seed value="7"/></random_number>
  <report><verbose value="true"/></report>
</configuration>
"""

#: the trucks of the scenario and the form each stands for
FORMS = {"v_route": "vehicle with a route", "v_ref": "route id in an additional file",
         "t_ft": "trip from/to", "t_via": "trip via", "t_taz": "trip fromTaz/toTaz",
         "t_junction": "trip fromJunction/toJunction", "f.0": "flow number", "f.1": "flow number",
         "fp.0": "flow period", "fp.2": "flow period", "v_rd": "routeDistribution",
         "v_mix": "vTypeDistribution member with the param", "addveh": "additional-file vehicle",
         "sparse": "sparse route repaired", "v_pos": "departPos/arrivalPos/departSpeed max",
         "v_speed": "departSpeed number", "v_rep": "route repeat", "v_stop": "stop until"}


@pytest.fixture(scope="module")
def demand_scenario(tmp_path_factory):
    from sumolib import checkBinary

    d = tmp_path_factory.mktemp("demand")
    subprocess.run([checkBinary("netgenerate"), "--grid", "--grid.number", "4", "--grid.length", "200",
                    "--default.lanenumber", "1", "-o", str(d / "grid.net.xml")], check=True,
                   capture_output=True)
    (d / "types.add.xml").write_text(VTYPES)
    (d / "demand.rou.xml").write_text(DEMAND)
    cfg = d / "s.sumocfg"
    cfg.write_text(CONFIG)
    subprocess.run([checkBinary("sumo"), "-c", str(cfg), "--tripinfo-output", str(d / "ti.xml"),
                    "--no-step-log", "--verbose", "false"], check=True, capture_output=True)
    tripinfo = {t.get("id"): t for t in ET.parse(d / "ti.xml").getroot().iter("tripinfo")}
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = load_scenario(cfg)
    evals = {ev.id: ev for ev in evaluate_scenario(scn, trace=False)}
    return cfg, scn, evals, tripinfo


@pytest.mark.parametrize("truck", sorted(FORMS))
def test_distance_is_sumos_route_length(demand_scenario, truck):
    _cfg, _scn, evals, tripinfo = demand_scenario
    ev = evals[truck]
    assert ev.ok, ev.error
    sumo_m = float(tripinfo[truck].get("routeLength"))
    ours = ev.result.summary["distance_m"]
    assert abs(ours - sumo_m) <= max(0.01 * sumo_m, 15.0), (FORMS[truck], ours, sumo_m)


def test_which_vehicles_are_evaluated(demand_scenario):
    _cfg, scn, evals, tripinfo = demand_scenario
    assert set(evals) == set(FORMS) | {"fp.1"}
    assert "car" in tripinfo and "car" not in evals          # a passenger car is not a truck
    assert "late" not in evals                                # departs after <end>
    assert scn.skipped == {"departing outside the begin/end window": 1}
    by_id = {c.id: c for c in scn.trucks}
    assert by_id["v_mix"].vtype == "sattel" and by_id["v_mix"].vclass == "trailer"
    assert any("repaired" in n for n in by_id["sparse"].notes)
    assert not any("repaired" in n for n in by_id["v_rep"].notes)   # a repeated route is no repair
    assert scn.options.seed == 7 and scn.options.end_s == 400.0


def test_depart_speed_and_until(demand_scenario):
    _cfg, scn, evals, tripinfo = demand_scenario
    by_id = {c.id: c for c in scn.trucks}
    assert by_id["v_speed"].speed_initial_mps == pytest.approx(5.0)
    assert float(tripinfo["v_speed"].get("departSpeed")) == pytest.approx(5.0)
    assert by_id["v_pos"].speed_initial_mps > 10.0           # departSpeed="max": at speed
    assert by_id["v_pos"].start_m == pytest.approx(50.0)
    # SUMO's default departSpeed (avg) on an empty lane: the lane's speed, where the model's driver
    # may start a little slower to brake comfortably for the tight turn ahead (its anticipation of the
    # curve speed sqrt(1.5 R)); it starts at the cycle's first reference speed
    v0 = by_id["v_route"].speed_initial_mps
    assert v0 == pytest.approx(by_id["v_route"].cycle.speed_ref_mps[0])
    assert v0 <= 13.89 + 1e-9
    assert v0 == pytest.approx(float(tripinfo["v_route"].get("departSpeed")), rel=0.02)
    stop = evals["v_stop"].result.to_dict()["nodes"][0]
    assert by_id["v_stop"].depart_s + stop["departure_time_s"] == pytest.approx(200.0, abs=1.0)


def test_vehicle_map_and_vclass(demand_scenario):
    cfg, *_ = demand_scenario
    scn = load_scenario(cfg, vehicle_map="sattel=bev-40t,passenger=bev-40t")
    by_id = {c.id: c for c in scn.trucks}
    assert by_id["v_mix"].vehicle.name == "bev-40t" and by_id["car"].vehicle.name == "bev-40t"
    assert by_id["v_ref"].vehicle.name == "conventional-40t-vecto"
    scn = load_scenario(cfg, vehicle="bev-40t", vclasses=("trailer",))
    assert {c.vehicle.name for c in scn.trucks} == {"bev-40t"}


def test_no_trucks_says_what_was_seen(demand_scenario, tmp_path):
    cfg, *_ = demand_scenario
    text = (cfg.parent / "types.add.xml").read_text().replace("truck_energy.vehicle", "other")
    (tmp_path / "types.add.xml").write_text(text)
    for f in ("grid.net.xml", "demand.rou.xml", "s.sumocfg"):
        (tmp_path / f).write_text((cfg.parent / f).read_text())
    with pytest.raises(InputError) as exc:
        load_scenario(tmp_path / "s.sumocfg")
    msg = str(exc.value)
    assert "no trucks to evaluate" in msg and "by vClass" in msg and "truck" in msg
    assert "--vehicle" in msg and "passenger" in msg


def test_json_stays_json_with_verbose_sumo(demand_scenario, capsys):
    cfg, *_ = demand_scenario
    code = main(["evaluate", "-c", str(cfg), "--traffic", "replay", "--json",
                 "--vehicle-map", "lkw=conventional-40t-vecto"])
    out, err = capsys.readouterr()
    data = json.loads(out)                                   # SUMO's verbose log is not in stdout
    comp = {r["truck"]: r for r in data["traffic_comparison"]}
    assert comp["v_route"]["status"] == "ok"
    assert code in (0, 1)
    assert "Simulation" not in out


def test_coupled_survives_a_teleported_truck(tmp_path, capsys):
    """A truck blocked on a one-lane road is teleported (--time-to-teleport 20); the run completes."""
    from sumolib import checkBinary

    (tmp_path / "n.nod.xml").write_text('<nodes><node id="a" x="0" y="0"/><node id="b" x="600" y="0"/>'
                                        '<node id="c" x="1200" y="0"/></nodes>')
    (tmp_path / "n.edg.xml").write_text('<edges><edge id="ab" from="a" to="b" numLanes="1" speed="13.9"/>'
                                        '<edge id="bc" from="b" to="c" numLanes="1" speed="13.9"/></edges>')
    subprocess.run([checkBinary("netconvert"), "-n", str(tmp_path / "n.nod.xml"), "-e",
                    str(tmp_path / "n.edg.xml"), "-o", str(tmp_path / "n.net.xml")], check=True,
                   capture_output=True)
    (tmp_path / "r.rou.xml").write_text(
        '<routes><vType id="lkw" vClass="truck" sigma="0"><param key="truck_energy.vehicle" '
        'value="bev-40t"/></vType><vType id="car" vClass="passenger" sigma="0"/>'
        '<vehicle id="blocker" type="car" depart="0" departSpeed="0"><route edges="ab bc"/>'
        '<stop lane="ab_0" endPos="300" duration="2000"/></vehicle>'
        '<vehicle id="stuck" type="lkw" depart="1" departSpeed="0"><route edges="ab bc"/></vehicle>'
        '<vehicle id="free" type="lkw" depart="2" departPos="400" departSpeed="0"><route edges="ab bc"/>'
        '</vehicle></routes>')
    (tmp_path / "t.sumocfg").write_text('<configuration><input><net-file value="n.net.xml"/>'
                                        '<route-files value="r.rou.xml"/></input></configuration>')
    code = main(["evaluate", "-c", str(tmp_path / "t.sumocfg"), "--traffic", "coupled", "--json",
                 "--sumo-args", "--time-to-teleport 20"])
    out, err = capsys.readouterr()
    data = json.loads(out)
    comp = {r["truck"]: r for r in data["traffic_comparison"]}
    assert comp["stuck"]["status"] == "teleported" and comp["free"]["status"] == "ok"
    assert code == 1 and "stuck" in err and "teleported" in err
    assert "overridden by the command line: SUMO options --time-to-teleport 20" in err
