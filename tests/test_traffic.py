"""Traffic-aware evaluation with libsumo (sumo_bridge.traffic): replay and coupled runs."""

from __future__ import annotations

import subprocess
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sumo_bridge.traffic import compare_to_none, run_traffic
from vehicle_model.errors import InputError
from vehicle_model.simulate import pack_parameters, simulate
from vehicle_model.timestep import accel_max_mps2
from vehicle_model.vehicle_io import load_preset

ROOT = Path(__file__).resolve().parents[1]
URBAN = ROOT / "networks" / "urban-delivery"

TRUCK_VTYPE = ('<vType id="truck40" vClass="truck" sigma="0" speedDev="0" length="16.5" maxSpeed="25" '
               'accel="1.0" decel="3.0" emergencyDecel="7.0" minGap="2.5">'
               '<param key="truck_energy.vehicle" value="conventional-40t-vecto"/></vType>')
CAR_VTYPE = ('<vType id="car" vClass="passenger" sigma="0" speedDev="0" length="4.5" maxSpeed="33" '
             'accel="2.6" decel="4.5"/>')


def _climb_net(tmp_path: Path) -> Path:
    """Single-lane road: 1 km flat, 1.5 km at 6 %, 1 km flat (80 km/h); all points x,y,z."""
    from sumolib import checkBinary

    (tmp_path / "c.nod.xml").write_text(
        '<nodes><node id="a" x="0" y="0" z="0"/><node id="b" x="1000" y="0" z="0"/>'
        '<node id="c" x="2500" y="0" z="90"/><node id="d" x="3500" y="0" z="90"/></nodes>')
    (tmp_path / "c.edg.xml").write_text(
        '<edges><edge id="flat" from="a" to="b" numLanes="1" speed="22.22"/>'
        '<edge id="climb" from="b" to="c" numLanes="1" speed="22.22"/>'
        '<edge id="top" from="c" to="d" numLanes="1" speed="22.22"/></edges>')
    net = tmp_path / "c.net.xml"
    subprocess.run([checkBinary("netconvert"), "-n", str(tmp_path / "c.nod.xml"), "-e",
                    str(tmp_path / "c.edg.xml"), "-o", str(net), "--offset.disable-normalization",
                    "--no-turnarounds", "true"], check=True, capture_output=True)
    return net


def _routes(tmp_path: Path, body: str, name="r.rou.xml") -> Path:
    p = tmp_path / name
    p.write_text(f"<routes>{TRUCK_VTYPE}{CAR_VTYPE}{body}</routes>")
    return p


def _weak_truck():
    v = load_preset("conventional-40t-vecto")
    return replace(v, engine=replace(v.engine, power_max_w=150e3))


@pytest.fixture(scope="module")
def climb(tmp_path_factory):
    return _climb_net(tmp_path_factory.mktemp("climb"))


def test_replay_without_traffic_matches_none(climb):
    rou = _routes(climb.parent, '<vehicle id="truck" type="truck40" depart="0" departSpeed="0">'
                                '<route edges="flat climb top"/></vehicle>')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = run_traffic(net_file=climb, route_files=[rou], mode="replay")
    run = runs["truck"]
    assert run.ok, run.error
    assert abs(run.distance_m[-1] - run.base_cycle.length_m) < 30.0  # one step at speed
    veh = load_preset("conventional-40t-vecto")
    e_none = simulate(veh, run.base_cycle).summary["fuel_kg"]
    e_replay = simulate(veh, run.cycle).summary["fuel_kg"]
    assert abs(e_replay / e_none - 1.0) < 0.02
    assert run.waits == []


def test_coupled_climb_truck_limits_and_slows_car(climb):
    rou = _routes(climb.parent,
                  '<vehicle id="truck" type="truck40" depart="0" departSpeed="0">'
                  '<route edges="flat climb top"/></vehicle>'
                  '<vehicle id="car" type="car" depart="6" departSpeed="0">'
                  '<route edges="flat climb top"/></vehicle>')
    car = []

    def watch(ls, t):
        if "car" in ls.vehicle.getIDList():
            car.append((t, ls.vehicle.getRoadID("car"), ls.vehicle.getLanePosition("car"),
                        ls.vehicle.getSpeed("car")))

    truck = _weak_truck()
    runs = run_traffic(net_file=climb, route_files=[rou], mode="coupled", vehicles={"truck": truck},
                       step_callback=watch)
    run = runs["truck"]
    assert run.ok, run.error
    assert run.collisions == 0
    p = pack_parameters(truck)
    v, d = run.speed_mps, run.distance_m
    c = run.base_cycle
    for i in range(v.size - 1):
        k = min(int(np.searchsorted(c.distance_m, d[i], side="right")) - 1, c.n_points - 1)
        a = accel_max_mps2(p, v[i], c.grade[k], truck.mass_kg, 1.0, 1.0)
        assert v[i + 1] <= v[i] + a * 1.0 + 1e-6, (i, v[i], v[i + 1], a)
    on_climb = (d > 1800) & (d < 2400)
    v_truck = float(np.mean(v[on_climb]))
    assert v_truck < 15.0                    # the weak truck slows down on 6 %
    car_climb = [s for (_, e, pos, s) in car if e == "climb" and 800 < pos < 1400]
    assert car_climb
    assert abs(np.mean(car_climb) - v_truck) < 2.0
    assert np.mean(car_climb) < 0.6 * 22.22  # well below its own desired speed
    # the energy is evaluated on the coupled trajectory
    assert simulate(truck, run.cycle).summary["fuel_kg"] > 0


def test_not_departed_and_teleported_are_reported(climb):
    rou = _routes(climb.parent,
                  '<vehicle id="blocker" type="car" depart="0" departSpeed="0"><route edges="flat climb"/>'
                  '<stop lane="climb_0" endPos="200" duration="5000"/></vehicle>'
                  '<vehicle id="stuck" type="truck40" depart="1" departSpeed="0">'
                  '<route edges="flat climb top"/></vehicle>'
                  '<vehicle id="late" type="truck40" depart="5000" departSpeed="0">'
                  '<route edges="flat climb top"/></vehicle>', name="t.rou.xml")
    runs = run_traffic(net_file=climb, route_files=[rou], mode="replay", end_s=400,
                       extra_args=["--time-to-teleport", "60"])
    assert runs["stuck"].status == "teleported" and "teleported" in runs["stuck"].error
    assert runs["late"].status == "not_departed" and "never departed" in runs["late"].error
    table = compare_to_none(runs)
    assert set(table["status"]) == {"teleported", "not_departed"}
    # the other trucks are still evaluated in a mixed run
    rou2 = _routes(climb.parent,
                   '<vehicle id="ok" type="truck40" depart="0" departSpeed="0"><route edges="flat climb top"/>'
                   '</vehicle><vehicle id="late" type="truck40" depart="5000" departSpeed="0">'
                   '<route edges="flat climb top"/></vehicle>', name="t2.rou.xml")
    runs = run_traffic(net_file=climb, route_files=[rou2], mode="replay", end_s=600)
    assert runs["ok"].ok and runs["ok"].cycle is not None
    assert runs["late"].status == "not_departed"


def test_an_end_in_the_sumo_options_ends_the_run_and_the_window(climb, capsys):
    """``--sumo-args "--end T"`` (or ``extra_args``) stops the run at T as a configuration's
    <end> does, and the trucks departing after T are outside the window (a note, not errors).
    libsumo ignores --end: before, the run went on until every truck was done (an outside trial
    on DLR-TS port_brunswick with --end 1800 ran to t = 10,352 s, 2.5 min instead of ~1)."""
    from tests.test_scenarios import run as cli

    route = '<route edges="flat climb top"/></vehicle>'
    rou = _routes(climb.parent, f'<vehicle id="early" type="truck40" depart="0" departSpeed="0">{route}'
                                f'<vehicle id="late" type="truck40" depart="500" departSpeed="0">{route}',
                  name="end.rou.xml")
    seen = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = run_traffic(net_file=climb, route_files=[rou], mode="replay", extra_args=["--end", "0:01:40"],
                           step_callback=lambda _ls, t: seen.append(t))
    assert max(seen) == pytest.approx(100.0)
    assert runs["early"].status == "not_arrived" and runs["late"].status == "not_departed"
    code, out, err = cli(capsys, "-n", climb, "-r", rou, "--traffic", "replay", "--sumo-args=--end 400")
    assert code == 0, err
    assert "1 truck(s) departing outside the begin/end window [0, 400) s: not evaluated" in err
    assert "late" not in out and "early" in out and "error" not in err
    code, _out, err = cli(capsys, "-n", climb, "-r", rou, "--traffic", "replay", "--sumo-args=-e soon")
    assert code == 2
    assert err.strip() == "truck-energy: error: --sumo-args: -e 'soon' is not a time (seconds, or H:M:S)"


def test_trucks_still_on_the_road_at_the_end_are_one_error_line(climb, capsys):
    """Trucks that did not arrive by the run's end fail alike: one line with their count, the
    first's figures named as its own (an outside trial on DLR-TS port_brunswick cut at 1800 s
    printed 73 lines, one per truck, each with its own 'at X m of Y m')."""
    from tests.test_scenarios import run as cli

    body = '<vehicle id="ok" type="truck40" depart="0" departSpeed="0"><route edges="top"/></vehicle>'
    body += "".join(f'<vehicle id="{k}" type="truck40" depart="{5 * i}" departSpeed="0">'
                    '<route edges="flat climb top"/></vehicle>' for i, k in enumerate("abc"))
    rou = _routes(climb.parent, body, name="late.rou.xml")
    code, out, err = cli(capsys, "-n", climb, "-r", rou, "--traffic", "replay", "--sumo-args=--end 120")
    assert code == 1
    errors = [ln for ln in err.splitlines() if ln.startswith("truck-energy: error:")]
    assert len(errors) == 1, err
    assert errors[0].startswith("truck-energy: error: 3 trucks (a, b, c): SUMO replay run: not_arrived: ")
    assert errors[0].endswith("(a's figures)")
    assert "ok " in out


@pytest.mark.parametrize("mode", ["replay", "coupled"])
def test_the_model_driver_keeps_driving_after_a_calibrator_changes_the_vtype(climb, mode):
    """A type-changing calibrator (DLR-TS Bad Hersfeld: trailers become ``steep_truck`` on the
    climbs and back) gives the truck another vType en route; the model driver's accel, decel and
    sigma are set again (before, the rest of the trip was driven with the new vType's: accel
    2.0, decel 4.5, sigma 0.9 here), once per change, with one note."""
    rou = _routes(climb.parent, '<vehicle id="truck" type="truck40" depart="0" departSpeed="0">'
                                '<route edges="flat climb top"/></vehicle>', name="cal.rou.xml")
    add = climb.parent / "cal.add.xml"       # (SUMO reads the additionals first: the vType here)
    add.write_text('<additional><vType id="steep" vClass="truck" accel="2.0" decel="4.5" sigma="0.9" '
                   'length="16.5" maxSpeed="25"/><calibrator id="c" edge="climb" pos="0" vTypes="truck40">'
                   '<flow begin="0" end="9999" type="steep"/></calibrator></additional>')
    seen = {}

    def look(ls, t):
        if "truck" in ls.vehicle.getIDList() and ls.vehicle.getRoadID("truck") in ("climb", "top"):
            seen[t] = (ls.vehicle.getTypeID("truck"), ls.vehicle.getAccel("truck"),
                       ls.vehicle.getDecel("truck"), ls.vehicle.getImperfection("truck"))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = run_traffic(net_file=climb, route_files=[rou], additional_files=[add], mode=mode,
                           step_callback=look)
    run = runs["truck"]
    assert run.ok, run.error
    later = [v for t, v in sorted(seen.items())][2:]           # the change and the step after it
    assert later and {v[0] for v in later} == {"steep@truck"}   # SUMO did change the vType
    assert {v[1:] for v in later} == {(0.5, run.decel_mps2, 0.0)}
    assert run.notes == ["SUMO changed its vType en route (a calibrator or TraCI); the model driver's "
                         "parameters were set again"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = run_traffic(net_file=climb, route_files=[rou], mode=mode)["truck"]
    assert plain.ok and plain.notes == []                  # no change, no note


def test_sumo_errors_are_input_errors_and_do_not_poison(climb, tmp_path):
    bad = tmp_path / "bad.rou.xml"
    bad.write_text(f'<routes>{TRUCK_VTYPE}<vehicle id="x" type="truck40" depart="0">'
                   '<route edges="flat nowhere"/></vehicle></routes>')
    with pytest.raises(InputError, match="nowhere"):
        run_traffic(net_file=climb, route_files=[bad], truck_ids=["x"], mode="replay")
    with pytest.raises(InputError, match="no such file"):
        run_traffic(net_file=tmp_path / "missing.net.xml", route_files=[bad], mode="replay")
    with pytest.raises(InputError, match="mode"):
        run_traffic(net_file=climb, route_files=[bad], mode="fast")
    rou = _routes(climb.parent, '<vehicle id="truck" type="truck40" depart="0" departSpeed="0">'
                                '<route edges="flat climb top"/></vehicle>', name="ok.rou.xml")
    runs = run_traffic(net_file=climb, route_files=[rou], mode="replay")   # next run is clean
    assert runs["truck"].ok


@pytest.fixture(scope="module")
def urban_replay():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_traffic(URBAN / "urban-delivery-traffic.sumocfg", ["diesel_40t"], mode="replay", seed=7)


def test_traffic_lights_become_wait_nodes(urban_replay):
    run = urban_replay["diesel_40t"]
    assert run.ok, run.error
    waits = [n for n in run.cycle.nodes if n.id.startswith("wait@")]
    assert len(waits) >= 3
    # a wait node's service time is SUMO's standing time less what the kernel spends reaching
    # and leaving the standstill beyond SUMO's Euler steps (at least one step; traffic_cycle),
    # so that the trip time is SUMO's
    stood = {round(w["distance_m"], 6): w["duration_s"] for w in run.waits if "stop_m" not in w}
    for n in waits:
        assert 0.0 <= n.service_time_s <= stood[round(n.distance_m, 6)] - 1.0 + 1e-9
    from vehicle_model.mission import simulate_mission

    trip = simulate_mission(run.vehicle, run.cycle, soc_initial=run.soc_initial, trace=False).summary
    assert trip["trip_time_s"] == pytest.approx(run.arrival_s - run.depart_s, abs=2.0)
    assert len(run.cycle.nodes) == len(waits) + len(run.base_cycle.nodes)
    # standstills are nodes only: v_ref is zero at isolated points
    z = run.cycle.speed_ref_mps <= 0
    assert not (z[1:] & z[:-1]).any()
    # distances are on the cycle's grid and monotone
    assert np.all(np.diff(run.distance_m) >= 0)
    assert abs(run.distance_m[-1] - run.base_cycle.length_m) < 30.0


def test_same_seed_same_result(urban_replay):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        again = run_traffic(URBAN / "urban-delivery-traffic.sumocfg", ["diesel_40t"], mode="replay", seed=7)
    a, b = urban_replay["diesel_40t"], again["diesel_40t"]
    np.testing.assert_array_equal(a.time_s, b.time_s)
    np.testing.assert_array_equal(a.speed_mps, b.speed_mps)
    np.testing.assert_array_equal(a.cycle.speed_ref_mps, b.cycle.speed_ref_mps)
    assert a.waits == b.waits


@pytest.mark.slow
def test_coupled_urban_with_traffic_no_collisions():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = run_traffic(URBAN / "urban-delivery-traffic.sumocfg", mode="coupled")
    assert runs["diesel_40t"].ok
    assert runs["diesel_40t"].collisions == 0


def test_filter_demand_drops_only_the_broken_vehicles(tmp_path):
    """The SUMO copy of the demand keeps background traffic and drops a vType only the dropped used."""
    import xml.etree.ElementTree as ET

    from sumo_bridge.demand_filter import filter_demand

    rou = tmp_path / "r.rou.xml"
    rou.write_text('<routes><vType id="bad" mass="heavy"/><vType id="ok"/><vType id="shared"/>'
                   '<vehicle id="x" type="bad"><route edges="a"/></vehicle>'
                   '<vehicle id="y" type="shared"><route edges="a"/></vehicle>'
                   '<vehicle id="z" type="shared"><route edges="a"/></vehicle>'
                   '<flow id="f" type="ok" begin="0" end="9" number="2" from="a" to="b"/></routes>')
    add = tmp_path / "a.add.xml"
    add.write_text('<additional><chargingStation id="cs" lane="a_0" power="1000"/></additional>')
    rous, adds = filter_demand([rou], [add], ["x", "y"], tmp_path)
    assert adds == [add]                              # unchanged files are used as they are
    (copy,) = rous
    assert copy != rou and rou.read_text().count("<vehicle") == 3
    root = ET.parse(copy).getroot()
    assert [v.get("id") for v in root.iter("vehicle")] == ["z"]
    assert [t.get("id") for t in root.iter("vType")] == ["ok", "shared"]
    assert [f.get("id") for f in root.iter("flow")] == ["f"]


def test_stop_nodes_go_where_sumo_served_the_stop():
    """SUMO parks a truck anywhere in a stop's range (behind another one, short of the node): the
    traffic cycle's node is where the truck stood at the stop, matched once, never more than
    STOP_SNAP_M before the node; a standstill far from any node leaves the nodes alone."""
    from sumo_bridge.traffic import STOP_SNAP_M, _stops_where_served
    from vehicle_model.cycle import Node

    nodes = (Node(distance_m=1000.0, id="a"), Node(distance_m=1040.0, id="b"), Node(distance_m=5000.0, id="c"))
    d = np.array([0.0, 500.0, 973.5, 973.5, 973.5, 990.0, 1040.0, 1040.0, 1100.0, 2000.0, 2000.0, 4000.0])
    stopped = np.isin(d, [973.5, 1040.0, 2000.0])
    out = {n.id: n.distance_m for n in _stops_where_served(nodes, d, stopped)}
    # 973.5 is 26.5 m before a (and 66.5 m before b): a; 1040 is at b; 2000 is past a and b and
    # 3000 m before c (> STOP_SNAP_M): no node moves there
    assert out == {"a": 973.5, "b": 1040.0, "c": 5000.0} and STOP_SNAP_M < 3000.0
    assert _stops_where_served(nodes, d, None) == nodes


@pytest.mark.slow
def test_a_truck_queued_behind_another_at_a_stop_keeps_its_reference():
    """urban-delivery-traffic: both trucks stop at the depot charger, the BEV a truck length behind the
    diesel. Its traffic cycle stops where it stood (not again at the node, 26 m on: the reference
    rose from 0 to 4 m/s within a grid step there, 2.7 m/s of "shortfall"), and the model follows
    SUMO's speed to within SUMO's first step out of a standstill."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = run_traffic(URBAN / "urban-delivery-traffic.sumocfg", mode="replay", seed=42)
        table = compare_to_none(runs).set_index("truck")
    bev = runs["bev_40t"]
    depot = {n.id: n.distance_m for n in bev.base_cycle.nodes}["cs_depot"]
    stood = bev.distance_m[bev.stopped & (np.abs(bev.distance_m - depot) < 100.0)]
    assert stood.size > 60 and depot - stood.max() > 10.0           # it stood short of the node
    node = {n.id: n.distance_m for n in bev.cycle.nodes}["cs_depot"]
    assert node == pytest.approx(stood.max(), abs=1.0)              # (its grid point)
    assert table.loc["bev_40t", "speed_shortfall_max_mps"] < 0.5
    assert table.loc["diesel_40t", "speed_shortfall_max_mps"] < 0.5


def test_a_truck_sumo_draws_as_another_vtype_is_not_evaluated_as_a_truck(climb):
    """A vTypeDistribution of a car and a truck type: the scenario's reading (SUMO's router) and SUMO
    draw with their own random numbers. A vehicle the reading drew as the truck but SUMO inserted as
    the car is not evaluated (status other_vtype), every evaluated one is a truck in SUMO, and the
    trucks of SUMO's draw that the reading did not evaluate are counted in one warning."""
    truck = TRUCK_VTYPE.replace('id="truck40"', 'id="truck40" probability="0.5"')
    body = ('<vTypeDistribution id="mix">' + truck + CAR_VTYPE.replace('id="car"', 'id="car" probability="0.5"')
            + '</vTypeDistribution>'
            + "".join(f'<vehicle id="v{i}" type="mix" depart="{5 * i}" departSpeed="0">'
                      '<route edges="flat climb top"/></vehicle>' for i in range(24)))
    p = climb.parent / "mix.rou.xml"
    p.write_text(f"<routes>{body}</routes>")
    drawn = {}

    def record(ls, t):
        for vid in ls.simulation.getDepartedIDList():
            drawn[vid] = ls.vehicle.getTypeID(vid)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        runs = run_traffic(net_file=climb, route_files=[p], mode="replay", seed=3, step_callback=record)
    assert len(drawn) == 24 and runs
    for vid, run in runs.items():
        if run.status == "other_vtype":
            assert drawn[vid] == "car" and "vTypeDistribution" in run.error
        else:
            assert run.ok and drawn[vid] == "truck40", (vid, run.status, run.error)
    missed = sum(1 for vid, t in drawn.items() if t == "truck40" and vid not in runs)
    mismatched = sum(1 for r in runs.values() if r.status == "other_vtype")
    assert mismatched + missed > 0                       # the two draws differ for this seed
    text = " ".join(str(w.message) for w in caught if "vTypeDistribution" in str(w.message))
    assert (f"{mismatched} of the scenario's trucks" in text) == (mismatched > 0)
    assert (f"SUMO inserted {missed} other vehicle(s)" in text) == (missed > 0)


def test_a_truck_creeping_in_a_queue_takes_the_time_sumo_took():
    """Stop-and-go in a queue (0.2 .. 2 m/s, one SUMO sample per second, ~1 m apart): the traffic
    cycle keeps every sample closer than a grid step, so the kernel's time over the queue is
    SUMO's (on the 10 m grid alone a segment between two slow samples took ds / 0.1 m/s)."""
    from sumo_bridge.traffic import TruckRun, _find_waits, traffic_cycle
    from tests.helpers import constant_cycle
    from vehicle_model.mission import simulate_mission

    base = constant_cycle(speed_mps=8.0, length_m=600.0)
    v = np.array([0.0] + [4.0] * 25 + [0.2, 1.2, 2.0, 1.0, 0.15] * 20 + [4.0] * 200)
    d = np.cumsum(v)                                     # SUMO's Euler update: x += v(t + dt) dt
    n = int(np.searchsorted(d, base.length_m))
    v, d = v[:n], np.minimum(d[:n], base.length_m)
    run = TruckRun("t", "replay", time_s=np.arange(n, dtype=float), distance_m=d, speed_mps=v,
                   edge_id=np.full(n, "e", dtype=object), stopped=np.zeros(n, dtype=bool),
                   base_cycle=base, depart_s=0.0, arrival_s=float(n - 1))
    run.waits = _find_waits(run, 1.0)
    cyc = traffic_cycle(base, run)
    assert cyc.n_points > base.n_points
    s = simulate_mission(load_preset("conventional-40t-vecto"), cyc, trace=False).summary
    assert s["trip_time_s"] == pytest.approx(n - 1, rel=0.02)
    assert s["max_speed_shortfall_mps"] < 0.3


def test_a_standstill_near_the_route_ends_is_a_wait_and_keeps_its_time():
    """A truck SUMO inserts moving (departSpeed avg/max) that stops 7 m later behind a queue, and
    one that stands 5 m before its arrival: both standstills are waits, and the trip time is
    SUMO's. Before, standstills within two grid steps of the route's start or end were dropped (an
    outside trial on DLR-TS port_cologne/port_brunswick: replay trip times 18..274 s short of
    SUMO's tripinfo, e.g. 281 s for a 555 s trip with a 275 s wait at its first junction)."""
    from sumo_bridge.traffic import TruckRun, _find_waits, traffic_cycle
    from tests.helpers import constant_cycle
    from vehicle_model.mission import simulate_mission

    base = constant_cycle(speed_mps=8.0, length_m=600.0)
    # inserted at 6 m/s, brakes to a standstill at 7 m, stands 25 s, drives on at 8 m/s; brakes
    # to a standstill 17 m before the end, stands 30 s, arrives
    go = np.arange(0.5, 8.01, 0.5)
    start = np.r_[6.0, 4.0, 2.5, 0.5, [0.0] * 25, go]
    brake = np.arange(7.5, 0.4, -0.5)
    cruise = int((590.0 - (start.sum() - start[0]) - brake.sum()) / 8.0)
    v = np.r_[start, [8.0] * cruise, brake, [0.0] * 30, go]
    d = np.cumsum(v) - v[0]                               # SUMO's Euler update: x += v(t + dt) dt
    n = int(np.searchsorted(d, base.length_m)) + 1
    v, d = v[:n], np.minimum(d[:n], base.length_m)
    stand = np.nonzero(v < 0.1)[0]
    assert d[stand[0]] == pytest.approx(7.0) and base.length_m - d[stand[-1]] < 20.0
    run = TruckRun("t", "replay", time_s=np.arange(n, dtype=float), distance_m=d, speed_mps=v,
                   edge_id=np.full(n, "e", dtype=object), stopped=np.zeros(n, dtype=bool),
                   base_cycle=base, depart_s=0.0, arrival_s=float(n - 1))
    run.waits = _find_waits(run, 1.0)
    assert [(w["id"], w["duration_s"]) for w in run.waits] == [("wait@e", 25.0), ("wait@e", 30.0)]
    assert run.wait_time_s == pytest.approx(np.sum(v < 0.1))       # SUMO's waitingTime
    s = simulate_mission(load_preset("conventional-40t-vecto"), traffic_cycle(base, run), trace=False).summary
    assert s["trip_time_s"] == pytest.approx(n - 1, abs=6.0)       # SUMO's duration (was 55 s short)


def test_a_stop_holds_for_as_long_as_sumo_held_the_truck_and_its_queue():
    """The traffic cycle's stop node: the time SUMO held the truck there (its stopped samples; SUMO
    may hold it past the stop's until), plus the time it queued standing just before the stop
    (counted as a wait, and no more lost from the trip time)."""
    from sumo_bridge.traffic import TruckRun, _find_waits, traffic_cycle
    from tests.helpers import constant_cycle
    from vehicle_model.cycle import Node

    base = constant_cycle(speed_mps=8.0, length_m=600.0).with_nodes(
        [Node(distance_m=300.0, service_time_s=60.0, id="pier")])
    # drive to 290 m, queue 40 s at 290 m (the stopping place busy), creep to 299 m, held 150 s
    d = np.concatenate([np.linspace(0.0, 290.0, 60), np.full(40, 290.0), np.linspace(292.0, 299.0, 4),
                        np.full(150, 299.0), np.linspace(305.0, 600.0, 60)])
    n = d.size
    v = np.r_[0.0, np.diff(d)]
    stopped = np.zeros(n, dtype=bool)
    stopped[104:254] = True
    run = TruckRun("t", "replay", time_s=np.arange(n, dtype=float), distance_m=d, speed_mps=v,
                   edge_id=np.full(n, "e", dtype=object), stopped=stopped, base_cycle=base, depart_s=0.0,
                   arrival_s=float(n - 1))
    run.waits = _find_waits(run, 1.0)
    assert [(w["id"], w["duration_s"]) for w in run.waits] == [("queue@e", 40.0)]
    node = {n_.id: n_ for n_ in traffic_cycle(base, run).nodes}["pier"]
    assert node.distance_m == pytest.approx(299.0, abs=1.0)
    # less the one step the kernel spends beyond SUMO's Euler steps reaching and leaving it
    assert node.service_time_s == pytest.approx(150.0 + 40.0 - 1.0)


def _stop_and_go(stops, ballistic, creep=0.0):
    """A SUMO trajectory at 1 s steps on a 3 km road at 8 m/s with ``stops`` standstills of 10 s
    (0.5 m/s^2 down and up; creeping at ``creep`` m/s while standing), moved as SUMO's Euler or
    ballistic update moves it."""
    down = np.arange(7.75, 0.0, -0.5) if ballistic else np.arange(7.5, 0.4, -0.5)
    seg = np.r_[[8.0] * 10, down, [creep] * 10, np.arange(0.5, 8.01, 0.5)]
    v = np.r_[0.0, np.arange(0.5, 8.01, 0.5), np.tile(seg, stops), [8.0] * 400]
    if ballistic:
        # x += (v0 + v1) / 2 dt; a truck stopping within a step moves v0^2 / (2 b) in it
        ds = np.where(v[1:] > 0, 0.5 * (v[:-1] + v[1:]), v[:-1] ** 2 / (2 * 0.5))
        d = np.r_[0.0, np.cumsum(ds)]
    else:
        d = np.cumsum(v)                                        # x += v1 dt
    n = int(np.searchsorted(d, 3000.0)) + 1
    return d[:n], v[:n], n


@pytest.mark.parametrize("ballistic, creep", [(False, 0.0), (True, 0.0), (False, 0.06)],
                         ids=["euler", "ballistic", "euler-creeping"])
def test_standstills_in_traffic_take_sumos_time(ballistic, creep):
    """Each standstill's node dwells so that the trip time is SUMO's, for SUMO's Euler update (the
    kernel's continuous speed takes one step more than SUMO's jumps reaching and leaving it) and for
    --step-method.ballistic, also when the truck creeps below 0.1 m/s while it "stands" (SUMO's
    queues). Before: +1.5 s per standstill (Euler; an outside trial on DLR-TS port_cologne: +6.5 s
    per truck on average, up to +36.5 s; creeping samples were crossed once more, +15 s on one)."""
    from sumo_bridge.traffic import TruckRun, _find_waits, traffic_cycle
    from tests.helpers import constant_cycle
    from vehicle_model.mission import simulate_mission

    base = constant_cycle(speed_mps=8.0, length_m=3000.0)
    veh = load_preset("conventional-40t-vecto")
    for stops in (0, 5, 12):
        d, v, n = _stop_and_go(stops, ballistic, creep)
        sumo_s = n - 2 + (base.length_m - d[-2]) / (d[-1] - d[-2])    # reaching 3 km (at 8 m/s)
        d = np.minimum(d, base.length_m)
        run = TruckRun("t", "replay", time_s=np.arange(n, dtype=float), distance_m=d, speed_mps=v,
                       edge_id=np.full(n, "e", dtype=object), stopped=np.zeros(n, dtype=bool),
                       base_cycle=base, depart_s=0.0, arrival_s=float(n - 1), ballistic=ballistic)
        run.waits = _find_waits(run, 1.0)
        assert len(run.waits) == stops and run.wait_time_s == pytest.approx(10.0 * stops)
        trip = simulate_mission(veh, traffic_cycle(base, run), trace=False).summary["trip_time_s"]
        # (the start from rest: half a step more with Euler, as at a standstill, and no node there)
        assert trip == pytest.approx(sumo_s + (0.0 if ballistic else 0.5), abs=0.01), (stops, trip, sumo_s)


def test_a_stop_with_until_dwells_until_then_in_the_comparison_too(climb):
    """A stop with until: the comparison's none mission waits until then as the static evaluation
    does (before, it left at once: 'trip none' far below the summary's trip time), and the traffic
    mission holds as long as SUMO held the truck (SUMO's tripinfo duration)."""
    from sumo_bridge.scenario import evaluate_scenario, load_scenario

    rou = _routes(climb.parent, '<vehicle id="truck" type="truck40" depart="0" departSpeed="0">'
                                '<route edges="flat climb top"/>'
                                '<stop lane="climb_0" endPos="1400" until="900"/></vehicle>',
                  name="until.rou.xml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = load_scenario(net_file=climb, route_files=[rou])
        static = {ev.id: ev.result.to_dict() for ev in evaluate_scenario(scn, trace=False)}["truck"]
        runs = run_traffic(scenario=scn, mode="replay")
        row = compare_to_none(runs).set_index("truck").loc["truck"]
    assert static["trip_time_s"] > 900.0
    assert row["trip_time_none_s"] == pytest.approx(static["trip_time_s"], rel=1e-9)
    run = runs["truck"]
    held = float(run.stopped.sum())                             # SUMO's samples at the stop, 1 s each
    left = float(run.time_s[np.flatnonzero(run.stopped)[-1]])
    assert left == pytest.approx(900.0, abs=1.0)                # SUMO held it until then
    (stop,) = [n for n in run.mission_traffic.to_dict()["nodes"] if not n["id"].startswith(("wait", "queue"))]
    # the dwell: SUMO's less the step the kernel spends beyond SUMO's reaching and leaving the
    # stop (traffic_cycle), so that the trip time is SUMO's
    assert stop["dwell_time_s"] == pytest.approx(held - 1.0, abs=1e-9)

